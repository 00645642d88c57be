mocap_add_test(denoise_tests
  SOURCES
    channel_layout_test.cc
    dataset_test.cc
    evaluation_test.cc
    fast_net_test.cc
    filters_test.cc
    metrics_test.cc
    model_test.cc
    noise_test.cc
    offline_filter_test.cc
    parallel_for_test.cc
    streaming_denoiser_test.cc
    torch_module_test.cc
    trainer_test.cc
  LINKS mocap_denoise)
# The tests that create, load or train models load it with dlopen: build it with them.
add_dependencies(denoise_tests mocap_torch)

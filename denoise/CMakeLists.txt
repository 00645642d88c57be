# denoise: noise models, datasets, networks, loss, trainer, streaming inference, classical
# filters, metrics and evaluation. libtorch stays inside model.cc and trainer.cc (public
# headers are torch-free); everything else here compiles without it.
find_package(Torch REQUIRED)
find_package(nlohmann_json REQUIRED)

mocap_add_library(mocap_denoise
  SOURCES
    channel_layout.cc
    dataset.cc
    evaluation.cc
    fast_net.cc
    filters.cc
    metrics.cc
    model.cc
    noise.cc
    streaming_denoiser.cc
    trainer.cc
  PUBLIC_LINKS mocap_ik
  PRIVATE_LINKS ${TORCH_LIBRARIES} nlohmann_json::nlohmann_json Threads::Threads)

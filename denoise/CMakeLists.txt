# denoise: noise models, datasets, networks, loss, trainer, streaming inference, classical
# filters, metrics and evaluation.
#
# libtorch stays in two files, torch_model.cc and torch_trainer.cc, built as a module of their
# own (libmocap_torch.so) that no program links: mocap_denoise finds it with dlopen when a model
# is first created, loaded or trained (torch_module.h), so programs that run no network never
# load libtorch and the ~300 libraries behind it (start-up 1 s and 165 MB before this split).
find_package(Torch REQUIRED)
find_package(nlohmann_json REQUIRED)
include(GNUInstallDirs)

# Where the loader looks (torch_module.cc): next to the executable, the install layout relative
# to it, this build tree, the configured install path; MOCAPD_TORCH_MODULE overrides them all.
set(MOCAP_TORCH_MODULE_INSTALL_DIR "${CMAKE_INSTALL_LIBDIR}/mocapd")
file(RELATIVE_PATH MOCAP_TORCH_MODULE_FROM_BINDIR "${CMAKE_INSTALL_FULL_BINDIR}"
     "${CMAKE_INSTALL_FULL_LIBDIR}/mocapd")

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
    offline_filter.cc
    streaming_denoiser.cc
    torch_module.cc
    trainer.cc
  PUBLIC_LINKS mocap_ik
  PRIVATE_LINKS nlohmann_json::nlohmann_json Threads::Threads ${CMAKE_DL_LIBS})
set_source_files_properties(torch_module.cc PROPERTIES COMPILE_DEFINITIONS
  "MOCAP_TORCH_MODULE_NAME=\"$<TARGET_FILE_NAME:mocap_torch>\";MOCAP_TORCH_MODULE_BUILD_PATH=\"$<TARGET_FILE:mocap_torch>\";MOCAP_TORCH_MODULE_INSTALL_PATH=\"${CMAKE_INSTALL_FULL_LIBDIR}/mocapd/$<TARGET_FILE_NAME:mocap_torch>\";MOCAP_TORCH_MODULE_FROM_BINDIR=\"${MOCAP_TORCH_MODULE_FROM_BINDIR}\";MOCAP_TORCH_MODULE_VERSION=\"${PROJECT_VERSION}\"")

# The module: libtorch and its own copy of mocap_denoise (and what that links), every symbol
# hidden but the entry point, mocap_torch_module.
add_library(mocap_torch MODULE torch_model.cc torch_trainer.cc)
target_compile_options(mocap_torch PRIVATE ${MOCAP_WARNINGS})
target_compile_definitions(mocap_torch PRIVATE MOCAP_TORCH_MODULE_VERSION="${PROJECT_VERSION}")
target_link_libraries(mocap_torch PRIVATE mocap_denoise ${TORCH_LIBRARIES}
                      nlohmann_json::nlohmann_json Threads::Threads)
set_target_properties(mocap_torch PROPERTIES CXX_VISIBILITY_PRESET hidden
                      VISIBILITY_INLINES_HIDDEN ON)
target_link_options(mocap_torch PRIVATE "LINKER:--exclude-libs,ALL")
if(NOT MOCAP_SANITIZE)
  # Every symbol resolved at link time (under the sanitizers the runtime lives in the program).
  target_link_options(mocap_torch PRIVATE "LINKER:--no-undefined")
endif()
install(TARGETS mocap_torch LIBRARY DESTINATION "${MOCAP_TORCH_MODULE_INSTALL_DIR}")

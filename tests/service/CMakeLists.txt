find_package(nlohmann_json 3 REQUIRED)

mocap_add_test(service_tests
  SOURCES
    bounded_queue_test.cc
    clients/cpp/client_test.cc
    clients/cpp/coordinates_test.cc
    clients/cpp/curve_keys_test.cc
    clients/cpp/wire_test.cc
    cli/bench_commands_test.cc
    cli/client_commands_test.cc
    cli/eval_pipeline_commands_test.cc
    cli/process_commands_test.cc
    cli/replay_commands_test.cc
    cli/synth_commands_test.cc
    config_test.cc
    mocapd_main_test.cc
    daemon_test.cc
    sources/kp2d_zmq_test.cc
    logging_test.cc
    sources/openpose_source_test.cc
    eval/pipeline_evaluation_test.cc
    eval/multi_person_metrics_test.cc
    pipeline/ik_stage_test.cc
    pipeline/pose_filter_test.cc
    pipeline/processor_test.cc
    pipeline/worker_pool_test.cc
    clients/python/mocap_subscriber_test.cc
    output/publisher_test.cc
    output/recorder_test.cc
    sources/replay_source_test.cc
    output/skeleton_wire_test.cc
    output/viewer/viewer_messages_test.cc
    output/viewer/viewer_request_test.cc
    output/viewer/viewer_server_test.cc
    pipeline/stats_test.cc
    sources/synthetic_source_test.cc
    sources/zmq_source_test.cc
  LINKS mocap_service mocap_eval mocap_client mocap_kp2d_zmq mocap_viewer_request
        nlohmann_json::nlohmann_json)
# The Python example needs Debian's python3 (python3-zmq, python3-protobuf), not another one
# that happens to come first on PATH.
find_program(MOCAP_PYTHON3 python3 PATHS /usr/bin NO_DEFAULT_PATH)
if(NOT MOCAP_PYTHON3)
  find_program(MOCAP_PYTHON3 python3 REQUIRED)
endif()
target_compile_definitions(service_tests PRIVATE
  MOCAPD_EXECUTABLE="$<TARGET_FILE:mocapd>"
  MOCAP_EXECUTABLE="$<TARGET_FILE:mocap>"
  MOCAP_PYTHON3="${MOCAP_PYTHON3}"
  MOCAP_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_dependencies(service_tests mocapd mocap)

# The capture commands of the `mocap` CLI, end to end on the committed fixtures.
set(CALIB_DIR ${PROJECT_SOURCE_DIR}/tests/data/calib)
add_test(NAME cli.calib_info_json
         COMMAND mocap calib info ${CALIB_DIR}/anipose_calibration.toml --units mm --json)
set_tests_properties(cli.calib_info_json PROPERTIES PASS_REGULAR_EXPRESSION
  "\"cameras\": \\[[^]]*\"name\": \"A\",[^]]*\"size\": \\[[^]]*1920,[^]]*1080[^]]*\\],[^]]*\"fx\": 1170.0,")
add_test(NAME cli.calib_info_bad_file
         COMMAND mocap calib info ${CALIB_DIR}/malformed/matrix_2x3@13.toml)
set_tests_properties(cli.calib_info_bad_file PROPERTIES WILL_FAIL TRUE)
add_test(NAME cli.calib_info_bad_file_message
         COMMAND mocap calib info ${CALIB_DIR}/malformed/matrix_2x3@13.toml)
set_tests_properties(cli.calib_info_bad_file_message PROPERTIES PASS_REGULAR_EXPRESSION
  "matrix_2x3@13.toml:13: camera 'cam_02': matrix: expected 3x3, got 2x3")
add_test(NAME cli.synth_session_info
         COMMAND sh -c "rm -rf \"$1\" && \"$0\" synth --frames 20 --seed 3 --session-out \"$1/s.mocap\" --json-out \"$1/json\" && \"$0\" session info \"$1/s.mocap\" && \"$0\" calib info \"$1/json/calibration/Calib.toml\""
                 $<TARGET_FILE:mocap> ${CMAKE_CURRENT_BINARY_DIR}/synth_cli_test)
set_tests_properties(cli.synth_session_info PROPERTIES PASS_REGULAR_EXPRESSION
  "20 ground-truth frames.*cam_08: 1920x1080 px")

# Exit status: 2 for a bad command line (mocap and mocapd alike), 0 for --help.
add_test(NAME cli.bad_command_line_exits_2
         COMMAND sh -c "\"$0\" bench --cameras 99; a=$?; \"$1\" --bogus; b=$?; \"$0\" --help > /dev/null; echo \"status $a $b $?\""
                 $<TARGET_FILE:mocap> $<TARGET_FILE:mocapd>)
set_tests_properties(cli.bad_command_line_exits_2 PROPERTIES PASS_REGULAR_EXPRESSION
  "--cameras: Value 99 not in range 2 to 32.*--bogus.*status 2 2 0")

# Command-line checks of the `mocap` tool.
add_test(NAME mocap_ik_eval
  COMMAND mocap ik eval ${PROJECT_SOURCE_DIR}/tests/data/bvh/bow_active_30f.bvh
          --map ${PROJECT_SOURCE_DIR}/data/keypoint_maps/bandai_namco_halpe26.yaml --noise-cm 1)
# One line per file: 30 frames, all solved, initialised once.
set_tests_properties(mocap_ik_eval PROPERTIES PASS_REGULAR_EXPRESSION "bow_active_30f.bvh 30 30 1 ")
add_test(NAME mocap_ik_eval_bad_map
  COMMAND mocap ik eval ${PROJECT_SOURCE_DIR}/tests/data/bvh/bow_active_30f.bvh
          --map ${PROJECT_SOURCE_DIR}/tests/data/bvh/tiny.bvh)
# The error names the file and line.
set_tests_properties(mocap_ik_eval_bad_map PROPERTIES PASS_REGULAR_EXPRESSION "tiny.bvh:[0-9]+: not valid YAML")

# Denoiser commands (service/cli/denoise_commands.cc).
add_test(NAME mocap_model_info COMMAND mocap model info ${PROJECT_SOURCE_DIR}/models/default.pt)
set_tests_properties(mocap_model_info PROPERTIES PASS_REGULAR_EXPRESSION "unet1d widths [0-9,]+ .* parameters")
add_test(NAME mocap_denoise_file
  COMMAND mocap denoise ${PROJECT_SOURCE_DIR}/data/clips/wave_both_hands.bvh
          ${CMAKE_CURRENT_BINARY_DIR}/wave_denoised.bvh --lookahead 4 --add-noise random --seed 3)
set_tests_properties(mocap_denoise_file PROPERTIES PASS_REGULAR_EXPRESSION "176 frames denoised \\(model, lookahead 4\\)")
# A clip that writes a position channel on every joint (holding its offset) is the model's skeleton.
add_test(NAME mocap_denoise_positions_on_every_joint
  COMMAND mocap denoise ${PROJECT_SOURCE_DIR}/tests/data/bvh/wave_left_original_20f.bvh
          ${CMAKE_CURRENT_BINARY_DIR}/wave_original_denoised.bvh --lookahead 4)
set_tests_properties(mocap_denoise_positions_on_every_joint PROPERTIES PASS_REGULAR_EXPRESSION "20 frames denoised \\(model, lookahead 4\\)")
add_test(NAME mocap_denoise_paper_noise_needs_donor
  COMMAND mocap denoise ${PROJECT_SOURCE_DIR}/data/clips/wave_both_hands.bvh
          ${CMAKE_CURRENT_BINARY_DIR}/unused.bvh --add-noise paper)
set_tests_properties(mocap_denoise_paper_noise_needs_donor PROPERTIES PASS_REGULAR_EXPRESSION "--spike-donor")
# A folder holding another skeleton's file: the error names it.
add_test(NAME mocap_eval_denoise_mixed_skeletons
  COMMAND mocap eval-denoise --data ${PROJECT_SOURCE_DIR}/tests/data/bvh --split train --no-model)
set_tests_properties(mocap_eval_denoise_mixed_skeletons PROPERTIES PASS_REGULAR_EXPRESSION "tiny[a-z_]*.bvh: skeleton differs")
add_test(NAME mocap_train_without_dev_files
  COMMAND mocap train --data ${PROJECT_SOURCE_DIR}/data/clips --out ${CMAKE_CURRENT_BINARY_DIR}/never.pt)
set_tests_properties(mocap_train_without_dev_files PROPERTIES PASS_REGULAR_EXPRESSION "no .bvh files in the dev split")
# The training options are checked before any file is read, naming the option.
add_test(NAME mocap_train_speed_augment_one_value
  COMMAND mocap train --data ${PROJECT_SOURCE_DIR}/data/clips --out ${CMAKE_CURRENT_BINARY_DIR}/never.pt --speed-augment 1.2)
set_tests_properties(mocap_train_speed_augment_one_value PROPERTIES PASS_REGULAR_EXPRESSION "--speed-augment: takes MIN,MAX")
add_test(NAME mocap_train_speed_augment_range
  COMMAND mocap train --data ${PROJECT_SOURCE_DIR}/data/clips --out ${CMAKE_CURRENT_BINARY_DIR}/never.pt --speed-augment 0,1)
set_tests_properties(mocap_train_speed_augment_range PROPERTIES PASS_REGULAR_EXPRESSION "speed-augment must be MIN,MAX with 0 < MIN <= MAX <= 4")
# The split's rule and styles are checked before any file is read, naming the option.
add_test(NAME mocap_split_by_unknown_rule
  COMMAND mocap eval-denoise --data ${PROJECT_SOURCE_DIR}/data/clips --no-model --split-by hash)
set_tests_properties(mocap_split_by_unknown_rule PROPERTIES PASS_REGULAR_EXPRESSION "--split-by: unknown rule 'hash' \\(style, file\\)")
add_test(NAME mocap_held_out_style_not_a_style
  COMMAND mocap eval-pipeline --data ${PROJECT_SOURCE_DIR}/data/clips --held-out-styles a/b)
set_tests_properties(mocap_held_out_style_not_a_style PROPERTIES PASS_REGULAR_EXPRESSION "--held-out-styles: 'a/b' is not a style")

# The README's main job, non-interactively: mocapd on its embedded default and mocap echo for a
# few seconds (ports of its own, so it runs beside the other tests). mocap echo starts at once
# (it loads no libtorch) while mocapd loads libtorch and the model before it publishes (about
# 1 s of CPU, 3 s on a busy 2-core machine): the echo's 8 s leave room for that.
add_test(NAME demo_script
  COMMAND bash ${PROJECT_SOURCE_DIR}/scripts/demo.sh --no-setup --duration 8)
set_tests_properties(demo_script PROPERTIES
  ENVIRONMENT "MOCAP_BUILD_DIR=${PROJECT_BINARY_DIR};MOCAPD_DATA_ENDPOINT=tcp://127.0.0.1:31590;MOCAPD_CONTROL_ENDPOINT=tcp://127.0.0.1:31591;MOCAPD_VIEWER_LISTEN=127.0.0.1:31592"
  PASS_REGULAR_EXPRESSION "actor +[0-9.]+ fps.*views 8"
  TIMEOUT 120)

# The Blender add-on (service/clients/blender) against a running mocapd, with `mocap record-bvh`
# side by side: registered when Blender is installed (scripts/install-deps.sh installs it).
# Not in sanitizer builds: what it adds over the rest of the suite is Python in Blender.
find_program(MOCAP_BLENDER blender)
if(MOCAP_BLENDER AND NOT MOCAP_SANITIZE)
  add_test(NAME blender_addon
    COMMAND ${MOCAP_PYTHON3} ${PROJECT_SOURCE_DIR}/tests/service/clients/blender/blender_addon_test.py
            --blender ${MOCAP_BLENDER} --mocapd $<TARGET_FILE:mocapd> --mocap $<TARGET_FILE:mocap>
            --work-dir ${CMAKE_CURRENT_BINARY_DIR}/blender_addon_test --port 31594)
  set_tests_properties(blender_addon PROPERTIES TIMEOUT 300)
elseif(NOT MOCAP_BLENDER)
  message(STATUS "blender not found: the blender_addon test is not registered")
endif()

# The Godot client (service/clients/godot) against a running mocapd's viewer WebSocket, headless
# (Debian's godot3-server, installed by scripts/install-deps.sh): registered when it is found.
# Free ports the system gives it. Not in sanitizer builds: what it adds over the rest of the
# suite is GDScript.
find_program(MOCAP_GODOT godot3-server)
if(MOCAP_GODOT AND NOT MOCAP_SANITIZE)
  add_test(NAME godot_client
    COMMAND ${MOCAP_PYTHON3} ${PROJECT_SOURCE_DIR}/tests/service/clients/godot/godot_client_test.py
            --godot ${MOCAP_GODOT} --mocapd $<TARGET_FILE:mocapd> --mocap $<TARGET_FILE:mocap>
            --work-dir ${CMAKE_CURRENT_BINARY_DIR}/godot_client_test)
  set_tests_properties(godot_client PROPERTIES TIMEOUT 240 PASS_REGULAR_EXPRESSION "all checks passed")
elseif(NOT MOCAP_GODOT)
  message(STATUS "godot3-server not found: the godot_client test is not registered")
endif()

# The live viewer in a real browser (Debian's headless chromium driven by playwright-core, both
# installed by scripts/install-deps.sh): the skeleton moves, frames arrive at the stream's rate
# (printed as MEASURE lines), bad input is refused and counted; leaves a screenshot in
# viewer_test/viewer.png. Ports 31600-31606, below Linux's ephemeral range (see the start-up tests
# below; 47600 lost its bind to another test's connection in CI, 2026-12-23). Not in sanitizer
# builds: the server's parsing and refusals run there through the gtests over raw sockets.
find_program(MOCAP_NODE node REQUIRED)
if(NOT MOCAP_SANITIZE)
  add_test(NAME viewer_browser
    COMMAND ${MOCAP_NODE} ${PROJECT_SOURCE_DIR}/tests/browser/viewer_test.mjs
            --mocapd $<TARGET_FILE:mocapd> --mocap $<TARGET_FILE:mocap>
            --out ${CMAKE_CURRENT_BINARY_DIR}/viewer_test --port 31600)
  set_tests_properties(viewer_browser PROPERTIES TIMEOUT 240 PASS_REGULAR_EXPRESSION "all checks passed")
endif()

# Start-up: commands and daemon configurations that run no network never load libtorch (it
# lives in libmocap_torch.so, loaded with dlopen by the first model created, loaded or trained:
# denoise/torch_module.h). The dynamic loader's own trace (LD_DEBUG=files) names every library
# a process loads; a run that names libtorch fails. The twins below show the trace sees it when
# a model is loaded. Ports 31690-31692: fixed ports stay below Linux's ephemeral range
# (32768-60999), where another test's outgoing connection could hold them (CI, 2026-12-17).
# Timings: docs/mocapd.md, "Start-up".
function(mocap_add_no_libtorch_test name pass_regex)
  add_test(NAME ${name} COMMAND env LD_DEBUG=files ${ARGN})
  set_tests_properties(${name} PROPERTIES PASS_REGULAR_EXPRESSION "${pass_regex}"
                       FAIL_REGULAR_EXPRESSION "file=libtorch")
endfunction()
mocap_add_no_libtorch_test(startup.mocap_version "mocap ${PROJECT_VERSION}" $<TARGET_FILE:mocap> --version)
mocap_add_no_libtorch_test(startup.mocap_help "Subcommands:" $<TARGET_FILE:mocap> --help)
mocap_add_no_libtorch_test(startup.mocap_bvh_info "22 joints, 5 end sites"
  $<TARGET_FILE:mocap> bvh info ${PROJECT_SOURCE_DIR}/data/clips/walk_normal.bvh)
mocap_add_no_libtorch_test(startup.mocap_synth "synth: 5 frames"
  $<TARGET_FILE:mocap> synth --frames 5 --session-out ${CMAKE_CURRENT_BINARY_DIR}/startup_synth.mocap)
mocap_add_no_libtorch_test(startup.mocap_eval_pipeline_classical "one_euro +0 "
  $<TARGET_FILE:mocap> eval-pipeline --data ${PROJECT_SOURCE_DIR}/tests/data/bvh --split all
  --max-files 1 --methods none,one_euro --lookahead 0)
mocap_add_no_libtorch_test(startup.mocap_status_no_daemon "no answer from tcp://127.0.0.1:31692"
  $<TARGET_FILE:mocap> status --control-endpoint tcp://127.0.0.1:31692)
# mocapd on the embedded default with the One Euro filter in place of the model, for 1 s.
add_test(NAME startup.mocapd_one_euro
  COMMAND sh -c "\"$0\" --print-default-config | sed -e 's/kind: model/kind: one_euro/' -e '/default.pt/d' > \"$1\" && LD_DEBUG=files \"$0\" --config \"$1\" --duration 1 --data-endpoint tcp://127.0.0.1:31690 --control-endpoint tcp://127.0.0.1:31691 --viewer-listen ''"
          $<TARGET_FILE:mocapd> ${CMAKE_CURRENT_BINARY_DIR}/startup_one_euro.yaml)
set_tests_properties(startup.mocapd_one_euro PROPERTIES
  PASS_REGULAR_EXPRESSION "filter one_euro .*stopped" FAIL_REGULAR_EXPRESSION "file=libtorch"
  RESOURCE_LOCK mocapd_ports_31690)
add_test(NAME startup.mocap_model_info_loads_libtorch
  COMMAND env LD_DEBUG=files $<TARGET_FILE:mocap> model info ${PROJECT_SOURCE_DIR}/models/default.pt)
set_tests_properties(startup.mocap_model_info_loads_libtorch PROPERTIES
  PASS_REGULAR_EXPRESSION "file=libtorch")
# Without the module, loading a model is an error that names where it looked.
add_test(NAME startup.missing_libtorch_module
  COMMAND env MOCAPD_TORCH_MODULE=${CMAKE_CURRENT_BINARY_DIR}/no_such_dir/libmocap_torch.so
          $<TARGET_FILE:mocap> model info ${PROJECT_SOURCE_DIR}/models/default.pt)
set_tests_properties(startup.missing_libtorch_module PROPERTIES PASS_REGULAR_EXPRESSION
  "libmocap_torch.so: not found, tried [^ ]*/no_such_dir/libmocap_torch.so \\(it is needed to create")

include(GoogleTest)

add_library(semfuse_test_utils STATIC test_utils/test_utils.cpp)
target_include_directories(semfuse_test_utils PUBLIC ${PROJECT_SOURCE_DIR}/tests)
target_link_libraries(semfuse_test_utils PUBLIC semfuse::core GTest::gtest)
target_compile_definitions(semfuse_test_utils PRIVATE SEMFUSE_SHARED_DIR="${SEMFUSE_SHARED_DIR}")
semfuse_target_options(semfuse_test_utils)

# semfuse_add_test(NAME SOURCES ... LIBS ...): one GoogleTest program a module, its tests
# labelled with the module (test_core -> core), so `ctest -L core` runs them.
function(semfuse_add_test name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE semfuse_test_utils GTest::gtest_main ${ARG_LIBS})
  if(SEMFUSE_TSAN)  # TBB on one thread: its library is not instrumented (test_utils/tsan_tbb.cpp)
    target_sources(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/test_utils/tsan_tbb.cpp)
    target_link_libraries(${name} PRIVATE TBB::tbb)
  endif()
  semfuse_target_options(${name})
  string(REPLACE "test_" "" module ${name})
  # A hang fails its test within 10 minutes (ctest's default is 25).
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES LABELS ${module} TIMEOUT 600)
endfunction()

semfuse_add_test(test_core
  SOURCES core/test_label_space.cpp core/test_log_prob.cpp core/test_containers.cpp core/test_simd.cpp core/test_allocation.cpp
  LIBS semfuse::core)
semfuse_add_test(test_geometry
  SOURCES geometry/test_se3_trajectory.cpp geometry/test_pinhole_camera.cpp
          geometry/test_spherical_projection.cpp
  LIBS semfuse::geometry opencv_calib3d)
semfuse_add_test(test_io
  SOURCES io/test_kitti.cpp io/test_ply_pcd.cpp io/test_image_ouster.cpp io/test_real_data.cpp io/test_torch_pickle.cpp io/test_mcap.cpp
  LIBS semfuse::io opencv_imgcodecs)
target_compile_definitions(test_io PRIVATE SEMFUSE_TESTS_DIR="${CMAKE_CURRENT_SOURCE_DIR}" SEMFUSE_CONFIG_DIR="${SEMFUSE_CONFIG_DIR}")

# semfuse's MCAP against independent tools: node with the npm packages of tests/mcap_node
# (pinned by its package-lock.json; `make deps` runs npm ci there).
find_program(SEMFUSE_NODE node)
if(SEMFUSE_NODE)
  semfuse_add_test(test_mcap_node SOURCES io/test_mcap_independent.cpp LIBS semfuse::io nlohmann_json::nlohmann_json)
  target_compile_definitions(test_mcap_node PRIVATE SEMFUSE_NODE="${SEMFUSE_NODE}"
                             SEMFUSE_MCAP_NODE_DIR="${CMAKE_CURRENT_SOURCE_DIR}/mcap_node")
else()
  message(WARNING "node not found: the MCAP checks by independent tools (test_mcap_node) are not built")
endif()

semfuse_add_test(test_sim
  SOURCES sim/test_raycast_lidar.cpp sim/test_world_simulation.cpp
  LIBS semfuse::sim)
semfuse_add_test(test_fusion
  SOURCES fusion/test_cloud_fusion.cpp fusion/test_image_fusion.cpp fusion/test_fusion_kernels.cpp
  LIBS semfuse::fusion)
semfuse_add_test(test_perception
  SOURCES perception/test_range_image.cpp perception/test_image_models.cpp perception/test_espnetv2.cpp
  LIBS semfuse::perception semfuse::io opencv_imgcodecs)
target_compile_definitions(test_perception PRIVATE SEMFUSE_CONFIG_DIR="${SEMFUSE_CONFIG_DIR}")
semfuse_add_test(test_mapping
  SOURCES mapping/test_semantic_map.cpp
  LIBS semfuse::mapping ZLIB::ZLIB)
semfuse_add_test(test_labelprop
  SOURCES labelprop/test_pseudo_labels.cpp labelprop/test_virtual_scan.cpp
  LIBS semfuse::labelprop)
semfuse_add_test(test_pipeline
  SOURCES pipeline/test_scenario.cpp pipeline/test_frame_sync.cpp pipeline/test_runtime.cpp
  LIBS semfuse::pipeline semfuse::eval semfuse::sim)
semfuse_add_test(test_workflows
  SOURCES workflows/test_workflows.cpp workflows/test_view.cpp
  LIBS semfuse::workflows nlohmann_json::nlohmann_json)
target_compile_definitions(test_workflows PRIVATE SEMFUSE_CONFIG_DIR="${SEMFUSE_CONFIG_DIR}" SEMFUSE_MODELS_DIR="${PROJECT_SOURCE_DIR}/models")
semfuse_add_test(test_learning
  SOURCES learning/test_lidar_net.cpp learning/test_datasets.cpp learning/test_real_scans.cpp learning/test_calibration.cpp
  LIBS semfuse::learning semfuse::io)
target_compile_definitions(test_learning PRIVATE SEMFUSE_MODELS_DIR="${PROJECT_SOURCE_DIR}/models")
target_compile_definitions(test_pipeline PRIVATE SEMFUSE_CONFIG_DIR="${SEMFUSE_CONFIG_DIR}" SEMFUSE_MODELS_DIR="${PROJECT_SOURCE_DIR}/models")
semfuse_add_test(test_eval
  SOURCES eval/test_eval_agc.cpp eval/test_map_eval.cpp eval/test_viewer.cpp
  LIBS semfuse::eval semfuse::perception nlohmann_json::nlohmann_json opencv_imgcodecs)

# The command line on good and bad input: exit status and what it prints. Each command runs
# under cli/expect_status.sh, which reports an exit status other than the expected one.
set(CLI_EXPECT bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/expect_status.sh)
add_test(NAME cli.version COMMAND ${CLI_EXPECT} ok $<TARGET_FILE:semfuse> --version)
set_tests_properties(cli.version PROPERTIES PASS_REGULAR_EXPRESSION "semfuse [0-9]+\\.[0-9]+")
add_test(NAME cli.info_label_space COMMAND ${CLI_EXPECT} ok $<TARGET_FILE:semfuse> info ${SEMFUSE_CONFIG_DIR}/labels/semfuse15.yaml)
set_tests_properties(cli.info_label_space PROPERTIES PASS_REGULAR_EXPRESSION "15 classes")
add_test(NAME cli.info_missing_file COMMAND ${CLI_EXPECT} fail $<TARGET_FILE:semfuse> info /nonexistent/scan.bin)
set_tests_properties(cli.info_missing_file PROPERTIES PASS_REGULAR_EXPRESSION "semfuse info: /nonexistent/scan.bin: no such file or folder")
# A short simulated flight end to end, read back by `semfuse info` and `semfuse preview`.
add_test(NAME cli.simulate COMMAND ${CLI_EXPECT} ok $<TARGET_FILE:semfuse> simulate --world disaster --seed 2 --duration 0.5
         --lidar-columns 512 --out ${CMAKE_CURRENT_BINARY_DIR}/cli-sim)
set_tests_properties(cli.simulate PROPERTIES PASS_REGULAR_EXPRESSION "simulated 5 scans and 15 camera frames"
                     FIXTURES_SETUP cli_sim)
add_test(NAME cli.info_sequence COMMAND ${CLI_EXPECT} ok $<TARGET_FILE:semfuse> info ${CMAKE_CURRENT_BINARY_DIR}/cli-sim/sequence.yaml)
set_tests_properties(cli.info_sequence PROPERTIES FIXTURES_REQUIRED cli_sim PASS_REGULAR_EXPRESSION "semfuse sequence")
add_test(NAME cli.preview COMMAND ${CLI_EXPECT} ok $<TARGET_FILE:semfuse> preview --sequence ${CMAKE_CURRENT_BINARY_DIR}/cli-sim --frame 4
         --out ${CMAKE_CURRENT_BINARY_DIR}/cli-preview)
set_tests_properties(cli.preview PROPERTIES FIXTURES_REQUIRED cli_sim PASS_REGULAR_EXPRESSION "os0-128_range_labels.png")
add_test(NAME cli.export_kitti COMMAND ${CLI_EXPECT} ok $<TARGET_FILE:semfuse> export-kitti --sequence ${CMAKE_CURRENT_BINARY_DIR}/cli-sim
         --out ${CMAKE_CURRENT_BINARY_DIR}/cli-kitti)
set_tests_properties(cli.export_kitti PROPERTIES FIXTURES_REQUIRED cli_sim FIXTURES_SETUP cli_kitti
                     PASS_REGULAR_EXPRESSION "exported 5 scans")
add_test(NAME cli.info_exported_labels COMMAND ${CLI_EXPECT} ok $<TARGET_FILE:semfuse> info ${CMAKE_CURRENT_BINARY_DIR}/cli-kitti/sequences/00/labels/000004.label)
set_tests_properties(cli.info_exported_labels PROPERTIES FIXTURES_REQUIRED cli_kitti
                     PASS_REGULAR_EXPRESSION "semfuse15 labels in SemanticKITTI layout.*building")
add_test(NAME cli.simulate_bad_world COMMAND ${CLI_EXPECT} fail $<TARGET_FILE:semfuse> simulate --world ${CMAKE_CURRENT_SOURCE_DIR}/data/bad_world.yaml --out ${CMAKE_CURRENT_BINARY_DIR}/cli-bad)
set_tests_properties(cli.simulate_bad_world PROPERTIES PASS_REGULAR_EXPRESSION "field 'trees' is not a world setting")
# Fusion of one scan of the short flight: the three modes' table and every output file.
add_test(NAME cli.fuse COMMAND ${CLI_EXPECT} ok $<TARGET_FILE:semfuse> fuse --sequence ${CMAKE_CURRENT_BINARY_DIR}/cli-sim --scan 3 --history 2
         --out ${CMAKE_CURRENT_BINARY_DIR}/cli-fuse)
set_tests_properties(cli.fuse PROPERTIES FIXTURES_REQUIRED cli_sim FIXTURES_SETUP cli_fuse
                     PASS_REGULAR_EXPRESSION "\\| fused \\|.*scan_000003_fused.ply.*rgb_top_[0-9]+_fused.npz.*_fused_overlay.jpg.*fusion.json")
add_test(NAME cli.info_fused_cloud COMMAND ${CLI_EXPECT} ok $<TARGET_FILE:semfuse> info ${CMAKE_CURRENT_BINARY_DIR}/cli-fuse/scan_000003_fused.ply)
set_tests_properties(cli.info_fused_cloud PROPERTIES FIXTURES_REQUIRED cli_fuse PASS_REGULAR_EXPRESSION "class probabilities: 15 per point")
add_test(NAME cli.fuse_scan_out_of_range COMMAND ${CLI_EXPECT} fail $<TARGET_FILE:semfuse> fuse --sequence ${CMAKE_CURRENT_BINARY_DIR}/cli-sim --scan 99
         --out ${CMAKE_CURRENT_BINARY_DIR}/cli-fuse-bad)
set_tests_properties(cli.fuse_scan_out_of_range PROPERTIES FIXTURES_REQUIRED cli_sim PASS_REGULAR_EXPRESSION "--scan 99: the sequence has 5 scans")
# The evaluation of the short flight: every table, the charts and the map.
add_test(NAME cli.eval COMMAND ${CLI_EXPECT} ok $<TARGET_FILE:semfuse> eval --sequence ${CMAKE_CURRENT_BINARY_DIR}/cli-sim --out ${CMAKE_CURRENT_BINARY_DIR}/cli-eval)
set_tests_properties(cli.eval PROPERTIES FIXTURES_REQUIRED cli_sim FIXTURES_SETUP cli_eval
                     PASS_REGULAR_EXPRESSION "Point-wise IoU.*Point-vs-map IoU.*Voxel-wise IoU.*Coverage.*iou_point_vs_map.png.*map.sfmap.*map.ply")
add_test(NAME cli.info_map_ply COMMAND ${CLI_EXPECT} ok $<TARGET_FILE:semfuse> info ${CMAKE_CURRENT_BINARY_DIR}/cli-eval/map.ply)
set_tests_properties(cli.info_map_ply PROPERTIES FIXTURES_REQUIRED cli_eval PASS_REGULAR_EXPRESSION "PLY point cloud")
# The LiDAR input statistics of the short flight (adapted normalisation).
add_test(NAME cli.lidar_stats COMMAND ${CLI_EXPECT} ok $<TARGET_FILE:semfuse> lidar-stats --sequence ${CMAKE_CURRENT_BINARY_DIR}/cli-sim --every 1
         --out ${CMAKE_CURRENT_BINARY_DIR}/cli-lidar-stats.yaml)
set_tests_properties(cli.lidar_stats PROPERTIES FIXTURES_REQUIRED cli_sim
                     PASS_REGULAR_EXPRESSION "from 5 scans.*256x64.*name: z, mean: -?[0-9.]+, std: [0-9.]+")
# The LiDAR network in tiny sizes: simulated data, training, resume, evaluation with the
# adapted normalisation, one scan through the network, TorchScript, bad input.
set(LIDAR_DIR ${CMAKE_CURRENT_BINARY_DIR}/cli-lidar)
add_test(NAME cli.lidar_data COMMAND ${CMAKE_COMMAND} -E env SEMFUSE=$<TARGET_FILE:semfuse>
         bash ${PROJECT_SOURCE_DIR}/scripts/make-lidar-data.sh ${LIDAR_DIR} tiny)
set_tests_properties(cli.lidar_data PROPERTIES FIXTURES_SETUP cli_lidar_data PASS_REGULAR_EXPRESSION "ready")
add_test(NAME cli.train COMMAND ${CLI_EXPECT} ok $<TARGET_FILE:semfuse> train --config ${CMAKE_CURRENT_SOURCE_DIR}/data/train_tiny.yaml --out run --epochs 1)
set_tests_properties(cli.train PROPERTIES WORKING_DIRECTORY ${LIDAR_DIR} FIXTURES_REQUIRED cli_lidar_data
                     FIXTURES_SETUP cli_train RESOURCE_LOCK lidar_run
                     PASS_REGULAR_EXPRESSION "training SalsaNext width 0.25 on 25 scans.*Validation \\(best.pt\\), point-wise IoU")
add_test(NAME cli.train_resume COMMAND ${CLI_EXPECT} ok $<TARGET_FILE:semfuse> train --config ${CMAKE_CURRENT_SOURCE_DIR}/data/train_tiny.yaml --out run --resume)
set_tests_properties(cli.train_resume PROPERTIES WORKING_DIRECTORY ${LIDAR_DIR} FIXTURES_REQUIRED cli_train
                     RESOURCE_LOCK lidar_run PASS_REGULAR_EXPRESSION "resuming run/last.pt after epoch 1.*epoch 2/2")
add_test(NAME cli.eval_lidar_adapted COMMAND ${CLI_EXPECT} ok $<TARGET_FILE:semfuse> eval-lidar --model run/best.pt --data flights/campus-1
         --norm os0_norm.yaml --out eval-adapted)
set_tests_properties(cli.eval_lidar_adapted PROPERTIES WORKING_DIRECTORY ${LIDAR_DIR} FIXTURES_REQUIRED cli_train
                     PASS_REGULAR_EXPRESSION "on 10 scans of os0-128, input 512x64 \\(beam table\\).*\\*\\*mean\\*\\*")
# AdaBN on the target flight's scans (their labels unread), with the adapted input statistics.
add_test(NAME cli.adapt_bn COMMAND ${CLI_EXPECT} ok $<TARGET_FILE:semfuse> adapt-bn --model run/best.pt --norm os0_norm.yaml
         --data flights/campus-1 --every 2 --out run/adapted.pt)
set_tests_properties(cli.adapt_bn PROPERTIES WORKING_DIRECTORY ${LIDAR_DIR} FIXTURES_REQUIRED cli_train
                     PASS_REGULAR_EXPRESSION "from 5 unlabelled scans of os0-128.*42 BatchNorm layers adapted.*wrote run/adapted.pt")
add_test(NAME cli.adapt_bn_onto_itself COMMAND ${CLI_EXPECT} fail $<TARGET_FILE:semfuse> adapt-bn --model run/best.pt
         --data flights/campus-1 --out ./run/best.pt)
set_tests_properties(cli.adapt_bn_onto_itself PROPERTIES WORKING_DIRECTORY ${LIDAR_DIR} FIXTURES_REQUIRED cli_train
                     PASS_REGULAR_EXPRESSION "run/best.pt: is the model itself")
# Temperature scaling on a labelled flight the network was not trained on; a given
# temperature; neither or both.
add_test(NAME cli.calibrate_lidar COMMAND ${CLI_EXPECT} ok $<TARGET_FILE:semfuse> calibrate-lidar --model run/best.pt
         --data flights/disaster-1 --every 2 --max-samples 20000 --out run/calibrated.pt)
set_tests_properties(cli.calibrate_lidar PROPERTIES WORKING_DIRECTORY ${LIDAR_DIR} FIXTURES_REQUIRED cli_train
                     PASS_REGULAR_EXPRESSION "temperature from 5 labelled scans of os0-128.*temperature [0-9.]+ from [0-9]+ labelled points.*NLL [0-9.]+ -> [0-9.]+ nats.*wrote run/calibrated.pt")
add_test(NAME cli.calibrate_lidar_given COMMAND ${CLI_EXPECT} ok $<TARGET_FILE:semfuse> calibrate-lidar --model run/best.pt
         --temperature 1.5 --out run/t15.pt)
set_tests_properties(cli.calibrate_lidar_given PROPERTIES WORKING_DIRECTORY ${LIDAR_DIR} FIXTURES_REQUIRED cli_train
                     PASS_REGULAR_EXPRESSION "temperature 1.5 \\(given\\); wrote run/t15.pt")
add_test(NAME cli.calibrate_lidar_no_data COMMAND ${CLI_EXPECT} fail $<TARGET_FILE:semfuse> calibrate-lidar --model run/best.pt --out run/t.pt)
set_tests_properties(cli.calibrate_lidar_no_data PROPERTIES WORKING_DIRECTORY ${LIDAR_DIR} FIXTURES_REQUIRED cli_train
                     PASS_REGULAR_EXPRESSION "no scans to fit the temperature on \\(--data\\), and no --temperature")
add_test(NAME cli.calibrate_lidar_onto_itself COMMAND ${CLI_EXPECT} fail $<TARGET_FILE:semfuse> calibrate-lidar --model run/best.pt
         --temperature 2 --out ./run/best.pt)
set_tests_properties(cli.calibrate_lidar_onto_itself PROPERTIES WORKING_DIRECTORY ${LIDAR_DIR} FIXTURES_REQUIRED cli_train
                     PASS_REGULAR_EXPRESSION "run/best.pt: is the model itself: the calibrated network goes to another file")
add_test(NAME cli.calibrate_lidar_both COMMAND ${CLI_EXPECT} fail $<TARGET_FILE:semfuse> calibrate-lidar --model run/best.pt
         --data flights/disaster-1 --temperature 2 --out run/t.pt)
set_tests_properties(cli.calibrate_lidar_both PROPERTIES WORKING_DIRECTORY ${LIDAR_DIR} FIXTURES_REQUIRED cli_train
                     PASS_REGULAR_EXPRESSION "or a temperature, not both")
add_test(NAME cli.segment COMMAND ${CLI_EXPECT} ok $<TARGET_FILE:semfuse> segment --model run/best.pt --sequence flights/disaster-1 --scan 3 --knn --out seg)
set_tests_properties(cli.segment PROPERTIES WORKING_DIRECTORY ${LIDAR_DIR} FIXTURES_REQUIRED cli_train
                     PASS_REGULAR_EXPRESSION "os0-128-3: [0-9]+ points.*predicted classes:.*os0-128-3_pred.png")
add_test(NAME cli.export_torchscript COMMAND ${CLI_EXPECT} ok $<TARGET_FILE:semfuse> export-torchscript --model run/best.pt --out run/model.ts)
set_tests_properties(cli.export_torchscript PROPERTIES WORKING_DIRECTORY ${LIDAR_DIR} FIXTURES_REQUIRED cli_train
                     FIXTURES_SETUP cli_ts PASS_REGULAR_EXPRESSION "wrote run/model.ts")
add_test(NAME cli.segment_torchscript COMMAND ${CLI_EXPECT} ok $<TARGET_FILE:semfuse> segment --model run/model.ts --sequence flights/campus-1 --scan 2
         --views 4 --out seg-ts)
set_tests_properties(cli.segment_torchscript PROPERTIES WORKING_DIRECTORY ${LIDAR_DIR} FIXTURES_REQUIRED cli_ts
                     PASS_REGULAR_EXPRESSION "predicted classes:")
add_test(NAME cli.train_bad_key COMMAND ${CLI_EXPECT} fail $<TARGET_FILE:semfuse> train --config ${CMAKE_CURRENT_SOURCE_DIR}/data/train_bad_key.yaml --out bad)
set_tests_properties(cli.train_bad_key PROPERTIES WORKING_DIRECTORY ${LIDAR_DIR} FIXTURES_REQUIRED cli_lidar_data
                     PASS_REGULAR_EXPRESSION "train_bad_key.yaml: 'optimiser': not a setting here")
# ctest runs tests side by side: one LibTorch thread each keeps them from stalling each other.
set_tests_properties(cli.train cli.train_resume cli.eval_lidar_adapted cli.adapt_bn cli.calibrate_lidar cli.segment cli.export_torchscript
                     cli.segment_torchscript PROPERTIES ENVIRONMENT SEMFUSE_TORCH_THREADS=1)
add_test(NAME cli.segment_bad_views COMMAND ${CLI_EXPECT} fail $<TARGET_FILE:semfuse> segment --model run/best.pt --sequence flights/campus-1
         --views 3 --out seg-bad)
set_tests_properties(cli.segment_bad_views PROPERTIES PASS_REGULAR_EXPRESSION "--views: 3 not in \\{1,2,4\\}")
add_test(NAME cli.segment_bad_model COMMAND ${CLI_EXPECT} fail $<TARGET_FILE:semfuse> segment --model ${CMAKE_CURRENT_SOURCE_DIR}/data/train_tiny.yaml
         --sequence flights/campus-1 --out seg-bad)
set_tests_properties(cli.segment_bad_model PROPERTIES WORKING_DIRECTORY ${LIDAR_DIR} FIXTURES_REQUIRED cli_lidar_data
                     PASS_REGULAR_EXPRESSION "train_tiny.yaml: not a readable LibTorch archive")
# The online pipeline on the short flight: timing table, evaluation, outputs, the report and
# every file it references; a bad config and a broken manifest.
add_test(NAME cli.run COMMAND ${CLI_EXPECT} ok $<TARGET_FILE:semfuse> run --sequence ${CMAKE_CURRENT_BINARY_DIR}/cli-sim --out ${CMAKE_CURRENT_BINARY_DIR}/cli-run
         --playback fast --clouds-every 2 --images-every 2)
set_tests_properties(cli.run PROPERTIES FIXTURES_REQUIRED cli_sim FIXTURES_SETUP cli_run
                     PASS_REGULAR_EXPRESSION "\\| cloud fusion \\| 5 \\| 5 \\| 0 \\|.*whole process.*point-wise mIoU, fused, camera FoV.*voxel-wise mIoU.*report: .*cli-run/report/index.html")
add_test(NAME cli.info_maps COMMAND ${CLI_EXPECT} ok $<TARGET_FILE:semfuse> info ${CMAKE_CURRENT_BINARY_DIR}/cli-run/map.sfmap ${CMAKE_CURRENT_BINARY_DIR}/cli-run/map_compact.sfmap)
set_tests_properties(cli.info_maps PROPERTIES FIXTURES_REQUIRED cli_run PASS_REGULAR_EXPRESSION
  "map.sfmap: semantic map, full state \\(resumable\\), [0-9]+ voxels of 0.25 m, 15 classes, [0-9.]+ B a voxel, checksum ok.*horizon 10 scans.*map_compact.sfmap: semantic map, compact form \\(distribution only\\), [0-9]+ voxels of 0.25 m, 15 classes, 40.[0-9] B a voxel, checksum ok.*voxels by class: ")
add_test(NAME cli.run_report_files COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/check_report.sh ${CMAKE_CURRENT_BINARY_DIR}/cli-run/report/index.html)
set_tests_properties(cli.run_report_files PROPERTIES FIXTURES_REQUIRED cli_run PASS_REGULAR_EXPRESSION "files that .* references exist")
add_test(NAME cli.run_bad_config COMMAND ${CLI_EXPECT} fail $<TARGET_FILE:semfuse> run --sequence ${CMAKE_CURRENT_BINARY_DIR}/cli-sim --out ${CMAKE_CURRENT_BINARY_DIR}/cli-run-bad
         --config ${CMAKE_CURRENT_SOURCE_DIR}/data/pipeline_bad_key.yaml)
set_tests_properties(cli.run_bad_config PROPERTIES FIXTURES_REQUIRED cli_sim
                     PASS_REGULAR_EXPRESSION "pipeline_bad_key.yaml: 'sync.max_age_s': not a setting here")
add_test(NAME cli.run_broken_manifest COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/broken_manifest.sh $<TARGET_FILE:semfuse>
         ${CMAKE_CURRENT_BINARY_DIR}/cli-sim ${CMAKE_CURRENT_BINARY_DIR}/cli-run-broken)
set_tests_properties(cli.run_broken_manifest PROPERTIES FIXTURES_REQUIRED cli_sim
                     PASS_REGULAR_EXPRESSION "sequence.yaml: field 'lidars.0..width' missing.*exit status 1")
# A short soak: a live-simulated flight in real time through the pipeline with the committed
# LiDAR network, with every fault injected; it exits non-zero if one is not counted. RUN_SERIAL:
# real-time playback measures nothing useful with other tests on the cores.
add_test(NAME cli.soak COMMAND ${CLI_EXPECT} ok $<TARGET_FILE:semfuse> soak --duration 12 --sample-every 3
         --out ${CMAKE_CURRENT_BINARY_DIR}/cli-soak)
set_tests_properties(cli.soak PROPERTIES WORKING_DIRECTORY ${PROJECT_SOURCE_DIR} RUN_SERIAL TRUE PASS_REGULAR_EXPRESSION
  "soak: 120 scans, 3 cameras; real-time playback.*LiDAR: network models/lidar/labelprop_os0/last.ts; faults on.*soak: [0-9.]+ min, [0-9]+/120 scans; RSS [0-9]+ MiB; map [1-9][0-9]* voxels.*whole process.*fault camera-outage at 3.0 s: injected [1-9].*fault camera-outage at 6.0 s: injected [1-9].*fault out-of-order at 4.8 s: injected 20, expected 20, counted 20.*fault nan-returns at 7.2 s: injected [1-9][0-9]*, expected.*soak record: .*cli-soak/soak.md")
add_test(NAME cli.soak_too_short COMMAND ${CLI_EXPECT} fail $<TARGET_FILE:semfuse> soak --duration 5 --out ${CMAKE_CURRENT_BINARY_DIR}/cli-soak-bad)
set_tests_properties(cli.soak_too_short PROPERTIES PASS_REGULAR_EXPRESSION "soak: the duration must be at least 10 s")
# The flight as a ROS 2 bag: export-bag, the pipeline from the bag recording its outputs,
# both files read by the independent tools, and broken bags.
set(CLI_BAG ${CMAKE_CURRENT_BINARY_DIR}/cli-bag)
add_test(NAME cli.export_bag COMMAND ${CLI_EXPECT} ok $<TARGET_FILE:semfuse> export-bag --sequence ${CMAKE_CURRENT_BINARY_DIR}/cli-sim --out ${CLI_BAG}/sim.mcap)
set_tests_properties(cli.export_bag PROPERTIES FIXTURES_REQUIRED cli_sim FIXTURES_SETUP cli_bag
                     PASS_REGULAR_EXPRESSION "wrote [0-9]+ messages.*topic mapping: .*sim.topics.yaml")
add_test(NAME cli.info_bag COMMAND ${CLI_EXPECT} ok $<TARGET_FILE:semfuse> info ${CLI_BAG}/sim.mcap)
set_tests_properties(cli.info_bag PROPERTIES FIXTURES_REQUIRED cli_bag
                     PASS_REGULAR_EXPRESSION "MCAP bag, [0-9]+ messages on 17 topics.*/os0-128/points: sensor_msgs/msg/PointCloud2, 5 messages, 10.0 Hz")
add_test(NAME cli.run_bag COMMAND ${CLI_EXPECT} ok $<TARGET_FILE:semfuse> run --bag ${CLI_BAG}/sim.mcap --out ${CLI_BAG}/run --playback fast --record ${CLI_BAG}/out.mcap
         --record-log-probs)
set_tests_properties(cli.run_bag PROPERTIES FIXTURES_REQUIRED cli_bag FIXTURES_SETUP cli_bag_run
                     PASS_REGULAR_EXPRESSION "sim.mcap, 5 scans of os0-128, 3 cameras.*recorded [0-9]+ messages in .*out.mcap.*point-wise mIoU, fused, camera FoV")
add_test(NAME cli.bad_bags COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/bad_bags.sh $<TARGET_FILE:semfuse> ${CLI_BAG}/sim.mcap
         ${CLI_BAG}/sim.topics.yaml ${CLI_BAG}/bad)
set_tests_properties(cli.bad_bags PROPERTIES FIXTURES_REQUIRED cli_bag PASS_REGULAR_EXPRESSION
  "truncated: exit 1: .*truncated.mcap: no footer and trailing magic: the file is truncated.*\nbad_crc: exit 1: .*crc.mcap: record Chunk .* CRC mismatch.*\nmissing_topic: exit 1: .*sim.mcap: no topic '/os0-128/nope' \\(there are: /tf_static, /odom, /os0-128/points.*\nwrong_schema: exit 1: .*topic '/rgb_top/camera_info': schema 'sensor_msgs/msg/CameraInfo' is not sensor_msgs/msg/PointCloud2.*\ngood bag untouched")
if(SEMFUSE_NODE)
  add_test(NAME cli.mcap_node_export COMMAND ${CLI_EXPECT} ok ${SEMFUSE_NODE} ${CMAKE_CURRENT_SOURCE_DIR}/mcap_node/check.mjs ${CLI_BAG}/sim.mcap)
  set_tests_properties(cli.mcap_node_export PROPERTIES FIXTURES_REQUIRED cli_bag
                       PASS_REGULAR_EXPRESSION "\"/os0-128/points\":{\"count\":5,\"schema\":\"sensor_msgs/msg/PointCloud2\"")
  add_test(NAME cli.mcap_node_record COMMAND ${CLI_EXPECT} ok ${SEMFUSE_NODE} ${CMAKE_CURRENT_SOURCE_DIR}/mcap_node/check.mjs ${CLI_BAG}/out.mcap)
  set_tests_properties(cli.mcap_node_record PROPERTIES FIXTURES_REQUIRED cli_bag_run
                       PASS_REGULAR_EXPRESSION "\"/semfuse/cloud\":{\"count\":5.*logp_vegetation.*\"/semfuse/map\":{\"count\":1")
endif()
# `semfuse demo` (what `make demo` runs) on a short flight: simulation, the network, the report.
add_test(NAME cli.demo COMMAND ${CLI_EXPECT} ok $<TARGET_FILE:semfuse> demo --out ${CMAKE_CURRENT_BINARY_DIR}/cli-demo --flight-duration 0.6
         --lidar-model ${PROJECT_SOURCE_DIR}/models/lidar/source_hdl64/best.pt)
set_tests_properties(cli.demo PROPERTIES FIXTURES_SETUP cli_demo ENVIRONMENT SEMFUSE_TORCH_THREADS=1
                     PASS_REGULAR_EXPRESSION "(simulated 6 scans|using the cached simulation).*LiDAR: network .*best.pt.*LiDAR output.*report: .*cli-demo/run/report/index.html")
add_test(NAME cli.demo_bag COMMAND ${CLI_EXPECT} ok $<TARGET_FILE:semfuse> demo --out ${CMAKE_CURRENT_BINARY_DIR}/cli-demo --flight-duration 0.6 --bag
         --lidar-model none --playback fast --clouds-every 0 --images-every 0)
set_tests_properties(cli.demo_bag PROPERTIES FIXTURES_REQUIRED cli_demo
                     PASS_REGULAR_EXPRESSION "using the cached simulation.*(export-bag: .*campus-0.6s.mcap|using the cached bag).*semfuse demo: .*campus-0.6s.mcap, 6 scans of os0-128.*point-wise mIoU, fused, camera FoV")
add_test(NAME cli.demo_report_files COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/check_report.sh ${CMAKE_CURRENT_BINARY_DIR}/cli-demo/run/report/index.html)
set_tests_properties(cli.demo_report_files PROPERTIES FIXTURES_REQUIRED cli_demo PASS_REGULAR_EXPRESSION "files that .* references exist")
# The 3D viewer: `semfuse view` of a run folder, a map, a cloud and bad input; then the browser
# test (headless chromium) on the demo report's view and on a cloud's.
set(CLI_DEMO_RUN ${CMAKE_CURRENT_BINARY_DIR}/cli-demo/run)
add_test(NAME cli.view_run COMMAND ${CLI_EXPECT} ok $<TARGET_FILE:semfuse> view ${CLI_DEMO_RUN} --out ${CMAKE_CURRENT_BINARY_DIR}/cli-view-run)
set_tests_properties(cli.view_run PROPERTIES FIXTURES_REQUIRED cli_demo PASS_REGULAR_EXPRESSION "open .*cli-view-run/index.html \\([0-9]+ files\\)")
add_test(NAME cli.view_map COMMAND ${CLI_EXPECT} ok $<TARGET_FILE:semfuse> view ${CLI_DEMO_RUN}/map_compact.sfmap --out ${CMAKE_CURRENT_BINARY_DIR}/cli-view-map)
set_tests_properties(cli.view_map PROPERTIES FIXTURES_REQUIRED cli_demo PASS_REGULAR_EXPRESSION "open .*cli-view-map/index.html \\(6 files\\)")
add_test(NAME cli.view_ply COMMAND ${CLI_EXPECT} ok $<TARGET_FILE:semfuse> view ${CLI_DEMO_RUN}/clouds/scan_000000_fused.ply --out ${CMAKE_CURRENT_BINARY_DIR}/cli-view-ply)
set_tests_properties(cli.view_ply PROPERTIES FIXTURES_REQUIRED cli_demo FIXTURES_SETUP cli_view_ply PASS_REGULAR_EXPRESSION "open .*cli-view-ply/index.html")
add_test(NAME cli.view_missing COMMAND ${CLI_EXPECT} fail $<TARGET_FILE:semfuse> view ${CMAKE_CURRENT_BINARY_DIR}/no-such-run --out ${CMAKE_CURRENT_BINARY_DIR}/cli-view-missing)
set_tests_properties(cli.view_missing PROPERTIES PASS_REGULAR_EXPRESSION "no-such-run: no such file or folder")
add_test(NAME cli.view_not_a_scene COMMAND ${CLI_EXPECT} fail $<TARGET_FILE:semfuse> view ${SEMFUSE_CONFIG_DIR}/labels/semfuse15.yaml --out ${CMAKE_CURRENT_BINARY_DIR}/cli-view-yaml)
set_tests_properties(cli.view_not_a_scene PROPERTIES PASS_REGULAR_EXPRESSION "semfuse15.yaml is neither a map \\(.sfmap\\) nor a cloud")
set(cli_demo_readers cli.demo_report_files cli.view_run cli.view_map cli.view_ply)
find_program(SEMFUSE_CHROMIUM chromium)
if(SEMFUSE_NODE AND SEMFUSE_CHROMIUM AND EXISTS ${PROJECT_SOURCE_DIR}/viewer/node_modules/playwright-core)
  add_test(NAME browser.viewer_demo_report COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/browser/check_viewer.sh $<TARGET_FILE:semfuse>
           ${CLI_DEMO_RUN}/report/viewer ${CLI_DEMO_RUN}/map_compact.sfmap)
  add_test(NAME browser.viewer_cloud COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/browser/check_viewer.sh $<TARGET_FILE:semfuse>
           ${CMAKE_CURRENT_BINARY_DIR}/cli-view-ply)
  set_tests_properties(browser.viewer_demo_report PROPERTIES FIXTURES_REQUIRED cli_demo ENVIRONMENT CHROMIUM=${SEMFUSE_CHROMIUM}
                       PASS_REGULAR_EXPRESSION "viewer checks passed" FAIL_REGULAR_EXPRESSION "FAIL")
  set_tests_properties(browser.viewer_cloud PROPERTIES FIXTURES_REQUIRED cli_view_ply ENVIRONMENT CHROMIUM=${SEMFUSE_CHROMIUM}
                       PASS_REGULAR_EXPRESSION "viewer checks passed" FAIL_REGULAR_EXPRESSION "FAIL")
  list(APPEND cli_demo_readers browser.viewer_demo_report)
else()
  message(WARNING "node, chromium or viewer/node_modules/playwright-core missing (make deps installs them): "
                  "the viewer's browser tests are not run")
endif()
# The bag demo writes the same run folder: after everything that reads the first one.
set_tests_properties(cli.demo_bag PROPERTIES DEPENDS "${cli_demo_readers}")
# Label propagation on the short flight: pseudo-labels from the camera-only map as a dataset.
add_test(NAME cli.labelprop COMMAND ${CLI_EXPECT} ok $<TARGET_FILE:semfuse> labelprop --sequence ${CMAKE_CURRENT_BINARY_DIR}/cli-sim --out ${CMAKE_CURRENT_BINARY_DIR}/cli-labelprop)
set_tests_properties(cli.labelprop PROPERTIES FIXTURES_REQUIRED cli_sim
                     PASS_REGULAR_EXPRESSION "5 scans written of 5 fused.*accuracy of the labels given: [0-9.]+ %.*cli-labelprop/sequences/00")
add_test(NAME cli.labelprop_bad_source COMMAND ${CLI_EXPECT} fail $<TARGET_FILE:semfuse> labelprop --sequence ${CMAKE_CURRENT_BINARY_DIR}/cli-sim --out ${CMAKE_CURRENT_BINARY_DIR}/cli-labelprop-bad --source fused-map)
set_tests_properties(cli.labelprop_bad_source PROPERTIES FIXTURES_REQUIRED cli_sim PASS_REGULAR_EXPRESSION "fused-map needs --lidar-model")
# Real networks on real data (skipped where ../shared is absent).
add_test(NAME cli.real_data COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/cli/real_data.sh $<TARGET_FILE:semfuse> ${CMAKE_CURRENT_BINARY_DIR}/cli-real ${SEMFUSE_SHARED_DIR}
         WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
set_tests_properties(cli.real_data PROPERTIES SKIP_RETURN_CODE 77 PASS_REGULAR_EXPRESSION "kitti-frame, thermal-detect, segment and kitti-labelprop ok")
add_test(NAME cli.kitti_frame_missing COMMAND ${CLI_EXPECT} fail $<TARGET_FILE:semfuse> kitti-frame --kitti ${CMAKE_CURRENT_BINARY_DIR}/no-such-kitti --out ${CMAKE_CURRENT_BINARY_DIR}/cli-kitti-missing)
set_tests_properties(cli.kitti_frame_missing PROPERTIES PASS_REGULAR_EXPRESSION "no-such-kitti/image_2/000008.png: no such image")
# The label-propagation ablation (Tables 4-6) end to end on tiny data, and its resume.
add_test(NAME cli.experiment_labelprop_quick
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/cli/experiment_quick.sh $<TARGET_FILE:semfuse>
                 ${PROJECT_SOURCE_DIR}/models/lidar/source_hdl64/best.pt ${CMAKE_CURRENT_BINARY_DIR}/cli-experiment
                 ${SEMFUSE_CONFIG_DIR}/experiments/labelprop.yaml)
# No COST to start it first: it trains on two threads, and beside the other tests it took 256 s
# instead of 127 and the whole ctest 323 s instead of 297 (docs/testing.md).
set_tests_properties(cli.experiment_labelprop_quick PROPERTIES PASS_REGULAR_EXPRESSION "resumed run identical" TIMEOUT 900)
add_test(NAME cli.experiment_bad_arm COMMAND ${CLI_EXPECT} fail $<TARGET_FILE:semfuse> experiment labelprop --quick --arms camera-map,no-such-arm
                                                --config ${SEMFUSE_CONFIG_DIR}/experiments/labelprop.yaml
                                                --out ${CMAKE_CURRENT_BINARY_DIR}/cli-experiment-bad)
set_tests_properties(cli.experiment_bad_arm PROPERTIES PASS_REGULAR_EXPRESSION "--arms: unknown arm 'no-such-arm' \\(one of source, ")
add_test(NAME cli.experiment_bad_repeats COMMAND ${CLI_EXPECT} fail $<TARGET_FILE:semfuse> experiment labelprop --quick --repeats 0
                                                    --config ${SEMFUSE_CONFIG_DIR}/experiments/labelprop.yaml
                                                    --out ${CMAKE_CURRENT_BINARY_DIR}/cli-experiment-bad)
set_tests_properties(cli.experiment_bad_repeats PROPERTIES PASS_REGULAR_EXPRESSION "--repeats: Value 0 not in range 1 to 100")

# The Python module's pytest suite on the short simulated flight and its bag.
if(TARGET semfuse_python)
  add_test(NAME python.pytest COMMAND ${Python3_EXECUTABLE} -m pytest -ra -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR}/python)
  set_tests_properties(python.pytest PROPERTIES FIXTURES_REQUIRED "cli_sim;cli_bag"
                       ENVIRONMENT "PYTHONPATH=${CMAKE_BINARY_DIR}/python;SEMFUSE_TEST_SEQUENCE=${CMAKE_CURRENT_BINARY_DIR}/cli-sim;SEMFUSE_TEST_BAG=${CMAKE_CURRENT_BINARY_DIR}/cli-bag/sim.mcap;SEMFUSE_SHARED_DATA=${SEMFUSE_SHARED_DIR}/data"
                       PASS_REGULAR_EXPRESSION "[0-9]+ passed" FAIL_REGULAR_EXPRESSION "[0-9]+ (failed|error)")
  # The examples and the overhead benchmark, small, so that they keep working.
  set(py_env "PYTHONPATH=${CMAKE_BINARY_DIR}/python")
  set(CLI_SIM ${CMAKE_CURRENT_BINARY_DIR}/cli-sim)
  add_test(NAME python.example_fuse_and_map COMMAND ${CLI_EXPECT} ok ${Python3_EXECUTABLE} ${PROJECT_SOURCE_DIR}/examples/fuse_and_map.py
           ${CLI_SIM} ${CMAKE_CURRENT_BINARY_DIR}/py-example.sfmap)
  add_test(NAME python.example_run_pipeline COMMAND ${CLI_EXPECT} ok ${Python3_EXECUTABLE} ${PROJECT_SOURCE_DIR}/examples/run_pipeline.py
           ${CLI_SIM} ${CMAKE_CURRENT_BINARY_DIR}/py-example-run)
  add_test(NAME python.bench_overhead COMMAND ${CLI_EXPECT} ok ${Python3_EXECUTABLE} ${PROJECT_SOURCE_DIR}/bench/bench_python.py ${CLI_SIM} --scans 3 --rounds 1)
  set_tests_properties(python.example_fuse_and_map PROPERTIES FIXTURES_REQUIRED cli_sim ENVIRONMENT ${py_env}
                       PASS_REGULAR_EXPRESSION "disaster-flight-2-2: [0-9]+ voxels.*saved .*py-example.sfmap")
  set_tests_properties(python.example_run_pipeline PROPERTIES FIXTURES_REQUIRED cli_sim ENVIRONMENT ${py_env}
                       PASS_REGULAR_EXPRESSION "pipeline 5/5.*map: [0-9]+ voxels.*point-wise.*3D view: .*py-example-run/view/index.html")
  set_tests_properties(python.bench_overhead PROPERTIES FIXTURES_REQUIRED cli_sim ENVIRONMENT ${py_env}
                       PASS_REGULAR_EXPRESSION "C\\+\\+ +median .*Python / C\\+\\+ +[0-9.]+")
  if(EXISTS ${SEMFUSE_SHARED_DIR}/data/semantickitti_seq01)
    add_test(NAME python.example_real_scans COMMAND ${CLI_EXPECT} ok ${Python3_EXECUTABLE} ${PROJECT_SOURCE_DIR}/examples/real_scans.py ${SEMFUSE_SHARED_DIR}/data)
    set_tests_properties(python.example_real_scans PROPERTIES ENVIRONMENT ${py_env}
                         PASS_REGULAR_EXPRESSION "SemanticKITTI: [0-9]+ points.*pcap: [0-9]+ frames")
  endif()
endif()

# Every command-line and Python test fails on an unexpected exit status (cli/expect_status.sh), whatever
# it printed.
get_property(semfuse_all_tests DIRECTORY PROPERTY TESTS)
foreach(t ${semfuse_all_tests})
  if(t MATCHES "^(cli|python)\\.")
    set_property(TEST ${t} APPEND PROPERTY FAIL_REGULAR_EXPRESSION "UNEXPECTED EXIT STATUS")
  endif()
endforeach()

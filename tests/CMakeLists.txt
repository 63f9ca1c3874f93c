find_package(GTest REQUIRED)
find_package(orocos_kdl REQUIRED)  # test-only oracle
include(GoogleTest)

function(vsfc_test_target name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE vsfc_core GTest::gtest GTest::gtest_main)
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_compile_options(${name} PRIVATE ${VSFC_WARNINGS})
  target_compile_definitions(${name} PRIVATE
    VSFC_SOURCE_DIR="${PROJECT_SOURCE_DIR}" VSFC_BIN="$<TARGET_FILE:vsfc>")
endfunction()
function(vsfc_test name)
  vsfc_test_target(${name} ${ARGN})
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60)
endfunction()

vsfc_test(test_dynamics
  dynamics/published_test.cpp
  dynamics/identities_test.cpp
  dynamics/planar_test.cpp
  dynamics/sincos_test.cpp)
vsfc_test(test_kdl dynamics/kdl_test.cpp)
target_include_directories(test_kdl SYSTEM PRIVATE ${orocos_kdl_INCLUDE_DIRS})
target_link_libraries(test_kdl PRIVATE ${orocos_kdl_LIBRARIES})
vsfc_test(test_model model/urdf_test.cpp model/urdf_arms_test.cpp model/robot_model_test.cpp)
vsfc_test(test_io io/case_test.cpp util/svg_test.cpp io/hardening_test.cpp)
vsfc_test(test_sim sim/simulate_test.cpp sim/continuous_test.cpp sim/servo_test.cpp sim/accuracy_test.cpp)
find_package(Threads REQUIRED)
target_link_libraries(test_sim PRIVATE nlohmann_json::nlohmann_json fmt::fmt Threads::Threads)
vsfc_test(test_verify verify/verify_test.cpp verify/oracle_test.cpp
  verify/certificate_test.cpp verify/report_test.cpp)
target_link_libraries(test_verify PRIVATE nlohmann_json::nlohmann_json fmt::fmt)
# certificate_test checks internals of src/verify/ (certificate_detail.hpp).
target_include_directories(test_verify PRIVATE ${PROJECT_SOURCE_DIR}/src)
vsfc_test_target(test_cli cli/cli_test.cpp cli/run_cli_test.cpp)
# Some CLI tests run a loopback robot in real time: run them alone.
gtest_discover_tests(test_cli DISCOVERY_TIMEOUT 60 PROPERTIES RUN_SERIAL TRUE TIMEOUT 120)
add_dependencies(test_cli vsfc)
# Counts every heap allocation (malloc interposed), so it runs as its own executable.
vsfc_test(test_no_alloc dynamics/no_alloc_test.cpp sim/no_alloc_sim_test.cpp run/no_alloc_run_test.cpp
  common/alloc_counter.cpp)
target_link_libraries(test_no_alloc PRIVATE Threads::Threads)
vsfc_test(test_optimize optimize/optimize_test.cpp)
vsfc_test(test_protocol run/protocol_test.cpp fuzz/packet_fuzz.cpp)
vsfc_test(test_sensor_chain plant/sensor_chain_test.cpp common/alloc_counter.cpp)
vsfc_test(test_run_units run/safety_test.cpp run/calibration_test.cpp run/stop_sequence_test.cpp)
vsfc_test_target(test_runner run/runner_test.cpp run/bridge_test.cpp)
target_link_libraries(test_runner PRIVATE Threads::Threads)
# Loopback runs measure wall time (state timeouts): alone, not next to a busy test.
gtest_discover_tests(test_runner DISCOVERY_TIMEOUT 60 PROPERTIES RUN_SERIAL TRUE TIMEOUT 60)

# The case reader under seeded mutations of every shipped case (the libFuzzer target's contract).
vsfc_test(test_case_fuzz fuzz/case_mutation_test.cpp fuzz/case_fuzz.cpp)
# It mutates the TOML itself: toml++ directly, not through io (whose use of it is to be private).
target_link_libraries(test_case_fuzz PRIVATE tomlplusplus::tomlplusplus)

# The module layering of every #include in include/, src/ and cli/ (scripts/check-layers.py),
# and the script's own test on fake trees.
find_package(Python3 REQUIRED COMPONENTS Interpreter)
add_test(NAME LayerRules
  COMMAND ${Python3_EXECUTABLE} ${PROJECT_SOURCE_DIR}/scripts/check-layers.py --root ${PROJECT_SOURCE_DIR})
add_test(NAME LayerRulesSelfTest
  COMMAND ${Python3_EXECUTABLE} ${PROJECT_SOURCE_DIR}/scripts/test_check_layers.py)

# The controller and the plant on their own, from typed parameters (alloc_counter: step() and
# rhs() are checked for heap allocations; it counts only while a guard is armed).
vsfc_test(test_control control/controller_test.cpp control/lu6_test.cpp common/alloc_counter.cpp)
vsfc_test(test_plant plant/plant_test.cpp plant/contact_rate_test.cpp plant/torque_change_test.cpp
          common/alloc_counter.cpp)
vsfc_test(test_start_pose plant/start_pose_test.cpp)
# `vsfc pose` on the public arms and its --write; `vsfc simulate` across a joint limit.
vsfc_test_target(test_pose_cli cli/pose_cli_test.cpp)
gtest_discover_tests(test_pose_cli DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 300)
add_dependencies(test_pose_cli vsfc)

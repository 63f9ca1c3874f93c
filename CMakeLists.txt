cmake_minimum_required(VERSION 3.22)
project(vsfc VERSION 0.1.0 LANGUAGES CXX
  DESCRIPTION "Variable structure (sliding-mode) force control: design, verification, deployment")

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(VSFC_BUILD_TESTS "Build the GoogleTest suite" ON)
option(VSFC_BUILD_BENCH "Build the Google Benchmark programs" ON)
option(VSFC_BUILD_FUZZERS "Build the libFuzzer targets (clang; instruments everything with ASan/UBSan)"
       OFF)
if(VSFC_BUILD_FUZZERS)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "VSFC_BUILD_FUZZERS needs clang: CXX=clang++ cmake -DVSFC_BUILD_FUZZERS=ON")
  endif()
  # Coverage and sanitizers for every target; the fuzzer main only for the fuzz executables.
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-omit-frame-pointer -g)
  add_link_options(-fsanitize=address,undefined)
endif()

# Every dependency comes from a Debian package and its own CMake config.
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(fmt REQUIRED)
find_package(CLI11 REQUIRED)
find_package(tomlplusplus REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(urdfdom REQUIRED)
# tinyxml comes with urdfdom (liburdfdom-dev depends on it): the URDF numbers are checked in the
# XML because urdfdom silently drops elements it cannot read.
find_library(VSFC_TINYXML tinyxml REQUIRED)
find_package(SUNDIALS 6 REQUIRED)
find_package(NLopt REQUIRED)
if(TARGET NLopt::nlopt_cxx)
  set(VSFC_NLOPT NLopt::nlopt_cxx)
else()
  set(VSFC_NLOPT NLopt::nlopt)
endif()

set(VSFC_WARNINGS -Wall -Wextra -Wpedantic)

configure_file(include/vsfc/version.hpp.in ${CMAKE_CURRENT_BINARY_DIR}/generated/vsfc/version.hpp @ONLY)

add_library(vsfc_core
  src/model/robot_model.cpp
  src/model/builtin.cpp
  src/model/urdf.cpp
  src/dynamics/kinematics.cpp
  src/dynamics/dynamics.cpp
  src/util/errors.cpp
  src/io/case.cpp
  src/case/case.cpp
  src/case/assemble.cpp
  src/io/robot_section.cpp
  src/io/sim_sections.cpp
  src/io/verify_sections.cpp
  src/io/optimize_sections.cpp
  src/io/run_sections.cpp
  src/plant/plant.cpp
  src/control/controller.cpp
  src/sim/simulator.cpp
  src/sim/continuous.cpp
  src/verify/verify.cpp
  src/verify/certificate.cpp
  src/verify/check.cpp
  src/verify/report.cpp
  src/optimize/optimize.cpp
  src/optimize/report.cpp
  src/optimize/tune.cpp
  src/run/protocol.cpp
  src/run/peer.cpp
  src/run/runner.cpp
  src/run/run_config.cpp
  src/run/realtime.cpp
  src/run/port.cpp
  src/run/sim_port.cpp
  src/run/udp_port.cpp
  src/run/replay_port.cpp
  src/run/trajectory_log.cpp
  src/run/run_log.cpp
  src/run/safety.cpp
  src/run/calibration.cpp
  src/util/output.cpp
  src/sim/plot.cpp
  src/util/svg.cpp
  src/util/input.cpp
  src/io/schema.cpp
  src/io/flags.cpp
  src/util/interrupt.cpp
)
target_include_directories(vsfc_core PUBLIC
  ${CMAKE_CURRENT_SOURCE_DIR}/include ${CMAKE_CURRENT_BINARY_DIR}/generated)
target_link_libraries(vsfc_core
  PUBLIC Eigen3::Eigen fmt::fmt tomlplusplus::tomlplusplus
  PRIVATE urdfdom::urdfdom_model ${VSFC_TINYXML} SUNDIALS::cvode_shared SUNDIALS::nvecserial_shared
          SUNDIALS::sunmatrixdense_shared SUNDIALS::sunlinsoldense_shared
          nlohmann_json::nlohmann_json ${VSFC_NLOPT})
target_compile_options(vsfc_core PRIVATE ${VSFC_WARNINGS})
# Eigen checks every heap allocation against a switch the no-allocation tests turn off. The
# check costs one branch per allocation and there are none in the hot paths.
target_compile_definitions(vsfc_core PUBLIC EIGEN_RUNTIME_NO_MALLOC)

# The embedded default case of `vsfc simulate` is the paper's Fig. 4 case file itself.
file(READ ${CMAKE_CURRENT_SOURCE_DIR}/cases/paper-fig4-sign.toml VSFC_DEFAULT_CASE)
configure_file(cli/default_case.hpp.in ${CMAKE_CURRENT_BINARY_DIR}/generated/default_case.hpp @ONLY)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS cases/paper-fig4-sign.toml)

add_executable(vsfc
  cli/main.cpp
  cli/simulate_cmd.cpp
  cli/verify_cmd.cpp
  cli/optimize_cmd.cpp
  cli/run_cmd.cpp
  cli/model_cmd.cpp
  cli/case_cmd.cpp
)
target_include_directories(vsfc PRIVATE cli ${CMAKE_CURRENT_BINARY_DIR}/generated)
target_link_libraries(vsfc PRIVATE vsfc_core CLI11::CLI11 nlohmann_json::nlohmann_json)
target_compile_options(vsfc PRIVATE ${VSFC_WARNINGS})

if(VSFC_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(VSFC_BUILD_BENCH)
  add_subdirectory(tests/bench)
endif()
if(VSFC_BUILD_FUZZERS)
  # fuzz_case: the case reader and --set (tests/fuzz/case_fuzz.cpp); fuzz_packet: protocol v1.
  foreach(target case packet)
    add_executable(fuzz_${target} tests/fuzz/${target}_fuzz.cpp)
    target_include_directories(fuzz_${target} PRIVATE tests/fuzz)
    target_link_libraries(fuzz_${target} PRIVATE vsfc_core)
    target_link_options(fuzz_${target} PRIVATE -fsanitize=fuzzer)
  endforeach()
endif()

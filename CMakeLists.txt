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

# Every dependency comes from a Debian package and its own CMake config. cmake/vsfcConfig.cmake.in
# finds the same ones for a program that uses the installed libraries: keep the two in step.
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(fmt REQUIRED)
find_package(CLI11 REQUIRED)
find_package(tomlplusplus REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(urdfdom REQUIRED)
# tinyxml comes with urdfdom (liburdfdom-dev depends on it): the URDF numbers are checked in the
# XML because urdfdom silently drops elements it cannot read. It has no CMake config: an imported
# target, so that the exported package names a target rather than this machine's file path.
find_library(VSFC_TINYXML tinyxml REQUIRED)
add_library(vsfc::tinyxml UNKNOWN IMPORTED)
set_target_properties(vsfc::tinyxml PROPERTIES IMPORTED_LOCATION ${VSFC_TINYXML})
find_package(SUNDIALS 6 REQUIRED)
find_package(NLopt REQUIRED)
if(TARGET NLopt::nlopt_cxx)
  set(VSFC_NLOPT NLopt::nlopt_cxx)
else()
  set(VSFC_NLOPT NLopt::nlopt)
endif()
set(VSFC_SUNDIALS SUNDIALS::cvode_shared SUNDIALS::nvecserial_shared
    SUNDIALS::sunmatrixdense_shared SUNDIALS::sunlinsoldense_shared)

include(GNUInstallDirs)
include(cmake/VsfcModule.cmake)

# The modules, bottom to top (docs/architecture.md): a module may use only the ones declared
# before it, and sees the headers of its DEPS only. Adding or moving a source is a change to one
# SOURCES line. plant and control are siblings: neither sees the other.
vsfc_add_module(NAME util
  SOURCES src/util/errors.cpp src/util/input.cpp src/util/output.cpp src/util/svg.cpp
          src/util/interrupt.cpp)
vsfc_add_module(NAME model
  SOURCES src/model/robot_model.cpp src/model/builtin.cpp src/model/urdf.cpp
  DEPS util
  PRIVATE_LIBS urdfdom::urdfdom_model vsfc::tinyxml)
vsfc_add_module(NAME dynamics
  SOURCES src/dynamics/kinematics.cpp src/dynamics/dynamics.cpp src/dynamics/sincos.cpp
    src/dynamics/sincos_lanes.cpp
  DEPS model util)
# sincos_rad's reduction and compensated sums need every product rounded on its own: no FMA
# contraction, whatever -march a build adds (GCC contracts by default under -std=gnu++20).
set_source_files_properties(src/dynamics/sincos.cpp PROPERTIES COMPILE_OPTIONS -ffp-contract=off)
vsfc_add_module(NAME plant
  SOURCES src/plant/plant.cpp src/plant/sensor_chain.cpp src/plant/start_pose.cpp
  DEPS dynamics util)
vsfc_add_module(NAME control
  SOURCES src/control/controller.cpp
  DEPS dynamics util)
# The case document and the assembly of every module's typed parameters.
vsfc_add_module(NAME case
  SOURCES src/case/case.cpp src/case/assemble.cpp
  DEPS plant control model util)
vsfc_add_module(NAME sim
  SOURCES src/sim/simulator.cpp src/sim/erk.cpp src/sim/continuous.cpp src/sim/plot.cpp
  DEPS case control plant util
  PRIVATE_LIBS ${VSFC_SUNDIALS} nlohmann_json::nlohmann_json)
vsfc_add_module(NAME run
  SOURCES src/run/protocol.cpp src/run/peer.cpp src/run/runner.cpp src/run/run_config.cpp
          src/run/realtime.cpp src/run/port.cpp src/run/sim_port.cpp src/run/udp_port.cpp
          src/run/replay_port.cpp src/run/trajectory_log.cpp src/run/run_log.cpp
          src/run/safety.cpp src/run/calibration.cpp
  DEPS sim case control plant util)
# toml++ is private: io's public headers expose the schema's types, not the parser's.
vsfc_add_module(NAME io
  SOURCES src/io/case.cpp src/io/schema.cpp src/io/flags.cpp src/io/robot_section.cpp
          src/io/sim_sections.cpp src/io/verify_sections.cpp src/io/optimize_sections.cpp
          src/io/run_sections.cpp
  DEPS case model util
  PRIVATE_LIBS tomlplusplus::tomlplusplus)
vsfc_add_module(NAME verify
  SOURCES src/verify/verify.cpp src/verify/certificate.cpp src/verify/check.cpp
          src/verify/report.cpp
  DEPS sim case control plant util
  PRIVATE_DEPS io
  PRIVATE_LIBS nlohmann_json::nlohmann_json ${VSFC_NLOPT})
vsfc_add_module(NAME optimize
  SOURCES src/optimize/optimize.cpp src/optimize/report.cpp src/optimize/tune.cpp
  DEPS verify case util
  PRIVATE_DEPS io control
  PRIVATE_LIBS ${VSFC_NLOPT})

# vsfc/version.hpp sits beside util's headers: every module may include it.
configure_file(include/vsfc/version.hpp.in ${PROJECT_BINARY_DIR}/module-include/util/vsfc/version.hpp
               @ONLY)

# One name for all modules, for tests/, tests/bench/ and the fuzzers (and vsfc::core outside).
add_library(vsfc_core INTERFACE)
get_property(VSFC_MODULE_NAMES GLOBAL PROPERTY VSFC_MODULES)
foreach(module IN LISTS VSFC_MODULE_NAMES)
  target_link_libraries(vsfc_core INTERFACE vsfc_${module})
endforeach()
add_library(vsfc::core ALIAS vsfc_core)
set_target_properties(vsfc_core PROPERTIES EXPORT_NAME core)

# The embedded default case of `vsfc simulate` is the paper's Fig. 4 case file itself.
file(READ ${CMAKE_CURRENT_SOURCE_DIR}/cases/paper-fig4-sign.toml VSFC_DEFAULT_CASE)
configure_file(cli/default_case.hpp.in ${CMAKE_CURRENT_BINARY_DIR}/generated/default_case.hpp @ONLY)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS cases/paper-fig4-sign.toml)

add_executable(vsfc
  cli/main.cpp
  cli/simulate_cmd.cpp
  cli/pose_cmd.cpp
  cli/verify_cmd.cpp
  cli/optimize_cmd.cpp
  cli/run_cmd.cpp
  cli/model_cmd.cpp
  cli/case_cmd.cpp
)
target_include_directories(vsfc PRIVATE cli ${CMAKE_CURRENT_BINARY_DIR}/generated)
target_link_libraries(vsfc PRIVATE vsfc_core CLI11::CLI11 nlohmann_json::nlohmann_json)
target_compile_options(vsfc PRIVATE ${VSFC_WARNINGS})

# cmake --install build --prefix P: the tool in bin/, the public headers, the module libraries
# and a CMake package, so that find_package(vsfc) gives vsfc::control, vsfc::dynamics, ...,
# vsfc::core (examples/ uses it).
install(TARGETS vsfc RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(DIRECTORY include/vsfc DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} FILES_MATCHING PATTERN "*.hpp")
install(FILES ${PROJECT_BINARY_DIR}/module-include/util/vsfc/version.hpp
        DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/vsfc)
list(TRANSFORM VSFC_MODULE_NAMES PREPEND vsfc_ OUTPUT_VARIABLE VSFC_MODULE_TARGETS)
install(TARGETS ${VSFC_MODULE_TARGETS} vsfc_core EXPORT vsfcTargets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
set(VSFC_CMAKE_DIR ${CMAKE_INSTALL_LIBDIR}/cmake/vsfc)
install(EXPORT vsfcTargets NAMESPACE vsfc:: DESTINATION ${VSFC_CMAKE_DIR})
include(CMakePackageConfigHelpers)
configure_package_config_file(cmake/vsfcConfig.cmake.in ${PROJECT_BINARY_DIR}/vsfcConfig.cmake
                              INSTALL_DESTINATION ${VSFC_CMAKE_DIR})
# 0.x: a minor version may break the API, so only the same minor version is compatible.
write_basic_package_version_file(${PROJECT_BINARY_DIR}/vsfcConfigVersion.cmake
                                 COMPATIBILITY SameMinorVersion)
install(FILES ${PROJECT_BINARY_DIR}/vsfcConfig.cmake ${PROJECT_BINARY_DIR}/vsfcConfigVersion.cmake
        DESTINATION ${VSFC_CMAKE_DIR})

if(VSFC_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(VSFC_BUILD_BENCH)
  add_subdirectory(tests/bench)
endif()
if(VSFC_BUILD_FUZZERS)
  # fuzz_case: the case reader and --set (tests/fuzz/case_fuzz.cpp); fuzz_packet: protocol v2.
  foreach(target case packet)
    add_executable(fuzz_${target} tests/fuzz/${target}_fuzz.cpp)
    target_include_directories(fuzz_${target} PRIVATE tests/fuzz)
    target_link_libraries(fuzz_${target} PRIVATE vsfc_core)
    target_link_options(fuzz_${target} PRIVATE -fsanitize=fuzzer)
  endforeach()
endif()

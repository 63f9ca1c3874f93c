# A program of one's own that uses the installed vsfc libraries (not part of vsfc's build):
#   cmake --install build --prefix /tmp/vsfc
#   cmake -S examples -B /tmp/vsfc-examples -DCMAKE_PREFIX_PATH=/tmp/vsfc && cmake --build /tmp/vsfc-examples
#   /tmp/vsfc-examples/step_controller
cmake_minimum_required(VERSION 3.22)
project(vsfc_examples LANGUAGES CXX)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_STANDARD 20)  # vsfc's headers are C++20
set(CMAKE_CXX_STANDARD_REQUIRED ON)

find_package(vsfc 0.1 REQUIRED)

add_executable(step_controller step_controller.cpp)
# The controller and the robot model (with what they use below them in vsfc's layers).
target_link_libraries(step_controller PRIVATE vsfc::control vsfc::model)
target_compile_options(step_controller PRIVATE -Wall -Wextra -Wpedantic)

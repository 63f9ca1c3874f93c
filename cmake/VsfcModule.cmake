# vsfc_add_module: one static library per source folder, linked along the layer graph.
#
#   vsfc_add_module(NAME control
#     SOURCES src/control/controller.cpp
#     DEPS dynamics                 # modules below, whose headers this module's headers include
#     PRIVATE_DEPS plant            # modules below, used only by this module's .cpp files
#     UPWARD case io                # TEMPORARY edges to modules above (a known layering slip)
#     LIBS ... PRIVATE_LIBS ...)    # third-party targets, public and private
#
# creates vsfc_<NAME> (static, PIC, -Wall -Wextra -Wpedantic, EIGEN_RUNTIME_NO_MALLOC), alias
# vsfc::<NAME>, exported as vsfc::<NAME>.
#
# How a layering slip becomes a build error:
# - Modules are declared bottom to top. A name in DEPS or PRIVATE_DEPS must already be declared,
#   i.e. lie below: an upward or cyclic edge is a configure error unless it is spelled UPWARD.
# - Each module sees only its own headers and its dependencies': include/vsfc/<NAME> is reached
#   through a per-module folder in the build tree (<build>/module-include/<NAME>/vsfc/<NAME>, a
#   symbolic link), never through the whole include/ tree. So `#include "vsfc/io/case.hpp"` in
#   src/control/ fails to compile unless io is one of control's dependencies.
# The installed tree has one include/ folder for all modules (the layering is checked here).
# The modules declared so far, bottom to top (a global property: empty at every configure).
set_property(GLOBAL PROPERTY VSFC_MODULES "")
set(VSFC_WARNINGS -Wall -Wextra -Wpedantic)

function(vsfc_add_module)
  cmake_parse_arguments(PARSE_ARGV 0 M "" "NAME" "SOURCES;DEPS;PRIVATE_DEPS;UPWARD;LIBS;PRIVATE_LIBS")
  if(NOT M_NAME OR NOT M_SOURCES OR M_UNPARSED_ARGUMENTS)
    message(FATAL_ERROR "vsfc_add_module(NAME n SOURCES ...): bad arguments ${M_UNPARSED_ARGUMENTS}")
  endif()
  set(target vsfc_${M_NAME})
  get_property(below GLOBAL PROPERTY VSFC_MODULES)
  foreach(dep IN LISTS M_DEPS M_PRIVATE_DEPS)
    if(NOT dep IN_LIST below)
      message(FATAL_ERROR "module ${M_NAME} may not depend on '${dep}': not a module below it "
                          "(declared so far, bottom to top: ${below})")
    endif()
  endforeach()
  foreach(dep IN LISTS M_UPWARD)
    if(dep IN_LIST below)
      message(FATAL_ERROR "module ${M_NAME}: '${dep}' lies below, list it in DEPS, not UPWARD")
    endif()
  endforeach()

  add_library(${target} STATIC ${M_SOURCES})
  add_library(vsfc::${M_NAME} ALIAS ${target})
  set_target_properties(${target} PROPERTIES POSITION_INDEPENDENT_CODE ON EXPORT_NAME ${M_NAME})

  # The module's own public headers, through a folder that holds nothing else.
  set(headers ${PROJECT_SOURCE_DIR}/include/vsfc/${M_NAME})
  set(staged ${PROJECT_BINARY_DIR}/module-include/${M_NAME})
  if(IS_DIRECTORY ${headers})
    file(MAKE_DIRECTORY ${staged}/vsfc)
    file(CREATE_LINK ${headers} ${staged}/vsfc/${M_NAME} SYMBOLIC)
  endif()
  target_include_directories(${target} PUBLIC
    $<BUILD_INTERFACE:${staged}> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)

  list(TRANSFORM M_DEPS PREPEND vsfc_)
  list(TRANSFORM M_PRIVATE_DEPS PREPEND vsfc_)
  list(TRANSFORM M_UPWARD PREPEND vsfc_)
  # Upward edges are PUBLIC: today they come from public headers (the case document) or from a
  # symbol a caller's inline code may need; they go away with the slip they record.
  target_link_libraries(${target}
    PUBLIC ${M_DEPS} ${M_UPWARD} ${M_LIBS} Eigen3::Eigen fmt::fmt
    PRIVATE ${M_PRIVATE_DEPS} ${M_PRIVATE_LIBS})
  target_compile_options(${target} PRIVATE ${VSFC_WARNINGS})
  # Eigen checks every heap allocation against a switch the no-allocation tests turn off. The
  # check costs one branch per allocation and there are none in the hot paths. PUBLIC: every
  # translation unit that sees Eigen must agree on it.
  target_compile_definitions(${target} PUBLIC EIGEN_RUNTIME_NO_MALLOC)

  set_property(GLOBAL APPEND PROPERTY VSFC_MODULES ${M_NAME})
endfunction()

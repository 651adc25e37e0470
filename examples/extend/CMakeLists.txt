# Extensions of the kit written only in user code: each <name>.cpp here is one program, built against the kit's
# public headers and registered as the CTest test `extend.<name>`; it checks its own gradients, training and
# generation and exits 1 when a check fails. docs/extending.md walks through each.
#
# In the kit's tree examples/CMakeLists.txt adds this folder. Out of tree it is a project of its own against an
# installed kit:
#   cmake -S examples/extend -B build-extend -DCMAKE_PREFIX_PATH=<install prefix> && cmake --build build-extend
#   ctest --test-dir build-extend
cmake_minimum_required(VERSION 3.25)
if(CMAKE_SOURCE_DIR STREQUAL CMAKE_CURRENT_SOURCE_DIR)
  project(freemo_extensions LANGUAGES CXX)
  find_package(freemo REQUIRED)
  enable_testing()
  add_library(freemo_extension_flags INTERFACE)
  target_compile_options(freemo_extension_flags INTERFACE -Wall -Wextra -Wpedantic -Werror -march=native)
  if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13)
    # GCC 12 false positives in its own AVX-512 headers and libstdc++ (GCC bugs 105593, 105651)
    target_compile_options(freemo_extension_flags INTERFACE -Wno-maybe-uninitialized -Wno-uninitialized -Wno-restrict)
  endif()
  if(NOT CMAKE_BUILD_TYPE)
    set(CMAKE_BUILD_TYPE Release)
  endif()
else()
  add_library(freemo_extension_flags INTERFACE)
  target_link_libraries(freemo_extension_flags INTERFACE freemo_project_flags)
endif()

# The training data the extensions train on: the kit's small fixture dataset (three clips, both switch labels).
set(FREEMO_EXTEND_MANIFEST "${CMAKE_CURRENT_SOURCE_DIR}/../../tests/fixtures/dataset/manifest.txt"
    CACHE FILEPATH "Dataset manifest the extension programs train on")

# FREEMO_EXTEND_ONLY (a list of names, e.g. "gru_encoder;mixture_prior") builds those programs alone; empty: all.
set(FREEMO_EXTEND_ONLY "" CACHE STRING "Build only these extension programs (names without .cpp); empty: all")
file(GLOB _freemo_extensions CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/*.cpp")
foreach(_src IN LISTS _freemo_extensions)
  get_filename_component(_name "${_src}" NAME_WE)
  if(FREEMO_EXTEND_ONLY AND NOT _name IN_LIST FREEMO_EXTEND_ONLY)
    continue()
  endif()
  add_executable(extend_${_name} "${_src}")
  target_link_libraries(extend_${_name} PRIVATE freemo::freemo freemo_extension_flags)
  target_include_directories(extend_${_name} PRIVATE "${CMAKE_CURRENT_SOURCE_DIR}")
  if(NOT CMAKE_SOURCE_DIR STREQUAL CMAKE_CURRENT_SOURCE_DIR AND NOT FREEMO_SANITIZE)
    # In the kit's tree the programs are tests of correctness on small models (each runs in about a second): -O1
    # (after the build type's -O3, so it wins) builds them in two thirds of the time with the same checks.
    target_compile_options(extend_${_name} PRIVATE -O1)
    if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13)
      target_compile_options(extend_${_name} PRIVATE -Wno-uninitialized)  # at -O1 GCC bug 105593 reads so
    endif()
  endif()
  add_test(NAME extend.${_name} COMMAND extend_${_name} "${FREEMO_EXTEND_MANIFEST}")
  set_tests_properties(extend.${_name} PROPERTIES PASS_REGULAR_EXPRESSION "extension ${_name}: all checks passed")
endforeach()

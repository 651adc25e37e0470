find_package(doctest REQUIRED)

# One doctest main, compiled once and linked into every test program.
add_library(freemo_test_main STATIC test_main.cpp)
target_link_libraries(freemo_test_main PUBLIC freemo::freemo doctest::doctest freemo_project_flags)

set(FREEMO_GOLDEN_DIR "${CMAKE_CURRENT_SOURCE_DIR}/golden")

# freemo_test(NAME source...): a test program in <build>/bin, registered with CTest under its name.
function(freemo_test name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE freemo_test_main)
  target_compile_definitions(${name} PRIVATE FREEMO_GOLDEN_DIR="${FREEMO_GOLDEN_DIR}")
  add_test(NAME ${name} COMMAND ${name})
endfunction()

file(GLOB _freemo_test_sources CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp")
list(REMOVE_ITEM _freemo_test_sources "${CMAKE_CURRENT_SOURCE_DIR}/test_main.cpp")
foreach(_src IN LISTS _freemo_test_sources)
  get_filename_component(_name "${_src}" NAME_WE)
  freemo_test(${_name} "${_src}")
endforeach()

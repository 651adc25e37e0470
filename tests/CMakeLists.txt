find_package(doctest REQUIRED)
find_package(Threads REQUIRED)

# One doctest main, compiled once and linked into every test program.
add_library(freemo_test_main STATIC test_main.cpp)
target_link_libraries(freemo_test_main PUBLIC freemo::freemo doctest::doctest Threads::Threads freemo_project_flags)

set(FREEMO_GOLDEN_DIR "${CMAKE_CURRENT_SOURCE_DIR}/golden")

# freemo_test(NAME source...): a test program in <build>/bin, registered with CTest under its name.
function(freemo_test name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE freemo_test_main)
  target_compile_definitions(${name} PRIVATE FREEMO_GOLDEN_DIR="${FREEMO_GOLDEN_DIR}"
                                             FREEMO_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  add_test(NAME ${name} COMMAND ${name})
endfunction()

file(GLOB _freemo_test_sources CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp")
list(REMOVE_ITEM _freemo_test_sources "${CMAKE_CURRENT_SOURCE_DIR}/test_main.cpp")
foreach(_src IN LISTS _freemo_test_sources)
  get_filename_component(_name "${_src}" NAME_WE)
  freemo_test(${_name} "${_src}")
endforeach()

# ---- compile-fail tests: contract violations must be rejected with our message -----------------------------------
# Each case is built on demand (EXCLUDE_FROM_ALL) by two tests: `compile_fail.<case>` (WILL_FAIL: the build must fail)
# and `compile_fail.<case>.message` (the failure must carry the expected static_assert text).
function(freemo_compile_fail case expected)
  add_executable(compile_fail_${case} EXCLUDE_FROM_ALL compile_fail/${case}.cpp)
  target_link_libraries(compile_fail_${case} PRIVATE freemo::freemo freemo_project_flags)
  add_test(NAME compile_fail.${case}
           COMMAND ${CMAKE_COMMAND} --build ${CMAKE_BINARY_DIR} --target compile_fail_${case})
  set_tests_properties(compile_fail.${case} PROPERTIES WILL_FAIL TRUE RESOURCE_LOCK freemo_build_tree)
  add_test(NAME compile_fail.${case}.message
           COMMAND ${CMAKE_COMMAND} -DBUILD_DIR=${CMAKE_BINARY_DIR} -DTARGET=compile_fail_${case}
                   "-DEXPECTED=${expected}" -P ${CMAKE_CURRENT_SOURCE_DIR}/compile_fail/expect_compile_error.cmake)
  set_tests_properties(compile_fail.${case}.message PROPERTIES RESOURCE_LOCK freemo_build_tree)
endfunction()

freemo_compile_fail(not_a_layer "freemo layer contract: the type has no member `using scalar_type")
freemo_compile_fail(missing_backward "freemo layer contract: missing `void backward(")
freemo_compile_fail(mixed_scalar "freemo::nn::Sequential: all layers must use the same scalar_type")
freemo_compile_fail(gradcheck_float "freemo::nn::gradcheck runs in double precision")

# The positive control must build and run: proves the cases above fail for their own reason.
add_executable(compile_ok_layer EXCLUDE_FROM_ALL compile_fail/layer_ok.cpp)
target_link_libraries(compile_ok_layer PRIVATE freemo::freemo freemo_project_flags)
add_test(NAME compile_fail.control_builds COMMAND ${CMAKE_COMMAND} --build ${CMAKE_BINARY_DIR} --target compile_ok_layer)
set_tests_properties(compile_fail.control_builds PROPERTIES RESOURCE_LOCK freemo_build_tree FIXTURES_SETUP cf_control)
add_test(NAME compile_fail.control_runs COMMAND compile_ok_layer)
set_tests_properties(compile_fail.control_runs PROPERTIES FIXTURES_REQUIRED cf_control)

# ---- the installed package works for a project outside the kit ------------------------------------------------------
add_test(NAME package.install_and_consume
         COMMAND ${CMAKE_COMMAND} -DBUILD_DIR=${CMAKE_BINARY_DIR} -DSOURCE_DIR=${CMAKE_CURRENT_SOURCE_DIR}/consumer
                 -DWORK_DIR=${CMAKE_BINARY_DIR}/consumer-test -P ${CMAKE_CURRENT_SOURCE_DIR}/consumer/install_and_build.cmake)

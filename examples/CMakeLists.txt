find_package(CLI11 REQUIRED)

# bin/freemo: the command-line program.
add_executable(freemo_cli cli/main.cpp)
set_target_properties(freemo_cli PROPERTIES OUTPUT_NAME freemo)
target_include_directories(freemo_cli PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(freemo_cli PRIVATE freemo::freemo CLI11::CLI11 freemo_project_flags)

# A first network trained end to end (docs/getting-started.md).
add_executable(fit_rhythm fit_rhythm.cpp)
target_link_libraries(fit_rhythm PRIVATE freemo::freemo freemo_project_flags)
if(FREEMO_BUILD_TESTS)
  add_test(NAME example.fit_rhythm COMMAND fit_rhythm 300 ${CMAKE_BINARY_DIR}/fit_rhythm.freemo)
endif()

# The command-line program's behaviour, including its one-line errors.
if(FREEMO_BUILD_TESTS)
  add_test(NAME cli.version COMMAND freemo_cli --version)
  set_tests_properties(cli.version PROPERTIES PASS_REGULAR_EXPRESSION "^freemo ${PROJECT_VERSION}\n$")
  add_test(NAME cli.help COMMAND freemo_cli --help)
  set_tests_properties(cli.help PROPERTIES PASS_REGULAR_EXPRESSION "inspect.*Show the model type")
  add_test(NAME cli.unknown_option COMMAND freemo_cli --no-such-option)
  set_tests_properties(cli.unknown_option PROPERTIES WILL_FAIL TRUE)
  set_tests_properties(example.fit_rhythm PROPERTIES FIXTURES_SETUP fit_rhythm_checkpoint)
  add_test(NAME cli.inspect COMMAND freemo_cli inspect ${CMAKE_BINARY_DIR}/fit_rhythm.freemo)
  set_tests_properties(cli.inspect PROPERTIES FIXTURES_REQUIRED fit_rhythm_checkpoint
                       PASS_REGULAR_EXPRESSION "checksums ok.*parameter  float32  \\(16, 1, 7\\)  0.weight")
  add_test(NAME cli.inspect_not_a_checkpoint COMMAND freemo_cli inspect ${PROJECT_SOURCE_DIR}/LICENSE)
  set_tests_properties(cli.inspect_not_a_checkpoint PROPERTIES WILL_FAIL TRUE)
  add_test(NAME cli.inspect_not_a_checkpoint.message COMMAND freemo_cli inspect ${PROJECT_SOURCE_DIR}/LICENSE)
  set_tests_properties(cli.inspect_not_a_checkpoint.message PROPERTIES
                       PASS_REGULAR_EXPRESSION "freemo: checkpoint '.*LICENSE': not a freemo checkpoint")
endif()

# Tests of further subcommands: each examples/cli/<name>.tests.cmake adds its own (it may use FREEMO_CLI, the
# program's target name, and FREEMO_SOURCE_DIR).
if(FREEMO_BUILD_TESTS)
  set(FREEMO_CLI freemo_cli)
  set(FREEMO_SOURCE_DIR ${PROJECT_SOURCE_DIR})
  file(GLOB _freemo_cli_tests CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/cli/*.tests.cmake")
  foreach(_f IN LISTS _freemo_cli_tests)
    include("${_f}")
  endforeach()
endif()

# A second FreeMo configuration made by type aliases (docs/model.md).
include(${CMAKE_CURRENT_SOURCE_DIR}/gru_freemo.cmake)

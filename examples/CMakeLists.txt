find_package(CLI11 REQUIRED)

# bin/freemo: the command-line program.
add_executable(freemo_cli cli/main.cpp)
set_target_properties(freemo_cli PROPERTIES OUTPUT_NAME freemo)
target_link_libraries(freemo_cli PRIVATE freemo::freemo CLI11::CLI11 freemo_project_flags)

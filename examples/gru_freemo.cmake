# A second FreeMo configuration (GRU encoder, user mixture prior) made without editing the kit (docs/model.md).
add_executable(gru_freemo ${CMAKE_CURRENT_LIST_DIR}/gru_freemo.cpp)
target_link_libraries(gru_freemo PRIVATE freemo::freemo freemo_project_flags)
if(FREEMO_BUILD_TESTS)
  add_test(NAME example.gru_freemo COMMAND gru_freemo)
  set_tests_properties(example.gru_freemo PROPERTIES PASS_REGULAR_EXPRESSION "predict \\(trans, mixture prior\\): \\(4, 108, 25\\)")
endif()

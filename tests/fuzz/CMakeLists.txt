# Fuzzing of the kit's parsers (tests/fuzz/*.cpp: one libFuzzer harness per parser; docs/reliability.md, "Fuzzing").
#
# FREEMO_BUILD_FUZZERS=ON (with clang): one libFuzzer program per harness, bin/fuzz_<name>, built with
#   -fsanitize=fuzzer,address,undefined; tests/fuzz/run_fuzzers.sh builds and runs them.
# Otherwise (the normal build of the test suite): one program, bin/fuzz_replay, that links every harness and feeds
#   it the files of tests/fuzz/corpus/<name>/ (the seeds and every regression input found by fuzzing).
# Either way each harness is one CTest test, fuzz.replay.<name>, that fails when an input of its corpus makes the
# harness throw anything but a kit exception, crash, or trip a sanitizer.
option(FREEMO_BUILD_FUZZERS "Build the libFuzzer programs of tests/fuzz/ (needs clang)" OFF)

set(FREEMO_FUZZ_HARNESSES audio bvh checkpoint csv json_motion manifest norm_stats npy openpose textgrid torch)
set(_corpus "${CMAKE_CURRENT_SOURCE_DIR}/corpus")
# libsndfile leaks inside libvorbis on some malformed Ogg files (lsan-libsndfile.supp); the kit cannot free that.
set(_audio_environment
    "LSAN_OPTIONS=suppressions=${CMAKE_CURRENT_SOURCE_DIR}/lsan-libsndfile.supp:print_suppressions=0")

if(FREEMO_BUILD_FUZZERS)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "FREEMO_BUILD_FUZZERS=ON needs clang (libFuzzer); configure with -DCMAKE_CXX_COMPILER=clang++")
  endif()
  foreach(_name IN LISTS FREEMO_FUZZ_HARNESSES)
    add_executable(fuzz_${_name} fuzz_${_name}.cpp)
    target_link_libraries(fuzz_${_name} PRIVATE freemo::freemo freemo_project_flags)
    # -fno-sanitize-recover: a UBSan report stops the run, so libFuzzer keeps the input as a crash.
    target_compile_options(fuzz_${_name} PRIVATE -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=all
                                                 -fno-omit-frame-pointer -O1 -g)
    target_link_options(fuzz_${_name} PRIVATE -fsanitize=fuzzer,address,undefined)
    # libFuzzer runs each file named on its command line once (a folder would be taken as a corpus to grow).
    file(GLOB _inputs CONFIGURE_DEPENDS "${_corpus}/${_name}/*")
    add_test(NAME fuzz.replay.${_name} COMMAND fuzz_${_name} ${_inputs})
  endforeach()
  set_tests_properties(fuzz.replay.audio PROPERTIES ENVIRONMENT "${_audio_environment}")
else()
  set(_sources replay_main.cpp)
  foreach(_name IN LISTS FREEMO_FUZZ_HARNESSES)
    list(APPEND _sources fuzz_${_name}.cpp)
    set_source_files_properties(fuzz_${_name}.cpp PROPERTIES
                                COMPILE_DEFINITIONS "FREEMO_FUZZ_ENTRY=fuzz_${_name};FREEMO_FUZZ_NAME=\"${_name}\"")
  endforeach()
  add_executable(fuzz_replay ${_sources})
  target_link_libraries(fuzz_replay PRIVATE freemo::freemo freemo_project_flags)
  foreach(_name IN LISTS FREEMO_FUZZ_HARNESSES)
    add_test(NAME fuzz.replay.${_name} COMMAND fuzz_replay ${_name} "${_corpus}/${_name}")
  endforeach()
  set_tests_properties(fuzz.replay.audio PROPERTIES ENVIRONMENT "${_audio_environment}")
  # The replay must be able to fail: a harness that throws a non-kit exception for every input fails it.
  add_test(NAME fuzz.replay.fails_on_unexpected_exception COMMAND fuzz_replay always-unexpected "${_corpus}/bvh")
  set_tests_properties(fuzz.replay.fails_on_unexpected_exception PROPERTIES WILL_FAIL TRUE)
endif()

# Installs the kit from BUILD_DIR into a fresh prefix under WORK_DIR, then, against that prefix only:
#   1. configures, builds and runs the consumer project in SOURCE_DIR (find_package(freemo CONFIG REQUIRED), all
#      targets);
#   2. configures, builds and runs SOURCE_DIR/nn, a consumer of freemo::nn alone, with the audio, motion and render
#      libraries' packages disabled, and checks that neither its link command nor the program (its NEEDED entries)
#      names FFTW, libsndfile or libsoxr;
#   3. where KIT_SOURCE_DIR (the kit's source tree) has examples/extend/CMakeLists.txt, configures and builds that
#      folder as a project of its own and runs its test: one of its programs (FREEMO_EXTEND_ONLY), the one whose prior
#      has parameters of its own, trained end to end with the rest of the model; the in-tree
#      build compiles and runs them all against the same headers.
file(REMOVE_RECURSE "${WORK_DIR}")
# run(<command>...) runs a command and fails on a non-zero status; the output is printed and kept in run_output.
function(run)
  execute_process(COMMAND ${ARGN} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  message("${out}${err}")
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "failed (${rc}): ${ARGN}")
  endif()
  set(run_output "${out}${err}" PARENT_SCOPE)
endfunction()

set(prefix "${WORK_DIR}/prefix")
set(package_dir "${prefix}/share/cmake/freemo")
set(flags -Wall\ -Wextra\ -Wpedantic\ -Werror)
# The consumers 1 and 2 check what the package gives a project (targets, include paths, the libraries linked), and
# their programs run toy sizes: built at -O0 (in 60 % of the time of the Release -O3), with the same warnings.
set(consumer_release_flags "-DCMAKE_CXX_FLAGS_RELEASE=-O0 -DNDEBUG")
run("${CMAKE_COMMAND}" --install "${BUILD_DIR}" --prefix "${prefix}")
foreach(f freemoConfig.cmake freemoConfigVersion.cmake freemoTargets.cmake freemoNnTargets.cmake
          freemoAudioTargets.cmake freemoMotionTargets.cmake)
  if(NOT EXISTS "${package_dir}/${f}")
    message(FATAL_ERROR "the install has no ${f}")
  endif()
endforeach()

# 1. The whole kit.
run("${CMAKE_COMMAND}" -S "${SOURCE_DIR}" -B "${WORK_DIR}/build" -DCMAKE_BUILD_TYPE=Release
    "-DCMAKE_PREFIX_PATH=${prefix}" "-DCMAKE_CXX_FLAGS=${flags}" "${consumer_release_flags}")
run("${CMAKE_COMMAND}" --build "${WORK_DIR}/build")
run("${WORK_DIR}/build/consumer")

# 2. freemo::nn alone: the package must not even look for the other targets' libraries (a find_package of one of
# them would fail here; that none is looked for leaves the switches unused, hence --no-warn-unused-cli).
run("${CMAKE_COMMAND}" -S "${SOURCE_DIR}/nn" -B "${WORK_DIR}/build-nn" --no-warn-unused-cli -DCMAKE_BUILD_TYPE=Release
    "-DCMAKE_PREFIX_PATH=${prefix}" "-DCMAKE_CXX_FLAGS=${flags}" "${consumer_release_flags}"
    -DCMAKE_DISABLE_FIND_PACKAGE_FFTW3=ON -DCMAKE_DISABLE_FIND_PACKAGE_SndFile=ON
    -DCMAKE_DISABLE_FIND_PACKAGE_Soxr=ON -DCMAKE_DISABLE_FIND_PACKAGE_nlohmann_json=ON
    -DCMAKE_DISABLE_FIND_PACKAGE_Cairo=ON)
run("${CMAKE_COMMAND}" --build "${WORK_DIR}/build-nn" --verbose)
string(TOLOWER "${run_output}" build_log)
if(build_log MATCHES "[^\n]*(fftw|sndfile|soxr)[^\n]*")
  message(FATAL_ERROR "the freemo::nn consumer's build names ${CMAKE_MATCH_1}: ${CMAKE_MATCH_0}")
endif()
set(program "${WORK_DIR}/build-nn/consumer_nn")
find_program(READELF readelf)
if(READELF)
  run("${READELF}" -d "${program}")
  set(needed_pattern "\\(NEEDED\\)[^\n]*\\[([^\n]+)\\]")
else()
  find_program(OBJDUMP objdump)
  if(NOT OBJDUMP)
    message(FATAL_ERROR "neither readelf nor objdump found: cannot list the libraries consumer_nn needs")
  endif()
  run("${OBJDUMP}" -p "${program}")
  set(needed_pattern "NEEDED +([^ \n]+)")
endif()
string(REGEX MATCHALL "${needed_pattern}" needed_lines "${run_output}")
set(needed "")
foreach(line IN LISTS needed_lines)
  string(REGEX MATCH "${needed_pattern}" _ "${line}")
  list(APPEND needed "${CMAKE_MATCH_1}")
endforeach()
message("consumer_nn needs: ${needed}")
if(NOT needed MATCHES "libstdc\\+\\+|libc\\+\\+|libc\\.")
  message(FATAL_ERROR "no C or C++ runtime among the libraries consumer_nn needs: the list was not read")
endif()
foreach(lib IN LISTS needed)
  if(lib MATCHES "fftw|sndfile|soxr")
    message(FATAL_ERROR "consumer_nn, built with freemo::nn only, needs ${lib}")
  endif()
endforeach()
run("${program}")

# 3. The extension examples, as a project of their own against the installed package.
if(DEFINED KIT_SOURCE_DIR AND EXISTS "${KIT_SOURCE_DIR}/examples/extend/CMakeLists.txt")
  # The list of programs goes through an initial-cache file: on a command line run() would split it at its ';'.
  file(WRITE "${WORK_DIR}/extend-only.cmake"
       "set(FREEMO_EXTEND_ONLY \"mixture_prior\" CACHE STRING \"\")\n")
  run("${CMAKE_COMMAND}" -C "${WORK_DIR}/extend-only.cmake" -S "${KIT_SOURCE_DIR}/examples/extend"
      -B "${WORK_DIR}/build-extend" -DCMAKE_BUILD_TYPE=Release "-DCMAKE_PREFIX_PATH=${prefix}"
      "-Dfreemo_DIR=${package_dir}" "-DCMAKE_CXX_FLAGS=${flags}"
      "-DCMAKE_CXX_FLAGS_RELEASE=-O1 -DNDEBUG")  # one of them, at -O1: the in-tree build builds and runs them all;
                                                # this proves the folder builds against the package
  run("${CMAKE_COMMAND}" --build "${WORK_DIR}/build-extend" --parallel 2)
  get_filename_component(cmake_bin "${CMAKE_COMMAND}" DIRECTORY)
  find_program(CTEST ctest HINTS "${cmake_bin}" NO_DEFAULT_PATH)
  find_program(CTEST ctest)
  run("${CTEST}" --test-dir "${WORK_DIR}/build-extend" --output-on-failure)
  if(NOT run_output MATCHES "tests passed, 0 tests failed out of 1")
    message(FATAL_ERROR "the extension project did not run the test of its program")
  endif()
else()
  message("no examples/extend/CMakeLists.txt in the kit's source tree: nothing more to build")
endif()

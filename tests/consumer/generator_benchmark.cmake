# Installs the kit from BUILD_DIR into a fresh prefix under WORK_DIR, then, against that prefix only, configures and
# builds the project in SOURCE_DIR (tests/consumer/bench: find_package(freemo COMPONENTS bench) and
# freemo_add_generator_benchmark) with -Wall -Wextra -Wpedantic -Werror, runs the program once over all its cases and
# checks its JSON report: every case of register_generator by its name, none skipped with an error, each with its
# counters (FLOPs counted, parameters, real-time factor).
cmake_minimum_required(VERSION 3.25)  # the policies of script mode (IN_LIST)
file(REMOVE_RECURSE "${WORK_DIR}")
function(run)
  execute_process(COMMAND ${ARGN} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  message("${out}${err}")
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "failed (${rc}): ${ARGN}")
  endif()
endfunction()

set(prefix "${WORK_DIR}/prefix")
set(package_dir "${prefix}/share/cmake/freemo")
run("${CMAKE_COMMAND}" --install "${BUILD_DIR}" --prefix "${prefix}")
foreach(f freemoBenchTargets.cmake freemoBench.cmake)
  if(NOT EXISTS "${package_dir}/${f}")
    message(FATAL_ERROR "the install has no ${f}")
  endif()
endforeach()

# -O1: the program checks that the cases build and run, not how fast (the kit's own bench_generators times them).
run("${CMAKE_COMMAND}" -S "${SOURCE_DIR}" -B "${WORK_DIR}/build" -DCMAKE_BUILD_TYPE=Release
    "-DCMAKE_PREFIX_PATH=${prefix}" "-Dfreemo_DIR=${package_dir}" "-DCMAKE_CXX_FLAGS=-Wall -Wextra -Wpedantic -Werror"
    "-DCMAKE_CXX_FLAGS_RELEASE=-O1 -DNDEBUG")
run("${CMAKE_COMMAND}" --build "${WORK_DIR}/build" --parallel 2)
set(report "${WORK_DIR}/report.json")
run("${WORK_DIR}/build/consumer_bench" --benchmark_min_time=0.01 "--benchmark_out=${report}"
    --benchmark_out_format=json)

file(READ "${report}" json)
string(JSON count LENGTH "${json}" benchmarks)
set(expected tiny/Generate/trans/B1 tiny/Generate/zero/B1 tiny/Generate/trans/B4 tiny/Generate/zero/B4 tiny/Stream/B1
             tiny/Objective/trans/B4 tiny/Objective/zero/B4 tiny/TrainStep/B4+4/threads:1/real_time
             tiny/TrainStep/B4+4/threads:2/real_time)
set(seen "")
math(EXPR last "${count} - 1")
foreach(i RANGE ${last})
  string(JSON name GET "${json}" benchmarks ${i} name)
  string(JSON error ERROR_VARIABLE query_error GET "${json}" benchmarks ${i} error_message)
  if(NOT query_error)  # the report names an error: the case was skipped
    message(FATAL_ERROR "${name} was skipped: ${error}")
  endif()
  foreach(counter FLOP_per_call parameters param_bytes RTF)
    string(JSON value ERROR_VARIABLE missing GET "${json}" benchmarks ${i} ${counter})
    if(missing OR NOT value GREATER 0)
      message(FATAL_ERROR "${name} has no positive counter ${counter}")
    endif()
  endforeach()
  list(APPEND seen "${name}")
endforeach()
foreach(name IN LISTS expected)
  if(NOT name IN_LIST seen)
    message(FATAL_ERROR "the report has no case ${name} (it has: ${seen})")
  endif()
endforeach()
message("consumer_bench ran ${count} cases: ${seen}")

# Data-parallel training on MPI (`mpirun -np N freemo train`, cli/cmd_train.hpp, freemo/distributed/mpi_reducer.hpp)
# against the one-process run, on loopback (tests/distributed/mpi_training.py; docs/distributed.md).
#   cli.mpi.same_file       2 ranks write the file of one process with the same --shards, byte for byte
#   cli.mpi.resume          1 -> 2 and 2 -> 1 ranks across a --resume, the same file as an uninterrupted run
#   cli.mpi.killed_rank     rank 1 SIGKILLed: every rank stops within seconds, the file verifies and resumes
#   cli.mpi.failing_rank    rank 0 cannot write its checkpoint: it says so, every rank stops, the old file stays
#   cli.mpi.non_finite      an infinite loss stops every rank at the same step with one message
#   cli.mpi.start           a rank without its data, disagreeing ranks, too few shards: stopped before step 1
# Only where the program was built with MPI (FREEMO_MPI; tests/run.sh asks for it, so the suite cannot leave these
# out). Included by examples/CMakeLists.txt (FREEMO_CLI, FREEMO_SOURCE_DIR).
if(NOT TARGET freemo::mpi)
  return()
endif()
find_package(Python3 3.8 COMPONENTS Interpreter)
find_program(FREEMO_MPIRUN NAMES mpirun mpiexec HINTS ${MPIEXEC_EXECUTABLE})
if(NOT Python3_Interpreter_FOUND OR NOT FREEMO_MPIRUN)
  add_test(NAME cli.mpi.need_tools COMMAND ${CMAKE_COMMAND} -E echo "cli.mpi.* need python3 and mpirun (Debian: openmpi-bin)")
  set_tests_properties(cli.mpi.need_tools PROPERTIES FAIL_REGULAR_EXPRESSION "need python3")
  return()
endif()

set(_manifest "${FREEMO_SOURCE_DIR}/tests/fixtures/dataset/manifest.txt")
set(_train --manifest ${_manifest} --preset small --batch 4 --seed 3 --no-progress)
foreach(_check same-file resume killed-rank failing-rank non-finite start)
  string(REPLACE "-" "_" _name "${_check}")
  add_test(NAME cli.mpi.${_name}
           COMMAND Python3::Interpreter ${FREEMO_SOURCE_DIR}/tests/distributed/mpi_training.py ${_check}
                   $<TARGET_FILE:${FREEMO_CLI}> ${CMAKE_BINARY_DIR}/cli_mpi/${_name}
                   --shim $<TARGET_FILE:freemo_write_fault> -- ${_train})
  # PROCESSORS 2: each runs two ranks (three in one case), one thread each.
  set_tests_properties(cli.mpi.${_name} PROPERTIES TIMEOUT 300 PROCESSORS 2
                       PASS_REGULAR_EXPRESSION "ok: " FAIL_REGULAR_EXPRESSION "FAIL:|Traceback")
endforeach()

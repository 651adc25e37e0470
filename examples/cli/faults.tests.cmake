# Fault injection: the program killed outright, and outputs on a full or a read-only file system
# (tests/faults/, docs/reliability.md).
#   cli.faults.kill_training        `train --checkpoint-every 1` SIGKILLed at seeded random moments and resumed:
#                                   the model file always verifies, the result equals an uninterrupted run byte for
#                                   byte, and stale temporaries go as io/atomic_file.hpp promises
#   cli.faults.full_disk.<cmd>      -o on a full file system: status 1, one line naming the file and "No space left
#   cli.faults.read_only.<cmd>      on device" / "Read-only file system", the old file intact, no temporary left
# Full and read-only file systems come from a preloaded library (tests/faults/write_fault.cpp) everywhere and, where
# the tests may mount (root with CAP_SYS_ADMIN), from tmpfs mounts too; each test prints which it used.
# Included by examples/CMakeLists.txt (FREEMO_CLI: the program's target; FREEMO_SOURCE_DIR: the repository root).
find_package(Python3 3.8 COMPONENTS Interpreter)
set(_faults ${FREEMO_SOURCE_DIR}/tests/faults)
set(_dir "${CMAKE_BINARY_DIR}/cli_faults")
if(NOT Python3_Interpreter_FOUND)
  add_test(NAME cli.faults.need_python COMMAND ${CMAKE_COMMAND} -E echo "cli.faults.* need python3 (Debian: python3)")
  set_tests_properties(cli.faults.need_python PROPERTIES FAIL_REGULAR_EXPRESSION "need python3")
  return()
endif()

add_library(freemo_write_fault MODULE ${_faults}/write_fault.cpp)
target_compile_options(freemo_write_fault PRIVATE -Wall -Wextra -Wpedantic -Werror)
target_link_libraries(freemo_write_fault PRIVATE ${CMAKE_DL_LIBS})
set(_shim $<TARGET_FILE:freemo_write_fault>)

set(_manifest "${FREEMO_SOURCE_DIR}/tests/fixtures/dataset/manifest.txt")
set(_train --manifest ${_manifest} --preset small --batch 4 --threads 2 --seed 3 --no-progress)
add_test(NAME cli.faults.kill_training
         COMMAND Python3::Interpreter ${_faults}/kill_training.py $<TARGET_FILE:${FREEMO_CLI}> ${_dir}/kill
                 --steps 20 --kills 6 --seed 7 -- ${_train})
set_tests_properties(cli.faults.kill_training PROPERTIES TIMEOUT 120
                     PASS_REGULAR_EXPRESSION "resumed to step 20: same bytes as the uninterrupted run"
                     FAIL_REGULAR_EXPRESSION "FAIL:|Traceback")

# cli.faults.full_disk.<cmd> and cli.faults.read_only.<cmd>: `freemo ARGN` writing its output, the file `name`, as @OUT@.
function(_freemo_failed_write cmd name)
  foreach(_fault full_disk read_only)
    string(REPLACE "_disk" "" _kind "${_fault}")
    string(REPLACE "_" "-" _kind "${_kind}")
    add_test(NAME cli.faults.${_fault}.${cmd}
             COMMAND Python3::Interpreter ${_faults}/failed_writes.py ${_kind} ${_shim} ${_dir}/${_fault}_${cmd}
                     ${name} -- $<TARGET_FILE:${FREEMO_CLI}> ${ARGN})
    set_tests_properties(cli.faults.${_fault}.${cmd} PROPERTIES PASS_REGULAR_EXPRESSION "shim \\(LD_PRELOAD\\): ok: "
                         FAIL_REGULAR_EXPRESSION "FAIL:|Traceback")
  endforeach()
endfunction()
set(_fx ${FREEMO_SOURCE_DIR}/tests/fixtures)
_freemo_failed_write(train model.freemo train ${_train} --steps 1 -o @OUT@)
_freemo_failed_write(generate motion.npy generate ${_fx}/audio/speech_a.wav --samples 1 -o @OUT@)
_freemo_failed_write(features features.npy features ${_fx}/audio/speech_a.wav -o @OUT@)
_freemo_failed_write(convert motion.json convert ${_fx}/dataset/clip_a.npy -o @OUT@)
_freemo_failed_write(render page.html render ${_fx}/render/wave.npy -o @OUT@)

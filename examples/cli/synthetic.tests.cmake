# The synthetic training set (examples/synthetic/make_dataset.py, docs/synthetic-data.md) and the bundled clip
# (examples/bundled/speech.wav + speech.TextGrid).
#
#   synthetic.generate      runs the generator in --quick mode (3 clips of >= 8 s) into <build>/synthetic-quick
#                           (FIXTURES_SETUP synthetic_quick); the tests below need it (FIXTURES_REQUIRED)
#   synthetic.deterministic a second run with the same seed writes byte-identical files
#   synthetic.check         tests/test_synthetic_data.cpp on the generated set: Dataset loads it, both auto_label
#                           labels, labels on the transitions, rigid bones, neck/nose, switches at switch words
#   cli.synthetic.*         `freemo switch` and `freemo convert` read the generated files
#   cli.bundled.switch      the keyword code of the bundled clip (its words, rounded half to even)
#
# The generator needs /usr/bin/python3 with numpy, espeak-ng and sox (install-deps.sh); without them the generation
# tests are not added (a configure message says so). Included by examples/CMakeLists.txt (FREEMO_CLI, FREEMO_SOURCE_DIR).
set(_bundled "${FREEMO_SOURCE_DIR}/examples/bundled")
add_test(NAME cli.bundled.switch COMMAND ${FREEMO_CLI} switch ${_bundled}/speech.wav
                                         --textgrid ${_bundled}/speech.TextGrid)
set_tests_properties(cli.bundled.switch PROPERTIES PASS_REGULAR_EXPRESSION "^001111100110\n$")

find_program(FREEMO_SYSTEM_PYTHON python3 PATHS /usr/bin NO_DEFAULT_PATH)
find_program(FREEMO_ESPEAK_NG espeak-ng)
find_program(FREEMO_SOX sox)
set(_synth_ok FALSE)
if(FREEMO_SYSTEM_PYTHON AND FREEMO_ESPEAK_NG AND FREEMO_SOX)
  execute_process(COMMAND ${FREEMO_SYSTEM_PYTHON} -c "import numpy" RESULT_VARIABLE _numpy_rc OUTPUT_QUIET ERROR_QUIET)
  if(_numpy_rc EQUAL 0)
    set(_synth_ok TRUE)
  endif()
endif()
if(NOT _synth_ok)
  message(STATUS "synthetic data tests skipped: they need /usr/bin/python3 with numpy, espeak-ng and sox "
                 "(bash install-deps.sh)")
  return()
endif()

set(_gen "${FREEMO_SOURCE_DIR}/examples/synthetic/make_dataset.py")
set(_run "${FREEMO_SOURCE_DIR}/examples/synthetic/run_generator.cmake")
set(_out "${CMAKE_BINARY_DIR}/synthetic-quick")
add_test(NAME synthetic.generate
         COMMAND ${CMAKE_COMMAND} -DPYTHON=${FREEMO_SYSTEM_PYTHON} -DSCRIPT=${_gen} -DOUT=${_out} -DARGS=--quick
                 -P ${_run})
set_tests_properties(synthetic.generate PROPERTIES FIXTURES_SETUP synthetic_quick TIMEOUT 300)
add_test(NAME synthetic.deterministic
         COMMAND ${CMAKE_COMMAND} -DPYTHON=${FREEMO_SYSTEM_PYTHON} -DSCRIPT=${_gen} -DOUT=${_out}-again -DARGS=--quick
                 -DREFERENCE=${_out} -P ${_run})
set_tests_properties(synthetic.deterministic PROPERTIES FIXTURES_REQUIRED synthetic_quick TIMEOUT 300
                     PASS_REGULAR_EXPRESSION "identical: 13 files")
add_test(NAME synthetic.check COMMAND test_synthetic_data)
set_tests_properties(synthetic.check PROPERTIES FIXTURES_REQUIRED synthetic_quick
                     ENVIRONMENT "FREEMO_SYNTHETIC_DIR=${_out}" FAIL_REGULAR_EXPRESSION "FREEMO_SYNTHETIC_DIR is not set")
add_test(NAME cli.synthetic.switch COMMAND ${FREEMO_CLI} switch ${_out}/clips/synth000.wav
                                           --textgrid ${_out}/clips/synth000.TextGrid)
set_tests_properties(cli.synthetic.switch PROPERTIES FIXTURES_REQUIRED synthetic_quick
                     PASS_REGULAR_EXPRESSION "^[01]*1[01]*\n$")
file(MAKE_DIRECTORY ${_out}-converted)
add_test(NAME cli.synthetic.convert COMMAND ${FREEMO_CLI} convert ${_out}/clips/synth000.npy
                                            -o ${_out}-converted/synth000.csv)
set_tests_properties(cli.synthetic.convert PROPERTIES FIXTURES_REQUIRED synthetic_quick PASS_REGULAR_EXPRESSION
                     "wrote [^\n]*synth000\\.csv \\(CSV\\): 1 motion, [0-9]+ frames x 54 points x 2D at 25 fps")

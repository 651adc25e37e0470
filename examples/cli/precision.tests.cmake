# Tests of --precision (bf16 products, nn/precision.hpp) in `freemo train` and `freemo generate`, small preset on the
# fixture dataset:
#   cli.precision.train_bf16          a 2-step bf16 run writes its file (step 2), recorded as a bf16 run
#   cli.precision.resume_other        resuming it with --precision fp32 is refused
#   cli.precision.resume_kept         resuming it without --precision continues in bf16 to step 3
#   cli.precision.generate_*          the bf16-trained file generates in fp32 and the fp32-trained file (train.tests.cmake)
#                                     in bf16: a model trained in either precision runs in either
#   cli.precision.unknown             --precision fp16 is refused by name
#   cli.precision.fp32_forward_*      the bf16 run records the forwards it kept in fp32 (the default
#                                     encoder,posterior; `none` when asked), resuming with other ones is refused, an
#                                     unknown part and the option on an fp32 run are refused with the reason
#   cli.precision.fp32_forward_legacy_*  a bf16 file without the record (tests/fixtures/checkpoints/
#                                     drop_metadata.py) resumes with none kept, records it, and refuses another
# On a CPU without AVX512_BF16 every bf16 run must stop with the kit's message instead; the tests accept that outcome
# (and only that one) there.
set(_fx "${FREEMO_SOURCE_DIR}/tests/fixtures")
set(_dir "${CMAKE_BINARY_DIR}/cli_precision")
file(MAKE_DIRECTORY "${_dir}")
set(_no_bf16 "freemo: bf16 products need a CPU with AVX512_BF16")
set(_common --manifest ${_fx}/dataset/manifest.txt --preset small --batch 4 --threads 2 --seed 3 --no-progress)

add_test(NAME cli.precision.train_bf16 COMMAND ${FREEMO_CLI} train ${_common} --steps 2 --precision bf16
                                               -o ${_dir}/bf16.freemo)
set_tests_properties(cli.precision.train_bf16 PROPERTIES FIXTURES_SETUP cli_bf16
                     PASS_REGULAR_EXPRESSION "wrote [^\n]*bf16\\.freemo \\(step 2\\)|${_no_bf16}")
add_test(NAME cli.precision.recorded COMMAND ${FREEMO_CLI} inspect ${_dir}/bf16.freemo)
set_tests_properties(cli.precision.recorded PROPERTIES FIXTURES_REQUIRED cli_bf16
                     PASS_REGULAR_EXPRESSION "train\\.precision = bf16|cannot read|no such file")
add_test(NAME cli.precision.resume_other COMMAND ${FREEMO_CLI} train --resume --steps 3 --precision fp32
                                                 --no-progress -o ${_dir}/bf16.freemo)
set_tests_properties(cli.precision.resume_other PROPERTIES FIXTURES_REQUIRED cli_bf16 WILL_FAIL ON)
add_test(NAME cli.precision.resume_other.message COMMAND ${FREEMO_CLI} train --resume --steps 3 --precision fp32
                                                         --no-progress -o ${_dir}/bf16.freemo)
set_tests_properties(cli.precision.resume_other.message PROPERTIES FIXTURES_REQUIRED cli_bf16
                     PASS_REGULAR_EXPRESSION "--precision differs from the run in [^\n]*\\(bf16\\)|cannot read|no such")
add_test(NAME cli.precision.resume_kept COMMAND ${FREEMO_CLI} train --resume --steps 3 --threads 1 --no-progress
                                                -o ${_dir}/bf16.freemo)
set_tests_properties(cli.precision.resume_kept PROPERTIES FIXTURES_REQUIRED cli_bf16 FIXTURES_SETUP cli_bf16_resumed
                     DEPENDS "cli.precision.recorded;cli.precision.resume_other;cli.precision.resume_other.message;\
cli.precision.fp32_forward_recorded;cli.precision.fp32_forward_resume_other"
                     PASS_REGULAR_EXPRESSION "wrote [^\n]*bf16\\.freemo \\(step 3\\)|${_no_bf16}|cannot read|no such")
add_test(NAME cli.precision.generate_fp32_from_bf16 COMMAND ${FREEMO_CLI} generate ${_fx}/audio/speech_a.wav
                                                            --model ${_dir}/bf16.freemo --samples 2
                                                            -o ${_dir}/from_bf16.npy)
set_tests_properties(cli.precision.generate_fp32_from_bf16 PROPERTIES FIXTURES_REQUIRED cli_bf16_resumed
                     PASS_REGULAR_EXPRESSION "wrote [^\n]*from_bf16\\.npy: 2 samples x 75 frames|cannot read|no such")
add_test(NAME cli.precision.generate_bf16 COMMAND ${FREEMO_CLI} generate ${_fx}/audio/speech_a.wav
                                                  --model ${CMAKE_BINARY_DIR}/cli_train/straight.freemo --samples 2
                                                  --precision bf16 -o ${_dir}/in_bf16.npy)
set_tests_properties(cli.precision.generate_bf16 PROPERTIES FIXTURES_REQUIRED cli_trained
                     PASS_REGULAR_EXPRESSION "wrote [^\n]*in_bf16\\.npy: 2 samples x 75 frames|${_no_bf16}")
add_test(NAME cli.precision.unknown COMMAND ${FREEMO_CLI} generate ${_fx}/audio/speech_a.wav --precision fp16
                                            -o ${_dir}/x.npy)
set_tests_properties(cli.precision.unknown PROPERTIES PASS_REGULAR_EXPRESSION "--precision: fp16 not in \\{fp32,bf16\\}")

add_test(NAME cli.precision.fp32_forward_recorded COMMAND ${FREEMO_CLI} inspect ${_dir}/bf16.freemo)
set_tests_properties(cli.precision.fp32_forward_recorded PROPERTIES FIXTURES_REQUIRED cli_bf16
                     PASS_REGULAR_EXPRESSION "train\\.fp32_forward = encoder,posterior|cannot read|no such file")
add_test(NAME cli.precision.fp32_forward_resume_other COMMAND ${FREEMO_CLI} train --resume --steps 3
                                                              --fp32-forward none --no-progress -o ${_dir}/bf16.freemo)
set_tests_properties(cli.precision.fp32_forward_resume_other PROPERTIES FIXTURES_REQUIRED cli_bf16
                     PASS_REGULAR_EXPRESSION
                     "--fp32-forward differs from the run in [^\n]*\\(encoder,posterior\\)|cannot read|no such")
add_test(NAME cli.precision.fp32_forward_none COMMAND ${FREEMO_CLI} train ${_common} --steps 1 --precision bf16
                                                      --fp32-forward none -o ${_dir}/bf16_none.freemo)
set_tests_properties(cli.precision.fp32_forward_none PROPERTIES FIXTURES_SETUP cli_bf16_none
                     PASS_REGULAR_EXPRESSION "wrote [^\n]*bf16_none\\.freemo \\(step 1\\)|${_no_bf16}")
add_test(NAME cli.precision.fp32_forward_none_recorded COMMAND ${FREEMO_CLI} inspect ${_dir}/bf16_none.freemo)
set_tests_properties(cli.precision.fp32_forward_none_recorded PROPERTIES FIXTURES_REQUIRED cli_bf16_none
                     PASS_REGULAR_EXPRESSION "train\\.fp32_forward = none|cannot read|no such file")
add_test(NAME cli.precision.fp32_forward_unknown COMMAND ${FREEMO_CLI} train ${_common} --steps 1 --precision bf16
                                                         --fp32-forward encoder,lstm -o ${_dir}/never.freemo)
set_tests_properties(cli.precision.fp32_forward_unknown PROPERTIES
                     PASS_REGULAR_EXPRESSION "--fp32-forward: fp32 parts: 'lstm' in 'encoder,lstm' is not a part")
add_test(NAME cli.precision.fp32_forward_needs_bf16 COMMAND ${FREEMO_CLI} train ${_common} --steps 1
                                                            --fp32-forward encoder -o ${_dir}/never.freemo)
set_tests_properties(cli.precision.fp32_forward_needs_bf16 PROPERTIES
                     PASS_REGULAR_EXPRESSION "--fp32-forward applies to --precision bf16 runs \\(this one runs in fp32\\)")

# A bf16 file written before train.fp32_forward existed (the key dropped from a copy) resumes as it ran: with every
# product in bf16 (`none`), which it then records, and another --fp32-forward is refused.
find_package(Python3 3.8 COMPONENTS Interpreter)
if(Python3_Interpreter_FOUND)
  add_test(NAME cli.precision.fp32_forward_legacy_file
           COMMAND Python3::Interpreter ${FREEMO_SOURCE_DIR}/tests/fixtures/checkpoints/drop_metadata.py
                   ${_dir}/bf16.freemo ${_dir}/bf16_legacy.freemo train.fp32_forward)
  set_tests_properties(cli.precision.fp32_forward_legacy_file PROPERTIES FIXTURES_REQUIRED cli_bf16
                       FIXTURES_SETUP cli_bf16_legacy PASS_REGULAR_EXPRESSION
                       "wrote [^\n]*bf16_legacy\\.freemo without train\\.fp32_forward|[Nn]o such file")
else()
  add_test(NAME cli.precision.fp32_forward_legacy_file
           COMMAND ${CMAKE_COMMAND} -E echo "cli.precision.fp32_forward_legacy_* need python3 (Debian: python3)")
  set_tests_properties(cli.precision.fp32_forward_legacy_file PROPERTIES FAIL_REGULAR_EXPRESSION "need python3"
                       FIXTURES_SETUP cli_bf16_legacy)
endif()
add_test(NAME cli.precision.fp32_forward_legacy_other COMMAND ${FREEMO_CLI} train --resume --steps 9
                                                              --fp32-forward encoder,posterior --no-progress
                                                              -o ${_dir}/bf16_legacy.freemo)
set_tests_properties(cli.precision.fp32_forward_legacy_other PROPERTIES FIXTURES_REQUIRED cli_bf16_legacy
                     PASS_REGULAR_EXPRESSION "--fp32-forward differs from the run in [^\n]*\\(none\\)|cannot read|no such")
add_test(NAME cli.precision.fp32_forward_legacy_resumed COMMAND ${FREEMO_CLI} train --resume --steps 9 --threads 1
                                                                --no-progress -o ${_dir}/bf16_legacy.freemo)
set_tests_properties(cli.precision.fp32_forward_legacy_resumed PROPERTIES FIXTURES_REQUIRED cli_bf16_legacy
                     FIXTURES_SETUP cli_bf16_legacy_resumed DEPENDS cli.precision.fp32_forward_legacy_other
                     PASS_REGULAR_EXPRESSION "wrote [^\n]*bf16_legacy\\.freemo \\(step 9\\)|${_no_bf16}|cannot read|no such")
add_test(NAME cli.precision.fp32_forward_legacy_recorded COMMAND ${FREEMO_CLI} inspect ${_dir}/bf16_legacy.freemo)
set_tests_properties(cli.precision.fp32_forward_legacy_recorded PROPERTIES FIXTURES_REQUIRED cli_bf16_legacy_resumed
                     PASS_REGULAR_EXPRESSION "train\\.fp32_forward = none|cannot read|no such file")

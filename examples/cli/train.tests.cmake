# Tests of `freemo train` and `freemo generate` (cmd_train.hpp, cmd_generate.hpp) with the small preset on the
# project's fixture dataset (tests/fixtures/dataset: clip_a for training, 11 c=1 and 11 c=0 windows) at batch 4.
#   cli.train.*       a 4-step run with checkpoints and a loss log; a run of 2 steps resumed to 4 gives the same
#                     file, byte for byte; refusals
#   cli.generate.*    motion for tests/fixtures/audio/speech_a.wav (2.76 s: 3 chunks = 75 frames) with the trained
#                     file, .npy and .json, every switch option; refusals
# Included by examples/CMakeLists.txt (FREEMO_CLI: the program's target; FREEMO_SOURCE_DIR: the repository root).
set(_manifest "${FREEMO_SOURCE_DIR}/tests/fixtures/dataset/manifest.txt")
set(_wav "${FREEMO_SOURCE_DIR}/tests/fixtures/audio/speech_a.wav")
set(_tg "${FREEMO_SOURCE_DIR}/tests/fixtures/textgrid/speech_a.TextGrid")
set(_dir "${CMAKE_BINARY_DIR}/cli_train")
file(MAKE_DIRECTORY "${_dir}")
set(_common --manifest ${_manifest} --preset small --batch 4 --threads 2 --seed 3 --no-progress)

add_test(NAME cli.train.run COMMAND ${FREEMO_CLI} train ${_common} --steps 4 --checkpoint-every 2
                                    --validate-every 2 --log ${_dir}/log.csv -o ${_dir}/straight.freemo)
set_tests_properties(cli.train.run PROPERTIES FIXTURES_SETUP cli_trained
                     PASS_REGULAR_EXPRESSION "train: 3 clips; windows c=1/c=0: train 11/11.*wrote [^\n]*straight\\.freemo \\(step 4\\)")
add_test(NAME cli.train.log COMMAND ${CMAKE_COMMAND} -E cat ${_dir}/log.csv)
set_tests_properties(cli.train.log PROPERTIES FIXTURES_REQUIRED cli_trained
                     PASS_REGULAR_EXPRESSION "^kind,step,total,[^\n]*\ntrain,1,[^\n]*\ntrain,2,[^\n]*\ntrain,3,[^\n]*\ntrain,4,")
add_test(NAME cli.train.inspect COMMAND ${FREEMO_CLI} inspect ${_dir}/straight.freemo)
set_tests_properties(cli.train.inspect PROPERTIES FIXTURES_REQUIRED cli_trained
                     PASS_REGULAR_EXPRESSION "checksums ok.*freemo.preset = small.*norm_stats\\.mean.*optim\\.exp_avg")

add_test(NAME cli.train.first_half COMMAND ${FREEMO_CLI} train ${_common} --steps 2 -o ${_dir}/resumed.freemo)
set_tests_properties(cli.train.first_half PROPERTIES FIXTURES_SETUP cli_half)
add_test(NAME cli.train.resume COMMAND ${FREEMO_CLI} train --resume --steps 4 --threads 1 --no-progress
                                       -o ${_dir}/resumed.freemo)
set_tests_properties(cli.train.resume PROPERTIES FIXTURES_REQUIRED cli_half FIXTURES_SETUP cli_resumed
                     PASS_REGULAR_EXPRESSION "wrote [^\n]*resumed\\.freemo \\(step 4\\)")
add_test(NAME cli.train.resume_same_file COMMAND ${CMAKE_COMMAND} -E compare_files ${_dir}/straight.freemo
                                                 ${_dir}/resumed.freemo)
set_tests_properties(cli.train.resume_same_file PROPERTIES FIXTURES_REQUIRED "cli_trained;cli_resumed")
add_test(NAME cli.train.resume_other_seed COMMAND ${FREEMO_CLI} train --resume --steps 6 --seed 4
                                                  -o ${_dir}/straight.freemo)
set_tests_properties(cli.train.resume_other_seed PROPERTIES FIXTURES_REQUIRED cli_trained
                     PASS_REGULAR_EXPRESSION "freemo: --resume: --seed differs from the run in")
# The default result does not depend on the machine: the default --shards is a fixed 1, and the thread count does not
# change the result, so 1, 2 and 3 threads write the same file, byte for byte (the former default, half the threads
# rounded up, gave 3 threads 2 shards).
foreach(_t 1 2 3)
  add_test(NAME cli.train.threads_${_t} COMMAND ${FREEMO_CLI} train --manifest ${_manifest} --batch 4 --seed 3 --steps 2
                                                --no-progress --threads ${_t} -o ${_dir}/threads_${_t}.freemo)
  set_tests_properties(cli.train.threads_${_t} PROPERTIES FIXTURES_SETUP cli_threads_${_t}
                       PASS_REGULAR_EXPRESSION "wrote [^\n]*threads_${_t}\\.freemo \\(step 2\\)")
endforeach()
foreach(_t 2 3)
  add_test(NAME cli.train.threads_1_${_t}_same_file COMMAND ${CMAKE_COMMAND} -E compare_files
                                                             ${_dir}/threads_1.freemo ${_dir}/threads_${_t}.freemo)
  set_tests_properties(cli.train.threads_1_${_t}_same_file PROPERTIES
                       FIXTURES_REQUIRED "cli_threads_1;cli_threads_${_t}")
endforeach()
add_test(NAME cli.train.threads_default_shards COMMAND ${FREEMO_CLI} inspect ${_dir}/threads_3.freemo)
set_tests_properties(cli.train.threads_default_shards PROPERTIES FIXTURES_REQUIRED cli_threads_3
                     PASS_REGULAR_EXPRESSION "train\\.shards = 1\n")
# --anneal-decay: recorded in the file; a resume keeps it and refuses another; out of [0, 1) is refused.
add_test(NAME cli.train.anneal_decay COMMAND ${FREEMO_CLI} train ${_common} --steps 2 --anneal-decay 0.5
                                             --log ${_dir}/anneal.csv -o ${_dir}/anneal.freemo)
set_tests_properties(cli.train.anneal_decay PROPERTIES FIXTURES_SETUP cli_anneal
                     PASS_REGULAR_EXPRESSION "wrote [^\n]*anneal\\.freemo \\(step 2\\)")
add_test(NAME cli.train.anneal_decay_recorded COMMAND ${FREEMO_CLI} inspect ${_dir}/anneal.freemo)
set_tests_properties(cli.train.anneal_decay_recorded PROPERTIES FIXTURES_REQUIRED cli_anneal
                     PASS_REGULAR_EXPRESSION "train\\.anneal_decay = 0\\.5\n")
# The log's last two columns are the KL and velocity weights: w - (w - 1e-5) 0.5^step, step 1: 0.500005 and
# 2.500005; step 2: 0.7500025 and 3.7500025 (the paper-era schedule would give 6e-5 and 0.00026 at step 1).
add_test(NAME cli.train.anneal_decay_weights COMMAND ${CMAKE_COMMAND} -E cat ${_dir}/anneal.csv)
set_tests_properties(cli.train.anneal_decay_weights PROPERTIES FIXTURES_REQUIRED cli_anneal
                     PASS_REGULAR_EXPRESSION "kl_weight,velocity_weight\ntrain,1,[^\n]*,0\\.50000[45][0-9]*,2\\.50000[45][0-9]*\ntrain,2,[^\n]*,0\\.750002[45][0-9]*,3\\.750002[45][0-9]*\n")
add_test(NAME cli.train.anneal_decay_resume_other COMMAND ${FREEMO_CLI} train --resume --steps 3 --anneal-decay 0.9
                                                          --no-progress -o ${_dir}/anneal.freemo)
set_tests_properties(cli.train.anneal_decay_resume_other PROPERTIES FIXTURES_REQUIRED cli_anneal
                     PASS_REGULAR_EXPRESSION "freemo: --resume: --anneal-decay differs from the run in [^\n]*\\(0\\.5\\)")
add_test(NAME cli.train.anneal_decay_resume_added COMMAND ${FREEMO_CLI} train --resume --steps 6 --anneal-decay 0.9
                                                          --no-progress -o ${_dir}/straight.freemo)
set_tests_properties(cli.train.anneal_decay_resume_added PROPERTIES FIXTURES_REQUIRED cli_trained
                     PASS_REGULAR_EXPRESSION "freemo: --resume: --anneal-decay differs from the run in [^\n]*own schedule")
foreach(_bad "no_manifest;train --preset small -o ${_dir}/x.freemo;^freemo: train: --manifest is required \\(unless --resume[^\n]*\n$"
             "preset;train --manifest ${_manifest} --preset huge -o ${_dir}/x.freemo;unknown model preset 'huge'"
             "batch;train --manifest ${_manifest} --batch 64 --steps 1 -o ${_dir}/x.freemo;a step needs 64 of each"
             "resume_missing;train --resume -o ${_dir}/missing.freemo;missing\\.freemo"
             "anneal_decay;train --manifest ${_manifest} --anneal-decay 1 --steps 1 -o ${_dir}/x.freemo;--anneal-decay must be in \\[0, 1\\), got 1"
             "unknown_option;train --manifest ${_manifest} --no-such-option -o ${_dir}/x.freemo;no-such-option")
  list(GET _bad 0 _name)
  list(GET _bad 1 _args)
  list(GET _bad 2 _regex)
  separate_arguments(_args)
  add_test(NAME cli.train.refuses.${_name} COMMAND ${FREEMO_CLI} ${_args})
  set_tests_properties(cli.train.refuses.${_name} PROPERTIES PASS_REGULAR_EXPRESSION "${_regex}")
  add_test(NAME cli.train.refuses.${_name}.status COMMAND ${FREEMO_CLI} ${_args})
  set_tests_properties(cli.train.refuses.${_name}.status PROPERTIES WILL_FAIL TRUE)
endforeach()

set(_model --model ${_dir}/straight.freemo)
foreach(_case "npy;--samples 3 -o ${_dir}/gen.npy;wrote [^\n]*gen\\.npy: 3 samples x 75 frames x 108 [^\n]*switch prosody: 011"
              "json;--samples 2 -o ${_dir}/gen.json;2 samples x 75 frames x 108"
              "keyword;--textgrid ${_tg} --samples 2 -o ${_dir}/k.npy;switch keyword [^\n]*: 101"
              "manual;--switch manual:0111 --samples 2 -o ${_dir}/m.npy;switch manual: 011"
              "bernoulli;--switch bernoulli:1 --samples 2 -o ${_dir}/b.npy;switch bernoulli 1: 111"
              "prosody_rate;--switch prosody:0.34 --samples 2 -o ${_dir}/pr.npy;switch prosody at rate 0.34: 010")
  list(GET _case 0 _name)
  list(GET _case 1 _args)
  list(GET _case 2 _regex)
  separate_arguments(_args)
  add_test(NAME cli.generate.${_name} COMMAND ${FREEMO_CLI} generate ${_wav} ${_model} ${_args})
  set_tests_properties(cli.generate.${_name} PROPERTIES FIXTURES_REQUIRED cli_trained PASS_REGULAR_EXPRESSION "${_regex}")
endforeach()
foreach(_bad "manual_short;--switch manual:01 -o ${_dir}/x.npy;gives 2 codes, the audio needs 3"
             "switch;--switch sometimes -o ${_dir}/x.npy;unknown --switch 'sometimes' \\(choose keyword, prosody, prosody:R, manual:0101\\.\\.\\. or bernoulli:P\\)"
             "extension;-o ${_dir}/x.txt;-o must end in \\.npy or \\.json"
             "bernoulli;--switch bernoulli:2 -o ${_dir}/x.npy;generate: --switch bernoulli:P needs a probability in \\[0, 1\\], got '2'"
             "bernoulli_text;--switch bernoulli:half -o ${_dir}/x.npy;generate: --switch bernoulli:P needs a probability in \\[0, 1\\], got 'half'"
             "manual_character;--switch manual:01x -o ${_dir}/x.npy;generate: --switch manual: character 3 is 'x'"
             "keyword_needs_textgrid;--switch keyword -o ${_dir}/x.npy;generate: --switch keyword needs the words: give --textgrid F\\.TextGrid"
             "textgrid_not_keyword;--switch prosody --textgrid ${_tg} -o ${_dir}/x.npy;generate: --textgrid is used by --switch keyword only"
             "prosody_rate;--switch prosody:0 -o ${_dir}/x.npy;needs a rate in \\(0, 1\\], got '0'"
             "initial;--initial ${FREEMO_SOURCE_DIR}/tests/fixtures/dataset/expected/clip_a_scale.npy -o ${_dir}/x.npy;--initial [^\n]* has shape")
  list(GET _bad 0 _name)
  list(GET _bad 1 _args)
  list(GET _bad 2 _regex)
  separate_arguments(_args)
  add_test(NAME cli.generate.refuses.${_name} COMMAND ${FREEMO_CLI} generate ${_wav} ${_model} ${_args})
  set_tests_properties(cli.generate.refuses.${_name} PROPERTIES FIXTURES_REQUIRED cli_trained
                       PASS_REGULAR_EXPRESSION "^freemo: [^\n]*${_regex}")
  add_test(NAME cli.generate.refuses.${_name}.status COMMAND ${FREEMO_CLI} generate ${_wav} ${_model} ${_args})
  set_tests_properties(cli.generate.refuses.${_name}.status PROPERTIES FIXTURES_REQUIRED cli_trained WILL_FAIL TRUE)
endforeach()
add_test(NAME cli.generate.refuses.not_a_model COMMAND ${FREEMO_CLI} generate ${_wav} --model ${FREEMO_SOURCE_DIR}/LICENSE
                                                          -o ${_dir}/x.npy)
set_tests_properties(cli.generate.refuses.not_a_model PROPERTIES
                     PASS_REGULAR_EXPRESSION "^freemo: [^\n]*LICENSE': not a freemo checkpoint")
add_test(NAME cli.generate.refuses.not_a_model.status COMMAND ${FREEMO_CLI} generate ${_wav} --model
                                                              ${FREEMO_SOURCE_DIR}/LICENSE -o ${_dir}/x.npy)
set_tests_properties(cli.generate.refuses.not_a_model.status PROPERTIES WILL_FAIL TRUE)
# The bundled model (examples/bundled/freemo-small.freemo) is what generate uses without --model: the bundled clip
# (11.89 s: 12 chunks = 300 frames), its keyword code, and the model's own statistics (the preset small).
add_test(NAME cli.generate.bundled COMMAND ${FREEMO_CLI} generate ${FREEMO_SOURCE_DIR}/examples/bundled/speech.wav
                                          --textgrid ${FREEMO_SOURCE_DIR}/examples/bundled/speech.TextGrid --samples 2
                                          -o ${_dir}/bundled.npy)
set_tests_properties(cli.generate.bundled PROPERTIES PASS_REGULAR_EXPRESSION
  "2 samples x 300 frames x 108 [^\n]*001111100110; model [^\n]*examples/bundled/freemo-small\\.freemo")
add_test(NAME cli.generate.bundled.inspect COMMAND ${FREEMO_CLI} inspect ${FREEMO_SOURCE_DIR}/examples/bundled/freemo-small.freemo)
set_tests_properties(cli.generate.bundled.inspect PROPERTIES PASS_REGULAR_EXPRESSION
  "checksums ok.*freemo.preset = small.*train.steps = 1500")
add_test(NAME bundled.model_size COMMAND ${CMAKE_COMMAND} -DF=${FREEMO_SOURCE_DIR}/examples/bundled/freemo-small.freemo
                                         -P ${FREEMO_SOURCE_DIR}/examples/bundled/check_size.cmake)
set_tests_properties(bundled.model_size PROPERTIES PASS_REGULAR_EXPRESSION "bundled model: [0-9]+ bytes, within 20 MB")

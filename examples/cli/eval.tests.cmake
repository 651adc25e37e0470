# Tests of `freemo eval` (cmd_eval.hpp) on the project's fixture dataset (tests/fixtures/dataset: clip_a training,
# clip_c test, 120 frames with 1.96 s of speech: 2 chunks) with the 4-step small model of train.tests.cmake
# (fixture cli_trained), and of `freemo train --no-rhythm-loss / --no-reg-loss / --no-vae`.
#   cli.eval.md / .md_table   the Markdown report: every row; the model with all codes 0 has diversity below 1e-5
#                             (its samples are identical up to the rounding of batched rows)
#   cli.eval.json             the JSON report with both ablation rows; --save-fgd-encoder writes the autoencoder
#   cli.eval.regression       --regression with a model trained with --no-vae: its row, diversity below 1e-5 though
#                             the switch has a 1 (z = 0 at every chunk); a model with its VAE is refused
#   cli.eval.keyword          a .TextGrid next to the audio selects the keyword switch
#   cli.*.smooth_seams        --smooth-seams of eval (the report says so) and of generate (the summary line)
#   cli.eval.save_samples*    --save-samples writes every row's .npy files, which freemo metrics reads
#   cli.eval.quality_*        the quality in detail (standard error, range, motion energy) and --quality-views
#   cli.eval.refuses.*        bad options and manifests
# Included by examples/CMakeLists.txt (FREEMO_CLI: the program's target; FREEMO_SOURCE_DIR: the repository root).
set(_fx "${FREEMO_SOURCE_DIR}/tests/fixtures")
set(_manifest "${_fx}/dataset/manifest.txt")
set(_dir "${CMAKE_BINARY_DIR}/cli_eval")
set(_model "${CMAKE_BINARY_DIR}/cli_train/straight.freemo")
file(MAKE_DIRECTORY "${_dir}/kw")
file(COPY_FILE "${_fx}/audio/speech_a.wav" "${_dir}/kw/speech.wav")
file(COPY_FILE "${_fx}/textgrid/speech_a.TextGrid" "${_dir}/kw/speech.TextGrid")
file(COPY_FILE "${_fx}/dataset/clip_a.npy" "${_dir}/kw/train.npy")
file(COPY_FILE "${_fx}/dataset/clip_a.npy" "${_dir}/kw/test.npy")
file(WRITE "${_dir}/kw/manifest.txt" "speech.wav train.npy train\nspeech.wav test.npy test\n")
file(WRITE "${_dir}/no_test.txt" "${_fx}/audio/speech_a.wav ${_fx}/dataset/clip_a.npy train\n")
file(WRITE "${_dir}/no_train.txt" "${_fx}/audio/speech_b.wav ${_fx}/dataset/clip_c.npy test\n")
set(_common --model ${_model} --samples 4 --quality-repeats 2 --no-progress)  # 2 quality repeats: fast

# _freemo_eval_report(NAME NEEDS REPORT RUN_REGEX SHOW_NAME SHOW_REGEX EVAL_OPTIONS...): cli.eval.NAME runs
# `freemo eval ${_common} EVAL_OPTIONS... -o REPORT` (fixtures NEEDS; it sets up cli_eval_NAME) and checks its summary
# line, cli.eval.SHOW_NAME prints REPORT and checks its text.
function(_freemo_eval_report name needs report run_regex show_name show_regex)
  add_test(NAME cli.eval.${name} COMMAND ${FREEMO_CLI} eval ${_common} ${ARGN} -o ${report})
  set_tests_properties(cli.eval.${name} PROPERTIES FIXTURES_REQUIRED "${needs}" FIXTURES_SETUP cli_eval_${name}
                       PASS_REGULAR_EXPRESSION "${run_regex}")
  add_test(NAME cli.eval.${show_name} COMMAND ${CMAKE_COMMAND} -E cat ${report})
  set_tests_properties(cli.eval.${show_name} PROPERTIES FIXTURES_REQUIRED cli_eval_${name}
                       PASS_REGULAR_EXPRESSION "${show_regex}")
endfunction()

_freemo_eval_report(md cli_trained ${_dir}/eval.md
  "wrote [^\n]*eval\\.md: 1 clips, 6 rows; FreeMo LVD [0-9.e-]+, Mean Velocity LVD [0-9.e-]+"
  md_table
  "switch prosody [01][01], [^\n]*\n.*\\| FreeMo \\| [0-9.e+-]+ \\| [0-9.e+-]+ \\| [0-9.e+-]+ \\| [0-9.e+-]+ \\| [0-9.e+-]+ \\| [0-9.e+-]+ \\| [0-9.e+-]+ \\|\n\\| FreeMo, all codes 0 \\(z = 0\\) \\| [0-9.e+-]+ \\| (0|[0-9.]+e-(0[6-9]|[1-9][0-9])) \\|.*\n\\| Last-step Velocity \\| [0-9.e+-]+ \\| – \\|.*\n\\| Mean Velocity \\|.*\n\\| Random real window \\(training split\\) \\|.*\n\\| Ground truth \\(reference\\) \\|"
  --manifest ${_manifest})
_freemo_eval_report(json cli_trained ${_dir}/eval.json "1 clips, 8 rows"
  json_rows "\"method\": \"FreeMo\",.*\"method\": \"FreeMo without L_r \\(ablation\\)\",.*\"method\": \"FreeMo without L_reg \\(ablation\\)\",.*\"method\": \"Mean Velocity\""
  --manifest ${_manifest} --ablation-no-rhythm ${_model} --ablation-no-reg ${_model}
  --save-fgd-encoder ${_dir}/fgd.freemo)
add_test(NAME cli.eval.fgd_encoder_saved COMMAND ${FREEMO_CLI} inspect ${_dir}/fgd.freemo)
set_tests_properties(cli.eval.fgd_encoder_saved PROPERTIES FIXTURES_REQUIRED cli_eval_json
                     PASS_REGULAR_EXPRESSION "protocol = freemo-fgd-v1")
_freemo_eval_report(keyword cli_trained ${_dir}/kw/eval.md "wrote [^\n]*eval\\.md: 1 clips"
  keyword_codes "switch keyword \\(speech\\.TextGrid\\) 101"
  --manifest ${_dir}/kw/manifest.txt)

# The deterministic regression baseline: a model trained without its VAE, its row in the report.
add_test(NAME cli.train.no_vae COMMAND ${FREEMO_CLI} train --manifest ${_manifest} --preset small --batch 4 --steps 2
                                       --threads 1 --no-progress --no-vae -o ${_dir}/regression.freemo)
set_tests_properties(cli.train.no_vae PROPERTIES FIXTURES_SETUP cli_regression
                     PASS_REGULAR_EXPRESSION "wrote [^\n]*regression\\.freemo \\(step 2\\)")
add_test(NAME cli.train.no_vae_recorded COMMAND ${FREEMO_CLI} inspect ${_dir}/regression.freemo)
set_tests_properties(cli.train.no_vae_recorded PROPERTIES FIXTURES_REQUIRED cli_regression
                     PASS_REGULAR_EXPRESSION "freemo\\.latent = off.*train\\.no_vae = 1")
_freemo_eval_report(regression "cli_trained;cli_regression" ${_dir}/regression.md "1 clips, 7 rows"
  regression_row
  "switch prosody (1[01]|01), [^\n]*\n.*\\| Deterministic regression \\(FreeMo without its VAE\\) \\| [0-9.e+-]+ \\| (0|[0-9.]+e-(0[6-9]|[1-9][0-9])) \\|"
  --manifest ${_manifest} --regression ${_dir}/regression.freemo)

# --switch-rate: the prosody switch at a rate (1 of the test clip's 2 chunks at 0.5).
_freemo_eval_report(switch_rate cli_trained ${_dir}/rate.md "1 clips, 6 rows"
  switch_rate_codes "switch prosody at rate 0\\.50*[1-9]*  *(01|10),"
  --manifest ${_manifest} --switch-rate 0.5)

# The official visualisation's seam smoothing (its numbers: tests/test_generate.cpp).
_freemo_eval_report(smooth_seams cli_trained ${_dir}/smooth.md "1 clips, 6 rows"
  smooth_seams_noted "chunk seams smoothed as the official visualisation"
  --manifest ${_manifest} --smooth-seams)
# The quality in detail: every row's standard error, range and motion energy; --quality-views adds the two views.
add_test(NAME cli.eval.quality_detail COMMAND ${CMAKE_COMMAND} -E cat ${_dir}/eval.md)
set_tests_properties(cli.eval.quality_detail PROPERTIES FIXTURES_REQUIRED cli_eval_md
                     PASS_REGULAR_EXPRESSION "\\| method \\| quality \\| ± s\\.e\\. \\| repeats' range \\| mean abs\\. velocity \\| mean abs\\. acceleration \\|\n[^\n]*\n\\| real training windows \\(the classifier's real side\\) \\| – \\| – \\| – \\| [0-9.e-]+ \\| [0-9.e-]+ \\|\n\\| FreeMo \\| [0-9.e-]+ \\| [0-9.e-]+ \\| [0-9.e-]+ – [0-9.e-]+ \\| [0-9.e-]+ \\| [0-9.e-]+ \\|")
_freemo_eval_report(quality_views cli_trained ${_dir}/views.json "1 clips, 6 rows"
  quality_views_scores "\"method\": \"FreeMo\",.*\"quality_views\": {\n *\"mean_pose\": {\n *\"score\": [0-9.e-]+,\n *\"score_se\": [0-9.e-]+\n *},\n *\"motion\": {\n *\"score\": [0-9.e-]+,"
  --manifest ${_manifest} --quality-views)
_freemo_eval_report(quality_views_md cli_trained ${_dir}/views.md "1 clips, 6 rows"
  quality_views_columns
  "\\| repeats' range \\| mean pose only \\| ± s\\.e\\. \\| motion only \\| ± s\\.e\\. \\|.*\n\\| FreeMo \\|( [0-9.e-]+ \\|)( [0-9.e-]+ \\|) [0-9.e-]+ – [0-9.e-]+ \\|( [0-9.e-]+ \\|)( [0-9.e-]+ \\|)( [0-9.e-]+ \\|)( [0-9.e-]+ \\|)( [0-9.e-]+ \\|)( [0-9.e-]+ \\|)\n"
  --manifest ${_manifest} --quality-views)

# --save-samples: every row's sequences and the real training windows as .npy files that other tools read.
_freemo_eval_report(save_samples cli_trained ${_dir}/samples.md "1 clips, 6 rows"
  save_samples_noted "every row's sequences saved in `[^`]*samples` \\(--save-samples\\)"
  --manifest ${_manifest} --save-samples ${_dir}/samples)
set(_saved real_train_windows freemo.clip0 all_codes_0.clip0 last_step_velocity.clip0 mean_velocity.clip0
           random_real_window.clip0 ground_truth.clip0)
list(TRANSFORM _saved PREPEND "${_dir}/samples/")
list(TRANSFORM _saved APPEND ".npy")
add_test(NAME cli.eval.save_samples_files COMMAND ${CMAKE_COMMAND} -E md5sum ${_saved})  # fails if one is missing
set_tests_properties(cli.eval.save_samples_files PROPERTIES FIXTURES_REQUIRED cli_eval_save_samples)
add_test(NAME cli.eval.save_samples_readable COMMAND ${FREEMO_CLI} metrics --pred ${_dir}/samples/freemo.clip0.npy
                                                     --gt ${_dir}/samples/ground_truth.clip0.npy)
set_tests_properties(cli.eval.save_samples_readable PROPERTIES FIXTURES_REQUIRED cli_eval_save_samples
                     PASS_REGULAR_EXPRESSION "\"samples\": 4")
add_test(NAME cli.generate.smooth_seams COMMAND ${FREEMO_CLI} generate ${_fx}/audio/speech_a.wav --model ${_model}
                                                --samples 2 --smooth-seams -o ${_dir}/smooth.npy)
set_tests_properties(cli.generate.smooth_seams PROPERTIES FIXTURES_REQUIRED cli_trained
                     PASS_REGULAR_EXPRESSION "wrote [^\n]*smooth\\.npy: 2 samples x 75 frames x 108 .*seams smoothed\\)")

foreach(_bad "extension;--manifest ${_manifest} -o ${_dir}/x.txt;-o must end in \\.md or \\.json"
             "split;--manifest ${_manifest} --split later -o ${_dir}/x.md;unknown --split 'later'"
             "no_test;--manifest ${_dir}/no_test.txt -o ${_dir}/x.md;has no clip in the test split"
             "no_train;--manifest ${_dir}/no_train.txt -o ${_dir}/x.md;has no training clip"
             "samples;--manifest ${_manifest} --samples 0 -o ${_dir}/x.md;--samples: must be at least 1, got 0"
             "switch_rate;--manifest ${_manifest} --switch-rate 2 -o ${_dir}/x.md;eval: --switch-rate must be in \\[0, 1\\], got 2\\.0+\n"
             "repeats;--manifest ${_manifest} --quality-repeats 0 -o ${_dir}/x.md;--quality-repeats: must be at least 1, got 0"
             "regression_with_vae;--manifest ${_manifest} --regression ${_model} -o ${_dir}/x.md;was trained with its VAE"
             "save_samples_not_a_folder;--manifest ${_manifest} --save-samples ${FREEMO_SOURCE_DIR}/LICENSE -o ${_dir}/x.md;cannot make the --save-samples folder"
             "not_a_model;--manifest ${_manifest} --ablation-no-reg ${FREEMO_SOURCE_DIR}/LICENSE -o ${_dir}/x.md;not a freemo checkpoint")
  list(GET _bad 0 _name)
  list(GET _bad 1 _args)
  list(GET _bad 2 _regex)
  separate_arguments(_args)
  add_test(NAME cli.eval.refuses.${_name} COMMAND ${FREEMO_CLI} eval --model ${_model} ${_args})
  set_tests_properties(cli.eval.refuses.${_name} PROPERTIES FIXTURES_REQUIRED cli_trained
                       PASS_REGULAR_EXPRESSION "^freemo: [^\n]*${_regex}")
  add_test(NAME cli.eval.refuses.${_name}.status COMMAND ${FREEMO_CLI} eval --model ${_model} ${_args})
  set_tests_properties(cli.eval.refuses.${_name}.status PROPERTIES FIXTURES_REQUIRED cli_trained WILL_FAIL TRUE)
endforeach()

# The ablation switches of freemo train: the weight goes to 0 and the file records it.
add_test(NAME cli.train.no_rhythm_loss COMMAND ${FREEMO_CLI} train --manifest ${_manifest} --preset small --batch 4
                                               --steps 2 --threads 1 --no-progress --no-rhythm-loss --no-reg-loss
                                               -o ${_dir}/ablation.freemo)
set_tests_properties(cli.train.no_rhythm_loss PROPERTIES FIXTURES_SETUP cli_ablation
                     PASS_REGULAR_EXPRESSION "wrote [^\n]*ablation\\.freemo \\(step 2\\)")
add_test(NAME cli.train.no_rhythm_loss_recorded COMMAND ${FREEMO_CLI} inspect ${_dir}/ablation.freemo)
set_tests_properties(cli.train.no_rhythm_loss_recorded PROPERTIES FIXTURES_REQUIRED cli_ablation
                     PASS_REGULAR_EXPRESSION "train\\.no_reg_loss = 1.*train\\.no_rhythm_loss = 1")

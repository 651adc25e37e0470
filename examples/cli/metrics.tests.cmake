# Tests of `freemo metrics` (examples/cli/cmd_metrics.hpp) on the small float32 inputs that
# tests/reference/metrics_reference.py writes to tests/golden/metrics/cli: a 50-frame ground truth, 2 generated samples
# of 50 frames, 150 frames of "real" motion, a copy of the ground truth x1000 (other units) and a 2-frame file with a
# NaN. The numbers below are numpy's, from tests/golden/metrics/cli/expected.txt (printed to 17 digits by the program,
# matched here on their first 7-9 significant digits; the program computes them in double from the float32 files).
#
# Included by examples/CMakeLists.txt (FREEMO_CLI: the program's target; FREEMO_SOURCE_DIR: the repository root).
set(_m "${FREEMO_SOURCE_DIR}/tests/golden/metrics/cli")
set(_wav "${FREEMO_SOURCE_DIR}/tests/fixtures/audio/speech_a.wav")
set(_ae "${CMAKE_CURRENT_BINARY_DIR}/metrics_test_fgd_encoder.freemo")

function(_freemo_metrics name regex)
  add_test(NAME cli.metrics.${name} COMMAND ${FREEMO_CLI} metrics ${ARGN})
  set_tests_properties(cli.metrics.${name} PROPERTIES PASS_REGULAR_EXPRESSION "${regex}")
endfunction()

# The syncing, diversity and per-frame metrics on the arm-and-hand points, against numpy.
foreach(_check "lvd;\"lvd\": 0\\.04756006" "diversity;\"diversity\": 0\\.2379521" "l1div;\"l1div\": 18\\.50086"
               "pck;\"pck\": 0\\.08857142" "l1;\"l1\": 0\\.2472652"
               "skips;\"beat_align\": \"needs --audio\"[^}]*\"fgd\": \"needs --fgd-encoder")
  list(GET _check 0 _what)
  list(GET _check 1 _regex)
  _freemo_metrics(${_what} "${_regex}" --pred ${_m}/pred.npy --gt ${_m}/gt.npy --pck-alpha 0.02)
endforeach()
_freemo_metrics(pck_default_alpha "\"pck\": 1\\.0" --pred ${_m}/pred.npy --gt ${_m}/gt.npy)
_freemo_metrics(all_points "\"lvd\": 0\\.04709439" --pred ${_m}/pred.npy --gt ${_m}/gt.npy --points all)
# One sample of (frames, 108): no diversity, said why.
_freemo_metrics(one_sample "\"diversity\": \"needs at least 2 samples\"" --pred ${_m}/gt.npy --gt ${_m}/gt.npy)
_freemo_metrics(self_lvd "\"lvd\": 0\\.0," --pred ${_m}/gt.npy --gt ${_m}/gt.npy)
# Baselines, against numpy's Last-step and Mean Velocity (one run: --real also trains the FGD and quality networks).
_freemo_metrics(baselines
                "\"last_step_velocity\": {\n *\"lvd\": 0\\.04243344[^}]*},\n *\"mean_velocity\": {\n *\"lvd\": 0\\.05819720[^}]*},\n *\"random_real_window\": {\n *\"lvd\": [0-9]"
                --pred ${_m}/pred.npy --gt ${_m}/gt.npy --baselines --real ${_m}/real.npy)
_freemo_metrics(baselines_without_real "\"baselines.random_real_window\": \"needs --real R\\.npy\""
                --pred ${_m}/pred.npy --gt ${_m}/gt.npy --baselines)
# BeatAlign with the speech; FGD and quality trained from --real by their protocols.
_freemo_metrics(beat_align "\"beat_align\": 0\\.[0-9]+,\n *\"beat_align_gt\": 0\\.[0-9]"
                --pred ${_m}/pred.npy --gt ${_m}/gt.npy --audio ${_wav})
_freemo_metrics(real_trains_networks
                "\"protocol\": \"freemo-fgd-v1\",\n *\"windows\": 6,\n *\"seed\": 1,\n *\"steps\": 400[^}]*}[^}]*\"fgd\": [0-9][^\n]*\n *\"quality\": {\n *\"score\": 0\\.[0-9]+,[^}]*\"train_real\": 3"
                --pred ${_m}/pred.npy --gt ${_m}/gt.npy --real ${_m}/real.npy)
# Train and save the FGD autoencoder alone, then use the checkpoint.
_freemo_metrics(train_fgd_encoder "\"saved\": \"[^\"]*metrics_test_fgd_encoder\\.freemo\"\n *}\n}\n$"
                --real ${_m}/real.npy --train-fgd-encoder ${_ae})
set_tests_properties(cli.metrics.train_fgd_encoder PROPERTIES FIXTURES_SETUP freemo_metrics_ae)
_freemo_metrics(fgd_encoder "\"fgd\": [0-9]" --pred ${_m}/pred.npy --gt ${_m}/gt.npy --fgd-encoder ${_ae})
set_tests_properties(cli.metrics.fgd_encoder PROPERTIES FIXTURES_REQUIRED freemo_metrics_ae)

# Bad input: exit status 1 (WILL_FAIL) and one line "freemo: <reason>" (the .message twin).
function(_freemo_metrics_fails name regex)
  add_test(NAME cli.metrics.${name} COMMAND ${FREEMO_CLI} metrics ${ARGN})
  set_tests_properties(cli.metrics.${name} PROPERTIES WILL_FAIL TRUE)
  add_test(NAME cli.metrics.${name}.message COMMAND ${FREEMO_CLI} metrics ${ARGN})
  set_tests_properties(cli.metrics.${name}.message PROPERTIES PASS_REGULAR_EXPRESSION "${regex}"
                       FAIL_REGULAR_EXPRESSION "\n[^\n]")
endfunction()
_freemo_metrics_fails(nan "^freemo: metrics: prediction '[^']*nan\\.npy' holds a non-finite value \\(nan\\) at flat index 113\n$"
                      --pred ${_m}/nan.npy --gt ${_m}/gt.npy)
_freemo_metrics_fails(units "^freemo: metrics: the prediction '[^']*units\\.npy' spreads over [^\n]*different units[^\n]*--no-unit-check\n$"
                      --pred ${_m}/units.npy --gt ${_m}/gt.npy)
_freemo_metrics_fails(gt_rank "^freemo: metrics: the ground truth '[^']*pred\\.npy' has shape \\(2, 50, 108\\), expected \\(frames, 108\\)\n$"
                      --pred ${_m}/pred.npy --gt ${_m}/pred.npy)
_freemo_metrics_fails(width "^freemo: metrics: ground truth '[^']*gt\\.npy' has shape \\(50, 6\\), expected [^\n]*108[^\n]*\n$"
                      --pred ${_m}/pred.npy --gt ${FREEMO_SOURCE_DIR}/tests/golden/metrics/lvd/gt.npy)
_freemo_metrics_fails(too_short "^freemo: freemo::eval::lvd: 50 frames [^\n]*at least 52 frames are needed\n$"
                      --pred ${_m}/pred.npy --gt ${_m}/gt.npy --lvd-begin 40)
_freemo_metrics_fails(missing "^freemo: [^\n]*no_such\\.npy[^\n]*\n$" --pred ${_m}/no_such.npy --gt ${_m}/gt.npy)
_freemo_metrics_fails(no_inputs "^freemo: metrics: give --pred P\\.npy and --gt G\\.npy[^\n]*\n$")
_freemo_metrics_fails(train_needs_real "^freemo: metrics: --train-fgd-encoder needs [^\n]*--real R\\.npy\n$"
                      --train-fgd-encoder ${CMAKE_CURRENT_BINARY_DIR}/never.freemo)
_freemo_metrics_fails(not_a_checkpoint "^freemo: [^\n]*gt\\.npy[^\n]*\n$"
                      --pred ${_m}/pred.npy --gt ${_m}/gt.npy --fgd-encoder ${_m}/gt.npy)
# --fgd-against real compares with the windows of --real, so it needs them.
_freemo_metrics_fails(fgd_against_real_needs_real
                      "^freemo: metrics: --fgd-against real needs the real motion: give --real R\\.npy\n$"
                      --pred ${_m}/pred.npy --gt ${_m}/gt.npy --fgd-encoder ${_ae} --fgd-against real)
set_tests_properties(cli.metrics.fgd_against_real_needs_real cli.metrics.fgd_against_real_needs_real.message
                     PROPERTIES FIXTURES_REQUIRED freemo_metrics_ae)
_freemo_metrics_fails(bad_points "^freemo: metrics: unknown --points 'hands' \\(choose arms_hands or all\\)\n$"
                      --pred ${_m}/pred.npy --gt ${_m}/gt.npy --points hands)

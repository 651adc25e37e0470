# Malformed inputs across the subcommands, each refused with status 1 and one line "freemo: ..." that names the file
# (or option) and says what is wrong in plain words:
#   cli.bad_input.<name>   the inputs are written by tests/fixtures/bad_inputs/make_bad_inputs.py (cli.bad_input.setup):
#                          a WAV declaring 0 Hz, a WAV of one sample, a float WAV holding a NaN, bytes that are no audio, an empty file,
#                          a motion of 0 frames, one with every point missing, one that never moves, TextGrids with a
#                          1 MB line, a 1 MB class name and NaN times; also /dev/zero and a folder as the speech.
# Each case runs through program.tests.cmake's script mode (status 1, nothing on standard output, one line matching).
# Included by examples/CMakeLists.txt (FREEMO_CLI: the program's target; FREEMO_SOURCE_DIR: the repository root).
find_package(Python3 3.8 COMPONENTS Interpreter)
set(_in "${CMAKE_BINARY_DIR}/cli_bad_inputs")
set(_out "${CMAKE_BINARY_DIR}/cli_bad_inputs/out")
file(MAKE_DIRECTORY "${_out}")
if(Python3_Interpreter_FOUND)
  add_test(NAME cli.bad_input.setup COMMAND Python3::Interpreter
                                            ${FREEMO_SOURCE_DIR}/tests/fixtures/bad_inputs/make_bad_inputs.py ${_in})
else()
  add_test(NAME cli.bad_input.setup COMMAND ${CMAKE_COMMAND} -E echo "cli.bad_input.* need python3 (Debian: python3)")
  set_tests_properties(cli.bad_input.setup PROPERTIES FAIL_REGULAR_EXPRESSION "need python3")
endif()
set_tests_properties(cli.bad_input.setup PROPERTIES FIXTURES_SETUP cli_bad_inputs)

function(_freemo_bad_input name regex)
  string(REPLACE ";" "|" _a "${ARGN}")
  add_test(NAME cli.bad_input.${name} COMMAND ${CMAKE_COMMAND} "-DPROGRAM=$<TARGET_FILE:${FREEMO_CLI}>" "-DARGS=${_a}"
           "-DREGEX=^freemo: ${regex}" -P ${FREEMO_SOURCE_DIR}/examples/cli/program.tests.cmake)
  set_tests_properties(cli.bad_input.${name} PROPERTIES FIXTURES_REQUIRED cli_bad_inputs)
endfunction()

set(_fx ${FREEMO_SOURCE_DIR}/tests/fixtures)
set(_speech ${_fx}/audio/speech_a.wav)
set(_motion ${_fx}/render/wave.npy)

# Audio.
_freemo_bad_input(zero_hz "audio file '[^']*zero_hz\\.wav' declares a sample rate of 0 Hz in its header"
                  features ${_in}/zero_hz.wav -o ${_out}/f.npy)
_freemo_bad_input(zero_hz_info "audio file '[^']*zero_hz\\.wav' declares a sample rate of 0 Hz"
                  features --info ${_in}/zero_hz.wav)
_freemo_bad_input(generate_one_sample
                  "generate: '[^']*one_sample\\.wav' is 0\\.0000[0-9]+ s long, shorter than one [a-z_]+ frame"
                  generate ${_in}/one_sample.wav -o ${_out}/g.npy)
# The speech of `render` is read by the kit's audio reader for every output: the page never embeds what the video
# refuses, and the video gives the reader's reason rather than ffmpeg's.
foreach(_ext html mp4)
  _freemo_bad_input(render_${_ext}_garbage_audio "audio file '[^']*garbage\\.wav' cannot be decoded"
                    render ${_motion} --audio ${_in}/garbage.wav -o ${_out}/garbage.${_ext})
  _freemo_bad_input(render_${_ext}_empty_audio "audio file '[^']*empty\\.wav' is empty \\(0 bytes\\)"
                    render ${_motion} --audio ${_in}/empty.wav -o ${_out}/empty.${_ext})
  _freemo_bad_input(render_${_ext}_nan_audio
                    "audio file '[^']*nan\\.wav' holds a non-finite sample \\(nan\\) at frame 1000"
                    render ${_motion} --audio ${_in}/nan.wav -o ${_out}/nan.${_ext})
  _freemo_bad_input(render_${_ext}_zero_hz_audio "audio file '[^']*zero_hz\\.wav' declares a sample rate of 0 Hz"
                    render ${_motion} --audio ${_in}/zero_hz.wav -o ${_out}/zero_hz.${_ext})
  _freemo_bad_input(render_${_ext}_device_audio "cannot read audio file '/dev/zero': it is not a regular file"
                    render ${_motion} --audio /dev/zero -o ${_out}/device.${_ext})
  _freemo_bad_input(render_${_ext}_folder_audio "cannot read audio file '[^']*out': it is a directory"
                    render ${_motion} --audio ${_out} -o ${_out}/folder.${_ext})
endforeach()

# Motion.
_freemo_bad_input(render_zero_frames "render: '[^']*zero_frames\\.npy' holds no frames: nothing to draw"
                  render ${_in}/zero_frames.npy -o ${_out}/zero.html)
_freemo_bad_input(metrics_zero_frames "metrics: prediction '[^']*zero_frames\\.npy' holds no frames \\(shape \\(0, 108\\)\\)"
                  metrics --pred ${_in}/zero_frames.npy --gt ${_fx}/render/truth.npy)
_freemo_bad_input(metrics_all_missing "metrics: every point of the prediction '[^']*all_missing\\.npy' is missing"
                  metrics --pred ${_in}/all_missing.npy --gt ${_fx}/render/truth.npy)
_freemo_bad_input(metrics_still
                  "metrics: the prediction '[^']*still\\.npy' holds the same value everywhere \\(spread 0\\)[^\n]*--no-unit-check"
                  metrics --pred ${_in}/still.npy --gt ${_fx}/render/truth.npy)
_freemo_bad_input(convert_2d_to_bvh "cannot write '[^']*flat\\.bvh': BVH export needs a 3D motion"
                  convert ${_fx}/render/truth.npy -o ${_out}/flat.bvh)
_freemo_bad_input(convert_many_to_csv "cannot write '[^']*many\\.csv': CSV output holds one motion, the input has 2"
                  convert ${_motion} -o ${_out}/many.csv)

# TextGrid (read by `switch --textgrid`).
_freemo_bad_input(textgrid_long_line
                  "[^\n]*long_line\\.TextGrid:9: not a valid TextGrid: unexpected text 'x+\\.\\.\\. \\(1048576 characters\\)' where a label"
                  switch ${_speech} --textgrid ${_in}/long_line.TextGrid)
_freemo_bad_input(textgrid_long_class
                  "[^\n]*long_class\\.TextGrid:10: not a valid TextGrid: tier 1 has class \"x+\\.\\.\\. \\(1048576 characters\\)\", not"
                  switch ${_speech} --textgrid ${_in}/long_class.TextGrid)
_freemo_bad_input(textgrid_nan_xmin "[^\n]*nan_xmin\\.TextGrid:4: not a valid TextGrid: the file's xmin 'nan' is not a finite number"
                  switch ${_speech} --textgrid ${_in}/nan_xmin.TextGrid)
_freemo_bad_input(textgrid_nan_time
                  "[^\n]*nan_time\\.TextGrid:17: not a valid TextGrid: interval 1 of 1 of tier 1 \\('words'\\): xmax 'nan' is not a finite number"
                  switch ${_speech} --textgrid ${_in}/nan_time.TextGrid)

# Outputs.
_freemo_bad_input(output_folder_missing "cannot write '[^']*f\\.npy': the folder '[^']*no_such_folder' does not exist"
                  features ${_speech} -o ${_out}/no_such_folder/f.npy)

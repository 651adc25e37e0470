# Tests of `freemo features` (examples/cli/cmd_features.hpp) on the project's audio fixtures (tests/fixtures/audio).
#
# Included by examples/CMakeLists.txt (FREEMO_CLI: the program's target; FREEMO_SOURCE_DIR: the repository root).
# Run as a script (cmake -DNPY=... -DSHAPE=... -P features.tests.cmake) it checks that NPY is a float32 .npy file of
# that shape: the output tests below use it that way.

if(CMAKE_SCRIPT_MODE_FILE)
  if(NOT EXISTS "${NPY}")
    message(FATAL_ERROR "${NPY} was not written")
  endif()
  file(READ "${NPY}" _magic LIMIT 6 HEX)
  if(NOT _magic STREQUAL "934e554d5059")
    message(FATAL_ERROR "${NPY} is not a .npy file (magic ${_magic})")
  endif()
  file(READ "${NPY}" _header OFFSET 10 LIMIT 118)  # after magic, version and length (which hold NUL bytes)
  string(FIND "${_header}" "'descr': '<f4'" _descr)
  string(FIND "${_header}" "'shape': ${SHAPE}" _shape)
  if(_descr LESS 0 OR _shape LESS 0)
    message(FATAL_ERROR "${NPY}: expected float32 of shape ${SHAPE}, header: ${_header}")
  endif()
  # The data section holds exactly frames x coefficients float32 values after the (64- or 128-byte) header.
  string(REGEX MATCHALL "[0-9]+" _dims "${SHAPE}")
  list(GET _dims 0 _rows)
  list(GET _dims 1 _cols)
  file(SIZE "${NPY}" _size)
  math(EXPR _data "${_rows} * ${_cols} * 4")
  math(EXPR _head "${_size} - ${_data}")
  if(NOT (_head EQUAL 64 OR _head EQUAL 128))
    message(FATAL_ERROR "${NPY}: ${_size} bytes do not hold a header and ${_rows} x ${_cols} float32 values")
  endif()
  message(STATUS "${NPY}: float32 ${SHAPE}, ${_size} bytes")
  return()
endif()

set(_audio "${FREEMO_SOURCE_DIR}/tests/fixtures/audio")
set(_out "${CMAKE_BINARY_DIR}/cli-features")
file(MAKE_DIRECTORY "${_out}")
set(_one_line "^freemo: [^\n]+\n$")

# --info: header facts of a 16 kHz mono int16 WAV and of a 44.1 kHz stereo float WAV.
add_test(NAME cli.features.info COMMAND ${FREEMO_CLI} features --info ${_audio}/speech_a.wav)
set_tests_properties(cli.features.info PROPERTIES PASS_REGULAR_EXPRESSION
  "sample rate: 16000 Hz\nchannels: 1\nduration: 2\\.764 s \\(44225 samples per channel\\)\ncontainer: WAV\nsample format: PCM_16\n$")
add_test(NAME cli.features.info_stereo_float COMMAND ${FREEMO_CLI} features --info ${_audio}/speech_a_stereo44k_float.wav)
set_tests_properties(cli.features.info_stereo_float PROPERTIES PASS_REGULAR_EXPRESSION
  "sample rate: 44100 Hz\nchannels: 2\nduration: 0\\.400 s \\(17640 samples per channel\\)\n.*sample format: FLOAT\n$")
add_test(NAME cli.features.info_flac COMMAND ${FREEMO_CLI} features --info ${_audio}/speech_a.flac)
set_tests_properties(cli.features.info_flac PROPERTIES PASS_REGULAR_EXPRESSION "container: FLAC\nsample format: PCM_16\n$")

# Each preset's output shape for speech_a (44225 samples at 16 kHz):
#   psf_paper: 1 + ceil((44225 - 400) / 160) = 275 frames x 13;  psf_dev: 1 + ceil((44225 - 400) / 640) = 70 x 64;
#   kaldi (snip edges): 1 + floor((44225 - 400) / 160) = 274 x 13.
foreach(_case "psf_paper;(275, 13)" "psf_dev;(70, 64)" "kaldi;(274, 13)")
  list(GET _case 0 _preset)
  list(GET _case 1 _shape)
  add_test(NAME cli.features.${_preset}
           COMMAND ${FREEMO_CLI} features ${_audio}/speech_a.wav --preset ${_preset} -o ${_out}/speech_a.${_preset}.npy)
  set_tests_properties(cli.features.${_preset} PROPERTIES FIXTURES_SETUP cli_features_${_preset}
    PASS_REGULAR_EXPRESSION "wrote .*speech_a\\.${_preset}\\.npy: [0-9]+ frames x [0-9]+ coefficients \\(${_preset}")
  add_test(NAME cli.features.${_preset}.npy
           COMMAND ${CMAKE_COMMAND} -DNPY=${_out}/speech_a.${_preset}.npy "-DSHAPE=${_shape}"
                   -P ${CMAKE_CURRENT_LIST_FILE})
  set_tests_properties(cli.features.${_preset}.npy PROPERTIES FIXTURES_REQUIRED cli_features_${_preset})
endforeach()
# The default preset is psf_paper; other containers and channel layouts are decoded, downmixed and resampled.
add_test(NAME cli.features.default_preset_flac COMMAND ${FREEMO_CLI} features ${_audio}/speech_a.flac -o ${_out}/a_flac.npy)
set_tests_properties(cli.features.default_preset_flac PROPERTIES
  PASS_REGULAR_EXPRESSION "275 frames x 13 coefficients \\(psf_paper, 100\\.00 frames/s")
add_test(NAME cli.features.stereo44k COMMAND ${FREEMO_CLI} features ${_audio}/speech_a_stereo44k_float.wav --preset kaldi
                                                                     -o ${_out}/stereo.npy)
set_tests_properties(cli.features.stereo44k PROPERTIES PASS_REGULAR_EXPRESSION "frames x 13 coefficients \\(kaldi")

# Bad input: exit status 1 (WILL_FAIL) and exactly one line "freemo: <reason>" (the .message twin).
function(_freemo_features_fails name regex)
  add_test(NAME cli.features.${name} COMMAND ${FREEMO_CLI} ${ARGN})
  set_tests_properties(cli.features.${name} PROPERTIES WILL_FAIL TRUE)
  add_test(NAME cli.features.${name}.message COMMAND ${FREEMO_CLI} ${ARGN})
  set_tests_properties(cli.features.${name}.message PROPERTIES PASS_REGULAR_EXPRESSION "${regex}"
                       FAIL_REGULAR_EXPRESSION "\n[^\n]")  # a second line
endfunction()
_freemo_features_fails(missing_file "^freemo: cannot read audio file '.*no_such\\.wav': no such file\n$"
                       features ${_audio}/no_such.wav -o ${_out}/x.npy)
_freemo_features_fails(missing_file_info "^freemo: cannot read audio file '.*no_such\\.wav'"
                       features --info ${_audio}/no_such.wav)
_freemo_features_fails(not_audio "^freemo: audio file '.*LICENSE' cannot be decoded: [^\n]+\n$"
                       features ${FREEMO_SOURCE_DIR}/LICENSE -o ${_out}/x.npy)
_freemo_features_fails(not_audio_info "^freemo: audio file '.*LICENSE' cannot be decoded"
                       features --info ${FREEMO_SOURCE_DIR}/LICENSE)
_freemo_features_fails(directory "^freemo: cannot read audio file '.*audio': it is a directory\n$"
                       features ${_audio} -o ${_out}/x.npy)
_freemo_features_fails(unknown_preset
                       "^freemo: features: unknown preset 'htk' \\(choose psf_paper, psf_dev or kaldi\\)\n$"
                       features ${_audio}/speech_a.wav --preset htk -o ${_out}/x.npy)
_freemo_features_fails(no_output "^freemo: features: no output file \\(give -o OUT\\.npy, or --info\\)\n$"
                       features ${_audio}/speech_a.wav)
_freemo_features_fails(unwritable_output "^freemo: cannot write '.*no_such_dir/x\\.npy'"
                       features ${_audio}/speech_a.wav -o ${_out}/no_such_dir/x.npy)

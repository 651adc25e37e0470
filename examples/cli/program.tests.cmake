# Tests of the program's own behaviour (examples/cli/main.cpp, command.hpp), for every subcommand:
#   cli.refuses.*   a command line it refuses (an unknown option or subcommand, a missing argument, a value a check
#                   refuses: a negative, fractional or zero count, size or seed) exits with status 1 and prints exactly
#                   one line "freemo: <message>" on standard error and nothing on standard output
#   cli.help.*      --help (of the program and of each subcommand) and --version exit 0; --help shows the defaults
#
# Included by examples/CMakeLists.txt (FREEMO_CLI: the program's target; FREEMO_SOURCE_DIR: the repository root).
# Run as a script (cmake -DPROGRAM=P "-DARGS=a|b|c" [-DSTATUS=0] [-DREGEX=R] [-DSTDOUT_FILE=F] -P
# program.tests.cmake) it runs P with the arguments ARGS ('|' between them), standard output into F when given
# (/dev/full: a write that fails), and checks its exit status (1 unless STATUS is given); with status 1 that
# standard output is empty and standard error one line "freemo: ..." matching R; with status 0 that standard error
# is empty and standard output matches R.

if(CMAKE_SCRIPT_MODE_FILE)
  string(REPLACE "|" ";" _args "${ARGS}")
  if(NOT DEFINED STATUS)
    set(STATUS 1)
  endif()
  if(DEFINED STDOUT_FILE)  # standard output into this file (e.g. /dev/full: a write that fails)
    execute_process(COMMAND "${PROGRAM}" ${_args} RESULT_VARIABLE _rc OUTPUT_FILE "${STDOUT_FILE}"
                    ERROR_VARIABLE _err)
    set(_out "")
  else()
    execute_process(COMMAND "${PROGRAM}" ${_args} RESULT_VARIABLE _rc OUTPUT_VARIABLE _out ERROR_VARIABLE _err)
  endif()
  if(NOT "${_rc}" STREQUAL "${STATUS}")
    message(FATAL_ERROR "freemo ${_args}: exit status ${_rc}, expected ${STATUS}\nstdout: ${_out}\nstderr: ${_err}")
  endif()
  if(STATUS EQUAL 0)
    if(NOT _err STREQUAL "")
      message(FATAL_ERROR "freemo ${_args}: wrote to standard error: ${_err}")
    endif()
    set(_text "${_out}")
  else()
    if(NOT _out STREQUAL "")
      message(FATAL_ERROR "freemo ${_args}: wrote to standard output: ${_out}")
    endif()
    if(NOT _err MATCHES "^freemo: [^\n]+\n$")
      message(FATAL_ERROR "freemo ${_args}: standard error is not one line \"freemo: <message>\":\n${_err}")
    endif()
    set(_text "${_err}")
  endif()
  if(DEFINED REGEX AND NOT _text MATCHES "${REGEX}")
    message(FATAL_ERROR "freemo ${_args}: the output does not match '${REGEX}':\n${_text}")
  endif()
  return()
endif()

set(_freemo_program_tests "${CMAKE_CURRENT_LIST_FILE}")
set(_d "${CMAKE_BINARY_DIR}/cli_program")  # no file is written there: every case stops before any work
# cli.<name>: `freemo ARGN` exits with `status`; its message (status 1) or its standard output (status 0) matches regex.
function(_freemo_program_case name status regex)
  string(REPLACE ";" "|" _a "${ARGN}")
  add_test(NAME cli.${name} COMMAND ${CMAKE_COMMAND} "-DPROGRAM=$<TARGET_FILE:${FREEMO_CLI}>" "-DARGS=${_a}"
                                    -DSTATUS=${status} "-DREGEX=${regex}" -P ${_freemo_program_tests})
endfunction()

# Output that cannot be written: standard output on a full device is an error (status 1), not a silent success.
if(EXISTS /dev/full)
  foreach(_case "switch;switch;${FREEMO_SOURCE_DIR}/tests/fixtures/audio/speech_a.wav"
                "inspect;inspect;${FREEMO_SOURCE_DIR}/examples/bundled/freemo-small.freemo"
                "features_info;features;--info;${FREEMO_SOURCE_DIR}/tests/fixtures/audio/speech_a.wav"
                "help;--help")
    list(POP_FRONT _case _name)
    string(REPLACE ";" "|" _a "${_case}")
    add_test(NAME cli.refuses.full_stdout.${_name}
             COMMAND ${CMAKE_COMMAND} "-DPROGRAM=$<TARGET_FILE:${FREEMO_CLI}>" "-DARGS=${_a}" -DSTATUS=1
                     -DSTDOUT_FILE=/dev/full "-DREGEX=^freemo: cannot write to standard output" -P ${_freemo_program_tests})
  endforeach()
endif()
# Frame rates: between 0.01 and 1000 fps (convert --fps 1e9 asked for terabytes; 1e-300 gave no frame at all).
foreach(_case "convert_fps_huge;convert;a.bvh;-o;${_d}/x.npy;--fps;1e9"
              "convert_input_fps_tiny;convert;a.npy;-o;${_d}/x.csv;--input-fps;1e-300"
              "render_fps_tiny;render;a.npy;-o;${_d}/x.html;--fps;1e-9")
  list(POP_FRONT _case _name)
  _freemo_program_case(refuses.${_name} 1 "the frame rate must be between 0.01 and 1000 fps, not " ${_case})
endforeach()
# Inputs that are not regular files, and sizes over the limits (docs/reliability.md).
_freemo_program_case(refuses.inspect_device 1 "'/dev/zero': it is not a regular file" inspect /dev/zero)
_freemo_program_case(refuses.generate_model_device 1 "'/dev/urandom': it is not a regular file"
                     generate a.wav --model /dev/urandom -o ${_d}/x.npy)
_freemo_program_case(refuses.generate_samples_huge 1 "--samples must be 1 to 1024, not 1000000"
                     generate a.wav --samples 1000000 -o ${_d}/x.npy)
_freemo_program_case(refuses.generate_audio_device 1 "'/dev/zero': it is not a regular file"
                     generate /dev/zero -o ${_d}/x.npy)
# freemo features: -o must be a .npy file other than the input.
_freemo_program_case(refuses.features_own_input 1 "is the input file itself"
                     features ${FREEMO_SOURCE_DIR}/tests/fixtures/audio/speech_a.wav
                     -o ${FREEMO_SOURCE_DIR}/tests/fixtures/audio/speech_a.wav)
_freemo_program_case(refuses.features_extension 1 "-o must end in .npy, got '[^']*x.wav'"
                     features ${FREEMO_SOURCE_DIR}/tests/fixtures/audio/speech_a.wav -o ${_d}/x.wav)

# Command lines CLI11 refuses.
_freemo_program_case(refuses.unknown_option 1 "^freemo: The following argument was not expected: --no-such-option\n$"
                     --no-such-option)
_freemo_program_case(refuses.unknown_subcommand 1 "^freemo: unknown subcommand 'nosuch' \\(run `freemo --help`"
                     nosuch)
_freemo_program_case(refuses.unknown_subcommand_option 1 "not expected: --no-such-option"
                     generate a.wav --no-such-option -o ${_d}/x.npy)
_freemo_program_case(refuses.missing_required 1 "^freemo: --manifest is required\n$"
                     eval --model ${_d}/m.freemo -o ${_d}/r.md)
_freemo_program_case(refuses.missing_positional 1 "^freemo: input is required\n$" generate -o ${_d}/x.npy)
_freemo_program_case(refuses.missing_value 1 "^freemo: --manifest: 1 required TEXT missing\n$" train --manifest)
_freemo_program_case(refuses.not_a_number 1 "^freemo: Could not convert: --lr = fast\n$"
                     train --lr fast -o ${_d}/x.freemo)

# Counts, sizes and seeds: whole numbers, >= 1 where 0 means nothing (CLI11 alone read -1 as 2^64 - 1).
set(_gen generate a.wav -o ${_d}/x.npy)
set(_eval eval --model ${_d}/m.freemo --manifest ${_d}/m.txt -o ${_d}/r.md)
set(_train train --manifest ${_d}/m.txt -o ${_d}/x.freemo)
set(_metrics metrics --pred ${_d}/p.npy --gt ${_d}/g.npy)
foreach(_case "generate.samples_negative;--samples;-3;expected a whole number >= 1, got '-3'"
              "generate.samples_zero;--samples;0;must be at least 1, got 0"
              "generate.samples_fraction;--samples;1.5;expected a whole number >= 1, got '1\\.5'"
              "generate.seed_negative;--seed;-1;expected a whole number >= 0, got '-1'"
              "eval.samples_negative;--samples;-1;expected a whole number >= 1"
              "eval.seed_negative;--seed;-2;expected a whole number >= 0"
              "eval.metric_seed_negative;--metric-seed;-1;expected a whole number >= 0"
              "eval.quality_repeats_zero;--quality-repeats;0;must be at least 1, got 0"
              "train.steps_negative;--steps;-1;expected a whole number >= 1, got '-1'"
              "train.steps_zero;--steps;0;must be at least 1, got 0"
              "train.batch_negative;--batch;-1;expected a whole number >= 1, got '-1'"
              "train.batch_zero;--batch;0;must be at least 1"
              "train.threads_negative;--threads;-2;expected a whole number >= 0"
              "train.shards_negative;--shards;-1;expected a whole number >= 1"
              "train.shards_zero;--shards;0;must be at least 1"
              "train.stride_zero;--stride;0;must be at least 1"
              "train.seed_negative;--seed;-1;expected a whole number >= 0"
              "train.seed_hex;--seed;0x10;expected a whole number >= 0, got '0x10'"
              "train.seed_too_large;--seed;18446744073709551616;'18446744073709551616' is too large"
              "train.validate_every_negative;--validate-every;-1;expected a whole number >= 0"
              "train.checkpoint_every_fraction;--checkpoint-every;2.5;expected a whole number >= 0, got '2\\.5'"
              "metrics.lvd_begin_negative;--lvd-begin;-1;expected a whole number >= 0"
              "metrics.lvd_end_trim_negative;--lvd-end-trim;-10;expected a whole number >= 0"
              "metrics.beat_order_zero;--beat-order;0;must be at least 1"
              "metrics.metric_seed_negative;--metric-seed;-1;expected a whole number >= 0"
              "metrics.seed;--seed;1;metrics generates nothing. the protocols' seed is --metric-seed"
              "convert.sample_negative;--sample;-1;expected a whole number >= 0, got '-1'")
  list(GET _case 0 _name)
  list(GET _case 1 _option)
  list(GET _case 2 _value)
  list(GET _case 3 _regex)
  string(REGEX REPLACE "\\..*" "" _sub "${_name}")
  if(_sub STREQUAL "generate")
    set(_cmd ${_gen})
  elseif(_sub STREQUAL "eval")
    set(_cmd ${_eval})
  elseif(_sub STREQUAL "train")
    set(_cmd ${_train})
  elseif(_sub STREQUAL "metrics")
    set(_cmd ${_metrics})
  else()
    set(_cmd convert a.npy -o ${_d}/x.npy)
  endif()
  _freemo_program_case(refuses.${_name} 1 "^freemo: ${_option}: ${_regex}" ${_cmd} ${_option} ${_value})
endforeach()

# --help and --version print on standard output and exit 0; --help shows each option's default.
_freemo_program_case(help.status 0 "Usage: freemo \\[OPTIONS\\] \\[SUBCOMMAND\\].*generate" --help)
_freemo_program_case(help.none 0 "Usage: freemo \\[OPTIONS\\] \\[SUBCOMMAND\\]")
_freemo_program_case(version.status 0 "^freemo [0-9]+\\.[0-9]+\\.[0-9]+\n$" --version)
# cli.help.<subcommand>: the help lists these options with these defaults, in this order.
set(_help_generate "--samples UINT:POSITIVE=64" "--seed UINT=0")
set(_help_eval "--split TEXT=test" "--samples UINT:POSITIVE=64" "--seed UINT=0" "--metric-seed UINT=1"
               "--switch-rate FLOAT=0" "--quality-repeats UINT:POSITIVE=16")
set(_help_train "--preset TEXT=small" "--steps UINT:POSITIVE=50000" "--seed UINT=1" "--batch UINT:POSITIVE=64"
                "--threads UINT=0" "--shards UINT:POSITIVE=1" "--lr FLOAT=0\\.0001" "--losses TEXT=paper"
                "--stride UINT:POSITIVE=1" "--validate-every UINT=500" "--checkpoint-every UINT=1000"
                "--label-scale FLOAT=0")
set(_help_metrics "--fps FLOAT=25" "--points TEXT=arms_hands" "--lvd-begin UINT=25" "--lvd-end-trim UINT=10"
                  "--pck-alpha FLOAT=0\\.2" "--sigma FLOAT=0\\.1" "--beat-order UINT:POSITIVE=3"
                  "--fgd-against TEXT=gt" "--metric-seed UINT=1")
set(_help_convert "--input-fps FLOAT:FPS=25")
set(_help_render "--fps FLOAT:FPS=25" "--skeleton TEXT=freemo54" "--size TEXT=480x540")
set(_help_features "--preset TEXT=psf_paper")
set(_help_switch "--detector TEXT" "--rate FLOAT")
set(_help_inspect "checkpoint TEXT REQUIRED")
foreach(_sub generate eval train metrics convert render features switch inspect)
  set(_regex "^[^\n]*\nUsage: freemo ${_sub} ")
  foreach(_o IN LISTS _help_${_sub})
    string(APPEND _regex ".*\n  ${_o}[ \n]")
  endforeach()
  _freemo_program_case(help.${_sub} 0 "${_regex}" ${_sub} --help)
endforeach()

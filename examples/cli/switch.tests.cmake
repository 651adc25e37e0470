# Tests of `freemo switch` (examples/cli/cmd_switch.hpp) on the project's fixtures: tests/fixtures/audio/speech_a.wav
# ("The quick brown fox jumps over the dog.", 2.764 s: 3 chunks) and its hand-aligned words
# tests/fixtures/textgrid/speech_a.TextGrid ("The" at 0.01 s -> chunk 0, "the" at 1.80 s -> chunk 2: keyword code
# 101; docs/switch.md). The prosody code 011 is the onset-density rule on the onsets 5, 8, 6 per chunk (median 6).
#
# Included by examples/CMakeLists.txt (FREEMO_CLI: the program's target; FREEMO_SOURCE_DIR: the repository root).
set(_audio "${FREEMO_SOURCE_DIR}/tests/fixtures/audio")
set(_tg "${FREEMO_SOURCE_DIR}/tests/fixtures/textgrid")

add_test(NAME cli.switch.keyword COMMAND ${FREEMO_CLI} switch ${_audio}/speech_a.wav --detector keyword
                                         --textgrid ${_tg}/speech_a.TextGrid)
set_tests_properties(cli.switch.keyword PROPERTIES PASS_REGULAR_EXPRESSION "^101\n$")
add_test(NAME cli.switch.default_with_textgrid COMMAND ${FREEMO_CLI} switch ${_audio}/speech_a.wav
                                                       --textgrid ${_tg}/speech_a.TextGrid)
set_tests_properties(cli.switch.default_with_textgrid PROPERTIES PASS_REGULAR_EXPRESSION "^101\n$")
add_test(NAME cli.switch.prosody COMMAND ${FREEMO_CLI} switch ${_audio}/speech_a.wav --detector prosody
                                         --textgrid ${_tg}/speech_a.TextGrid)
set_tests_properties(cli.switch.prosody PROPERTIES PASS_REGULAR_EXPRESSION "^011\n$")
add_test(NAME cli.switch.default_without_textgrid COMMAND ${FREEMO_CLI} switch ${_audio}/speech_a.wav)
set_tests_properties(cli.switch.default_without_textgrid PROPERTIES PASS_REGULAR_EXPRESSION "^011\n$")
# --rate: the chunks with the most onsets (5, 8, 6): round(0.34 * 3) = 1 -> chunk 1; round(2/3 * 3) = 2 -> 1 and 2;
# 1 -> every chunk.
foreach(_rate "0.34;010" "0.6667;011" "1;111")
  list(GET _rate 0 _r)
  list(GET _rate 1 _code)
  add_test(NAME cli.switch.prosody_rate_${_r} COMMAND ${FREEMO_CLI} switch ${_audio}/speech_a.wav --rate ${_r})
  set_tests_properties(cli.switch.prosody_rate_${_r} PROPERTIES PASS_REGULAR_EXPRESSION "^${_code}\n$")
endforeach()
# The FLAC copy holds the same samples: the same codes.
add_test(NAME cli.switch.flac COMMAND ${FREEMO_CLI} switch ${_audio}/speech_a.flac)
set_tests_properties(cli.switch.flac PROPERTIES PASS_REGULAR_EXPRESSION "^011\n$")
# A TextGrid longer than the audio (4.6 s against 2.76 s): a warning, and the codes of the audio's 3 chunks
# (switch_rules.TextGrid: "the" at 0 -> 0; "of" at 2.5 -> 2; "with" at 3.4 -> the last chunk).
foreach(_check "warning;warning: the TextGrid '[^\n]*switch_rules\\.TextGrid' spans 4\\.6 s, the audio 2\\.76406 s\n"
               "codes;(^|\n)101\n")
  list(GET _check 0 _what)
  list(GET _check 1 _regex)
  add_test(NAME cli.switch.length_mismatch.${_what} COMMAND ${FREEMO_CLI} switch ${_audio}/speech_a.wav
                                                            --textgrid ${_tg}/switch_rules.TextGrid)
  set_tests_properties(cli.switch.length_mismatch.${_what} PROPERTIES PASS_REGULAR_EXPRESSION "${_regex}")
endforeach()

# Bad input: exit status 1 (WILL_FAIL) and exactly one line "freemo: <reason>" (the .message twin).
function(_freemo_switch_fails name regex)
  add_test(NAME cli.switch.${name} COMMAND ${FREEMO_CLI} ${ARGN})
  set_tests_properties(cli.switch.${name} PROPERTIES WILL_FAIL TRUE)
  add_test(NAME cli.switch.${name}.message COMMAND ${FREEMO_CLI} ${ARGN})
  set_tests_properties(cli.switch.${name}.message PROPERTIES PASS_REGULAR_EXPRESSION "${regex}"
                       FAIL_REGULAR_EXPRESSION "\n[^\n]")  # a second line
endfunction()
_freemo_switch_fails(keyword_needs_textgrid
                     "^freemo: switch: --detector keyword needs the words: give --textgrid F\\.TextGrid\n$"
                     switch ${_audio}/speech_a.wav --detector keyword)
_freemo_switch_fails(unknown_detector "^freemo: switch: unknown --detector 'words' \\(choose keyword or prosody\\)\n$"
                     switch ${_audio}/speech_a.wav --detector words)
# --detector takes a detector's name; the rate is --rate (`freemo generate --switch prosody:R` has the other forms).
_freemo_switch_fails(detector_with_rate
                     "^freemo: switch: unknown --detector 'prosody:0\\.5' \\(choose keyword or prosody\\)\n$"
                     switch ${_audio}/speech_a.wav --detector prosody:0.5)
_freemo_switch_fails(rate_keyword "^freemo: switch: --rate is an option of the prosody detector\n$"
                     switch ${_audio}/speech_a.wav --textgrid ${_tg}/speech_a.TextGrid --rate 0.5)
_freemo_switch_fails(rate_range "^freemo: switch: --rate must be in \\(0, 1\\], got 1\\.5[0-9]*\n$"
                     switch ${_audio}/speech_a.wav --rate 1.5)
# A rate that is not a number: the command line parser's refusal (exit status 104, like every unparsable option).
add_test(NAME cli.switch.rate_not_number COMMAND ${FREEMO_CLI} switch ${_audio}/speech_a.wav --rate half)
set_tests_properties(cli.switch.rate_not_number PROPERTIES WILL_FAIL TRUE)
add_test(NAME cli.switch.rate_not_number.message COMMAND ${FREEMO_CLI} switch ${_audio}/speech_a.wav --rate half)
set_tests_properties(cli.switch.rate_not_number.message PROPERTIES PASS_REGULAR_EXPRESSION "Could not convert: --rate = half")
_freemo_switch_fails(missing_audio "^freemo: cannot read audio file '.*no_such\\.wav': no such file\n$"
                     switch ${_audio}/no_such.wav)
_freemo_switch_fails(missing_audio_keyword "^freemo: cannot read audio file '.*no_such\\.wav': no such file\n$"
                     switch ${_audio}/no_such.wav --textgrid ${_tg}/speech_a.TextGrid)
_freemo_switch_fails(not_audio "^freemo: audio file '.*LICENSE' cannot be decoded: [^\n]+\n$"
                     switch ${FREEMO_SOURCE_DIR}/LICENSE)
_freemo_switch_fails(missing_textgrid "^freemo: [^\n]*no_such\\.TextGrid[^\n]*\n$"
                     switch ${_audio}/speech_a.wav --textgrid ${_tg}/no_such.TextGrid)
_freemo_switch_fails(bad_textgrid "^freemo: .*truncated\\.TextGrid:[0-9]+: not a valid TextGrid: [^\n]+\n$"
                     switch ${_audio}/speech_a.wav --textgrid ${_tg}/truncated.TextGrid)

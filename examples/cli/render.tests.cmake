# `freemo render`: tests the subcommand on the project's own synthetic fixtures (tests/fixtures/render,
# tests/fixtures/audio) and its one-line errors (the library's render tests are tests/test_render*.cpp).
# ffmpeg/ffprobe/chromium are found by the tests themselves: missing ones fail the tests, never skip them.
if(NOT TARGET freemo::render)
  message(FATAL_ERROR "freemo render's tests need Cairo (Debian: libcairo2-dev; install-deps.sh installs it)")
endif()

set(_fx ${FREEMO_SOURCE_DIR}/tests/fixtures/render)
set(_speech ${FREEMO_SOURCE_DIR}/tests/fixtures/audio/speech_a.wav)
set(_out ${CMAKE_CURRENT_BINARY_DIR}/render-test)
file(MAKE_DIRECTORY ${_out})

add_test(NAME cli.render.mp4 COMMAND ${FREEMO_CLI} render ${_fx}/wave.npy --audio ${_speech} -o ${_out}/wave.mp4)
set_tests_properties(cli.render.mp4 PROPERTIES PASS_REGULAR_EXPRESSION
                     "^wrote [^\n]*wave.mp4 \\(MP4, 960x540, with sound\\): 2 panels, 69 frames at 25 fps \\(2.76 s\\)\n$")
add_test(NAME cli.render.compare_gif
         COMMAND ${FREEMO_CLI} render ${_fx}/wave.npy --compare ${_fx}/truth.npy --samples 1 --size 240x270
                 -o ${_out}/compare.gif)
set_tests_properties(cli.render.compare_gif PROPERTIES PASS_REGULAR_EXPRESSION
                     "\\(GIF, 480x270, no sound\\): 2 panels, 69 frames at 25 fps")
add_test(NAME cli.render.html
         COMMAND ${FREEMO_CLI} render ${_fx}/wave.npy --compare ${_fx}/truth.npy --audio ${_speech} -o ${_out}/wave.html)
set_tests_properties(cli.render.html PROPERTIES PASS_REGULAR_EXPRESSION
                     "\\(web page, [0-9]+ KiB\\): 3 views: 4 panels, 69 frames at 25 fps \\(2.76 s\\)")
add_test(NAME cli.render.fps COMMAND ${FREEMO_CLI} render ${_fx}/truth.npy --fps 50 -o ${_out}/fps.html)
set_tests_properties(cli.render.fps PROPERTIES PASS_REGULAR_EXPRESSION "1 panel, 69 frames at 50 fps \\(1.38 s\\)")

# One-line errors (each checked for failing and for its message).
function(_freemo_render_error name regex)
  add_test(NAME cli.render.${name} COMMAND ${FREEMO_CLI} render ${ARGN})
  set_tests_properties(cli.render.${name} PROPERTIES WILL_FAIL TRUE)
  add_test(NAME cli.render.${name}.message COMMAND ${FREEMO_CLI} render ${ARGN})
  set_tests_properties(cli.render.${name}.message PROPERTIES PASS_REGULAR_EXPRESSION "^freemo: ${regex}[^\n]*\n$")
endfunction()
_freemo_render_error(unknown_extension "'[^\n]*x.avi': unknown output format '.avi' \\(use .mp4, .gif or .html\\)"
                     ${_fx}/wave.npy -o ${_out}/x.avi)
_freemo_render_error(bad_sample "--samples '0,7': sample 7 does not exist \\(the file has 2 samples, 0 to 1\\)"
                     ${_fx}/wave.npy --samples 0,7 -o ${_out}/x.mp4)
_freemo_render_error(bad_sample_text "--samples 'one': 'one' is not a sample index"
                     ${_fx}/wave.npy --samples one -o ${_out}/x.html)
_freemo_render_error(compare_shape "--compare motion is 10 frames x 54 points x 2D, the motion is 69 frames"
                     ${_fx}/wave.npy --compare ${_fx}/short.npy -o ${_out}/x.mp4)
_freemo_render_error(missing_audio "cannot read audio file '[^\n]*nope.wav': no such file"
                     ${_fx}/wave.npy --audio ${_out}/nope.wav -o ${_out}/x.mp4)
_freemo_render_error(bad_size "--size '480x': expected WIDTHxHEIGHT" ${_fx}/wave.npy --size 480x -o ${_out}/x.mp4)
# Under the sanitizer build, fontconfig's process-lifetime allocations (reached through the captions' text) are not
# leaks of ours: suppress those, and only those, for the tests that draw frames.
set_tests_properties(cli.render.mp4 cli.render.compare_gif PROPERTIES
                     ENVIRONMENT "LSAN_OPTIONS=suppressions=${_fx}/lsan-fontconfig.supp:print_suppressions=0")

# Without ffmpeg on PATH (an empty PATH folder): a clear error, not a crash.
set(_nopath ${_out}/empty-path)
file(MAKE_DIRECTORY ${_nopath})
add_test(NAME cli.render.missing_ffmpeg COMMAND ${CMAKE_COMMAND} -E env PATH=${_nopath}
                                              $<TARGET_FILE:${FREEMO_CLI}> render ${_fx}/wave.npy -o ${_out}/x.mp4)
set_tests_properties(cli.render.missing_ffmpeg PROPERTIES PASS_REGULAR_EXPRESSION
                     "^freemo: ffmpeg was not found on PATH: .mp4 output needs it \\(Debian package ffmpeg\\)\n$")

# Missing points through the command line, end to end, on a capture skeleton without face joints
# (tests/fixtures/motion/capture_noface.bvh: clip_a of the dataset fixtures on ZEGGS-named joints, no nose, eyes or
# ears): convert -> train (refused without a nose, then on the approximated nose) -> generate -> metrics -> render.
#   cli.missing.*   the eyes and ears are NaN in the converted .npy, recorded by the trained model, generated as NaN /
#                   null, listed by freemo metrics as left out, and the page renders
# The library side (formats, localisation, statistics, losses, generation, drawing) is tests/test_missing_points.cpp.
# Included by examples/CMakeLists.txt (FREEMO_CLI: the program's target; FREEMO_SOURCE_DIR: the repository root).
set(_bvh "${FREEMO_SOURCE_DIR}/tests/fixtures/motion/capture_noface.bvh")
set(_wav "${FREEMO_SOURCE_DIR}/tests/fixtures/audio/speech_a.wav")
set(_dir "${CMAKE_BINARY_DIR}/cli_missing")
file(MAKE_DIRECTORY "${_dir}")
file(WRITE "${_dir}/no_nose.txt" "\"${_wav}\" no_nose.npy train\n")
file(WRITE "${_dir}/capture.txt" "\"${_wav}\" capture.npy train\n")

add_test(NAME cli.missing.convert_no_nose
         COMMAND ${FREEMO_CLI} convert ${_bvh} -o ${_dir}/no_nose.npy --skeleton freemo54 --to-2d)
set_tests_properties(cli.missing.convert_no_nose PROPERTIES FIXTURES_SETUP cli_missing_no_nose
                     PASS_REGULAR_EXPRESSION "1 motion, 80 frames x 54 points x 2D at 25 fps, skeleton freemo54")
add_test(NAME cli.missing.train_without_nose
         COMMAND ${FREEMO_CLI} train --manifest ${_dir}/no_nose.txt --preset small --batch 4 --steps 1 --no-progress
                 -o ${_dir}/never.freemo)
set_tests_properties(cli.missing.train_without_nose PROPERTIES FIXTURES_REQUIRED cli_missing_no_nose
                     PASS_REGULAR_EXPRESSION
                     "freemo: [^\n]*no_nose.txt:1: motion file '[^\n]*no_nose.npy': the Nose is missing in every frame[^\n]*--approximate-nose")

add_test(NAME cli.missing.convert
         COMMAND ${FREEMO_CLI} convert ${_bvh} -o ${_dir}/capture.npy --skeleton freemo54 --to-2d --approximate-nose)
set_tests_properties(cli.missing.convert PROPERTIES FIXTURES_SETUP cli_missing_capture
                     PASS_REGULAR_EXPRESSION "1 motion, 80 frames x 54 points x 2D at 25 fps")
add_test(NAME cli.missing.train
         COMMAND ${FREEMO_CLI} train --manifest ${_dir}/capture.txt --preset small --batch 4 --steps 2 --seed 2
                 --no-progress -o ${_dir}/capture.freemo)
set_tests_properties(cli.missing.train PROPERTIES FIXTURES_REQUIRED cli_missing_capture
                     FIXTURES_SETUP cli_missing_model
                     PASS_REGULAR_EXPRESSION "windows c=1/c=0: train 11/11[^\n]*\ntrain: points missing in every training frame [^\n]*: REye LEye REar LEar\n")
add_test(NAME cli.missing.inspect COMMAND ${FREEMO_CLI} inspect ${_dir}/capture.freemo)
set_tests_properties(cli.missing.inspect PROPERTIES FIXTURES_REQUIRED cli_missing_model
                     PASS_REGULAR_EXPRESSION "freemo.absent_points = 8,9,10,11\n")
add_test(NAME cli.missing.generate
         COMMAND ${FREEMO_CLI} generate ${_wav} --model ${_dir}/capture.freemo --samples 2 --switch manual:101
                 -o ${_dir}/generated.npy)
set_tests_properties(cli.missing.generate PROPERTIES FIXTURES_REQUIRED cli_missing_model
                     FIXTURES_SETUP cli_missing_generated PASS_REGULAR_EXPRESSION "2 samples x 75 frames x 108")
add_test(NAME cli.missing.generate_json
         COMMAND ${FREEMO_CLI} generate ${_wav} --model ${_dir}/capture.freemo --samples 1 --switch manual:101
                 -o ${_dir}/generated.json)
set_tests_properties(cli.missing.generate_json PROPERTIES FIXTURES_REQUIRED cli_missing_model
                     FIXTURES_SETUP cli_missing_json)
# In each frame of the official JSON: numbers for Nose .. LWrist, then null for REye x .. LEar y, then numbers.
set(_num "-?[0-9.]+e?-?[0-9]*,")
add_test(NAME cli.missing.json_null COMMAND ${CMAKE_COMMAND} -E cat ${_dir}/generated.json)
set_tests_properties(cli.missing.json_null PROPERTIES FIXTURES_REQUIRED cli_missing_json PASS_REGULAR_EXPRESSION
  "^\\[\\[\\[${_num}${_num}${_num}${_num}${_num}${_num}${_num}${_num}${_num}${_num}${_num}${_num}${_num}${_num}${_num}${_num}null,null,null,null,null,null,null,null,-?[0-9]")
# The generated eyes and ears are NaN throughout, so are the converted ground truth's: left out of every metric.
add_test(NAME cli.missing.metrics
         COMMAND ${FREEMO_CLI} metrics --pred ${_dir}/generated.npy --gt ${_dir}/capture.npy --no-unit-check)
set_tests_properties(cli.missing.metrics PROPERTIES FIXTURES_REQUIRED "cli_missing_generated;cli_missing_capture"
                     PASS_REGULAR_EXPRESSION "\"missing_points\": \\[\n *\"REye\",\n *\"LEye\",\n *\"REar\",\n *\"LEar\"\n *\\]")
add_test(NAME cli.missing.render COMMAND ${FREEMO_CLI} render ${_dir}/generated.npy --audio ${_wav}
                                         -o ${_dir}/generated.html)
set_tests_properties(cli.missing.render PROPERTIES FIXTURES_REQUIRED cli_missing_generated
                     PASS_REGULAR_EXPRESSION "\\(web page, [0-9]+ KiB\\): [^\n]*75 frames at 25 fps")
# --mask-missing: the missing points out of every loss term; recorded in the file (and so kept by --resume).
add_test(NAME cli.missing.train_mask
         COMMAND ${FREEMO_CLI} train --manifest ${_dir}/capture.txt --preset small --batch 4 --steps 2 --seed 2
                 --mask-missing --no-progress -o ${_dir}/masked.freemo)
set_tests_properties(cli.missing.train_mask PROPERTIES FIXTURES_REQUIRED cli_missing_capture
                     FIXTURES_SETUP cli_missing_masked PASS_REGULAR_EXPRESSION "wrote [^\n]*masked.freemo \\(step 2\\)")
add_test(NAME cli.missing.train_mask_recorded COMMAND ${FREEMO_CLI} inspect ${_dir}/masked.freemo)
set_tests_properties(cli.missing.train_mask_recorded PROPERTIES FIXTURES_REQUIRED cli_missing_masked
                     PASS_REGULAR_EXPRESSION "train.mask_missing = 1\n")
add_test(NAME cli.missing.train_mask_resume_other
         COMMAND ${FREEMO_CLI} train --resume --steps 3 --no-progress -o ${_dir}/capture.freemo --mask-missing)
set_tests_properties(cli.missing.train_mask_resume_other PROPERTIES FIXTURES_REQUIRED cli_missing_model
                     PASS_REGULAR_EXPRESSION "freemo: --resume: --mask-missing differs from the run in")

# `freemo convert`: conversions between the motion formats on the project's own fixtures, and one-line errors.
set(_fx ${FREEMO_SOURCE_DIR}/tests/fixtures/motion)
set(_out ${CMAKE_CURRENT_BINARY_DIR}/convert-test)
file(MAKE_DIRECTORY ${_out})

add_test(NAME cli.convert.bvh_to_npy COMMAND ${FREEMO_CLI} convert ${_fx}/tiny.bvh -o ${_out}/tiny.npy)
set_tests_properties(cli.convert.bvh_to_npy PROPERTIES
                     PASS_REGULAR_EXPRESSION "wrote .*tiny.npy \\(npy\\): 1 motion, 3 frames x 8 points x 3D at 25 fps")
add_test(NAME cli.convert.bvh_joints_to_2d_csv
         COMMAND ${FREEMO_CLI} convert ${_fx}/tiny.bvh -o ${_out}/tiny.csv --joints Head_end,Hips --to-2d --fps 50)
set_tests_properties(cli.convert.bvh_joints_to_2d_csv PROPERTIES
                     PASS_REGULAR_EXPRESSION "\\(CSV\\): 1 motion, 5 frames x 2 points x 2D at 50 fps")
add_test(NAME cli.convert.bvh_to_freemo54
         COMMAND ${FREEMO_CLI} convert ${_fx}/tiny.bvh -o ${_out}/tiny54.json --skeleton freemo54 --to-2d)
set_tests_properties(cli.convert.bvh_to_freemo54 PROPERTIES
                     PASS_REGULAR_EXPRESSION "3 frames x 54 points x 2D at 25 fps, skeleton freemo54")
add_test(NAME cli.convert.openpose_to_json
         COMMAND ${FREEMO_CLI} convert ${_fx}/openpose -o ${_out}/op.json --input-fps 30 --fps 15)
set_tests_properties(cli.convert.openpose_to_json PROPERTIES
                     PASS_REGULAR_EXPRESSION "\\(official JSON\\): 1 motion, 2 frames x 54 points x 2D at 15 fps")
add_test(NAME cli.convert.openpose_to_openpose
         COMMAND ${FREEMO_CLI} convert ${_fx}/openpose -o ${_out}/op_frames/ --skeleton body25_hands)
set_tests_properties(cli.convert.openpose_to_openpose PROPERTIES
                     PASS_REGULAR_EXPRESSION "\\(OpenPose folder\\): 1 motion, 3 frames x 67 points")

add_test(NAME cli.convert.malformed COMMAND ${FREEMO_CLI} convert ${_fx}/bad_non_numeric.bvh -o ${_out}/x.npy)
set_tests_properties(cli.convert.malformed PROPERTIES WILL_FAIL TRUE)
add_test(NAME cli.convert.malformed.message COMMAND ${FREEMO_CLI} convert ${_fx}/bad_non_numeric.bvh -o ${_out}/x.npy)
set_tests_properties(cli.convert.malformed.message PROPERTIES PASS_REGULAR_EXPRESSION
                     "^freemo: [^\n]*bad_non_numeric.bvh:42: value 7 of frame 1 is not a finite number: 'ninety'\n$")
add_test(NAME cli.convert.unknown_format COMMAND ${FREEMO_CLI} convert ${_fx}/tiny.bvh -o ${_out}/x.txt)
set_tests_properties(cli.convert.unknown_format PROPERTIES WILL_FAIL TRUE)
add_test(NAME cli.convert.unknown_format.message COMMAND ${FREEMO_CLI} convert ${_fx}/tiny.bvh -o ${_out}/x.txt)
set_tests_properties(cli.convert.unknown_format.message PROPERTIES
                     PASS_REGULAR_EXPRESSION "^freemo: '[^\n]*x.txt': unknown output format '.txt'")
add_test(NAME cli.convert.unknown_joint COMMAND ${FREEMO_CLI} convert ${_fx}/tiny.bvh -o ${_out}/x.npy --joints Nope)
set_tests_properties(cli.convert.unknown_joint PROPERTIES WILL_FAIL TRUE)
add_test(NAME cli.convert.bad_fps COMMAND ${FREEMO_CLI} convert ${_fx}/tiny.bvh -o ${_out}/x.npy --fps -1)
set_tests_properties(cli.convert.bad_fps PROPERTIES WILL_FAIL TRUE)

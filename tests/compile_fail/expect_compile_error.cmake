# Builds TARGET in BUILD_DIR and succeeds only if the build FAILS with EXPECTED in the compiler's output, so a build
# that breaks for an unrelated reason cannot pass. Usage:
#   cmake -DBUILD_DIR=... -DTARGET=... -DEXPECTED=... -P expect_compile_error.cmake
execute_process(COMMAND "${CMAKE_COMMAND}" --build "${BUILD_DIR}" --target "${TARGET}"
                RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
if(rc EQUAL 0)
  message(FATAL_ERROR "${TARGET} compiled, but it must be rejected with: ${EXPECTED}")
endif()
string(FIND "${out}${err}" "${EXPECTED}" pos)
if(pos EQUAL -1)
  message(FATAL_ERROR "${TARGET} failed to compile, but without the expected message '${EXPECTED}':\n${out}${err}")
endif()
message(STATUS "${TARGET} is rejected with: ${EXPECTED}")

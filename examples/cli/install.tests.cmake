# The installed program: `cmake --install` puts it in <prefix>/bin/freemo beside the bundled model in
# <prefix>/share/freemo/freemo-small.freemo, and the installed program finds that model there by itself
# (model_presets.hpp bundled_model(); FREEMO_MODEL unset).
#   cli.install.bundled_model   installs the build into a fresh prefix and generates one sample of the bundled clip
#                               with the installed program; its summary line must name the installed model
#
# Included by examples/CMakeLists.txt (FREEMO_CLI: the program's target; FREEMO_SOURCE_DIR: the repository root).
# Run as a script (cmake -DBUILD_DIR=B -DWORK_DIR=W -DSOURCE_DIR=S -P install.tests.cmake) it does that test: installs B
# into W/prefix (the same install step as tests/consumer/install_and_build.cmake) and runs W/prefix/bin/freemo.

if(CMAKE_SCRIPT_MODE_FILE)
  file(REMOVE_RECURSE "${WORK_DIR}")
  execute_process(COMMAND "${CMAKE_COMMAND}" --install "${BUILD_DIR}" --prefix "${WORK_DIR}/prefix"
                  RESULT_VARIABLE _rc OUTPUT_VARIABLE _out ERROR_VARIABLE _err)
  if(NOT _rc EQUAL 0)
    message(FATAL_ERROR "cmake --install failed (${_rc}):\n${_out}${_err}")
  endif()
  file(REAL_PATH "${WORK_DIR}/prefix" _prefix)
  set(_program "${_prefix}/bin/freemo")
  set(_model "${_prefix}/share/freemo/freemo-small.freemo")
  foreach(_f "${_program}" "${_model}")
    if(NOT EXISTS "${_f}")
      message(FATAL_ERROR "the install has no ${_f}")
    endif()
  endforeach()
  unset(ENV{FREEMO_MODEL})
  execute_process(COMMAND "${_program}" generate "${SOURCE_DIR}/examples/bundled/speech.wav" --samples 1
                          -o "${WORK_DIR}/x.npy"
                  RESULT_VARIABLE _rc OUTPUT_VARIABLE _out ERROR_VARIABLE _err)
  if(NOT _rc EQUAL 0)
    message(FATAL_ERROR "the installed program failed (${_rc}):\n${_out}${_err}")
  endif()
  string(FIND "${_out}" "model ${_model}" _at)
  if(_at LESS 0)
    message(FATAL_ERROR "the installed program did not use the installed model ${_model}:\n${_out}")
  endif()
  message("installed program used ${_model}")
  return()
endif()

if(EXISTS "${FREEMO_SOURCE_DIR}/examples/bundled/freemo-small.freemo")
  add_test(NAME cli.install.bundled_model
           COMMAND ${CMAKE_COMMAND} -DBUILD_DIR=${CMAKE_BINARY_DIR} -DWORK_DIR=${CMAKE_BINARY_DIR}/cli_install
                   -DSOURCE_DIR=${FREEMO_SOURCE_DIR} -P ${CMAKE_CURRENT_LIST_FILE})
endif()

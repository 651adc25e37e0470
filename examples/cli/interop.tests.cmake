# Official PyTorch FreeMo checkpoints through `freemo import-torch` / `export-torch` at the paper model's widths,
# against the official module in Debian's PyTorch (tests/interop/official_checkpoints.py; docs/interop.md).
#   cli.interop.roundtrip   ZIP and legacy files import alike; export -> import -> export is byte-identical; the
#                           export loads into the official module with load_state_dict(strict=True), tensors exact
#   cli.interop.generate    the imported model's c = 0 generation equals the official module's, chunk after chunk
#   cli.interop.misfit      a state dict with a missing and a mis-shaped tensor, and one holding a numpy object:
#                           every misfit named, nothing written
# The checks need Debian's python3-torch (install-deps.sh), which only /usr/bin/python3 sees. Included by
# examples/CMakeLists.txt (FREEMO_CLI, FREEMO_SOURCE_DIR).
set(_torch_python /usr/bin/python3)
execute_process(COMMAND ${_torch_python} -c "import torch, numpy" RESULT_VARIABLE _torch_missing OUTPUT_QUIET ERROR_QUIET)
if(_torch_missing)
  add_test(NAME cli.interop.need_torch COMMAND ${CMAKE_COMMAND} -E echo
           "cli.interop.* need /usr/bin/python3 with torch and numpy (Debian: python3-torch python3-numpy)")
  set_tests_properties(cli.interop.need_torch PROPERTIES FAIL_REGULAR_EXPRESSION "need")
  return()
endif()
foreach(_check roundtrip generate misfit)
  add_test(NAME cli.interop.${_check}
           COMMAND ${_torch_python} ${FREEMO_SOURCE_DIR}/tests/interop/official_checkpoints.py ${_check}
                   $<TARGET_FILE:${FREEMO_CLI}> ${CMAKE_BINARY_DIR}/cli_interop/${_check})
  set_tests_properties(cli.interop.${_check} PROPERTIES TIMEOUT 300 PASS_REGULAR_EXPRESSION "ok: "
                       FAIL_REGULAR_EXPRESSION "FAIL:|Traceback")
endforeach()

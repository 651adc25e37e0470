# cmake -DF=<model file> -P check_size.cmake: fails unless the bundled model is at most 20 MB (20 * 2^20 bytes).
file(SIZE "${F}" _size)
if(_size GREATER 20971520)
  message(FATAL_ERROR "bundled model: ${_size} bytes, more than 20 MB")
endif()
message("bundled model: ${_size} bytes, within 20 MB")

# The Python module `freemo` (docs/python.md): one translation unit, freemo_module.cpp, built with pybind11 into
# <build>/python, so that `PYTHONPATH=<build>/python python3 -c "import freemo"` uses it from the build tree.
# On by default where pybind11 (Debian: pybind11-dev) and Python's headers are found; -DFREEMO_PYTHON=ON makes their
# absence a configure error. The interpreter is /usr/bin/python3 unless Python_EXECUTABLE says otherwise: Debian's
# python3 is the one with python3-numpy, python3-pytest and python3-torch.
if(NOT DEFINED Python_EXECUTABLE AND EXISTS /usr/bin/python3)
  set(Python_EXECUTABLE /usr/bin/python3 CACHE FILEPATH "The Python interpreter of the freemo module")
endif()
if(NOT DEFINED PYTHON_EXECUTABLE AND DEFINED Python_EXECUTABLE)
  set(PYTHON_EXECUTABLE ${Python_EXECUTABLE})
endif()
find_package(Python 3.8 COMPONENTS Interpreter Development.Module QUIET)
if(Python_FOUND)
  find_package(pybind11 CONFIG QUIET)
endif()
set(_freemo_python_default OFF)
if(Python_FOUND AND pybind11_FOUND AND NOT FREEMO_SANITIZE)  # a sanitized module needs its runtime preloaded
  set(_freemo_python_default ON)
endif()
option(FREEMO_PYTHON "Build the Python module freemo (pybind11) into <build>/python" ${_freemo_python_default})
if(NOT FREEMO_PYTHON)
  return()
endif()
if(NOT Python_FOUND OR NOT pybind11_FOUND)
  message(FATAL_ERROR "FREEMO_PYTHON is ON but pybind11 or Python's headers were not found (Debian: apt-get install "
                      "pybind11-dev python3-dev; or configure with -DFREEMO_PYTHON=OFF)")
endif()

# NO_EXTRAS: no link-time optimisation (it would compile the one large translation unit twice) and no strip.
pybind11_add_module(freemo_python MODULE NO_EXTRAS freemo_module.cpp)
set_target_properties(freemo_python PROPERTIES OUTPUT_NAME freemo
                      LIBRARY_OUTPUT_DIRECTORY "${PROJECT_BINARY_DIR}/python")
# pybind11's and Python's headers come from imported targets (pybind11::headers, Python::Module), so they are system
# headers: their warnings are not the project's (-Werror).
target_include_directories(freemo_python PRIVATE ${PROJECT_SOURCE_DIR}/examples)
target_compile_definitions(freemo_python PRIVATE FREEMO_BUNDLED_MODEL="${FREEMO_BUNDLED_MODEL_FILE}")
# -O2 after the build type's flags (the last -O wins): the module is one large translation unit, and -O3 would add
# compile time to every build of the examples.
target_compile_options(freemo_python PRIVATE -O2)
# At -O2, GCC 12 reports its AVX-512 headers' _mm512_undefined_* (GCC bug 105593, fixed in GCC 13; see the top-level
# CMakeLists.txt) as -Wuninitialized rather than -Wmaybe-uninitialized: the same false warning, in the compiler's
# header.
if(FREEMO_NATIVE AND CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13)
  target_compile_options(freemo_python PRIVATE -Wno-uninitialized)
endif()
target_link_libraries(freemo_python PRIVATE freemo::freemo freemo_project_flags)

# python.bindings: the module's tests (tests/python, pytest), which also compare it with the command-line program.
if(FREEMO_BUILD_TESTS)
  set(_out "${PROJECT_BINARY_DIR}/python-tests")
  file(MAKE_DIRECTORY "${_out}")
  add_test(NAME python.bindings
           COMMAND ${CMAKE_COMMAND} -E env "PYTHONPATH=${PROJECT_BINARY_DIR}/python"
                   "FREEMO_CLI=$<TARGET_FILE:freemo_cli>" "FREEMO_SOURCE_DIR=${PROJECT_SOURCE_DIR}"
                   "FREEMO_TEST_OUT=${_out}" PYTHONDONTWRITEBYTECODE=1
                   ${Python_EXECUTABLE} -m pytest -q -p no:cacheprovider ${PROJECT_SOURCE_DIR}/tests/python)
  set_tests_properties(python.bindings PROPERTIES WORKING_DIRECTORY "${_out}" TIMEOUT 300)
endif()

# The Python module `voxdag` (pybind11): python/voxdag/ is the package, bindings.cpp the
# extension voxdag._voxdag. Built when pybind11, the Python headers and numpy are found
# (Debian: pybind11-dev python3-dev python3-numpy; scripts/bootstrap.sh installs them).
#
# The interpreter: Python_EXECUTABLE when given, else Debian's /usr/bin/python3 when it exists
# (the one apt's python3-numpy / python3-pytest are for; a pyenv or venv python3 earlier on PATH
# usually lacks them), else the first python3 on PATH.
if(NOT DEFINED Python_EXECUTABLE)
  if(EXISTS /usr/bin/python3)
    set(Python_EXECUTABLE /usr/bin/python3)
  else()
    find_program(Python_EXECUTABLE python3)
  endif()
endif()

# Under sanitizers the extension would need libasan preloaded into the interpreter: the pytest
# suite is registered as a skipped test instead (scripts/test.sh --sanitize stays clean).
if(VOXDAG_SANITIZE OR VOXDAG_FUZZ)
  message(STATUS "voxdag Python module: not built under sanitizers (needs LD_PRELOAD of libasan)")
  if(VOXDAG_BUILD_TESTS)
    add_test(NAME python.pytest COMMAND ${CMAKE_COMMAND} -E echo
             "skipped: the Python module is not built under sanitizers (it would need libasan preloaded)")
    set_tests_properties(python.pytest PROPERTIES SKIP_REGULAR_EXPRESSION "skipped:")
  endif()
  return()
endif()

set(PYBIND11_FINDPYTHON ON)
find_package(pybind11 CONFIG QUIET)
set(_voxdag_numpy FALSE)
if(pybind11_FOUND AND Python_EXECUTABLE)
  execute_process(COMMAND ${Python_EXECUTABLE} -c "import numpy" RESULT_VARIABLE _np_rc
                  OUTPUT_QUIET ERROR_QUIET)
  if(_np_rc EQUAL 0)
    set(_voxdag_numpy TRUE)
  endif()
endif()
if(NOT pybind11_FOUND OR NOT Python_Development.Module_FOUND OR NOT _voxdag_numpy)
  message(STATUS "voxdag Python module: not built (needs pybind11-dev, python3-dev and "
                 "python3-numpy for ${Python_EXECUTABLE}; scripts/bootstrap.sh installs them)")
  return()
endif()
message(STATUS "voxdag Python module: built for ${Python_EXECUTABLE} (Python ${Python_VERSION})")

# The package in the build tree: build/<preset>/python/voxdag/ (PYTHONPATH=build/<preset>/python).
set(VOXDAG_PY_PACKAGE_DIR ${PROJECT_BINARY_DIR}/python/voxdag)
pybind11_add_module(voxdag_python MODULE bindings.cpp)
set_target_properties(voxdag_python PROPERTIES OUTPUT_NAME _voxdag
                      LIBRARY_OUTPUT_DIRECTORY ${VOXDAG_PY_PACKAGE_DIR})
target_link_libraries(voxdag_python PRIVATE voxdag::voxdag fmt::fmt)
target_compile_options(voxdag_python PRIVATE -Wall -Wextra)

set(_py_files __init__.py errors.py _voxdag.pyi py.typed)
foreach(f ${_py_files})
  add_custom_command(OUTPUT ${VOXDAG_PY_PACKAGE_DIR}/${f}
    COMMAND ${CMAKE_COMMAND} -E copy ${CMAKE_CURRENT_SOURCE_DIR}/voxdag/${f} ${VOXDAG_PY_PACKAGE_DIR}/${f}
    DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/voxdag/${f})
  list(APPEND _py_outputs ${VOXDAG_PY_PACKAGE_DIR}/${f})
endforeach()
add_custom_target(voxdag_python_files ALL DEPENDS ${_py_outputs})
add_dependencies(voxdag_python voxdag_python_files)

# Install into the site-packages folder of the install prefix that the interpreter searches
# (Debian: <prefix>/lib/python3.X/dist-packages for /usr/local), else lib/python3.X/site-packages.
if(NOT DEFINED VOXDAG_PYTHON_INSTALL_DIR)
  execute_process(
    COMMAND ${Python_EXECUTABLE} -c
      "import sys, os; p = os.path.abspath(sys.argv[1]); c = [d for d in sys.path if d.startswith(p + os.sep) and d.endswith('-packages')]; print(os.path.relpath(c[0], p) if c else 'lib/python%d.%d/site-packages' % sys.version_info[:2])"
      ${CMAKE_INSTALL_PREFIX}
    OUTPUT_VARIABLE _py_dir OUTPUT_STRIP_TRAILING_WHITESPACE)
  set(VOXDAG_PYTHON_INSTALL_DIR ${_py_dir} CACHE STRING
      "Folder (relative to the install prefix) that receives the voxdag Python package")
endif()
install(TARGETS voxdag_python LIBRARY DESTINATION ${VOXDAG_PYTHON_INSTALL_DIR}/voxdag)
install(FILES ${_py_outputs} DESTINATION ${VOXDAG_PYTHON_INSTALL_DIR}/voxdag)

if(VOXDAG_BUILD_TESTS)
  add_test(NAME python.pytest
           COMMAND ${Python_EXECUTABLE} -m pytest -q -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR}/tests)
  set_tests_properties(python.pytest PROPERTIES
    ENVIRONMENT "PYTHONPATH=${PROJECT_BINARY_DIR}/python;VOXDAG_CLI=$<TARGET_FILE:voxdag_cli>;VOXDAG_TEST_DATA=${PROJECT_SOURCE_DIR}/tests/data;VOXDAG_SHARED_DATA=${PROJECT_SOURCE_DIR}/../shared/data;PYTHONDONTWRITEBYTECODE=1"
    TIMEOUT 600)
endif()

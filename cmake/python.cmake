# Python bindings (issue 9): the module `krbms` (pybind11; bindings/python/,
# one file per bound class or topic, listed in common.hpp) in build/python, and its pytest suite
# (tests/python) as the ctest test python.pytest. Included at the end of the
# top-level CMakeLists.txt; on by default when Debian's python3 and pybind11
# are found. Use: PYTHONPATH=build/python python3 -c 'import krbms' (docs/python.md).
# Off by default under add_subdirectory(krbms). `cmake --install` leaves the
# module out unless KRBMS_INSTALL_PYTHON=ON (then into KRBMS_PYTHON_INSTALL_DIR,
# relative to the prefix); `pip install .` (setup.py) builds and installs it.
option(KRBMS_PYTHON "Build the Python module krbms (pybind11)" ${PROJECT_IS_TOP_LEVEL})
option(KRBMS_PYTHON_REQUIRED "Fail the configuration when the Python module cannot be built (setup.py sets it)" OFF)
option(KRBMS_INSTALL_PYTHON "cmake --install also installs the Python module" OFF)
if(NOT KRBMS_PYTHON)
  return()
endif()
if(KRBMS_SANITIZE)
  # An ASan-instrumented extension cannot be loaded into Debian's
  # uninstrumented python3 without LD_PRELOAD tricks: the Release build tests it.
  message(STATUS "krbms Python module: not built in the sanitized build (KRBMS_SANITIZE=ON)")
  return()
endif()

if(NOT DEFINED Python3_EXECUTABLE AND EXISTS /usr/bin/python3)
  set(Python3_EXECUTABLE /usr/bin/python3)  # Debian's python3, not whatever is first on PATH
endif()
find_package(Python3 COMPONENTS Interpreter Development.Module)
find_package(pybind11 2.6 CONFIG QUIET)
if(NOT Python3_FOUND OR NOT pybind11_FOUND)
  if(KRBMS_PYTHON_REQUIRED)
    message(FATAL_ERROR "krbms Python module: needs python3-dev and pybind11-dev (scripts/install-deps.sh)")
  endif()
  message(STATUS "krbms Python module: skipped (needs python3-dev and pybind11-dev; scripts/install-deps.sh installs them)")
  return()
endif()

# The module links the static library, so that is compiled position-independent;
# -fno-semantic-interposition keeps the code the PIE executables had (calls
# within the library may still be inlined).
foreach(lib IN LISTS KRBMS_LAYER_LIBRARIES)
  set_target_properties(${lib} PROPERTIES POSITION_INDEPENDENT_CODE ON)
  target_compile_options(${lib} PRIVATE -fno-semantic-interposition)
endforeach()

set(_krbms_py_dir ${PROJECT_SOURCE_DIR}/bindings/python)
pybind11_add_module(krbms_python MODULE NO_EXTRAS
  ${_krbms_py_dir}/module.cpp
  ${_krbms_py_dir}/errors.cpp
  ${_krbms_py_dir}/convert.cpp
  ${_krbms_py_dir}/functions.cpp
  ${_krbms_py_dir}/cell.cpp
  ${_krbms_py_dir}/schema.cpp
  ${_krbms_py_dir}/params.cpp
  ${_krbms_py_dir}/scenario.cpp
  ${_krbms_py_dir}/model.cpp
  ${_krbms_py_dir}/measurement.cpp
  ${_krbms_py_dir}/simulate.cpp
  ${_krbms_py_dir}/python_controller.cpp
  ${_krbms_py_dir}/controller.cpp
  ${_krbms_py_dir}/plant.cpp
  ${_krbms_py_dir}/grid.cpp
  ${_krbms_py_dir}/protocol.cpp
  ${_krbms_py_dir}/results.cpp)
# results.py (to_pandas, plot) compiled into the module as a string.
file(READ ${_krbms_py_dir}/results.py _krbms_results_py)
file(CONFIGURE OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/python_gen/results_py.inc
     CONTENT "const char kResultsPy[] = R\"krbms_py(${_krbms_results_py})krbms_py\";\n" @ONLY)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${_krbms_py_dir}/results.py)
target_include_directories(krbms_python PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/python_gen)
set_target_properties(krbms_python PROPERTIES OUTPUT_NAME krbms LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/python
                                              UNITY_BUILD ${KRBMS_UNITY} UNITY_BUILD_BATCH_SIZE ${KRBMS_UNITY_BATCH})
target_compile_definitions(krbms_python PRIVATE KRBMS_VERSION="${PROJECT_VERSION}")
target_link_libraries(krbms_python PRIVATE krbms krbms_warnings)
# The library's own symbols stay inside the module.
target_link_options(krbms_python PRIVATE -Wl,--exclude-libs,ALL)
message(STATUS "krbms Python module: ${CMAKE_BINARY_DIR}/python (Python ${Python3_VERSION}, pybind11 ${pybind11_VERSION})")
if(KRBMS_INSTALL_PYTHON)
  # Python3_SITEARCH without /usr or /usr/local: lib/python3/dist-packages on Debian.
  string(REGEX REPLACE "^/usr(/local)?/" "" _krbms_py_site "${Python3_SITEARCH}")
  set(KRBMS_PYTHON_INSTALL_DIR "${_krbms_py_site}" CACHE STRING "Where cmake --install puts the Python module (KRBMS_INSTALL_PYTHON)")
  install(TARGETS krbms_python LIBRARY DESTINATION ${KRBMS_PYTHON_INSTALL_DIR} COMPONENT python)
  message(STATUS "krbms Python module: cmake --install puts it in <prefix>/${KRBMS_PYTHON_INSTALL_DIR}")
endif()

if(KRBMS_BUILD_TESTS AND TARGET krbms_cli)
  execute_process(COMMAND ${Python3_EXECUTABLE} -c "import pytest, numpy" RESULT_VARIABLE _krbms_py_ok
                  OUTPUT_QUIET ERROR_QUIET)
  if(NOT _krbms_py_ok EQUAL 0)
    message(WARNING "krbms Python tests: python3 cannot import pytest and numpy (apt-get install python3-pytest "
                    "python3-numpy); the test python.pytest will fail")
  endif()
  add_test(NAME python.pytest
           COMMAND ${Python3_EXECUTABLE} -m pytest -q -p no:cacheprovider ${PROJECT_SOURCE_DIR}/tests/python)
  set_tests_properties(python.pytest PROPERTIES
    ENVIRONMENT "PYTHONPATH=${CMAKE_BINARY_DIR}/python;KRBMS_CLI=$<TARGET_FILE:krbms_cli>;MPLBACKEND=Agg;PYTHONDONTWRITEBYTECODE=1"
    TIMEOUT 300)

  # pip install --no-build-isolation of the source tree (pyproject.toml, setup.py) into a scratch
  # directory, imported from there: setup.py reuses this build tree (a few seconds).
  add_test(NAME python.pip_install
           COMMAND ${Python3_EXECUTABLE} ${PROJECT_SOURCE_DIR}/tests/python/pip_install.py ${PROJECT_SOURCE_DIR}
                   ${CMAKE_BINARY_DIR}/tests/pip_install ${CMAKE_BINARY_DIR})
  set_tests_properties(python.pip_install PROPERTIES TIMEOUT 120 RESOURCE_LOCK krbms_build_tree)
  # The route `make python` takes (scripts/python-env.sh: a venv of a Python with NumPy and wheel,
  # krbms pip-installed into it reusing this tree), run as the Makefile runs it.
  add_test(NAME python.make_python_route
           COMMAND ${Python3_EXECUTABLE} ${PROJECT_SOURCE_DIR}/tests/python/make_python_route.py ${PROJECT_SOURCE_DIR}
                   ${CMAKE_BINARY_DIR} ${CMAKE_BINARY_DIR}/tests/make_python_route)
  set_tests_properties(python.make_python_route PROPERTIES TIMEOUT 180 RESOURCE_LOCK krbms_build_tree)
  # The same from scratch: setup.py configures and compiles the module and the whole library
  # (minutes on two cores), so only when asked (docs/python.md).
  option(KRBMS_TEST_PIP_FRESH "ctest python.pip_install_fresh: pip install compiling from scratch (slow)" OFF)
  if(KRBMS_TEST_PIP_FRESH)
    add_test(NAME python.pip_install_fresh
             COMMAND ${Python3_EXECUTABLE} ${PROJECT_SOURCE_DIR}/tests/python/pip_install.py ${PROJECT_SOURCE_DIR}
                     ${CMAKE_BINARY_DIR}/tests/pip_install_fresh)
    set_tests_properties(python.pip_install_fresh PROPERTIES TIMEOUT 1800)
  endif()
endif()

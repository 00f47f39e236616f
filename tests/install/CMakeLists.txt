# Install and consume (issue 18; README "Install and use as a library"):
# the build tree installed into a scratch prefix, then outside projects built
# against what was installed. Added by cmake/install.cmake in the Release
# build only: the sanitized build's static libraries need -fsanitize in every
# consumer, which an outside project does not pass.
find_program(KRBMS_PKG_CONFIG NAMES pkg-config REQUIRED)
set(_w ${CMAKE_CURRENT_BINARY_DIR}/work)
set(_run ${CMAKE_COMMAND} -DBUILD=${CMAKE_BINARY_DIR} -DWORK=${_w} -DSRC=${CMAKE_CURRENT_SOURCE_DIR}
         -DKRBMS_SOURCE_DIR=${PROJECT_SOURCE_DIR} -DGENERATOR=${CMAKE_GENERATOR} -DCC=${CMAKE_C_COMPILER}
         -DCXX=${CMAKE_CXX_COMPILER} -DPKG_CONFIG=${KRBMS_PKG_CONFIG})
set(_script ${CMAKE_CURRENT_SOURCE_DIR}/run.cmake)
# cmake --install into ${_w}/prefix: the files of the package, no Python module.
add_test(NAME install.prefix COMMAND ${_run} -DSTEP=install -P ${_script})
set_tests_properties(install.prefix PROPERTIES FIXTURES_SETUP krbms_installed)
# A C++ project through find_package(krbms CONFIG): coulomb-counted charges, a TOML round trip.
add_test(NAME install.cxx_find_package COMMAND ${_run} -DSTEP=cxx_find_package -P ${_script})
# A C-only CMake project (C99, linked by the C compiler) through find_package(krbms) and krbms::core alone.
add_test(NAME install.c_find_package COMMAND ${_run} -DSTEP=c_find_package -P ${_script})
# A C99 program through pkg-config krbms-core, compiled and linked by the C compiler (no -lstdc++).
add_test(NAME install.c_pkg_config COMMAND ${_run} -DSTEP=c_pkg_config -P ${_script})
# The same C++ program through pkg-config krbms.
add_test(NAME install.cxx_pkg_config COMMAND ${_run} -DSTEP=cxx_pkg_config -P ${_script})
set_tests_properties(install.cxx_find_package install.c_find_package install.c_pkg_config install.cxx_pkg_config PROPERTIES
                     FIXTURES_REQUIRED krbms_installed TIMEOUT 120)
# add_subdirectory(krbms) with CLI11, GoogleTest, Google Benchmark, pybind11 hidden and libmatio/libhdf5 off.
add_test(NAME install.library_only_subproject COMMAND ${_run} -DSTEP=subproject -P ${_script})
# The top-level configuration without CLI11 stops and says what to do.
add_test(NAME install.cli_needs_cli11_message COMMAND ${_run} -DSTEP=cli_needs_cli11 -P ${_script})
set_tests_properties(install.library_only_subproject install.cli_needs_cli11_message PROPERTIES TIMEOUT 120)

# Driver of the install-and-consume tests (tests/install/CMakeLists.txt):
#   cmake -DSTEP=<step> -DBUILD=<krbms build dir> -DWORK=<scratch dir> ... -P run.cmake
# Steps: install, cxx_find_package, c_find_package, c_pkg_config, cxx_pkg_config, subproject, cli_needs_cli11.
# Each fails (message(FATAL_ERROR)) naming the command that failed. The outside
# projects compile without optimisation (build type None): what they test is
# the package, and -O0 keeps the four compiles inside the tests' time budget.
function(run)
  execute_process(COMMAND ${ARGN} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(NOT rc EQUAL 0)
    list(JOIN ARGN " " cmd)
    message(FATAL_ERROR "failed (${rc}): ${cmd}\n${out}\n${err}")
  endif()
  set(run_out "${out}${err}" PARENT_SCOPE)
endfunction()
set(PREFIX ${WORK}/prefix)
set(ENV{PKG_CONFIG_PATH} ${PREFIX}/lib/pkgconfig)

if(STEP STREQUAL "install")
  file(REMOVE_RECURSE ${PREFIX})
  run(${CMAKE_COMMAND} --install ${BUILD} --prefix ${PREFIX})
  foreach(f lib/cmake/krbms/krbmsConfig.cmake lib/cmake/krbms/krbmsConfigVersion.cmake lib/cmake/krbms/krbmsTargets.cmake
            lib/pkgconfig/krbms.pc lib/pkgconfig/krbms-core.pc lib/libkrbms_sim.a lib/libkrbms_core.a
            lib/libkrbms_core_c.a include/krbms_core.h include/krbms/sim/simulate.hpp include/krbms/control/kr.hpp bin/krbms)
    if(NOT EXISTS ${PREFIX}/${f})
      message(FATAL_ERROR "cmake --install did not install ${f}")
    endif()
  endforeach()
  file(GLOB_RECURSE py ${PREFIX}/*krbms*.so)
  if(py)
    message(FATAL_ERROR "cmake --install installed the Python module without KRBMS_INSTALL_PYTHON: ${py}")
  endif()
elseif(STEP STREQUAL "cxx_find_package")
  file(REMOVE_RECURSE ${WORK}/cxx)
  run(${CMAKE_COMMAND} -S ${SRC}/cxx_consumer -B ${WORK}/cxx -G ${GENERATOR} -DCMAKE_BUILD_TYPE=None
      -DCMAKE_CXX_COMPILER=${CXX} -DCMAKE_PREFIX_PATH=${PREFIX})
  run(${CMAKE_COMMAND} --build ${WORK}/cxx)
  run(${WORK}/cxx/cxx_consumer)
  message(STATUS "${run_out}")
elseif(STEP STREQUAL "c_find_package")
  # A C-only project: CMake links with the C compiler, so nothing brings in
  # libstdc++; krbms::core alone must link (issue 30 item 2).
  file(REMOVE_RECURSE ${WORK}/c)
  run(${CMAKE_COMMAND} -S ${SRC}/c_find_package -B ${WORK}/c -G ${GENERATOR} -DCMAKE_BUILD_TYPE=None
      -DCMAKE_C_COMPILER=${CC} -DCMAKE_PREFIX_PATH=${PREFIX})
  run(${CMAKE_COMMAND} --build ${WORK}/c --verbose)
  set(build_log "${run_out}")
  # The link line is the C compiler's and names no C++ runtime.
  string(REGEX MATCH "[^\n]*-o c_consumer[^\n]*" link_line "${build_log}")
  if(NOT link_line)
    message(FATAL_ERROR "no link line of c_consumer in the build log:\n${build_log}")
  endif()
  string(FIND "${link_line}" "${CC} " at_cc)
  string(FIND "${link_line}" "stdc++" at_stdcxx)
  string(FIND "${link_line}" "${CXX} " at_cxx)
  if(at_cc LESS 0 OR NOT at_stdcxx EQUAL -1 OR NOT at_cxx EQUAL -1)
    message(FATAL_ERROR "c_consumer was not linked by the C compiler alone (${CC}):\n${link_line}")
  endif()
  run(${WORK}/c/c_consumer)
  message(STATUS "${link_line}\n${run_out}")
elseif(STEP STREQUAL "c_pkg_config" OR STEP STREQUAL "cxx_pkg_config")
  if(STEP STREQUAL "c_pkg_config")
    set(pkg krbms-core)
    set(compiler ${CC} -std=c99 -Wall -Wextra -Wpedantic -Werror)
    set(source ${SRC}/c_consumer/main.c)
  else()
    set(pkg krbms)
    set(compiler ${CXX} -std=c++17)
    set(source ${SRC}/cxx_consumer/main.cpp)
  endif()
  run(${PKG_CONFIG} --cflags --libs ${pkg})
  string(STRIP "${run_out}" flags)
  if(STEP STREQUAL "c_pkg_config" AND flags MATCHES "stdc\\+\\+")
    message(FATAL_ERROR "krbms-core.pc names the C++ runtime: ${flags}")
  endif()
  separate_arguments(flags UNIX_COMMAND "${flags}")
  file(MAKE_DIRECTORY ${WORK}/${STEP})
  run(${compiler} ${source} ${flags} -o ${WORK}/${STEP}/consumer)
  run(${WORK}/${STEP}/consumer)
  message(STATUS "${pkg}: ${flags}\n${run_out}")
elseif(STEP STREQUAL "subproject")
  file(REMOVE_RECURSE ${WORK}/sub)
  run(${CMAKE_COMMAND} -S ${SRC}/subproject -B ${WORK}/sub -G ${GENERATOR} -DCMAKE_BUILD_TYPE=None
      -DCMAKE_C_COMPILER=${CC} -DCMAKE_CXX_COMPILER=${CXX} -DKRBMS_SOURCE_DIR=${KRBMS_SOURCE_DIR}
      -DCMAKE_DISABLE_FIND_PACKAGE_CLI11=ON -DCMAKE_DISABLE_FIND_PACKAGE_GTest=ON
      -DCMAKE_DISABLE_FIND_PACKAGE_benchmark=ON -DCMAKE_DISABLE_FIND_PACKAGE_pybind11=ON
      -DKRBMS_WITH_MATIO=OFF -DKRBMS_WITH_HDF5=OFF
      -DKRBMS_UNITY=OFF)  # file by file, so that the one object below exists under its own name
  set(cfg "${run_out}")
  if(NOT cfg MATCHES "krbms optional parts: on: none; off: NASA .mat writer \\(libmatio\\), MAT 7.3 reader \\(libhdf5\\)")
    message(FATAL_ERROR "the configuration does not say what is off:\n${cfg}")
  endif()
  # The C program on the core, and the MAT 7.3 stand-in that replaces the libhdf5 reader.
  run(${CMAKE_COMMAND} --build ${WORK}/sub --target parent_app)
  # One object alone: its target name depends on the generator (make test configures Unix Makefiles).
  if(GENERATOR MATCHES "Ninja")
    run(${CMAKE_COMMAND} --build ${WORK}/sub --target krbms/CMakeFiles/krbms_io.dir/src/io/nasa_mat_v73_none.cpp.o)
  else()
    # Makefiles: the object's rule is in the Makefile of the folder that defines krbms_io.
    find_program(MAKE_PROGRAM NAMES gmake make REQUIRED)
    run(${MAKE_PROGRAM} -C ${WORK}/sub/krbms src/io/nasa_mat_v73_none.cpp.o)
  endif()
  run(${WORK}/sub/parent_app)
  file(GLOB_RECURSE bins ${WORK}/sub/krbms ${WORK}/sub/krbms/krbms)
  if(bins)
    message(FATAL_ERROR "a krbms binary in the parent's build: ${bins}")
  endif()
elseif(STEP STREQUAL "cli_needs_cli11")
  file(REMOVE_RECURSE ${WORK}/nocli11)
  execute_process(COMMAND ${CMAKE_COMMAND} -S ${KRBMS_SOURCE_DIR} -B ${WORK}/nocli11 -G ${GENERATOR}
                          -DCMAKE_DISABLE_FIND_PACKAGE_CLI11=ON -DKRBMS_PYTHON=OFF
                  RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(rc EQUAL 0 OR NOT err MATCHES "the CLI needs CLI11.*-DKRBMS_BUILD_CLI=OFF")
    message(FATAL_ERROR "without CLI11 the top-level configuration must stop and say why (rc ${rc}):\n${err}")
  endif()
  file(REMOVE_RECURSE ${WORK}/nocli11)
else()
  message(FATAL_ERROR "unknown STEP ${STEP}")
endif()

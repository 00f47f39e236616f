# Firmware-ready controller core (issue 7): libkrbms_core.a with its C API
# (bindings/c/include/krbms_core.h), the C example under examples/firmware, and the checks
# that the core builds without exceptions or RTTI and links no heap, I/O or
# exception machinery. Included at the end of the top-level CMakeLists.txt.

# The core: one C++ translation unit over the header-only controllers,
# compiled -fno-exceptions -fno-rtti, depending on Eigen (headers) and libm only.
function(krbms_add_core_library name)
  add_library(${name} STATIC ${PROJECT_SOURCE_DIR}/bindings/c/krbms_core.cpp)
  target_include_directories(${name} PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/bindings/c/include>
                                            $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
                                            $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
  target_link_libraries(${name} PRIVATE Eigen3::Eigen $<BUILD_INTERFACE:krbms_warnings> m)
  target_compile_options(${name} PRIVATE -fno-exceptions -fno-rtti ${ARGN})
  # No run-time choice of AVX kernels in the core (krbms/base/simd.hpp): it
  # would need getenv and libgcc's CPU model, outside what the core may link
  # (core.library_symbols), and a firmware target has no such choice. The
  # baseline kernels give the same bits.
  target_compile_definitions(${name} PRIVATE KRBMS_NO_AVX_DISPATCH)
endfunction()

krbms_add_core_library(krbms_core)
set_target_properties(krbms_core PROPERTIES EXPORT_NAME core)
add_library(krbms::core ALIAS krbms_core)  # the name find_package(krbms) gives it

# libkrbms_core_c.a: `operator delete(void*, size_t)` for C programs, so that
# `cc app.c $(pkg-config --libs krbms-core)` links without -lstdc++
# (bindings/c/c_runtime.cpp; installed, listed in krbms-core.pc).
add_library(krbms_core_c STATIC ${PROJECT_SOURCE_DIR}/bindings/c/c_runtime.cpp)
target_compile_options(krbms_core_c PRIVATE -fno-exceptions -fno-rtti)
target_link_libraries(krbms_core_c PRIVATE $<BUILD_INTERFACE:krbms_warnings>)
# krbms::core carries it for a program linked by the C compiler (a C-only
# project: `target_link_libraries(app PRIVATE krbms::core)` alone links, issue
# 30 item 2). A program linked by the C++ compiler (any project with C++
# enabled: the core's IMPORTED_LINK_INTERFACE_LANGUAGES is CXX) takes the
# symbol from libstdc++ as before, so a sanitizer's own sized delete stays in
# force there.
target_link_libraries(krbms_core INTERFACE $<$<LINK_LANGUAGE:C>:$<TARGET_NAME:krbms_core_c>>)

# The examples (the C charge, the C++ firmware consumer) are built only when
# krbms is the top-level project (or asked for): not in a parent's build.
option(KRBMS_BUILD_EXAMPLES "Build the firmware examples (examples/firmware)" ${PROJECT_IS_TOP_LEVEL})
if(NOT KRBMS_BUILD_EXAMPLES AND KRBMS_BUILD_TESTS)
  message(FATAL_ERROR "krbms: KRBMS_BUILD_TESTS=ON needs KRBMS_BUILD_EXAMPLES=ON (the tests run the C example)")
endif()
if(KRBMS_BUILD_EXAMPLES)

# The C example: a whole charge through the C API, in C99 with the project's warnings.
function(krbms_add_firmware_example name core)
  add_executable(${name} ${PROJECT_SOURCE_DIR}/examples/firmware/charge.c)
  set_target_properties(${name} PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF
                                           RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/examples/firmware)
  target_link_libraries(${name} PRIVATE ${core} krbms_warnings)
endfunction()

krbms_add_firmware_example(krbms_firmware_example krbms_core)

# Without SIMD (Eigen and the auto-vectorizer off): the instruction counts of
# `make callgrind` from this build are the closer proxy for a scalar FPU such
# as the Cortex-M4F's. Part of the default build, so that `make test`
# compiles it (a static_assert it could not meet once went unnoticed while it
# was built on demand only), and run by a test
# (CoreExample.TheScalarCoreChargesLikeTheSimdCoreUpToRounding).
krbms_add_core_library(krbms_core_scalar -fno-tree-vectorize -fno-tree-slp-vectorize)
target_compile_definitions(krbms_core_scalar PRIVATE EIGEN_DONT_VECTORIZE)
krbms_add_firmware_example(krbms_firmware_example_scalar krbms_core_scalar)

# A C++ firmware build: the controller headers and the C API used from a
# translation unit compiled -fno-exceptions -fno-rtti, linked with the core.
add_executable(krbms_core_cpp_consumer ${PROJECT_SOURCE_DIR}/examples/firmware/cpp_consumer.cpp)
set_target_properties(krbms_core_cpp_consumer PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/examples/firmware)
target_compile_options(krbms_core_cpp_consumer PRIVATE -fno-exceptions -fno-rtti)
target_link_libraries(krbms_core_cpp_consumer PRIVATE krbms_core Eigen3::Eigen krbms_warnings)
endif()

# The CLI: `krbms bench` and `krbms firmware-trace`. `make test` builds its
# sanitized copy without `krbms bench`: timings under ASan mean nothing, no
# test runs it there, and its timing loops over every controller are the
# CLI's largest file (a sixth of that build's CPU time in the CLI).
option(KRBMS_CLI_BENCH "Build the CLI's `krbms bench` command" ON)
if(TARGET krbms_cli)
  if(KRBMS_CLI_BENCH)
    set(_krbms_bench_source ${PROJECT_SOURCE_DIR}/apps/cli/bench_command.cpp)
  else()
    set(_krbms_bench_source ${PROJECT_SOURCE_DIR}/apps/cli/bench_command_none.cpp)
  endif()
  target_sources(krbms_cli PRIVATE ${PROJECT_SOURCE_DIR}/apps/cli/core_commands.cpp ${_krbms_bench_source}
                                   ${PROJECT_SOURCE_DIR}/apps/cli/firmware_trace.cpp)
  target_link_libraries(krbms_cli PRIVATE krbms_core)
endif()
if(TARGET krbms_tests)
  target_compile_definitions(krbms_tests PRIVATE KRBMS_CLI_HAS_BENCH=$<BOOL:${KRBMS_CLI_BENCH}>)
endif()

if(TARGET krbms_bench)
  target_link_libraries(krbms_bench PRIVATE krbms_core)
  target_compile_definitions(krbms_bench PRIVATE KRBMS_HAVE_CORE=1)
endif()

if(KRBMS_BUILD_TESTS AND TARGET krbms_tests)
  # tests/core_*_test.cpp use the C API and run the C example.
  target_link_libraries(krbms_tests PRIVATE krbms_core)
  target_compile_definitions(krbms_tests PRIVATE KRBMS_FIRMWARE_EXAMPLE="$<TARGET_FILE:krbms_firmware_example>"
                                                KRBMS_FIRMWARE_EXAMPLE_SCALAR="$<TARGET_FILE:krbms_firmware_example_scalar>")
  # (Run, not waited for at compile time: `cmake --build` builds the example too.)

  # The no-exceptions/no-RTTI C++ build links and agrees with the C API.
  add_test(NAME core.cpp_consumer_without_exceptions_or_rtti COMMAND krbms_core_cpp_consumer)
  # The C example links and runs (usage error without arguments: exit 2).
  add_test(NAME core.c_example_usage COMMAND krbms_firmware_example)
  set_tests_properties(core.c_example_usage PROPERTIES WILL_FAIL OFF PASS_REGULAR_EXPRESSION "usage: krbms_firmware_example")
  # The library's undefined symbols: no heap, exceptions, RTTI, I/O or locks.
  add_test(NAME core.library_symbols
           COMMAND ${CMAKE_COMMAND} -DLIB=$<TARGET_FILE:krbms_core> -DNM=${CMAKE_NM}
                   -P ${PROJECT_SOURCE_DIR}/examples/firmware/check_symbols.cmake)
endif()

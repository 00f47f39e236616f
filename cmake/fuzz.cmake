# libFuzzer targets (issue 25; docs/safety.md "Fuzzing"): the TOML loaders
# (cell, scenario, fault, supervisor), the charge-protocol parser, the
# drive-cycle CSV reader and the NASA MAT v5 reader, in ONE clang++ binary,
# ${CMAKE_BINARY_DIR}/fuzz/krbms_fuzz; the environment variable
# KRBMS_FUZZ_TARGET picks the target (src/io/fuzz_main.cpp). Each source is
# compiled once for all four, as its own object, so Ninja builds them in
# parallel with the g++ build; toml++'s implementation is compiled once
# (TOML_IMPLEMENTATION) and the parser is instrumented too, with NDEBUG as in
# the Release library (toml++ 3.3.0 asserts on "[ # comment" in parse_key,
# then reports the syntax error itself). The MAT 7.3 reader is left out
# (nasa_mat_v73_none.cpp: the in-memory reader refuses 7.3; libhdf5 is not
# fuzzed here).
#
# With clang++ (Debian: clang, libclang-rt-14-dev; scripts/install-deps.sh)
# it is part of `all` and ctest runs each target for KRBMS_FUZZ_SECONDS
# (tests fuzz.toml, fuzz.protocol, fuzz.drive_cycle, fuzz.mat) on the seeds in
# tests/fuzz/<target>/; without clang++ those tests are skipped with a note.
# Not built in the sanitized build (KRBMS_SANITIZE: make test's second build
# would compile it again for nothing). `make fuzz` runs each for FUZZ_SECONDS.
set(KRBMS_FUZZ_SECONDS 10 CACHE STRING "Seconds of libFuzzer per target in ctest fuzz.<target>")
set(KRBMS_FUZZ_TARGETS toml protocol drive_cycle mat csv)
if(KRBMS_SANITIZE)
  return()
endif()
find_program(KRBMS_CLANGXX NAMES clang++ clang++-14)
if(KRBMS_CLANGXX)
  # libclang-rt (libFuzzer itself) is a separate package on Debian: without it the link fails.
  execute_process(COMMAND ${KRBMS_CLANGXX} -print-file-name=libclang_rt.fuzzer-x86_64.a
                  OUTPUT_VARIABLE _krbms_fuzzer_rt OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
  if(NOT IS_ABSOLUTE "${_krbms_fuzzer_rt}" OR NOT EXISTS "${_krbms_fuzzer_rt}")
    file(GLOB _krbms_fuzzer_rt /usr/lib/llvm-*/lib/clang/*/lib/linux/libclang_rt.fuzzer-x86_64.a)
  endif()
  if(NOT _krbms_fuzzer_rt)
    message(STATUS "krbms: ${KRBMS_CLANGXX} has no libFuzzer runtime (apt-get install libclang-rt-14-dev); krbms_fuzz is off")
    set(KRBMS_CLANGXX "")
  endif()
endif()

if(KRBMS_CLANGXX)
  set(_fz ${CMAKE_BINARY_DIR}/fuzz)
  set(_fz_bin ${_fz}/krbms_fuzz)
  set(_fz_sources
    src/io/fuzz_main.cpp
    # toml: the four loaders and what they validate with
    src/io/toml_fuzz.cpp src/io/toml_io.cpp src/io/fault_toml.cpp src/sim/sensor_faults.cpp src/sim/supervisor_config.cpp
    src/sim/scenario.cpp src/sim/schema.cpp src/sim/validate.cpp src/sim/cell.cpp src/sim/plant.cpp
    src/sim/builtin_cells.cpp src/sim/builtin_rw26.cpp src/sim/text.cpp src/sim/input_files.cpp src/sim/limits.cpp
    # protocol, drive_cycle
    src/sim/protocol_fuzz.cpp src/sim/protocol.cpp src/sim/methods.cpp
    # mat
    src/io/nasa_mat_fuzz.cpp src/io/nasa_mat.cpp src/io/nasa_mat_v73_none.cpp src/study/rw_data.cpp
    # csv (the CSV backend of the same reader; its writer needs atomic_file.cpp to link)
    src/io/nasa_csv.cpp src/io/atomic_file.cpp)
  file(CONFIGURE OUTPUT ${_fz}/toml_impl.cpp CONTENT "// toml++'s implementation, once for krbms_fuzz\n#define TOML_IMPLEMENTATION\n#include <toml++/toml.h>\n")
  get_target_property(_fz_eigen Eigen3::Eigen INTERFACE_INCLUDE_DIRECTORIES)
  set(_fz_flags -std=c++17 -g -O1 -fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined
                -DNDEBUG -DTOML_HEADER_ONLY=0 -I${PROJECT_SOURCE_DIR}/include -I${CMAKE_BINARY_DIR}/generated)
  foreach(_inc IN LISTS _fz_eigen)
    list(APPEND _fz_flags -I${_inc})
  endforeach()
  set(_fz_objs "")
  foreach(_src IN LISTS _fz_sources ITEMS ${_fz}/toml_impl.cpp)
    if(IS_ABSOLUTE ${_src})
      set(_path ${_src})
      get_filename_component(_id ${_src} NAME_WE)
    else()
      set(_path ${PROJECT_SOURCE_DIR}/${_src})
      string(MAKE_C_IDENTIFIER ${_src} _id)
    endif()
    set(_obj ${_fz}/obj/${_id}.o)
    add_custom_command(
      OUTPUT ${_obj}
      COMMAND ${CMAKE_COMMAND} -E make_directory ${_fz}/obj
      COMMAND ${KRBMS_CLANGXX} ${_fz_flags} -MD -MF ${_obj}.d -c ${_path} -o ${_obj}
      DEPENDS ${_path}
      DEPFILE ${_obj}.d
      COMMENT "krbms_fuzz: ${_src} (clang++, libFuzzer + ASan + UBSan)"
      VERBATIM)
    list(APPEND _fz_objs ${_obj})
  endforeach()
  add_custom_command(
    OUTPUT ${_fz_bin}
    COMMAND ${KRBMS_CLANGXX} -fsanitize=fuzzer,address,undefined ${_fz_objs} -lfmt -lz -o ${_fz_bin}
    DEPENDS ${_fz_objs}
    COMMENT "Linking krbms_fuzz (toml, protocol, drive_cycle, mat, csv)"
    VERBATIM)
  add_custom_target(krbms_fuzz ALL DEPENDS ${_fz_bin})
endif()

if(KRBMS_BUILD_TESTS)
  foreach(_t IN LISTS KRBMS_FUZZ_TARGETS)
    if(KRBMS_CLANGXX)
      add_test(NAME fuzz.${_t}
               COMMAND sh ${PROJECT_SOURCE_DIR}/tests/fuzz/run_fuzz.sh ${_fz_bin} ${_t} ${KRBMS_FUZZ_SECONDS}
                       ${PROJECT_SOURCE_DIR}/tests/fuzz/${_t} ${CMAKE_BINARY_DIR}/fuzz/${_t})
    else()
      add_test(NAME fuzz.${_t}
               COMMAND sh -c "echo 'fuzz.${_t}: skipped: clang++ with libFuzzer is not installed (apt-get install clang libclang-rt-14-dev, or make deps)'; exit 77")
    endif()
    set_tests_properties(fuzz.${_t} PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 300 LABELS fuzz)
  endforeach()
endif()

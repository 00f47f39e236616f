find_package(GTest REQUIRED)
include(GoogleTest)
file(GLOB KRBMS_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
# controllers_test.cpp, the heaviest test file, goes last, into the
# highest-numbered unity batch, which Ninja 1.11 starts first (as two clean
# builds showed); compiled at the end, it kept one core idle while the build
# waited for it.
list(REMOVE_ITEM KRBMS_TEST_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/controllers_test.cpp)
list(APPEND KRBMS_TEST_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/controllers_test.cpp)
add_executable(krbms_tests ${KRBMS_TEST_SOURCES} ${CMAKE_CURRENT_SOURCE_DIR}/core_layout.cpp)
# core_layout.cpp compiles the controllers as the firmware core does (no AVX
# dispatch, so without the host's cache-line alignment of the K-R state): the
# sizes the C API reports (core_api_test.cpp). Outside the unity batches,
# whose other files see the host configuration.
set_source_files_properties(${CMAKE_CURRENT_SOURCE_DIR}/core_layout.cpp PROPERTIES
                            SKIP_UNITY_BUILD_INCLUSION ON COMPILE_DEFINITIONS KRBMS_NO_AVX_DISPATCH)
# Batches of 4, not 6: the test files are the heaviest, and the build ends
# with whichever batch finishes last (one core idle meanwhile).
set_target_properties(krbms_tests PROPERTIES UNITY_BUILD ${KRBMS_UNITY} UNITY_BUILD_BATCH_SIZE 4)
target_link_libraries(krbms_tests PRIVATE krbms GTest::gtest GTest::gtest_main krbms_warnings)
# In a Release build the test sources compile at -O1: 40 % less compile time
# than -O3 (g++ 12, one unity batch of six test files: 35 s against 59 s of
# CPU). The libraries, the CLI the tests run and the Python module keep -O3,
# and no result depends on the level (no -ffast-math; the sanitized build
# runs the same tests at -Og). -DKRBMS_TEST_OPT=-O3 restores it.
set(KRBMS_TEST_OPT "-O1" CACHE STRING "Optimization of the test sources in a Release build")
target_compile_options(krbms_tests PRIVATE $<$<CONFIG:Release>:${KRBMS_TEST_OPT}>)
# In the sanitized build the test sources compile with ASan but without
# UBSan, whose checks nearly doubled their compile time (g++ 12 -Og, on
# controllers_test.cpp: 28 s plain, 32 s ASan, 46-58 s ASan + UBSan). The
# libraries and the CLI keep both, so UBSan still checks every line of krbms
# the CLI runs; what it no longer sees is an inline function that a test
# source instantiates itself, whose copy the test binary may link instead of
# the library's.
set_target_properties(krbms_tests PROPERTIES KRBMS_SANITIZE_ADDRESS_ONLY ON)
target_compile_definitions(krbms_tests PRIVATE KRBMS_CLI="$<TARGET_FILE:krbms_cli>" KRBMS_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
# The tests run the CLI, but do not wait for it to compile: the two build in
# parallel, and `cmake --build` (all targets) builds both before ctest.
gtest_discover_tests(krbms_tests DISCOVERY_TIMEOUT 60)

# Its own executable: it replaces the global operator new to count allocations.
add_executable(krbms_alloc_tests alloc/alloc_test.cpp)
target_link_libraries(krbms_alloc_tests PRIVATE krbms GTest::gtest GTest::gtest_main krbms_warnings)
gtest_discover_tests(krbms_alloc_tests DISCOVERY_TIMEOUT 60)

# The source checks read the sources, not a build: they run in the Release
# build only (the sanitized build would run the same checks on the same files).
find_package(Python3 COMPONENTS Interpreter REQUIRED)
if(NOT KRBMS_SANITIZE)
  # The layers' includes point one way (README "Map of the code"): the check
  # fails, naming file and line, on any include of a higher layer.
  add_test(NAME layers.includes_point_down
           COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/layers/check_layers.py ${PROJECT_SOURCE_DIR})
  # ... and the check itself catches an include that points up.
  add_test(NAME layers.check_catches_upward_include
           COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/layers/check_layers_test.py
                   ${CMAKE_CURRENT_SOURCE_DIR}/layers/check_layers.py)

  # The light headers stay light (issue 26 item 4): no host-layer header
  # reaches a controller's class or Eigen, sim/simulate.hpp reaches no heavy
  # standard or third-party header, src/jobs/charge_jobs.cpp preprocesses to
  # under 40 000 lines; and the check catches a planted violation.
  get_target_property(KRBMS_EIGEN_INCLUDE Eigen3::Eigen INTERFACE_INCLUDE_DIRECTORIES)
  add_test(NAME layers.headers_stay_light
           COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/layers/check_header_weight.py ${PROJECT_SOURCE_DIR}
                   ${CMAKE_CXX_COMPILER} ${PROJECT_SOURCE_DIR}/include ${PROJECT_SOURCE_DIR}/bindings/c/include
                   ${KRBMS_EIGEN_INCLUDE})
  add_test(NAME layers.header_check_catches_heavy_include
           COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/layers/check_header_weight_test.py
                   ${CMAKE_CURRENT_SOURCE_DIR}/layers/check_header_weight.py ${PROJECT_SOURCE_DIR}
                   ${CMAKE_CXX_COMPILER} ${KRBMS_EIGEN_INCLUDE})
  # The deterministic numbers of the README and docs/near-oracle.md are the
  # program's (issue 30 item 9): krbms reproduce and krbms robustness, ~12 s.
  add_test(NAME docs.numbers_match_the_program
           COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/docs/check_doc_numbers.py $<TARGET_FILE:krbms_cli>
                   ${PROJECT_SOURCE_DIR})
endif()

# Past one machine (docs/cluster.md): the Slurm array recipe and, when built
# with MPI, `mpirun -n 2 krbms grid --mpi` give a single process's bytes.
add_test(NAME cluster.slurm_array_matches_single_process
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cluster/cluster_test.sh $<TARGET_FILE:krbms_cli> ${PROJECT_SOURCE_DIR} slurm)
find_program(KRBMS_MPIRUN mpirun)
if(MPI_C_FOUND AND KRBMS_MPIRUN)
  add_test(NAME cluster.mpirun_matches_single_process
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cluster/cluster_test.sh $<TARGET_FILE:krbms_cli> ${PROJECT_SOURCE_DIR} mpi)
  # OpenMPI keeps allocations until exit that LeakSanitizer would report; every other check stays on.
  set_tests_properties(cluster.mpirun_matches_single_process PROPERTIES ENVIRONMENT "ASAN_OPTIONS=detect_leaks=0")
endif()

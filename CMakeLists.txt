cmake_minimum_required(VERSION 3.25)
project(krbms VERSION 0.1.0 LANGUAGES C CXX)
include(GNUInstallDirs)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

option(KRBMS_WERROR "Treat warnings as errors" OFF)
option(KRBMS_SANITIZE "Build with AddressSanitizer + UndefinedBehaviorSanitizer" OFF)
# The front ends, tests and benchmarks default to ON only when krbms is the
# top-level project: add_subdirectory(krbms) from a parent builds the library
# alone (no CLI11, GoogleTest, Google Benchmark, gnuplot; no `krbms` binary
# in the parent's build) unless asked (README "Install and use as a library").
option(KRBMS_BUILD_TESTS "Build the GoogleTest suite (needs GoogleTest, libmatio, the CLI)" ${PROJECT_IS_TOP_LEVEL})
option(KRBMS_BUILD_BENCH "Build the Google Benchmark suite" ${PROJECT_IS_TOP_LEVEL})
option(KRBMS_BUILD_CLI "Build the krbms command-line program (needs CLI11 and libmatio)" ${PROJECT_IS_TOP_LEVEL})
option(KRBMS_INSTALL "Generate install rules and the exported CMake package" ${PROJECT_IS_TOP_LEVEL})
# libmatio (the NASA RW .mat writer) and libhdf5 (the MAT 7.3 reader): AUTO
# uses them when pkg-config finds them, ON requires them, OFF leaves them out.
set(KRBMS_WITH_MATIO AUTO CACHE STRING "Build the NASA .mat writer with libmatio (AUTO, ON, OFF)")
set(KRBMS_WITH_HDF5 AUTO CACHE STRING "Read MAT 7.3 files with libhdf5 (AUTO, ON, OFF)")
set_property(CACHE KRBMS_WITH_MATIO PROPERTY STRINGS AUTO ON OFF)
set_property(CACHE KRBMS_WITH_HDF5 PROPERTY STRINGS AUTO ON OFF)
if(KRBMS_BUILD_TESTS AND NOT KRBMS_BUILD_CLI)
  message(FATAL_ERROR "krbms: KRBMS_BUILD_TESTS=ON needs KRBMS_BUILD_CLI=ON (the tests run the CLI)")
endif()
# Every multi-file target compiles as a few unity batches: each file parsed
# Eigen, nlohmann-json, fmt and CLI11, GoogleTest or pybind11 again, and
# instantiated the same templates again. On 2 cores (g++ 12) this takes a
# third off the build (README, "Build and test"). (A precompiled header did not help:
# the time is in instantiation more than in parsing.) File-local names must
# therefore be unique within a target; -DKRBMS_UNITY=OFF for a file-by-file
# build while editing.
option(KRBMS_UNITY "Unity-build the libraries, the CLI, the tests and the Python module" ON)
set(KRBMS_UNITY_BATCH 6 CACHE STRING "Source files per unity batch (KRBMS_UNITY; the tests use 4)")

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(fmt REQUIRED)
if(KRBMS_BUILD_CLI)
  find_package(CLI11)
  if(NOT CLI11_FOUND)
    message(FATAL_ERROR "krbms: the CLI needs CLI11 (libcli11-dev; scripts/install-deps.sh), or configure "
                        "-DKRBMS_BUILD_CLI=OFF -DKRBMS_BUILD_TESTS=OFF for the library alone")
  endif()
endif()
find_package(nlohmann_json 3 REQUIRED)
find_package(tomlplusplus REQUIRED)
find_package(Boost 1.74 REQUIRED)
find_package(Threads REQUIRED)

add_library(krbms_warnings INTERFACE)
target_compile_options(krbms_warnings INTERFACE -Wall -Wextra -Wpedantic $<$<BOOL:${KRBMS_WERROR}>:-Werror>)
if(KRBMS_SANITIZE)
  # A target with the property KRBMS_SANITIZE_ADDRESS_ONLY (the test sources,
  # tests/CMakeLists.txt) compiles with ASan alone; everything else, the
  # libraries and the CLI the tests run included, with ASan and UBSan.
  target_compile_options(krbms_warnings INTERFACE
      $<IF:$<BOOL:$<TARGET_PROPERTY:KRBMS_SANITIZE_ADDRESS_ONLY>>,-fsanitize=address,-fsanitize=address$<COMMA>undefined>
      -fno-sanitize-recover=all -fno-omit-frame-pointer)
  target_link_options(krbms_warnings INTERFACE -fsanitize=address,undefined)
  # Executables without PIE: UBSan's check data holds ~890 000 pointers (to
  # type descriptors and file names), which a position-independent krbms
  # must relocate at every start (a 21 MB .rela.dyn). The tests start the
  # sanitized CLI thousands of times; each start took 0.22 s, 0.16 s without
  # PIE (krbms simulate --horizon-s 10, 2026-12-23). Nothing else changes:
  # the same code, checked the same way.
  target_link_options(krbms_warnings INTERFACE $<$<STREQUAL:$<TARGET_PROPERTY:TYPE>,EXECUTABLE>:-no-pie>)
endif()

# The library, one target per layer (README "Map of the code"); each layer
# links only the layers below it, and tests/layers/check_layers.py (ctest
# layers.includes_point_down) fails on any include that points up a layer.
#   base < control < sim < study < io < report < jobs < front ends (apps/, bindings/)
find_package(PkgConfig REQUIRED)
include(cmake/optional_deps.cmake)  # KRBMS_HAVE_MATIO: writes RW files (CLI, tests); KRBMS_HAVE_HDF5: reads MAT 7.3
find_package(ZLIB REQUIRED)                                   # inflates compressed MAT v5 variables
find_package(NLopt REQUIRED)                                  # least-squares fit of R0..C2 to measured voltage (libnlopt-cxx-dev)

# base: units, constants, the OCV table, RC decay, SplitMix64, the RNG. Header-only; no heap, no strings.
add_library(krbms_base INTERFACE)
target_include_directories(krbms_base INTERFACE $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
                                                $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
# control: the controller core (interface, observer, controllers, ridge, supervisor). Header-only,
# firmware rules: no heap in step, no exceptions, no I/O (bindings/c compiles it -fno-exceptions -fno-rtti).
add_library(krbms_control INTERFACE)
target_link_libraries(krbms_control INTERFACE krbms_base Eigen3::Eigen)
# sim: cells, the plant, sensors and sensor faults, scenarios, the method registry, one closed-loop charge.
add_library(krbms_sim STATIC
  src/sim/validate.cpp
  src/sim/limits.cpp
  src/sim/text.cpp
  src/sim/input_files.cpp
  src/sim/cell.cpp
  src/sim/plant.cpp
  src/sim/builtin_cells.cpp
  src/sim/builtin_rw26.cpp
  src/sim/sensor_faults.cpp
  src/sim/schema.cpp
  src/sim/scenario.cpp
  src/sim/supervisor_config.cpp
  src/sim/methods.cpp
  src/sim/methods_double.cpp
  src/sim/methods_float.cpp
  src/sim/simulate.cpp
  src/sim/protocol.cpp
  src/sim/protocol_run.cpp)
target_link_libraries(krbms_sim PUBLIC krbms_control fmt::fmt Threads::Threads)
# study: statistics, grids and tunings, the paper's experiments, the fault campaign, the NASA calibration.
add_library(krbms_study STATIC
  src/study/stats.cpp
  src/study/parallel.cpp
  src/study/grid.cpp
  src/study/experiment_support.cpp
  src/study/sweeps.cpp
  src/study/crosscell.cpp
  src/study/ablation.cpp
  src/study/residual.cpp
  src/study/robustness.cpp
  src/study/gating.cpp
  src/study/experiments.cpp
  src/study/claims.cpp
  src/study/fault_campaign.cpp
  src/study/rw_data.cpp
  src/study/calibrate.cpp
  src/study/calibrate_fit.cpp
  src/study/twin_validation.cpp
  src/study/calibrate_twin.cpp
  src/study/paper_results.cpp
  src/study/protocol_study.cpp
  src/study/fit_paper.cpp
  src/study/paper_readings.cpp)
include(cmake/paper_fit.cmake)
# NLopt: BOBYQA for the RC fit on measured voltage (study/calibrate_fit) and for krbms fit-paper (study/fit_paper).
target_link_libraries(krbms_study PUBLIC krbms_sim nlohmann_json::nlohmann_json Boost::headers PRIVATE NLopt::nlopt)
# io: files in and out (TOML, the NASA .mat reader and writer, atomic files, the gnuplot runner).
add_library(krbms_io STATIC
  src/io/toml_io.cpp
  src/io/experiment_json.cpp
  src/io/tuning_json.cpp
  src/io/fault_toml.cpp
  src/io/atomic_file.cpp
  src/io/mat_stream.cpp
  src/io/grid_json.cpp
  src/io/fault_json.cpp
  src/io/calibration_json.cpp
  src/io/gnuplot.cpp
  src/io/nasa_mat.cpp
  src/io/nasa_csv.cpp
  src/io/paper_fit_toml.cpp)
target_link_libraries(krbms_io PUBLIC krbms_study ZLIB::ZLIB PRIVATE tomlplusplus::tomlplusplus)
krbms_io_optional_sources()  # nasa_mat_v73.cpp (libhdf5), nasa_mat_writer.cpp and mat_table.cpp (libmatio) when found
# report: reporters over records (CSV, JSON, Markdown tables, figures), written through io.
add_library(krbms_report STATIC
  src/report/records.cpp
  src/report/protocol_records.cpp
  src/report/grid_report.cpp
  src/report/experiment_report.cpp
  src/report/experiment_tables.cpp
  src/report/experiment_figures.cpp
  src/report/reproduce_report.cpp
  src/report/fault_report.cpp
  src/report/calibration_report.cpp
  src/report/figures.cpp
  src/report/protocol_report.cpp
  src/report/paper_compare.cpp)
target_link_libraries(krbms_report PUBLIC krbms_io)
# jobs: what a front end asks for as one request (grid, experiment, compare,
# simulate, reproduce, tune-ekf), with the MPC tuning rule, the text forms of
# lists, shards and compare pairs, progress and cancellation.
add_library(krbms_jobs STATIC
  src/jobs/parse.cpp
  src/jobs/mpc_tuning.cpp
  src/jobs/grid_job.cpp
  src/jobs/charge_jobs.cpp
  src/jobs/experiment_job.cpp
  src/jobs/tune_ekf_job.cpp
  src/jobs/reproduce.cpp
  # Last: in the first unity batch, sweep.cpp's code before experiment_job.cpp
  # made g++ 12 warn -Wmaybe-uninitialized (a false positive) there.
  src/jobs/sweep.cpp)
target_link_libraries(krbms_jobs PUBLIC krbms_report)

set(KRBMS_LAYER_LIBRARIES krbms_sim krbms_study krbms_io krbms_report krbms_jobs)
foreach(lib IN LISTS KRBMS_LAYER_LIBRARIES)
  target_link_libraries(${lib} PRIVATE $<BUILD_INTERFACE:krbms_warnings>)
  set_target_properties(${lib} PROPERTIES UNITY_BUILD ${KRBMS_UNITY} UNITY_BUILD_BATCH_SIZE ${KRBMS_UNITY_BATCH})
endforeach()
# The whole host library, for the front ends.
add_library(krbms INTERFACE)
target_link_libraries(krbms INTERFACE krbms_jobs)
foreach(layer base control sim study io report jobs)
  add_library(krbms::${layer} ALIAS krbms_${layer})
endforeach()
add_library(krbms::krbms ALIAS krbms)

if(KRBMS_BUILD_CLI)
# The CLI: main.cpp registers the subcommands, one file each (apps/cli/commands.hpp).
add_executable(krbms_cli
  apps/cli/main.cpp
  apps/cli/cli.cpp
  apps/cli/list.cpp
  apps/cli/simulate.cpp
  apps/cli/protocol_options.cpp
  apps/cli/compare.cpp
  apps/cli/grid.cpp
  apps/cli/grid_mpi.cpp
  apps/cli/reproduce.cpp
  apps/cli/experiment.cpp
  apps/cli/merge.cpp
  apps/cli/tune_ekf.cpp
  apps/cli/cell.cpp
  apps/cli/protocol_study.cpp
  apps/cli/fit_paper.cpp)
set_target_properties(krbms_cli PROPERTIES OUTPUT_NAME krbms RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}
                                           UNITY_BUILD ${KRBMS_UNITY} UNITY_BUILD_BATCH_SIZE ${KRBMS_UNITY_BATCH})
target_link_libraries(krbms_cli PRIVATE krbms CLI11::CLI11 krbms_warnings)
if(NOT KRBMS_HAVE_MATIO)
  message(FATAL_ERROR "krbms: the CLI needs libmatio (krbms extract writes .mat files): install libmatio-dev, or "
                      "configure -DKRBMS_BUILD_CLI=OFF -DKRBMS_BUILD_TESTS=OFF for the library alone")
endif()
# krbms grid --mpi (docs/cluster.md): the CLI alone links MPI (the C API of
# OpenMPI); the library does not. Without it --mpi is a usage error.
option(KRBMS_MPI "Build krbms grid --mpi when an MPI library is found" ON)
if(KRBMS_MPI)
  find_package(MPI COMPONENTS C)
  if(MPI_C_FOUND)
    target_link_libraries(krbms_cli PRIVATE MPI::MPI_C)
    # The C API only: no MPI C++ bindings (deprecated; they need libmpi_cxx).
    target_compile_definitions(krbms_cli PRIVATE KRBMS_HAVE_MPI=1 OMPI_SKIP_MPICXX=1 MPICH_SKIP_MPICXX=1)
  else()
    message(STATUS "krbms: no MPI found; grid --mpi is off (apt-get install libopenmpi-dev openmpi-bin)")
  endif()
endif()
endif()  # KRBMS_BUILD_CLI

if(KRBMS_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(KRBMS_BUILD_BENCH)
  find_package(benchmark REQUIRED)
  add_subdirectory(bench)
endif()

# Optional parts, each in its own cmake file (NASA .mat ingestion, firmware core / C API, Python module).
include(cmake/nasa.cmake OPTIONAL)
include(cmake/core.cmake OPTIONAL)
include(cmake/python.cmake OPTIONAL)
include(cmake/faults.cmake OPTIONAL)
# libFuzzer: the TOML loaders, the protocol parser, the drive-cycle reader, the MAT v5 reader (one clang++ binary).
include(cmake/fuzz.cmake)
# install() rules, krbmsConfig.cmake, krbms.pc / krbms-core.pc (README "Install and use as a library").
include(cmake/install.cmake)

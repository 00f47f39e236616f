cmake_minimum_required(VERSION 3.25)
project(krbms VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

option(KRBMS_WERROR "Treat warnings as errors" OFF)
option(KRBMS_SANITIZE "Build with AddressSanitizer + UndefinedBehaviorSanitizer" OFF)
option(KRBMS_BUILD_TESTS "Build the GoogleTest suite" ON)
option(KRBMS_BUILD_BENCH "Build the Google Benchmark suite" ON)

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(fmt REQUIRED)
find_package(CLI11 REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(tomlplusplus REQUIRED)
find_package(Boost 1.74 REQUIRED)
find_package(Threads REQUIRED)

add_library(krbms_warnings INTERFACE)
target_compile_options(krbms_warnings INTERFACE -Wall -Wextra -Wpedantic $<$<BOOL:${KRBMS_WERROR}>:-Werror>)
if(KRBMS_SANITIZE)
  target_compile_options(krbms_warnings INTERFACE -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer)
  target_link_options(krbms_warnings INTERFACE -fsanitize=address,undefined)
endif()

add_library(krbms STATIC
  src/plant/validate.cpp
  src/plant/cell.cpp
  src/plant/plant.cpp
  src/plant/builtin_cells.cpp
  src/sim/schema.cpp
  src/experiments/scenario.cpp
  src/experiments/methods.cpp
  src/experiments/methods_double.cpp
  src/experiments/methods_float.cpp
  src/experiments/simulate.cpp
  src/experiments/grid.cpp
  src/experiments/experiments.cpp
  src/io/toml_io.cpp
  src/io/atomic_file.cpp
  src/io/gnuplot.cpp
  src/report/records.cpp
  src/report/grid_report.cpp
  src/report/figures.cpp
  src/report/reproduce.cpp
  src/stats/stats.cpp
)
target_include_directories(krbms PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(krbms PUBLIC Eigen3::Eigen fmt::fmt nlohmann_json::nlohmann_json Boost::headers Threads::Threads
                      PRIVATE tomlplusplus::tomlplusplus krbms_warnings)

add_executable(krbms_cli apps/krbms/main.cpp)
set_target_properties(krbms_cli PROPERTIES OUTPUT_NAME krbms RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})
target_link_libraries(krbms_cli PRIVATE krbms CLI11::CLI11 krbms_warnings)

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

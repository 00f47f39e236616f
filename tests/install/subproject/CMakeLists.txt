# A parent project that adds krbms with add_subdirectory and nothing else
# (ctest install.library_only_subproject). Configured with CLI11, GoogleTest,
# Google Benchmark and pybind11 hidden and libmatio/libhdf5 off, it must
# configure, leave out the CLI, tests, benchmarks, examples and Python module,
# and build a C program against krbms::core.
cmake_minimum_required(VERSION 3.25)
project(krbms_parent LANGUAGES C CXX)
if(NOT KRBMS_SOURCE_DIR)
  message(FATAL_ERROR "pass -DKRBMS_SOURCE_DIR=<the krbms source tree>")
endif()
add_subdirectory(${KRBMS_SOURCE_DIR} krbms)
foreach(t krbms_cli krbms_tests krbms_bench krbms_python krbms_firmware_example)
  if(TARGET ${t})
    message(FATAL_ERROR "add_subdirectory(krbms) defined ${t}: only the library belongs in a parent's build")
  endif()
endforeach()
foreach(t krbms::sim krbms::io krbms::krbms krbms::core)
  if(NOT TARGET ${t})
    message(FATAL_ERROR "add_subdirectory(krbms) did not define ${t}")
  endif()
endforeach()
add_executable(parent_app ${CMAKE_CURRENT_SOURCE_DIR}/../c_consumer/main.c)
target_link_libraries(parent_app PRIVATE krbms::core)

# An outside plain-C project using the INSTALLED C API through find_package
# (ctest install.c_find_package; tests/install/CMakeLists.txt): C alone (no
# C++ enabled, so CMake links with the C compiler), and krbms::core the only
# library named (README "Install and use as a library").
cmake_minimum_required(VERSION 3.25)
project(krbms_c_consumer LANGUAGES C)
set(CMAKE_C_STANDARD 99)
set(CMAKE_C_STANDARD_REQUIRED ON)
set(CMAKE_C_EXTENSIONS OFF)
find_package(krbms 0.1 CONFIG REQUIRED)
add_executable(c_consumer ${CMAKE_CURRENT_SOURCE_DIR}/../c_consumer/main.c)
target_compile_options(c_consumer PRIVATE -Wall -Wextra -Wpedantic -Werror)
target_link_libraries(c_consumer PRIVATE krbms::core)

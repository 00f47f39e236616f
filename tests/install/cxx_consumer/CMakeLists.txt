# An outside C++ project using the INSTALLED krbms through find_package
# (ctest install.cxx_find_package; tests/install/CMakeLists.txt).
cmake_minimum_required(VERSION 3.25)
project(krbms_cxx_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
find_package(krbms 0.1 CONFIG REQUIRED)
add_executable(cxx_consumer main.cpp)
target_link_libraries(cxx_consumer PRIVATE krbms::sim krbms::io)

find_package(GTest REQUIRED)
include(GoogleTest)
file(GLOB KRBMS_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
add_executable(krbms_tests ${KRBMS_TEST_SOURCES})
target_link_libraries(krbms_tests PRIVATE krbms GTest::gtest GTest::gtest_main krbms_warnings)
target_compile_definitions(krbms_tests PRIVATE KRBMS_CLI="$<TARGET_FILE:krbms_cli>" KRBMS_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_dependencies(krbms_tests krbms_cli)
gtest_discover_tests(krbms_tests DISCOVERY_TIMEOUT 60)

# Its own executable: it replaces the global operator new to count allocations.
add_executable(krbms_alloc_tests alloc/alloc_test.cpp)
target_link_libraries(krbms_alloc_tests PRIVATE krbms GTest::gtest GTest::gtest_main krbms_warnings)
gtest_discover_tests(krbms_alloc_tests DISCOVERY_TIMEOUT 60)

# The layers' includes point one way (README "Map of the code"): the check
# fails, naming file and line, on any include of a higher layer.
find_package(Python3 COMPONENTS Interpreter REQUIRED)
add_test(NAME layers.includes_point_down
         COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/layers/check_layers.py ${PROJECT_SOURCE_DIR})
# ... and the check itself catches an include that points up.
add_test(NAME layers.check_catches_upward_include
         COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/layers/check_layers_test.py
                 ${CMAKE_CURRENT_SOURCE_DIR}/layers/check_layers.py)

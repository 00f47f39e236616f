# Install rules and the exported CMake package (issue 18; README "Install and
# use as a library"). Included at the end of the top-level CMakeLists.txt.
#   cmake --install build --prefix P     installs
#     P/include/krbms/...                   the C++ headers, P/include/krbms_core.h the C API
#     P/lib/libkrbms_{sim,study,io,report,jobs}.a, libkrbms_core.a (C API), libkrbms_core_c.a
#     P/lib/cmake/krbms/krbmsConfig*.cmake  find_package(krbms CONFIG): krbms::base, ::control,
#                                           ::sim, ::study, ::io, ::report, ::jobs, ::krbms (all), ::core (C API)
#     P/lib/pkgconfig/krbms.pc, krbms-core.pc
#     P/bin/krbms                           when KRBMS_BUILD_CLI
#   The Python module only with KRBMS_INSTALL_PYTHON=ON (cmake/python.cmake) or by `pip install .`.
if(NOT KRBMS_INSTALL)
  return()
endif()
include(CMakePackageConfigHelpers)

set(KRBMS_CMAKE_DIR ${CMAKE_INSTALL_LIBDIR}/cmake/krbms CACHE STRING "Where krbmsConfig.cmake is installed (relative to the prefix)")
set(_krbms_exported krbms_base krbms_control krbms_sim krbms_study krbms_io krbms_report krbms_jobs krbms)
foreach(layer base control sim study io report jobs)
  set_target_properties(krbms_${layer} PROPERTIES EXPORT_NAME ${layer})
endforeach()
if(TARGET krbms_core)
  list(APPEND _krbms_exported krbms_core krbms_core_c)
  set_target_properties(krbms_core_c PROPERTIES EXPORT_NAME core_c)
endif()
install(TARGETS ${_krbms_exported} EXPORT krbmsTargets COMPONENT devel
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
        INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
set(_krbms_header_excludes "")
if(NOT KRBMS_HAVE_MATIO)
  set(_krbms_header_excludes PATTERN nasa_mat_writer.hpp EXCLUDE)  # its functions are not in the library
endif()
install(DIRECTORY ${PROJECT_SOURCE_DIR}/include/krbms DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} COMPONENT devel
        FILES_MATCHING PATTERN "*.hpp" PATTERN "*.h" ${_krbms_header_excludes})
if(TARGET krbms_core)
  install(FILES ${PROJECT_SOURCE_DIR}/bindings/c/include/krbms_core.h DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}
          COMPONENT devel)
endif()
if(TARGET krbms_cli)
  install(TARGETS krbms_cli RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT cli)
endif()

install(EXPORT krbmsTargets NAMESPACE krbms:: DESTINATION ${KRBMS_CMAKE_DIR} COMPONENT devel)
configure_package_config_file(${CMAKE_CURRENT_LIST_DIR}/krbmsConfig.cmake.in
                              ${CMAKE_BINARY_DIR}/install/krbmsConfig.cmake
                              INSTALL_DESTINATION ${KRBMS_CMAKE_DIR})
# 0.x: a minor version may break the API.
write_basic_package_version_file(${CMAKE_BINARY_DIR}/install/krbmsConfigVersion.cmake
                                 VERSION ${PROJECT_VERSION} COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_BINARY_DIR}/install/krbmsConfig.cmake ${CMAKE_BINARY_DIR}/install/krbmsConfigVersion.cmake
        DESTINATION ${KRBMS_CMAKE_DIR} COMPONENT devel)

# pkg-config. The libraries are static, so Libs names every library they
# need (not Libs.private, which plain `pkg-config --libs` leaves out).
# prefix is found from the .pc file's own place, so `cmake --install --prefix P` works.
file(RELATIVE_PATH KRBMS_PC_UP "/krbms_prefix/${CMAKE_INSTALL_LIBDIR}/pkgconfig" "/krbms_prefix")
string(REGEX REPLACE "/$" "" KRBMS_PC_UP "${KRBMS_PC_UP}")
set(KRBMS_PC_REQUIRES "eigen3 fmt nlohmann_json tomlplusplus nlopt zlib")
if(KRBMS_HAVE_MATIO)
  string(APPEND KRBMS_PC_REQUIRES " matio")
endif()
if(KRBMS_HAVE_HDF5)
  string(APPEND KRBMS_PC_REQUIRES " hdf5")
endif()
configure_file(${CMAKE_CURRENT_LIST_DIR}/krbms.pc.in ${CMAKE_BINARY_DIR}/install/krbms.pc @ONLY)
set(_krbms_pc ${CMAKE_BINARY_DIR}/install/krbms.pc)
if(TARGET krbms_core)
  configure_file(${CMAKE_CURRENT_LIST_DIR}/krbms-core.pc.in ${CMAKE_BINARY_DIR}/install/krbms-core.pc @ONLY)
  list(APPEND _krbms_pc ${CMAKE_BINARY_DIR}/install/krbms-core.pc)
endif()
install(FILES ${_krbms_pc} DESTINATION ${CMAKE_INSTALL_LIBDIR}/pkgconfig COMPONENT devel)

if(KRBMS_BUILD_TESTS AND NOT KRBMS_SANITIZE)
  add_subdirectory(${PROJECT_SOURCE_DIR}/tests/install ${CMAKE_BINARY_DIR}/tests/install)
endif()

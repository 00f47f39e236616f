# libmatio and libhdf5, each optional for the library (KRBMS_WITH_MATIO,
# KRBMS_WITH_HDF5: AUTO, ON or OFF). Included by the top-level CMakeLists.txt
# after find_package(PkgConfig). What is left out is said in one status line.
#   libhdf5  -> src/io/nasa_mat_v73.cpp: the NASA reader's MAT 7.3 backend. Without it
#               src/io/nasa_mat_v73_none.cpp makes a MAT 7.3 file an InputError
#               naming the file (MAT level 5 files, compressed or not, need only zlib).
#   libmatio -> src/io/nasa_mat_writer.cpp (include/krbms/io/nasa_mat_writer.hpp): writes
#               NASA RW-layout files; used by `krbms extract`, the tests and the NASA benchmark,
#               so the CLI and the tests need it; and src/io/mat_table.cpp: traces and runs as
#               MAT files (without it src/io/mat_table_none.cpp refuses a .mat name).
foreach(_dep MATIO HDF5)
  string(TOUPPER "${KRBMS_WITH_${_dep}}" _mode)
  if(NOT _mode MATCHES "^(AUTO|ON|OFF|TRUE|FALSE|YES|NO|1|0)$")
    message(FATAL_ERROR "krbms: KRBMS_WITH_${_dep}=${KRBMS_WITH_${_dep}}: must be AUTO, ON or OFF")
  endif()
  set(_krbms_mode_${_dep} ${_mode})
endforeach()

set(KRBMS_HAVE_MATIO OFF)
set(KRBMS_HAVE_HDF5 OFF)
if(NOT _krbms_mode_MATIO MATCHES "^(OFF|FALSE|NO|0)$")
  if(_krbms_mode_MATIO STREQUAL "AUTO")
    pkg_check_modules(MATIO QUIET IMPORTED_TARGET matio)
  else()
    pkg_check_modules(MATIO REQUIRED IMPORTED_TARGET matio)
  endif()
  set(KRBMS_HAVE_MATIO ${MATIO_FOUND})
endif()
if(NOT _krbms_mode_HDF5 MATCHES "^(OFF|FALSE|NO|0)$")
  if(_krbms_mode_HDF5 STREQUAL "AUTO")
    pkg_check_modules(NASA_HDF5 QUIET IMPORTED_TARGET hdf5)
  else()
    pkg_check_modules(NASA_HDF5 REQUIRED IMPORTED_TARGET hdf5)
  endif()
  set(KRBMS_HAVE_HDF5 ${NASA_HDF5_FOUND})
endif()

set(_on "")
set(_off "")
foreach(_p "MATIO;NASA .mat writer (libmatio)" "HDF5;MAT 7.3 reader (libhdf5)")
  list(GET _p 0 _k)
  list(GET _p 1 _what)
  if(KRBMS_HAVE_${_k})
    list(APPEND _on "${_what}")
  else()
    list(APPEND _off "${_what}")
  endif()
endforeach()
list(JOIN _on ", " _on)
list(JOIN _off ", " _off)
if(NOT _on)
  set(_on "none")
endif()
if(NOT _off)
  set(_off "none")
endif()
message(STATUS "krbms optional parts: on: ${_on}; off: ${_off}")
if(NOT KRBMS_HAVE_MATIO OR NOT KRBMS_HAVE_HDF5)
  message(STATUS "krbms: install libmatio-dev (it brings libhdf5-dev) to build what is off; "
                 "KRBMS_WITH_MATIO / KRBMS_WITH_HDF5 = AUTO, ON or OFF")
endif()

# Called after add_library(krbms_io ...): the sources and links of what was found.
function(krbms_io_optional_sources)
  if(KRBMS_HAVE_HDF5)
    target_sources(krbms_io PRIVATE ${PROJECT_SOURCE_DIR}/src/io/nasa_mat_v73.cpp)
    target_link_libraries(krbms_io PRIVATE PkgConfig::NASA_HDF5)
  else()
    target_sources(krbms_io PRIVATE ${PROJECT_SOURCE_DIR}/src/io/nasa_mat_v73_none.cpp)
  endif()
  if(KRBMS_HAVE_MATIO)
    target_sources(krbms_io PRIVATE ${PROJECT_SOURCE_DIR}/src/io/nasa_mat_writer.cpp ${PROJECT_SOURCE_DIR}/src/io/mat_table.cpp)
    target_link_libraries(krbms_io PUBLIC PkgConfig::MATIO)  # nasa_mat_writer.hpp includes <matio.h>
  else()
    # MAT export (--trace run.mat, runs.mat): an InputError saying libmatio is missing; grids skip runs.mat.
    target_sources(krbms_io PRIVATE ${PROJECT_SOURCE_DIR}/src/io/mat_table_none.cpp)
  endif()
endfunction()

# The built-in cell set "paper-fit" (issue 15): data/paper_fit.toml, written by
# `krbms fit-paper`, is checked in; its first six keys of each [CELL] table
# (the fitted cell-file values) become C++ initializers in
# ${CMAKE_BINARY_DIR}/generated/paper_fit_cells.inc, included by
# src/sim/builtin_cells.cpp. One source for the values: reconfigure after
# regenerating the file (CMake does so by itself: the file is a configure
# dependency).
set(_pf_file ${PROJECT_SOURCE_DIR}/data/paper_fit.toml)
set(_pf_out "")
if(EXISTS ${_pf_file})
  set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${_pf_file})
  file(STRINGS ${_pf_file} _pf_lines)
  set(_pf_cell "")
  foreach(_l IN LISTS _pf_lines)
    if(_l MATCHES "^\\[([A-Za-z0-9_]+)\\]$")
      set(_pf_cell ${CMAKE_MATCH_1})
    elseif(_pf_cell AND _l MATCHES "^(r0_ohm|r1_ohm|c1_farad|r2_ohm|c2_farad|cp_j_per_kg_k) = ([-+0-9.eE]+)$")
      string(APPEND _pf_out "    {\"${_pf_cell}\", \"${CMAKE_MATCH_1}\", ${CMAKE_MATCH_2}},\n")
    endif()
  endforeach()
else()
  message(WARNING "data/paper_fit.toml is missing: the paper-fit cell set is empty (run krbms fit-paper)")
endif()
file(CONFIGURE OUTPUT ${CMAKE_BINARY_DIR}/generated/paper_fit_cells.inc CONTENT "${_pf_out}" @ONLY)
target_include_directories(krbms_sim PRIVATE ${CMAKE_BINARY_DIR}/generated)

// The built-in cell RW26: the values of data/cells/RW26.toml, compiled in.
// builtin_rw26.inc is generated (do not edit): see docs/nasa.md, "A real cell
// in the twin"; the test RealDataRw26.BuiltinCellIsTheCheckedInToml keeps the
// two equal and RealDataRw26.BuiltinCellRegeneratesFromTheFile regenerates it
// when the data is present.
#include "krbms/sim/builtin_cells.hpp"

namespace krbms {

CellParams builtin_rw26_cell() {
  CellParams c;
#include "builtin_rw26.inc"
  return c;
}

}  // namespace krbms

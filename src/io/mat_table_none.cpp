// MAT export in a build without libmatio (cmake/optional_deps.cmake).
#include "krbms/io/mat_table.hpp"
#include "krbms/sim/error.hpp"

namespace krbms {

bool mat_export_built() { return false; }

void write_mat_table(const std::string& path, const std::string&, const std::vector<MatColumn>&) {
  throw InputError(path + ": this krbms was built without libmatio, so it writes no MAT files (install libmatio-dev "
                   "and reconfigure; or give a .csv name)");
}

}  // namespace krbms

// The NASA reader's MAT 7.3 backend when krbms is built without libhdf5
// (KRBMS_WITH_HDF5=OFF or libhdf5 not found; cmake/optional_deps.cmake):
// a MAT 7.3 file is an input error naming the file. MAT level 5 files are
// read as always (nasa_mat.cpp, zlib only).
#include <memory>

#include "krbms/sim/error.hpp"
#include "nasa_mat_internal.hpp"

namespace krbms::nasa::detail {

std::unique_ptr<Backend> open_v73(StepReader::Impl& im) {
  throw InputError(im.at("MAT 7.3 (HDF5) file, but this krbms was built without libhdf5 (KRBMS_WITH_HDF5); "
                         "save it as MAT level 5 (MATLAB: save -v7) or rebuild krbms with libhdf5-dev"));
}

}  // namespace krbms::nasa::detail

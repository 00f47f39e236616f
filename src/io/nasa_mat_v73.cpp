// MAT 7.3 backend of the NASA RW reader: the file is HDF5 behind a 512-byte
// MAT user block. MATLAB (and libmatio) store a struct as a group with
// MATLAB_class = "struct"; a 1xN struct array stores each field as a dataset
// of N object references into "#refs#", one referenced dataset per element.
// MATLAB dimensions are the HDF5 dimensions reversed (a 1xn row is an (n, 1)
// dataset); an empty array is a dataset of its dimensions with the attribute
// MATLAB_empty = 1; char data is uint16 (UTF-16); complex data is a compound
// of "real" and "imag". We read one referenced dataset at a time, so memory
// stays at the size of one step (plus libhdf5's metadata cache).
#include <hdf5.h>

#include <algorithm>
#include <cstring>
#include <limits>
#include <memory>

#include "krbms/sim/error.hpp"
#include "nasa_mat_internal.hpp"

namespace krbms::nasa::detail {

namespace {

using Impl = StepReader::Impl;

/// References read per field at a time (8 bytes each).
constexpr hsize_t kRefBlock = 1024;

/// An HDF5 identifier closed with the function that fits its kind.
class Hid {
 public:
  Hid() = default;
  explicit Hid(hid_t id) : id_(id) {}
  Hid(Hid&& o) noexcept : id_(o.id_) { o.id_ = -1; }
  Hid& operator=(Hid&& o) noexcept {
    if (this != &o) {
      reset();
      id_ = o.id_;
      o.id_ = -1;
    }
    return *this;
  }
  Hid(const Hid&) = delete;
  Hid& operator=(const Hid&) = delete;
  ~Hid() { reset(); }
  hid_t get() const { return id_; }
  bool ok() const { return id_ >= 0; }
  void reset() {
    if (id_ >= 0) {
      switch (H5Iget_type(id_)) {
        case H5I_FILE: H5Fclose(id_); break;
        case H5I_GROUP: H5Gclose(id_); break;
        case H5I_DATASET: H5Dclose(id_); break;
        case H5I_DATASPACE: H5Sclose(id_); break;
        case H5I_DATATYPE: H5Tclose(id_); break;
        case H5I_ATTR: H5Aclose(id_); break;
        case H5I_GENPROP_LST: H5Pclose(id_); break;
        default: H5Oclose(id_); break;
      }
    }
    id_ = -1;
  }

 private:
  hid_t id_ = -1;
};

herr_t collect_error(unsigned, const H5E_error2_t* e, void* out) {
  auto* s = static_cast<std::string*>(out);
  if (e && e->desc && *e->desc) *s = e->desc;  // keep the innermost description
  return 0;
}

/// The innermost message of libhdf5's error stack (then cleared).
std::string h5_error() {
  std::string msg;
  H5Ewalk2(H5E_DEFAULT, H5E_WALK_DOWNWARD, collect_error, &msg);
  H5Eclear2(H5E_DEFAULT);
  return msg.empty() ? "no detail from libhdf5" : msg;
}

/// A string attribute (fixed or variable length); empty when absent.
std::string string_attr(hid_t obj, const char* name) {
  // H5Aopen straight away: the attribute is there on every MATLAB array, and
  // a separate H5Aexists would look the name up twice.
  Hid a(H5Aopen(obj, name, H5P_DEFAULT));
  if (!a.ok()) {
    H5Eclear2(H5E_DEFAULT);
    return {};
  }
  Hid t(H5Aget_type(a.get()));
  if (H5Tget_class(t.get()) != H5T_STRING) return {};
  if (H5Tis_variable_str(t.get()) > 0) {
    char* p = nullptr;
    Hid mt(H5Tcopy(H5T_C_S1));
    H5Tset_size(mt.get(), H5T_VARIABLE);
    if (H5Aread(a.get(), mt.get(), &p) < 0 || !p) return {};
    std::string s(p);
    H5free_memory(p);
    return s;
  }
  const std::size_t n = H5Tget_size(t.get());
  if (n == 0 || n > 4096) return {};
  std::string s(n, '\0');
  Hid mt(H5Tcopy(H5T_C_S1));
  H5Tset_size(mt.get(), n);
  if (H5Aread(a.get(), mt.get(), s.data()) < 0) return {};
  s.resize(std::strlen(s.c_str()));
  return s;
}

/// An integer attribute (MATLAB_empty); 0 when absent.
long long int_attr(hid_t obj, const char* name) {
  if (H5Aexists(obj, name) <= 0) {
    H5Eclear2(H5E_DEFAULT);
    return 0;
  }
  Hid a(H5Aopen(obj, name, H5P_DEFAULT));
  if (!a.ok()) return 0;
  Hid sp(H5Aget_space(a.get()));
  if (H5Sget_simple_extent_npoints(sp.get()) != 1) return 1;
  long long v = 0;
  if (H5Aread(a.get(), H5T_NATIVE_LLONG, &v) < 0) return 0;
  return v;
}

/// One array as MATLAB sees it.
struct Array {
  std::string cls;                  ///< MATLAB_class ("double", "char", "cell", "struct", ...)
  bool is_group = false;
  bool empty = false;               ///< MATLAB_empty
  bool complex = false;             ///< compound (real, imag)
  H5T_class_t h5class = H5T_NO_CLASS;
  std::size_t type_size = 0;
  std::vector<hsize_t> dims;        ///< MATLAB order
  hsize_t numel = 0;

  std::string describe() const {
    std::string d;
    for (std::size_t k = 0; k < dims.size(); ++k) d += (k ? "x" : "") + std::to_string(dims[k]);
    const std::string c = (complex ? "complex " : "") + (cls.empty() ? std::string("untyped") : cls);
    return d.empty() ? c : d + " " + c;
  }
  bool is_vector() const {
    int big = 0;
    for (auto d : dims) big += d > 1;
    return big <= 1;
  }
};

class V73Backend final : public Backend {
 public:
  explicit V73Backend(Impl& im) : im_(im) { open(); }

  bool read_step(Step& out, std::string& type_raw) override {
    if (next_ > count_) return false;
    const std::size_t k = next_++;
    out.number = k;
    if (!scalar_ && (k - 1 < block_start_ || k - 1 >= block_start_ + block_len_)) load_refs(k - 1);
    type_raw.clear();
    for (int f = 0; f < kFieldCount; ++f) {
      const char* fname = kFieldNames[f];
      Hid obj;
      if (scalar_) {
        obj = Hid(H5Oopen(step_.get(), fname, H5P_DEFAULT));
      } else {
        hobj_ref_t ref = refs_[f][k - 1 - block_start_];
        obj = Hid(H5Rdereference2(field_dsets_[f].get(), H5P_DEFAULT, H5R_OBJECT, &ref));
      }
      if (!obj.ok()) fail(k, fname, "dangling or corrupt object reference (HDF5: " + h5_error() + ")");
      const Array a = inspect(obj.get(), k, fname);
      if (is_channel(f)) read_doubles(obj.get(), a, channel(out, f), k, fname);
      else if (f == kComment) read_string(obj.get(), a, out.comment, k, fname);
      else if (f == kDate) read_string(obj.get(), a, out.date, k, fname);
      else read_string(obj.get(), a, type_raw, k, fname);
    }
    return true;
  }

 private:
  [[noreturn]] void fail(std::size_t step, const char* field, const std::string& what) const {
    throw InputError(im_.at(element_name(step, field) + ": " + what));
  }

  Array inspect(hid_t obj, std::size_t step, const char* field) {
    Array a;
    a.cls = string_attr(obj, "MATLAB_class");
    const H5I_type_t kind = H5Iget_type(obj);
    if (kind == H5I_GROUP) {
      a.is_group = true;
      if (a.cls.empty()) a.cls = "struct";
      return a;
    }
    if (kind != H5I_DATASET) fail(step, field, "is neither a dataset nor a group (corrupt file)");
    Hid type(H5Dget_type(obj));
    a.h5class = H5Tget_class(type.get());
    a.type_size = H5Tget_size(type.get());
    a.complex = a.h5class == H5T_COMPOUND;
    Hid space(H5Dget_space(obj));
    const int rank = H5Sget_simple_extent_ndims(space.get());
    if (rank < 0 || rank > 32) fail(step, field, "unreadable dataspace (HDF5: " + h5_error() + ")");
    std::vector<hsize_t> d(static_cast<std::size_t>(rank));
    H5Sget_simple_extent_dims(space.get(), d.data(), nullptr);
    // An empty array is stored as its dimensions: an integer vector (uint64)
    // with MATLAB_empty = 1; only such a dataset needs the attribute lookup.
    if (a.h5class == H5T_INTEGER && a.type_size == 8) {
      hsize_t n = 1;
      for (hsize_t v : d) n *= v;
      if (n <= 32) a.empty = int_attr(obj, "MATLAB_empty") != 0;
    }
    if (a.empty) {
      // The dataset holds the dimensions of the empty array, not data.
      a.dims.assign(d.size() == 1 ? 2 : d.size(), 0);
      a.numel = 0;
      return a;
    }
    a.dims.assign(d.rbegin(), d.rend());
    if (a.dims.size() == 1) a.dims.insert(a.dims.begin(), 1);
    a.numel = 1;
    for (hsize_t v : a.dims) {
      if (v != 0 && a.numel > (hsize_t(1) << 62) / v) fail(step, field, "dimensions overflow (corrupt file)");
      a.numel *= v;
    }
    if (a.numel > 0 && a.type_size > 0) {
      // A dataset cannot deliver more than it stores (times the deflate ratio
      // when chunked); libhdf5 would otherwise return fill values for data
      // that is not in the file.
      const hsize_t stored = H5Dget_storage_size(obj);
      const hsize_t need = a.numel * static_cast<hsize_t>(a.type_size);
      bool too_big = need / static_cast<hsize_t>(a.type_size) != a.numel;
      if (!too_big && need > stored) {
        Hid dcpl(H5Dget_create_plist(obj));
        const bool chunked = dcpl.ok() && H5Pget_layout(dcpl.get()) == H5D_CHUNKED;
        too_big = !chunked || need > stored * kMaxInflateRatio + 4096;
      }
      if (too_big)
        fail(step, field, "stated dimensions " + a.describe() + " (" + std::to_string(a.numel) +
                              " values) are larger than the file: the dataset stores only " + std::to_string(stored) + " bytes");
    }
    return a;
  }

  void read_doubles(hid_t obj, const Array& a, std::vector<double>& out, std::size_t step, const char* field) {
    out.clear();
    if (a.empty || (a.numel == 0 && !a.is_group)) return;
    if (a.is_group || a.cls != "double" || a.complex || a.h5class != H5T_FLOAT)
      fail(step, field, "is a " + a.describe() + " array; expected a real double vector");
    if (!a.is_vector()) fail(step, field, "is a " + a.describe() + " matrix; expected a 1xn double vector");
    if (a.numel > im_.limits.max_samples_per_step)
      fail(step, field, "states " + a.describe() + " (" + std::to_string(a.numel) + " samples), more than the limit of " +
                            std::to_string(im_.limits.max_samples_per_step));
    if (a.numel > out.capacity()) std::vector<double>().swap(out);  // free before growing: no two blocks at once
    out.resize(static_cast<std::size_t>(a.numel));
    if (H5Dread(obj, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, out.data()) < 0)
      fail(step, field, "cannot read the data (truncated or corrupt file; HDF5: " + h5_error() + ")");
  }

  void read_string(hid_t obj, const Array& a, std::string& out, std::size_t step, const char* field) {
    out.clear();
    if (a.empty || (a.numel == 0 && !a.is_group)) return;
    if (a.is_group || a.cls != "char" || a.h5class != H5T_INTEGER)
      fail(step, field, "is a " + a.describe() + " array; expected a char string");
    if (!a.is_vector()) fail(step, field, "is a " + a.describe() + " matrix; expected a 1xn char string");
    if (a.numel > im_.limits.max_string_chars)
      fail(step, field, "string of " + std::to_string(a.numel) + " characters, more than the limit of " +
                            std::to_string(im_.limits.max_string_chars));
    std::vector<std::uint16_t> u(static_cast<std::size_t>(a.numel));
    if (H5Dread(obj, H5T_NATIVE_UINT16, H5S_ALL, H5S_ALL, H5P_DEFAULT, u.data()) < 0)
      fail(step, field, "cannot read the string (truncated or corrupt file; HDF5: " + h5_error() + ")");
    for (std::uint16_t c : u) {
      if (c < 0x80) {
        out += static_cast<char>(c);
      } else if (c < 0x800) {
        out += static_cast<char>(0xC0 | (c >> 6));
        out += static_cast<char>(0x80 | (c & 0x3F));
      } else {
        out += static_cast<char>(0xE0 | (c >> 12));
        out += static_cast<char>(0x80 | ((c >> 6) & 0x3F));
        out += static_cast<char>(0x80 | (c & 0x3F));
      }
    }
  }

  void load_refs(std::size_t first) {
    block_start_ = first;
    block_len_ = static_cast<std::size_t>(std::min<hsize_t>(kRefBlock, count_ - first));
    for (int f = 0; f < kFieldCount; ++f) {
      refs_[f].resize(block_len_);
      Hid fs(H5Dget_space(field_dsets_[f].get()));
      hsize_t dims[2] = {0, 0};
      H5Sget_simple_extent_dims(fs.get(), dims, nullptr);
      const bool along_first = dims[0] >= dims[1];
      hsize_t start[2] = {along_first ? hsize_t(first) : 0, along_first ? 0 : hsize_t(first)};
      hsize_t cnt[2] = {along_first ? hsize_t(block_len_) : 1, along_first ? 1 : hsize_t(block_len_)};
      hsize_t mdim = block_len_;
      Hid ms(H5Screate_simple(1, &mdim, nullptr));
      if (H5Sselect_hyperslab(fs.get(), H5S_SELECT_SET, start, nullptr, cnt, nullptr) < 0 ||
          H5Dread(field_dsets_[f].get(), H5T_STD_REF_OBJ, ms.get(), fs.get(), H5P_DEFAULT, refs_[f].data()) < 0)
        fail(0, ("step." + std::string(kFieldNames[f])).c_str(),
             "cannot read the element references (truncated or corrupt file; HDF5: " + h5_error() + ")");
    }
  }

  void open() {
    H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);  // errors become InputError messages, not stderr noise
    Hid fapl(H5Pcreate(H5P_FILE_ACCESS));
    // Forget each referenced dataset's metadata when it is closed: otherwise
    // libhdf5's metadata cache grows with every step read (tens of MB). Keep
    // the cache itself small and the chunk cache off (one pass, no reuse).
    H5Pset_evict_on_close(fapl.get(), 1);
    H5AC_cache_config_t mdc;
    mdc.version = H5AC__CURR_CACHE_CONFIG_VERSION;
    if (H5Pget_mdc_config(fapl.get(), &mdc) >= 0) {
      mdc.set_initial_size = 1;
      mdc.initial_size = 128 * 1024;
      mdc.min_size = 64 * 1024;
      mdc.max_size = 256 * 1024;
      H5Pset_mdc_config(fapl.get(), &mdc);
    }
    H5Pset_cache(fapl.get(), 0, 0, 0, 0.75);
    file_ = Hid(H5Fopen(im_.info.path.c_str(), H5F_ACC_RDONLY, fapl.get()));
    if (!file_.ok())
      throw InputError(im_.at("MAT 7.3 header but not a readable HDF5 file (truncated or corrupt? HDF5: " + h5_error() + ")"));
    if (H5Lexists(file_.get(), "data", H5P_DEFAULT) <= 0) {
      H5Eclear2(H5E_DEFAULT);
      throw InputError(im_.at("no variable 'data' (the file holds: " + list_links(file_.get(), true) + ")"));
    }
    Hid data(H5Oopen(file_.get(), "data", H5P_DEFAULT));
    if (!data.ok()) throw InputError(im_.at("data: cannot open (HDF5: " + h5_error() + ")"));
    {
      const Array a = inspect(data.get(), 0, "");
      if (!a.is_group || a.cls != "struct") fail(0, "", "is a " + a.describe() + " array; expected a 1x1 struct");
    }
    if (H5Lexists(data.get(), "step", H5P_DEFAULT) <= 0) {
      H5Eclear2(H5E_DEFAULT);
      fail(0, "", "has no field 'step' (its fields: " + list_links(data.get(), false) + ")");
    }
    for (const char* f : {"procedure", "description"}) {
      if (H5Lexists(data.get(), f, H5P_DEFAULT) <= 0) {
        H5Eclear2(H5E_DEFAULT);
        continue;
      }
      Hid o(H5Oopen(data.get(), f, H5P_DEFAULT));
      if (!o.ok()) continue;
      const Array a = inspect(o.get(), 0, f);
      if (a.is_group) continue;  // a scalar struct array would need its own field check
      read_string(o.get(), a, f[0] == 'p' ? im_.info.procedure : im_.info.description, 0, f);
    }
    step_ = Hid(H5Oopen(data.get(), "step", H5P_DEFAULT));
    if (!step_.ok()) fail(0, "step", "cannot open (HDF5: " + h5_error() + ")");
    const Array s = inspect(step_.get(), 0, "step");
    if (!s.is_group) {
      if (s.empty || s.numel == 0) fail(0, "step", "is an empty " + s.describe() + " array: the file holds no steps");
      fail(0, "step", "is a " + s.describe() + " array; expected a 1xN struct array");
    }
    if (s.cls != "struct") fail(0, "step", "is a " + s.describe() + " array; expected a 1xN struct array");
    if (int_attr(step_.get(), "MATLAB_empty") != 0)
      fail(0, "step", "is an empty struct array: the file holds no steps");
    const std::string fields = list_links(step_.get(), false);
    for (int f = 0; f < kFieldCount; ++f) {
      if (H5Lexists(step_.get(), kFieldNames[f], H5P_DEFAULT) <= 0) {
        H5Eclear2(H5E_DEFAULT);
        fail(0, "step", "has no field '" + std::string(kFieldNames[f]) + "' (its fields: " + fields + ")");
      }
    }
    // A struct array stores each field as a dataset of object references
    // without a MATLAB_class; a scalar struct stores the values themselves.
    hsize_t count = 0;
    bool first = true;
    for (int f = 0; f < kFieldCount; ++f) {
      Hid d(H5Oopen(step_.get(), kFieldNames[f], H5P_DEFAULT));
      const char* fname = kFieldNames[f];
      const std::string sub = "step." + std::string(fname);
      if (!d.ok()) fail(0, sub.c_str(), "cannot open (HDF5: " + h5_error() + ")");
      bool is_refs = false;
      hsize_t n = 1;
      if (H5Iget_type(d.get()) == H5I_DATASET && string_attr(d.get(), "MATLAB_class").empty()) {
        Hid t(H5Dget_type(d.get()));
        if (H5Tget_class(t.get()) == H5T_REFERENCE) {
          is_refs = true;
          Hid sp(H5Dget_space(d.get()));
          const int rank = H5Sget_simple_extent_ndims(sp.get());
          hsize_t dims[2] = {0, 0};
          if (rank != 2) fail(0, sub.c_str(), "element references are not a 2-D dataset (corrupt file)");
          H5Sget_simple_extent_dims(sp.get(), dims, nullptr);
          if (dims[0] > 1 && dims[1] > 1)
            fail(0, "step", "is a " + std::to_string(dims[1]) + "x" + std::to_string(dims[0]) +
                                " struct array; expected a 1xN struct array");
          n = dims[0] * dims[1];
          const hsize_t stored = H5Dget_storage_size(d.get());
          if (n * sizeof(hobj_ref_t) > stored * kMaxInflateRatio + 4096)
            fail(0, sub.c_str(), "states " + std::to_string(n) + " elements, larger than the file (the dataset stores only " +
                                     std::to_string(stored) + " bytes)");
        }
      }
      if (first) {
        scalar_ = !is_refs;
        count = n;
        first = false;
      } else if (scalar_ == is_refs || n != count) {
        fail(0, "step", "fields disagree on the number of elements (corrupt file)");
      }
      if (is_refs) field_dsets_[f] = std::move(d);
    }
    if (count == 0) fail(0, "step", "is an empty struct array: the file holds no steps");
    count_ = static_cast<std::size_t>(count);
    im_.info.step_count = count_;
  }

  static herr_t link_name(hid_t, const char* name, const H5L_info_t*, void* out) {
    auto* v = static_cast<std::vector<std::string>*>(out);
    if (v->size() < 64) v->emplace_back(name);
    return 0;
  }
  std::string list_links(hid_t group, bool skip_refs) const {
    std::vector<std::string> names;
    hsize_t idx = 0;
    H5Literate(group, H5_INDEX_NAME, H5_ITER_INC, &idx, link_name, &names);
    H5Eclear2(H5E_DEFAULT);
    std::string s;
    for (const auto& n : names) {
      if (skip_refs && n == "#refs#") continue;
      s += (s.empty() ? "" : ", ") + n;
    }
    return s.empty() ? "none" : s;
  }

  Impl& im_;
  Hid file_, step_;
  Hid field_dsets_[kFieldCount];
  std::vector<hobj_ref_t> refs_[kFieldCount];
  std::size_t block_start_ = 0, block_len_ = 0;
  bool scalar_ = false;
  std::size_t count_ = 0, next_ = 1;
};

}  // namespace

std::unique_ptr<Backend> open_v73(StepReader::Impl& im) { return std::make_unique<V73Backend>(im); }

}  // namespace krbms::nasa::detail

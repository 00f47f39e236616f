// NASA RW .mat reader: header sniffing, the streaming MAT level 5 parser and
// the checks every step goes through. The MAT 7.3 backend is in
// nasa_mat_v73.cpp. Layout reference: MathWorks, "MATLAB MAT-File Format"
// (R2018a and earlier editions), chapter 1 "Level 5 MAT-File Format".
#include "krbms/io/nasa_mat.hpp"
#include "krbms/io/atomic_file.hpp"
#include "krbms/io/nasa_csv.hpp"
#include "krbms/sim/limits.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>
#include <zlib.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <limits>
#include <memory>

#include "krbms/sim/error.hpp"
#include "nasa_mat_internal.hpp"

#if !defined(__BYTE_ORDER__) || __BYTE_ORDER__ != __ORDER_LITTLE_ENDIAN__
#error "the MAT reader assumes a little-endian host (it copies little-endian doubles directly)"
#endif

namespace krbms::nasa {

namespace detail {

std::vector<double>& channel(Step& s, int f) {
  switch (f) {
    case kRelativeTime: return s.relative_time_s;
    case kTime: return s.time_s;
    case kVoltage: return s.voltage_v;
    case kCurrent: return s.current_a;
    default: return s.temperature_c;
  }
}

std::string element_name(std::size_t step, const char* field) {
  std::string s = step > 0 ? "data.step(" + std::to_string(step) + ")" : std::string("data");
  if (field && *field) s += std::string(".") + field;
  return s;
}

}  // namespace detail

namespace {

using detail::Backend;
using detail::element_name;
using Impl = StepReader::Impl;

// ---------------------------------------------------------------- MAT v5 codes
// Data types (MAT-File Format, Table 1-1) and array classes (Table 1-3).
enum : std::uint32_t {
  miINT8 = 1, miUINT8 = 2, miINT16 = 3, miUINT16 = 4, miINT32 = 5, miUINT32 = 6, miSINGLE = 7,
  miDOUBLE = 9, miINT64 = 12, miUINT64 = 13, miMATRIX = 14, miCOMPRESSED = 15, miUTF8 = 16,
  miUTF16 = 17, miUTF32 = 18
};
enum : int {
  mxEMPTY = 0, mxCELL = 1, mxSTRUCT = 2, mxOBJECT = 3, mxCHAR = 4, mxSPARSE = 5, mxDOUBLE = 6,
  mxSINGLE = 7, mxINT8 = 8, mxUINT8 = 9, mxINT16 = 10, mxUINT16 = 11, mxINT32 = 12, mxUINT32 = 13,
  mxINT64 = 14, mxUINT64 = 15, mxFUNCTION = 16, mxOPAQUE = 17
};
constexpr std::uint32_t kFlagComplex = 0x0800, kFlagLogical = 0x0200;
constexpr std::size_t kHeaderBytes = 128;
constexpr std::uint64_t kUnbounded = std::numeric_limits<std::uint64_t>::max();
using detail::kMaxInflateRatio;
constexpr std::size_t kIoChunk = 64 * 1024;
/// Fields of one struct: an RW file's have 4 (data) and 6 (step); MATLAB
/// itself has no stated limit, so any corrupt count is allowed up to here
/// (4096 names of at most 4096 bytes: 16 MB at most).
constexpr std::uint32_t kMaxStructFields = 4096;

std::size_t storage_bytes(std::uint32_t type) {
  switch (type) {
    case miINT8: case miUINT8: return 1;
    case miINT16: case miUINT16: return 2;
    case miINT32: case miUINT32: case miSINGLE: return 4;
    case miDOUBLE: case miINT64: case miUINT64: return 8;
    default: return 0;
  }
}

std::string class_name(int cls) {
  static const char* names[] = {"empty",  "cell",  "struct", "object", "char",   "sparse",
                                "double", "single", "int8",  "uint8",  "int16",  "uint16",
                                "int32",  "uint32", "int64", "uint64", "function", "opaque"};
  if (cls >= 0 && cls <= mxOPAQUE) return names[cls];
  return "unknown class " + std::to_string(cls);
}

std::uint32_t le32(const std::uint8_t* p) {
  return std::uint32_t(p[0]) | std::uint32_t(p[1]) << 8 | std::uint32_t(p[2]) << 16 | std::uint32_t(p[3]) << 24;
}

std::string hex2(std::uint8_t a, std::uint8_t b) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "0x%02x%02x", a, b);
  return buf;
}

// ---------------------------------------------------------------- byte sources
/// A forward-only byte stream. read_some returns 0 only at the end.
class Source {
 public:
  virtual ~Source() = default;
  virtual std::size_t read_some(void* dst, std::size_t n) = 0;
  /// Skips up to n bytes; returns how many were skipped (fewer only at the end).
  virtual std::uint64_t skip(std::uint64_t n) {
    std::uint8_t scratch[4096];
    std::uint64_t done = 0;
    while (done < n) {
      const std::size_t k = read_some(scratch, static_cast<std::size_t>(std::min<std::uint64_t>(sizeof scratch, n - done)));
      if (k == 0) break;
      done += k;
    }
    return done;
  }
  /// An upper bound on the bytes this stream can still deliver.
  virtual std::uint64_t plausible_remaining() const = 0;
  std::uint64_t pos() const { return pos_; }

 protected:
  std::uint64_t pos_ = 0;
};

class FileSource final : public Source {
 public:
  FileSource(int fd, std::uint64_t size) : fd_(fd), size_(size), buf_(kIoChunk) {}
  ~FileSource() override { ::close(fd_); }
  std::size_t read_some(void* dst, std::size_t n) override {
    if (n == 0) return 0;
    if (beg_ == end_) {
      if (n >= buf_.size()) {  // large read: straight into the caller's memory
        const std::size_t k = raw_read(dst, n);
        pos_ += k;
        return k;
      }
      beg_ = 0;
      end_ = raw_read(buf_.data(), buf_.size());
      if (end_ == 0) return 0;
    }
    const std::size_t k = std::min(n, end_ - beg_);
    std::memcpy(dst, buf_.data() + beg_, k);
    beg_ += k;
    pos_ += k;
    return k;
  }
  std::uint64_t skip(std::uint64_t n) override {
    const std::uint64_t in_buf = std::min<std::uint64_t>(n, end_ - beg_);
    beg_ += static_cast<std::size_t>(in_buf);
    pos_ += in_buf;
    std::uint64_t rest = n - in_buf;
    if (rest == 0) return n;
    rest = std::min(rest, size_ - std::min(size_, pos_));
    if (::lseek(fd_, static_cast<off_t>(pos_ + rest), SEEK_SET) < 0) return in_buf;
    pos_ += rest;
    return in_buf + rest;
  }
  std::uint64_t plausible_remaining() const override { return size_ > pos_ ? size_ - pos_ : 0; }

 private:
  std::size_t raw_read(void* dst, std::size_t n) {
    for (;;) {
      const ssize_t k = ::read(fd_, dst, n);
      if (k >= 0) return static_cast<std::size_t>(k);
      if (errno != EINTR) return 0;
    }
  }
  int fd_;
  std::uint64_t size_;
  std::vector<std::uint8_t> buf_;
  std::size_t beg_ = 0, end_ = 0;
};

class MemorySource final : public Source {
 public:
  MemorySource(const void* p, std::size_t n) : p_(static_cast<const std::uint8_t*>(p)), n_(n) {}
  std::size_t read_some(void* dst, std::size_t n) override {
    const std::size_t k = static_cast<std::size_t>(std::min<std::uint64_t>(n, n_ - pos_));
    if (k) std::memcpy(dst, p_ + pos_, k);
    pos_ += k;
    return k;
  }
  std::uint64_t skip(std::uint64_t n) override {
    const std::uint64_t k = std::min<std::uint64_t>(n, n_ - pos_);
    pos_ += k;
    return k;
  }
  std::uint64_t plausible_remaining() const override { return n_ - pos_; }

 private:
  const std::uint8_t* p_;
  std::size_t n_;
};

/// Inflates one miCOMPRESSED element (a zlib stream of `compressed` bytes of
/// the parent) on demand; pos() counts decompressed bytes.
class InflateSource final : public Source {
 public:
  InflateSource(Source& parent, std::uint64_t compressed, const Impl& im, std::string var)
      : parent_(parent), left_(compressed), im_(im), var_(std::move(var)), in_(kIoChunk) {
    // The 2-byte zlib header (RFC 1950) is checked here and the stream
    // inflated raw: the Adler-32 trailer is not verified (it comes after the
    // variable, where the reader stops; computing it costs ~15 % of the time).
    std::uint8_t h[2];
    std::size_t got = 0;
    while (got < 2 && left_ > 0) {
      const std::size_t k = parent_.read_some(h + got, 2 - got);
      if (k == 0) break;
      got += k;
      left_ -= k;
    }
    if (got < 2) throw InputError(im_.at("truncated file: the compressed variable " + var_ + " has no zlib header"));
    if ((h[0] & 0x0F) != Z_DEFLATED || (h[0] >> 4) > 7 || ((h[0] << 8) | h[1]) % 31 != 0 || (h[1] & 0x20))
      throw InputError(im_.at("corrupt compressed data in the variable " + var_ + ": not a zlib stream (header " +
                              hex2(h[0], h[1]) + ")"));
    // Last, so that no throw above leaves an initialised stream behind: the
    // destructor of a partly constructed object does not run (a leak found by make fuzz).
    if (inflateInit2(&z_, -MAX_WBITS) != Z_OK) throw InputError(im_.at("cannot initialise zlib"));
  }
  ~InflateSource() override { inflateEnd(&z_); }
  std::size_t read_some(void* dst, std::size_t n) override {
    if (done_ || n == 0) return 0;
    z_.next_out = static_cast<Bytef*>(dst);
    z_.avail_out = static_cast<uInt>(std::min<std::size_t>(n, std::numeric_limits<uInt>::max()));
    const uInt want = z_.avail_out;
    while (z_.avail_out == want) {
      if (z_.avail_in == 0) {
        if (left_ == 0) break;
        const std::size_t k = parent_.read_some(in_.data(), static_cast<std::size_t>(std::min<std::uint64_t>(in_.size(), left_)));
        if (k == 0) { left_ = 0; break; }
        left_ -= k;
        z_.next_in = in_.data();
        z_.avail_in = static_cast<uInt>(k);
      }
      const int rc = inflate(&z_, Z_NO_FLUSH);
      if (rc == Z_STREAM_END) { done_ = true; break; }
      if (rc == Z_OK || rc == Z_BUF_ERROR) continue;
      throw InputError(im_.at("corrupt compressed data in the variable " + var_ + " (zlib: " +
                              (z_.msg ? z_.msg : "error " + std::to_string(rc)) + ") after " +
                              std::to_string(pos_ + (want - z_.avail_out)) + " decompressed bytes"));
    }
    const std::size_t got = want - z_.avail_out;
    pos_ += got;
    if (pos_ > inflate_cap())
      throw InputError(im_.at("the compressed variable " + var_ + " inflates to more than " + std::to_string(inflate_cap()) +
                              " bytes, " + std::to_string(limits::kMaxMatInflateRatio) +
                              " times the file size (a zip bomb?; include/krbms/sim/limits.hpp)"));
    return got;
  }
  std::uint64_t plausible_remaining() const override {
    if (done_) return 0;
    const std::uint64_t by_zlib = (left_ + z_.avail_in) * kMaxInflateRatio + 2 * kIoChunk;
    const std::uint64_t cap = inflate_cap();
    return std::min(by_zlib, cap > pos_ ? cap - pos_ : 0);
  }
  /// Decompressed bytes one variable may reach: a multiple of the file size (issue 19).
  std::uint64_t inflate_cap() const {
    return im_.info.file_size_bytes * limits::kMaxMatInflateRatio + limits::kMatInflateSlackBytes;
  }

 private:
  Source& parent_;
  std::uint64_t left_;
  const Impl& im_;
  std::string var_;
  std::vector<Bytef> in_;
  z_stream z_{};
  bool done_ = false;
};

// ---------------------------------------------------------------- MAT v5 parser
struct Tag {
  std::uint32_t type = 0;
  std::uint32_t nbytes = 0;
  bool small = false;
  std::uint8_t small_data[4] = {0, 0, 0, 0};
};

struct Matrix {
  int cls = mxEMPTY;  ///< mxEMPTY for a zero-byte miMATRIX ([] in a struct field)
  bool complex = false, logical = false;
  std::vector<std::uint64_t> dims;
  std::uint64_t numel = 0;
  std::string name;
  std::uint64_t end = 0;  ///< stream position after the element (before padding)
  std::uint32_t nbytes = 0;

  std::string describe() const {
    std::string d;
    for (std::size_t k = 0; k < dims.size(); ++k) d += (k ? "x" : "") + std::to_string(dims[k]);
    std::string c = (complex ? "complex " : "") + std::string(logical ? "logical" : class_name(cls).c_str());
    return d.empty() ? c : d + " " + c;
  }
  bool is_vector() const {
    int big = 0;
    for (auto d : dims) big += d > 1;
    return big <= 1;
  }
};

/// Where an element sits, for messages: built only when something fails.
struct Ctx {
  std::size_t step;   ///< 1-based step, 0 outside data.step
  const char* field;  ///< field name ("" for the variable itself)
};

class V5Backend final : public Backend {
 public:
  V5Backend(Impl& im, std::unique_ptr<Source> file, std::uint64_t file_size)
      : im_(im), file_(std::move(file)), src_(file_.get()), file_size_(file_size), scratch_(kIoChunk) {
    open();
  }

  bool read_step(Step& out, std::string& type_raw) override {
    if (next_step_ > step_count_) {
      if (!tail_done_) finish_data();
      return false;
    }
    const std::size_t k = next_step_++;
    out.number = k;
    bool seen_type = false;
    for (std::size_t f = 0; f < step_fields_.size(); ++f) {
      const int id = step_fields_[f];
      const Ctx c{k, id >= 0 ? detail::kFieldNames[id] : step_field_names_[f].c_str()};
      Matrix m;
      read_matrix(m, step_end_, c);
      if (id < 0) {
        // a field the calibration does not use
      } else if (detail::is_channel(id)) {
        read_doubles(m, detail::channel(out, id), c);
      } else if (id == detail::kComment) {
        read_string(m, out.comment, c);
      } else if (id == detail::kDate) {
        read_string(m, out.date, c);
      } else {
        read_string(m, type_raw, c);
        seen_type = true;
      }
      finish_element(m, step_end_, c);
    }
    if (!seen_type) type_raw.clear();
    return true;
  }

 private:
  [[noreturn]] void fail(const Ctx& c, const std::string& what) const {
    if (c.step == 0 && c.field == nullptr) throw InputError(im_.at(what));  // outside `data`
    throw InputError(im_.at(element_name(c.step, c.field) + ": " + what));
  }
  [[noreturn]] void truncated(const Ctx& c, std::uint64_t need) const {
    std::string where = src_ == file_.get() ? "at byte " + std::to_string(src_->pos()) + " of " + std::to_string(file_size_)
                                            : "at decompressed byte " + std::to_string(src_->pos()) + " of variable 'data'";
    fail(c, "truncated file: " + std::to_string(need) + " more bytes needed " + where);
  }

  void read_exact(void* dst, std::size_t n, const Ctx& c) {
    auto* p = static_cast<std::uint8_t*>(dst);
    std::size_t done = 0;
    while (done < n) {
      const std::size_t k = src_->read_some(p + done, n - done);
      if (k == 0) truncated(c, n - done);
      done += k;
    }
  }
  void skip_exact(std::uint64_t n, const Ctx& c) {
    if (n == 0) return;
    const std::uint64_t k = src_->skip(n);
    if (k < n) truncated(c, n - k);
  }
  void skip_to(std::uint64_t end, const Ctx& c) {
    if (src_->pos() > end) fail(c, "element overruns its stated size (corrupt file)");
    skip_exact(end - src_->pos(), c);
  }
  /// Skips the padding to the next 8-byte boundary after a payload of n bytes,
  /// never past `end` (the enclosing element).
  void skip_padding(std::uint64_t n, std::uint64_t end, const Ctx& c) {
    const std::uint64_t pad = (8 - n % 8) % 8;
    const std::uint64_t room = end > src_->pos() ? end - src_->pos() : 0;
    skip_exact(std::min(pad, room), c);
  }

  /// Reads a tag; returns false at a clean end when allow_end.
  bool read_tag(Tag& t, std::uint64_t end, const Ctx& c, bool allow_end = false) {
    const std::uint64_t room = end - src_->pos();
    if (room == 0 && allow_end) return false;
    if (room < 4) fail(c, "element ends inside a data tag (corrupt file)");
    std::uint8_t b[8];
    std::size_t got = 0;
    while (got < 4) {
      const std::size_t k = src_->read_some(b + got, 4 - got);
      if (k == 0) {
        if (got == 0 && allow_end) return false;
        truncated(c, 8 - got);
      }
      got += k;
    }
    const std::uint32_t w0 = le32(b);
    if (w0 >> 16) {  // small data element: type and size in one word, data in the next
      t.small = true;
      t.type = w0 & 0xffff;
      t.nbytes = w0 >> 16;
      if (t.nbytes > 4) fail(c, "small data element states " + std::to_string(t.nbytes) + " bytes (at most 4; corrupt file)");
      if (room < 8) fail(c, "element ends inside a data tag (corrupt file)");
      read_exact(t.small_data, 4, c);
      return true;
    }
    if (room < 8) fail(c, "element ends inside a data tag (corrupt file)");
    read_exact(b + 4, 4, c);
    t.small = false;
    t.type = w0;
    t.nbytes = le32(b + 4);
    const std::uint64_t left = end - src_->pos();
    if (t.nbytes > left)
      fail(c, "data element states " + std::to_string(t.nbytes) + " bytes but only " + std::to_string(left) +
                  " remain in " + (end == file_size_ && src_ == file_.get() ? "the file (truncated file?)" : "its enclosing element (corrupt file)"));
    return true;
  }

  /// Copies the payload of a tag (small or not) into dst (exactly t.nbytes).
  void read_payload(const Tag& t, void* dst, std::uint64_t end, const Ctx& c) {
    if (t.small) {
      std::memcpy(dst, t.small_data, std::min<std::size_t>(t.nbytes, sizeof t.small_data));
      return;
    }
    read_exact(dst, t.nbytes, c);
    skip_padding(t.nbytes, end, c);
  }

  /// Reads an miMATRIX header (flags, dimensions, name); m.end marks its end.
  void read_matrix(Matrix& m, std::uint64_t end, const Ctx& c) {
    Tag t;
    read_tag(t, end, c);
    read_matrix_after_tag(t, m, c);
  }
  void read_matrix_after_tag(const Tag& t, Matrix& m, const Ctx& c) {
    if (t.type != miMATRIX || t.small)
      fail(c, "expected a MATLAB array (miMATRIX, type 14), found data type " + std::to_string(t.type) + " (corrupt file)");
    m = Matrix{};
    m.nbytes = t.nbytes;
    m.end = src_->pos() + t.nbytes;
    if (t.nbytes == 0) return;  // [] in a struct field
    Tag f;
    read_tag(f, m.end, c);
    if (f.type != miUINT32 || f.nbytes != 8) fail(c, "array flags missing (corrupt file)");
    std::uint8_t flags[8];
    read_payload(f, flags, m.end, c);
    const std::uint32_t w = le32(flags);
    m.cls = static_cast<int>(w & 0xff);
    m.complex = (w & kFlagComplex) != 0;
    m.logical = (w & kFlagLogical) != 0;
    if (m.cls == mxEMPTY || m.cls > mxOPAQUE) fail(c, "unknown array class " + std::to_string(m.cls) + " (corrupt file)");
    Tag d;
    read_tag(d, m.end, c);
    if (d.type != miINT32 || d.nbytes % 4 != 0 || d.nbytes < 8 || d.nbytes > 4 * 32)
      fail(c, "array dimensions missing or malformed (corrupt file)");
    std::uint8_t db[4 * 32];
    read_payload(d, db, m.end, c);
    m.numel = 1;
    for (std::uint32_t k = 0; k < d.nbytes / 4; ++k) {
      const auto v = static_cast<std::int32_t>(le32(db + 4 * k));
      if (v < 0) fail(c, "negative dimension " + std::to_string(v) + " (corrupt file)");
      m.dims.push_back(static_cast<std::uint64_t>(v));
      if (v != 0 && m.numel > (std::uint64_t(1) << 62) / static_cast<std::uint64_t>(v))
        fail(c, "dimensions " + m.describe() + " overflow (corrupt file)");
      m.numel *= static_cast<std::uint64_t>(v);
    }
    Tag n;
    read_tag(n, m.end, c);
    if (n.type != miINT8 && n.type != miUTF8) fail(c, "array name missing (corrupt file)");
    if (n.nbytes > 4096) fail(c, "array name of " + std::to_string(n.nbytes) + " bytes (corrupt file)");
    m.name.resize(n.nbytes);
    read_payload(n, m.name.data(), m.end, c);
  }

  /// Skips what remains of an element and its padding inside `end`.
  void finish_element(const Matrix& m, std::uint64_t end, const Ctx& c) {
    skip_to(m.end, c);
    skip_padding(m.nbytes, end, c);
  }

  void read_doubles(const Matrix& m, std::vector<double>& out, const Ctx& c) {
    out.clear();
    if (m.cls == mxEMPTY) return;
    if (m.cls != mxDOUBLE || m.complex || m.logical)
      fail(c, "is a " + m.describe() + " array; expected a real double vector");
    if (!m.is_vector()) fail(c, "is a " + m.describe() + " matrix; expected a 1xn double vector");
    if (m.numel == 0) return;
    // Every stored value takes at least one byte: a file cannot hold more
    // samples than it has bytes left, whatever its header states.
    if (m.numel > src_->plausible_remaining())
      fail(c, "stated dimensions " + m.describe() + " (" + std::to_string(m.numel) + " samples) are larger than the file: only " +
                  std::to_string(src_->plausible_remaining()) + " bytes (" + (src_ == file_.get() ? "" : "decompressed, at most ") +
                  "remain");
    if (m.numel > im_.limits.max_samples_per_step)
      fail(c, "states " + m.describe() + " (" + std::to_string(m.numel) + " samples), more than the limit of " +
                  std::to_string(im_.limits.max_samples_per_step));
    Tag t;
    read_tag(t, m.end, c);
    const std::size_t es = storage_bytes(t.type);
    if (es == 0) fail(c, "real part stored as data type " + std::to_string(t.type) + ", not a numeric type (corrupt file)");
    if (t.nbytes != m.numel * es)
      fail(c, "dimensions " + m.describe() + " need " + std::to_string(m.numel * es) + " bytes of data type " +
                  std::to_string(t.type) + " but the data element holds " + std::to_string(t.nbytes));
    if (m.numel > out.capacity()) std::vector<double>().swap(out);  // free before growing: no two blocks at once
    out.resize(static_cast<std::size_t>(m.numel));
    if (t.small) {
      convert(t.type, t.small_data, out.data(), out.size());
      return;
    }
    if (t.type == miDOUBLE) {
      read_exact(out.data(), out.size() * sizeof(double), c);
    } else {
      const std::size_t per = scratch_.size() / es;
      for (std::size_t done = 0; done < out.size();) {
        const std::size_t k = std::min(per, out.size() - done);
        read_exact(scratch_.data(), k * es, c);
        convert(t.type, scratch_.data(), out.data() + done, k);
        done += k;
      }
    }
    skip_padding(t.nbytes, m.end, c);
  }

  static void convert(std::uint32_t type, const std::uint8_t* p, double* out, std::size_t n) {
    auto conv = [&](auto tag) {
      using T = decltype(tag);
      for (std::size_t k = 0; k < n; ++k) {
        T v;
        std::memcpy(&v, p + k * sizeof(T), sizeof(T));
        out[k] = static_cast<double>(v);
      }
    };
    switch (type) {
      case miINT8: conv(std::int8_t{}); break;
      case miUINT8: conv(std::uint8_t{}); break;
      case miINT16: conv(std::int16_t{}); break;
      case miUINT16: conv(std::uint16_t{}); break;
      case miINT32: conv(std::int32_t{}); break;
      case miUINT32: conv(std::uint32_t{}); break;
      case miSINGLE: conv(float{}); break;
      case miINT64: conv(std::int64_t{}); break;
      case miUINT64: conv(std::uint64_t{}); break;
      default: conv(double{}); break;
    }
  }

  static void append_utf8(std::string& s, std::uint32_t cp) {
    if (cp < 0x80) {
      s += static_cast<char>(cp);
    } else if (cp < 0x800) {
      s += static_cast<char>(0xC0 | (cp >> 6));
      s += static_cast<char>(0x80 | (cp & 0x3F));
    } else if (cp < 0x10000) {
      s += static_cast<char>(0xE0 | (cp >> 12));
      s += static_cast<char>(0x80 | ((cp >> 6) & 0x3F));
      s += static_cast<char>(0x80 | (cp & 0x3F));
    } else {
      cp = std::min<std::uint32_t>(cp, 0x10FFFF);
      s += static_cast<char>(0xF0 | (cp >> 18));
      s += static_cast<char>(0x80 | ((cp >> 12) & 0x3F));
      s += static_cast<char>(0x80 | ((cp >> 6) & 0x3F));
      s += static_cast<char>(0x80 | (cp & 0x3F));
    }
  }

  void read_string(const Matrix& m, std::string& out, const Ctx& c) {
    out.clear();
    if (m.cls == mxEMPTY || (m.numel == 0 && m.cls != mxSTRUCT && m.cls != mxCELL)) return;
    if (m.cls != mxCHAR) fail(c, "is a " + m.describe() + " array; expected a char string");
    if (!m.is_vector()) fail(c, "is a " + m.describe() + " matrix; expected a 1xn char string");
    if (m.numel > im_.limits.max_string_chars)
      fail(c, "string of " + std::to_string(m.numel) + " characters, more than the limit of " +
                  std::to_string(im_.limits.max_string_chars));
    Tag t;
    read_tag(t, m.end, c);
    std::size_t unit;
    switch (t.type) {
      case miUTF8: case miUINT8: case miINT8: unit = 1; break;
      case miUTF16: case miUINT16: case miINT16: unit = 2; break;
      case miUTF32: case miUINT32: case miINT32: unit = 4; break;
      default: fail(c, "char data stored as data type " + std::to_string(t.type) + " (corrupt file)");
    }
    if (t.nbytes % unit != 0 || t.nbytes > 4 * m.numel)
      fail(c, std::to_string(m.numel) + " characters stated but " + std::to_string(t.nbytes) + " bytes of data (corrupt file)");
    std::uint8_t* raw = t.small ? t.small_data : nullptr;
    std::vector<std::uint8_t> big;
    if (!t.small) {
      big.resize(t.nbytes);
      read_exact(big.data(), big.size(), c);
      skip_padding(t.nbytes, m.end, c);
      raw = big.data();
    }
    for (std::size_t k = 0; k + unit <= t.nbytes; k += unit) {
      if (unit == 1) out += static_cast<char>(raw[k]);  // UTF-8 passes through
      else if (unit == 2) append_utf8(out, std::uint32_t(raw[k]) | std::uint32_t(raw[k + 1]) << 8);
      else append_utf8(out, le32(raw + k));
    }
  }

  /// Field names of a struct, after its header.
  void read_field_names(const Matrix& m, std::vector<std::string>& names, const Ctx& c) {
    Tag len;
    read_tag(len, m.end, c);
    if (len.type != miINT32 || len.nbytes != 4) fail(c, "struct field-name length missing (corrupt file)");
    std::uint8_t lb[4];
    read_payload(len, lb, m.end, c);
    const std::uint32_t l = le32(lb);
    if (l == 0 || l > 4096) fail(c, "struct field-name length " + std::to_string(l) + " (corrupt file)");
    Tag nt;
    read_tag(nt, m.end, c);
    if ((nt.type != miINT8 && nt.type != miUTF8) || nt.nbytes % l != 0)
      fail(c, "struct field names malformed (corrupt file)");
    const std::uint32_t nf = nt.nbytes / l;
    // Before allocating them (fuzz.mat: a compressed variable stating 4 GiB
    // of field names, bounded only by its own stated size, was allocated).
    if (nf > kMaxStructFields)
      fail(c, "struct of " + std::to_string(nf) + " fields, more than " + std::to_string(kMaxStructFields) + " (corrupt file)");
    if (nt.nbytes > src_->plausible_remaining())
      fail(c, "struct field names of " + std::to_string(nt.nbytes) + " bytes, more than the " +
                  std::to_string(src_->plausible_remaining()) + " bytes the file can still hold (corrupt file)");
    std::vector<char> raw(nt.nbytes);
    read_payload(nt, raw.data(), m.end, c);
    names.clear();
    for (std::uint32_t k = 0; k < nf; ++k) {
      const char* p = raw.data() + static_cast<std::size_t>(k) * l;
      names.emplace_back(p, static_cast<std::size_t>(std::find(p, p + l, '\0') - p));
    }
  }

  static std::string join(const std::vector<std::string>& v) {
    std::string s;
    for (const auto& x : v) s += (s.empty() ? "" : ", ") + x;
    return s.empty() ? "none" : s;
  }

  void open() {
    const Ctx top{0, nullptr};
    std::vector<std::string> seen;
    for (;;) {
      Tag t;
      if (!read_tag(t, file_size_, top, true))
        throw InputError(im_.at("no variable 'data' (the file holds: " + join(seen) + ")"));
      if (t.type == miCOMPRESSED && !t.small) {
        const std::uint64_t start = file_->pos();
        z_ = std::make_unique<InflateSource>(*file_, t.nbytes, im_, "at byte " + std::to_string(start - 8));
        src_ = z_.get();
        Tag inner;
        read_tag(inner, kUnbounded, top);
        Matrix m;
        read_matrix_after_tag(inner, m, top);
        if (m.name == "data") {
          im_.info.compressed = true;
          return open_data(m);
        }
        seen.push_back(m.name);
        src_ = file_.get();
        z_.reset();
        const std::uint64_t used = file_->pos() - start;
        skip_exact(t.nbytes - used, top);
      } else if (t.type == miMATRIX && !t.small) {
        Matrix m;
        read_matrix_after_tag(t, m, top);
        if (m.name == "data") return open_data(m);
        seen.push_back(m.name);
        finish_element(m, file_size_, top);
      } else {
        // Another data type at the top level is skipped, as libmatio does
        // (lseek: fast whatever its size). Type 0 (or one past miUTF32) is
        // no MAT data type: zero bytes, as a sparse or zero-filled file
        // reads, are refused here at once instead of being skipped 8 bytes
        // at a time (an 8 GB sparse file took 30 s; issue 25 item 7).
        if (t.type == 0 || t.type > miUTF32)
          fail(top, "at byte " + std::to_string(src_->pos() - 8) + ": data element of unknown type " + std::to_string(t.type) +
                        " where a variable was expected (zero bytes: a zero-filled or sparse file?; corrupt file)");
        if (!t.small) {
          skip_exact(t.nbytes, top);
          skip_padding(t.nbytes, file_size_, top);
        }
      }
    }
  }

  void open_data(const Matrix& m) {
    const Ctx c{0, ""};
    data_end_ = m.end;
    if (m.cls != mxSTRUCT) fail(c, "is a " + m.describe() + " array; expected a 1x1 struct");
    if (m.numel != 1) fail(c, "is a " + m.describe() + " array; expected a 1x1 struct");
    read_field_names(m, data_fields_, c);
    const auto it = std::find(data_fields_.begin(), data_fields_.end(), "step");
    if (it == data_fields_.end()) fail(c, "has no field 'step' (its fields: " + join(data_fields_) + ")");
    step_index_ = static_cast<std::size_t>(it - data_fields_.begin());
    for (next_data_field_ = 0; next_data_field_ < step_index_; ++next_data_field_) read_data_field(next_data_field_);
    // data.step
    const Ctx sc{0, "step"};
    Matrix s;
    read_matrix(s, data_end_, sc);
    step_matrix_ = s;
    if (s.cls == mxEMPTY) fail(sc, "is empty ([]); expected a 1xN struct array of steps");
    if (s.cls != mxSTRUCT) fail(sc, "is a " + s.describe() + " array; expected a 1xN struct array");
    if (!s.is_vector()) fail(sc, "is a " + s.describe() + " array; expected a 1xN struct array");
    read_field_names(s, step_field_names_, sc);
    if (s.numel == 0) fail(sc, "is an empty " + s.describe() + " array: the file holds no steps");
    step_fields_.assign(step_field_names_.size(), -1);
    for (int f = 0; f < detail::kFieldCount; ++f) {
      const auto jt = std::find(step_field_names_.begin(), step_field_names_.end(), detail::kFieldNames[f]);
      if (jt == step_field_names_.end())
        fail(sc, "has no field '" + std::string(detail::kFieldNames[f]) + "' (its fields: " + join(step_field_names_) + ")");
      step_fields_[static_cast<std::size_t>(jt - step_field_names_.begin())] = f;
    }
    // Each element needs at least one 8-byte tag per field.
    if (s.numel > src_->plausible_remaining() / (8 * step_fields_.size()))
      fail(sc, "states " + s.describe() + " but the file cannot hold that many elements");
    step_end_ = s.end;
    step_count_ = static_cast<std::size_t>(s.numel);
    im_.info.step_count = step_count_;
  }

  void read_data_field(std::size_t f) {
    const std::string& name = data_fields_[f];
    const Ctx c{0, name.c_str()};
    Matrix m;
    read_matrix(m, data_end_, c);
    if (name == "procedure") read_string(m, im_.info.procedure, c);
    else if (name == "description") read_string(m, im_.info.description, c);
    finish_element(m, data_end_, c);
  }

  /// After the last step: the rest of data.step and the fields after it.
  void finish_data() {
    tail_done_ = true;
    const Ctx sc{0, "step"};
    finish_element(step_matrix_, data_end_, sc);
    for (std::size_t f = step_index_ + 1; f < data_fields_.size(); ++f) read_data_field(f);
  }

  Impl& im_;
  std::unique_ptr<Source> file_;
  std::unique_ptr<InflateSource> z_;
  Source* src_;
  std::uint64_t file_size_;
  std::vector<std::uint8_t> scratch_;
  std::vector<std::string> data_fields_, step_field_names_;
  std::vector<int> step_fields_;
  std::size_t step_index_ = 0, next_data_field_ = 0;
  Matrix step_matrix_;
  std::uint64_t data_end_ = 0, step_end_ = 0;
  std::size_t step_count_ = 0, next_step_ = 1;
  bool tail_done_ = false;
};

// ---------------------------------------------------------------- header
enum class Sniff { kV5, kV73 };

Sniff sniff_header(const Impl& im, const std::uint8_t* h, std::size_t n) {
  static const char kHdf5Signature[8] = {'\x89', 'H', 'D', 'F', '\r', '\n', '\x1a', '\n'};
  if (n >= 8 && std::memcmp(h, kHdf5Signature, 8) == 0)
    throw InputError(im.at("not a MAT file: a plain HDF5 file without the 512-byte MAT 7.3 header"));
  if (n < kHeaderBytes)
    throw InputError(im.at("not a MAT file: " + std::to_string(n) + " bytes, shorter than the 128-byte MAT header"));
  const bool le = h[126] == 'I' && h[127] == 'M';
  const bool be = h[126] == 'M' && h[127] == 'I';
  if (!le && !be) {
    if (std::memcmp(h, "MATLAB", 6) == 0)
      throw InputError(im.at("not a readable MAT file: bad byte-order mark " + hex2(h[126], h[127]) + " in the MAT header"));
    throw InputError(im.at("not a MAT file: no MAT-file header (no 'IM'/'MI' byte-order mark at byte 126; a MAT v4 or other file?)"));
  }
  if (be) throw InputError(im.at("big-endian MAT files are not supported (byte-order mark 'MI')"));
  const unsigned version = unsigned(h[124]) | unsigned(h[125]) << 8;
  if (version == 0x0100) return Sniff::kV5;
  if (version == 0x0200) return Sniff::kV73;
  throw InputError(im.at("unsupported MAT-file version " + hex2(h[125], h[124]) + " (expected 0x0100 for level 5 or 0x0200 for 7.3)"));
}

/// A MAT level 5 or 7.3 header, or a plain HDF5 file: read as MAT whatever
/// the file's name (a .csv file that is one gets the MAT reader's messages).
bool looks_like_mat(const std::uint8_t* h, std::size_t n) {
  static const char kHdf5Signature[8] = {'\x89', 'H', 'D', 'F', '\r', '\n', '\x1a', '\n'};
  if (n >= 8 && std::memcmp(h, kHdf5Signature, 8) == 0) return true;
  if (n >= 6 && std::memcmp(h, "MATLAB", 6) == 0) return true;
  return n >= kHeaderBytes && ((h[126] == 'I' && h[127] == 'M') || (h[126] == 'M' && h[127] == 'I'));
}

std::string header_text(const std::uint8_t* h) {
  std::string s(reinterpret_cast<const char*>(h), 116);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\0')) s.pop_back();
  for (char& ch : s)
    if (static_cast<unsigned char>(ch) < 0x20) ch = ' ';
  return s;
}

// ---------------------------------------------------------------- step checks
void validate_step(Impl& im, Step& s) {
  using namespace detail;
  const std::string name = element_name(s.number, nullptr) + (s.comment.empty() ? "" : " ('" + s.comment + "')");
  auto fail = [&](const std::string& what) { throw InputError(im.at(name + ": " + what)); };
  s.temperature_missing = false;
  std::size_t len[kFieldCount] = {};
  bool any = false;
  for (int f = kRelativeTime; f <= kTemperature; ++f) {
    len[f] = channel(s, f).size();
    any = any || len[f] > 0;
  }
  const std::string& t = im.type_raw;
  if (!any) {
    s.type = t.size() == 1 ? t[0] : '?';
    if (++im.empty_steps == 1) im.warn(im.at(name + ": empty step (no samples); empty steps are skipped"));
    return;
  }
  for (int f = kTime; f <= kTemperature; ++f) {
    if (len[f] != len[kRelativeTime]) {
      std::string lens;
      for (int g = kRelativeTime; g <= kTemperature; ++g)
        lens += std::string(g == kRelativeTime ? "" : ", ") + kFieldNames[g] + " " + std::to_string(len[g]);
      fail("channels have different lengths (" + lens + ")");
    }
  }
  if (t.size() != 1) fail("type is '" + t + "'; expected one character C, D or R");
  s.type = t[0];
  const std::size_t n = len[kVoltage];
  for (int f : {kRelativeTime, kTime, kVoltage, kCurrent}) {
    const auto& v = channel(s, f);
    for (std::size_t k = 0; k < n; ++k)
      if (!std::isfinite(v[k]))
        fail(std::string(kFieldNames[f]) + " sample " + std::to_string(k + 1) + " of " + std::to_string(n) + " is " +
             (std::isnan(v[k]) ? "NaN" : (v[k] > 0 ? "+Inf" : "-Inf")));
  }
  {
    std::size_t nan = 0, first_bad = n;
    for (std::size_t k = 0; k < n; ++k) {
      const double x = s.temperature_c[k];
      if (std::isnan(x)) ++nan;
      if (!std::isfinite(x) && first_bad == n) first_bad = k;
    }
    if (nan == n) {
      s.temperature_missing = true;
      if (++im.temperature_nan_steps == 1)
        im.warn(im.at(name + ": temperature is NaN throughout; steps without temperature are accepted (counted)"));
    } else if (first_bad < n) {
      const double x = s.temperature_c[first_bad];
      fail("temperature sample " + std::to_string(first_bad + 1) + " of " + std::to_string(n) + " is " +
           (std::isnan(x) ? "NaN" : (x > 0 ? "+Inf" : "-Inf")) + " (only a channel that is NaN throughout is accepted)");
    }
  }
  for (int f : {kRelativeTime, kTime}) {
    const auto& v = channel(s, f);
    for (std::size_t k = 1; k < n; ++k)
      if (v[k] < v[k - 1]) {
        char buf[160];
        std::snprintf(buf, sizeof buf, " is not monotonic: sample %zu = %.9g after sample %zu = %.9g", k + 1, v[k], k, v[k - 1]);
        fail(kFieldNames[f] + std::string(buf));
      }
  }
  im.largest_step_bytes = std::max(im.largest_step_bytes, n * 5 * sizeof(double));
}

}  // namespace

// ---------------------------------------------------------------- StepReader
StepReader::StepReader(const std::string& path, ReaderLimits limits) : impl_(std::make_unique<Impl>()) {
  Impl& im = *impl_;
  im.limits = limits;
  im.info.path = path;
  // O_NONBLOCK: a FIFO is refused below instead of blocking the open (issue 19).
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NONBLOCK);
  if (fd < 0) throw InputError(im.at(std::string("cannot open (") + std::strerror(errno) + ")"));
  struct stat st {};
  if (::fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
    ::close(fd);
    throw InputError(im.at("not a regular file"));
  }
  ::fcntl(fd, F_SETFL, ::fcntl(fd, F_GETFL) & ~O_NONBLOCK);
  note_input_fd(fd);
  im.info.file_size_bytes = static_cast<std::uint64_t>(st.st_size);
  auto file = std::make_unique<FileSource>(fd, im.info.file_size_bytes);
  std::uint8_t h[kHeaderBytes];
  std::size_t got = 0;
  while (got < kHeaderBytes) {
    const std::size_t k = file->read_some(h + got, kHeaderBytes - got);
    if (k == 0) break;
    got += k;
  }
  if (is_csv_path(path) && !looks_like_mat(h, got)) {  // a CSV time series (io/nasa_csv.hpp)
    std::shared_ptr<FileSource> src(std::move(file));
    im.backend = detail::open_csv(im, std::string(reinterpret_cast<const char*>(h), got),
                                  [src](char* dst, std::size_t n) { return src->read_some(dst, n); });
    return;
  }
  const Sniff v = sniff_header(im, h, got);
  im.info.header_text = header_text(h);
  if (v == Sniff::kV73) {
    im.info.version = MatVersion::kV73;
    file.reset();
    im.backend = detail::open_v73(im);
  } else {
    im.info.version = MatVersion::kV5;
    im.backend = std::make_unique<V5Backend>(im, std::move(file), im.info.file_size_bytes);
  }
}

StepReader::StepReader(const void* data, std::size_t size, const std::string& name, ReaderLimits limits)
    : impl_(std::make_unique<Impl>()) {
  Impl& im = *impl_;
  im.limits = limits;
  im.info.path = name;
  im.info.file_size_bytes = size;
  const auto* h = static_cast<const std::uint8_t*>(data);
  if (is_csv_path(name) && !looks_like_mat(h, size)) {
    auto src = std::make_shared<MemorySource>(data, size);
    im.backend = detail::open_csv(im, std::string(), [src](char* dst, std::size_t n) { return src->read_some(dst, n); });
    return;
  }
  if (sniff_header(im, h, size) == Sniff::kV73)
    throw InputError(im.at("MAT 7.3 files can only be read from disk (libhdf5)"));
  im.info.header_text = header_text(h);
  auto src = std::make_unique<MemorySource>(data, size);
  src->skip(kHeaderBytes);
  im.backend = std::make_unique<V5Backend>(im, std::move(src), size);
}

StepReader::~StepReader() = default;

const MatFileInfo& StepReader::info() const { return impl_->info; }

bool StepReader::next(Step& out) {
  Impl& im = *impl_;
  if (im.finished) return false;
  if (!im.backend->read_step(out, im.type_raw)) {
    im.finished = true;
    if (im.temperature_nan_steps > 1)
      im.warn(im.at("temperature is NaN throughout in " + std::to_string(im.temperature_nan_steps) + " of " +
                    std::to_string(im.steps_read) + " steps"));
    if (im.empty_steps > 1)
      im.warn(im.at(std::to_string(im.empty_steps) + " of " + std::to_string(im.steps_read) + " steps are empty (skipped)"));
    return false;
  }
  ++im.steps_read;
  validate_step(im, out);
  return true;
}

const std::vector<std::string>& StepReader::warnings() const { return impl_->warnings; }
std::size_t StepReader::warning_count() const { return impl_->warning_count; }
std::size_t StepReader::empty_steps() const { return impl_->empty_steps; }
std::size_t StepReader::largest_step_bytes() const { return impl_->largest_step_bytes; }

}  // namespace krbms::nasa

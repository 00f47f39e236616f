// MatTableStream (io/mat_stream.hpp): MAT v5 written by hand, in libmatio's
// layout for a struct of N x 1 double fields (MathWorks, "MAT-File Format",
// 2019, ch. 1: the 128-byte header; kMiMatrix elements with array flags,
// dimensions and name subelements; struct field names as one kMiInt8 block of
// equal-length, NUL-padded names). The choices that are libmatio's rather
// than the format's, kept so the bytes are the same (tests/export_test.cpp
// compares them with write_mat_table's):
//   * the header: the text, a NUL, spaces to byte 116; the subsystem offset
//     8 spaces; version 0x0100; 'IM';
//   * a name of at most 4 characters in the small data element format, a
//     longer one in a full element padded to 8 bytes, a field's (no name)
//     as an empty kMiInt8 element;
//   * the field-name length: the longest name + 1, raised until names x
//     length is a multiple of 8;
//   * a field of 0 rows: dimensions 0 x 1 and an empty kMiDouble element.
#include "krbms/io/mat_stream.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <memory>

#include "krbms/io/atomic_file.hpp"
#include "krbms/sim/error.hpp"

#if __BYTE_ORDER__ != __ORDER_LITTLE_ENDIAN__
#error "MatTableStream writes the host's doubles as they are: a little-endian ('IM') file needs a little-endian host"
#endif

namespace krbms {

namespace {

constexpr const char* kHeaderText = "MATLAB 5.0 MAT-file, written by krbms";  // as io/mat_table.cpp
constexpr std::uint32_t kMiInt8 = 1, kMiInt32 = 5, kMiUint32 = 6, kMiDouble = 9, kMiMatrix = 14, kMiUtf8 = 16;
constexpr std::uint32_t kMxCell = 1, kMxStruct = 2, kMxChar = 4, kMxDouble = 6;
constexpr std::uint64_t kMaxElementBytes = 0xFFFFFFFFull;  // a tag states its size in 32 bits

void check_mat_name(const std::string& n, const std::string& what) {  // MATLAB identifiers, as write_mat_table
  bool ok = !n.empty() && n.size() <= 63 && std::isalpha(static_cast<unsigned char>(n[0]));
  for (const char c : n) ok = ok && (std::isalnum(static_cast<unsigned char>(c)) || c == '_');
  if (!ok) throw UsageError("MAT file: " + what + " '" + n + "' is not a MATLAB name (a letter, then letters, digits or _; at most 63)");
}

std::uint64_t pad8(std::uint64_t n) { return (n + 7) / 8 * 8; }

void put32(std::string& out, std::uint32_t v) {
  const char b[4] = {static_cast<char>(v & 0xff), static_cast<char>((v >> 8) & 0xff), static_cast<char>((v >> 16) & 0xff),
                     static_cast<char>((v >> 24) & 0xff)};
  out.append(b, 4);
}
void put_tag(std::string& out, std::uint32_t type, std::uint32_t nbytes) {
  put32(out, type);
  put32(out, nbytes);
}

/// The array-name subelement: small format up to 4 characters.
std::uint64_t name_bytes(const std::string& name) { return name.size() <= 4 ? 8 : 8 + pad8(name.size()); }
void put_name(std::string& out, const std::string& name) {
  if (name.size() <= 4) {
    put32(out, static_cast<std::uint32_t>(name.size()) << 16 | kMiInt8);
    out += name;
    out.append(4 - name.size(), '\0');
    return;
  }
  put_tag(out, kMiInt8, static_cast<std::uint32_t>(name.size()));
  out += name;
  out.append(pad8(name.size()) - name.size(), '\0');
}

std::uint32_t field_name_length(const std::vector<std::string>& cols) {
  std::size_t longest = 0;
  for (const auto& c : cols) longest = std::max(longest, c.size());
  std::uint32_t l = static_cast<std::uint32_t>(longest + 1);
  while (cols.size() * l % 8 != 0) ++l;
  return l;
}

/// An N x 1 double field without a name: array flags, dimensions, name, data tag.
constexpr std::uint64_t kFieldHeaderBytes = 16 + 16 + 8 + 8;

std::string field_header(std::uint64_t rows) {
  std::string h;
  put_tag(h, kMiMatrix, static_cast<std::uint32_t>(kFieldHeaderBytes + 8 * rows));
  put_tag(h, kMiUint32, 8);
  put32(h, kMxDouble);
  put32(h, 0);
  put_tag(h, kMiInt32, 8);
  put32(h, static_cast<std::uint32_t>(rows));
  put32(h, 1);
  put_tag(h, kMiInt8, 0);
  put_tag(h, kMiDouble, static_cast<std::uint32_t>(8 * rows));
  return h;
}

std::string os_error() { return std::strerror(errno); }

/// A file without a name in `dir` (O_TMPFILE), else one with a random name, unlinked at once.
int open_scratch(const std::string& dir) {
#ifdef O_TMPFILE
  const int fd = ::open(dir.c_str(), O_TMPFILE | O_RDWR | O_CLOEXEC, 0600);
  if (fd >= 0) return fd;
#endif
  std::string tmpl = dir + "/.krbms-scratch.XXXXXX";
  std::vector<char> buf(tmpl.begin(), tmpl.end());
  buf.push_back('\0');
  const int f = ::mkostemp(buf.data(), O_CLOEXEC);
  if (f >= 0) ::unlink(buf.data());
  return f;
}

}  // namespace

std::uint64_t mat_table_file_bytes(const std::string& var, const std::vector<std::string>& columns, std::uint64_t rows) {
  const std::uint64_t nf = columns.size();
  const std::uint64_t s = 16 + 16 + name_bytes(var) + 8 + 8 + nf * field_name_length(columns) +
                          nf * (8 + kFieldHeaderBytes + 8 * rows);
  return 128 + 8 + s;
}

MatTableStream::MatTableStream(const std::string& path, const std::string& var, std::vector<std::string> columns)
    : path_(path), var_(var), cols_(std::move(columns)) {
  check_mat_name(var_, "variable name");
  if (cols_.empty()) throw UsageError("MAT file " + path + ": a table needs at least one column");
  for (const auto& c : cols_) check_mat_name(c, "field name");
  out_ = std::make_unique<AtomicFile>(path);  // the target's checks, before any row
  block_.assign(cols_.size() * kMatStreamBlockRows, 0.0);
}

MatTableStream::~MatTableStream() {
  if (scratch_ >= 0) ::close(scratch_);
}

std::uint64_t MatTableStream::struct_bytes(std::uint64_t rows) const {
  return mat_table_file_bytes(var_, cols_, rows) - 128 - 8;
}

void MatTableStream::add_row(const double* values) {
  for (std::size_t c = 0; c < cols_.size(); ++c) block_[c * kMatStreamBlockRows + in_block_] = values[c];
  ++rows_;
  if (++in_block_ == kMatStreamBlockRows) spill();
}

void MatTableStream::spill() {
  if (struct_bytes(rows_ + kMatStreamBlockRows) > kMaxElementBytes)
    throw InputError(path_ + ": more than " + std::to_string(rows_) + " rows of " + std::to_string(cols_.size()) +
                     " columns pass the 4 GiB a MAT v5 variable can hold; write a .csv trace instead");
  if (scratch_ < 0) {
    const auto slash = path_.find_last_of('/');
    const std::string dir = slash == std::string::npos ? "." : slash == 0 ? "/" : path_.substr(0, slash);
    scratch_ = open_scratch(dir);
    if (scratch_ < 0) throw InputError(path_ + ": cannot create a scratch file in " + dir + " (" + os_error() + ")");
  }
  const char* p = reinterpret_cast<const char*>(block_.data());
  std::size_t left = block_.size() * sizeof(double);
  while (left > 0) {
    const ssize_t k = ::write(scratch_, p, left);
    if (k < 0 && errno == EINTR) continue;
    if (k <= 0) throw InputError(path_ + ": cannot write its scratch file (" + os_error() + ")");
    p += k;
    left -= static_cast<std::size_t>(k);
  }
  ++spilled_blocks_;
  in_block_ = 0;
}

namespace {
/// The file header and the struct's own subelements, for a struct element of `bytes`.
std::string struct_head(const std::string& var, const std::vector<std::string>& cols, std::uint64_t bytes) {
  std::string h(128, ' ');
  std::memcpy(&h[0], kHeaderText, std::strlen(kHeaderText));
  h[std::strlen(kHeaderText)] = '\0';
  h[124] = '\0';
  h[125] = '\1';  // version 0x0100, little-endian
  h[126] = 'I';
  h[127] = 'M';
  put_tag(h, kMiMatrix, static_cast<std::uint32_t>(bytes));
  put_tag(h, kMiUint32, 8);
  put32(h, kMxStruct);
  put32(h, 0);
  put_tag(h, kMiInt32, 8);
  put32(h, 1);
  put32(h, 1);
  put_name(h, var);
  const std::uint32_t l = field_name_length(cols);
  put32(h, 4u << 16 | kMiInt32);  // the field-name length, a small element
  put32(h, l);
  put_tag(h, kMiInt8, static_cast<std::uint32_t>(cols.size() * l));
  for (const auto& c : cols) {
    h += c;
    h.append(l - c.size(), '\0');
  }
  return h;
}

/// The struct's bytes before its fields.
std::uint64_t struct_own_bytes(const std::string& var, const std::vector<std::string>& cols) {
  return 16 + 16 + name_bytes(var) + 8 + 8 + cols.size() * field_name_length(cols);
}

/// An unnamed array's flags, dimensions and (empty) name.
void array_head(std::string& h, std::uint32_t cls, std::uint64_t d0, std::uint64_t d1) {
  put_tag(h, kMiUint32, 8);
  put32(h, cls);
  put32(h, 0);
  put_tag(h, kMiInt32, 8);
  put32(h, static_cast<std::uint32_t>(d0));
  put32(h, static_cast<std::uint32_t>(d1));
  put_tag(h, kMiInt8, 0);
}
}  // namespace

void write_mat_columns(const std::string& path, const std::string& var, std::size_t rows,
                       const std::vector<MatColumnSource>& columns) {
  check_mat_name(var, "variable name");
  if (columns.empty()) throw UsageError("MAT file " + path + ": a table needs at least one column");
  std::vector<std::string> names;
  for (const auto& c : columns) {
    check_mat_name(c.name, "field name");
    names.push_back(c.name);
  }
  AtomicFile out(path);
  // Sizes first: a text column's is the sum of its rows'.
  std::vector<std::uint64_t> field_bytes;  // after each field's tag
  std::uint64_t total = struct_own_bytes(var, names);
  for (const auto& c : columns) {
    std::uint64_t b = 0;
    if (c.number) {
      b = kFieldHeaderBytes + 8ull * rows;
    } else {
      b = 16 + 16 + 8;
      for (std::size_t k = 0; k < rows; ++k) b += 8 + kFieldHeaderBytes + pad8(c.text(k).size());
    }
    field_bytes.push_back(b);
    total += 8 + b;
  }
  if (total > kMaxElementBytes)
    throw InputError(path + ": " + std::to_string(rows) + " rows pass the 4 GiB a MAT v5 variable can hold");
  std::string buf = struct_head(var, names, total);
  auto flush = [&](bool force) {
    if (force || buf.size() >= (1u << 16)) {
      out.write(buf);
      buf.clear();
    }
  };
  for (std::size_t f = 0; f < columns.size(); ++f) {
    const MatColumnSource& c = columns[f];
    put_tag(buf, kMiMatrix, static_cast<std::uint32_t>(field_bytes[f]));
    if (c.number) {
      array_head(buf, kMxDouble, rows, 1);
      put_tag(buf, kMiDouble, static_cast<std::uint32_t>(8 * rows));
      for (std::size_t k = 0; k < rows; ++k) {
        const double v = c.number(k);
        buf.append(reinterpret_cast<const char*>(&v), sizeof v);
        flush(false);
      }
      continue;
    }
    array_head(buf, kMxCell, rows, 1);
    for (std::size_t k = 0; k < rows; ++k) {
      const std::string t = c.text(k);
      put_tag(buf, kMiMatrix, static_cast<std::uint32_t>(kFieldHeaderBytes + pad8(t.size())));
      array_head(buf, kMxChar, 1, t.size());
      put_tag(buf, kMiUtf8, static_cast<std::uint32_t>(t.size()));
      buf += t;
      buf.append(pad8(t.size()) - t.size(), '\0');
      flush(false);
    }
  }
  flush(true);
  out.commit();
}

void MatTableStream::commit() {
  if (committed_) return;
  const std::string h = struct_head(var_, cols_, struct_bytes(rows_));
  out_->write(h);
  // Each field: its spilled blocks read back, then the block in memory.
  std::vector<double> buf(kMatStreamBlockRows);
  const std::size_t seg = kMatStreamBlockRows * sizeof(double);
  for (std::size_t c = 0; c < cols_.size(); ++c) {
    out_->write(field_header(rows_));
    for (std::uint64_t b = 0; b < spilled_blocks_; ++b) {
      const auto off = static_cast<off_t>((b * cols_.size() + c) * seg);
      std::size_t got = 0;
      char* dst = reinterpret_cast<char*>(buf.data());
      while (got < seg) {
        const ssize_t k = ::pread(scratch_, dst + got, seg - got, off + static_cast<off_t>(got));
        if (k < 0 && errno == EINTR) continue;
        if (k <= 0) throw InputError(path_ + ": cannot read its scratch file back (" + (k < 0 ? os_error() : "short read") + ")");
        got += static_cast<std::size_t>(k);
      }
      out_->write(std::string_view(dst, seg));
    }
    out_->write(std::string_view(reinterpret_cast<const char*>(block_.data() + c * kMatStreamBlockRows),
                                 in_block_ * sizeof(double)));
  }
  out_->commit();
  committed_ = true;
  if (scratch_ >= 0) {
    ::close(scratch_);
    scratch_ = -1;
  }
}

}  // namespace krbms

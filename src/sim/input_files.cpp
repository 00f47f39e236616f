#include "krbms/sim/input_files.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <functional>
#include <mutex>
#include <set>
#include <utility>

#include "krbms/sim/error.hpp"

namespace krbms {

namespace {

std::mutex g_inputs_mutex;
int g_scopes = 0;
std::set<std::pair<dev_t, ino_t>> g_inputs;

std::string why() { return std::strerror(errno); }

}  // namespace

InputScope::InputScope() {
  std::lock_guard<std::mutex> lock(g_inputs_mutex);
  ++g_scopes;
}

InputScope::~InputScope() {
  std::lock_guard<std::mutex> lock(g_inputs_mutex);
  if (--g_scopes == 0) g_inputs.clear();
}

void note_input_fd(int fd) {
  struct stat st {};
  if (::fstat(fd, &st) != 0) return;
  std::lock_guard<std::mutex> lock(g_inputs_mutex);
  if (g_scopes > 0) g_inputs.insert({st.st_dev, st.st_ino});
}

bool is_input_file(dev_t dev, ino_t ino) {
  std::lock_guard<std::mutex> lock(g_inputs_mutex);
  return g_inputs.count({dev, ino}) > 0;
}

bool folder_holds_input(const std::string& dir, std::string* found) {
  {
    std::lock_guard<std::mutex> lock(g_inputs_mutex);
    if (g_inputs.empty()) return false;
  }
  namespace fs = std::filesystem;
  std::error_code ec;
  struct stat st {};
  if (::lstat(dir.c_str(), &st) == 0 && is_input_file(st.st_dev, st.st_ino)) {
    if (found) *found = dir;
    return true;
  }
  for (auto it = fs::recursive_directory_iterator(dir, fs::directory_options::none, ec);
       !ec && it != fs::recursive_directory_iterator(); it.increment(ec)) {
    const std::string p = it->path().string();
    if (::lstat(p.c_str(), &st) == 0 && is_input_file(st.st_dev, st.st_ino)) {
      if (found) *found = p;
      return true;
    }
  }
  return false;
}

namespace {
/// Opens `path` for reading with read_regular_file's checks; returns the fd and its size.
int open_checked(const std::string& path, std::uint64_t max_bytes, const std::string& kind, std::uint64_t& size) {
  // O_NONBLOCK: opening a FIFO does not wait for a writer; it is then refused.
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NONBLOCK);
  if (fd < 0) throw InputError(path + ": cannot open file for reading (" + why() + ")");
  struct stat st {};
  if (::fstat(fd, &st) != 0) {
    const std::string w = why();
    ::close(fd);
    throw InputError(path + ": cannot read (" + w + ")");
  }
  if (!S_ISREG(st.st_mode)) {
    ::close(fd);
    throw InputError(path + (S_ISDIR(st.st_mode) ? ": is a directory, not a file" : ": not a regular file (a device, FIFO or socket)"));
  }
  if (static_cast<std::uint64_t>(st.st_size) > max_bytes) {
    ::close(fd);
    throw InputError(path + ": " + std::to_string(st.st_size) + " bytes, more than the limit of " +
                     std::to_string(max_bytes) + " for a " + kind + " (include/krbms/sim/limits.hpp)");
  }
  note_input_fd(fd);
  size = static_cast<std::uint64_t>(st.st_size);
  return fd;
}
}  // namespace

std::string read_regular_file(const std::string& path, std::uint64_t max_bytes, const std::string& kind) {
  std::uint64_t size = 0;
  const int fd = open_checked(path, max_bytes, kind, size);
  std::string text;
  text.resize(static_cast<std::size_t>(size));
  std::size_t done = 0;
  for (;;) {
    if (done == text.size()) {
      if (text.size() >= max_bytes) {
        // A file that grew while being read: one more byte decides.
        char c;
        const ssize_t k = ::read(fd, &c, 1);
        ::close(fd);
        if (k > 0)
          throw InputError(path + ": more than the limit of " + std::to_string(max_bytes) + " bytes for a " + kind);
        return text;
      }
      text.resize(std::min<std::size_t>(static_cast<std::size_t>(max_bytes), text.size() + 65536));
    }
    const ssize_t n = ::read(fd, &text[done], text.size() - done);
    if (n < 0) {
      if (errno == EINTR) continue;
      const std::string w = why();
      ::close(fd);
      throw InputError(path + ": read error (" + w + ")");
    }
    if (n == 0) break;
    done += static_cast<std::size_t>(n);
  }
  ::close(fd);
  text.resize(done);
  return text;
}

void read_regular_file_chunks(const std::string& path, std::uint64_t max_bytes, const std::string& kind,
                              const std::function<void(std::string_view)>& chunk) {
  std::uint64_t size = 0;
  const int fd = open_checked(path, max_bytes, kind, size);
  struct Closer {
    int fd;
    ~Closer() { ::close(fd); }
  } closer{fd};
  std::string buf(65536, '\0');
  std::uint64_t total = 0;
  for (;;) {
    const ssize_t n = ::read(fd, &buf[0], buf.size());
    if (n < 0) {
      if (errno == EINTR) continue;
      throw InputError(path + ": read error (" + why() + ")");
    }
    if (n == 0) return;
    total += static_cast<std::uint64_t>(n);
    if (total > max_bytes)  // a file that grew while being read
      throw InputError(path + ": more than the limit of " + std::to_string(max_bytes) + " bytes for a " + kind);
    chunk(std::string_view(buf.data(), static_cast<std::size_t>(n)));
  }
}

}  // namespace krbms

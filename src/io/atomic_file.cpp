#include "krbms/io/atomic_file.hpp"

#include <dirent.h>
#include <fcntl.h>
#include <signal.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <climits>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <mutex>
#include <set>
#include <utility>

#include "krbms/sim/error.hpp"

namespace krbms {

namespace {

std::mutex g_inputs_mutex;
int g_scopes = 0;
std::set<std::pair<dev_t, ino_t>> g_inputs;

bool is_input(const struct stat& st) {
  std::lock_guard<std::mutex> lock(g_inputs_mutex);
  return g_inputs.count({st.st_dev, st.st_ino}) > 0;
}

std::string why() { return std::strerror(errno); }

/// "<dir>/<base>.tmp.<pid>" of a process that is gone: removed.
void remove_stale_temporaries(const std::string& dir, const std::string& base) {
  DIR* d = ::opendir(dir.c_str());
  if (!d) return;
  const std::string prefix = base + ".tmp.";
  while (const dirent* e = ::readdir(d)) {
    const std::string name = e->d_name;
    if (name.size() <= prefix.size() || name.compare(0, prefix.size(), prefix) != 0) continue;
    const std::string digits = name.substr(prefix.size());
    if (digits.size() > 9 || digits.find_first_not_of("0123456789") != std::string::npos) continue;
    const long pid = std::strtol(digits.c_str(), nullptr, 10);
    if (pid <= 0 || pid == ::getpid()) continue;
    if (::kill(static_cast<pid_t>(pid), 0) == 0 || errno != ESRCH) continue;  // still running (or not ours to judge)
    struct stat st {};
    const std::string p = dir + "/" + name;
    if (::lstat(p.c_str(), &st) == 0 && S_ISREG(st.st_mode)) ::unlink(p.c_str());
  }
  ::closedir(d);
}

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

void check_output_path(const std::string& path, const std::string& what) {
  if (path.empty()) throw UsageError(what + " '': an empty path is not an output path");
  // The root in any spelling: only '/' and '.' components that resolve to it.
  if (path[0] == '/') {
    bool root = true;
    std::size_t depth = 0;
    std::size_t i = 0;
    while (i < path.size() && root) {
      while (i < path.size() && path[i] == '/') ++i;
      const std::size_t j = path.find('/', i);
      const std::string comp = path.substr(i, j == std::string::npos ? std::string::npos : j - i);
      i = j == std::string::npos ? path.size() : j;
      if (comp.empty() || comp == ".") continue;
      if (comp == "..") {
        if (depth > 0) --depth;
        continue;
      }
      ++depth;
      root = false;
    }
    if (root && depth == 0)
      throw UsageError(what + " '" + path + "': the filesystem root is not an output path");
  }
  char buf[PATH_MAX];
  if (::realpath(path.c_str(), buf) && std::strcmp(buf, "/") == 0)
    throw UsageError(what + " '" + path + "': the filesystem root is not an output path");
}

std::string read_regular_file(const std::string& path, unsigned long long max_bytes, const std::string& kind) {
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
  if (static_cast<unsigned long long>(st.st_size) > max_bytes) {
    ::close(fd);
    throw InputError(path + ": " + std::to_string(st.st_size) + " bytes, more than the limit of " +
                     std::to_string(max_bytes) + " for a " + kind + " (include/krbms/sim/limits.hpp)");
  }
  note_input_fd(fd);
  std::string text;
  text.resize(static_cast<std::size_t>(st.st_size));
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

std::string checked_target(const std::string& path_in) {
  check_output_path(path_in, "output file");
  std::string path = path_in;
  struct stat st {};
  if (::lstat(path.c_str(), &st) == 0 && S_ISLNK(st.st_mode)) {
    // Written through: the link's final target is replaced, the link stays.
    char buf[PATH_MAX];
    if (!::realpath(path.c_str(), buf))
      throw InputError(path_in + ": is a symlink whose target cannot be resolved (" + why() + "); not written");
    path = buf;
  }
  if (::stat(path.c_str(), &st) == 0) {
    if (!S_ISREG(st.st_mode))
      throw InputError(path_in + (S_ISDIR(st.st_mode) ? ": is a directory" : ": is not a regular file (a device, FIFO or socket)") +
                       "; refusing to replace it");
    if (is_input(st)) throw InputError(path_in + ": is an input of this command; refusing to overwrite it");
  }
  return path;
}

void check_output_file(const std::string& path) { (void)checked_target(path); }

void write_file_atomic(const std::string& path_in, const std::string& content) {
  const std::string path = checked_target(path_in);
  const std::size_t slash = path.rfind('/');
  const std::string dir = slash == std::string::npos ? "." : (slash == 0 ? "/" : path.substr(0, slash));
  const std::string base = slash == std::string::npos ? path : path.substr(slash + 1);
  remove_stale_temporaries(dir, base);
  const std::string tmp = path + ".tmp." + std::to_string(::getpid());
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC | O_NOFOLLOW, 0644);
  if (fd < 0) throw InputError(path_in + ": cannot write (" + why() + ")");
  size_t done = 0;
  while (done < content.size()) {
    const ssize_t n = ::write(fd, content.data() + done, content.size() - done);
    if (n < 0) {
      if (errno == EINTR) continue;
      const std::string w = why();
      ::close(fd);
      ::unlink(tmp.c_str());
      throw InputError(path_in + ": write failed (" + w + ")");
    }
    done += static_cast<size_t>(n);
  }
  if (::fsync(fd) != 0 || ::close(fd) != 0) {
    const std::string w = why();
    ::unlink(tmp.c_str());
    throw InputError(path_in + ": write failed (" + w + ")");
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    const std::string w = why();
    ::unlink(tmp.c_str());
    throw InputError(path_in + ": cannot rename temporary file into place (" + w + ")");
  }
}

}  // namespace krbms

#include "krbms/io/gnuplot.hpp"

#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>

#include <cctype>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <functional>
#include <memory>

#include "krbms/io/atomic_file.hpp"
#include "krbms/sim/error.hpp"

extern char** environ;

namespace krbms {

std::string gnuplot_string(std::string_view text, bool enhanced) {
  std::string r = "'";
  for (const char c : text) {
    const unsigned char u = static_cast<unsigned char>(c);
    if (c == '\n') {
      r += "'.\"\\n\".'";  // 'line 1'."\n".'line 2'
      continue;
    }
    if (u < 0x20 || u == 0x7f) {
      r += ' ';
      continue;
    }
    if (c == '\'') {
      r += "''";
      continue;
    }
    if (enhanced && std::strchr("^_@&~{}\\", c) != nullptr) r += '\\';
    r += c;
  }
  return r + "'";
}

std::string gnuplot_path(const std::string& path) {
  for (const char c : path) {
    const unsigned char u = static_cast<unsigned char>(c);
    if (u < 0x20 || u == 0x7f)
      throw InputError(path.substr(0, 80) + ": a file name with a control character (a line break, a tab ...) cannot be "
                       "passed to gnuplot; choose another name");
  }
  const unsigned char first = path.empty() ? 0 : static_cast<unsigned char>(path[0]);
  const bool plain = first == '/' || first == '.' || first == '_' || std::isalnum(first);
  return gnuplot_string(plain ? path : "./" + path);
}

void run_gnuplot(const std::string& gp_path, const std::vector<std::string>& outputs,
                 const std::function<std::string(const std::vector<std::string>&)>& script) {
  // The figures' temporaries: created exclusively, under unpredictable names, removed unless committed.
  std::vector<std::unique_ptr<AtomicFile>> figures;
  std::vector<std::string> tmp;
  for (const auto& o : outputs) {
    figures.push_back(std::make_unique<AtomicFile>(o));
    figures.back()->close_temp();
    tmp.push_back(figures.back()->temp_path());
  }
  write_file_atomic(gp_path, script(outputs));
  AtomicFile run(gp_path + ".run");
  run.write(script(tmp));
  run.close_temp();
  AtomicFile log(gp_path + ".log");
  log.close_temp();
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_addopen(&fa, 1, log.temp_path().c_str(), O_WRONLY | O_TRUNC | O_NOFOLLOW, 0600);
  posix_spawn_file_actions_adddup2(&fa, 1, 2);
  char arg0[] = "gnuplot";
  std::vector<char> arg1(run.temp_path().begin(), run.temp_path().end());
  arg1.push_back('\0');
  char* argv[] = {arg0, arg1.data(), nullptr};
  pid_t pid = 0;
  const int rc = posix_spawnp(&pid, "gnuplot", &fa, nullptr, argv, environ);
  posix_spawn_file_actions_destroy(&fa);
  if (rc != 0)
    throw InputError(gp_path + ": cannot run gnuplot (" + std::string(std::strerror(rc)) +
                     "); install gnuplot-nox (scripts/install-deps.sh); the data and the script are written");
  int status = 0;
  while (waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) {
    // Read with a plain stream: read_text_file would record the log as an
    // input, and a later file given its inode number could not be written.
    std::ifstream in(log.temp_path(), std::ios::binary);
    std::string why(400, '\0');
    in.read(why.data(), static_cast<std::streamsize>(why.size()));
    why.resize(static_cast<std::size_t>(in.gcount()));
    throw InputError(gp_path + ": gnuplot failed: " + why);
  }
  for (auto& f : figures) f->commit();
}

}  // namespace krbms

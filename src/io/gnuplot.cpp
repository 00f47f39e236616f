#include "krbms/io/gnuplot.hpp"

#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>

#include <cerrno>
#include <cstdio>
#include <cstring>

#include "krbms/sim/error.hpp"
#include "krbms/io/atomic_file.hpp"
#include "krbms/io/toml_io.hpp"

extern char** environ;

namespace krbms {

void run_gnuplot(const std::string& gp_path, const std::vector<std::string>& outputs,
                 const std::function<std::string(const std::vector<std::string>&)>& script) {
  std::vector<std::string> tmp;
  for (const auto& o : outputs) tmp.push_back(o + ".tmp");
  write_file_atomic(gp_path, script(outputs));
  const std::string run = gp_path + ".run", log = gp_path + ".log";
  write_file_atomic(run, script(tmp));
  auto discard = [&] {
    std::remove(run.c_str());
    for (const auto& t : tmp) std::remove(t.c_str());
  };
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_addopen(&fa, 1, log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  posix_spawn_file_actions_adddup2(&fa, 1, 2);
  char arg0[] = "gnuplot";
  std::vector<char> arg1(run.begin(), run.end());
  arg1.push_back('\0');
  char* argv[] = {arg0, arg1.data(), nullptr};
  pid_t pid = 0;
  const int rc = posix_spawnp(&pid, "gnuplot", &fa, nullptr, argv, environ);
  posix_spawn_file_actions_destroy(&fa);
  if (rc != 0) {
    discard();
    throw InputError(gp_path + ": cannot run gnuplot (" + std::string(std::strerror(rc)) +
                     "); install gnuplot-nox (scripts/install-deps.sh); the data and the script are written");
  }
  int status = 0;
  while (waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) {
    discard();
    std::string why = read_text_file(log);
    if (why.size() > 400) why = why.substr(0, 400);
    throw InputError(gp_path + ": gnuplot failed: " + why);
  }
  std::remove(run.c_str());
  for (std::size_t k = 0; k < outputs.size(); ++k)
    if (std::rename(tmp[k].c_str(), outputs[k].c_str()) != 0) {
      discard();
      throw InputError(outputs[k] + ": cannot move the drawn figure into place (" + std::strerror(errno) + ")");
    }
  std::remove(log.c_str());
}

}  // namespace krbms

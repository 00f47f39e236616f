// One fixture for the tests that run the built krbms through the shell
// (CliTest, FrontEndsTest, FirstDay, NasaTest, FaultsCli): a fresh folder per test, removed
// afterwards, and `krbms <args>` with its exit code, stdout and stderr.
#pragma once
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cstdlib>
#include <filesystem>
#include <string>
#include <system_error>
#include <utility>

#include "temp_dir.hpp"
#include "text_files.hpp"

namespace krbms::test {

class CliFixture : public ::testing::Test {
 protected:
  struct Run {
    int code = -1;
    std::string out, err;
  };

  /// `stem` names the test's folder; `cli` is the binary under test.
  CliFixture(std::string stem, std::string cli) : stem_(std::move(stem)), cli_(std::move(cli)) {}

  void SetUp() override { dir_ = make_temp_dir(stem_); }
  void TearDown() override {
    std::error_code ec;
    if (!dir_.empty()) std::filesystem::remove_all(dir_, ec);
  }

  std::string file(const std::string& name) const { return (dir_ / name).string(); }

  /// `cd <cwd> && <command>` through the shell (cwd: the test's folder).
  Run shell(const std::string& command, const std::string& cwd = "") {
    const std::string out = file("stdout.txt"), err = file("stderr.txt");
    const std::string cmd = "cd " + quote(cwd.empty() ? dir_.string() : cwd) + " && " + command + " >" + quote(out) +
                            " 2>" + quote(err) + " </dev/null";
    const int status = std::system(cmd.c_str());
    Run r;
    if (status != -1 && WIFEXITED(status)) r.code = WEXITSTATUS(status);
    r.out = slurp(out);
    r.err = slurp(err);
    return r;
  }
  /// `krbms <args>` (args pass through the shell as written), run in the test's folder.
  Run cli(const std::string& args) { return shell(quote(cli_) + " " + args); }
  /// A command that must succeed; its stdout.
  std::string ok(const std::string& args) {
    const Run r = cli(args);
    EXPECT_EQ(r.code, 0) << "krbms " << args << "\nstderr: " << r.err;
    return r.out;
  }

  std::filesystem::path dir_;

 private:
  std::string stem_, cli_;
};

}  // namespace krbms::test

// Small helpers the tests share: a whole file in and out, substrings, lines,
// shell quoting. One copy here instead of one per test file (they also let
// the test sources be compiled as a unity build: README, "Build and test").
#pragma once
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

namespace krbms::test {

/// The whole file, bytes as they are ("" when it cannot be read).
inline std::string slurp(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

/// Writes `text` to `path` (replacing it), bytes as they are.
inline void spit(const std::filesystem::path& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary);
  out << text;
}

inline bool contains(const std::string& s, const std::string& sub) { return s.find(sub) != std::string::npos; }

/// EXPECT that text `s` contains `sub`, printing both when it does not.
#define EXPECT_CONTAINS(s, sub) \
  EXPECT_TRUE(::krbms::test::contains((s), (sub))) << "text: \"" << (s) << "\"\nexpected to contain: \"" << (sub) << "\""

/// The text up to its first newline.
inline std::string first_line(const std::string& text) { return text.substr(0, text.find('\n')); }

/// The first line of a file, read without the rest ("" when it cannot be read): a header
/// check of a results file of any size.
inline std::string first_line_of(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::string l;
  std::getline(in, l);
  return l;
}

/// The lines of `s` without their '\n' (a final newline ends the last line; it does not start an empty one).
inline std::vector<std::string> lines_of(const std::string& s) {
  std::vector<std::string> out;
  std::istringstream in(s);
  for (std::string l; std::getline(in, l);) out.push_back(l);
  return out;
}

/// `s` as one POSIX shell word: in single quotes, each ' written as '\''.
inline std::string quote(const std::string& s) {
  std::string r = "'";
  for (char c : s) {
    if (c == '\'') r += "'\\''";
    else r += c;
  }
  return r + "'";
}

}  // namespace krbms::test

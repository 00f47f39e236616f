// A fresh temporary folder for a test's files.
#pragma once
#include <gtest/gtest.h>
#include <stdlib.h>

#include <stdexcept>
#include <string>
#include <vector>

namespace krbms::test {

/// A new folder "<gtest temp dir>/<stem>_XXXXXX" (mkdtemp); throws when it cannot be made.
inline std::string make_temp_dir(const std::string& stem) {
  std::string tmpl = ::testing::TempDir();
  if (tmpl.empty() || tmpl.back() != '/') tmpl += '/';
  tmpl += stem + "_XXXXXX";
  std::vector<char> buf(tmpl.begin(), tmpl.end());
  buf.push_back('\0');
  if (!::mkdtemp(buf.data())) throw std::runtime_error("mkdtemp " + tmpl);
  return buf.data();
}

}  // namespace krbms::test

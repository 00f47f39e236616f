// Input guards shared by the TOML loaders (internal to src/io): the text is
// ASCII, and the parsed tree nests no deeper than krbms files ever do.
// toml++ itself stops at 256 nested values; krbms files never nest deeper
// than 3 containers (root table > [[fault]] array > its table; root > [ocv] >
// its arrays), so more than kMaxTomlDepth is refused before any key is read.
#pragma once
#include <string>
#include <toml++/toml.h>

#include "krbms/sim/error.hpp"

namespace krbms {

inline constexpr int kMaxTomlDepth = 4;  ///< containers, the root table counted as 1

/// krbms TOML files are ASCII (strings may hold any character as a \\uXXXX
/// escape). toml++ 3.3.0, the Debian version, reaches __builtin_unreachable()
/// -- undefined behaviour -- when it classifies some non-ASCII code points as
/// whitespace (upstream issues marzer/tomlplusplus#190 and #295, found again
/// by `make fuzz`); refusing non-ASCII bytes before parsing keeps every input
/// away from that code. Throws InputError "<file>:<line>: non-ASCII byte ...".
inline void check_toml_ascii(const std::string& text, const std::string& file) {
  std::size_t line = 1;
  for (const char ch : text) {
    const auto c = static_cast<unsigned char>(ch);
    if (c == '\n') ++line;
    if (c >= 0x80) {
      static const char* hex = "0123456789ABCDEF";
      const std::string byte = std::string("0x") + hex[c >> 4] + hex[c & 15];
      throw InputError(file + ":" + std::to_string(line) + ": non-ASCII byte " + byte +
                       ": krbms TOML files are ASCII (write other characters in strings as \\uXXXX escapes)");
    }
  }
}

/// Throws InputError "<file>:<line>: key '<path>' nests <n> levels deep (at most 4)".
inline void check_toml_depth(const toml::node& node, const std::string& file, const std::string& path = "",
                             int depth = 1) {
  if ((node.is_table() || node.is_array()) && depth > kMaxTomlDepth)
    throw InputError(file + ":" + std::to_string(node.source().begin.line) + ": key '" + path + "' nests " +
                     std::to_string(depth) + " levels deep (krbms files nest at most " +
                     std::to_string(kMaxTomlDepth) + ")");
  if (const toml::table* t = node.as_table()) {
    for (const auto& [k, v] : *t)
      check_toml_depth(v, file, path.empty() ? std::string(k.str()) : path + "." + std::string(k.str()), depth + 1);
  } else if (const toml::array* a = node.as_array()) {
    std::size_t i = 0;
    for (const auto& v : *a) check_toml_depth(v, file, path + "[" + std::to_string(i++) + "]", depth + 1);
  }
}

/// Parses a krbms TOML text behind both guards. Throws InputError
/// "<file>:<line>: TOML syntax error: ..." (or a guard's message).
inline toml::table parse_guarded_toml(const std::string& text, const std::string& file) {
  check_toml_ascii(text, file);
  toml::table t;
  try {
    t = toml::parse(text, file);
  } catch (const toml::parse_error& e) {
    throw InputError(file + ":" + std::to_string(e.source().begin.line) + ": TOML syntax error: " +
                     std::string(e.description()));
  }
  check_toml_depth(t, file);
  return t;
}

}  // namespace krbms

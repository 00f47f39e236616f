// The text forms of job settings that every front end accepts: lists
// ("a,b,c"), method lists, shards ("i/N") and paired-test pairs ("A:B").
// `what` names the setting in the messages ("--shard" in the CLI, "compare"
// in Python). All throw UsageError.
#pragma once
#include <cstddef>
#include <string>
#include <utility>
#include <vector>

namespace krbms {

/// "a,b,,c" -> {a, b, c}: comma-separated, empty entries dropped.
std::vector<std::string> split_list(const std::string& text);
/// {a, b, c} -> "a,b,c" (split_list's inverse for lists without empty names).
std::string join_list(const std::vector<std::string>& names);

/// Every name is a known method or alias (UsageError listing the names
/// otherwise); returns the names as given.
std::vector<std::string> checked_methods(const std::vector<std::string>& names);

/// Shard i of N of a grid (0-based).
struct Shard {
  std::size_t index = 0, count = 1;
};
/// "i/N" -> {i, N}. The range (i < N) is checked with the grid (validate).
Shard parse_shard(const std::string& text, const std::string& what = "--shard");

/// A paired test of tests.csv: method A against method B.
using ComparePair = std::pair<std::string, std::string>;
/// "A:B" -> {A, B} (split at the first colon).
ComparePair parse_compare(const std::string& text, const std::string& what = "--compare");

}  // namespace krbms

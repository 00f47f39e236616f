#include "krbms/jobs/parse.hpp"

#include <stdexcept>

#include "krbms/sim/error.hpp"
#include "krbms/sim/text.hpp"
#include "krbms/sim/methods.hpp"

namespace krbms {

std::string join_list(const std::vector<std::string>& names) {
  std::string out;
  for (const auto& n : names) out += (out.empty() ? "" : ",") + n;
  return out;
}

std::vector<std::string> split_list(const std::string& text) {
  std::vector<std::string> out;
  std::string cur;
  for (char c : text) {
    if (c == ',') {
      if (!cur.empty()) out.push_back(cur);
      cur.clear();
    } else {
      cur += c;
    }
  }
  if (!cur.empty()) out.push_back(cur);
  return out;
}

std::vector<std::string> checked_methods(const std::vector<std::string>& names) {
  for (const auto& n : names) method_info(n);
  return names;
}

Shard parse_shard(const std::string& text, const std::string& what) {
  const auto slash = text.find('/');
  Shard s;
  try {
    if (slash == std::string::npos) throw std::invalid_argument("no slash");
    if (text.find_first_not_of("0123456789/") != std::string::npos) throw std::invalid_argument("sign");
    std::size_t used = 0;
    s.index = std::stoul(text.substr(0, slash), &used);
    if (used != slash) throw std::invalid_argument("index");
    s.count = std::stoul(text.substr(slash + 1), &used);
    if (used != text.size() - slash - 1) throw std::invalid_argument("count");
  } catch (const std::exception&) {
    throw UsageError(what + " " + quote_input(text) + ": expected i/N with 0 <= i < N");
  }
  return s;
}

ComparePair parse_compare(const std::string& text, const std::string& what) {
  const auto colon = text.find(':');
  if (colon == std::string::npos) throw UsageError(what + " " + quote_input(text) + ": expected A:B");
  return {text.substr(0, colon), text.substr(colon + 1)};
}

}  // namespace krbms

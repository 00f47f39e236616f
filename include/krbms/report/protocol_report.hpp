// The stop-rule / metric-window comparison (study/protocol_study) as Markdown.
#pragma once
#include <string>

#include "krbms/study/protocol_study.hpp"

namespace krbms {

/// A score table (one row per candidate) and a detail table (candidate x
/// scenario x method: twin vs paper t80, OV and RMSE).
std::string protocol_study_md(const ProtocolStudy& s, std::uint64_t trials);

}  // namespace krbms

// What every job shares: progress per stage and cancellation.
//
// A job is one request a front end makes (krbms grid, krbms.grid(), ...): a
// request struct in, a result struct out. Progress and cancellation are
// parameters of the call, never globals: `progress(stage)` makes the
// (done, total) callback of one stage (it may return an empty one), and
// `cancel`, when it turns true, stops the job between or inside its stages
// with a Cancelled exception.
#pragma once
#include <atomic>
#include <functional>
#include <string>

#include "krbms/sim/error.hpp"
#include "krbms/study/grid.hpp"

namespace krbms {

/// Makes the progress callback of one stage of a job.
using StageProgress = std::function<Progress(const std::string& stage)>;

/// The stage names the jobs pass to StageProgress.
inline constexpr const char* kStageMpcTuning = "mpc_tuning";
inline constexpr const char* kStageGrid = "grid";
inline constexpr const char* kStageEkfTuning = "ekf_tuning";

/// Thrown when `cancel` stopped a job (an InputError: exit code 3 in the CLI).
class Cancelled : public InputError {
 public:
  explicit Cancelled(const std::string& what) : InputError(what) {}
};

/// The stage's callback, or an empty one when there is no factory.
inline Progress stage_progress(const StageProgress& progress, const std::string& stage) {
  return progress ? progress(stage) : Progress{};
}

/// Throws Cancelled(what) when `cancel` is set and true.
inline void throw_if_cancelled(const std::atomic<bool>* cancel, const std::string& what) {
  if (cancel && cancel->load()) throw Cancelled(what);
}

}  // namespace krbms

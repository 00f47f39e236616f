// Running gnuplot (Debian's gnuplot-nox) on a script, for every figure krbms
// draws (krbms reproduce, krbms calibrate --plot).
#pragma once
#include <functional>
#include <string>
#include <vector>

namespace krbms {

/// Draws figures with gnuplot, atomically. `script(names)` must return the
/// gnuplot script that writes output k to names[k]. It is saved at `gp_path`
/// with the final `outputs` (so a user can rerun it), then gnuplot runs -- no
/// shell in between -- on a copy that writes to "<output>.tmp"; the
/// temporaries are renamed onto the outputs only when gnuplot succeeded, so
/// no figure is ever half-written. Throws InputError naming the script and
/// quoting gnuplot's error output when gnuplot fails or cannot be run.
void run_gnuplot(const std::string& gp_path, const std::vector<std::string>& outputs,
                 const std::function<std::string(const std::vector<std::string>&)>& script);

}  // namespace krbms

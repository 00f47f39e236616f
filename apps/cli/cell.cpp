// krbms cell NAME: a built-in cell as a TOML file (a template for --cell-file).
#include <cstdio>
#include <memory>

#include "commands.hpp"
#include "krbms/io/atomic_file.hpp"
#include "krbms/io/toml_io.hpp"
#include "krbms/sim/builtin_cells.hpp"

namespace krbms::cli {

namespace {

struct CellOptions {
  std::string name, out;
};

int run_cell(const CellOptions& o) {
  const std::string text = cell_to_toml(builtin_cell(o.name));
  if (o.out.empty()) std::fwrite(text.data(), 1, text.size(), stdout);
  else write_file_atomic(o.out, text);
  return 0;
}

}  // namespace

void add_cell_command(CLI::App& app, Commands& commands) {
  auto o = std::make_shared<CellOptions>();
  auto* cmd = app.add_subcommand("cell", "print a built-in cell as a TOML file (a template for --cell-file)");
  cmd->add_option("name", o->name, "built-in cell")->required();
  cmd->add_option("--out", o->out, "write to this file instead of stdout");
  commands.push_back({cmd, [o] { return run_cell(*o); }});
}

}  // namespace krbms::cli

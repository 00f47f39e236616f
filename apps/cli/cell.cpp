// krbms cell NAME: a built-in cell as a TOML file (a template for --cell-file).
// The cell is chosen with simulate's flags: NAME or --cell, of --cell-set
// (krbms cell RW9 --cell-set literature), or --cell-file (the file written
// back in the form krbms writes it).
#include <cstdio>
#include <memory>

#include "commands.hpp"
#include "krbms/io/atomic_file.hpp"
#include "krbms/io/toml_io.hpp"
#include "krbms/sim/builtin_cells.hpp"
#include "krbms/sim/error.hpp"

namespace krbms::cli {

namespace {

struct CellOptions {
  std::string name, out;
  CellChoice cell;  // --cell, --cell-file, --cell-set, as simulate's
};

int run_cell(CellOptions o) {
  if (!o.name.empty() && !o.cell.cell.empty())
    throw UsageError("cell: give the built-in cell once, as NAME or as --cell");
  if (!o.name.empty()) o.cell.cell = o.name;
  if (o.cell.cell.empty() == o.cell.cell_file.empty())
    throw UsageError("cell: give exactly one of a built-in cell (NAME or --cell) and --cell-file");
  std::string text = cell_to_toml(o.cell.load());
  if (const std::string set = o.cell.stated_cell_set(); !set.empty()) {  // not obvious from the values: say so
    const std::size_t line2 = text.find('\n') + 1;  // after the file's first comment line
    text.insert(line2, "# the " + set + " cell set's " + o.cell.cell + " (krbms cell " + o.cell.cell + " --cell-set " +
                           set + "; docs/assumptions.md A40)\n");
  }
  if (o.out.empty()) std::fwrite(text.data(), 1, text.size(), stdout);
  else write_file_atomic(o.out, text);
  return 0;
}

}  // namespace

void add_cell_command(CLI::App& app, Commands& commands) {
  auto o = std::make_shared<CellOptions>();
  auto* cmd = app.add_subcommand("cell", "print a built-in cell as a TOML file (a template for --cell-file)");
  cmd->add_option("name", o->name, "built-in cell (or --cell)");
  o->cell.cell.clear();  // no default: NAME, --cell or --cell-file
  o->cell.add_to(cmd, "cell TOML file, written back as krbms writes a cell (instead of a built-in cell)");
  cmd->add_option("--out", o->out, "write to this file instead of stdout");
  commands.push_back({cmd, [o] { return run_cell(*o); }});
}

}  // namespace krbms::cli

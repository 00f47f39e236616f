// krbms merge: grid shard folders combined into the files one run writes.
#include <iostream>
#include <memory>

#include "commands.hpp"
#include "krbms/io/toml_io.hpp"
#include "krbms/report/grid_report.hpp"

namespace krbms::cli {

namespace {

struct MergeOptions {
  std::vector<std::string> shards;
  std::string out;
};

int run_merge(const MergeOptions& o) {
  merge_grids(o.shards, o.out);
  std::cout << read_text_file(o.out + "/table.md");
  return 0;
}

}  // namespace

void add_merge_command(CLI::App& app, Commands& commands) {
  auto o = std::make_shared<MergeOptions>();
  auto* merge = app.add_subcommand("merge", "combine grid shard folders into the files a single run writes");
  merge->add_option("shards", o->shards, "shard output folders")->required();
  merge->add_option("--out", o->out, "output folder")->required();
  commands.push_back({merge, [o] { return run_merge(*o); }});
}

}  // namespace krbms::cli

// The subcommands of the krbms CLI, one file each (apps/cli/<name>.cpp);
// main.cpp adds them in this order (the order of `krbms --help`).
#pragma once
#include "cli.hpp"

namespace krbms::cli {

void add_list_command(CLI::App& app, Commands& commands);         // list.cpp
void add_simulate_command(CLI::App& app, Commands& commands);     // simulate.cpp
void add_compare_command(CLI::App& app, Commands& commands);      // compare.cpp
void add_grid_command(CLI::App& app, Commands& commands);         // grid.cpp
void add_reproduce_command(CLI::App& app, Commands& commands);    // reproduce.cpp
void add_experiment_commands(CLI::App& app, Commands& commands);  // experiment.cpp: one per experiment
void add_merge_command(CLI::App& app, Commands& commands);        // merge.cpp
/// calibrate, inspect (nasa_commands.cpp); bench, firmware-trace
/// (core_commands.cpp); faults, fault-run (fault_commands.cpp).
void add_nasa_group(CLI::App& app, Commands& commands);
void add_core_group(CLI::App& app, Commands& commands);
void add_fault_group(CLI::App& app, Commands& commands);
void add_tune_ekf_command(CLI::App& app, Commands& commands);     // tune_ekf.cpp
void add_cell_command(CLI::App& app, Commands& commands);         // cell.cpp
void add_validate_command(CLI::App& app, Commands& commands);     // validate.cpp (cmake/nasa.cmake)
void add_protocol_study_command(CLI::App& app, Commands& commands);  // protocol_study.cpp
void add_fit_paper_command(CLI::App& app, Commands& commands);       // fit_paper.cpp
void add_paper_readings_command(CLI::App& app, Commands& commands);  // fit_paper.cpp

}  // namespace krbms::cli

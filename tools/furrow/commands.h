#pragma once
// The furrow program's subcommands. Each registers itself on the CLI11 app and runs through
// a callback that returns the process exit code.

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <cstdio>
#include <functional>
#include <string>

#include "furrow/terrain_db/result.h"

namespace furrow::cli {

// Set by a subcommand's callback; main returns it.
struct Outcome {
  int exit_code = 0;
};

// The one-line error every command prints on failure.
int fail(const std::string& message);
int fail(const Error& error);
void print_json(const nlohmann::json& j);
std::uint64_t peak_rss_bytes();

void add_db_commands(CLI::App& app, Outcome& outcome);
void add_height_command(CLI::App& app, Outcome& outcome);
void add_demo_command(CLI::App& app, Outcome& outcome);
void add_fly_command(CLI::App& app, Outcome& outcome);
void add_stitch_command(CLI::App& app, Outcome& outcome);
void add_drive_command(CLI::App& app, Outcome& outcome);

// furrow drive's work, for the command and the demo.
struct DriveArgs {
  std::string db, vehicle = "truck", route = "loop", soil = "sand", commit_log;
  double km = 1, speed_mps = 8, cache_mb = 64, resolution_m = 0.1, dt_s = 0.05;
  unsigned vehicles = 1, max_open_tiles = 12;
  std::uint64_t seed = 1;
  bool json = false;
};
Result<nlohmann::json> drive(const DriveArgs& args);

nlohmann::json world_info_json(const std::string& db_path, Error* error);

}  // namespace furrow::cli

#pragma once
// The furrow program's subcommands. Each registers itself on the CLI11 app and runs through
// a callback that returns the process exit code.

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <cstdio>
#include <functional>
#include <string>

#include "furrow/terrain_db/layer_registry.h"
#include "furrow/terrain_db/result.h"

namespace furrow::cli {

// Set by a subcommand's callback; main returns it.
struct Outcome {
  int exit_code = 0;
};

// The one-line error every command prints on failure.
int fail(const std::string& message);
int fail(const Error& error);
// A bad argument, as the commands' checks return it.
inline Error invalid(const std::string& message) { return make_error(ErrorCode::kInvalidArgument, message); }
void print_json(const nlohmann::json& j);
std::uint64_t peak_rss_bytes();

void add_db_commands(CLI::App& app, Outcome& outcome);
void add_height_command(CLI::App& app, Outcome& outcome);
void add_demo_command(CLI::App& app, Outcome& outcome);
void add_fly_command(CLI::App& app, Outcome& outcome);
void add_stitch_command(CLI::App& app, Outcome& outcome);
void add_drive_command(CLI::App& app, Outcome& outcome);
void add_wheel_command(CLI::App& app, Outcome& outcome);
void add_dust_command(CLI::App& app, Outcome& outcome);
void add_ship_command(CLI::App& app, Outcome& outcome);
void add_soil_command(CLI::App& db, Outcome& outcome);       // furrow db soil
void add_tile_mesh_command(CLI::App& db, Outcome& outcome);  // furrow db mesh
void add_sea_command(CLI::App& db, Outcome& outcome);        // furrow db sea

// furrow drive's work, for the command and the demo.
struct DriveArgs {
  std::string db, vehicle = "truck", route = "loop", commit_log;
  std::string soil = "map";          // the world's soil map, or one soil everywhere
  std::string depth_model = "bekker";  // or "seed" (Krotkov's power law)
  std::string wheel_model = "arc";     // the rigid wheel over its contact arc, with traction; or "ellipse" (the seed's)
  bool bulldozing = false;             // --bulldozing: Bekker's bulldozing resistance ahead of each wheel
  double tread_m = -1;                 // tread groove depth [m]; < 0: the vehicle's own
  double tyre_pressure_kpa = -1;       // every tyre's inflation plus carcass pressure [kPa]; 0: rigid; < 0: the vehicle's own
  double km = 1, speed_mps = 8, cache_mb = 64, resolution_m = 0.1, dt_s = 0.05;
  double keep_free_mb = 128;  // TrailOptions::kept_free_bytes
  std::size_t build_threads = 2;  // TrailOptions::build_threads
  double pace = 0;                // simulated seconds per wall-clock second at most (0: as fast as it goes)
  double heartbeat_s = -1;             // < 0: 1 s on a server world, none on a file
  double presence_timeout_s = -1;      // < 0: TerrainDb's default (FURROW_PRESENCE_TIMEOUT_S or 60 s)
  unsigned vehicles = 1, max_open_tiles = 12;
  std::uint64_t seed = 1;
  bool json = false;
  // --dust: the plume and the deposit (src/dust).
  bool dust = false;
  std::string wind = "0,0", dust_out;
  double dust_snapshot_s = 0, dust_resolution_m = 1.0, dust_lifetime_s = 180;
};
Result<nlohmann::json> drive(const DriveArgs& args);
// --wind VX,VY [m/s]: two finite numbers, at most 60 m/s together.
Result<std::pair<double, double>> parse_wind(const std::string& text);

nlohmann::json world_info_json(const std::string& db_path, Error* error);
// Every layer this program knows: terrain-db's own and those the modules register (tracks).
const tdb::LayerRegistry& world_layers();

// furrow db soil's work (also for import --soil-raster and synth/import --default-soil).
struct SoilArgs {
  std::string db, set_default, rule, tile, tile_soil, raster, classes;
  bool json = false;
};
Status check_soil_args(const SoilArgs& args);  // what can be checked before the world exists
Result<nlohmann::json> run_soil(const SoilArgs& args);

}  // namespace furrow::cli

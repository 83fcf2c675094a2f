#pragma once
// The flythrough benchmark behind `furrow fly` and the demo's flight: a camera path over a
// world, streaming through the pager, clipmap updates, and (unless no_render) EGL rendering,
// plus the same views drawn with a brute-force full-resolution mesh for comparison.

#include <nlohmann/json.hpp>

#include <cstdint>
#include <optional>
#include <string>

#include "furrow/terrain_db/result.h"

namespace furrow::cli {

struct FlyOptions {
  std::string db;
  std::string path = "orbit";     // orbit, straight, low, high, trail, ruts, sea
  // A still view instead of a path: the camera looks at the ground point (x, y) [local m] from
  // distance_m away, along heading_deg (0 east, 90 north) and pitch_deg down from level.
  struct View {
    double x_m = 0, y_m = 0, distance_m = 10, heading_deg = 0, pitch_deg = 30;
  };
  std::optional<View> view;
  std::uint32_t frames = 600;
  double speed_mps = 300;
  double fps = 60;                // simulation rate: the camera advances speed / fps per frame
  std::uint32_t width = 1280, height = 720;
  double cache_mb = 256;
  unsigned workers = 0;  // the pager's load threads (0: one per core but one)
  std::string out;                // folder for fly.json, frames and the plot ("" = none)
  bool render = true;
  bool pacing = false;            // wait for each frame's deadline (only without rendering)
  std::uint32_t levels = 11, n = 255;
  std::uint32_t frames_to_write = 4;
  std::uint64_t brute_max_triangles = 4'000'000;
  bool brute_force = true;
  bool progress = true;
  bool track_relief = true;       // show the tracks' relief layer (trails visible from far away)
  // The stitched track meshes of the tiles within tracks_range_m of the camera, drawn in place of
  // the clipmap (fading in over the outer quarter of the range), at most tracks_budget triangles
  // resident; track_meshes false: the clipmap (and the relief's tint) only.
  bool track_meshes = true;
  double tracks_range_m = 300;
  // Levels of detail: each tile refined until its patch edges are at most this long on screen [px].
  double tracks_edge_px = 4;
  std::uint64_t tracks_budget = 6'000'000;
  bool tracks_wait = false;       // each frame waits for the track tiles it wants (for pictures and tests)
  // --dust: a truck drives the trail path's loop ahead of the camera (which keeps its pace) and
  // raises dust (furrow::dust), drawn over the terrain each frame. It writes its tracks and the
  // deposit into the world, as furrow drive does.
  bool dust = false;
  std::string dust_soil = "sand";
  double dust_speed_mps = 15;
  double wind_x_mps = 0, wind_y_mps = 0;
  // The sea: over a world whose ocean layer holds sea states the surface is drawn on the waves
  // (ocean::SeaMap through the pager), unless `sea` is false. --ship: ships of that hull ride the
  // waves around the `sea` path's focus (a stretch of water near a coast).
  bool sea = true;
  std::string ship;                 // hull spec (ships::open_hull); empty: no ships
  std::uint32_t ships = 1;
  double ship_mass_kg = 0;          // 0: floats at 40 % of its depth
  double ship_kg_m = 0;             // 0: 40 % of its depth
  std::uint64_t sea_seed = 1;
};

Result<nlohmann::json> run_flythrough(const FlyOptions& options);

}  // namespace furrow::cli

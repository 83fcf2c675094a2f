#pragma once
// The world's metadata and the geometry of its level grids.
//
// Sample (i, j) of level 0 lies at local position (i * spacing_x_m, j * spacing_y_m) [m], x east
// and y north, j = 0 the southmost row. In the world's CRS it lies at
// (origin_x + i * spacing_x, origin_y + j * spacing_y) in CRS units (crs_spacing_x/y).
// Level k+1 takes every other sample of level k, so its sample (i, j) is level k's (2i, 2j).

#include <cstdint>
#include <string>

#include "furrow/terrain_db/height_codec.h"
#include "furrow/terrain_db/result.h"
#include "furrow/terrain_db/tile_id.h"

namespace furrow::tdb {

inline constexpr std::uint32_t kDefaultTileSize = 256;      // intervals per tile side
inline constexpr std::uint32_t kMaxWorldSamples = 131073;   // per side: 512 tiles of 256
inline constexpr std::uint32_t kMinWorldSamples = 2;
inline constexpr std::uint64_t kMaxTiles = 8u << 20;        // all levels together

struct WorldMeta {
  std::uint32_t format_version = 0;  // filled by the database
  std::uint32_t width = 0;           // level-0 samples, west to east
  std::uint32_t height = 0;          // level-0 samples, south to north
  double spacing_x_m = 1.0;          // level-0 sample spacing east [m]
  double spacing_y_m = 1.0;          // level-0 sample spacing north [m]
  double origin_x = 0.0;             // CRS coordinate of sample (0, 0)
  double origin_y = 0.0;
  double crs_spacing_x = 1.0;        // level-0 spacing in CRS units (degrees for geographic CRS)
  double crs_spacing_y = 1.0;
  std::string crs_wkt;               // empty for a local (synthetic) frame
  std::uint32_t tile_size = kDefaultTileSize;
  std::uint32_t levels = 1;
  double quantum_m = 0.01;           // height quantum [m]
  Predictor predictor = Predictor::kLorenzo;
  double sea_level_m = 0.0;          // tiles at or below are ocean [m]
  std::string default_soil = "grass";
  std::string source;                // how the world was made ("synth seed=7", a raster path)
  bool complete = false;             // all levels written (false while a build runs or after a kill)
};

// The surface inside a grid cell: its two triangles, split along the south-west to north-east
// diagonal (the mesh every furrow reader builds). h00..h11 are the corners' heights (x then y),
// (u, v) in [0, 1]^2 the position in the cell. The one implementation of the rule.
constexpr double cell_height(double h00, double h10, double h01, double h11, double u, double v) noexcept {
  return u >= v ? h00 + u * (h10 - h00) + v * (h11 - h10) : h00 + v * (h01 - h00) + u * (h11 - h01);
}

// "level/x/y" (TileId::to_string) back to the id; kInvalidArgument for anything else.
Result<TileId> parse_tile_id(const std::string& s);

// Checks ranges and consistency; the message names the bad field.
Status validate(const WorldMeta& meta);

// Number of levels so that the coarsest fits in one tile.
std::uint32_t count_levels(std::uint32_t width, std::uint32_t height, std::uint32_t tile_size);

struct LevelGrid {
  std::uint32_t level = 0;
  std::uint32_t width = 0;    // samples at this level
  std::uint32_t height = 0;
  std::uint32_t tiles_x = 0;
  std::uint32_t tiles_y = 0;
  std::uint32_t tile_size = 0;  // intervals

  std::uint64_t tile_count() const { return std::uint64_t{tiles_x} * tiles_y; }
  bool contains(TileId id) const { return id.level == level && id.x < tiles_x && id.y < tiles_y; }
  // First sample of tile column x (or row y), and its sample count (tile_size + 1 inside the
  // world, fewer at the east and north edges). Neighbouring tiles share their edge samples.
  std::uint32_t tile_first(std::uint32_t t) const { return t * tile_size; }
  std::uint32_t tile_width(std::uint32_t x) const;
  std::uint32_t tile_height(std::uint32_t y) const;
};

LevelGrid level_grid(const WorldMeta& meta, std::uint32_t level);

// Where a point (x, y) of the world's frame [m] lies at `level`: its cell (i, j) =
// (floor(x / spacing_x), floor(y / spacing_y)) at that level's spacing, unclamped, and the tile
// holding that cell (integer division by the tile size, so the cell always lies in the tile),
// clamped to the level's tiles; `inside` is whether the tile was within them before clamping.
// A point that is not finite is outside, in tile (0, 0). The one rule for "the tile at a point"
// (the pager, the trail writer, the drive, surface heights, the soil map, dust).
struct TileAtPoint {
  TileId id;
  bool inside = false;
  std::int64_t i = -1, j = -1;
};
TileAtPoint tile_at(const WorldMeta& meta, std::uint32_t level, double x_m, double y_m);

// Tiles of all levels together (what a complete world stores per layer).
std::uint64_t total_tiles(const WorldMeta& meta);

}  // namespace furrow::tdb

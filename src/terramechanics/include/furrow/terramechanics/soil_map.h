#pragma once
// The soil map: which soil lies under a point. Each level-0 tile may carry a soil tile (one soil
// per terrain cell, or one for the tile; furrow/terrain_db/grid_layers.h); cells of tiles without
// one take the world's default soil (WorldMeta::default_soil). Soil tiles are written from a
// rule on height and slope, for one tile, or from a raster of class codes (tools/preprocess).

#include <cstdint>
#include <functional>
#include <list>
#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "furrow/terramechanics/soil.h"
#include "furrow/terrain_db/database.h"
#include "furrow/terrain_db/grid_layers.h"

namespace furrow::terra {

// A soil by name: the seed's four ("grass", "mud", "sand", "snow"), then Wong's rows; "SOIL@DEPTH"
// is that soil as a layer DEPTH metres deep over a firm base ("snow@0.5", "dry sand@2"; 0 < DEPTH
// <= 100), so that the soil map, whose tiles name their soils, carries the layer's depth per cell.
// Empty for anything else.
std::optional<SoilParams> find_soil(std::string_view name);

// find_soil, or one line saying why not: an unknown soil, or a known one whose depth after '@'
// is not a number of metres in (0, 100] ("sand@-1").
Result<SoilParams> parse_soil(std::string_view name);

// A rule that picks a soil per cell from its height [m] and slope (rise over run, the steepest
// of the cell's two triangles): comma-separated clauses "SOIL:COND&COND...", the first whose
// conditions all hold wins; a clause without conditions always holds. A condition is
// height<V, height>V, slope<V or slope>V. Cells no clause takes keep the world's default soil.
//   "snow:height>1200, grass:slope<0.15&height>20, sand:height<=20"... (<= and >= are allowed)
struct SoilRule {
  struct Condition {
    bool slope = false;     // else height
    bool greater = false;   // > / >=, else < / <=
    bool or_equal = false;
    double value = 0;
    bool holds(double height_m, double slope) const;
  };
  struct Clause {
    std::string soil;
    std::vector<Condition> conditions;
  };
  std::vector<Clause> clauses;

  // Fails with a one-line message naming the bad clause (unknown soil, bad condition).
  static Result<SoilRule> parse(std::string_view text);
  // The soil the rule gives a cell, or nullptr when no clause takes it.
  const std::string* soil_for(double height_m, double slope) const;
};

// The soil tile a rule gives one level-0 height tile, cells spacing_x_m by spacing_y_m (the
// world's; a cell's slope is its steeper triangle's gradient). Uniform tiles store no ids.
tdb::SoilTile soil_tile_from_rule(const SoilRule& rule, const tdb::HeightTile& heights, double spacing_x_m, double spacing_y_m,
                                  const std::string& default_soil);
// A tile of one soil.
tdb::SoilTile uniform_soil_tile(std::uint32_t cells_x, std::uint32_t cells_y, const std::string& soil);

// What a write of soil tiles did: the tiles written, and how many cells each soil got.
struct SoilWriteReport {
  std::uint64_t tiles_written = 0;
  std::map<std::string, std::uint64_t> cells_by_soil;
};
// Writes the soil tile `rule` gives every level-0 tile of the world (cells no clause takes get the
// world's default soil), a row of tiles a transaction, so an interrupted run keeps whole rows and
// a rerun writes the same tiles. Every height tile is read first: one that does not read fails the
// call before anything is written. progress(done, 2 x rows), if given, after each row read and
// each row written. Fails (writing nothing more) on an unknown default soil or a write the store
// refuses.
Result<SoilWriteReport> write_soil_from_rule(tdb::TerrainDb& db, const SoilRule& rule,
                                             const std::function<void(std::uint64_t, std::uint64_t)>& progress = {});
// Sets one level-0 tile of the world to one soil (a soil find_soil knows).
Result<SoilWriteReport> write_uniform_soil(tdb::TerrainDb& db, tdb::TileId id, const std::string& soil);

// Where a soil map's tiles come from when it does not read them itself: the decoded soil tile of
// a level-0 tile (nullptr: the world stores none there, the default soil holds), or an error
// (a damaged tile; a tile not loaded yet). The pointer need only live until the next call: the
// pager's soil layer (furrow/streaming/layer_loaders.h) is such a source.
using SoilTileSource = std::function<Result<const tdb::SoilTile*>(tdb::TileId id)>;

// Reads the soil under points from a world: level-0 soil tiles from a source (the pager), or
// decoded on demand from the world and kept in a small LRU; the world's default elsewhere. Not
// thread-safe: one per thread, like TerrainDb.
class SoilMap {
 public:
  // Reads tiles itself. Fails when the world's default soil, or a soil some tile names, is unknown.
  static Result<SoilMap> open(tdb::TerrainDb& db, std::size_t cached_tiles = 16);
  // Reads tiles from `source`. Fails when the world's default soil is unknown.
  static Result<SoilMap> over(const tdb::WorldMeta& meta, SoilTileSource source);
  // The soil under (x, y) [local m]; the default outside the world. Errors come from damaged
  // soil tiles (the message names the tile).
  Result<const SoilParams*> at(double x_m, double y_m);
  const SoilParams& default_soil() const { return soils_.at(default_name_); }
  // Soils met so far, by name.
  const std::map<std::string, SoilParams>& soils() const { return soils_; }

 private:
  struct Cached {
    tdb::TileId id;
    std::optional<tdb::SoilTile> tile;  // read by this map; empty: the tile has no soil tile
    const tdb::SoilTile* view = nullptr;  // or the source's (valid until the next source call)
    std::vector<const SoilParams*> palette;
    const tdb::SoilTile* get() const { return tile ? &*tile : view; }
  };
  SoilMap() = default;
  Result<const SoilParams*> resolve(const std::string& name);
  Result<Cached*> tile(tdb::TileId id);

  tdb::TerrainDb* db_ = nullptr;
  tdb::WorldMeta meta_;
  SoilTileSource source_;
  Cached from_source_;  // the last tile the source gave (its palette resolved)
  std::size_t capacity_ = 16;
  std::string default_name_;
  std::map<std::string, SoilParams> soils_;
  std::list<Cached> lru_;  // most recent first
};

}  // namespace furrow::terra

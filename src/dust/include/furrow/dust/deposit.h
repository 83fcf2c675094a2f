#pragma once
// Settled dust in the world: the `dust` layer (dust_tile.h), as drives add to it and readers see it.
//
// The surface: a cell's deposit of uniform thickness h = m / rho fills what is lowest first
// (MODEL.md 1.5.3: "it raises rut floors first"): it lies at a level L over the cell such that
// the volume between L and the tracked surface, where that is below L, is h times the cell's
// area. Where the cell has a rut, L stays below the undisturbed surface until the rut is full.
// Every reader of the surface uses raise_m() with the tracks' displacement: the drive's wheels,
// `furrow height`, `db export --with-tracks`.

#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <span>
#include <vector>

#include "furrow/dust/dust_tile.h"
#include "furrow/streaming/pager.h"
#include "furrow/terrain_db/layer_registry.h"
#include "furrow/terrain_db/result.h"
#include "furrow/terrain_db/tile_id.h"
#include "furrow/terrain_db/world.h"

namespace furrow::dust {

struct DustContent final : stream::LayerContent {
  DustTile tile;
  std::uint64_t bytes() const override { return sizeof(*this) + tile.grams_m2.size() * sizeof(float); }
};
// Dust tiles (level 0), wanted under the vehicles and where dust falls. A tile the world does not
// store is clean (zeros). Edits write tiles back through the pager's write-back; a drive with dust
// (DriveDust) also writes them right after each of the tracks' transactions.
std::unique_ptr<stream::LayerLoader> make_dust_loader();

// The level L of a cell's deposit over a surface whose displacement (tracks) at n sample points
// spread evenly over the cell is `displacement` [m]: the mean of max(0, L - d) is h.
double fill_level_m(std::span<const double> displacement, double thickness_m);

// The deposit as a drive adds to it: mass settles into pending cells, which are merged into the
// resident tile and handed to the pager (edit) every apply(); tiles not resident yet are asked for
// (requests()) and merged when they arrive, each apply's mass on its own and in order, so that the
// float sums are those of a tile that was resident at every apply (whenever the pager's worker
// loaded it). raise_m answers the surface's rise at a point from the resident tiles and the
// pending mass together.
class DepositLayer {
 public:
  // displacement(x, y): what tracks do to the surface there [m] (negative in a rut).
  DepositLayer(stream::Pager& pager, std::function<double(double, double)> displacement);

  void add(double x_m, double y_m, double grams, double density_kg_m3);
  // Merges pending mass into resident tiles (pager edits). Fails on a damaged dust tile.
  Status apply();
  // The dust tiles wanted now (with pending mass).
  void requests(std::vector<stream::LayerRequest>& out) const;
  // How much the deposit raises the surface at a point whose track displacement is tracks_m.
  double raise_m(double x_m, double y_m, double tracks_m);

  double grams_added() const { return grams_added_; }
  double grams_applied() const { return grams_applied_; }
  double grams_pending() const { return grams_added_ - grams_applied_ - grams_dropped_; }
  double grams_dropped() const { return grams_dropped_; }  // fell outside the world's level-0 tiles
  std::uint64_t tiles_edited() const { return tiles_edited_; }

 private:
  using Cells = std::map<std::uint64_t, double>;  // j * cells_x + i -> grams
  struct Pending {
    Cells cells;              // since the last apply
    std::vector<Cells> held;  // of the applies while the tile was not resident, oldest first
    double density_kg_m3 = 1400;
  };
  // At most this many applies held for a tile that does not arrive; beyond, the oldest two are
  // summed (the merge's float sums then depend on when the pager loads it).
  static constexpr std::size_t kMaxHeld = 64;
  double cell_thickness_m(tdb::TileId id, std::uint32_t i, std::uint32_t j);
  Status merge_held(tdb::TileId id, const DustContent& resident, Pending& p);

  stream::Pager& pager_;
  std::function<double(double, double)> displacement_;
  tdb::WorldMeta meta_;
  std::map<tdb::TileId, Pending> pending_;
  // Fill levels computed for (tile, cell) at a thickness, reused while the thickness holds.
  struct Fill {
    double thickness_m = -1, level_m = 0;
  };
  std::map<std::pair<tdb::TileId, std::uint64_t>, Fill> fills_;
  double grams_added_ = 0, grams_applied_ = 0, grams_dropped_ = 0;
  std::uint64_t tiles_edited_ = 0;
};

// The stored deposit's rise at a point of a world (reads its dust tile; 0 where it has none):
// what `furrow height` and `db export --with-tracks` add to the tracked surface.
class StoredDeposit {
 public:
  explicit StoredDeposit(tdb::TerrainDb& db) : db_(db) {}
  Result<double> raise_m(double x_m, double y_m, double tracks_m, const std::function<double(double, double)>& displacement);
  // The layer's tiles (empty when the world has no dust).
  Result<std::vector<tdb::TileId>> tiles();

 private:
  tdb::TerrainDb& db_;
  std::map<tdb::TileId, std::optional<DustTile>> cache_;
  std::map<std::pair<tdb::TileId, std::uint64_t>, double> levels_;  // each cell's fill level, found once
};

}  // namespace furrow::dust

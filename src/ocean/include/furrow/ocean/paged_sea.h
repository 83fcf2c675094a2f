#pragma once
// A world's sea, paged: the SeaMap (sea_map.h) of the ocean and coast tiles around the places a
// ship or a camera is, read through the pager (the ocean layer's loader, added when the pager
// does not page it) with the level-0 heights that give each tile's mean depth. Loading waits for
// the tiles (drain), so what a ship feels does not depend on how fast the disk is; it happens
// only when the centre moves into another tile.

#include <array>
#include <cstdint>

#include "furrow/ocean/sea_map.h"
#include "furrow/streaming/pager.h"

namespace furrow::ocean {

// The mean water depth over the wet samples of a height tile (sea level minus the surface), at
// least half a metre; 0.5 for a tile with no wet sample.
double mean_depth_m(const tdb::HeightTile& heights, double sea_level_m);

class PagedSea {
 public:
  // Adds the ocean loader to the pager on first use when it does not page the layer.
  PagedSea(stream::Pager& pager, std::uint64_t seed, int components);

  const SeaMap& sea() const { return sea_; }
  const tdb::WorldMeta& meta() const { return meta_; }
  double tile_width_m() const { return tile_w_; }
  double tile_height_m() const { return tile_h_; }
  bool inside(double x_m, double y_m) const;
  // Loads the (2 radius + 1)^2 level-0 tiles around (x, y) into the sea map when (x, y) lies in
  // another tile than at the last call. A tile the pager cannot read fails with kCorrupt.
  Status around(double x_m, double y_m, int radius_tiles);
  // Water depth at a point (sea level minus the finest level-0 surface), loading its tile if
  // it must.
  Result<double> depth(double x_m, double y_m);

 private:
  stream::Pager& pager_;
  tdb::WorldMeta meta_;
  tdb::LevelGrid grid_;
  double tile_w_, tile_h_;
  SeaMap sea_;
  std::array<std::int64_t, 2> centre_{-1000000, -1000000};
  int radius_ = -1;
};

}  // namespace furrow::ocean

#pragma once
// A small world of known shape for the vehicle and drive tests: 513 x 513 samples at 1 m (or
// spacing_m), height slope * x + 50 [m], complete with its pyramid.

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <vector>

#include "furrow/terrain_db/database.h"
#include "furrow/terrain_db/pyramid.h"

namespace furrow::test {

inline std::filesystem::path make_ramp_world(const std::filesystem::path& p, double slope, double spacing_m = 1.0) {
  tdb::WorldMeta m;
  m.width = m.height = 513;
  m.spacing_x_m = m.spacing_y_m = m.crs_spacing_x = m.crs_spacing_y = spacing_m;
  m.levels = tdb::count_levels(513, 513, 256);
  m.source = "ramp";
  auto db = tdb::TerrainDb::create(p, m);
  EXPECT_TRUE(db);
  const tdb::LevelGrid g = db->grid(0);
  std::vector<tdb::TileWrite> writes;
  for (std::uint32_t ty = 0; ty < g.tiles_y; ++ty)
    for (std::uint32_t tx = 0; tx < g.tiles_x; ++tx) {
      const std::uint32_t w = g.tile_width(tx), h = g.tile_height(ty);
      std::vector<std::int32_t> q(std::size_t{w} * h);
      for (std::uint32_t j = 0; j < h; ++j)
        for (std::uint32_t i = 0; i < w; ++i) q[std::size_t{j} * w + i] = static_cast<std::int32_t>(std::lround((slope * (g.tile_first(tx) + i) * spacing_m + 50) / 0.01));
      writes.push_back(*tdb::make_height_write(db->meta(), {0, tx, ty}, q, w, h));
    }
  EXPECT_TRUE(db->write_tiles(writes));
  EXPECT_TRUE(tdb::build_pyramid(*db));
  EXPECT_TRUE(db->set_complete(true));
  return p;
}

}  // namespace furrow::test

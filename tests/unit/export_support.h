#pragma once
// Every tracks tile of a world exports (tracks/tile_export.h): its surface, with positions exactly
// as a file holds them, is a height field with the tile's border, as 32-bit floats in the tile's
// frame (glTF; OBJ, PLY and STL without --world-origin) and as doubles placed in the world's CRS
// or frame (OBJ and PLY with it). The exporter checks the same before it writes.

#include <gtest/gtest.h>

#include <filesystem>
#include <string>
#include <utility>
#include <vector>

#include "furrow/terrain_db/database.h"
#include "furrow/tracks/tile_export.h"

namespace furrow::test {

inline ::testing::AssertionResult every_tracks_tile_exports(const std::filesystem::path& world, std::size_t* tiles = nullptr) {
  auto db = tdb::TerrainDb::open(world);
  if (!db) return ::testing::AssertionFailure() << world << ": " << db.error().message;
  std::vector<tdb::TileId> ids;
  auto listed = db->for_each_tile(tdb::Layer::kTracks, std::uint32_t{0}, [&](const tdb::TileInfo& info) -> Status {
    ids.push_back(info.id);
    return Status::Ok();
  });
  if (!listed) return ::testing::AssertionFailure() << listed.error().message;
  for (const tdb::TileId& id : ids) {
    auto s = tracks::read_tile_surface(*db, id);
    if (!s) return ::testing::AssertionFailure() << id.to_string() << ": " << s.error().message;
    if (!s->has_tracks) return ::testing::AssertionFailure() << id.to_string() << " has no tracks";
    for (auto [precision, placed] : {std::pair{tracks::MeshPrecision::kLocalFloat, false}, std::pair{tracks::MeshPrecision::kWorldDouble, true}})
      for (bool tracks_only : {false, true})
        if (auto st = tracks::check_as_held(*s, precision, placed, tracks_only); !st) return ::testing::AssertionFailure() << st.error().message;
  }
  if (tiles) *tiles = ids.size();
  if (ids.empty()) return ::testing::AssertionFailure() << world << " has no tracks tiles";
  return ::testing::AssertionSuccess();
}

}  // namespace furrow::test

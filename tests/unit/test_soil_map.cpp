// The soil map (terra::SoilMap, SoilRule): rules on height and slope, soil tiles, the world's
// default, and damaged or unknown soil tiles, on a world of known slope. The vehicles' tests
// show the wheels feeling it.

#include <gtest/gtest.h>

#include <filesystem>
#include <vector>

#include "furrow/terrain_db/database.h"
#include "furrow/terrain_db/verify.h"
#include "furrow/terramechanics/soil_map.h"
#include "ramp_world.h"
#include "test_support.h"

namespace furrow::terra {
namespace {

namespace fs = std::filesystem;

// The soil map: a rule on height writes soil tiles, the map answers per cell, a tile set to one
// soil overrides, the world's default covers tiles without soil tiles.
TEST(SoilMap, RuleTileAndDefaultAnswerPerCell) {
  test::TempDir dir;
  const fs::path world = test::make_ramp_world(dir / "ramp.furrow", 0.1);  // height 0.1 x + 50
  {
    auto db = tdb::TerrainDb::open(world, tdb::OpenMode::kReadWrite);
    ASSERT_TRUE(db);
    auto rule = SoilRule::parse("sand:height<60, snow:height>=70 & slope > 0.05, mud: slope<0.05");
    ASSERT_TRUE(rule) << rule.error().message;
    ASSERT_EQ(rule->clauses.size(), 3u);
    auto h = db->read_height({0, 0, 0});
    ASSERT_TRUE(h);
    const tdb::SoilTile t = soil_tile_from_rule(*rule, *h, 1.0, "grass");
    ASSERT_EQ(t.cells_x, 256u);
    EXPECT_EQ(t.soil_at(10, 5), "sand");    // height 51
    EXPECT_EQ(t.soil_at(150, 5), "grass");  // height 65: no clause (slope 0.1 is not < 0.05)
    EXPECT_EQ(t.soil_at(250, 5), "snow");   // height 75
    std::vector<tdb::TileWrite> w{{tdb::Layer::kSoil, {0, 0, 0}, tdb::TileKind::kTerrain, 0, 0, *tdb::encode_soil_tile(t), {}},
                                  {tdb::Layer::kSoil, {0, 1, 1}, tdb::TileKind::kTerrain, 0, 0,
                                   *tdb::encode_soil_tile(uniform_soil_tile(256, 256, "mud")), {}}};
    ASSERT_TRUE(db->write_tiles(w));
    ASSERT_TRUE(db->set_meta_value("default_soil", "snow"));
  }
  auto db = tdb::TerrainDb::open(world);
  ASSERT_TRUE(db);
  auto map = SoilMap::open(*db, 2);
  ASSERT_TRUE(map) << map.error().message;
  EXPECT_EQ((*map->at(10.5, 5.5))->name, "sand");
  EXPECT_EQ((*map->at(150.5, 5.5))->name, "grass");
  EXPECT_EQ((*map->at(300, 300))->name, "mud");   // the uniform tile
  EXPECT_EQ((*map->at(300, 100))->name, "snow");  // no soil tile: the world's default
  EXPECT_EQ((*map->at(-5, 100))->name, "snow");   // outside: the default
  EXPECT_EQ((*map->at(10.5, 5.5))->name, "sand"); // again, after the LRU of 2 dropped the tile
  // verify accepts the soil tiles.
  auto v = tdb::verify_world(world);
  ASSERT_TRUE(v);
  EXPECT_TRUE(v->ok) << (v->errors.empty() ? "" : v->errors.front());
}

TEST(SoilMap, RulesThatDoNotParseSayWhichClause) {
  for (const char* bad : {"", "lava", "sand:height", "sand:height=3", "sand:depth<3", "sand:height<x", "sand,,mud", "sand:height<nan"}) {
    auto r = SoilRule::parse(bad);
    EXPECT_FALSE(r) << bad;
    if (!r) {
      EXPECT_EQ(r.error().message.find('\n'), std::string::npos);
    }
  }
  auto wong = SoilRule::parse("snow (Sweden):height>1000,LETE sand");
  ASSERT_TRUE(wong) << wong.error().message;
  EXPECT_EQ(*wong->soil_for(1200, 0), "snow (Sweden)");
  EXPECT_EQ(*wong->soil_for(10, 0), "LETE sand");
}

TEST(SoilMap, DamagedOrUnknownSoilTilesAreErrorsNamingTheTile) {
  test::TempDir dir;
  const fs::path world = test::make_ramp_world(dir / "ramp.furrow", 0.1);
  {
    auto db = tdb::TerrainDb::open(world, tdb::OpenMode::kReadWrite);
    ASSERT_TRUE(db);
    auto blob = *tdb::encode_soil_tile(uniform_soil_tile(256, 256, "quicksand"));  // a name furrow does not know
    auto wrong_size = *tdb::encode_soil_tile(uniform_soil_tile(100, 256, "sand"));
    std::vector<tdb::TileWrite> w{{tdb::Layer::kSoil, {0, 0, 0}, tdb::TileKind::kTerrain, 0, 0, blob, {}},
                                  {tdb::Layer::kSoil, {0, 1, 0}, tdb::TileKind::kTerrain, 0, 0, wrong_size, {}}};
    ASSERT_TRUE(db->write_tiles(w));
  }
  auto db = tdb::TerrainDb::open(world);
  auto map = SoilMap::open(*db);
  ASSERT_TRUE(map);
  auto a = map->at(10, 10);
  ASSERT_FALSE(a);
  EXPECT_NE(a.error().message.find("0/0/0"), std::string::npos) << a.error().message;
  auto b = map->at(300, 10);
  ASSERT_FALSE(b);
  EXPECT_NE(b.error().message.find("0/1/0"), std::string::npos) << b.error().message;
  auto v = tdb::verify_world(world);
  ASSERT_TRUE(v);
  EXPECT_FALSE(v->ok);  // the wrong-sized tile (verify checks the format; names are the map's business)
}

}  // namespace
}  // namespace furrow::terra

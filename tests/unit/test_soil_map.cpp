// The soil map (terra::SoilMap, SoilRule): rules on height and slope, soil tiles, the world's
// default, and damaged or unknown soil tiles, on a world of known slope. The vehicles' tests
// show the wheels feeling it.

#include <gtest/gtest.h>

#include <filesystem>
#include <vector>

#include "furrow/terrain_db/database.h"
#include "furrow/terrain_db/height_codec.h"
#include "furrow/terrain_db/pyramid.h"
#include "furrow/terrain_db/verify.h"
#include "furrow/terramechanics/soil_map.h"
#include "ramp_world.h"
#include "test_support.h"

namespace furrow::terra {
namespace {

namespace fs = std::filesystem;

// The rule over a whole world, as `furrow db soil --rule` runs it: every level-0 tile gets the tile
// the rule gives its heights, each row in one transaction with progress after it, the cells
// counted per soil; and one tile set to one soil, with what a bad tile or soil gives.
TEST(SoilWrites, ARuleOverTheWorldIsEachTilesRuleAndOneTileIsOneSoil) {
  test::TempDir dir;
  const fs::path world = test::make_ramp_world(dir / "ramp.furrow", 0.1);  // height 0.1 x + 50
  auto db = tdb::TerrainDb::open(world, tdb::OpenMode::kReadWrite);
  ASSERT_TRUE(db);
  auto rule = SoilRule::parse("sand:height<60, snow:height>=70");
  ASSERT_TRUE(rule);
  std::vector<std::uint64_t> rows;
  auto r = write_soil_from_rule(*db, *rule, [&](std::uint64_t done, std::uint64_t total) {
    EXPECT_EQ(total, 2 * db->grid(0).tiles_y);  // the rows read, then the rows written
    rows.push_back(done);
  });
  ASSERT_TRUE(r) << r.error().message;
  const tdb::LevelGrid g = db->grid(0);
  EXPECT_EQ(rows, (std::vector<std::uint64_t>{1, 2, 3, 4}));
  EXPECT_EQ(r->tiles_written, std::uint64_t{g.tiles_x} * g.tiles_y);
  std::uint64_t all = 0;
  for (const auto& [soil, n] : r->cells_by_soil) all += n;
  EXPECT_EQ(all, 512u * 512u);
  // x < 100 m sand, 100-200 m the default (grass), 200 m and on snow; cells by their mean height.
  EXPECT_EQ(r->cells_by_soil.at("sand"), 100u * 512u);
  EXPECT_EQ(r->cells_by_soil.at("grass"), 100u * 512u);
  EXPECT_EQ(r->cells_by_soil.at("snow"), 312u * 512u);
  for (std::uint32_t ty = 0; ty < g.tiles_y; ++ty)
    for (std::uint32_t tx = 0; tx < g.tiles_x; ++tx) {
      auto blob = db->read_blob(tdb::Layer::kSoil, {0, tx, ty});
      ASSERT_TRUE(blob) << tx << "," << ty;
      auto stored = tdb::decode_soil_tile(*blob);
      ASSERT_TRUE(stored);
      const tdb::SoilTile want = soil_tile_from_rule(*rule, *db->read_height({0, tx, ty}), 1.0, 1.0, db->meta().default_soil);
      EXPECT_EQ(stored->palette, want.palette);
      EXPECT_EQ(stored->ids, want.ids);
    }
  // One tile, one soil.
  auto one = write_uniform_soil(*db, {0, 1, 0}, "mud");
  ASSERT_TRUE(one) << one.error().message;
  EXPECT_EQ(one->tiles_written, 1u);
  EXPECT_EQ(one->cells_by_soil.at("mud"), 256u * 256u);
  auto map = SoilMap::open(*db, 2);
  ASSERT_TRUE(map);
  EXPECT_EQ((*map->at(300.5, 10.5))->name, "mud");
  EXPECT_EQ((*map->at(10.5, 300.5))->name, "sand");
  for (tdb::TileId bad : {tdb::TileId{1, 0, 0}, tdb::TileId{0, 2, 0}, tdb::TileId{0, 0, 9}}) {
    auto e = write_uniform_soil(*db, bad, "mud");
    ASSERT_FALSE(e) << bad.to_string();
    EXPECT_NE(e.error().message.find("not a level-0 tile"), std::string::npos) << e.error().message;
  }
  EXPECT_FALSE(write_uniform_soil(*db, {0, 0, 0}, "quicksand"));
  // An unknown default soil refuses the rule before anything is written.
  ASSERT_TRUE(db->set_meta_value("default_soil", "quicksand"));
  auto before = db->read_blob(tdb::Layer::kSoil, {0, 0, 0});
  auto refused = write_soil_from_rule(*db, *SoilRule::parse("mud:height<55"));
  ASSERT_FALSE(refused);
  EXPECT_NE(refused.error().message.find("quicksand"), std::string::npos);
  EXPECT_EQ(*db->read_blob(tdb::Layer::kSoil, {0, 0, 0}), *before);
  // A height tile in the last row that does not read: refused before the first row is written
  // (rows are transactions; the rows before it were rewritten, a soil map of two rules).
  ASSERT_TRUE(db->set_meta_value("default_soil", "grass"));
  auto height = db->read_blob(tdb::Layer::kHeight, {0, 1, 1});
  auto info = db->tile_info(tdb::Layer::kHeight, {0, 1, 1});
  ASSERT_TRUE(height && info);
  ASSERT_GT(height->size(), tdb::kHeightHeaderBytes + 24);
  for (std::size_t k = tdb::kHeightHeaderBytes + 16; k < tdb::kHeightHeaderBytes + 24; ++k) (*height)[k] ^= 0xff;
  const tdb::TileWrite scribbled{tdb::Layer::kHeight, {0, 1, 1}, info->kind, info->min_m, info->max_m, *height, {}};
  ASSERT_TRUE(db->write_tiles({&scribbled, 1}));
  before = db->read_blob(tdb::Layer::kSoil, {0, 0, 0});
  auto damaged = write_soil_from_rule(*db, *SoilRule::parse("mud"));
  ASSERT_FALSE(damaged);
  EXPECT_NE(damaged.error().message.find("0/1/1"), std::string::npos) << damaged.error().message;
  EXPECT_NE(damaged.error().message.find("no soil written"), std::string::npos) << damaged.error().message;
  EXPECT_EQ(*db->read_blob(tdb::Layer::kSoil, {0, 0, 0}), *before) << "the first row was rewritten";
}

// Cells longer in x than in y: a cell's slope is its gradient in metres on each axis. A world of
// 2 m by 0.5 m cells rising 0.1 m a metre northward has slope 0.1 everywhere (with the x spacing
// used for y it would read 0.025).
TEST(SoilWrites, SlopeUsesEachAxissSpacing) {
  test::TempDir dir;
  tdb::WorldMeta m;
  m.width = m.height = 257;
  m.spacing_x_m = m.crs_spacing_x = 2.0;
  m.spacing_y_m = m.crs_spacing_y = 0.5;
  m.levels = tdb::count_levels(257, 257, 256);
  m.source = "north ramp";
  auto db = tdb::TerrainDb::create(dir / "north.furrow", m);
  ASSERT_TRUE(db);
  std::vector<std::int32_t> q(257 * 257);
  for (std::uint32_t j = 0; j < 257; ++j)
    for (std::uint32_t i = 0; i < 257; ++i) q[j * 257 + i] = static_cast<std::int32_t>(std::lround((0.1 * j * 0.5 + 50) / 0.01));
  ASSERT_TRUE(db->write_tiles(std::vector<tdb::TileWrite>{*tdb::make_height_write(db->meta(), {0, 0, 0}, q, 257, 257)}));
  ASSERT_TRUE(tdb::build_pyramid(*db));
  auto r = write_soil_from_rule(*db, *SoilRule::parse("sand:slope>0.08, mud:slope<0.04"));
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_EQ(r->cells_by_soil.size(), 1u);
  EXPECT_EQ(r->cells_by_soil.count("sand"), 1u) << "slope read with one spacing for both axes";
  // The tile alone, with the spacings given right and (the mistake guarded against) as one.
  const tdb::HeightTile h = *db->read_height({0, 0, 0});
  const SoilRule rule = *SoilRule::parse("sand:slope>0.08, mud:slope<0.04");
  EXPECT_EQ(soil_tile_from_rule(rule, h, 2.0, 0.5, "grass").palette, std::vector<std::string>{"sand"});
  EXPECT_EQ(soil_tile_from_rule(rule, h, 2.0, 2.0, "grass").palette, std::vector<std::string>{"mud"});
}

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
    const tdb::SoilTile t = soil_tile_from_rule(*rule, *h, 1.0, 1.0, "grass");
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
  // What is wrong, said plainly: a missing number, a word where a number goes.
  EXPECT_NE(SoilRule::parse("sand:height<").error().message.find("a number must follow"), std::string::npos);
  EXPECT_NE(SoilRule::parse("sand:height<x").error().message.find("'x' is not a finite number"), std::string::npos);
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

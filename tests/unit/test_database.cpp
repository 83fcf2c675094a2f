// terrain-db: metadata round trip, refusal of foreign and future files, transactions under
// concurrent readers, crash safety under SIGKILL, and golden files of format version 1.

#include <gtest/gtest.h>

#include "test_support.h"
#include <signal.h>
#include <sqlite3.h>
#include <sys/wait.h>
#include <unistd.h>
#include <zlib.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <limits>
#include <filesystem>
#include <fstream>
#include <random>
#include <thread>

#include "furrow/terrain_db/database.h"
#include "furrow/terrain_db/pipeline.h"
#include "furrow/terrain_db/format.h"
#include "furrow/terrain_db/envelope.h"
#include "furrow/terrain_db/grid_layers.h"
#include "furrow/terrain_db/pyramid.h"
#include "furrow/terrain_db/verify.h"

namespace furrow::tdb {
namespace {

namespace fs = std::filesystem;

using furrow::test::TempDir;

WorldMeta small_meta(std::uint32_t w = 600, std::uint32_t h = 400) {
  WorldMeta m;
  m.width = w;
  m.height = h;
  m.spacing_x_m = m.spacing_y_m = 2.0;
  m.crs_spacing_x = m.crs_spacing_y = 2.0;
  m.levels = count_levels(w, h, m.tile_size);
  m.source = "test";
  return m;
}

// Heights of a plane, h = a x + b y + c [m], in quanta: exact for the interpolation checks.
std::int32_t plane_q(const WorldMeta& m, std::uint32_t i, std::uint32_t j) {
  const double x = i * m.spacing_x_m, y = j * m.spacing_y_m;
  return static_cast<std::int32_t>(std::lround((0.05 * x - 0.02 * y + 3.0) / m.quantum_m));
}

// Writes a complete world (level 0 by hand, then the pyramid); heights from `sample_q`.
using SampleQ = std::int32_t (*)(const WorldMeta&, std::uint32_t, std::uint32_t);
TerrainDb make_plane_world(const fs::path& path, const WorldMeta& m, SampleQ sample_q = plane_q) {
  auto db = TerrainDb::create(path, m);
  EXPECT_TRUE(db) << (db ? "" : db.error().message);
  const LevelGrid g = db->grid(0);
  std::vector<TileWrite> writes;
  for (std::uint32_t y = 0; y < g.tiles_y; ++y)
    for (std::uint32_t x = 0; x < g.tiles_x; ++x) {
      const std::uint32_t w = g.tile_width(x), h = g.tile_height(y);
      std::vector<std::int32_t> q(std::size_t{w} * h);
      for (std::uint32_t j = 0; j < h; ++j)
        for (std::uint32_t i = 0; i < w; ++i) q[std::size_t{j} * w + i] = sample_q(m, g.tile_first(x) + i, g.tile_first(y) + j);
      auto tw = make_height_write(db->meta(), {0, x, y}, q, w, h);
      EXPECT_TRUE(tw);
      writes.push_back(std::move(*tw));
    }
  EXPECT_TRUE(db->write_tiles(writes));
  EXPECT_TRUE(build_pyramid(*db));
  EXPECT_TRUE(db->set_complete(true));
  return std::move(*db);
}

TEST(TileIdTest, ParentChildrenNeighboursHash) {
  constexpr TileId id{2, 5, 7};
  static_assert(id.parent() == TileId{3, 2, 3});
  for (const TileId c : id.children()) EXPECT_EQ(c.parent(), id);
  EXPECT_EQ(id.neighbour(-1, 1), (TileId{2, 4, 8}));
  EXPECT_EQ(id.to_string(), "2/5/7");
  std::hash<TileId> h;
  EXPECT_NE(h(TileId{0, 1, 2}), h(TileId{0, 2, 1}));
  EXPECT_NE(h(TileId{1, 1, 2}), h(TileId{0, 1, 2}));
}

TEST(WorldGrid, LevelsAndTileSizes) {
  struct Case { std::uint32_t size, levels; };
  for (const Case c : {Case{2, 1}, Case{257, 1}, Case{258, 2}, Case{513, 2}, Case{514, 2}, Case{515, 3}, Case{16385, 7}, Case{65537, 9},
                       Case{131073, 10}})
    EXPECT_EQ(count_levels(c.size, c.size, 256), c.levels) << c.size;
  WorldMeta m = small_meta(600, 400);
  const LevelGrid g0 = level_grid(m, 0);
  EXPECT_EQ(g0.tiles_x, 3u);  // 599 intervals: 256 + 256 + 87
  EXPECT_EQ(g0.tiles_y, 2u);  // 399 intervals: 256 + 143
  EXPECT_EQ(g0.tile_width(2), 88u);
  EXPECT_EQ(g0.tile_height(1), 144u);
  const LevelGrid g1 = level_grid(m, 1);
  EXPECT_EQ(g1.width, 300u);
  EXPECT_EQ(g1.height, 200u);
  EXPECT_EQ(g1.tiles_x, 2u);
  EXPECT_EQ(g1.tiles_y, 1u);
}

// The tile at a point: the cell at the level's spacing on each axis (cells 1 x 2 m here, so a
// reader using the x spacing for y would get the wrong row), its tile by integer division (the
// cell always lies in it), clamped to the world's tiles with `inside` false beyond them.
TEST(WorldGrid, TheTileAtAPointUsesEachAxissSpacing) {
  WorldMeta m = small_meta(600, 400);
  m.spacing_x_m = 1.0;
  m.spacing_y_m = 2.0;
  TileAtPoint p = tile_at(m, 0, 300.5, 300.5);
  EXPECT_TRUE(p.inside);
  EXPECT_EQ(p.id, (TileId{0, 1, 0}));  // row 150 of tile row 0 (x spacing for y: 300 -> tile row 1)
  EXPECT_EQ(p.i, 300);
  EXPECT_EQ(p.j, 150);
  EXPECT_EQ(tile_at(m, 0, 256.0, 512.0).id, (TileId{0, 1, 1}));     // on a tile's south-west corner: that tile
  EXPECT_EQ(tile_at(m, 0, 255.999, 511.999).id, (TileId{0, 0, 0}));
  EXPECT_EQ(tile_at(m, 1, 512.0, 1023.0).id, (TileId{1, 1, 0}));    // level 1: cells of 2 x 4 m
  for (const auto& [x, y] : {std::pair{-0.5, 10.0}, std::pair{10.0, -1e-9}, std::pair{800.0, 10.0}, std::pair{10.0, 1e6}}) {
    p = tile_at(m, 0, x, y);
    EXPECT_FALSE(p.inside) << x << "," << y;
    EXPECT_LT(p.id.x, 3u);
    EXPECT_LT(p.id.y, 2u);
  }
  EXPECT_EQ(tile_at(m, 0, -0.5, 10.0).id, (TileId{0, 0, 0}));
  EXPECT_EQ(tile_at(m, 0, 800.0, 10.0).id, (TileId{0, 2, 0}));  // the last column
  EXPECT_FALSE(tile_at(m, 0, std::nan(""), 1.0).inside);
  EXPECT_FALSE(tile_at(m, 0, 1.0, std::numeric_limits<double>::infinity()).inside);
  // The cell is always in its tile, wherever the point falls between doubles.
  for (double x = 255.9999999; x < 256.0000001; x += 1e-8) {
    p = tile_at(m, 0, x, 1.0);
    EXPECT_EQ(p.i / 256, std::int64_t{p.id.x}) << x;
  }
}

TEST(WorldGrid, ValidateRejectsAbsurdWorlds) {
  WorldMeta m = small_meta();
  EXPECT_TRUE(validate(m));
  auto bad = [&](auto mutate) { WorldMeta b = m; mutate(b); return !validate(b).ok(); };
  EXPECT_TRUE(bad([](WorldMeta& b) { b.width = 1000000; }));
  EXPECT_TRUE(bad([](WorldMeta& b) { b.width = 1; }));
  EXPECT_TRUE(bad([](WorldMeta& b) { b.spacing_x_m = -1; }));
  EXPECT_TRUE(bad([](WorldMeta& b) { b.spacing_y_m = std::nan(""); }));
  EXPECT_TRUE(bad([](WorldMeta& b) { b.quantum_m = 0; }));
  EXPECT_TRUE(bad([](WorldMeta& b) { b.tile_size = 100; }));
  EXPECT_TRUE(bad([](WorldMeta& b) { b.levels = 7; }));
  EXPECT_TRUE(bad([](WorldMeta& b) { b.sea_level_m = INFINITY; }));
}

TEST(Classify, Kinds) {
  EXPECT_EQ(classify(0.5, 10, 0), TileKind::kTerrain);
  EXPECT_EQ(classify(-5, 0, 0), TileKind::kOcean);
  EXPECT_EQ(classify(-5, 3, 0), TileKind::kCoast);
  std::optional<TileKind> kids[4] = {TileKind::kTerrain, TileKind::kOcean, std::nullopt, std::nullopt};
  EXPECT_EQ(combine_kinds(kids), TileKind::kCoast);
  std::optional<TileKind> land[2] = {TileKind::kTerrain, TileKind::kTerrain};
  EXPECT_EQ(combine_kinds(land), TileKind::kTerrain);
}

TEST(Database, MetadataRoundTrip) {
  TempDir dir;
  WorldMeta m = small_meta();
  m.crs_wkt = "LOCAL_CS[\"test\"]";
  m.origin_x = 500000.5;
  m.origin_y = -42.25;
  m.sea_level_m = 1.5;
  m.default_soil = "sand";
  m.predictor = Predictor::kRow;
  { ASSERT_TRUE(TerrainDb::create(dir / "w.furrow", m)); }
  auto db = TerrainDb::open(dir / "w.furrow");
  ASSERT_TRUE(db) << db.error().message;
  const WorldMeta& r = db->meta();
  EXPECT_EQ(r.format_version, format::kVersion);
  EXPECT_EQ(r.width, m.width);
  EXPECT_EQ(r.height, m.height);
  EXPECT_EQ(r.origin_x, m.origin_x);
  EXPECT_EQ(r.origin_y, m.origin_y);
  EXPECT_EQ(r.crs_wkt, m.crs_wkt);
  EXPECT_EQ(r.sea_level_m, m.sea_level_m);
  EXPECT_EQ(r.default_soil, "sand");
  EXPECT_EQ(r.predictor, Predictor::kRow);
  EXPECT_FALSE(r.complete);
}

// The default soil and the source change after creation and meta() follows at once; the world's
// shape does not change (a width stored as text would leave a world that no longer opens); other
// keys are the caller's.
TEST(Database, OnlyTheMutableMetadataChangesAfterCreation) {
  TempDir dir;
  { ASSERT_TRUE(TerrainDb::create(dir / "w.furrow", small_meta())); }
  {
    auto db = TerrainDb::open(dir / "w.furrow", OpenMode::kReadWrite);
    ASSERT_TRUE(db);
    ASSERT_TRUE(db->set_meta_value("default_soil", "snow"));
    EXPECT_EQ(db->meta().default_soil, "snow");
    ASSERT_TRUE(db->set_meta_value("source", "survey 2026"));
    EXPECT_EQ(db->meta().source, "survey 2026");
    for (const char* fixed : {"width", "spacing_x_m", "crs_wkt", "format_version", "quantum_m", "complete"}) {
      const Status st = db->set_meta_value(fixed, "abc");
      ASSERT_FALSE(st) << fixed;
      EXPECT_EQ(st.error().code, ErrorCode::kInvalidArgument);
      EXPECT_NE(st.error().message.find(fixed), std::string::npos) << st.error().message;
    }
    ASSERT_TRUE(db->set_meta_value("survey_note", "flown 2026-12"));
  }
  auto db = TerrainDb::open(dir / "w.furrow");
  ASSERT_TRUE(db) << db.error().message;
  EXPECT_EQ(db->meta().default_soil, "snow");
  EXPECT_EQ(db->meta().source, "survey 2026");
  EXPECT_EQ(db->meta().width, small_meta().width);
  auto note = db->meta_value("survey_note");
  ASSERT_TRUE(note);
  EXPECT_EQ(note->value_or(""), "flown 2026-12");
}

// Thread counts: 0 is every core; past kMaxThreads the jobs run on kMaxThreads (a count the
// system refuses aborted the program).
TEST(Pipeline, ThreadCountsAreBounded) {
  EXPECT_EQ(resolve_threads(0), default_threads());
  EXPECT_EQ(resolve_threads(3), 3u);
  EXPECT_EQ(resolve_threads(99999), kMaxThreads);
}

TEST(Database, CreateDoesNotReplaceAnExistingWorldUnlessAsked) {
  TempDir dir;
  { make_plane_world(dir / "w.furrow", small_meta()); }
  auto again = TerrainDb::create(dir / "w.furrow", small_meta());
  ASSERT_FALSE(again);
  EXPECT_NE(again.error().message.find("already exists"), std::string::npos);
  auto report = verify_world(dir / "w.furrow");
  ASSERT_TRUE(report);
  EXPECT_TRUE(report->ok);
  EXPECT_TRUE(TerrainDb::create(dir / "w.furrow", small_meta(300, 300), CreateOptions{true}));
}

// New worlds have 16 KiB pages (a height tile's blob in one leaf cell and one overflow page);
// a world of 4 KiB pages, as they were made before, opens, verifies and reads the same.
TEST(Database, NewWorldsHave16KiBPagesAndOlderPageSizesRead) {
  TempDir dir;
  { make_plane_world(dir / "w.furrow", small_meta()); }
  const auto page_size = [](const fs::path& path) {
    sqlite3* raw = nullptr;
    int size = -1;
    if (sqlite3_open(path.c_str(), &raw) == SQLITE_OK)
      sqlite3_exec(raw, "PRAGMA page_size", [](void* out, int, char** v, char**) { *static_cast<int*>(out) = std::atoi(v[0]); return 0; }, &size, nullptr);
    sqlite3_close(raw);
    return size;
  };
  EXPECT_EQ(page_size(dir / "w.furrow"), format::kNewWorldPageSize);
  fs::copy_file(dir / "w.furrow", dir / "old.furrow");
  {
    sqlite3* raw = nullptr;
    ASSERT_EQ(sqlite3_open((dir / "old.furrow").c_str(), &raw), SQLITE_OK);
    ASSERT_EQ(sqlite3_exec(raw, "PRAGMA journal_mode=DELETE; PRAGMA page_size=4096; VACUUM; PRAGMA journal_mode=WAL", nullptr, nullptr, nullptr), SQLITE_OK);
    sqlite3_close(raw);
  }
  ASSERT_EQ(page_size(dir / "old.furrow"), 4096);
  auto report = verify_world(dir / "old.furrow");
  ASSERT_TRUE(report) << report.error().message;
  EXPECT_TRUE(report->ok);
  auto a = TerrainDb::open(dir / "w.furrow");
  auto b = TerrainDb::open(dir / "old.furrow");
  ASSERT_TRUE(a && b);
  for (const auto& [x, y] : {std::pair{10.5, 20.25}, std::pair{333.0, 101.0}, std::pair{590.0, 390.0}})
    EXPECT_EQ(*a->height_at(x, y), *b->height_at(x, y));
}

TEST(Database, RefusesWhatItCannotRead) {
  TempDir dir;
  auto missing = TerrainDb::open(dir / "nope.furrow");
  ASSERT_FALSE(missing);
  EXPECT_EQ(missing.error().code, ErrorCode::kNotFound);

  std::ofstream(dir / "text.furrow") << "this is not a database at all, just some text that is long enough\n";
  auto text = TerrainDb::open(dir / "text.furrow");
  ASSERT_FALSE(text);
  EXPECT_NE(text.error().message.find("not a furrow world"), std::string::npos) << text.error().message;

  sqlite3* raw = nullptr;
  ASSERT_EQ(sqlite3_open((dir / "other.sqlite").c_str(), &raw), SQLITE_OK);
  sqlite3_exec(raw, "CREATE TABLE t(a); INSERT INTO t VALUES(1);", nullptr, nullptr, nullptr);
  sqlite3_close(raw);
  auto other = TerrainDb::open(dir / "other.sqlite");
  ASSERT_FALSE(other);
  EXPECT_NE(other.error().message.find("not a furrow world"), std::string::npos);

  { make_plane_world(dir / "future.furrow", small_meta()); }
  ASSERT_EQ(sqlite3_open((dir / "future.furrow").c_str(), &raw), SQLITE_OK);
  sqlite3_exec(raw, "PRAGMA user_version=2", nullptr, nullptr, nullptr);
  sqlite3_close(raw);
  auto future = TerrainDb::open(dir / "future.furrow");
  ASSERT_FALSE(future);
  EXPECT_EQ(future.error().code, ErrorCode::kUnsupported);
  EXPECT_NE(future.error().message.find("format version 2"), std::string::npos) << future.error().message;

  { make_plane_world(dir / "meta.furrow", small_meta()); }
  ASSERT_EQ(sqlite3_open((dir / "meta.furrow").c_str(), &raw), SQLITE_OK);
  sqlite3_exec(raw, "UPDATE meta SET value=-3 WHERE key='spacing_x_m'", nullptr, nullptr, nullptr);
  sqlite3_close(raw);
  auto bad_meta = TerrainDb::open(dir / "meta.furrow");
  ASSERT_FALSE(bad_meta);
  EXPECT_EQ(bad_meta.error().code, ErrorCode::kCorrupt);

  // A key stored as the wrong type is named with what it holds; a key gone is said to be missing.
  const std::pair<const char*, const char*> damaged[] = {
      {"UPDATE meta SET value='99' WHERE key='format_version'", "metadata key 'format_version' is '99' (text), not an integer"},
      {"UPDATE meta SET value=2.5 WHERE key='tile_size'", "metadata key 'tile_size' is 2.5, not an integer"},
      {"UPDATE meta SET value='wide' WHERE key='spacing_y_m'", "metadata key 'spacing_y_m' is 'wide' (text), not a number"},
      {"UPDATE meta SET value=7 WHERE key='default_soil'", "metadata key 'default_soil' is 7, not text"},
      {"DELETE FROM meta WHERE key='levels'", "metadata key 'levels' is missing"},
  };
  for (const auto& [sql, said] : damaged) {
    { make_plane_world(dir / "typed.furrow", small_meta()); }
    ASSERT_EQ(sqlite3_open((dir / "typed.furrow").c_str(), &raw), SQLITE_OK);
    ASSERT_EQ(sqlite3_exec(raw, sql, nullptr, nullptr, nullptr), SQLITE_OK) << sql;
    sqlite3_close(raw);
    auto typed = TerrainDb::open(dir / "typed.furrow");
    ASSERT_FALSE(typed) << sql;
    EXPECT_EQ(typed.error().code, ErrorCode::kCorrupt) << sql;
    EXPECT_NE(typed.error().message.find(said), std::string::npos) << typed.error().message;
    fs::remove(dir / "typed.furrow");
  }
}

TEST(Database, TruncatedFilesFailCleanly) {
  TempDir dir;
  { make_plane_world(dir / "w.furrow", small_meta()); }
  const auto full = fs::file_size(dir / "w.furrow");
  constexpr auto page = static_cast<std::uintmax_t>(format::kNewWorldPageSize);  // whole pages cut, and parts of pages
  for (const std::uintmax_t keep : {std::uintmax_t{0}, std::uintmax_t{50}, std::uintmax_t{100}, std::uintmax_t{4096}, page,
                                    full / 3, full / 2, full - page, full - 4096}) {
    const fs::path p = dir / ("cut" + std::to_string(keep) + ".furrow");
    fs::copy_file(dir / "w.furrow", p);
    fs::resize_file(p, keep);
    auto report = verify_world(p);
    // Either the file does not open, or verify reports problems; never a crash or an ok.
    if (report) {
      EXPECT_FALSE(report->ok) << "truncated to " << keep << " bytes verified ok";
    }
  }
}

TEST(Database, HeightAtInterpolatesOnTriangles) {
  TempDir dir;
  const WorldMeta m = small_meta(600, 400);
  auto db = make_plane_world(dir / "w.furrow", m);
  constexpr double kTolerance_m = 0.011;  // one quantum plus rounding
  std::mt19937 rng(1);
  std::uniform_real_distribution<double> ux(0, (m.width - 1) * m.spacing_x_m), uy(0, (m.height - 1) * m.spacing_y_m);
  for (int k = 0; k < 2000; ++k) {
    const double x = ux(rng), y = uy(rng);
    auto h = db.height_at(x, y);
    ASSERT_TRUE(h) << h.error().message;
    EXPECT_NEAR(*h, 0.05 * x - 0.02 * y + 3.0, kTolerance_m) << x << "," << y;
  }
  // The far corner and points outside.
  EXPECT_TRUE(db.height_at((m.width - 1) * m.spacing_x_m, (m.height - 1) * m.spacing_y_m));
  EXPECT_FALSE(db.height_at(-0.1, 5));
  EXPECT_FALSE(db.height_at(5, (m.height - 1) * m.spacing_y_m + 0.1));
  EXPECT_FALSE(db.height_at(std::nan(""), 5));
}

TEST(Database, PyramidSamplesCoincideWithFineSamples) {
  TempDir dir;
  const WorldMeta m = small_meta(1100, 700);
  auto db = make_plane_world(dir / "w.furrow", m);
  for (std::uint32_t level = 1; level < m.levels; ++level) {
    const LevelGrid g = db.grid(level);
    for (std::uint32_t y = 0; y < g.tiles_y; ++y)
      for (std::uint32_t x = 0; x < g.tiles_x; ++x) {
        auto t = db.read_height({level, x, y});
        ASSERT_TRUE(t) << t.error().message;
        const std::uint32_t step = 1u << level;
        for (std::uint32_t j = 0; j < t->height; j += 7)
          for (std::uint32_t i = 0; i < t->width; i += 7)
            ASSERT_EQ(t->q[std::size_t{j} * t->width + i],
                      plane_q(m, (g.tile_first(x) + i) * step, (g.tile_first(y) + j) * step));
      }
  }
  auto report = verify_world(dir / "w.furrow");
  ASSERT_TRUE(report);
  EXPECT_TRUE(report->ok) << (report->errors.empty() ? "" : report->errors.front());
  EXPECT_EQ(report->tiles_checked, 15u + 6u + 2u + 1u);
}

TEST(Database, VerifyNamesEachBadTile) {
  TempDir dir;
  const WorldMeta m = small_meta(600, 400);
  { make_plane_world(dir / "w.furrow", m); }
  {
    auto db = TerrainDb::open(dir / "w.furrow", OpenMode::kReadWrite);
    ASSERT_TRUE(db);
    auto blob = db->read_blob(Layer::kHeight, {0, 1, 1});
    ASSERT_TRUE(blob);
    (*blob)[blob->size() / 2] ^= 0xff;  // payload damage
    auto info = db->tile_info(Layer::kHeight, {0, 1, 1});
    TileWrite w{Layer::kHeight, {0, 1, 1}, info->kind, info->min_m, info->max_m, *blob, {}};
    // A tile whose index row lies about its kind, and a pyramid tile that disagrees with level 0.
    auto good = db->read_blob(Layer::kHeight, {0, 2, 0});
    auto ginfo = db->tile_info(Layer::kHeight, {0, 2, 0});
    TileWrite lie{Layer::kHeight, {0, 2, 0}, TileKind::kOcean, ginfo->min_m, ginfo->max_m, *good, {}};
    std::vector<std::int32_t> q(257 * 200, 1234);
    auto coarse = make_height_write(db->meta(), {1, 0, 0}, q, 257, 200);
    ASSERT_TRUE(coarse);
    std::vector<TileWrite> writes = {w, lie, *coarse};
    ASSERT_TRUE(db->write_tiles(writes));
  }
  auto report = verify_world(dir / "w.furrow");
  ASSERT_TRUE(report);
  EXPECT_FALSE(report->ok);
  auto has = [&](const std::string& s) {
    return std::any_of(report->errors.begin(), report->errors.end(), [&](const std::string& e) { return e.find(s) != std::string::npos; });
  };
  EXPECT_TRUE(has("height tile 0/1/1")) << testing::PrintToString(report->errors);
  EXPECT_TRUE(has("height tile 0/2/0: kind ocean")) << testing::PrintToString(report->errors);
  EXPECT_TRUE(has("height tile 1/0/0")) << testing::PrintToString(report->errors);
  EXPECT_FALSE(has("tile 0/0/0")) << testing::PrintToString(report->errors);
}

// Readers in other threads see whole transactions only, while one writer replaces tiles.
TEST(Database, ReadersSeeWholeTransactionsWhileOneWriterWrites) {
  constexpr std::int32_t kGenBase = 1000000;
  TempDir dir;
  const WorldMeta m = small_meta(600, 400);
  { make_plane_world(dir / "w.furrow", m); }
  std::atomic<bool> done{false};
  std::atomic<std::uint64_t> reads{0};
  std::atomic<int> failures{0};
  auto reader = [&] {
    auto db = TerrainDb::open(dir / "w.furrow");
    if (!db) { ++failures; return; }
    // Each tile read decodes whole (its checksums pass) and its generation never goes back.
    std::int32_t last_seen[3] = {0, 0, 0};
    while (!done) {
      for (std::uint32_t x = 0; x < 3; ++x) {
        auto t = db->read_height({0, x, 0});
        if (!t) { ++failures; return; }
        const std::int32_t gen = t->q[0] >= kGenBase ? t->q[0] - kGenBase : 0;  // 0: the original plane
        if (gen < last_seen[x]) ++failures;
        last_seen[x] = std::max(last_seen[x], gen);
        if (t->min_q != t->max_q && gen != 0) ++failures;  // a generation tile is constant
        ++reads;
      }
    }
  };
  std::thread r1(reader), r2(reader);
  {
    auto db = TerrainDb::open(dir / "w.furrow", OpenMode::kReadWrite);
    ASSERT_TRUE(db);
    const LevelGrid g = db->grid(0);
    for (int gen = 1; gen <= 40; ++gen) {
      std::vector<TileWrite> writes;
      for (std::uint32_t x = 0; x < g.tiles_x; ++x) {
        std::vector<std::int32_t> q(std::size_t{g.tile_width(x)} * g.tile_height(0), kGenBase + gen);
        auto tw = make_height_write(db->meta(), {0, x, 0}, q, g.tile_width(x), g.tile_height(0));
        writes.push_back(std::move(*tw));
      }
      ASSERT_TRUE(db->write_tiles(writes));
    }
  }
  done = true;
  r1.join();
  r2.join();
  EXPECT_EQ(failures.load(), 0);
  EXPECT_GT(reads.load(), 0u);
}

// A read batch sees one snapshot: another handle's commit is seen after the batch ends, not in
// it; a write or metadata change on the batch's own handle ends it first (and commits at once,
// even when the batch's snapshot had grown stale); a begin in a batch and a stray end are
// harmless; a handle that never batches sees each commit at once.
TEST(Database, AReadBatchSeesOneSnapshotUntilItEnds) {
  TempDir dir;
  const WorldMeta m = small_meta(600, 400);
  { make_plane_world(dir / "w.furrow", m); }
  auto reader = TerrainDb::open(dir / "w.furrow");
  auto writer = TerrainDb::open(dir / "w.furrow", OpenMode::kReadWrite);
  ASSERT_TRUE(reader && writer);
  const TileId id{0, 1, 0};
  const LevelGrid g = writer->grid(0);
  auto constant = [&](std::int32_t v) {
    std::vector<std::int32_t> q(std::size_t{g.tile_width(id.x)} * g.tile_height(id.y), v);
    auto tw = make_height_write(writer->meta(), id, q, g.tile_width(id.x), g.tile_height(id.y));
    EXPECT_TRUE(tw);
    return std::vector<TileWrite>{std::move(*tw)};
  };
  const std::int32_t original = reader->read_height(id)->q[0];

  ASSERT_TRUE(reader->begin_read_batch());
  ASSERT_TRUE(reader->begin_read_batch());  // nested: the same batch
  EXPECT_EQ(reader->read_height(id)->q[0], original);
  ASSERT_TRUE(writer->write_tiles(constant(111)));
  EXPECT_EQ(reader->read_height(id)->q[0], original) << "a batch reads the snapshot it began with";
  EXPECT_EQ(reader->read_height({0, 0, 0})->q[0], plane_q(m, 0, 0));  // and the rest of the world too
  reader->end_read_batch();
  EXPECT_EQ(reader->read_height(id)->q[0], 111) << "after the batch, the commit";
  reader->end_read_batch();  // no batch: nothing

  // Without a batch each read sees the last commit.
  ASSERT_TRUE(writer->write_tiles(constant(222)));
  EXPECT_EQ(reader->read_height(id)->q[0], 222);

  // A write on the batch's own handle ends the batch first, and its reads then see it.
  ASSERT_TRUE(writer->begin_read_batch());
  EXPECT_EQ(writer->read_height(id)->q[0], 222);
  auto third = TerrainDb::open(dir / "w.furrow", OpenMode::kReadWrite);
  ASSERT_TRUE(third);
  {
    std::vector<std::int32_t> q(std::size_t{g.tile_width(id.x)} * g.tile_height(id.y), 333);
    auto tw = make_height_write(third->meta(), id, q, g.tile_width(id.x), g.tile_height(id.y));
    ASSERT_TRUE(third->write_tiles(std::vector<TileWrite>{std::move(*tw)}));
  }
  ASSERT_TRUE(writer->write_tiles(constant(444))) << "a write after another handle's commit, in a batch";
  EXPECT_EQ(writer->read_height(id)->q[0], 444);
  ASSERT_TRUE(writer->begin_read_batch());
  EXPECT_EQ(writer->read_height(id)->q[0], 444);
  {  // another commit: the batch's snapshot is stale, and a write in it would fail (SQLITE_BUSY_SNAPSHOT)
    std::vector<std::int32_t> q(std::size_t{g.tile_width(id.x)} * g.tile_height(id.y), 555);
    auto tw = make_height_write(third->meta(), id, q, g.tile_width(id.x), g.tile_height(id.y));
    ASSERT_TRUE(tw);
    ASSERT_TRUE(third->write_tiles(std::vector<TileWrite>{std::move(*tw)}));
  }
  ASSERT_TRUE(writer->set_meta_value("note", "in a batch")) << "a metadata change ends the batch too";
  EXPECT_EQ(*reader->meta_value("note"), std::optional<std::string>("in a batch")) << "committed at once";
  EXPECT_EQ(writer->read_height(id)->q[0], 555) << "the batch ended: the last commit";
  writer->end_read_batch();  // no batch: nothing
  EXPECT_EQ(reader->read_height(id)->q[0], 555);
  EXPECT_TRUE(reader->check_structure());  // (the pyramid above the tile no longer matches it: not verify)
}

// A write transaction in a child process killed with SIGKILL at random moments: the database
// opens, verifies, and holds every batch the child reported committed.
TEST(Database, SurvivesSigkillDuringWrites) {
  constexpr std::int32_t kBatchQ = 10000000;  // a batch's samples start at batch * kBatchQ quanta
  TempDir dir;
  const WorldMeta m = small_meta(1100, 700);
  std::mt19937 rng(42);
  for (int round = 0; round < 6; ++round) {
    const fs::path path = dir / ("kill" + std::to_string(round) + ".furrow");
    { make_plane_world(path, m); }
    int fds[2];
    ASSERT_EQ(pipe(fds), 0);
    const pid_t pid = fork();
    ASSERT_GE(pid, 0);
    if (pid == 0) {
      close(fds[0]);
      auto db = TerrainDb::open(path, OpenMode::kReadWrite);
      if (!db) _exit(3);
      const LevelGrid g = db->grid(0);
      for (std::int32_t batch = 1; batch < 200; ++batch) {  // 200 * kBatchQ stays inside int32
        std::vector<TileWrite> writes;
        for (std::uint32_t y = 0; y < g.tiles_y; ++y)
          for (std::uint32_t x = 0; x < g.tiles_x; ++x) {
            std::vector<std::int32_t> q(std::size_t{g.tile_width(x)} * g.tile_height(y));
            for (std::size_t k = 0; k < q.size(); ++k) q[k] = batch * kBatchQ + static_cast<std::int32_t>(k % 997);
            writes.push_back(*make_height_write(db->meta(), {0, x, y}, q, g.tile_width(x), g.tile_height(y)));
          }
        if (!db->write_tiles(writes)) _exit(4);
        if (write(fds[1], &batch, sizeof batch) != sizeof batch) _exit(5);
      }
      pause();  // wait for the kill
    }
    close(fds[1]);
    std::this_thread::sleep_for(std::chrono::milliseconds(20 + rng() % 300));
    kill(pid, SIGKILL);
    int status = 0;
    waitpid(pid, &status, 0);
    std::int32_t last = 0, b = 0;
    while (read(fds[0], &b, sizeof b) == sizeof b) last = b;
    close(fds[0]);

    auto db = TerrainDb::open(path);
    ASSERT_TRUE(db) << db.error().message;
    // Every level-0 tile belongs to one batch (transactions are atomic), at least the last
    // one reported committed.
    std::int32_t seen = -1;
    for (std::uint32_t y = 0; y < 3; ++y)
      for (std::uint32_t x = 0; x < 5; ++x) {
        auto t = db->read_height({0, x, y});
        ASSERT_TRUE(t) << t.error().message;
        // The original plane's samples are far below kBatchQ: batch 0.
        const std::int32_t batch = t->q[0] >= kBatchQ ? t->q[0] / kBatchQ : 0;
        if (seen < 0) seen = batch;
        EXPECT_EQ(batch, seen) << "tile " << x << "," << y << " is from another transaction";
      }
    if (last > 0) {
      EXPECT_GE(seen, last) << "a committed batch was lost";
    }
    auto report = verify_world(path);
    ASSERT_TRUE(report);
    // Level 0 was rewritten without its pyramid: only pyramid mismatches may appear, never a
    // damaged tile or file.
    for (const auto& e : report->errors) {
      const bool stale_pyramid = e.find("differ from child") != std::string::npos || e.find("children make it") != std::string::npos;
      EXPECT_TRUE(stale_pyramid) << e;
    }
  }
}

// --- golden files of format version 1 -----------------------------------------------------
// tests/data/golden_v1.furrow was written by this build's format version 1 and must stay
// readable by every later build. Regenerate only on purpose: FURROW_WRITE_GOLDEN=1.

std::uint32_t crc(const std::vector<std::uint8_t>& b) { return static_cast<std::uint32_t>(::crc32(0L, b.data(), static_cast<uInt>(b.size()))); }

const fs::path kGolden = fs::path(FURROW_TEST_DATA_DIR) / "golden_v1.furrow";

// Integer-only, so the expected values do not depend on a maths library: a plane with two
// triangle waves and a hash-like ripple, so that the tiles need real residuals.
std::int32_t golden_q(const WorldMeta& m, std::uint32_t i, std::uint32_t j) {
  const auto ii = static_cast<std::int32_t>(i), jj = static_cast<std::int32_t>(j);
  return plane_q(m, i, j) + 3 * std::abs(ii % 200 - 100) + 2 * std::abs(jj % 150 - 75) + (ii * 7919 + jj * 104729) % 37 - 18;
}

WorldMeta golden_meta() {
  WorldMeta m = small_meta(600, 400);
  m.crs_wkt = "LOCAL_CS[\"furrow golden\"]";
  m.origin_x = 1000.0;
  m.origin_y = 2000.0;
  m.sea_level_m = 3.5;
  return m;
}

TEST(Golden, WriteOnRequest) {
  if (!std::getenv("FURROW_WRITE_GOLDEN")) GTEST_SKIP() << "set FURROW_WRITE_GOLDEN=1 to rewrite tests/data";
  fs::remove(kGolden);
  { make_plane_world(kGolden, golden_meta(), golden_q); }
  auto db = TerrainDb::open(kGolden);
  ASSERT_TRUE(db);
  std::ofstream out(fs::path(FURROW_TEST_DATA_DIR) / "golden_v1.crc");
  ASSERT_TRUE(db->for_each_tile(Layer::kHeight, std::nullopt, [&](const TileInfo& info) -> Status {
    auto blob = db->read_blob(Layer::kHeight, info.id);
    out << info.id.to_string() << " " << crc(*blob) << "\n";
    return Status::Ok();
  }));
}

TEST(Golden, Version1StaysReadable) {
  TempDir dir;
  ASSERT_TRUE(fs::exists(kGolden)) << kGolden;
  fs::copy_file(kGolden, dir / "g.furrow");  // opening writes -shm beside the file: keep the source tree clean
  auto db = TerrainDb::open(dir / "g.furrow");
  ASSERT_TRUE(db) << db.error().message;
  const WorldMeta expect = golden_meta();
  EXPECT_EQ(db->meta().format_version, 1u);
  EXPECT_EQ(db->meta().width, expect.width);
  EXPECT_EQ(db->meta().height, expect.height);
  EXPECT_EQ(db->meta().crs_wkt, expect.crs_wkt);
  EXPECT_EQ(db->meta().sea_level_m, expect.sea_level_m);
  EXPECT_TRUE(db->meta().complete);
  std::ifstream in(fs::path(FURROW_TEST_DATA_DIR) / "golden_v1.crc");
  std::string name;
  std::uint32_t want = 0;
  int tiles = 0;
  while (in >> name >> want) {
    unsigned l, x, y;
    ASSERT_EQ(std::sscanf(name.c_str(), "%u/%u/%u", &l, &x, &y), 3);
    auto blob = db->read_blob(Layer::kHeight, {l, x, y});
    ASSERT_TRUE(blob);
    EXPECT_EQ(crc(*blob), want) << name;
    ++tiles;
  }
  EXPECT_EQ(tiles, 6 + 2 + 1);
  // Every level-0 sample, through height_at at the sample's position.
  const WorldMeta& gm = db->meta();
  for (std::uint32_t j = 0; j < gm.height; j += 3)
    for (std::uint32_t i = 0; i < gm.width; i += 5) {
      auto h = db->height_at(i * gm.spacing_x_m, j * gm.spacing_y_m);
      ASSERT_TRUE(h);
      ASSERT_NEAR(*h, golden_q(gm, i, j) * gm.quantum_m, 1e-9) << i << "," << j;
    }
  auto report = verify_world(dir / "g.furrow");
  ASSERT_TRUE(report);
  EXPECT_TRUE(report->ok);
}

}  // namespace
}  // namespace furrow::tdb

namespace furrow::tdb {
namespace {

// The soil and relief layers' tiles: round trip bit for bit, deterministic, and every
// truncation, flipped byte and newer version refused with a clear error.
TEST(GridLayers, SoilAndReliefTilesRoundTripAndRefuseDamage) {
  SoilTile s;
  s.cells_x = 40;
  s.cells_y = 30;
  s.palette = {"sand", "snow (US)", "mud"};
  s.ids.resize(40 * 30);
  for (std::size_t k = 0; k < s.ids.size(); ++k) s.ids[k] = static_cast<std::uint8_t>((k / 7) % 3);
  auto sb = encode_soil_tile(s);
  ASSERT_TRUE(sb);
  auto sd = decode_soil_tile(*sb);
  ASSERT_TRUE(sd) << sd.error().message;
  EXPECT_EQ(sd->palette, s.palette);
  EXPECT_EQ(sd->ids, s.ids);
  EXPECT_EQ(sd->soil_at(7, 0), "snow (US)");
  EXPECT_EQ(*encode_soil_tile(*sd), *sb);
  SoilTile uniform{256, 256, {"grass"}, {}};
  auto ub = encode_soil_tile(uniform);
  ASSERT_TRUE(ub);
  EXPECT_LT(ub->size(), 80u);
  EXPECT_EQ(decode_soil_tile(*ub)->soil_at(200, 100), "grass");

  ReliefTile r{33, 17, std::vector<std::int16_t>(33 * 17, 0), {}};
  r.depth_mm[5] = -120;
  r.depth_mm[300] = -3;
  const auto rb = encode_relief_tile(r);
  auto rd = decode_relief_tile(rb);
  ASSERT_TRUE(rd) << rd.error().message;
  EXPECT_EQ(rd->depth_mm, r.depth_mm);
  EXPECT_FALSE(rd->empty());
  // Without a coverage a rutted sample is all covered; with one it round-trips; a coverage where
  // no rut is written as none, and a stored one is corrupt.
  EXPECT_EQ(rd->coverage[5], 255);
  EXPECT_EQ(rd->coverage[6], 0);
  ReliefTile rc = r;
  rc.coverage.assign(r.depth_mm.size(), 0);
  rc.coverage[5] = 17, rc.coverage[300] = 200, rc.coverage[7] = 99;
  auto rcd = decode_relief_tile(encode_relief_tile(rc));
  ASSERT_TRUE(rcd) << rcd.error().message;
  EXPECT_EQ(rcd->coverage[5], 17);
  EXPECT_EQ(rcd->coverage[300], 200);
  EXPECT_EQ(rcd->coverage[7], 0);
  {
    std::vector<std::uint8_t> raw(33 * 17 * 3, 0), header(8, 0);
    header[0] = 33, header[4] = 17;
    raw[2 * 33 * 17 + 9] = 5;  // sample 9: coverage, no depth
    auto forged = seal_envelope(Layer::kRelief, kReliefTileVersion, header, raw);
    ASSERT_TRUE(forged);
    auto e = decode_relief_tile(*forged);
    ASSERT_FALSE(e);
    EXPECT_EQ(e.error().code, ErrorCode::kCorrupt);
    EXPECT_NE(e.error().message.find("without a rut"), std::string::npos) << e.error().message;
  }

  for (const std::vector<std::uint8_t>* blob : {static_cast<const std::vector<std::uint8_t>*>(&*sb), &rb}) {
    const bool soil = blob == &*sb;
    auto decodes = [&](std::span<const std::uint8_t> b) { return soil ? bool(decode_soil_tile(b)) : bool(decode_relief_tile(b)); };
    for (std::size_t n = 0; n < blob->size(); ++n) EXPECT_FALSE(decodes({blob->data(), n})) << "truncated to " << n;
    for (std::size_t k = 0; k < blob->size(); ++k) {
      auto bad = *blob;
      bad[k] ^= 0x10;
      EXPECT_FALSE(decodes(bad)) << "byte " << k;
    }
    auto newer = *blob;
    newer[6] = 9;  // the envelope's layer version 9, with the header checksum made valid
    reseal_envelope(newer);
    auto e = soil ? decode_soil_tile(newer).error() : decode_relief_tile(newer).error();
    EXPECT_EQ(e.code, ErrorCode::kUnsupported) << e.message;
  }
  // Bad tiles are not encoded.
  EXPECT_FALSE(encode_soil_tile({10, 10, {}, {}}));
  EXPECT_FALSE(encode_soil_tile({10, 10, {"sand"}, std::vector<std::uint8_t>(100, 1)}));  // id beyond the palette
  EXPECT_FALSE(encode_soil_tile({10, 10, {"sand"}, std::vector<std::uint8_t>(99, 0)}));
  EXPECT_FALSE(encode_soil_tile({10, 10, {""}, {}}));
  EXPECT_FALSE(encode_soil_tile({0, 10, {"sand"}, {}}));
}

}  // namespace
}  // namespace furrow::tdb

// streaming: the pager's budget, eviction, priorities, cancellation, ancestor fallback,
// write-back and failure handling, on small synthetic worlds. Run under tsan for races.

#include <gtest/gtest.h>

#include <chrono>
#include <thread>
#include <unistd.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <random>

#include "furrow/preprocess/synth.h"
#include "furrow/streaming/layer_loaders.h"
#include "furrow/streaming/pager.h"
#include "furrow/terrain_db/database.h"
#include "furrow/terrain_db/pyramid.h"
#include "furrow/terrain_db/verify.h"

namespace furrow::stream {
namespace {

namespace fs = std::filesystem;

class PagerTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = fs::temp_directory_path() / ("furrow_pager_" + std::to_string(::getpid()));
    fs::create_directories(dir_);
    pre::SynthParams p;
    p.size = 2049;  // 8 x 8 tiles at level 0, 4 levels
    p.spacing_m = 2.0;
    p.seed = 3;
    pre::SynthOptions o;
    o.overwrite = true;
    auto r = pre::synth_world(dir_ / "w.furrow", p, o);
    ASSERT_TRUE(r) << r.error().message;
  }
  static void TearDownTestSuite() { std::error_code ec; fs::remove_all(dir_, ec); }

  fs::path copy_world(const std::string& name) {
    const fs::path p = dir_ / name;
    fs::copy_file(dir_ / "w.furrow", p, fs::copy_options::overwrite_existing);
    return p;
  }

  // A pager of the world at `path` that pages soil too.
  static std::unique_ptr<Pager> soil_pager(const fs::path& path, const PagerConfig& config) {
    auto p = Pager::open(path, config);
    if (!p || !(*p)->add_layer(make_soil_loader())) return nullptr;
    return std::move(*p);
  }

  // Stores one soil tile at each of `ids` in the world at `path`.
  static void write_soil(const fs::path& path, const tdb::SoilTile& tile, std::span<const TileId> ids) {
    auto db = tdb::TerrainDb::open(path, tdb::OpenMode::kReadWrite);
    ASSERT_TRUE(db);
    std::vector<tdb::TileWrite> writes(ids.size());
    for (std::size_t k = 0; k < ids.size(); ++k) {
      writes[k].layer = tdb::Layer::kSoil;
      writes[k].id = ids[k];
      writes[k].blob = *tdb::encode_soil_tile(tile);
    }
    ASSERT_TRUE(db->write_tiles(writes));
  }

  // A viewer crossing the world diagonally at 830 m/s, 200 frames, waiting for the loads every
  // tenth; `check(frame)` after each.
  template <class Check>
  static void cross_world(Pager& p, Check check) {
    for (int f = 0; f < 200; ++f) {
      Viewer v = viewer_at(50.0 + f * 20.0, 100.0 + f * 19.0, 20);
      v.vx_mps = 600;
      v.vy_mps = 570;
      p.update({&v, 1});
      if (f % 10 == 0) p.drain();
      check(f);
      if (::testing::Test::HasFatalFailure()) return;
    }
  }

  // Asks for what a viewer needs, waits for it, and swaps it in.
  static void settle(Pager& p, const Viewer& v) {
    p.update({&v, 1});
    p.drain();
    p.update({&v, 1});
  }

  static Viewer viewer_at(double x, double y, double z) {
    Viewer v;
    v.x_m = x;
    v.y_m = y;
    v.z_m = z;
    v.dir_x = 1;
    v.dir_z = -0.3;
    return v;
  }

  static fs::path dir_;
};
fs::path PagerTest::dir_;

constexpr std::uint64_t kTileBytes = 257ull * 257 * 4;

TEST_F(PagerTest, CoarsestLevelIsResidentFromTheStart) {
  auto pager = Pager::open(dir_ / "w.furrow");
  ASSERT_TRUE(pager) << pager.error().message;
  EXPECT_EQ((*pager)->state({3, 0, 0}), TileState::kResident);
  // Any point has an answer before anything streamed: the pinned top level.
  auto s = (*pager)->height_at(1234.5, 2345.5, 0);
  ASSERT_TRUE(s);
  EXPECT_TRUE(s->fallback);
  EXPECT_EQ(s->level, 3u);
}

TEST_F(PagerTest, LoadsWhatAViewerNeedsAndAnswersExactly) {
  auto pager = Pager::open(dir_ / "w.furrow");
  ASSERT_TRUE(pager);
  Pager& p = **pager;
  const Viewer v = viewer_at(2000, 2000, 30);
  settle(p, v);
  EXPECT_EQ(p.state({0, 3, 3}), TileState::kResident);  // under the viewer
  auto db = tdb::TerrainDb::open(dir_ / "w.furrow");
  ASSERT_TRUE(db);
  for (const auto& [x, y] : {std::pair{2000.0, 2000.0}, std::pair{1900.25, 2101.5}, std::pair{2047.9, 1950.0}}) {
    auto s = p.height_at(x, y, 0);
    ASSERT_TRUE(s);
    EXPECT_FALSE(s->fallback);
    EXPECT_NEAR(s->height_m, *db->height_at(x, y), 1e-9);  // the same triangles as the database
  }
  EXPECT_GT(p.stats().tiles_loaded, 0u);
  EXPECT_GT(p.stats().bytes_read, 0u);
}

// With ready_buffers_on_open the first burst of loads decodes into buffers made before open()
// returned (their pages written: no fault on the load path), counted apart as idle work.
TEST_F(PagerTest, ReadyBuffersOnOpenTakeTheFirstBurst) {
  PagerConfig config;
  config.ready_buffers_on_open = true;
  auto pager = Pager::open(dir_ / "w.furrow", config);
  ASSERT_TRUE(pager);
  Pager& p = **pager;
  EXPECT_GT(p.stats().buffer_warm_cpu_s, 0);
  settle(p, viewer_at(2000, 2000, 30));
  const PagerStats& st = p.stats();
  ASSERT_GT(st.tiles_loaded, 4u);
  ASSERT_LT(st.tiles_loaded, 63u);  // within the 63 buffers a 256 MiB budget keeps ready
  EXPECT_EQ(st.loads_without_ready_buffer, 0u);
}

// A worker that waited for work counts its next load apart (the first of a burst), and not the
// loads it takes straight after it: a burst asked for once the pager is idle adds exactly one.
TEST_F(PagerTest, TheFirstLoadOfABurstIsCountedAfterIdle) {
  PagerConfig config;
  config.workers = 1;
  auto pager = Pager::open(dir_ / "w.furrow", config);
  ASSERT_TRUE(pager);
  Pager& p = **pager;
  // Until nothing more is asked for: each update's requests are one burst.
  const Viewer here = viewer_at(500, 500, 30);
  for (std::uint64_t loaded = ~0ull; loaded != p.stats().tiles_loaded;) {
    loaded = p.stats().tiles_loaded;
    p.update({&here, 1});
    p.drain();
  }
  const PagerStats before = p.stats();
  ASSERT_GT(before.tiles_loaded, 1u);
  EXPECT_LT(before.loads_after_idle, before.tiles_loaded);
  // The worker comes back for work once its last load is handed over: give it the time to find
  // the queue empty (drain() returns as soon as that load is in; an update straight after may
  // fill the queue first, and then the worker did not wait).
  std::this_thread::sleep_for(std::chrono::milliseconds(250));
  const Viewer there = viewer_at(3500, 3500, 30);  // far away: a burst of tiles not resident yet
  p.update({&there, 1});
  p.drain();
  const PagerStats& st = p.stats();
  ASSERT_GT(st.tiles_loaded, before.tiles_loaded + 1);
  EXPECT_EQ(st.loads_after_idle, before.loads_after_idle + 1);
  EXPECT_GT(st.after_idle_busy_s, before.after_idle_busy_s);
  EXPECT_LT(st.after_idle_busy_s, st.worker_busy_s);
  EXPECT_EQ(st.after_idle_bytes_decoded - before.after_idle_bytes_decoded, kTileBytes);  // one full tile
}

// Idle workers keep at most PagerConfig::max_ready_buffers buffers ready (a drive asks for 4:
// the 63 a flight keeps at 256 MiB were 16 MB of a drive's RSS for nothing).
TEST_F(PagerTest, IdleWorkersKeepAtMostTheReadyBuffersAskedFor) {
  for (const std::uint32_t most : {3u, 64u}) {
    PagerConfig config;
    config.max_ready_buffers = most;
    auto pager = Pager::open(dir_ / "w.furrow", config);
    ASSERT_TRUE(pager);
    Pager& p = **pager;
    settle(p, viewer_at(2000, 2000, 30));
    std::this_thread::sleep_for(std::chrono::milliseconds(300));  // the workers idle: they fill the ready set
    const std::uint64_t held = p.stats().free_buffer_bytes;
    if (most == 3) EXPECT_LE(held, 3 * kTileBytes);
    else EXPECT_GT(held, 8 * kTileBytes);  // the flight's ready set: up to 63 at this budget
  }
}

// At a small budget the start's burst is larger than the ready set idle workers keep (none at 12
// tiles: a sixteenth of the budget is under one tile): open() makes as many buffers as the budget
// holds beside the tiles it made resident, and the first loads take them. The tiles of every
// layer and the buffers together stay within the budget: on a second open, soil tiles asked for
// first take some of the buffers' room (given back), then the viewer crosses the world, its loads
// take the rest and tiles are evicted.
TEST_F(PagerTest, ReadyBuffersOnOpenFillTheBudgetAndStayWithinIt) {
  const fs::path path = copy_world("spare.furrow");
  {
    tdb::SoilTile t;
    t.cells_x = t.cells_y = 256;
    t.palette = {"mud", "sand"};
    t.ids.assign(256 * 256, 0);
    t.ids[7] = 1;  // not uniform: a full tile of cells (64 kB resident)
    std::vector<TileId> ids;
    for (std::uint32_t y = 0; y < 8; ++y)
      for (std::uint32_t x = 0; x < 8; ++x) ids.push_back({0, x, y});
    write_soil(path, t, ids);
  }
  PagerConfig config;
  config.budget_bytes = 12 * kTileBytes;
  config.ready_buffers_on_open = true;
  {
    auto pager = Pager::open(path, config);
    ASSERT_TRUE(pager);
    Pager& p = **pager;
    EXPECT_GT(p.stats().resident_bytes, 0u);  // the coarsest level
    EXPECT_GE(p.stats().free_buffer_bytes, 10 * kTileBytes);
    EXPECT_LE(p.stats().resident_bytes + p.stats().free_buffer_bytes, config.budget_bytes);
    settle(p, viewer_at(2000, 2000, 30));
    ASSERT_GT(p.stats().tiles_loaded, 4u);
    EXPECT_EQ(p.stats().loads_without_ready_buffer, 0u);  // the start's burst in warm memory
  }
  auto pager = Pager::open(path, config);
  ASSERT_TRUE(pager);
  Pager& p = **pager;
  ASSERT_TRUE(p.add_layer(make_soil_loader()));
  const auto held = [&] { return p.stats().resident_bytes + p.stats().free_buffer_bytes; };
  const std::uint64_t free0 = p.stats().free_buffer_bytes;
  // Two rows of soil (16 tiles, about four height tiles' worth): some spare buffers are given
  // back for them, some stay for the height loads of the crossing.
  for (std::uint32_t k = 0; k < 2; ++k) {
    std::vector<LayerRequest> asks;
    for (std::uint32_t x = 0; x < 8; ++x) asks.push_back({tdb::Layer::kSoil, {0, x, k}, 1e6});
    p.update({}, {}, {}, asks);
    p.drain();
    p.update({}, {}, {}, asks);
    ASSERT_LE(held(), config.budget_bytes) << "row " << k;
  }
  EXPECT_LT(p.stats().free_buffer_bytes, free0);  // given back for the soil
  EXPECT_GT(p.stats().free_buffer_bytes, 0u);     // and some left
  cross_world(p, [&](int f) { ASSERT_LE(held(), config.budget_bytes) << "frame " << f; });
  EXPECT_EQ(p.stats().free_buffer_bytes, 0u);  // taken by the loads or given back
  EXPECT_GT(p.stats().tiles_evicted, 0u);
  EXPECT_GT(p.stats().loads_without_ready_buffer, 0u);  // no ready set at this budget: later loads fault
}

TEST_F(PagerTest, BudgetHoldsWhileTheViewerCrossesTheWorld) {
  PagerConfig config;
  config.budget_bytes = 12 * kTileBytes;  // far less than the 85 tiles of the world
  auto pager = Pager::open(dir_ / "w.furrow", config);
  ASSERT_TRUE(pager);
  Pager& p = **pager;
  cross_world(p, [&](int f) { ASSERT_LE(p.stats().resident_bytes, config.budget_bytes) << "frame " << f; });
  EXPECT_LE(p.stats().peak_resident_bytes, config.budget_bytes);
  EXPECT_GT(p.stats().tiles_evicted, 0u);
  EXPECT_FALSE(p.stats().pinned_over_budget);
}

TEST_F(PagerTest, PinnedTilesAreNotEvictedAndOverBudgetIsReported) {
  PagerConfig config;
  config.budget_bytes = 8 * kTileBytes;
  auto pager = Pager::open(dir_ / "w.furrow", config);
  ASSERT_TRUE(pager);
  Pager& p = **pager;
  Viewer v = viewer_at(300, 300, 10);
  settle(p, v);
  ASSERT_NE(p.find({0, 0, 0}), nullptr);
  p.pin({0, 0, 0});
  for (int f = 0; f < 40; ++f) {
    v = viewer_at(3500, 3500 - f * 50.0, 10);
    p.update({&v, 1});
    p.drain();
  }
  EXPECT_NE(p.find({0, 0, 0}), nullptr) << "a pinned tile was evicted";
  p.unpin({0, 0, 0});
  // Pin more than the budget holds: the pager says so.
  PagerConfig tiny;
  tiny.budget_bytes = kTileBytes / 4;
  auto small = Pager::open(dir_ / "w.furrow", tiny);
  ASSERT_TRUE(small);
  (*small)->update({});
  EXPECT_TRUE((*small)->stats().pinned_over_budget);
}

TEST_F(PagerTest, TurningAwayCancelsQueuedRequests) {
  PagerConfig config;
  config.workers = 1;
  auto pager = Pager::open(dir_ / "w.furrow", config);
  ASSERT_TRUE(pager);
  Pager& p = **pager;
  // Jump between far corners every frame without waiting: queued work for the old corner is
  // cancelled rather than loaded.
  for (int f = 0; f < 30; ++f) {
    const Viewer v = f % 2 ? viewer_at(100, 100, 10) : viewer_at(4000, 4000, 10);
    p.update({&v, 1});
  }
  p.drain();
  EXPECT_GT(p.stats().requests_cancelled, 0u);
}

TEST_F(PagerTest, NoHolesAncestorsAnswerUntilTheFineTileArrives) {
  auto pager = Pager::open(dir_ / "w.furrow");
  ASSERT_TRUE(pager);
  Pager& p = **pager;
  const Viewer v = viewer_at(3000, 1000, 15);
  p.update({&v, 1});
  // Before draining, every query has an answer; afterwards it comes from level 0.
  for (double x = 2900; x < 3100; x += 13) ASSERT_TRUE(p.height_at(x, 1000, 0));
  p.drain();
  p.update({&v, 1});
  auto s = p.height_at(3000, 1000, 0);
  ASSERT_TRUE(s);
  EXPECT_EQ(s->level, 0u);
  EXPECT_GT(p.stats().ancestor_fallbacks, 0u);
}

TEST_F(PagerTest, DirtyTilesAreWrittenBackBeforeEvictionAndSurviveReopen) {
  const fs::path path = copy_world("edit.furrow");
  PagerConfig config;
  config.budget_bytes = 10 * kTileBytes;
  config.writeback_interval_s = 1000;  // only eviction pressure or flush writes
  {
    auto pager = Pager::open(path, config);
    ASSERT_TRUE(pager);
    Pager& p = **pager;
    Viewer v = viewer_at(200, 200, 5);
    settle(p, v);
    const ResidentTile* r = p.find({0, 0, 0});
    ASSERT_NE(r, nullptr);
    tdb::HeightTile edited = r->tile;
    for (auto& q : edited.q) q -= 25;  // a 25 cm rut everywhere
    edited.min_q -= 25;
    edited.max_q -= 25;
    ASSERT_TRUE(p.edit({0, 0, 0}, edited));
    EXPECT_EQ(p.state({0, 0, 0}), TileState::kDirty);
    // Drive far away: the dirty tile must be written before it goes.
    for (int f = 0; f < 60; ++f) {
      v = viewer_at(200 + f * 60.0, 200 + f * 60.0, 5);
      p.update({&v, 1});
      p.drain();
    }
    EXPECT_GE(p.stats().tiles_written, 1u);
  }
  auto db = tdb::TerrainDb::open(path);
  ASSERT_TRUE(db);
  auto original = tdb::TerrainDb::open(dir_ / "w.furrow");
  auto a = db->read_height({0, 0, 0});
  auto b = original->read_height({0, 0, 0});
  ASSERT_TRUE(a && b);
  for (std::size_t k = 0; k < a->q.size(); k += 97) ASSERT_EQ(a->q[k], b->q[k] - 25);
}

// A worker reads its loads in batches of one snapshot (TerrainDb::begin_read_batch). A tile
// edited, written back, evicted and asked for again while the worker is in a burst must load as
// written, not from the snapshot of the burst's start: the worker ends its batch at every
// write-back of the pager's. Cycles of: 4 x 4 tiles at home, one of them edited and touched
// last; a jump to 4 x 4 others (their loads push the home tiles out, the edited one written
// first); home again the moment it is gone, while the worker is still loading.
TEST_F(PagerTest, ATileWrittenBackAndLoadedAgainInOneBurstLoadsAsWritten) {
  const fs::path path = copy_world("reload.furrow");
  PagerConfig config;
  config.workers = 1;
  config.budget_bytes = 26 * kTileBytes;  // one block and its ancestors (22 tiles), not two
  config.writeback_interval_s = 1000;     // only eviction writes
  auto pager = Pager::open(path, config);
  ASSERT_TRUE(pager);
  Pager& p = **pager;
  const TileId id{0, 1, 1};
  RegionRequest home;
  home.x1_m = home.y1_m = 2000;  // level-0 tiles 0..3 a side (512 m each)
  std::vector<RegionRequest> away(3);  // 4..7 a side, then the two other corners' blocks
  away[0].x0_m = away[0].y0_m = away[1].x0_m = away[2].y0_m = 2100;
  away[0].x1_m = away[0].y1_m = away[1].x1_m = away[2].y1_m = 4000;
  away[1].y1_m = away[2].x1_m = 2000;
  int reloaded_in_burst = 0;
  for (int cycle = 1; cycle <= 12; ++cycle) {
    p.update({}, {}, {&home, 1});
    p.drain();
    p.update({}, {}, {&home, 1});
    const ResidentTile* r = p.find(id);
    ASSERT_NE(r, nullptr) << "cycle " << cycle;
    tdb::HeightTile edited = r->tile;
    for (auto& q : edited.q) q -= 7;
    edited.min_q -= 7;
    edited.max_q -= 7;
    ASSERT_TRUE(p.edit(id, edited));
    for (std::uint32_t y = 0; y < 4; ++y)  // the others more recently used: the edited tile goes first
      for (std::uint32_t x = 0; x < 4; ++x)
        if (TileId{0, x, y} != id) (void)p.find(TileId{0, x, y});
    // Away; on to the next block whenever one is in and the edited tile still is (its write
    // came after the block's last load).
    std::size_t block = 0;
    for (int f = 0; f < 20000 && p.state(id) != TileState::kUnloaded; ++f) {
      p.update({}, {}, {&away[block], 1});
      if (p.stats().queue_depth + p.stats().loading == 0 && f > 0) block = (block + 1) % away.size();
      std::this_thread::sleep_for(std::chrono::microseconds(50));
    }
    ASSERT_EQ(p.state(id), TileState::kUnloaded) << "cycle " << cycle << ": the edited tile was never evicted";
    if (p.stats().queue_depth + p.stats().loading > 0) ++reloaded_in_burst;
    p.update({}, {}, {&home, 1});
    p.drain();
    p.update({}, {}, {&home, 1});
    r = p.find(id);
    ASSERT_NE(r, nullptr) << "cycle " << cycle;
    ASSERT_EQ(r->tile.q, edited.q) << "cycle " << cycle << ": the tile loaded again without its last edit";
    ASSERT_EQ(r->tile.min_q, edited.min_q);
  }
  EXPECT_GT(reloaded_in_burst, 0) << "no jump home came while loads were still queued: the test proves nothing";
  ASSERT_TRUE(p.flush());
}

// A worker's read batch ends before it waits for work: a tile that another handle commits while
// the pager is idle loads as committed (a drive's trail writer commits relief so beside the
// pager of a renderer), not from the snapshot of the loads before.
TEST_F(PagerTest, ATileCommittedElsewhereWhileThePagerIdlesLoadsAsCommitted) {
  const fs::path path = copy_world("idle.furrow");
  PagerConfig config;
  config.workers = 1;
  auto pager = Pager::open(path, config);
  ASSERT_TRUE(pager);
  Pager& p = **pager;
  RegionRequest first;  // level-0 tiles 0..1 a side
  first.x1_m = first.y1_m = 900;
  p.update({}, {}, {&first, 1});
  p.drain();
  p.update({}, {}, {&first, 1});
  ASSERT_NE(p.find(TileId{0, 1, 1}), nullptr);
  std::this_thread::sleep_for(std::chrono::milliseconds(50));  // the worker is back waiting
  const TileId id{0, 6, 6};
  ASSERT_EQ(p.find(id), nullptr);
  {
    auto db = tdb::TerrainDb::open(path, tdb::OpenMode::kReadWrite);
    ASSERT_TRUE(db);
    const tdb::LevelGrid g = db->grid(0);
    std::vector<std::int32_t> q(std::size_t{g.tile_width(id.x)} * g.tile_height(id.y), 4242);
    auto tw = tdb::make_height_write(db->meta(), id, q, g.tile_width(id.x), g.tile_height(id.y));
    ASSERT_TRUE(tw);
    ASSERT_TRUE(db->write_tiles(std::vector<tdb::TileWrite>{std::move(*tw)}));
  }
  RegionRequest second;  // the tile just written
  second.x0_m = second.y0_m = 3100;
  second.x1_m = second.y1_m = 3300;
  p.update({}, {}, {&second, 1});
  p.drain();
  p.update({}, {}, {&second, 1});
  const ResidentTile* r = p.find(id);
  ASSERT_NE(r, nullptr);
  EXPECT_EQ(r->tile.q.front(), 4242);
  EXPECT_EQ(r->tile.q.back(), 4242);
}

TEST_F(PagerTest, FlushWritesEveryDirtyTile) {
  const fs::path path = copy_world("flush.furrow");
  auto pager = Pager::open(path);
  ASSERT_TRUE(pager);
  Pager& p = **pager;
  const Viewer v = viewer_at(1000, 1000, 5);
  settle(p, v);
  const ResidentTile* r = p.find({0, 1, 1});
  ASSERT_NE(r, nullptr);
  tdb::HeightTile edited = r->tile;
  edited.q[0] += 1;
  edited.min_q = *std::min_element(edited.q.begin(), edited.q.end());
  edited.max_q = *std::max_element(edited.q.begin(), edited.q.end());
  ASSERT_TRUE(p.edit({0, 1, 1}, edited));
  ASSERT_TRUE(p.flush());
  EXPECT_EQ(p.state({0, 1, 1}), TileState::kResident);
  auto db = tdb::TerrainDb::open(path);
  EXPECT_EQ(db->read_height({0, 1, 1})->q[0], edited.q[0]);
}

TEST_F(PagerTest, ACorruptTileFailsOnceAndTheRestStreams) {
  const fs::path path = copy_world("corrupt.furrow");
  {
    auto db = tdb::TerrainDb::open(path, tdb::OpenMode::kReadWrite);
    ASSERT_TRUE(db);
    auto blob = db->read_blob(tdb::Layer::kHeight, {0, 2, 2});
    auto info = db->tile_info(tdb::Layer::kHeight, {0, 2, 2});
    (*blob)[blob->size() - 10] ^= 0x42;
    std::vector<tdb::TileWrite> w = {{tdb::Layer::kHeight, {0, 2, 2}, info->kind, info->min_m, info->max_m, *blob, {}}};
    ASSERT_TRUE(db->write_tiles(w));
  }
  auto pager = Pager::open(path);
  ASSERT_TRUE(pager);
  Pager& p = **pager;
  const Viewer v = viewer_at(2.5 * 512, 2.5 * 512, 5);
  for (int f = 0; f < 5; ++f) {
    p.update({&v, 1});
    p.drain();
  }
  EXPECT_EQ(p.state({0, 2, 2}), TileState::kFailed);
  ASSERT_EQ(p.stats().failures.size(), 1u);
  EXPECT_NE(p.stats().failures[0].find("height tile 0/2/2"), std::string::npos) << p.stats().failures[0];
  EXPECT_EQ(p.stats().tiles_failed, 1u) << "a failed tile was retried";
  // Its neighbours streamed, and a query on it falls back to its ancestor.
  EXPECT_EQ(p.state({0, 3, 2}), TileState::kResident);
  auto s = p.height_at(2.5 * 512, 2.5 * 512, 0);
  ASSERT_TRUE(s);
  EXPECT_TRUE(s->fallback);
}

TEST_F(PagerTest, VehiclesGetTheFinestLevelUnderTheirFootprint) {
  PagerConfig config;
  config.budget_bytes = 16 * kTileBytes;
  auto pager = Pager::open(dir_ / "w.furrow", config);
  ASSERT_TRUE(pager);
  Pager& p = **pager;
  VehicleRequest car;
  car.x_m = 3800;
  car.y_m = 600;
  car.vx_mps = -20;
  p.update({}, {&car, 1});
  p.drain();
  p.update({}, {&car, 1});
  auto s = p.height_at(3800, 600, 0);
  ASSERT_TRUE(s);
  EXPECT_EQ(s->level, 0u);
  // Prefetch along its motion: 40 m ahead in 2 s.
  EXPECT_NE(p.find(tdb::TileId{0, static_cast<std::uint32_t>((3800 - 40) / 512), 1}), nullptr);
}

// Regression: a tile that did not fit in the queue used to be marked queued, then taken for
// loading, and never loaded.
TEST_F(PagerTest, ASmallQueueStillLoadsEverythingWanted) {
  PagerConfig config;
  config.max_queue = 3;
  config.workers = 1;
  auto pager = Pager::open(dir_ / "w.furrow", config);
  ASSERT_TRUE(pager);
  Pager& p = **pager;
  const Viewer v = viewer_at(2000, 2000, 30);
  for (int f = 0; f < 60; ++f) {
    p.update({&v, 1});
    p.drain();
  }
  for (std::uint32_t y = 2; y <= 5; ++y)
    for (std::uint32_t x = 2; x <= 5; ++x) {
      const TileState s = p.state({0, x, y});
      EXPECT_NE(s, TileState::kLoading) << x << "," << y << " is stuck loading";
      EXPECT_NE(s, TileState::kQueued) << x << "," << y;
    }
  EXPECT_EQ(p.state({0, 3, 3}), TileState::kResident);
}

// An edit made while an earlier write of the same tile is in flight is written too, and
// flush() says so.
TEST_F(PagerTest, EditsDuringAWriteAreNotLost) {
  const fs::path path = copy_world("edits.furrow");
  PagerConfig config;
  config.writeback_interval_s = 0;  // every update starts a write-back
  auto pager = Pager::open(path, config);
  ASSERT_TRUE(pager);
  Pager& p = **pager;
  const Viewer v = viewer_at(1000, 1000, 5);
  settle(p, v);
  const ResidentTile* r = p.find({0, 1, 1});
  ASSERT_NE(r, nullptr);
  tdb::HeightTile t = r->tile;
  for (int generation = 1; generation <= 5; ++generation) {
    for (auto& q : t.q) q += 1;
    ASSERT_TRUE(p.edit({0, 1, 1}, t));
    p.update({&v, 1});  // starts writing this generation while the last may still be in flight
  }
  ASSERT_TRUE(p.flush()) << "flush reported a failure";
  EXPECT_EQ(p.state({0, 1, 1}), TileState::kResident);
  auto db = tdb::TerrainDb::open(path);
  EXPECT_EQ(db->read_height({0, 1, 1})->q, t.q);
}

TEST_F(PagerTest, EditRefusesTilesThatDoNotHoldTheirSamples) {
  auto pager = Pager::open(dir_ / "w.furrow");
  ASSERT_TRUE(pager);
  Pager& p = **pager;
  const Viewer v = viewer_at(300, 300, 5);
  settle(p, v);
  const ResidentTile* r = p.find({0, 0, 0});
  ASSERT_NE(r, nullptr);
  tdb::HeightTile short_tile = r->tile;
  short_tile.q.resize(10);
  EXPECT_FALSE(p.edit({0, 0, 0}, short_tile));
  tdb::HeightTile other_quantum = r->tile;
  other_quantum.quantum_m = 0.001;
  EXPECT_FALSE(p.edit({0, 0, 0}, other_quantum));
  EXPECT_EQ(p.state({0, 0, 0}), TileState::kResident);
}

// --- other layers, through their loaders -------------------------------------------------------

// Soil follows the vehicles: their level-0 tiles' soil is loaded with the heights, the world's
// default soil where no soil tile is stored, the stored one elsewhere.
TEST_F(PagerTest, ALayerLoadsThroughItsLoaderWhereItsLoaderFollows) {
  const fs::path path = copy_world("soil.furrow");
  {
    tdb::SoilTile t;
    t.cells_x = t.cells_y = 256;
    t.palette = {"mud"};
    const TileId id{0, 1, 0};
    write_soil(path, t, {&id, 1});
  }
  auto pager = Pager::open(path);
  ASSERT_TRUE(pager);
  Pager& p = **pager;
  ASSERT_TRUE(p.add_layer(make_soil_loader()));
  EXPECT_FALSE(p.add_layer(make_soil_loader()));  // once
  EXPECT_TRUE(p.pages(tdb::Layer::kSoil));
  EXPECT_FALSE(p.pages(tdb::Layer::kDust));
  VehicleRequest car;
  car.x_m = 512;  // on the border of tiles 0/0/0 and 0/1/0
  car.y_m = 100;
  p.update({}, {&car, 1});
  p.drain();
  p.update({}, {&car, 1});
  const tdb::SoilTile* west = find_soil(p, {0, 0, 0});
  const tdb::SoilTile* east = find_soil(p, {0, 1, 0});
  ASSERT_NE(west, nullptr);
  ASSERT_NE(east, nullptr);
  EXPECT_EQ(west->palette, std::vector<std::string>{p.meta().default_soil});
  EXPECT_EQ(west->cells_x, 256u);
  EXPECT_EQ(east->palette, std::vector<std::string>{"mud"});
  EXPECT_EQ(p.state(tdb::Layer::kSoil, {0, 5, 5}), TileState::kUnloaded);  // far from the car
  EXPECT_GE(p.stats().layer_tiles_loaded, 2u);
}

// One budget for every layer: soil tiles count, and the least recently used go first whatever
// their layer; an explicit request loads a tile no loader follows.
TEST_F(PagerTest, OneBudgetAcrossLayers) {
  const fs::path path = copy_world("budget.furrow");
  PagerConfig config;
  config.budget_bytes = 12 * kTileBytes;
  auto pager = soil_pager(path, config);
  ASSERT_TRUE(pager);
  Pager& p = *pager;
  for (int k = 0; k < 8; ++k) {
    VehicleRequest car;
    car.x_m = 256 + 512.0 * k;
    car.y_m = 256 + 512.0 * k;
    p.update({}, {&car, 1});
    p.drain();
    p.update({}, {&car, 1});
    ASSERT_NE(find_soil(p, {0, static_cast<std::uint32_t>(k), static_cast<std::uint32_t>(k)}), nullptr) << k;
    EXPECT_LE(p.stats().resident_bytes, config.budget_bytes + p.stats().pinned_bytes);
  }
  EXPECT_GT(p.stats().tiles_evicted, 0u);
  EXPECT_EQ(p.state(tdb::Layer::kSoil, {0, 0, 0}), TileState::kUnloaded);  // evicted with its heights
  const LayerRequest ask{tdb::Layer::kSoil, {0, 3, 6}, 1e6};
  p.update({}, {}, {}, {&ask, 1});
  p.drain();
  EXPECT_NE(find_soil(p, {0, 3, 6}), nullptr);
}

// Edited layer tiles are written back like heights: batched, before eviction, on flush; a
// reopened world reads the edit.
TEST_F(PagerTest, EditedLayerTilesAreWrittenBack) {
  const fs::path path = copy_world("soil_edit.furrow");
  {
    auto pager = Pager::open(path);
    ASSERT_TRUE(pager);
    Pager& p = **pager;
    ASSERT_TRUE(p.add_layer(make_soil_loader()));
    EXPECT_FALSE(p.edit(tdb::Layer::kSoil, {0, 2, 2}, std::make_shared<SoilContent>()));  // not resident
    const LayerRequest ask{tdb::Layer::kSoil, {0, 2, 2}, 1e6};
    p.update({}, {}, {}, {&ask, 1});
    p.drain();
    const tdb::SoilTile* t = find_soil(p, {0, 2, 2});
    ASSERT_NE(t, nullptr);
    auto edited = std::make_shared<SoilContent>();
    edited->tile = *t;
    edited->tile.palette = {"sand", "snow"};
    edited->tile.ids.assign(std::size_t{256} * 256, 0);
    edited->tile.ids[5] = 1;
    ASSERT_TRUE(p.edit(tdb::Layer::kSoil, {0, 2, 2}, edited));
    EXPECT_EQ(p.state(tdb::Layer::kSoil, {0, 2, 2}), TileState::kDirty);
    ASSERT_TRUE(p.flush());
    EXPECT_EQ(p.state(tdb::Layer::kSoil, {0, 2, 2}), TileState::kResident);
  }
  auto db = tdb::TerrainDb::open(path);
  ASSERT_TRUE(db);
  auto blob = db->read_blob(tdb::Layer::kSoil, {0, 2, 2});
  ASSERT_TRUE(blob);
  auto t = tdb::decode_soil_tile(*blob);
  ASSERT_TRUE(t);
  EXPECT_EQ(t->palette, (std::vector<std::string>{"sand", "snow"}));
  EXPECT_EQ(t->soil_at(5, 0), "snow");
  EXPECT_EQ(t->soil_at(6, 0), "sand");
}

// Edits that grow layer tiles (a uniform soil tile made a full one, 64 kB) keep the budget: the
// least recently used clean tiles make room, never the tile edited, and nothing dirty is lost.
TEST_F(PagerTest, EditsThatGrowTilesKeepTheBudget) {
  const fs::path path = copy_world("soil_grow.furrow");
  PagerConfig config;
  config.budget_bytes = 12 * kTileBytes;
  auto pager = soil_pager(path, config);
  ASSERT_TRUE(pager);
  Pager& p = *pager;
  settle(p, viewer_at(2000, 2000, 30));  // heights fill most of the budget
  std::vector<LayerRequest> asks;
  for (std::uint32_t x = 0; x < 8; ++x)
    for (std::uint32_t y = 0; y < 8; ++y) asks.push_back({tdb::Layer::kSoil, {0, x, y}, 1e6});
  p.update({}, {}, {}, asks);
  p.drain();
  p.update({}, {}, {}, asks);
  std::uint32_t edited = 0;
  std::vector<TileId> edits;
  for (const auto& ask : asks) {
    if (edited == 30) break;  // 1.9 MB dirty: within the budget (dirty tiles wait for the write-back)
    const tdb::SoilTile* t = find_soil(p, ask.id);
    if (!t) continue;
    auto grown = std::make_shared<SoilContent>();
    grown->tile = *t;
    grown->tile.palette = {"sand", "snow"};
    grown->tile.ids.assign(std::size_t{256} * 256, 0);
    grown->tile.ids[5] = 1;
    ASSERT_TRUE(p.edit(tdb::Layer::kSoil, ask.id, grown));
    ++edited;
    edits.push_back(ask.id);
    EXPECT_EQ(p.state(tdb::Layer::kSoil, ask.id), TileState::kDirty);
    EXPECT_LE(p.stats().resident_bytes, config.budget_bytes) << ask.id.to_string();
  }
  EXPECT_GE(edited, 20u);  // more than the budget holds beside the heights
  EXPECT_GT(p.stats().tiles_evicted, 0u);
  ASSERT_TRUE(p.flush());
  auto db = tdb::TerrainDb::open(path);
  ASSERT_TRUE(db);
  for (const TileId& id : edits) {  // every edit written
    auto blob = db->read_blob(tdb::Layer::kSoil, id);
    ASSERT_TRUE(blob) << id.to_string();
    auto t = tdb::decode_soil_tile(*blob);
    ASSERT_TRUE(t) << id.to_string();
    EXPECT_EQ(t->palette.size(), 2u) << id.to_string();
  }
}

TEST_F(PagerTest, ACorruptLayerTileFailsOnceNamingItsLayer) {
  const fs::path path = copy_world("soil_bad.furrow");
  {
    auto db = tdb::TerrainDb::open(path, tdb::OpenMode::kReadWrite);
    tdb::TileWrite w;
    w.layer = tdb::Layer::kSoil;
    w.id = {0, 1, 1};
    w.blob = {'F', 'R', 'L', 'B', 1, 2, 3};
    ASSERT_TRUE(db->write_tiles({&w, 1}));
  }
  auto pager = Pager::open(path);
  ASSERT_TRUE(pager);
  Pager& p = **pager;
  ASSERT_TRUE(p.add_layer(make_soil_loader()));
  const LayerRequest ask{tdb::Layer::kSoil, {0, 1, 1}, 1e6};
  for (int f = 0; f < 4; ++f) {
    p.update({}, {}, {}, {&ask, 1});
    p.drain();
  }
  EXPECT_EQ(p.state(tdb::Layer::kSoil, {0, 1, 1}), TileState::kFailed);
  ASSERT_EQ(p.stats().failures.size(), 1u);
  EXPECT_NE(p.stats().failures[0].find("soil tile 0/1/1"), std::string::npos) << p.stats().failures[0];
  EXPECT_EQ(p.stats().tiles_failed, 1u);
}

// A module's own height overlay, through the seam alone: a layer (here the dust layer's id) whose
// tiles hold one int32, centimetres to raise the tile by. Tiles with an overlay tile load raised
// (the coarsest level too, at open), keep what was applied, and count it in the budget; others
// load as stored; a damaged overlay tile fails its height tile once, naming it; the pager
// refuses edits, and overlays of heights or the same layer twice.
struct RaiseContent final : LayerContent {
  std::int32_t cm = 0;
  std::uint64_t bytes() const override { return 100000; }  // large enough to see in the budget
};
class RaiseOverlay final : public HeightOverlay {
 public:
  explicit RaiseOverlay(tdb::Layer layer = tdb::Layer::kDust, bool reshape = false) : layer_(layer), reshape_(reshape) {}
  tdb::Layer layer() const override { return layer_; }
  const char* name() const override { return "raise"; }
  std::uint64_t expected_bytes(const tdb::WorldMeta&) const override { return 0; }
  Result<std::shared_ptr<const LayerContent>> apply(TileId id, std::span<const std::uint8_t> blob, bool present, tdb::HeightTile& t,
                                                   const tdb::WorldMeta&) const override {
    if (!present) return std::shared_ptr<const LayerContent>{};
    if (blob.size() != 4) return make_error(ErrorCode::kCorrupt, "raise tile " + id.to_string() + ": not 4 bytes");
    auto c = std::make_shared<RaiseContent>();
    std::memcpy(&c->cm, blob.data(), 4);
    const std::int32_t dq = static_cast<std::int32_t>(std::lround(c->cm * 0.01 / t.quantum_m));
    for (auto& q : t.q) q += dq;
    if (reshape_) t.q.pop_back(), --t.height;  // a broken overlay: the pager must refuse it
    return std::shared_ptr<const LayerContent>(std::move(c));  // the pager computes min_q, max_q
  }

 private:
  tdb::Layer layer_;
  bool reshape_;
};

TEST_F(PagerTest, AHeightOverlayChangesTheTilesItHasAsTheyLoad) {
  const fs::path path = copy_world("overlay.furrow");
  const std::uint32_t top = 3;  // the world's coarsest level (4 levels)
  std::vector<tdb::HeightTile> stored;
  {
    auto db = tdb::TerrainDb::open(path, tdb::OpenMode::kReadWrite);
    ASSERT_TRUE(db);
    ASSERT_EQ(db->meta().levels, top + 1);
    std::vector<tdb::TileWrite> w(3);
    const std::int32_t raise = 250, bad_raise = 0;
    w[0].layer = w[1].layer = w[2].layer = tdb::Layer::kDust;
    w[0].id = {0, 1, 1};
    w[0].blob.resize(4);
    std::memcpy(w[0].blob.data(), &raise, 4);
    w[1].id = {top, 0, 0};
    w[1].blob = w[0].blob;
    w[2].id = {0, 2, 1};
    w[2].blob.resize(3);  // damaged
    std::memcpy(w[2].blob.data(), &bad_raise, 3);
    ASSERT_TRUE(db->write_tiles(w));
    for (TileId id : {TileId{0, 1, 1}, TileId{0, 0, 1}, TileId{top, 0, 0}}) stored.push_back(*db->read_height(id));
  }
  PagerConfig config;
  config.height_overlays.push_back(std::make_shared<RaiseOverlay>());
  auto pager = Pager::open(path, config);
  ASSERT_TRUE(pager) << pager.error().message;
  Pager& p = **pager;
  EXPECT_EQ(p.stats().overlay_tiles_applied, 1u);  // the coarsest level's, at open
  const ResidentTile* coarse = p.find({top, 0, 0});
  ASSERT_NE(coarse, nullptr);
  ASSERT_NE(coarse->overlay(tdb::Layer::kDust), nullptr);
  EXPECT_EQ(coarse->tile.q[100], stored[2].q[100] + 250);
  for (TileId id : {TileId{0, 1, 1}, TileId{0, 0, 1}, TileId{0, 2, 1}}) {
    RegionRequest r{0, id.x * 512.0 + 10, id.y * 512.0 + 10, id.x * 512.0 + 20, id.y * 512.0 + 20, 1e6};
    for (int f = 0; f < 3; ++f) {
      p.update({}, {}, {&r, 1});
      p.drain();
    }
  }
  const ResidentTile* raised = p.find({0, 1, 1});
  const ResidentTile* plain = p.find({0, 0, 1});
  ASSERT_NE(raised, nullptr);
  ASSERT_NE(plain, nullptr);
  for (std::size_t k : {std::size_t{0}, std::size_t{1000}, raised->tile.q.size() - 1}) {
    EXPECT_EQ(raised->tile.q[k], stored[0].q[k] + 250) << k;  // 2.5 m at a quantum of 0.01 m
    EXPECT_EQ(plain->tile.q[k], stored[1].q[k]) << k;
  }
  EXPECT_EQ(raised->tile.min_q, stored[0].min_q + 250);  // computed by the pager
  EXPECT_EQ(raised->tile.max_q, stored[0].max_q + 250);
  ASSERT_NE(raised->overlay(tdb::Layer::kDust), nullptr);
  EXPECT_EQ(static_cast<const RaiseContent*>(raised->overlay(tdb::Layer::kDust))->cm, 250);
  EXPECT_TRUE(plain->overlays.empty());
  EXPECT_EQ(find_relief(*raised), nullptr);  // not the relief's
  auto h = p.height_at(1 * 512.0 + 15, 1 * 512.0 + 15, 0);
  ASSERT_TRUE(h);
  EXPECT_EQ(p.stats().overlay_tiles_applied, 2u);
  // The damaged overlay tile failed its height tile, once, naming it.
  EXPECT_EQ(p.state({0, 2, 1}), TileState::kFailed);
  ASSERT_EQ(p.stats().failures.size(), 1u);
  EXPECT_NE(p.stats().failures[0].find("raise tile 0/2/1"), std::string::npos) << p.stats().failures[0];
  // What the overlay kept counts in the budget: resident bytes are the tiles' and the contents'.
  std::uint64_t tiles = 0;
  for (TileId id : p.resident_tiles()) tiles += p.find(id)->tile.q.size() * sizeof(std::int32_t);
  EXPECT_GE(p.stats().resident_bytes, tiles + 2 * 100000);
  // Its samples are not the stored heights: no edits.
  const Status edit = p.edit(raised->id, raised->tile);
  ASSERT_FALSE(edit);
  EXPECT_NE(edit.error().message.find("raise"), std::string::npos) << edit.error().message;
  // The overlay's layer is not paged on its own beside it (its resident copy would go stale).
  struct DustLoader final : LayerLoader {
    tdb::Layer layer() const override { return tdb::Layer::kDust; }
    const char* name() const override { return "dust"; }
    std::uint64_t expected_bytes(const tdb::WorldMeta&) const override { return 64; }
    Result<std::shared_ptr<const LayerContent>> decode(TileId, std::span<const std::uint8_t>, bool, const tdb::WorldMeta&) const override {
      return std::shared_ptr<const LayerContent>{};
    }
    Result<tdb::TileWrite> encode(TileId, const LayerContent&, const tdb::WorldMeta&) const override { return tdb::TileWrite{}; }
  };
  EXPECT_FALSE(p.add_layer(std::make_unique<DustLoader>()));
  EXPECT_TRUE(p.add_layer(make_soil_loader()));
  // An overlay that changes a tile's shape fails that tile, naming the overlay.
  {
    PagerConfig c;
    c.height_overlays.push_back(std::make_shared<RaiseOverlay>(tdb::Layer::kDust, true));
    auto broken = Pager::open(path, c);
    ASSERT_FALSE(broken);  // the coarsest level's tile has an overlay tile: open fails
    EXPECT_NE(broken.error().message.find("'raise' changed the shape"), std::string::npos) << broken.error().message;
  }
  // Overlays of heights, empty ones, or of one layer twice are refused at open.
  for (const std::vector<std::shared_ptr<const HeightOverlay>>& bad :
       {std::vector<std::shared_ptr<const HeightOverlay>>{std::make_shared<RaiseOverlay>(tdb::Layer::kHeight)},
        std::vector<std::shared_ptr<const HeightOverlay>>{nullptr},
        std::vector<std::shared_ptr<const HeightOverlay>>{std::make_shared<RaiseOverlay>(), std::make_shared<RaiseOverlay>()}}) {
    PagerConfig c;
    c.height_overlays = bad;
    auto refused = Pager::open(path, c);
    ASSERT_FALSE(refused);
    EXPECT_EQ(refused.error().code, ErrorCode::kInvalidArgument);
  }
}

// The relief as a height overlay: a damaged relief tile, or one of another size than its height
// tile, fails that height tile once, naming the relief tile; the others load lowered or as stored.
TEST_F(PagerTest, ADamagedReliefTileFailsTheHeightTileItLowers) {
  const fs::path path = copy_world("relief_bad.furrow");
  {
    auto db = tdb::TerrainDb::open(path, tdb::OpenMode::kReadWrite);
    ASSERT_TRUE(db);
    tdb::ReliefTile small;
    small.width = small.height = 100;
    small.depth_mm.assign(100 * 100, 0);
    small.coverage.assign(100 * 100, 0);
    std::vector<tdb::TileWrite> w(2);
    w[0].layer = w[1].layer = tdb::Layer::kRelief;
    w[0].id = {0, 1, 0};
    w[0].blob = {'F', 'R', 'L', 'B', 5, 1, 2, 3};
    w[1].id = {0, 2, 0};
    w[1].blob = tdb::encode_relief_tile(small);
    ASSERT_TRUE(db->write_tiles(w));
  }
  PagerConfig config;
  config.height_overlays.push_back(make_relief_overlay());
  auto pager = Pager::open(path, config);
  ASSERT_TRUE(pager) << pager.error().message;
  Pager& p = **pager;
  RegionRequest r{0, 10, 10, 1500, 20, 1e6};  // tiles 0/0/0 .. 0/2/0
  for (int f = 0; f < 4; ++f) {
    p.update({}, {}, {&r, 1});
    p.drain();
  }
  EXPECT_EQ(p.state({0, 0, 0}), TileState::kResident);
  EXPECT_EQ(p.state({0, 1, 0}), TileState::kFailed);
  EXPECT_EQ(p.state({0, 2, 0}), TileState::kFailed);
  ASSERT_EQ(p.stats().failures.size(), 2u);
  std::string all = p.stats().failures[0] + " | " + p.stats().failures[1];
  EXPECT_NE(all.find("relief tile 0/1/0"), std::string::npos) << all;
  EXPECT_NE(all.find("relief tile 0/2/0"), std::string::npos) << all;
  EXPECT_EQ(find_relief(*p.find({0, 0, 0})), nullptr);  // no relief tile there
}

TEST(PagerOpen, BadInput) {
  EXPECT_FALSE(Pager::open("/nonexistent/world.furrow"));
  PagerConfig zero;
  zero.budget_bytes = 0;
  EXPECT_FALSE(Pager::open("/nonexistent/world.furrow", zero));
}

}  // namespace
}  // namespace furrow::stream

// lod: clipmap levels against full rebuilds, nesting, crack-free ring meshes, precision far
// from the origin, cropping under a budget, and levels switched off for a high viewer.

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <filesystem>
#include <map>

#include "furrow/lod/clipmap.h"
#include "furrow/preprocess/synth.h"

namespace furrow::lod {
namespace {

namespace fs = std::filesystem;

class ClipmapTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = fs::temp_directory_path() / ("furrow_clipmap_" + std::to_string(::getpid()));
    fs::create_directories(dir_);
    pre::SynthParams p;
    p.size = 2049;
    p.spacing_m = 2.0;
    p.seed = 9;
    pre::SynthOptions o;
    o.overwrite = true;
    ASSERT_TRUE(pre::synth_world(dir_ / "w.furrow", p, o));
  }
  static void TearDownTestSuite() { std::error_code ec; fs::remove_all(dir_, ec); }

  // Streams what the clipmap needs at (x, y) and waits for it.
  static void stream_for(const Clipmap& c, stream::Pager& pager, double x, double y, double agl) {
    std::vector<stream::RegionRequest> regions;
    for (const auto& r : c.needed_regions(x, y, agl)) regions.push_back({r.pyramid_level, r.x0_m, r.y0_m, r.x1_m, r.y1_m, r.priority});
    pager.update({}, {}, regions);
    pager.drain();
    pager.update({}, {}, regions);
  }

  static ClipmapConfig small_config() {
    ClipmapConfig c;
    c.levels = 6;  // two more than the world's 4 pyramid levels: strided sampling of the top
    c.n = 63;
    c.fill_budget_samples = 1u << 30;
    return c;
  }

  static fs::path dir_;
};
fs::path ClipmapTest::dir_;

bool bits_equal(float a, float b) { return std::memcmp(&a, &b, sizeof a) == 0; }

TEST_F(ClipmapTest, IncrementalUpdatesEqualAFullRebuildBitForBit) {
  auto pager = stream::Pager::open(dir_ / "w.furrow");
  ASSERT_TRUE(pager);
  Clipmap inc((*pager)->meta(), small_config());
  // A path with moves of every size: sub-sample, a few samples, diagonal, and a jump.
  const std::vector<std::pair<double, double>> path = {{1000, 1000}, {1001, 1000}, {1007, 1003}, {1030, 990},
                                                       {1100, 1150}, {1180, 1160}, {3500, 3600}, {3490, 3610}};
  for (const auto& [x, y] : path) {
    stream_for(inc, **pager, x, y, 5);
    const ClipmapStats st = inc.update(x, y, 5, **pager);
    EXPECT_EQ(st.cropped, 0u);
    Clipmap full((*pager)->meta(), small_config());
    for (std::uint32_t l = 0; l < inc.levels(); ++l) {
      const ClipLevel& lv = inc.level(l);
      ASSERT_TRUE(lv.valid) << "level " << l;
      ASSERT_TRUE(full.rebuild(l, lv.origin_i, lv.origin_j, **pager));
      for (std::int64_t j = lv.origin_j; j < lv.origin_j + inc.n(); ++j)
        for (std::int64_t i = lv.origin_i; i < lv.origin_i + inc.n(); ++i)
          ASSERT_TRUE(bits_equal(inc.sample(l, i, j), full.sample(l, i, j))) << "level " << l << " sample " << i << "," << j;
    }
  }
}

// A height tile swapped under a still clipmap (another host's version, or an edit) shows only
// after invalidate(): then the level it feeds equals a full rebuild again, bit for bit, and the
// other levels are untouched.
TEST_F(ClipmapTest, AnInvalidatedTileIsFilledAgain) {
  fs::copy_file(dir_ / "w.furrow", dir_ / "edit.furrow", fs::copy_options::overwrite_existing);
  stream::PagerConfig pc;
  pc.writeback_interval_s = 1e9;  // the copy is never written while the test looks
  auto pager = stream::Pager::open(dir_ / "edit.furrow", pc);
  ASSERT_TRUE(pager);
  Clipmap clip((*pager)->meta(), small_config());
  const double x = 1000, y = 1000;
  stream_for(clip, **pager, x, y, 5);
  ASSERT_EQ(clip.update(x, y, 5, **pager).cropped, 0u);
  const tdb::TileId id{0, 1, 1};  // 2 m samples, 256-sample tiles: (1000, 1000) lies in it
  const stream::ResidentTile* t = (**pager).find(id);
  ASSERT_NE(t, nullptr);
  tdb::HeightTile raised = t->tile;
  for (auto& q : raised.q) q += 500;  // 5 m up
  raised.min_q += 500, raised.max_q += 500;
  ASSERT_TRUE((**pager).edit(id, raised));
  auto differs = [&](std::uint32_t l) {
    Clipmap full((*pager)->meta(), small_config());
    const ClipLevel& lv = clip.level(l);
    EXPECT_TRUE(full.rebuild(l, lv.origin_i, lv.origin_j, **pager));
    std::uint64_t n = 0;
    for (std::int64_t j = lv.origin_j; j < lv.origin_j + clip.n(); ++j)
      for (std::int64_t i = lv.origin_i; i < lv.origin_i + clip.n(); ++i) n += !bits_equal(clip.sample(l, i, j), full.sample(l, i, j));
    return n;
  };
  clip.update(x, y, 5, **pager);
  EXPECT_GT(differs(0), 1000u);  // not seen yet: the window did not move
  clip.invalidate(id);
  EXPECT_GT(clip.pending_refills(), 0u);
  (void)clip.take_dirty(0);
  clip.update(x, y, 5, **pager);
  EXPECT_EQ(clip.pending_refills(), 0u);
  for (std::uint32_t l = 0; l < clip.levels(); ++l) EXPECT_EQ(differs(l), 0u) << "level " << l;
  EXPECT_FALSE(clip.take_dirty(0).empty());  // the renderer uploads the refilled samples
}

TEST_F(ClipmapTest, CoarseAndFineLevelsAgreeAtSharedSamples) {
  auto pager = stream::Pager::open(dir_ / "w.furrow");
  ASSERT_TRUE(pager);
  Clipmap c((*pager)->meta(), small_config());
  stream_for(c, **pager, 1500, 2100, 5);
  c.update(1500, 2100, 5, **pager);
  for (std::uint32_t l = 0; l + 1 < c.levels(); ++l) {
    const ClipLevel& f = c.level(l);
    const ClipLevel& k = c.level(l + 1);
    // The fine window lies inside the coarse one.
    const IRect hole = hole_of(f, k, c.n());
    EXPECT_GE(hole.x0, 1);
    EXPECT_GE(hole.y0, 1);
    EXPECT_LE(hole.x1, c.n() - 2);
    EXPECT_LE(hole.y1, c.n() - 2);
    int shared = 0;
    for (std::int64_t j = f.origin_j; j < f.origin_j + c.n(); j += 2)
      for (std::int64_t i = f.origin_i; i < f.origin_i + c.n(); i += 2) {
        ASSERT_TRUE(bits_equal(c.sample(l, i, j), c.sample(l + 1, i / 2, j / 2))) << l << ": " << i << "," << j;
        ++shared;
      }
    EXPECT_EQ(shared, 32 * 32);
  }
}

// Every level's mesh, with vertices keyed by exact finest-level half-units: each interior edge
// has exactly two triangles, the only border is the coarsest window's, positions shared by two
// levels have bit-identical heights, and the projected area is the coarsest window's. At 63
// samples a level and at 255, whose rows are numbered further apart than they are long (the
// vertex cache's layout, build_level_mesh).
TEST_F(ClipmapTest, RingMeshesAreCrackFree) {
  auto pager = stream::Pager::open(dir_ / "w.furrow");
  ASSERT_TRUE(pager);
  for (const std::uint32_t n : {63u, 255u}) {
    ClipmapConfig config = small_config();
    config.n = n;
    if (n > 63) config.levels = 4;
    Clipmap c((*pager)->meta(), config);
    if (n > 63) {
      EXPECT_GT(build_level_mesh(n, std::nullopt).vertices.size() / 2, std::size_t{n} * n);  // padded rows
    }
    for (const auto& [x, y] : {std::pair{1500.0, 2100.0}, std::pair{1503.0, 2098.0}, std::pair{977.0, 3001.0}}) {
      stream_for(c, **pager, x, y, 5);
      c.update(x, y, 5, **pager);
      using Key = std::pair<std::int64_t, std::int64_t>;
      std::map<Key, float> height_at;
      std::map<std::pair<Key, Key>, int> edges;
      double area = 0;
      const std::uint32_t finest = 0, coarsest = c.levels() - 1;
      for (std::uint32_t l = finest; l <= coarsest; ++l) {
        const ClipLevel& lv = c.level(l);
        ASSERT_TRUE(lv.active);
        std::optional<IRect> hole;
        if (l > finest) hole = hole_of(c.level(l - 1), lv, c.n());
        const LevelMesh mesh = build_level_mesh(c.n(), hole);
        std::vector<Key> keys;
        std::vector<bool> used(mesh.vertices.size() / 2, false);
        for (const std::uint32_t idx : mesh.indices) used[idx] = true;
        for (std::size_t v = 0; v < mesh.vertices.size(); v += 2) {
          const std::int64_t hx = 2 * lv.origin_i + mesh.vertices[v], hy = 2 * lv.origin_j + mesh.vertices[v + 1];
          const Key key{hx << l, hy << l};  // finest half-units
          keys.push_back(key);
          if (!used[v / 2]) continue;  // grid vertices under the hole are never drawn
          const float z = c.vertex_height(l, hx, hy);
          auto [it, inserted] = height_at.emplace(key, z);
          if (!inserted) {
            ASSERT_TRUE(bits_equal(it->second, z)) << "level " << l << " vertex " << hx << "," << hy;
          }
        }
        for (std::size_t t = 0; t < mesh.indices.size(); t += 3) {
          const Key a = keys[mesh.indices[t]], b = keys[mesh.indices[t + 1]], d = keys[mesh.indices[t + 2]];
          const double cross = static_cast<double>(b.first - a.first) * static_cast<double>(d.second - a.second) -
                               static_cast<double>(b.second - a.second) * static_cast<double>(d.first - a.first);
          ASSERT_GT(cross, 0) << "triangle not counter-clockwise seen from above";
          area += cross / 2;
          for (auto [p, q] : {std::pair{a, b}, std::pair{b, d}, std::pair{d, a}}) ++edges[p < q ? std::pair{p, q} : std::pair{q, p}];
        }
      }
      const ClipLevel& top = c.level(coarsest);
      const std::int64_t x0 = (2 * top.origin_i) << coarsest, y0 = (2 * top.origin_j) << coarsest;
      const std::int64_t side = (2 * std::int64_t{c.n() - 1}) << coarsest;
      EXPECT_DOUBLE_EQ(area, static_cast<double>(side) * static_cast<double>(side));
      for (const auto& [e, count] : edges) {
        const auto on_border = [&](const Key& k) {
          return k.first == x0 || k.first == x0 + side || k.second == y0 || k.second == y0 + side;
        };
        const bool border = on_border(e.first) && on_border(e.second) &&
                            (e.first.first == e.second.first || e.first.second == e.second.second);
        ASSERT_EQ(count, border ? 1 : 2) << "edge (" << e.first.first << "," << e.first.second << ")-(" << e.second.first << ","
                                         << e.second.second << ")";
      }
    }
  }
}

// A block's height range holds every height drawn at its vertices (the renderer culls blocks
// by it: a range too narrow would leave a hole in the frame), and is no wider than its samples'
// and its parent's.
TEST_F(ClipmapTest, BlockHeightRangesHoldTheirVertices) {
  auto pager = stream::Pager::open(dir_ / "w.furrow");
  ASSERT_TRUE(pager);
  Clipmap c((*pager)->meta(), small_config());
  for (const auto& [x, y] : {std::pair{1500.0, 2100.0}, std::pair{977.3, 3001.9}}) {
    stream_for(c, **pager, x, y, 5);
    c.update(x, y, 5, **pager);
    std::size_t checked = 0, narrower = 0;
    for (std::uint32_t l = 0; l < c.levels(); ++l) {
      const ClipLevel& lv = c.level(l);
      ASSERT_TRUE(lv.valid);
      std::optional<IRect> hole;
      if (l > 0) hole = hole_of(c.level(l - 1), lv, c.n());
      const LevelMesh mesh = build_level_mesh(c.n(), hole);
      float level_lo = std::numeric_limits<float>::infinity(), level_hi = -level_lo;
      for (const float z : lv.heights) level_lo = std::min(level_lo, z), level_hi = std::max(level_hi, z);
      for (const auto& b : mesh.blocks) {
        const auto [lo, hi] = c.height_range(l, b.cells);
        ASSERT_TRUE(std::isfinite(lo) && std::isfinite(hi) && lo <= hi);
        if (l + 1 == c.levels()) {  // no parent: within the level's own heights (and the margin)
          EXPECT_GE(lo, level_lo - 1e-3f);
          EXPECT_LE(hi, level_hi + 1e-3f);
        }
        narrower += hi - lo < level_hi - level_lo;
        for (std::uint32_t k = b.first; k < b.first + b.count; ++k) {
          const std::uint32_t v = mesh.indices[k];
          const std::int64_t hx = 2 * lv.origin_i + mesh.vertices[2 * v], hy = 2 * lv.origin_j + mesh.vertices[2 * v + 1];
          const float z = c.vertex_height(l, hx, hy);
          ASSERT_GE(z, lo) << "level " << l << " vertex " << hx << "," << hy;
          ASSERT_LE(z, hi) << "level " << l << " vertex " << hx << "," << hy;
          ++checked;
        }
      }
    }
    EXPECT_GT(checked, 100000u);
    EXPECT_GT(narrower, 0u);
  }
  // A level not filled has no range.
  Clipmap empty((*pager)->meta(), small_config());
  EXPECT_FALSE(std::isfinite(empty.height_range(0, IRect{0, 0, 8, 8}).first));
}

TEST(ClipmapPrecision, CameraRelativePositionsHoldFarFromTheOrigin) {
  tdb::WorldMeta m;
  m.spacing_x_m = m.spacing_y_m = 0.3;  // not a power of two: world-space floats would round
  constexpr double kFar_m = 1.0e6;
  constexpr double kTolerance_m = 1e-3;
  const double cam_x = kFar_m + 0.37, cam_y = kFar_m + 12.61;
  const CameraOrigin cam = camera_origin(m, cam_x, cam_y);
  double worst = 0, naive_worst = 0;
  for (std::int64_t d = -4000; d <= 4000; d += 7) {
    const std::int64_t far_h = static_cast<std::int64_t>(kFar_m / 0.15);
    const std::int64_t hx = far_h + d, hy = far_h - 3 * d;
    const auto [rx, ry] = relative_xy(m, cam, hx, hy);
    const double ex = static_cast<double>(hx) * 0.15 - cam_x, ey = static_cast<double>(hy) * 0.15 - cam_y;
    worst = std::max({worst, std::fabs(static_cast<double>(rx) - ex), std::fabs(static_cast<double>(ry) - ey)});
    const float naive = static_cast<float>(static_cast<double>(hx) * 0.15) - static_cast<float>(cam_x);
    naive_worst = std::max(naive_worst, std::fabs(static_cast<double>(naive) - ex));
  }
  EXPECT_LT(worst, kTolerance_m) << worst;
  EXPECT_GT(naive_worst, 10 * kTolerance_m) << naive_worst;  // what world-space floats would have given
}

TEST_F(ClipmapTest, FineLevelsAreCroppedUnderATightBudgetAndCatchUp) {
  auto pager = stream::Pager::open(dir_ / "w.furrow");
  ASSERT_TRUE(pager);
  ClipmapConfig cfg = small_config();
  cfg.fill_budget_samples = 63 * 63 + 10;  // one full level per frame
  Clipmap c((*pager)->meta(), cfg);
  stream_for(c, **pager, 2000, 2000, 5);
  ClipmapStats first = c.update(2000, 2000, 5, **pager);
  EXPECT_GT(first.cropped, 0u);
  EXPECT_GT(first.finest_active, 0u);
  for (int f = 0; f < 10; ++f) c.update(2000, 2000, 5, **pager);
  const ClipmapStats later = c.update(2000, 2000, 5, **pager);
  EXPECT_EQ(later.cropped, 0u);
  EXPECT_EQ(later.finest_active, 0u);
}

TEST_F(ClipmapTest, LevelsTooFineForAHighViewerAreOff) {
  auto pager = stream::Pager::open(dir_ / "w.furrow");
  ASSERT_TRUE(pager);
  Clipmap c((*pager)->meta(), small_config());
  // Level extents: 62 * 2 m * 2^l. At 1 km only the levels at least 4 km wide are wanted.
  stream_for(c, **pager, 2000, 2000, 1000);
  const ClipmapStats st = c.update(2000, 2000, 1000, **pager);
  EXPECT_FALSE(c.level(0).active);
  EXPECT_FALSE(c.level(2).active);
  EXPECT_TRUE(c.level(5).active);
  EXPECT_EQ(st.cropped, 0u);
  EXPECT_EQ(st.finest_active, 5u);
}

}  // namespace
}  // namespace furrow::lod

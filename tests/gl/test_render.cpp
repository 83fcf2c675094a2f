// GL tests on llvmpipe (headless EGL): the terrain vertex shader against its CPU reference
// through transform feedback, and a golden image under max/mean thresholds.

#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <functional>
#include <random>

#include "furrow/lod/clipmap.h"
#include "furrow/mesh/mesh.h"
#include "furrow/ocean/surface_mesh.h"
#include "furrow/preprocess/synth.h"
#include "furrow/render/context.h"
#include "furrow/render/image.h"
#include "furrow/render/terrain_renderer.h"
#include "furrow/render/track_mesh.h"
#include "furrow/streaming/layer_loaders.h"
#include "furrow/terrain_db/database.h"
#include "furrow/terrain_db/grid_layers.h"
#include "furrow/vehicles/trail.h"

namespace furrow::render {
namespace {

namespace fs = std::filesystem;

class GlTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = fs::temp_directory_path() / ("furrow_gl_" + std::to_string(::getpid()));
    fs::create_directories(dir_);
    pre::SynthParams p;
    p.size = 2049;
    p.spacing_m = 4.0;
    p.seed = 7;
    pre::SynthOptions o;
    o.overwrite = true;
    ASSERT_TRUE(pre::synth_world(dir_ / "w.furrow", p, o));
    auto ctx = GlContext::create_headless();
    ASSERT_TRUE(ctx) << ctx.error().message;
    context_ = new GlContext(std::move(*ctx));
  }
  static void TearDownTestSuite() {
    delete context_;
    std::error_code ec;
    fs::remove_all(dir_, ec);
  }

  // A clipmap streamed and filled around (x, y).
  static std::unique_ptr<lod::Clipmap> filled(stream::Pager& pager, double x, double y, double agl, std::uint32_t n = 63) {
    lod::ClipmapConfig cfg;
    cfg.levels = 7;
    cfg.n = n;
    cfg.fill_budget_samples = 1u << 30;
    auto c = std::make_unique<lod::Clipmap>(pager.meta(), cfg);
    std::vector<stream::RegionRequest> regions;
    for (const auto& r : c->needed_regions(x, y, agl)) regions.push_back({r.pyramid_level, r.x0_m, r.y0_m, r.x1_m, r.y1_m, r.priority});
    pager.update({}, {}, regions);
    pager.drain();
    pager.update({}, {}, regions);
    c->update(x, y, agl, pager);
    return c;
  }

  // A land tile of the test world (every sample above the sea), away from its edges.
  static std::optional<tdb::TileId> land_tile() {
    std::optional<tdb::TileId> land;
    auto db = tdb::TerrainDb::open(dir_ / "w.furrow");
    if (!db) return land;
    auto st = db->for_each_tile(tdb::Layer::kHeight, 0u, [&](const tdb::TileInfo& info) {
      if (!land && info.kind == tdb::TileKind::kTerrain && info.id.x > 0 && info.id.y > 0 && info.id.x < 7 && info.id.y < 7) land = info.id;
      return Status::Ok();
    });
    return st ? land : std::nullopt;
  }
  // A land tile's scene: the pager with it resident, a clipmap filled around its centre (px, py)
  // from agl metres up, its heights, its corner and spacing, and its grid as a flat mesh.
  struct LandScene {
    std::unique_ptr<stream::Pager> pager;
    std::unique_ptr<lod::Clipmap> clipmap;
    const tdb::HeightTile* heights = nullptr;
    double s = 4.0, cx = 0, cy = 0, px = 0, py = 0;
    mesh::TriMesh grid;
  };
  static std::optional<LandScene> land_scene(double agl) {
    const std::optional<tdb::TileId> land = land_tile();
    auto pager = stream::Pager::open(dir_ / "w.furrow");
    if (!land || !pager) return std::nullopt;
    LandScene sc;
    sc.pager = std::move(*pager);
    sc.cx = land->x * 256 * sc.s, sc.cy = land->y * 256 * sc.s, sc.px = sc.cx + 512, sc.py = sc.cy + 512;
    sc.clipmap = filled(*sc.pager, sc.px, sc.py, agl);
    const stream::ResidentTile* tile = sc.pager->find(*land);
    if (tile == nullptr) return std::nullopt;
    sc.heights = &tile->tile;
    const tdb::HeightTile& h = tile->tile;
    sc.grid = mesh::grid_mesh(std::vector<float>(std::size_t{h.width} * h.height, 0.0f), h.width, h.height, sc.s, sc.s);
    return sc;
  }
  // A tile's grid surface at a point of its frame (metres from its south-west corner).
  static std::function<double(double, double)> grid_surface(const tdb::HeightTile& h, double s) {
    return [&h, s](double x, double y) {
      const double fx = std::clamp(x / s, 0.0, h.width - 1.001), fy = std::clamp(y / s, 0.0, h.height - 1.001);
      const auto i = static_cast<std::uint32_t>(fx), j = static_cast<std::uint32_t>(fy);
      return tdb::cell_height(h.height_m(i, j), h.height_m(i + 1, j), h.height_m(i, j + 1), h.height_m(i + 1, j + 1), fx - i, fy - j);
    };
  }

  static fs::path dir_;
  static GlContext* context_;
};
fs::path GlTest::dir_;
GlContext* GlTest::context_ = nullptr;

TEST_F(GlTest, ContextIsOpenGl45Core) {
  EXPECT_FALSE(context_->renderer().empty());
  RecordProperty("renderer", context_->renderer());
  RecordProperty("platform", context_->platform());
}

TEST_F(GlTest, VertexShaderMatchesItsCpuReference) {
  auto pager = stream::Pager::open(dir_ / "w.furrow");
  ASSERT_TRUE(pager);
  auto c = filled(**pager, 4100.3, 3900.7, 40);
  auto r = TerrainRenderer::create(*c, 64, 64);
  ASSERT_TRUE(r) << r.error().message;
  (*r)->upload(*c);
  Camera cam;
  cam.x_m = 4100.3;
  cam.y_m = 3900.7;
  cam.z_m = 250;
  const auto& meta = (*pager)->meta();
  const lod::CameraOrigin origin = lod::camera_origin(meta, cam.x_m, cam.y_m);
  constexpr double kTolerance_m = 1e-3;
  std::size_t compared = 0;
  for (std::uint32_t l = 0; l < c->levels(); ++l) {
    ASSERT_TRUE(c->level(l).active) << l;
    std::vector<std::int32_t> half;
    const std::vector<float> gpu = (*r)->capture_level_positions(*c, cam, l, &half);
    ASSERT_EQ(gpu.size() / 3, half.size() / 2);
    double worst = 0;
    for (std::size_t v = 0; v < half.size() / 2; ++v) {
      const std::int64_t hx = 2 * c->level(l).origin_i + half[2 * v], hy = 2 * c->level(l).origin_j + half[2 * v + 1];
      const auto [rx, ry] = lod::relative_xy(meta, origin, hx << l, hy << l);
      const double rz = static_cast<double>(c->vertex_height(l, hx, hy)) - cam.z_m;
      const double gx = gpu[3 * v], gy = gpu[3 * v + 1], gz = gpu[3 * v + 2];
      worst = std::max({worst, std::fabs(gx - static_cast<double>(rx)), std::fabs(gy - static_cast<double>(ry)), std::fabs(gz - rz)});
      ++compared;
    }
    EXPECT_LT(worst, kTolerance_m) << "level " << l;
  }
  EXPECT_GT(compared, 7u * 63 * 63);
}

// The level meshes' vertex numbering suits a small direct-mapped post-transform cache (Mesa's
// draw module: llvmpipe shaded each vertex of a 255-sample level 2.6 times over before the rows
// were numbered apart): at most 0.8 vertex shader runs a triangle (a regular grid needs 0.5) at
// every level size, as the driver counts them.
TEST_F(GlTest, LevelMeshesShadeEachVertexAboutOnce) {
  auto pager = stream::Pager::open(dir_ / "w.furrow");
  ASSERT_TRUE(pager);
  for (const std::uint32_t n : {63u, 127u, 255u}) {
    auto c = filled(**pager, 4100.3, 3900.7, 300, n);
    auto r = TerrainRenderer::create(*c, 160, 96);
    ASSERT_TRUE(r) << r.error().message;
    (*r)->upload(*c);
    Camera cam;
    cam.x_m = 4100.3, cam.y_m = 3900.7, cam.z_m = 600, cam.pitch_rad = -0.6, cam.width = 160, cam.height = 96;
    const FrameStats st = (*r)->render(*c, cam);
    if (st.vertex_invocations == 0) GTEST_SKIP() << "the driver has no pipeline statistics";
    ASSERT_GT(st.triangles, 5000u) << n;
    const double per_triangle = static_cast<double>(st.vertex_invocations) / static_cast<double>(st.triangles);
    RecordProperty("vertex_runs_per_triangle_n" + std::to_string(n), std::to_string(per_triangle));
    EXPECT_GT(st.fragment_invocations, 0u) << n;
    // The bound is a CPU rasteriser's cache; a GPU reuses vertices within its own batches.
    if (context_->software()) {
      EXPECT_LT(per_triangle, 0.8) << "n " << n;
    }
  }
}

TEST_F(GlTest, FrameMatchesTheGoldenImage) {
  auto pager = stream::Pager::open(dir_ / "w.furrow");
  ASSERT_TRUE(pager);
  auto c = filled(**pager, 3000, 2500, 150);
  auto r = TerrainRenderer::create(*c, 160, 96);
  ASSERT_TRUE(r) << r.error().message;
  (*r)->set_max_height(400);
  (*r)->upload(*c);
  Camera cam;
  cam.x_m = 3000;
  cam.y_m = 2500;
  cam.z_m = 300;
  cam.yaw_rad = 0.8;
  cam.pitch_rad = -0.35;
  cam.width = 160;
  cam.height = 96;
  const FrameStats st = (*r)->render(*c, cam);
  EXPECT_GT(st.triangles, 5000u);  // 8,068 (over 10,000 before blocks were culled by their own heights)
  const Image frame = (*r)->read_pixels();
  // Not all sky: the terrain covers most of the lower half.
  std::size_t terrain = 0;
  for (std::size_t k = 0; k < frame.rgb.size(); k += 3)
    if (std::abs(frame.rgb[k] - 158) + std::abs(frame.rgb[k + 1] - 189) + std::abs(frame.rgb[k + 2] - 224) > 30) ++terrain;
  EXPECT_GT(terrain, frame.rgb.size() / 3 / 4);
  const fs::path golden = fs::path(FURROW_TEST_DATA_DIR) / "golden_render_v1.png";
  if (std::getenv("FURROW_WRITE_GOLDEN")) {
    ASSERT_TRUE(write_png(golden, frame));
  }
  auto want = read_png(golden);
  ASSERT_TRUE(want) << want.error().message;
  auto diff = compare(frame, *want);
  ASSERT_TRUE(diff);
  constexpr double kMaxDiff = 64, kMeanDiff = 1.5;  // llvmpipe versions may round a few pixels differently
  EXPECT_LE(diff->max, kMaxDiff);
  EXPECT_LE(diff->mean, kMeanDiff);
  if (diff->mean > kMeanDiff) (void)write_png(fs::temp_directory_path() / "furrow_render_actual.png", frame);
}

// The incremental upload (strips as the camera moves, wrapping the toroidal textures and
// buffers; the gradients beside each strip; the trails' tint counted up and down) gives the
// frame a fresh renderer's whole upload of the same clipmap gives.
TEST_F(GlTest, IncrementalUploadsDrawWhatAWholeUploadDraws) {
  auto pager = stream::Pager::open(dir_ / "w.furrow");
  ASSERT_TRUE(pager);
  double x = 3000, y = 2500;
  auto c = filled(**pager, x, y, 150);
  auto r = TerrainRenderer::create(*c, 160, 96);
  ASSERT_TRUE(r);
  (*r)->set_max_height(400);
  (*r)->upload(*c);
  Camera cam;
  cam.z_m = 300, cam.yaw_rad = 0.8, cam.pitch_rad = -0.35, cam.width = 160, cam.height = 96;
  for (int step = 0; step < 12; ++step) {  // 12 moves of 37 m and 23 m: strips on every level, across the wrap
    x += 37, y -= 23;
    std::vector<stream::RegionRequest> regions;
    for (const auto& q : c->needed_regions(x, y, 150)) regions.push_back({q.pyramid_level, q.x0_m, q.y0_m, q.x1_m, q.y1_m, q.priority});
    (*pager)->update({}, {}, regions);
    (*pager)->drain();
    (*pager)->update({}, {}, regions);
    c->update(x, y, 150, **pager);
    (*r)->upload(*c);
    cam.x_m = x, cam.y_m = y;
    (*r)->render(*c, cam);
  }
  const Image moved = (*r)->read_pixels();
  auto fresh = filled(**pager, x, y, 150);
  for (std::uint32_t l = 0; l < c->levels(); ++l) {
    ASSERT_EQ(c->level(l).origin_i, fresh->level(l).origin_i) << l;
    ASSERT_EQ(c->level(l).origin_j, fresh->level(l).origin_j) << l;
  }
  auto r2 = TerrainRenderer::create(*fresh, 160, 96);
  ASSERT_TRUE(r2);
  (*r2)->set_max_height(400);
  (*r2)->upload(*fresh);
  (*r2)->render(*fresh, cam);
  const Image whole = (*r2)->read_pixels();
  auto diff = compare(moved, whole);
  ASSERT_TRUE(diff);
  EXPECT_LE(diff->max, 2.0);
  EXPECT_LE(diff->mean, 0.01);
}

TEST(GlPlot, WritesALinePlot) {
  const fs::path p = fs::temp_directory_path() / ("furrow_plot_" + std::to_string(::getpid()) + ".png");
  PlotSeries a{"CLIPMAP", {1, 3, 2, 5, 4}, 200, 40, 40};
  ASSERT_TRUE(write_line_plot(p, "FRAME TIMES", "MS", {a}, 300, 200));
  auto img = read_png(p);
  ASSERT_TRUE(img);
  EXPECT_EQ(img->width, 300u);
  fs::remove(p);
}

}  // namespace
}  // namespace furrow::render

namespace furrow::render {
namespace {

// The relief layer in a frame: a band of relief (a "trail" 10 cm deep along y = 2600 m) written at
// every level darkens the pixels it covers when the pager shows track relief, and only then.
TEST_F(GlTest, TrackReliefDarkensTheTrail) {
  const fs::path w = dir_ / "relief.furrow";
  fs::copy_file(dir_ / "w.furrow", w, fs::copy_options::overwrite_existing);
  {
    auto db = tdb::TerrainDb::open(w, tdb::OpenMode::kReadWrite);
    ASSERT_TRUE(db);
    std::vector<tdb::TileWrite> writes;
    for (std::uint32_t level = 0; level < db->meta().levels; ++level) {
      const tdb::LevelGrid g = db->grid(level);
      const auto J = static_cast<std::uint32_t>(std::lround(2600.0 / (db->meta().spacing_y_m * (1u << level))));
      for (std::uint32_t ty = 0; ty < g.tiles_y; ++ty) {
        if (J < g.tile_first(ty) || J >= g.tile_first(ty) + g.tile_height(ty)) continue;
        for (std::uint32_t tx = 0; tx < g.tiles_x; ++tx) {
          tdb::ReliefTile r{g.tile_width(tx), g.tile_height(ty), {}, {}};
          r.depth_mm.assign(std::size_t{r.width} * r.height, 0);
          for (std::uint32_t i = 0; i < r.width; ++i) r.depth_mm[std::size_t{J - g.tile_first(ty)} * r.width + i] = -100;
          writes.push_back({tdb::Layer::kRelief, {level, tx, ty}, tdb::TileKind::kTerrain, 0, 0, tdb::encode_relief_tile(r), {}});
        }
      }
    }
    ASSERT_TRUE(db->write_tiles(writes));
  }
  auto frame = [&](bool relief) {
    stream::PagerConfig pc;
    if (relief) pc.height_overlays.push_back(stream::make_relief_overlay());
    auto pager = stream::Pager::open(w, pc);
    EXPECT_TRUE(pager);
    auto c = filled(**pager, 3000, 2450, 60);
    auto r = TerrainRenderer::create(*c, 160, 96);
    EXPECT_TRUE(r);
    (*r)->set_max_height(400);
    (*r)->upload(*c);
    Camera cam;
    cam.x_m = 3000;
    cam.y_m = 2450;
    cam.z_m = 250;
    cam.yaw_rad = 1.5708;  // north, toward the band
    cam.pitch_rad = -0.6;
    cam.width = 160;
    cam.height = 96;
    (*r)->render(*c, cam);
    if (relief) {
      EXPECT_GT((*pager)->stats().overlay_tiles_applied, 0u);
    }
    return (*r)->read_pixels();
  };
  const Image plain = frame(false), trail = frame(true);
  std::size_t darker = 0, lighter = 0;
  for (std::size_t k = 0; k < plain.rgb.size(); k += 3) {
    const int a = plain.rgb[k] + plain.rgb[k + 1] + plain.rgb[k + 2], b = trail.rgb[k] + trail.rgb[k + 1] + trail.rgb[k + 2];
    darker += b < a - 30;
    lighter += b > a + 30;
  }
  EXPECT_GT(darker, 40u) << "the band is not darker";
  EXPECT_LT(lighter, darker / 10 + 1);
  EXPECT_LT(darker, plain.rgb.size() / 3 / 4) << "more than a band changed";
}

// The trails far away (the relief layer, where no track mesh is drawn), written by the trail
// writer as a drive would: two ruts 12 m apart (3 samples of this 4 m world), each with 1.8 m of
// floor. Looking down from 60 m, level 0 resolves them: two dark lines with the untouched ground
// between. From 250 m level 3 (32 m) is the finest drawn: one band, and by the coverage the
// darkening it adds up to over the ground keeps within a factor of two of the near view's (the
// deepest-rut tint darkened whole coarse footprints).
TEST_F(GlTest, TrailsFarAwayKeepTheirDarknessAcrossLevels) {
  const fs::path w = dir_ / "coverage.furrow";
  fs::copy_file(dir_ / "w.furrow", w, fs::copy_options::overwrite_existing);
  {
    auto db = tdb::TerrainDb::open(w, tdb::OpenMode::kReadWrite);
    ASSERT_TRUE(db);
    veh::TrailOptions o;
    o.resolution_m = 1.0;
    veh::TrailWriter trail(*db, o);
    for (double y : {6192.0, 6204.0}) {  // on a plain 36 m above the sea, on samples 1548 and 1551
      std::array<veh::Point, 2> back{veh::Point{5950, y + 1.5}, veh::Point{5950, y - 1.5}};
      for (int k = 1; k <= 150; ++k) {
        const std::array<veh::Point, 2> front{veh::Point{5950 + 4.0 * k, y + 1.5}, veh::Point{5950 + 4.0 * k, y - 1.5}};
        ASSERT_TRUE(trail.lay(veh::wheel_patch(back, front, 0.08, 0.02, 0.2, 4.0 * k)));
        back = front;
      }
    }
    ASSERT_TRUE(trail.flush_all()) << trail.last_error();
  }
  // A frame looking (nearly) straight down from agl over (6250, 6198), with and without relief;
  // returns the darkening per pixel (plain minus trail, summed over the channels).
  const std::uint32_t W = 160, H = 96;
  auto darkening = [&](double agl) {
    std::vector<int> out;
    Image frames[2];
    for (bool relief : {false, true}) {
      stream::PagerConfig pc;
      if (relief) pc.height_overlays.push_back(stream::make_relief_overlay());
      auto pager = stream::Pager::open(w, pc);
      EXPECT_TRUE(pager);
      auto c = filled(**pager, 6250, 6198, agl);
      EXPECT_TRUE(c->level(agl < 100 ? 0 : 3).active) << agl;
      if (agl > 100) {
        EXPECT_FALSE(c->level(2).active);
      }
      auto ground = (*pager)->height_at(6250, 6198, 0);
      EXPECT_TRUE(ground);
      const double z = (ground ? ground->height_m : 0.0) + agl;
      auto r = TerrainRenderer::create(*c, W, H);
      EXPECT_TRUE(r);
      (*r)->set_max_height(400);
      (*r)->upload(*c);
      Camera cam;
      cam.x_m = 6250, cam.y_m = 6198, cam.z_m = z;
      cam.yaw_rad = 1.5708;  // up the picture is north: the ruts run across it
      cam.pitch_rad = -1.55;
      cam.width = W, cam.height = H;
      (*r)->render(*c, cam);
      frames[relief] = (*r)->read_pixels();
    }
    for (std::size_t k = 0; k < frames[0].rgb.size(); k += 3)
      out.push_back(frames[0].rgb[k] + frames[0].rgb[k + 1] + frames[0].rgb[k + 2] - frames[1].rgb[k] - frames[1].rgb[k + 1] - frames[1].rgb[k + 2]);
    return out;
  };
  // Ground metres a pixel spans looking down from agl (fov 1 rad over H pixels).
  auto pixel_m = [&](double agl) { return 2 * agl * std::tan(0.5) / H; };
  const std::vector<int> near = darkening(60), far = darkening(250);
  // Near: along the middle column, two dark runs (over half the darkest) with untouched ground
  // between (under a fifth of it).
  int peak = 0;
  for (std::uint32_t y = 0; y < H; ++y) peak = std::max(peak, near[std::size_t{y} * W + W / 2]);
  EXPECT_GT(peak, 25) << "no trail near the camera";
  int runs = 0, gap_min = peak;
  bool dark = false;
  for (std::uint32_t y = 0; y < H; ++y) {
    const int d = near[std::size_t{y} * W + W / 2];
    if (2 * d > peak && !dark) ++runs;
    dark = 2 * d > peak;
    if (runs == 1 && !dark) gap_min = std::min(gap_min, d);
  }
  EXPECT_EQ(runs, 2) << "the two ruts are not two";
  EXPECT_LT(5 * gap_min, peak) << "the ground between the ruts is darkened";
  // The darkening summed over the ground, per metre of the trail in view (the frame's width).
  auto mass = [&](const std::vector<int>& d, double agl) {
    double m = 0;
    for (int v : d) m += std::max(v, 0);
    return m * pixel_m(agl) * pixel_m(agl) / std::min(600.0, W * pixel_m(agl));
  };
  const double m_near = mass(near, 60), m_far = mass(far, 250);
  EXPECT_GT(m_near, 0);
  EXPECT_GT(m_far, 0.5 * m_near) << "far " << m_far << " near " << m_near;
  EXPECT_LT(m_far, 2.0 * m_near) << "far " << m_far << " near " << m_near;
}

// A slab of dust between the camera and the terrain tints the pixels it covers toward the dust's
// colour, by the opacity its extinction gives (1 - exp(-sigma L) through L metres of it); the
// same slab behind the camera changes nothing.
TEST_F(GlTest, DustSlabTintsTheFrameByItsOpacity) {
  auto pager = stream::Pager::open(dir_ / "w.furrow");
  ASSERT_TRUE(pager);
  auto c = filled(**pager, 3000, 2500, 60);
  auto r = TerrainRenderer::create(*c, 160, 96);
  ASSERT_TRUE(r);
  (*r)->set_max_height(400);
  (*r)->upload(*c);
  Camera cam;
  cam.x_m = 3000;
  cam.y_m = 2500;
  cam.z_m = 300;
  cam.yaw_rad = 0;
  cam.pitch_rad = -0.5;
  cam.width = 160;
  cam.height = 96;
  auto draw = [&](double sigma, double ahead_m) {
    (*r)->render(*c, cam);
    // A 40 x 40 x 8 m slab of 1 m voxels, ahead_m in front of the camera along its view.
    std::vector<float> pts;
    const double fx = std::cos(cam.pitch_rad), fz = std::sin(cam.pitch_rad);
    for (int i = -20; i < 20; ++i)
      for (int j = -20; j < 20; ++j)
        for (int k = 0; k < 8; ++k) {
          pts.push_back(static_cast<float>(fx * (ahead_m + k) + 0.5));
          pts.push_back(static_cast<float>(j + 0.5));
          pts.push_back(static_cast<float>(fz * (ahead_m + k) + i + 0.5));
          pts.push_back(static_cast<float>(sigma));
        }
    (*r)->render_dust(pts, 1.0, cam);
    return (*r)->read_pixels();
  };
  const Image clear = draw(0.0, 60), thick = draw(0.5, 60), behind = draw(0.5, -80);
  // Pixel at the centre: looking through the slab's 8 m (tau 4: nearly opaque).
  const std::size_t centre = (48 * 160 + 80) * 3;
  const double dust_r = 0.80 * 255, dust_g = 0.70 * 255;
  EXPECT_LT(std::abs(thick.rgb[centre] - dust_r), std::abs(clear.rgb[centre] - dust_r) * 0.5);
  EXPECT_LT(std::abs(thick.rgb[centre + 1] - dust_g), std::abs(clear.rgb[centre + 1] - dust_g) * 0.5 + 2);
  auto diff = compare(clear, behind);
  ASSERT_TRUE(diff);
  EXPECT_EQ(diff->max, 0) << "dust behind the camera changed the frame";
  // Thin dust (sigma 0.01 /m over 8 m: tau 0.08) tints less than thick dust.
  const Image thin = draw(0.01, 60);
  const int d_thin = std::abs(thin.rgb[centre] - clear.rgb[centre]), d_thick = std::abs(thick.rgb[centre] - clear.rgb[centre]);
  EXPECT_LT(d_thin, d_thick);
}


// The sea (render_sea) over everything in view, raised above the terrain: the frame is water
// (blue over red); a red box floating above it shows red; the same box 6 m under the surface
// is hidden by it (the translucent water: its red is mostly gone); and waves change the frame
// against a calm sea.
// Ground under the sea is drawn at the sea's surface where no sea surface is drawn over it (the
// vertex shader lifts it there), so a block culled by its own heights is tested at that surface:
// looking across deep water from 5 m above it, no pixel below the horizon shows the sky (with
// the blocks' boxes at their sea floor, the near blocks fell under the view and left holes).
TEST_F(GlTest, GroundUnderTheSeaIsNotCulledBelowTheSurfaceItIsDrawnAt) {
  auto pager = stream::Pager::open(dir_ / "w.furrow");
  ASSERT_TRUE(pager);
  const tdb::WorldMeta& meta = (*pager)->meta();
  // The deepest point of the world's coarsest level, away from the edges.
  double best_x = 0, best_y = 0, deepest = 0;
  const double ex = (meta.width - 1) * meta.spacing_x_m, ey = (meta.height - 1) * meta.spacing_y_m;
  for (double y = 0.2 * ey; y <= 0.8 * ey; y += ey / 64)
    for (double x = 0.2 * ex; x <= 0.8 * ex; x += ex / 64) {
      auto h = (*pager)->height_at(x, y, meta.levels - 1);
      ASSERT_TRUE(h);
      if (meta.sea_level_m - h->height_m > deepest) deepest = meta.sea_level_m - h->height_m, best_x = x, best_y = y;
    }
  ASSERT_GT(deepest, 15.0) << "the test world has deep water";
  auto c = filled(**pager, best_x, best_y, 5);
  auto r = TerrainRenderer::create(*c, 160, 96);
  ASSERT_TRUE(r);
  (*r)->set_max_height(400);
  (*r)->upload(*c);
  int sky = 0;
  for (const double yaw : {0.0, 1.6, 3.2, 4.8}) {
    Camera cam;
    cam.x_m = best_x, cam.y_m = best_y, cam.z_m = meta.sea_level_m + 5, cam.yaw_rad = yaw, cam.pitch_rad = -0.3, cam.width = 160, cam.height = 96;
    (*r)->render(*c, cam);
    const Image im = (*r)->read_pixels();
    if (std::getenv("FURROW_GL_DEBUG")) (void)write_png("/tmp/sea_cull_" + std::to_string(static_cast<int>(yaw * 10)) + ".png", im);
    for (std::uint32_t y = 60; y < 96; ++y)  // rows top to bottom: the bottom 36, well under the horizon
      for (std::uint32_t x = 0; x < 160; ++x) {
        const std::size_t k = (std::size_t{y} * 160 + x) * 3;
        sky += std::abs(im.rgb[k] - 158) < 6 && std::abs(im.rgb[k + 1] - 189) < 6 && std::abs(im.rgb[k + 2] - 224) < 6;
      }
  }
  EXPECT_EQ(sky, 0);
}

TEST_F(GlTest, SeaCoversTheViewAndHidesWhatLiesUnderIt) {
  auto pager = stream::Pager::open(dir_ / "w.furrow");
  ASSERT_TRUE(pager);
  auto c = filled(**pager, 3000, 2500, 60);
  auto r = TerrainRenderer::create(*c, 160, 96);
  ASSERT_TRUE(r);
  (*r)->set_max_height(400);
  (*r)->set_sea_surface(true);
  (*r)->upload(*c);
  Camera cam;
  cam.x_m = 3000, cam.y_m = 2500, cam.z_m = 900, cam.yaw_rad = 0, cam.pitch_rad = -0.5, cam.width = 160, cam.height = 96;
  auto calm = ocean::WaveField::make({ocean::Spectrum::kRegular, 0.001, 8.0, 3.3, 0.0, 0}, 1);
  auto waves = ocean::WaveField::make({ocean::Spectrum::kJonswap, 6.0, 9.0, 3.3, 30.0, 2}, 3, 40);
  ASSERT_TRUE(calm && waves);
  // The box: 40 x 40 x 10 m, its top `top_m` above the sea surface, 500 m ahead along the view.
  auto draw = [&](const ocean::SeaSurface& sea, std::optional<double> top_m) {
    (*r)->render(*c, cam);
    ocean::SurfaceGrid g;
    g.cam_x_m = cam.x_m, g.cam_y_m = cam.y_m, g.cam_z_m = cam.z_m;
    g.sea_level_m = 600;  // above every hill in view
    g.radius_m = 4000;
    g.cells = 64;
    const double ahead = (cam.z_m - g.sea_level_m) / std::tan(0.5);  // where the view's centre meets the sea
    if (top_m) {
      std::vector<float> v;
      std::vector<std::uint32_t> idx;
      const double x0 = ahead - 20, x1 = ahead + 20, y0 = -20, y1 = 20, z1 = g.sea_level_m + *top_m - cam.z_m, z0 = z1 - 10;
      const double corners[8][3] = {{x0, y0, z0}, {x1, y0, z0}, {x1, y1, z0}, {x0, y1, z0}, {x0, y0, z1}, {x1, y0, z1}, {x1, y1, z1}, {x0, y1, z1}};
      const int faces[12][3] = {{0, 2, 1}, {0, 3, 2}, {4, 5, 6}, {4, 6, 7}, {0, 1, 5}, {0, 5, 4}, {1, 2, 6}, {1, 6, 5}, {2, 3, 7}, {2, 7, 6}, {3, 0, 4}, {3, 4, 7}};
      for (const auto& f : faces)
        for (int k : f) {
          for (double q : corners[k]) v.push_back(static_cast<float>(q));
          for (float q : {0.0f, 0.0f, 1.0f}) v.push_back(q);
          idx.push_back(static_cast<std::uint32_t>(idx.size()));
        }
      (*r)->render_objects(v, idx, cam, {1.0f, 0.0f, 0.0f});
    }
    const ocean::SurfaceMesh m = ocean::build_surface_mesh(sea, g, 5.0);
    (*r)->render_sea(m.vertices, m.indices, cam);
    return (*r)->read_pixels();
  };
  const std::size_t centre = (48 * 160 + 80) * 3;
  const Image sea = draw(*calm, std::nullopt);
  EXPECT_GT(sea.rgb[centre + 2], sea.rgb[centre] + 20) << "water is blue";
  const Image above = draw(*calm, 8.0), below = draw(*calm, -6.0);
  EXPECT_GT(above.rgb[centre], 150);
  EXPECT_LT(above.rgb[centre + 1], 60);
  EXPECT_LT(below.rgb[centre], above.rgb[centre] / 2) << "a box under the water shows through it only faintly";
  EXPECT_GT(below.rgb[centre], sea.rgb[centre]) << "but it does show";
  auto diff = compare(sea, draw(*waves, std::nullopt));
  ASSERT_TRUE(diff);
  EXPECT_GT(diff->mean, 1.0) << "waves change the surface";
}


// A track tile drawn as a mesh in place of the clipmap (set_track_tile): a level-0 tile of
// the test world (a land tile) as its grid, with a rut 0.15 m deep across its middle and rims
// 0.06 m high beside it. Looking down at it, the rut's floor is darker and its rims lighter than the same pixels
// drawn by the clipmap alone (fade 0), and flat ground beside them barely changes; only the
// cells the rut changed are meshed; looking straight down where the meshed band's edge meets the
// tile's border no pixel shows the sky through a crack.
TEST_F(GlTest, TrackMeshShadesRutsAndRimsWithoutCracks) {
  auto sc = land_scene(40);
  ASSERT_TRUE(sc);
  auto& [pager, c, heights, s, cx, cy, px, py, m] = *sc;
  const tdb::HeightTile& h = *heights;
  const auto terrain = grid_surface(h, s);  // in the tile's frame
  const std::uint32_t rut_i = static_cast<std::uint32_t>((px - cx) / s);
  for (std::uint32_t j = 0; j < h.height; ++j)
    for (std::uint32_t i = 0; i < h.width; ++i) {
      auto& v = m.vertices[std::size_t{j} * h.width + i];
      v.z = h.height_m(i, j) + (i == rut_i ? -0.15 : (i + 1 == rut_i || i == rut_i + 1) ? 0.06 : 0.0);
    }
  auto r = TerrainRenderer::create(*c, 160, 96);
  ASSERT_TRUE(r);
  (*r)->set_max_height(400);
  (*r)->upload(*c);
  const TrackTileFrame tile_frame{cx, cy, s, s, h.width, h.height};
  // The triangles in no particular order, as a stitcher may leave them.
  std::shuffle(m.triangles.begin(), m.triangles.end(), std::mt19937(11));
  const TrackTileMesh tile_mesh = make_track_tile_mesh(7, m, tile_frame, terrain);
  (*r)->set_track_tile(tile_mesh);
  Camera cam;
  cam.x_m = px, cam.y_m = py, cam.z_m = terrain(px - cx, py - cy) + 40, cam.yaw_rad = 0, cam.pitch_rad = -1.5, cam.width = 160, cam.height = 96;
  std::uint64_t vertex_runs[2] = {0, 0};
  auto frame = [&](float fade) {
    (*r)->set_track_fade(7, fade);
    vertex_runs[fade > 0] = (*r)->render(*c, cam).vertex_invocations;
    return (*r)->read_pixels();
  };
  const Image plain = frame(0), tracked = frame(1);
  if (std::getenv("FURROW_GL_DEBUG")) (void)write_png("/tmp/track_plain.png", plain), (void)write_png("/tmp/track_tracked.png", tracked);
  EXPECT_EQ((*r)->track_stats().tiles_drawn, 1u);
  // The mesh's triangles are drawn in Morton order and its vertices numbered in the order they
  // use them: each vertex is shaded about once (as the driver counts; in the shuffled order 1.6
  // runs a triangle on llvmpipe before). The clipmap's runs are those of the frame without it.
  if (vertex_runs[1] > 0 && context_->software()) {  // a CPU rasteriser's cache (see LevelMeshesShadeEachVertexAboutOnce)
    const double per_triangle = (static_cast<double>(vertex_runs[1]) - static_cast<double>(vertex_runs[0])) /
                                static_cast<double>((*r)->track_stats().triangles_drawn);
    EXPECT_LT(per_triangle, 0.8);
    RecordProperty("track_vertex_runs_per_triangle", std::to_string(per_triangle));
  }
  // Only the cells the rut changed are meshed: a band of two 32 m cells (the rut at 512 m, its
  // rims a sample either side, widened by a sample) down the whole tile, of its 32 x 32.
  for (std::uint32_t row = 0; row < TrackTileMesh::kCells; ++row) EXPECT_EQ(tile_mesh.mask[row], 3u << 15) << "row " << row;
  EXPECT_LT(tile_mesh.indices.size() / 3, tile_mesh.surface_triangles / 12);
  // And of those only the blocks in view are drawn: looking down from 40 m, a few of the band's.
  EXPECT_EQ(tile_mesh.blocks.size(), 2u * TrackTileMesh::kBlocks);  // two columns of 8 x 8 (the band crosses 512 m)
  EXPECT_GT((*r)->track_stats().triangles_drawn, 0u);
  EXPECT_LT((*r)->track_stats().triangles_drawn, tile_mesh.indices.size() / 3 / 4);
  // The largest darkening and lightening anywhere in the frame against the clipmap's picture.
  auto lum = [](const Image& im, std::uint32_t x, std::uint32_t y) {
    const std::size_t k = (std::size_t{y} * im.width + x) * 3;
    return 0.3 * im.rgb[k] + 0.59 * im.rgb[k + 1] + 0.11 * im.rgb[k + 2];
  };
  double darkest = 0, lightest = 0, flat_max = 0;
  for (std::uint32_t y = 0; y < 96; ++y)
    for (std::uint32_t x = 0; x < 160; ++x) {
      const double d = lum(tracked, x, y) - lum(plain, x, y);
      darkest = std::min(darkest, d);
      lightest = std::max(lightest, d);
    }
  // Flat ground: the rut runs across the frame; its top and bottom rows are > 10 m from it.
  for (std::uint32_t x = 0; x < 160; ++x)
    for (std::uint32_t y : {2u, 93u}) flat_max = std::max(flat_max, std::abs(lum(tracked, x, y) - lum(plain, x, y)));
  EXPECT_LT(darkest, -20) << "the rut's floor is darker";
  EXPECT_GT(lightest, 12) << "its rims are lighter";
  EXPECT_LT(flat_max, 12) << "flat ground looks the same in the mesh and the clipmap";
  // Straight down where the meshed band's east edge meets the tile's north border: the mesh
  // meets the clipmap of its own tile's untracked cells and of the tile to the north, and nothing
  // shows the sky; then the same from higher up, where the tile lies in a coarser clipmap level.
  auto sky_pixels = [](const Image& im) {
    int sky = 0;
    for (std::size_t k = 0; k < im.rgb.size(); k += 3)
      sky += std::abs(im.rgb[k] - 158) < 6 && std::abs(im.rgb[k + 1] - 189) < 6 && std::abs(im.rgb[k + 2] - 224) < 6;
    return sky;
  };
  for (const double agl : {60.0, 400.0}) {
    cam.x_m = cx + 544, cam.y_m = cy + 1024;
    cam.z_m = terrain(544, 1020) + agl;
    cam.pitch_rad = -1.5707;
    auto c2 = filled(*pager, cam.x_m, cam.y_m, agl);
    auto r2 = TerrainRenderer::create(*c2, 160, 96);
    ASSERT_TRUE(r2);
    (*r2)->set_max_height(400);
    (*r2)->upload(*c2);
    (*r2)->set_track_tile(make_track_tile_mesh(7, m, tile_frame, terrain));
    (*r2)->set_track_fade(7, 1);
    (*r2)->render(*c2, cam);
    const Image corner = (*r2)->read_pixels();
    if (std::getenv("FURROW_GL_DEBUG")) (void)write_png("/tmp/track_edge_" + std::to_string(static_cast<int>(agl)) + ".png", corner);
    EXPECT_EQ(sky_pixels(corner), 0) << "crack pixels along the meshed cells' border, from " << agl << " m";
    EXPECT_EQ((*r2)->track_stats().tiles_drawn, 1u);
  }
  // At a grazing angle from 300 m, where the tile lies in a coarser clipmap level (16 m) than the
  // mesh it meets: the ground below the horizon shows hardly more sky with the mesh than without
  // it. Measured: one pixel of 32,000 (at the band's edge 10 rows under the horizon; deeper skirts
  // do not close it), seven without the skirts (the test fails then: checked).
  cam.x_m = cx + 544 + 300, cam.y_m = cy + 600;
  cam.z_m = terrain(1020, 600) + 30;
  cam.yaw_rad = 3.14159265, cam.pitch_rad = -0.12;
  auto c3 = filled(*pager, cam.x_m, cam.y_m, 30);
  auto r3 = TerrainRenderer::create(*c3, 320, 180);
  ASSERT_TRUE(r3);
  (*r3)->set_max_height(400);
  (*r3)->upload(*c3);
  (*r3)->set_track_tile(make_track_tile_mesh(7, m, tile_frame, terrain));
  auto below_horizon_sky = [&](float fade) {
    (*r3)->set_track_fade(7, fade);
    Camera wide = cam;
    wide.width = 320, wide.height = 180;
    (*r3)->render(*c3, wide);
    Image im = (*r3)->read_pixels();  // rows top to bottom: keep the bottom 100 (the horizon is at 75)
    im.rgb.erase(im.rgb.begin(), im.rgb.begin() + static_cast<std::ptrdiff_t>(std::size_t{im.width} * (im.height - 100) * 3));
    im.height = 100;
    if (std::getenv("FURROW_GL_DEBUG")) (void)write_png("/tmp/track_grazing_" + std::to_string(static_cast<int>(fade)) + ".png", im);
    return sky_pixels(im);
  };
  const int without = below_horizon_sky(0), with = below_horizon_sky(1);
  EXPECT_GT((*r3)->track_stats().tiles_drawn, 0u);
  EXPECT_LE(with, without + 1) << "cracks along the meshed cells' border at a grazing angle";
}

// Where the mesh is coarser than the tread, the tread is a normal map: looking down from 3 m on a
// rut whose floor has a tread (a pattern varying along the travel only), its floor's shading
// repeats with the pattern's period, in stripes across the travel; with tread_normals off, or far
// away (fewer pixels a period than the shader resolves), none.
TEST_F(GlTest, TreadIsANormalMapWhereTheMeshIsCoarser) {
  auto sc = land_scene(3);
  ASSERT_TRUE(sc);
  auto& [pager, c, heights, s, cx, cy, px, py, m] = *sc;
  static_cast<void>(pager);
  const tdb::HeightTile& h = *heights;
  const auto terrain = grid_surface(h, s);
  const auto rut_i = static_cast<std::uint32_t>((px - cx) / s);
  std::vector<TreadVertex> tread(m.vertices.size());
  for (std::uint32_t j = 0; j < h.height; ++j)
    for (std::uint32_t i = 0; i < h.width; ++i) {
      const std::size_t k = std::size_t{j} * h.width + i;
      m.vertices[k].z = h.height_m(i, j) + (i == rut_i ? -0.15 : 0.0);
      // Travelling north along the rut: the distance along is y (wrapped to 100 periods).
      tread[k] = {0.5f, static_cast<float>(std::fmod(j * s, 30.0)), i == rut_i ? 0.03f : 0.0f, 1.0f, 0.0f, 1.0f};
    }
  // A pattern of one groove across the floor, a third of each 0.3 m period along it.
  const std::uint32_t across = 4, along = 24;
  std::vector<float> pattern(std::size_t{across} * along);
  for (std::uint32_t j = 0; j < along; ++j)
    for (std::uint32_t i = 0; i < across; ++i) pattern[std::size_t{j} * across + i] = j < along / 3 ? -1.0f : 0.0f;
  const TrackTileFrame frame{cx, cy, s, s, h.width, h.height};
  auto r = TerrainRenderer::create(*c, 160, 96);
  ASSERT_TRUE(r);
  (*r)->set_max_height(400);
  (*r)->upload(*c);
  (*r)->set_tread_pattern(across, along, pattern, 0.3);
  Camera cam;
  cam.x_m = px, cam.y_m = py + 1, cam.z_m = terrain(px - cx, py + 1 - cy) - 0.15 + 3, cam.yaw_rad = 1.5707963, cam.pitch_rad = -1.5707, cam.width = 160, cam.height = 96;
  auto frame_with = [&](bool normals) {
    TrackTileMesh t = make_track_tile_mesh(7, m, frame, terrain, 0.5, tread);
    t.tread_normals = normals;
    (*r)->set_track_tile(t);
    (*r)->set_track_fade(7, 1);
    (*r)->render(*c, cam);
    return (*r)->read_pixels();
  };
  const Image plain = frame_with(false), treaded = frame_with(true);
  if (std::getenv("FURROW_GL_DEBUG")) (void)write_png("/tmp/tread_plain.png", plain), (void)write_png("/tmp/tread_normals.png", treaded);
  auto lum = [](const Image& im, std::uint32_t x, std::uint32_t y) {
    const std::size_t k = (std::size_t{y} * im.width + x) * 3;
    return 0.3 * im.rgb[k] + 0.59 * im.rgb[k + 1] + 0.11 * im.rgb[k + 2];
  };
  // Looking down with north up the frame (yaw 90 degrees): the rut is the middle column, along it
  // the floor alternates between groove and lug with the pattern's period.
  auto spread = [&](const Image& im, std::uint32_t x) {
    double lo = 1e9, hi = -1e9;
    for (std::uint32_t y = 8; y < 88; ++y) lo = std::min(lo, lum(im, x, y)), hi = std::max(hi, lum(im, x, y));
    return hi - lo;
  };
  EXPECT_GT(spread(treaded, 80), spread(plain, 80) + 15) << "the tread's lugs and grooves along the rut's floor";
  // The pattern varies along the travel only: across it (along a row of the frame, within the
  // 4 m rut's floor that fills the view) each stripe is one shade.
  std::vector<double> row_spreads;  // (the median row: a row on a stripe's edge sees both shades)
  for (std::uint32_t y = 8; y < 88; ++y) {
    double lo = 1e9, hi = -1e9;
    for (std::uint32_t x = 60; x < 100; ++x) lo = std::min(lo, lum(treaded, x, y) - lum(plain, x, y)), hi = std::max(hi, lum(treaded, x, y) - lum(plain, x, y));
    row_spreads.push_back(hi - lo);
  }
  std::nth_element(row_spreads.begin(), row_spreads.begin() + 40, row_spreads.end());
  EXPECT_LT(row_spreads[40], 0.3 * spread(treaded, 80)) << "stripes across the travel, as the pattern has them";
  // Far away a period covers under a pixel: the shader leaves the tread out rather than alias it.
  cam.z_m += 200;
  const Image far_plain = frame_with(false), far_treaded = frame_with(true);
  double diff = 0;
  for (std::size_t k = 0; k < far_plain.rgb.size(); ++k) diff = std::max(diff, std::abs(static_cast<double>(far_plain.rgb[k]) - static_cast<double>(far_treaded.rgb[k])));
  EXPECT_LT(diff, 3.0);
}

// The mesh of a tile keeps exactly the cells its tracks changed: a rut 21 samples long on a
// 65^2 grid of 1 m (mask cells of 2 m) marks the cells its triangles overlap, widened by a
// sample; the triangles kept cover those cells and nothing else; skirts hang along their border.
TEST(TrackTileMesh, KeepsTheCellsTheTracksChanged) {
  const std::uint32_t n = 65;
  auto plane = [](double x, double y) { return 100.0 + 0.1 * x + 0.05 * y; };
  std::vector<float> z(std::size_t{n} * n);
  for (std::uint32_t j = 0; j < n; ++j)
    for (std::uint32_t i = 0; i < n; ++i) z[std::size_t{j} * n + i] = static_cast<float>(plane(i, j));
  mesh::TriMesh m = mesh::grid_mesh(z, n, n, 1.0, 1.0);
  const TrackTileFrame frame{1000, 2000, 1.0, 1.0, n, n};
  {
    const TrackTileMesh none = make_track_tile_mesh(1, m, frame, plane);
    EXPECT_TRUE(none.indices.empty());
    for (std::uint32_t row : none.mask) EXPECT_EQ(row, 0u);
    EXPECT_EQ(none.surface_triangles, m.triangles.size());
  }
  for (std::uint32_t j = 10; j <= 30; ++j) m.vertices[std::size_t{j} * n + 20].z -= 0.1;
  const TrackTileMesh t = make_track_tile_mesh(1, m, frame, plane, 0.5);
  EXPECT_DOUBLE_EQ(t.cell_x_m, 2.0);
  EXPECT_DOUBLE_EQ(t.x0_m, 1000.0);
  EXPECT_DOUBLE_EQ(t.y1_m, 2064.0);
  // The rut's triangles span x 19..21, y 9..31; widened by 1 m: cells x 9..11, y 4..16.
  for (std::uint32_t cy = 0; cy < TrackTileMesh::kCells; ++cy) EXPECT_EQ(t.mask[cy], cy >= 4 && cy <= 16 ? 7u << 9 : 0u) << "row " << cy;
  double area = 0;
  std::size_t skirt_triangles = 0;
  const auto& v = t.vertices;
  for (std::size_t k = 0; k < t.indices.size(); k += 3) {
    const float* a = &v[t.indices[k] * TrackTileMesh::kStride];
    const float* b = &v[t.indices[k + 1] * TrackTileMesh::kStride];
    const float* c = &v[t.indices[k + 2] * TrackTileMesh::kStride];
    auto d = [](float f) { return static_cast<double>(f); };
    const double cross = (d(b[0]) - d(a[0])) * (d(c[1]) - d(a[1])) - (d(b[1]) - d(a[1])) * (d(c[0]) - d(a[0]));
    if (std::abs(cross) < 1e-9) {  // vertical: a skirt
      ++skirt_triangles;
      continue;
    }
    area += std::abs(cross) / 2;
    const double mx = (d(a[0]) + d(b[0]) + d(c[0])) / 3, my = (d(a[1]) + d(b[1]) + d(c[1])) / 3;  // from the corner
    EXPECT_GE(mx, 18.0);
    EXPECT_LE(mx, 24.0);
    EXPECT_GE(my, 8.0);
    EXPECT_LE(my, 34.0);
  }
  EXPECT_NEAR(area, 6.0 * 26.0, 1e-6) << "the kept triangles cover the marked cells exactly";
  // The border of a 6 x 26 m block of 1 m cells: 64 edges, a skirt quad (two triangles) each.
  EXPECT_EQ(skirt_triangles, 2u * 64);
  // Offsets: the rut's vertices 0.1 m below the terrain, the rest on it.
  int in_rut = 0;
  for (std::size_t k = 0; k < v.size(); k += TrackTileMesh::kStride) in_rut += v[k + 6] < -0.09f;
  EXPECT_EQ(in_rut, 21);
  // Untracked ground keeps the clipmap's normal (the grid's central differences): the plane's.
  const double nl = std::sqrt(0.1 * 0.1 + 0.05 * 0.05 + 1);
  int checked = 0;
  for (std::size_t k = 0; k < v.size(); k += TrackTileMesh::kStride) {
    if (std::abs(double{v[k]} - 18.0) > 1e-4 || std::abs(double{v[k + 1]} - 20.0) > 1e-4) continue;  // a vertex 2 m from the rut
    ++checked;
    EXPECT_NEAR(v[k + 3], -0.1 / nl, 1e-5);
    EXPECT_NEAR(v[k + 4], -0.05 / nl, 1e-5);
    EXPECT_NEAR(v[k + 5], 1.0 / nl, 1e-5);
  }
  EXPECT_EQ(checked, 2);  // on the band's edge, and its skirt's foot
  for (const auto& b : t.blocks) EXPECT_LE(b.hi[0] - b.lo[0], 10.0f + 1e-4f) << "blocks of 8 m, and the triangles reaching out of them";
}

}  // namespace
}  // namespace furrow::render

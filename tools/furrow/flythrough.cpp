#include "flythrough.h"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <future>
#include <optional>
#include <map>
#include <numbers>
#include <set>
#include <thread>
#include <utility>

#include "camera_path.h"
#include "drive_loop.h"
#include "track_refusals.h"
#include "furrow/terrain_db/random.h"
#include "furrow/ocean/paged_sea.h"
#include "furrow/ocean/surface_mesh.h"
#include "furrow/ships/hydrostatics.h"
#include "furrow/ships/motion.h"
#include "commands.h"
#include "furrow/dust/drive_dust.h"
#include "furrow/lod/clipmap.h"
#include "furrow/render/context.h"
#include "furrow/render/image.h"
#include "furrow/render/terrain_renderer.h"
#include "furrow/render/track_mesh.h"
#include "furrow/tracks/tile_export.h"
#include "furrow/streaming/layer_loaders.h"
#include "furrow/streaming/pager.h"
#include "furrow/terramechanics/soil_map.h"
#include "furrow/vehicles/drive.h"
#include "progress.h"

namespace furrow::cli {

using nlohmann::json;
using Clock = std::chrono::steady_clock;

namespace {

double ms_since(Clock::time_point t0) { return std::chrono::duration<double, std::milli>(Clock::now() - t0).count(); }

double percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0;
  const auto k = static_cast<std::size_t>(p * static_cast<double>(v.size() - 1));
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(k), v.end());
  return v[k];
}

// Single-thread read + decode rate on the same tiles [decoded bytes/s]: the limit a pager
// worker could reach. Each tile decodes into memory of its own, as a pager's must: buffers in
// turn, their pages already there, at least LimitPasses::buffer_bytes of them (64 MiB, twice the
// 32 MB L3 that this project's VMs share: 17 MB of them, the limit before, stayed in it and gave
// the rate of 8 buffers, 2.6-2.7 GB/s where 64 MiB gives 2.2-2.4), at least 64 buffers. The
// first pass (`first`) is the limit the pager is compared with, a fresh connection reading each
// tile once; the best (`best`) is with the code, the connection's pages and the branch predictors
// warm from the passes before, which a worker that loads a tile now and then between other work
// never has (SQLite's read takes half the time).
struct Limit {
  double first = 0, best = 0;
};
struct LimitPasses {
  std::size_t buffer_bytes = std::size_t{64} << 20;
  bool batch = true;  // each pass (each burst) in one read batch; false: each read its own transaction
  int passes = 3;
  // > 0: one pass, in bursts of this many tiles (a read batch each), gap_s apart, as a paced
  // flight asks for its tiles; at most max_bursts of them, taken over the whole sample. The
  // sleeps are not timed.
  std::size_t burst_tiles = 0;
  double gap_s = 0;
  std::size_t max_bursts = 24;
};
Limit read_decode_limit(const std::string& db_path, const std::vector<tdb::TileId>& ids, const LimitPasses& how) {
  auto db = tdb::TerrainDb::open(db_path);
  if (!db || ids.empty()) return {};
  std::vector<std::uint8_t> blob, scratch;
  const std::size_t full = std::size_t{db->meta().tile_size + 1} * (db->meta().tile_size + 1);
  std::vector<std::vector<std::int32_t>> outs(std::max<std::size_t>(64, (how.buffer_bytes + full * 4 - 1) / (full * 4)));
  for (auto& o : outs) o.assign(full, 0);
  const std::size_t count = how.burst_tiles > 0 ? std::min(ids.size(), how.burst_tiles * how.max_bursts) : ids.size();
  Limit limit;
  for (int pass = 0; pass < (how.burst_tiles > 0 ? 1 : how.passes); ++pass) {
    std::uint64_t bytes = 0;
    std::size_t turn = 0;
    double slept_s = 0;
    const auto t0 = Clock::now();
    if (how.batch) (void)db->begin_read_batch();  // without one, each read is its own transaction
    for (std::size_t k = 0; k < count; ++k) {
      if (how.burst_tiles > 0 && k > 0 && k % how.burst_tiles == 0) {
        db->end_read_batch();
        const auto s0 = Clock::now();
        std::this_thread::sleep_for(std::chrono::duration<double>(how.gap_s));
        slept_s += std::chrono::duration<double>(Clock::now() - s0).count();
        if (how.batch) (void)db->begin_read_batch();
      }
      // In bursts, a subset spread over the whole sample (the same mix of levels as the others).
      const tdb::TileId& id = ids[k * ids.size() / count];
      if (!db->read_blob_into(tdb::Layer::kHeight, id, blob)) continue;
      auto hdr = tdb::read_height_header(blob);
      if (!hdr) continue;
      std::vector<std::int32_t>& out = outs[turn++ % outs.size()];
      out.resize(std::size_t{hdr->width} * hdr->height);
      if (tdb::decode_height_tile_into(blob, out, scratch)) bytes += out.size() * 4;
    }
    db->end_read_batch();
    const double s = std::chrono::duration<double>(Clock::now() - t0).count() - slept_s;
    const double rate = s > 0 ? static_cast<double>(bytes) / s : 0;
    if (pass == 0) limit.first = rate;
    limit.best = std::max(limit.best, rate);
  }
  return limit;
}

// Clipmap levels: as many as asked, but none whose whole window lies far outside the world.
std::uint32_t useful_levels(const tdb::WorldMeta& m, std::uint32_t asked, std::uint32_t n) {
  const double extent = std::max((m.width - 1) * m.spacing_x_m, (m.height - 1) * m.spacing_y_m);
  std::uint32_t l = 1;
  while (l < asked && (n - 1) * m.spacing_x_m * std::ldexp(1.0, static_cast<int>(l - 1)) < 2 * extent) ++l;
  return l;
}

struct BruteMesh {
  std::vector<float> vertices;  // position relative to the camera, normal
  std::vector<std::uint32_t> indices;
  double region_m = 0;
};

// The square of level-0 samples around the camera whose full-resolution mesh fits the triangle
// cap: first sample and size.
struct BruteRegion {
  std::int64_t i0 = 0, j0 = 0, w = 0, h = 0, side = 0;
  // Local metres x0, y0, x1, y1.
  std::array<double, 4> rect(const tdb::WorldMeta& m) const {
    return {static_cast<double>(i0) * m.spacing_x_m, static_cast<double>(j0) * m.spacing_y_m, static_cast<double>(i0 + w - 1) * m.spacing_x_m,
            static_cast<double>(j0 + h - 1) * m.spacing_y_m};
  }
};
BruteRegion brute_region(const tdb::WorldMeta& m, const render::Camera& cam, std::uint64_t max_triangles) {
  BruteRegion r;
  r.side = static_cast<std::int64_t>(std::min<double>(std::sqrt(static_cast<double>(max_triangles) / 2.0), std::max(m.width, m.height)));
  const auto ci = static_cast<std::int64_t>(cam.x_m / m.spacing_x_m), cj = static_cast<std::int64_t>(cam.y_m / m.spacing_y_m);
  r.i0 = std::clamp<std::int64_t>(ci - r.side / 2, 0, std::max<std::int64_t>(0, m.width - r.side));
  r.j0 = std::clamp<std::int64_t>(cj - r.side / 2, 0, std::max<std::int64_t>(0, m.height - r.side));
  r.w = std::min<std::int64_t>(r.side, m.width - r.i0), r.h = std::min<std::int64_t>(r.side, m.height - r.j0);
  return r;
}

// The full-resolution level-0 mesh of the square around the camera that fits the triangle cap.
Result<BruteMesh> brute_mesh(tdb::TerrainDb& db, const render::Camera& cam, std::uint64_t max_triangles) {
  const tdb::WorldMeta& m = db.meta();
  const BruteRegion reg = brute_region(m, cam, max_triangles);
  const std::int64_t side = reg.side, i0 = reg.i0, j0 = reg.j0, w = reg.w, h = reg.h;
  std::vector<float> z(static_cast<std::size_t>(w * h));
  const tdb::LevelGrid g = db.grid(0);
  const std::int64_t T = m.tile_size;
  for (std::int64_t ty = j0 / T; ty <= std::min<std::int64_t>((j0 + h - 1) / T, g.tiles_y - 1); ++ty)
    for (std::int64_t tx = i0 / T; tx <= std::min<std::int64_t>((i0 + w - 1) / T, g.tiles_x - 1); ++tx) {
      auto t = db.read_height({0, static_cast<std::uint32_t>(tx), static_cast<std::uint32_t>(ty)});
      if (!t) return std::move(t).error();
      for (std::uint32_t lj = 0; lj < t->height; ++lj)
        for (std::uint32_t li = 0; li < t->width; ++li) {
          const std::int64_t gi = tx * T + li - i0, gj = ty * T + lj - j0;
          if (gi >= 0 && gj >= 0 && gi < w && gj < h) z[static_cast<std::size_t>(gj * w + gi)] = static_cast<float>(t->height_m(li, lj));
        }
    }
  BruteMesh out;
  out.region_m = static_cast<double>(side) * m.spacing_x_m;
  out.vertices.resize(static_cast<std::size_t>(w * h) * 6);
  auto at = [&](std::int64_t i, std::int64_t j) {
    return z[static_cast<std::size_t>(std::clamp<std::int64_t>(j, 0, h - 1) * w + std::clamp<std::int64_t>(i, 0, w - 1))];
  };
  for (std::int64_t j = 0; j < h; ++j)
    for (std::int64_t i = 0; i < w; ++i) {
      float* v = &out.vertices[static_cast<std::size_t>(j * w + i) * 6];
      v[0] = static_cast<float>((static_cast<double>(i0 + i)) * m.spacing_x_m - cam.x_m);
      v[1] = static_cast<float>((static_cast<double>(j0 + j)) * m.spacing_y_m - cam.y_m);
      v[2] = static_cast<float>(static_cast<double>(at(i, j)) - cam.z_m);
      const double dzdx = static_cast<double>(at(i + 1, j) - at(i - 1, j)) / (2 * m.spacing_x_m);
      const double dzdy = static_cast<double>(at(i, j + 1) - at(i, j - 1)) / (2 * m.spacing_y_m);
      const double len = std::sqrt(dzdx * dzdx + dzdy * dzdy + 1);
      v[3] = static_cast<float>(-dzdx / len);
      v[4] = static_cast<float>(-dzdy / len);
      v[5] = static_cast<float>(1 / len);
    }
  out.indices.reserve(static_cast<std::size_t>((w - 1) * (h - 1) * 6));
  for (std::int64_t j = 0; j + 1 < h; ++j)
    for (std::int64_t i = 0; i + 1 < w; ++i) {
      const auto sw = static_cast<std::uint32_t>(j * w + i), se = sw + 1, nw = static_cast<std::uint32_t>((j + 1) * w + i), ne = nw + 1;
      out.indices.insert(out.indices.end(), {sw, se, ne, sw, ne, nw});
    }
  return out;
}

// fly --dust: a truck on the trail path's loop, ahead of the camera, raising dust.
struct FlyDust {
  std::optional<tdb::TerrainDb> db;
  std::unique_ptr<stream::Pager> pager;
  std::unique_ptr<veh::Drive> drive;
  std::unique_ptr<dust::DriveDust> dust;
  double goal_m = 0;
  std::vector<double> drive_ms, render_ms, voxels;
  std::vector<float> points;

  static Result<std::unique_ptr<FlyDust>> start(const FlyOptions& o, const CameraPath& path, double lead_m) {
    auto d = std::make_unique<FlyDust>();
    auto soil = terra::find_soil(o.dust_soil);
    if (!soil) return make_error(ErrorCode::kInvalidArgument, "--dust-soil '" + o.dust_soil + "' is unknown");
    if (!soil->dust) return make_error(ErrorCode::kInvalidArgument, "--dust-soil '" + o.dust_soil + "' has no dust parameters");
    auto db = tdb::TerrainDb::open(o.db, tdb::OpenMode::kReadWrite);
    if (!db) return db.error();
    d->db.emplace(std::move(*db));
    stream::PagerConfig pc;
    pc.budget_bytes = 64ull << 20;
    auto pager = stream::Pager::open(o.db, pc);
    if (!pager) return pager.error();
    d->pager = std::move(*pager);
    // The loop the trail camera flies beside (camera_path.h), from lead_m ahead of the camera, 6 m
    // outside it: on fresh ground beside the trail rather than in its ruts (a rut of 0.3 m of
    // snow plus the sand's sinkage is more than the truck's clearance: it stopped at once, and
    // the picture showed no plume).
    constexpr double kBeside_m = 6.0;
    const double cx = path.loop_x(), cy = path.loop_y(), r = path.loop_r() + kBeside_m, a0 = lead_m / r;
    std::vector<veh::Point> pts;
    for (int i = 0; i < 720; ++i) {
      const double a = a0 + 2 * std::numbers::pi * i / 720;
      pts.push_back({cx + r * std::cos(a), cy + r * std::sin(a)});
    }
    auto route = veh::Route::polyline(pts, true);
    if (!route) return route.error();
    auto spec = veh::preset("truck");
    if (!spec) return spec.error();
    std::vector<veh::Vehicle> vs;
    vs.emplace_back(*spec, std::move(*route), o.dust_speed_mps);
    veh::DriveConfig dc;
    dc.dt_s = 0.05;
    dc.trail.resolution_m = 0.2;
    dc.wheel_model = veh::WheelModel::kEllipse;  // at the set speed: it keeps the camera's pace
    auto drive = veh::Drive::create({&*d->db, d->pager.get(), nullptr, soil, {}}, dc, std::move(vs));
    if (!drive) return drive.error();
    d->drive = std::move(*drive);
    dust::DriveDustOptions opt;
    opt.plume.wind_x_mps = o.wind_x_mps;
    opt.plume.wind_y_mps = o.wind_y_mps;
    opt.plume.tree_interval_s = 0.2;  // the picture follows the plume closely
    auto dusty = dust::DriveDust::attach(*d->drive, opt);
    if (!dusty) return dusty.error();
    d->dust = std::move(*dusty);
    d->goal_m = 1e9;
    return d;
  }

  // Drives up to time_s, then the plume's voxels relative to the camera.
  Status advance(double time_s, const render::Camera& cam) {
    const auto t0 = Clock::now();
    while (!drive->done(goal_m) && drive->vehicles().front().state().time_s + 1e-9 < time_s) {
      FURROW_TRY(drive->step(goal_m));
      FURROW_TRY(dust->after_step());
    }
    drive_ms.push_back(ms_since(t0));
    points.clear();
    for (const dust::Region& r : dust->plume().regions())
      for (auto it = r.tree->begin_leafs(), end = r.tree->end_leafs(); it != end; ++it) {
        const octomap::point3d c = it.getCoordinate();
        points.push_back(static_cast<float>(static_cast<double>(c.x()) + r.origin.x - cam.x_m));
        points.push_back(static_cast<float>(static_cast<double>(c.y()) + r.origin.y - cam.y_m));
        points.push_back(static_cast<float>(static_cast<double>(c.z()) + r.origin.z - cam.z_m));
        points.push_back(it->extinction_per_m());
      }
    voxels.push_back(static_cast<double>(points.size() / 4));
    return Status::Ok();
  }
};

// The camera's vertical field of view [rad], for every path.
constexpr double kFovY_rad = 1.0;

// The stitched track meshes near the camera (TerrainRenderer::set_track_tile), with a level of
// detail inside each tile: its patches refined graded by place around the camera
// (tracks::read_graded_tile_surface), so that a patch edge d metres from the camera is about
// edge_px pixels long on screen (--tracks-edge-px, 4): edge_px * d / focal_px, clamped between
// the tile's resolution (0.1 m for the drives here, 0.02 m for a wheel's) and the stored mesh
// (stitched at 0.5 m: tracks::kCoarseEdge_m). At 1280x720 that is the stored mesh from 82 m on,
// 0.25 m edges at 41 m and 0.1 m within 16 m, and only around the camera: a tile it flies over is
// no longer refined to its resolution over all of its 256 m. The field is built for where the
// camera was, less a margin (half the distance at which the tile's resolution is reached), and a
// tile is meshed again when the camera has moved so far that, somewhere in the tile, its edges
// are half as long again as wanted (or three times finer: behind a camera flying on), or when it
// no longer needs refining at all. A tile stored final (refine_m 0) is the same mesh however it
// is read, so it is read once. Where the mesh is coarser than the tread (its lugs 5 cm apart:
// tracks::kTreadEdge_m) the tread is a normal map. Tiles are read and meshed on a worker thread
// (its own connection), one at a time, nearest first, so a frame never waits for one; the frame
// thread only uploads. Resident triangles stay under the budget (a tile over it is meshed again
// with edges twice as long, up to 8 times, then as stored); the fade rises over the outer quarter of
// the range; tiles beyond it are dropped.
// How a tile's mesh was graded: around (x, y), edges scale times the wanted (the budget's
// retries); graded false: the stored mesh.
struct TrackGrade {
  bool graded = false;
  double x = 0, y = 0, scale = 1, margin_m = 0;
};
struct LoadedTrackTile {
  std::uint64_t triangles = 0;
  TrackGrade grade;
  double resolution_m = 0;  // the tile's own (what refining reaches)
  bool final = false;       // stored final: the same mesh at every grade
  double finest_m = tracks::kCoarseEdge_m;  // the shortest edge its field wants
};
struct BuiltTrackTile {
  std::uint64_t key = 0;
  TrackGrade grade;
  double resolution_m = 0;
  bool final = false;
  double finest_m = tracks::kCoarseEdge_m;
  std::uint64_t triangles = 0;
  render::TrackTileMesh mesh;
  double ms = 0;
};
struct FlyTracks {
  using Grade = TrackGrade;
  using Loaded = LoadedTrackTile;
  using Built = BuiltTrackTile;
  std::unique_ptr<tdb::TerrainDb> db;  // the worker's
  std::vector<tdb::TileId> ids;         // level-0 tiles with tracks
  std::map<std::uint64_t, Loaded> loaded;
  cli::TrackRefusals refused;  // over the budget or unreadable: while in range
  std::future<Result<Built>> pending;
  std::uint64_t pending_key = 0;
  double range_m = 300, tile_w = 256, tile_h = 256;
  double focal_px = 659, edge_px = 4;  // the camera's focal length (set each step); the longest patch edge wanted on screen
  double finest_resolution_m = 0;        // of the tiles read (0: none yet)
  std::uint64_t budget = 0, resident_triangles = 0, loads = 0, refusals = 0, bytes_peak = 0;
  std::uint64_t kept_triangles = 0, surface_triangles = 0;  // of the tiles loaded: meshed, and their whole surfaces'
  std::vector<double> load_ms, upload_ms, drawn_tiles, drawn_triangles, fine_tiles, finest_tiles;
  std::vector<std::string> failures;

  ~FlyTracks() {
    if (pending.valid()) pending.wait();
  }
  static Result<std::unique_ptr<FlyTracks>> start(const FlyOptions& o) {
    auto t = std::make_unique<FlyTracks>();
    auto db = tdb::TerrainDb::open(o.db);
    if (!db) return db.error();
    t->db = std::make_unique<tdb::TerrainDb>(std::move(*db));
    FURROW_TRY(t->db->for_each_tile(tdb::Layer::kTracks, 0u, [&](const tdb::TileInfo& info) {
      t->ids.push_back(info.id);
      return Status::Ok();
    }));
    const tdb::WorldMeta& m = t->db->meta();
    t->tile_w = m.tile_size * m.spacing_x_m;
    t->tile_h = m.tile_size * m.spacing_y_m;
    t->range_m = o.tracks_range_m;
    t->edge_px = o.tracks_edge_px;
    t->budget = o.tracks_budget;
    t->wait = o.tracks_wait;
    return t;
  }
  static std::uint64_t key(const tdb::TileId& id) { return (std::uint64_t{id.x} << 32) | id.y; }
  std::set<std::uint64_t> stale;  // changed by another host since it was read: read again
  bool pending_changed = false;   // the tile being read changed meanwhile: still stale after it
  // Another host committed tracks there (a tile new to this flight joins the list).
  void changed(const tdb::TileId& id) {
    if (id.level != 0) return;
    if (std::find(ids.begin(), ids.end(), id) == ids.end()) ids.push_back(id);
    stale.insert(key(id));
    if (pending.valid() && pending_key == key(id)) pending_changed = true;
    refused.forget(key(id));
  }
  // The tile's nearest point to (x, y), and its distance.
  std::pair<double, double> nearest(const tdb::TileId& id, double x, double y) const {
    const double x0 = id.x * tile_w, y0 = id.y * tile_h;
    return {std::clamp(x, x0, x0 + tile_w), std::clamp(y, y0, y0 + tile_h)};
  }
  double distance(const tdb::TileId& id, double x, double y) const {
    const auto [nx, ny] = nearest(id, x, y);
    return std::hypot(nx - x, ny - y);
  }
  float fade(double d) const { return static_cast<float>(std::clamp((range_m - d) / (0.25 * range_m), 0.0, 1.0)); }
  // Metres of edge per metre of distance: edge_px pixels on screen.
  double slope() const { return edge_px / focal_px; }
  // The distance from the camera within which a tile of this resolution is at it, and the margin
  // its field keeps (half that, at the scale the field has: the camera moves that far before the
  // tile's edges there grow, and right after a build its edges are never under two thirds of the
  // wanted).
  double resolution_range(double resolution_m) const { return resolution_m / slope(); }
  static double margin_for(double resolution_m, double scale, double slope) { return 0.5 * resolution_m / (scale * slope); }
  double margin(double resolution_m) const { return margin_for(resolution_m, 1, slope()); }
  // The edge a grade gives at (x, y) (before the tile's resolution clamps it).
  double graded_edge(const Grade& g, double x, double y) const {
    if (!g.graded) return tracks::kCoarseEdge_m;
    return std::min(tracks::kCoarseEdge_m, g.scale * slope() * std::max(0.0, std::hypot(x - g.x, y - g.y) - g.margin_m));
  }
  // The edge wanted at (x, y) with the camera at (cx, cy).
  double wanted_edge(double cx, double cy, double scale, double x, double y) const {
    return std::min(tracks::kCoarseEdge_m, scale * slope() * std::hypot(x - cx, y - cy));
  }
  // Whether a tile needs refining at all with the camera at (cx, cy): some of it wants edges under
  // the stored ones.
  bool wants_refining(const tdb::TileId& id, double cx, double cy, double scale) const {
    return wanted_edge(cx, cy, scale, nearest(id, cx, cy).first, nearest(id, cx, cy).second) < tracks::kCoarseEdge_m;
  }
  // How far the loaded mesh is from what the camera at (cx, cy) wants, over the tile: the largest
  // ratio of its edges to the wanted ones and the smallest, sampled on rings around the camera
  // and around where the mesh was graded (where the two differ most), both clamped to the tile's
  // resolution and the stored mesh.
  std::pair<double, double> mismatch(const tdb::TileId& id, const Loaded& l, double cx, double cy) const {
    const double res = std::max(l.resolution_m, 1e-3), x0 = id.x * tile_w, y0 = id.y * tile_h;
    double worst = 0, finest = 1e300;
    auto at = [&](double x, double y) {
      if (x < x0 || x > x0 + tile_w || y < y0 || y > y0 + tile_h) return;
      const double have = std::max(res, graded_edge(l.grade, x, y)), want = std::max(res, wanted_edge(cx, cy, l.grade.scale, x, y));
      worst = std::max(worst, have / want), finest = std::min(finest, have / want);
    };
    const auto [nx, ny] = nearest(id, cx, cy);
    at(nx, ny);
    auto rings = [&](double px, double py) {
      for (double r = resolution_range(res); r < 2 * resolution_range(tracks::kCoarseEdge_m); r *= 1.3)
        for (int k = 0; k < 16; ++k) at(px + r * std::cos(k * std::numbers::pi / 8), py + r * std::sin(k * std::numbers::pi / 8));
    };
    rings(cx, cy);
    if (l.grade.graded) {
      const auto [gx, gy] = nearest(id, l.grade.x, l.grade.y);  // where the mesh is finest
      at(gx, gy);
      rings(l.grade.x, l.grade.y);
    }
    return {worst, finest > 1e299 ? 1.0 : finest};
  }
  // Within this distance tiles are refined at all (of the finest tiles read, with their margin),
  // at most the range.
  double fine_range() const { return std::min(range_m, resolution_range(tracks::kCoarseEdge_m) + margin(finest_resolution_m)); }
  // Within this distance the finest tiles read so far are at their own resolution.
  double finest_range() const { return std::min(range_m, resolution_range(finest_resolution_m) + margin(finest_resolution_m)); }

  // On the worker: the tile's surface (graded around the camera, or as stored) and its mesh for
  // the renderer.
  static Result<Built> build(tdb::TerrainDb* db, tdb::TileId id, Grade grade, double slope) {
    const auto t0 = Clock::now();
    const tracks::EdgeField field = [&](double x, double y) {
      return grade.scale * slope * std::max(0.0, std::hypot(x - grade.x, y - grade.y) - grade.margin_m);
    };
    auto surface = grade.graded ? tracks::read_graded_tile_surface(*db, id, field) : tracks::read_tile_surface(*db, id, false);
    if (!surface) return surface.error();
    // The margin was for a guessed resolution (a tile not read before): graded again with the
    // tile's own, once.
    if (const double res = surface->tile_resolution_m; grade.graded && res > 0 && grade.margin_m != margin_for(res, grade.scale, slope)) {
      grade.margin_m = margin_for(res, grade.scale, slope);
      surface = tracks::read_graded_tile_surface(*db, id, field);
      if (!surface) return surface.error();
    }
    auto heights = db->read_height(id);
    if (!heights) return heights.error();
    const tdb::HeightTile& h = *heights;
    if (h.width < 2 || h.height < 2) return make_error(ErrorCode::kInvalidArgument, "a tile under 2 samples");
    const double sx = surface->spacing_x_m, sy = surface->spacing_y_m;
    auto terrain = [&](double x, double y) {
      const double fx = std::clamp(x / sx, 0.0, h.width - 1.000001), fy = std::clamp(y / sy, 0.0, h.height - 1.000001);
      const auto i = std::min(static_cast<std::uint32_t>(fx), h.width - 2), j = std::min(static_cast<std::uint32_t>(fy), h.height - 2);
      return tdb::cell_height(h.height_m(i, j), h.height_m(i + 1, j), h.height_m(i, j + 1), h.height_m(i + 1, j + 1), fx - i, fy - j);
    };
    Built b;
    b.key = key(id);
    b.grade = grade;
    b.final = surface->tile_resolution_m <= 0;
    b.resolution_m = b.final ? tracks::kCoarseEdge_m : surface->tile_resolution_m;
    if (grade.graded && !b.final) {
      const double x0 = surface->corner_x_m, y0 = surface->corner_y_m;
      const double dx = std::clamp(grade.x, x0, x0 + (surface->width - 1) * sx) - grade.x, dy = std::clamp(grade.y, y0, y0 + (surface->height - 1) * sy) - grade.y;
      b.finest_m = std::clamp(grade.scale * slope * std::max(0.0, std::hypot(dx, dy) - grade.margin_m), b.resolution_m, tracks::kCoarseEdge_m);
    }
    const render::TrackTileFrame frame{surface->corner_x_m, surface->corner_y_m, sx, sy, surface->width, surface->height};
    // The tread under each vertex, its distance along wrapped to whole periods (3 km: a float
    // keeps a quarter of a millimetre there; a triangle across a wrap loses its tread).
    std::vector<render::TreadVertex> tread;
    const double wrap = 10000 * tracks::Tread::chevron(1.0).period_m;
    tread.reserve(surface->tread.size());
    for (const tracks::TreadPoint& p : surface->tread)
      tread.push_back({static_cast<float>(p.across), static_cast<float>(std::fmod(p.along_m, wrap)), static_cast<float>(p.depth_m),
                       static_cast<float>(p.width_m), static_cast<float>(p.dir_x), static_cast<float>(p.dir_y)});
    b.mesh = render::make_track_tile_mesh(b.key, surface->mesh, frame, terrain, 0.5, tread);
    // Normal-mapped where the mesh is coarser than the tread: graded meshes everywhere (the
    // graded refinement leaves the tread out), the stored 0.5 m mesh.
    b.mesh.tread_normals = surface->graded || surface->resolution_m > tracks::kTreadEdge_m;
    b.triangles = b.mesh.indices.size() / 3;  // the cells the tracks changed, skirts included
    b.ms = ms_since(t0);
    return b;
  }

  bool wait = false;  // --tracks-wait: every frame waits for the tile being read (reproducible frames)

  Status update(render::TerrainRenderer& r, const render::Camera& cam) {
    FURROW_TRY(step(r, cam));
    while (wait && pending.valid()) {  // every tile the camera wants, now
      pending.wait();
      FURROW_TRY(step(r, cam));
    }
    return Status::Ok();
  }

  Status step(render::TerrainRenderer& r, const render::Camera& cam) {
    // A finished tile: upload it (or refuse it over the budget).
    if (pending.valid() && pending.wait_for(std::chrono::seconds(0)) == std::future_status::ready) {
      auto built = pending.get();
      const bool changed_meanwhile = std::exchange(pending_changed, false);
      if (!built) {
        failures.push_back("track tile " + std::to_string(pending_key >> 32) + "/" + std::to_string(pending_key & 0xffffffffu) + ": " + built.error().message);
        refused.unreadable(pending_key);
      } else {
        const std::uint64_t before = loaded.count(built->key) ? loaded[built->key].triangles : 0;
        if (!built->final)
          finest_resolution_m = finest_resolution_m > 0 ? std::min(finest_resolution_m, built->resolution_m) : built->resolution_m;
        if (resident_triangles - before + built->triangles > budget) {
          // Over the budget: edges twice as long next time, or (as stored already) not again.
          refused.over_budget(built->key, built->grade.graded && !built->final, built->grade.scale,
                              resident_triangles - before + built->triangles - budget);
          ++refusals;
        } else {
          const auto t0 = Clock::now();
          r.set_track_tile(built->mesh);
          upload_ms.push_back(ms_since(t0));
          resident_triangles = resident_triangles - before + built->triangles;
          if (built->triangles < before) refused.budget_freed(before - built->triangles);  // meshed again smaller
          loaded[built->key] = {built->triangles, built->grade, built->resolution_m, built->final, built->finest_m};
          if (!changed_meanwhile) stale.erase(built->key);  // a change the read may have missed: read again
          load_ms.push_back(built->ms);
          ++loads;
          kept_triangles += built->triangles;
          surface_triangles += built->mesh.surface_triangles;
        }
      }
    }
    // Fades, drops, and the nearest tile whose mesh is not the one wanted.
    focal_px = cam.focal_px();
    std::optional<std::pair<double, tdb::TileId>> next;
    Grade next_grade;
    std::uint64_t dropped = 0;  // triangles of the tiles dropped this step
    for (const auto& id : ids) {
      const double d = distance(id, cam.x_m, cam.y_m);
      const std::uint64_t k = key(id);
      auto it = loaded.find(k);
      if (d > 1.1 * range_m) {
        if (it != loaded.end())
          r.drop_track_tile(k), resident_triangles -= it->second.triangles, dropped += it->second.triangles, loaded.erase(it);
        refused.forget(k);
        continue;
      }
      if (it != loaded.end()) r.set_track_fade(k, fade(d));
      const cli::TrackRefusals::Next no = refused.next(k);
      if (no.skip) continue;  // unreadable, or over the budget even as stored
      const double scale = no.scale;
      const double res = it != loaded.end() ? it->second.resolution_m : finest_resolution_m > 0 ? finest_resolution_m : 0.1;
      Grade want{scale <= cli::TrackRefusals::kMaxScale && wants_refining(id, cam.x_m, cam.y_m, scale), cam.x_m, cam.y_m, scale, margin_for(res, scale, slope())};
      if (!want.graded) want = {};
      bool as_wanted = false;
      if (it != loaded.end()) {
        const Loaded& l = it->second;
        if (l.final) {
          as_wanted = true;
        } else if (!l.grade.graded) {
          as_wanted = !want.graded;
        } else {
          // Graded: kept while it still wants refining and its edges are within half as long
          // again and a third of the wanted ones (a tile wanting no refinement is given up for
          // the stored mesh only at twice that distance).
          const auto [worst, finest] = mismatch(id, l, cam.x_m, cam.y_m);
          as_wanted = (want.graded || d < 2 * resolution_range(tracks::kCoarseEdge_m)) && worst <= 1.5 && finest >= 1.0 / 3;
        }
      }
      if ((as_wanted && !stale.count(k)) || (pending.valid() && pending_key == k)) continue;
      if (!next || d < next->first) next = {d, id}, next_grade = want;
    }
    if (dropped) refused.budget_freed(dropped);  // the next step tries those that now fit
    if (next && !pending.valid()) {
      pending_key = key(next->second);
      pending = std::async(std::launch::async, &FlyTracks::build, db.get(), next->second, next_grade, slope());
    }
    bytes_peak = std::max(bytes_peak, r.track_stats().bytes);
    return Status::Ok();
  }
  void after_frame(const render::TerrainRenderer& r) {
    const render::TrackDrawStats st = r.track_stats();
    drawn_tiles.push_back(st.tiles_drawn);
    drawn_triangles.push_back(static_cast<double>(st.triangles_drawn));
    double fine = 0, finest = 0;
    for (const auto& [k, l] : loaded) fine += !l.final && l.finest_m < tracks::kCoarseEdge_m, finest += !l.final && l.finest_m <= l.resolution_m;
    fine_tiles.push_back(fine);
    finest_tiles.push_back(finest);
  }
};

// The sea of the world's ocean layer, drawn on its waves, and ships riding them.
struct FlySea {
  std::unique_ptr<ocean::PagedSea> sea;
  ships::Hull hull;
  ships::LoadCase load;
  ships::Hydrostatics eq;
  std::vector<std::unique_ptr<ships::ShipMotion>> ships;
  double focus_x = 0, focus_y = 0;
  ocean::SurfaceMesh surface;
  std::vector<float> hulls;
  std::vector<std::uint32_t> hull_indices;
  std::vector<double> mesh_ms, ship_ms, render_ms;
  std::uint64_t ship_steps = 0;
  double extent_x = 0, extent_y = 0, fog_m = 6000;

  // A stretch of water near a coast: on the coarsest level, the sample at least 15 m deep with
  // land within 800 m that lies nearest the world's centre (else the deepest sample).
  static std::pair<double, double> find_focus(stream::Pager& pager) {
    const tdb::WorldMeta& m = pager.meta();
    const auto* top = pager.find({m.levels - 1, 0, 0});
    const double ex = (m.width - 1) * m.spacing_x_m, ey = (m.height - 1) * m.spacing_y_m;
    if (!top) return {ex / 2, ey / 2};
    const double sx = m.spacing_x_m * std::ldexp(1.0, static_cast<int>(m.levels - 1)), sy = m.spacing_y_m * std::ldexp(1.0, static_cast<int>(m.levels - 1));
    const tdb::HeightTile& t = top->tile;
    const auto reach = static_cast<std::int64_t>(std::ceil(800 / sx));
    double best = 1e300, deepest = -1;
    std::pair<double, double> focus{ex / 2, ey / 2}, deep = focus;
    for (std::uint32_t j = 0; j < t.height; ++j)
      for (std::uint32_t i = 0; i < t.width; ++i) {
        const double d = m.sea_level_m - t.height_m(i, j);
        const double x = i * sx, y = j * sy;
        if (d > deepest) deepest = d, deep = {x, y};
        if (d < 15) continue;
        bool land = false;
        const std::int64_t stride = std::max<std::int64_t>(1, reach / 8);  // at most 17 x 17 looks a sample
        for (std::int64_t dj = -reach; dj <= reach && !land; dj += stride)
          for (std::int64_t di = -reach; di <= reach && !land; di += stride) {
            const std::int64_t a = i + di, b = j + dj;
            if (a < 0 || b < 0 || a >= t.width || b >= t.height) continue;
            land = t.height_m(static_cast<std::uint32_t>(a), static_cast<std::uint32_t>(b)) > m.sea_level_m + 2;
          }
        const double dist = std::hypot(x - ex / 2, y - ey / 2);
        if (land && dist < best) best = dist, focus = {x, y};
      }
    return best < 1e300 ? focus : deep;
  }

  static Result<std::unique_ptr<FlySea>> start(stream::Pager& pager, const FlyOptions& o) {
    auto s = std::make_unique<FlySea>();
    const tdb::WorldMeta& m = pager.meta();
    s->extent_x = (m.width - 1) * m.spacing_x_m;
    s->extent_y = (m.height - 1) * m.spacing_y_m;
    s->fog_m = std::clamp(1.2 * std::max(s->extent_x, s->extent_y), 6000.0, 80000.0);
    s->sea = std::make_unique<ocean::PagedSea>(pager, o.sea_seed, 60);
    std::tie(s->focus_x, s->focus_y) = find_focus(pager);
    FURROW_TRY(s->sea->around(s->focus_x, s->focus_y, 2));
    if (o.ship.empty()) return s;
    auto hull = ships::open_hull(o.ship);
    if (!hull) return hull.error();
    s->hull = std::move(*hull);
    s->load.mass_kg = o.ship_mass_kg > 0 ? o.ship_mass_kg : 0.4 * s->hull.volume_m3 * ships::kSeawaterDensity;
    s->load.kg_m = o.ship_kg_m > 0 ? o.ship_kg_m : 0.4 * s->hull.depth_m;
    auto eq = ships::hydrostatics(s->hull, s->load);
    if (!eq) return make_error(ErrorCode::kInvalidArgument, "--ship: " + eq.error().message);
    s->eq = *eq;
    // Ships on rings around the focus, each where the water is twice its draft deep, sailing
    // across the camera's view at 3 m/s.
    Xoshiro256Plus random(o.sea_seed);
    for (std::uint32_t k = 0, tries = 0; k < o.ships && tries < 50 * o.ships; ++tries) {
      const double a = 2 * std::numbers::pi * random(), r = 30 + 130 * std::sqrt(random());
      const double x = s->focus_x + r * std::cos(a), y = s->focus_y + r * std::sin(a);
      if (!s->sea->inside(x, y)) continue;
      auto d = s->sea->depth(x, y);
      if (!d) return d.error();
      if (*d < 2 * s->eq.draft_m) continue;
      ships::MotionConfig mc;
      mc.dt_s = 0.02;
      mc.speed_mps = 3;
      mc.course_deg = 360 * random();
      mc.x_m = x, mc.y_m = y;
      mc.panel_m = std::max(s->hull.length_m / 12, 1.0);  // a game's resolution: the picture, not the RAO
      s->ships.push_back(std::make_unique<ships::ShipMotion>(s->hull, s->eq, s->load, &s->sea->sea(), mc));
      ++k;
    }
    if (s->ships.empty()) return make_error(ErrorCode::kInvalidArgument, "--ship: no water deep enough for it near the coast");
    return s;
  }

  // The surface around the camera and the ships at time t (fixed 50 Hz steps up to it).
  Status advance(double t, const render::Camera& cam) {
    FURROW_TRY(sea->around(cam.x_m, cam.y_m, 2));
    const auto t0 = Clock::now();
    for (auto& ship : ships)  // a capsized ship stays where it went over
      while (!ship->state().capsized && ship->state().t_s + 1e-9 < t) ship->step(), ++ship_steps;
    ship_ms.push_back(ms_since(t0));
    const auto t1 = Clock::now();
    ocean::SurfaceGrid g;
    g.cam_x_m = cam.x_m, g.cam_y_m = cam.y_m, g.cam_z_m = cam.z_m;
    g.sea_level_m = sea->meta().sea_level_m;
    g.radius_m = std::min(fog_m, 8000.0);
    g.cells = 160;
    g.x0_m = 0, g.y0_m = 0, g.x1_m = extent_x, g.y1_m = extent_y;
    surface = ocean::build_surface_mesh(sea->sea(), g, t);
    hulls.clear();
    for (const auto& ship : ships) ship->world_triangles(hull.mesh, cam.x_m, cam.y_m, cam.z_m - sea->meta().sea_level_m, hulls);
    hull_indices.resize(hulls.size() / 6);
    for (std::size_t k = 0; k < hull_indices.size(); ++k) hull_indices[k] = static_cast<std::uint32_t>(k);
    mesh_ms.push_back(ms_since(t1));
    return Status::Ok();
  }
};

}  // namespace

Result<json> run_flythrough(const FlyOptions& o) {
  namespace fs = std::filesystem;
  stream::PagerConfig config;
  config.ready_buffers_on_open = true;  // the start's burst into warm memory too
  config.budget_bytes = static_cast<std::uint64_t>(o.cache_mb * 1024 * 1024);
  if (o.track_relief) config.height_overlays.push_back(stream::make_relief_overlay());
  config.workers = o.workers;
  auto opened = stream::Pager::open(o.db, config);
  if (!opened) return std::move(opened).error();
  stream::Pager& pager = **opened;
  const tdb::WorldMeta& m = pager.meta();
  const double ex = (m.width - 1) * m.spacing_x_m, ey = (m.height - 1) * m.spacing_y_m;
  auto path = CameraPath::make(o.path, ex, ey);
  if (!path) return make_error(ErrorCode::kInvalidArgument, "--path must be orbit, straight, low, high, trail, ruts, pass or sea, got '" + o.path + "'");
  // Checked whether or not meshes are drawn (--no-render took nan).
  if (!(o.tracks_range_m > 0 && o.tracks_range_m <= 20000)) return make_error(ErrorCode::kInvalidArgument, "--tracks-range must be in (0, 20000] m");
  if (!(o.tracks_edge_px >= 0.25 && o.tracks_edge_px <= 1000)) return make_error(ErrorCode::kInvalidArgument, "--tracks-edge-px must be in [0.25, 1000] px");
  if (o.path == "trail" || o.path == "ruts" || o.path == "pass") {  // beside the loop furrow drive drives (drive_loop.h: the same heights decide)
    auto db = tdb::TerrainDb::open(o.db);
    if (!db) return db.error();
    const DriveLoop loop = default_loop(ex, ey, 0, [&](double x, double y) {
      auto h = db->height_at(x, y);
      return h && *h > m.sea_level_m + 0.5;
    });
    path->set_loop(loop.centre_x_m, loop.centre_y_m, loop.radius_m);
  }
  // A still view: the camera fixed, from the stored heights (before any tile is paged in).
  std::optional<PathPoint> still;
  double still_z = 0;
  if (o.view) {
    auto db = tdb::TerrainDb::open(o.db);
    if (!db) return db.error();
    const FlyOptions::View& v = *o.view;
    char where[160];
    std::snprintf(where, sizeof where, "%.1f, %.1f is not in the world (0..%.1f, 0..%.1f m)", v.x_m, v.y_m, ex, ey);
    if (!(v.x_m >= 0 && v.y_m >= 0 && v.x_m <= ex && v.y_m <= ey)) return make_error(ErrorCode::kInvalidArgument, std::string("--view: the point ") + where);
    auto target = db->height_at(v.x_m, v.y_m);
    if (!target) return make_error(target.error().code, "--view: the ground there: " + target.error().message);
    const double h = v.heading_deg * std::numbers::pi / 180, p = v.pitch_deg * std::numbers::pi / 180;
    const double cx = v.x_m - v.distance_m * std::cos(p) * std::cos(h), cy = v.y_m - v.distance_m * std::cos(p) * std::sin(h);
    std::snprintf(where, sizeof where, "%.1f, %.1f", cx, cy);
    if (!(cx >= 0 && cy >= 0 && cx <= ex && cy <= ey))
      return make_error(ErrorCode::kInvalidArgument, std::string("--view: the camera (") + where + ") is outside the world (shorten DIST)");
    auto below = db->height_at(cx, cy);
    if (!below) return make_error(below.error().code, "--view: the ground under the camera: " + below.error().message);
    still_z = std::max(*target, m.sea_level_m) + v.distance_m * std::sin(p);
    const double ground = std::max(*below, m.sea_level_m);
    if (still_z < ground + 0.2) return make_error(ErrorCode::kInvalidArgument, "--view: the camera would be under the ground (raise PITCH or shorten DIST)");
    still = PathPoint{cx, cy, std::cos(h), std::sin(h), still_z - ground, -p};
  }
  if (!o.out.empty()) {
    std::error_code ec;
    fs::create_directories(o.out, ec);
    if (ec) return make_error(ErrorCode::kIo, "cannot create " + o.out + ": " + ec.message());
  }

  // --dust: the truck leads the camera by 35 m along the loop; the camera keeps its pace.
  std::unique_ptr<FlyDust> dusty;
  double speed_mps = o.speed_mps;
  if (o.dust) {
    if (o.path != "trail") return make_error(ErrorCode::kInvalidArgument, "--dust needs --path trail (the camera beside the truck's loop)");
    if (!(o.dust_speed_mps > 0 && o.dust_speed_mps <= 40)) return make_error(ErrorCode::kInvalidArgument, "--dust-speed must be in (0, 40] m/s");
    auto d = FlyDust::start(o, *path, 35.0);
    if (!d) return d.error();
    dusty = std::move(*d);
    speed_mps = o.dust_speed_mps;
  }

  // The sea on its waves where the world stores sea states; ships on it with --ship.
  std::unique_ptr<FlySea> sea;
  {
    auto db = tdb::TerrainDb::open(o.db);
    if (!db) return db.error();
    auto count = db->count_tiles(tdb::Layer::kOcean);
    if (!count) return count.error();
    const bool has_sea = count->total() > 0;
    if ((!o.ship.empty() || o.path == "sea") && !has_sea)
      return make_error(ErrorCode::kInvalidArgument, "the world has no sea states for --ship or --path sea (write them with furrow db sea)");
    if (!o.ship.empty() && !o.sea) return make_error(ErrorCode::kInvalidArgument, "--ship needs the sea: leave out --no-sea");
    if (has_sea && o.sea) {
      auto started = FlySea::start(pager, o);
      if (!started) return started.error();
      sea = std::move(*started);
      path->set_focus(sea->focus_x, sea->focus_y);
    }
  }

  lod::ClipmapConfig ccfg;
  ccfg.n = o.n;
  ccfg.levels = useful_levels(m, o.levels, o.n);
  lod::Clipmap clipmap(m, ccfg);

  std::optional<render::GlContext> gl;
  std::unique_ptr<render::TerrainRenderer> renderer;
  std::optional<render::AsyncPngWriter> png;
  if (o.render) {
    auto ctx = render::GlContext::create_headless();
    if (!ctx) return std::move(ctx).error();
    gl.emplace(std::move(*ctx));
    auto r = render::TerrainRenderer::create(clipmap, o.width, o.height);
    if (!r) return std::move(r).error();
    renderer = std::move(*r);
    const auto top = pager.find({m.levels - 1, 0, 0});
    if (top) renderer->set_max_height(top->tile.max_m());
    renderer->set_sea_surface(sea != nullptr);
    png.emplace();
  }
  std::unique_ptr<FlyTracks> track_meshes;
  if (renderer && o.track_meshes) {
    auto t = FlyTracks::start(o);
    if (!t) return t.error();
    // The tread the patches print (tracks::track_field's), of unit depth, for the normal maps.
    const tracks::Tread unit = tracks::Tread::chevron(1.0);
    const std::vector<float> pattern(unit.depth_m.begin(), unit.depth_m.end());
    renderer->set_tread_pattern(unit.across, unit.along, pattern, unit.period_m);
    track_meshes = std::move(*t);
  }

  const double dt = 1.0 / o.fps;
  std::vector<double> cpu_ms, render_ms, tris, clip_ms;
  std::vector<double> vertex_runs, fragment_runs;  // the driver's pipeline statistics, per triangle and per pixel
  std::uint64_t fallback_frames = 0, cropped_frames = 0;
  json frames_written = json::array();
  std::vector<std::pair<std::uint32_t, render::Camera>> sample_views;
  // At each sampled view, the clipmap drawn again over the brute-force mesh's square only (equal
  // area): its render time, triangles and picture.
  struct EqualArea {
    double render_ms = 0, triangles = 0;
    render::Image image;
  };
  std::vector<EqualArea> equal_area;
  double equal_area_s = 0;  // spent on them inside the flight's loop
  Progress bar("fly", o.progress);
  const auto loop_start = Clock::now();
  auto next = loop_start;
  const double k = o.height / (2.0 * std::tan(kFovY_rad / 2));
  // The pager's figures after the start (the first second of wall time, paced or not): the
  // steady page-in, apart from the start's burst of coarse and first-view tiles.
  std::optional<stream::PagerStats> steady0;
  // Resident before the first frame (the world's coarsest level, loaded by open()): not loads.
  const std::vector<tdb::TileId> at_open = pager.resident_tiles();
  std::set<tdb::TileId> resident_before(at_open.begin(), at_open.end());
  std::vector<tdb::TileId> loaded_tiles;
  std::uint64_t loads_seen = pager.stats().tiles_loaded, loads_logged = 0, log_stride = 1;
  for (std::uint32_t f = 0; f < o.frames; ++f) {
    if (!steady0 && Clock::now() - loop_start >= std::chrono::seconds(1)) steady0 = pager.stats();
    const PathPoint pt = still ? *still : path->at(speed_mps * dt * f);
    auto ground = pager.height_at(pt.x_m, pt.y_m, 0);
    const double gz = ground ? std::max(ground->height_m, m.sea_level_m) : m.sea_level_m;
    render::Camera cam;
    cam.x_m = pt.x_m;
    cam.y_m = pt.y_m;
    cam.z_m = still ? still_z : gz + pt.agl_m;
    cam.yaw_rad = std::atan2(pt.dy, pt.dx);
    cam.pitch_rad = pt.pitch_rad;
    cam.fov_y_rad = kFovY_rad;
    cam.width = o.width;
    cam.height = o.height;
    if (dusty) {
      // Lower, and looking at the truck's wake (8 m behind it), where the plume is.
      cam.z_m = gz + 12.0;
      const veh::VehicleState& truck = dusty->drive->vehicles().front().state();
      const double tx = truck.position.x - 8.0 * std::cos(truck.yaw_rad), ty = truck.position.y - 8.0 * std::sin(truck.yaw_rad);
      const double dx = tx - cam.x_m, dy = ty - cam.y_m, dz = truck.z_m + 1.0 - cam.z_m;
      cam.yaw_rad = std::atan2(dy, dx);
      cam.pitch_rad = std::atan2(dz, std::max(1.0, std::hypot(dx, dy)));
    }

    // CPU update: streaming requests, swap-ins and the clipmap's strips.
    const auto t0 = Clock::now();
    stream::Viewer v;
    v.x_m = cam.x_m;
    v.y_m = cam.y_m;
    v.z_m = cam.z_m;
    v.vx_mps = pt.dx * speed_mps;
    v.vy_mps = pt.dy * speed_mps;
    v.dir_x = pt.dx * std::cos(pt.pitch_rad);
    v.dir_y = pt.dy * std::cos(pt.pitch_rad);
    v.dir_z = std::sin(pt.pitch_rad);
    v.fov_y_rad = kFovY_rad;
    v.screen_height_px = o.height;
    std::vector<stream::RegionRequest> regions;
    // What the clipmap needs now and a little ahead (it moves by strips toward its prediction).
    for (double ahead : {0.0, 1.0}) {
      for (const auto& r : clipmap.needed_regions(cam.x_m + v.vx_mps * ahead, cam.y_m + v.vy_mps * ahead, pt.agl_m))
        regions.push_back({r.pyramid_level, r.x0_m, r.y0_m, r.x1_m, r.y1_m, r.priority * (ahead > 0 ? 0.5 : 1.0)});
    }
    pager.update({&v, 1}, {}, regions);
    // On a shared world: tiles other hosts committed (their relief lowers the heights: fill
    // those samples again; their track meshes: read again).
    for (const auto& id : pager.take_reloaded()) clipmap.invalidate(id);
    for (const auto& c : pager.take_changes())
      if (track_meshes && (c.layer == tdb::Layer::kTracks || c.layer == tdb::Layer::kTrackPatches)) track_meshes->changed(c.id);
    const auto tc = Clock::now();
    const lod::ClipmapStats cs = clipmap.update(cam.x_m, cam.y_m, pt.agl_m, pager);
    clip_ms.push_back(ms_since(tc));
    if (cs.cropped > 0) ++cropped_frames;
    if (renderer) renderer->upload(clipmap);
    cpu_ms.push_back(ms_since(t0));
    // The tiles the flight loaded, each time it loaded them (a tile evicted and loaded again
    // counts again; one loaded and evicted between two frames is missed), for the limit below;
    // outside the timed update. Past 8,192 entries every other one is dropped and only every
    // second load after is kept, and so on: a sample spread over the whole flight, bounded.
    if (pager.stats().tiles_loaded != loads_seen) {
      loads_seen = pager.stats().tiles_loaded;
      std::set<tdb::TileId> now;
      for (const auto& id : pager.resident_tiles()) {
        now.insert(id);
        if (!resident_before.count(id) && loads_logged++ % log_stride == 0) loaded_tiles.push_back(id);
      }
      resident_before = std::move(now);
      if (loaded_tiles.size() >= 8192) {
        for (std::size_t i = 0; 2 * i < loaded_tiles.size(); ++i) loaded_tiles[i] = loaded_tiles[2 * i];
        loaded_tiles.resize((loaded_tiles.size() + 1) / 2);
        log_stride *= 2;
      }
    }

    // The ground the viewer sees, asked at the level the error metric wants: a coarser answer
    // is a fallback.
    bool fell_back = false;
    for (int r = 0; r < 8 && !fell_back; ++r) {
      const double d = 20.0 * std::pow(2.0, r);
      const double qx = std::clamp(pt.x_m + pt.dx * d, 0.0, ex), qy = std::clamp(pt.y_m + pt.dy * d, 0.0, ey);
      const double dist = std::hypot(d, pt.agl_m);
      std::uint32_t level = 0;
      while (level + 1 < m.levels && stream::level_error_m(m, level + 1) * k / dist <= config.pixel_error) ++level;
      auto s = pager.height_at(qx, qy, level);
      if (s && s->fallback) fell_back = true;
    }
    if (fell_back) ++fallback_frames;

    if (dusty) FURROW_TRY(dusty->advance(dt * (f + 1), cam));
    if (sea) FURROW_TRY(sea->advance(dt * f, cam));
    if (track_meshes) FURROW_TRY(track_meshes->update(*renderer, cam));
    if (renderer) {
      const render::FrameStats fs_ = renderer->render(clipmap, cam);
      render_ms.push_back(fs_.render_ms);
      if (track_meshes) track_meshes->after_frame(*renderer);
      if (sea) {
        double sea_ms = renderer->render_objects(sea->hulls, sea->hull_indices, cam, {0.62f, 0.18f, 0.12f}).render_ms;
        sea_ms += renderer->render_sea(sea->surface.vertices, sea->surface.indices, cam).render_ms;
        sea->render_ms.push_back(sea_ms);
      }
      if (dusty) dusty->render_ms.push_back(renderer->render_dust(dusty->points, dusty->dust->plume().config().resolution_m, cam).render_ms);
      tris.push_back(static_cast<double>(fs_.triangles));
      if (fs_.vertex_invocations > 0 && fs_.triangles > 0) {
        vertex_runs.push_back(static_cast<double>(fs_.vertex_invocations) / static_cast<double>(fs_.triangles));
        fragment_runs.push_back(static_cast<double>(fs_.fragment_invocations) / (static_cast<double>(o.width) * o.height));
      }
      const std::uint32_t every = std::max<std::uint32_t>(1, o.frames / std::max<std::uint32_t>(1, o.frames_to_write));
      if (!o.out.empty() && o.frames_to_write > 0 && f % every == every / 2 && frames_written.size() < o.frames_to_write) {
        const fs::path p = fs::path(o.out) / ("frame_" + std::to_string(f) + ".png");
        png->write(p, renderer->read_pixels());  // encoded off the frame loop
        frames_written.push_back(p.string());
        sample_views.emplace_back(f, cam);
        if (o.brute_force) {
          const auto eq0 = Clock::now();
          renderer->set_region(brute_region(m, cam, o.brute_max_triangles).rect(m));
          const render::FrameStats eq = renderer->render(clipmap, cam);
          renderer->set_region(std::nullopt);
          equal_area.push_back({eq.render_ms, static_cast<double>(eq.triangles), renderer->read_pixels()});
          equal_area_s += std::chrono::duration<double>(Clock::now() - eq0).count();  // not the flight's
        }
      }
    }
    bar.update(f + 1, o.frames);
    if (o.pacing && !renderer) {
      next += std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(dt));
      std::this_thread::sleep_until(next);
    }
  }
  bar.finish();
  const double loop_s = std::chrono::duration<double>(Clock::now() - loop_start).count() - equal_area_s;
  json dust_json;
  if (dusty) {
    FURROW_TRY(dusty->drive->finish());
    FURROW_TRY(dusty->dust->finish());
    const dust::DriveDustReport r = dusty->dust->report();
    dust_json = {{"vehicle", "truck"},
                 {"soil", o.dust_soil},
                 {"speed_mps", o.dust_speed_mps},
                 {"vehicle_km", dusty->drive->vehicles().front().state().distance_m / 1000},
                 {"dust_emitted_kg", r.balance.total().emitted_g / 1e3},
                 {"dust_airborne_kg", r.balance.total().airborne_g / 1e3},
                 {"voxels_drawn_p50", percentile(dusty->voxels, 0.5)},
                 {"voxels_drawn_max", percentile(dusty->voxels, 1.0)},
                 {"drive_ms_p50", percentile(dusty->drive_ms, 0.5)},
                 {"dust_render_ms_p50", percentile(dusty->render_ms, 0.5)}};
  }
  const stream::PagerStats& st = pager.stats();
  // The limit on the tiles the flight loaded, as often as it loaded them (the same mix of levels
  // and terrain: at a small budget those resident at the end are only the last view's, and the
  // coarse tiles evicted and loaded again count again), 400 of them spread over the loads.
  std::vector<tdb::TileId> sample;
  if (loaded_tiles.empty()) loaded_tiles = pager.resident_tiles();
  {
    const std::size_t n = std::min<std::size_t>(loaded_tiles.size(), 400);
    for (std::size_t i = 0; i < n; ++i) sample.push_back(loaded_tiles[i * loaded_tiles.size() / n]);
  }
  const std::uint64_t peak_rss = peak_rss_bytes();  // the flight's, before the limit's buffers
  const Limit limits = read_decode_limit(o.db, sample, {});
  // The limit as it was before read batches (17 MB of buffers, each read its own transaction),
  // for the figures taken with it.
  const Limit cached = read_decode_limit(o.db, sample, {.buffer_bytes = 0, .batch = false, .passes = 1});
  // And read as the flight asked: in bursts of its mean burst (its loads over the loads that
  // found a worker idle: with several workers, each one's first load of a burst counts, and the
  // burst comes out smaller), as far apart as its bursts were on average (at most 0.25 s, 24
  // bursts; its sleeps, about as long as the flight, at most 6 s): the same reads and decodes
  // after the same pauses. (The thread sleeps on a quiet process; a worker's frame thread works
  // between bursts.)
  LimitPasses bursty;
  if (st.loads_after_idle > 0) {
    bursty.burst_tiles = std::max<std::size_t>(1, static_cast<std::size_t>(std::lround(static_cast<double>(st.tiles_loaded) / static_cast<double>(st.loads_after_idle))));
    bursty.gap_s = std::min(0.25, loop_s / static_cast<double>(st.loads_after_idle));
  }
  const Limit in_bursts = bursty.burst_tiles > 0 ? read_decode_limit(o.db, sample, bursty) : Limit{};
  const double limit = limits.first;
  const double pager_rate = st.worker_busy_s > 0 ? static_cast<double>(st.bytes_decoded) / st.worker_busy_s : 0;
  const auto pager_vs = [&](double rate) { return rate > 0 ? pager_rate / rate : 0; };  // the worker's page-in against a limit

  json j = {
      {"frames", o.frames},
      {"path", o.view ? std::string("view") : o.path},
      {"speed_mps", speed_mps},
      {"size", std::to_string(o.width) + "x" + std::to_string(o.height)},
      {"rendered", o.render},
      {"renderer", gl ? gl->renderer() : ""},
      {"platform", gl ? gl->platform() : ""},
      {"clipmap_levels", ccfg.levels},
      {"clipmap_n", ccfg.n},
      {"budget_bytes", config.budget_bytes},
      {"peak_resident_bytes", st.peak_resident_bytes},
      {"peak_rss_bytes", peak_rss},
      {"ancestor_fallback_frames", fallback_frames},
      {"ancestor_fallbacks", st.ancestor_fallbacks},
      {"cropped_frames", cropped_frames},
      // The first frame loads the world's top levels and fills every clipmap level: apart.
      {"first_frame_ms", cpu_ms.empty() ? 0.0 : cpu_ms.front()},
      {"max_main_thread_stall_ms", cpu_ms.size() > 1 ? percentile(std::vector<double>(cpu_ms.begin() + 1, cpu_ms.end()), 1.0) : 0.0},
      {"cpu_update_ms_p50", percentile(cpu_ms, 0.5)},
      {"cpu_update_ms_p99", percentile(cpu_ms, 0.99)},
      {"cpu_update_ms_max", percentile(cpu_ms, 1.0)},
      {"clipmap_update_ms_p50", percentile(clip_ms, 0.5)},
      {"clipmap_update_ms_max", clip_ms.size() > 1 ? percentile(std::vector<double>(clip_ms.begin() + 1, clip_ms.end()), 1.0) : 0.0},
      {"pager_update_ms_max", st.max_update_ms},
      {"render_ms_p50", percentile(render_ms, 0.5)},
      {"triangles_p50", percentile(tris, 0.5)},
      // Where the driver counts them (0 otherwise): vertex shader runs a triangle (a vertex the
      // post-transform cache lost is shaded again) and fragment shader runs a pixel of the frame
      // (llvmpipe counts every pixel of each 4 x 4 block a triangle touches: small triangles
      // cost a block each).
      {"vertex_invocations_per_triangle_p50", vertex_runs.empty() ? 0.0 : percentile(vertex_runs, 0.5)},
      {"fragment_invocations_per_pixel_p50", fragment_runs.empty() ? 0.0 : percentile(fragment_runs, 0.5)},
      {"fps", loop_s > 0 ? o.frames / loop_s : 0},
      {"tiles_loaded", st.tiles_loaded},
      {"tiles_evicted", st.tiles_evicted},
      {"tiles_failed", st.tiles_failed},
      {"requests_cancelled", st.requests_cancelled},
      {"stale_loads", st.stale_loads},
      {"bytes_read", st.bytes_read},
      {"bytes_decoded", st.bytes_decoded},
      {"relief_tiles_applied", st.overlay_tiles_applied},
      {"changes_seen", st.changes_seen},
      {"tiles_reloaded", st.tiles_reloaded},
      {"load_latency_ms_p50", st.load_latency_ms_p50},
      {"load_latency_ms_p99", st.load_latency_ms_p99},
      {"pagein_bytes_per_s_per_worker", pager_rate},
      {"worker_busy_s", st.worker_busy_s},
      {"worker_cpu_s", st.worker_cpu_s},
      {"limit_bytes_per_s", limit},
      {"pagein_ratio_vs_limit", pager_vs(limit)},
      {"limit_warm_bytes_per_s", limits.best},
      {"pagein_ratio_vs_warm_limit", pager_vs(limits.best)},
      // The limit as it was until read batches: 17 MB of buffers, which the L3 held, and each read
      // its own transaction (the figures of earlier notes and the README rows that say so).
      {"limit_cached_bytes_per_s", cached.first},
      {"pagein_ratio_vs_cached_limit", pager_vs(cached.first)},
      {"limit_in_bursts_bytes_per_s", in_bursts.first},
      {"pagein_ratio_vs_limit_in_bursts", pager_vs(in_bursts.first)},
      {"limit_burst_tiles", bursty.burst_tiles},
      {"limit_burst_gap_ms", bursty.gap_s * 1e3},
      // The same on the workers' CPU time: what is left when preemption and the disk are not counted.
      {"pagein_cpu_ratio_vs_limit", limit > 0 && st.worker_cpu_s > 0 ? static_cast<double>(st.bytes_decoded) / st.worker_cpu_s / limit : 0},
      {"loads_without_ready_buffer", st.loads_without_ready_buffer},
      {"buffer_warm_cpu_s", st.buffer_warm_cpu_s},
      {"pinned_over_budget", st.pinned_over_budget},
      {"failures", st.failures},
      {"frames_written", frames_written},
  };
  // Bytes decoded in `seconds` of workers' time against the limit; null where there was no time.
  const auto ratio = [&](double bytes, double seconds) { return seconds > 0 && limit > 0 ? nlohmann::json(bytes / seconds / limit) : nlohmann::json(nullptr); };
  // The loads a worker began after waiting for work (the first of each burst: cold caches), and
  // those that followed another load in a burst, each against the limit; null where there were none.
  {
    j["pagein_loads_after_idle"] = st.loads_after_idle;
    j["pagein_after_idle_ratio_vs_limit"] = ratio(static_cast<double>(st.after_idle_bytes_decoded), st.after_idle_busy_s);
    j["pagein_following_ratio_vs_limit"] =
        ratio(static_cast<double>(st.bytes_decoded - st.after_idle_bytes_decoded), st.worker_busy_s - st.after_idle_busy_s);
  }
  // After the first second of the flight: its loads, how many of them found no ready buffer, and
  // their page-in against the limit; null where the flight was shorter or loaded nothing after.
  {
    const bool any = steady0 && st.tiles_loaded > steady0->tiles_loaded && st.worker_busy_s > steady0->worker_busy_s;
    const double bytes = any ? static_cast<double>(st.bytes_decoded - steady0->bytes_decoded) : 0;
    j["pagein_steady_loads"] = steady0 ? nlohmann::json(st.tiles_loaded - steady0->tiles_loaded) : nlohmann::json(nullptr);
    j["pagein_steady_loads_without_ready_buffer"] =
        steady0 ? nlohmann::json(st.loads_without_ready_buffer - steady0->loads_without_ready_buffer) : nlohmann::json(nullptr);
    j["pagein_steady_ratio_vs_limit"] = any ? ratio(bytes, st.worker_busy_s - steady0->worker_busy_s) : nlohmann::json(nullptr);
    j["pagein_steady_cpu_ratio_vs_limit"] = any ? ratio(bytes, st.worker_cpu_s - steady0->worker_cpu_s) : nlohmann::json(nullptr);
  }
  if (dusty) j["dust"] = dust_json;
  j["track_meshes"] = track_meshes != nullptr;
  if (track_meshes) {
    j["track_tiles_drawn"] = percentile(track_meshes->drawn_tiles, 1.0);
    j["track_tiles_drawn_p50"] = percentile(track_meshes->drawn_tiles, 0.5);
    j["track_triangles_p50"] = percentile(track_meshes->drawn_triangles, 0.5);
    j["track_triangles_max"] = percentile(track_meshes->drawn_triangles, 1.0);
    j["track_mesh_bytes_peak"] = track_meshes->bytes_peak;
    // What the tiles loaded kept of their surfaces (the cells the tracks changed, with skirts).
    j["track_mesh_kept_share"] = track_meshes->surface_triangles ? static_cast<double>(track_meshes->kept_triangles) / static_cast<double>(track_meshes->surface_triangles) : 0.0;
    j["track_tiles_with_tracks"] = track_meshes->ids.size();
    j["track_tile_loads"] = track_meshes->loads;
    j["track_tile_refusals"] = track_meshes->refusals;  // meshes over the budget
    j["track_tile_load_ms_p50"] = percentile(track_meshes->load_ms, 0.5);  // on the worker
    j["track_tile_load_ms_max"] = percentile(track_meshes->load_ms, 1.0);
    j["track_upload_ms_max"] = percentile(track_meshes->upload_ms, 1.0);     // on the frame thread
    j["track_fine_tiles_max"] = percentile(track_meshes->fine_tiles, 1.0);
    j["track_fine_range_m"] = track_meshes->fine_range();  // refined at all within
    j["track_finest_tiles_max"] = percentile(track_meshes->finest_tiles, 1.0);
    // The finest tiles read at their resolution within; null before a tile that refines was read.
    j["track_finest_range_m"] = track_meshes->finest_resolution_m > 0 ? nlohmann::json(track_meshes->finest_range()) : nlohmann::json(nullptr);
    j["track_edge_px"] = o.tracks_edge_px;
    j["tracks_range_m"] = o.tracks_range_m;
    j["track_failures"] = track_meshes->failures;
  }
  if (sea) {
    double sim_s = 0;
    for (const auto& ship : sea->ships) sim_s += ship->state().t_s;
    double ship_s = 0;
    for (double v : sea->ship_ms) ship_s += v / 1000;
    json ships_json = json::array();
    for (const auto& ship : sea->ships) {
      const ships::ShipState& st2 = ship->state();
      ships_json.push_back({{"position_m", {st2.position[0], st2.position[1]}}, {"heave_m", st2.heave_m}, {"roll_deg", st2.roll_deg},
                            {"pitch_deg", st2.pitch_deg}, {"capsized", st2.capsized}});
    }
    const ocean::OceanTile* here = nullptr;
    const auto t0 = sea->sea->sea().tile_of(sea->focus_x, sea->focus_y);
    here = sea->sea->sea().tile(t0[0], t0[1]);
    j["sea"] = {{"focus_m", {sea->focus_x, sea->focus_y}},
                {"sea_tiles", sea->sea->sea().tiles()},
                {"spectrum", here ? ocean::to_string(here->sea.spectrum) : "calm"},
                {"hs_m", here ? here->sea.hs_m : 0.0},
                {"tp_s", here ? here->sea.tp_s : 0.0},
                {"surface_triangles", sea->surface.indices.size() / 3},
                {"surface_build_ms_p50", percentile(sea->mesh_ms, 0.5)},
                {"sea_render_ms_p50", percentile(sea->render_ms, 0.5)},
                {"ships", sea->ships.size()},
                {"hull", o.ship},
                {"ship_panels", sea->ships.empty() ? 0u : sea->ships.front()->panel_count()},
                {"ship_steps", sea->ship_steps},
                {"ship_step_us", sea->ship_steps > 0 ? 1e6 * ship_s / static_cast<double>(sea->ship_steps) : 0.0},
                {"ship_realtime_factor", ship_s > 0 ? sim_s / ship_s : 0.0},
                {"ship_states", ships_json}};
  }

  // Brute force: the same sampled views, drawn from a full-resolution mesh of the region
  // around the camera that fits the triangle cap.
  if (renderer && o.brute_force && !sample_views.empty()) {
    auto db = tdb::TerrainDb::open(o.db);
    std::vector<double> b_render, b_build, b_tris, eq_render, eq_tris, eq_diff, eq_differing, eq_drawn;
    double region_m = 0;
    json b_frames = json::array();
    for (std::size_t s = 0; s < sample_views.size(); ++s) {
      const auto& [f, cam] = sample_views[s];
      const auto t0 = Clock::now();
      auto mesh = brute_mesh(*db, cam, o.brute_max_triangles);
      if (!mesh) {
        j["brute_force"] = {{"reason", mesh.error().message}};
        break;
      }
      b_build.push_back(ms_since(t0));
      region_m = mesh->region_m;
      const render::FrameStats bs = renderer->render_mesh(mesh->vertices, mesh->indices, cam);
      b_render.push_back(bs.render_ms);
      b_tris.push_back(static_cast<double>(bs.triangles));
      const render::Image brute = renderer->read_pixels();
      if (!o.out.empty()) {
        const fs::path p = fs::path(o.out) / ("frame_" + std::to_string(f) + "_brute.png");
        png->write(p, brute);
        b_frames.push_back(p.string());
        if (s < equal_area.size()) png->write(fs::path(o.out) / ("frame_" + std::to_string(f) + "_equal_area.png"), equal_area[s].image);
      }
      if (s < equal_area.size() && equal_area[s].image.rgb.size() == brute.rgb.size()) {
        // How far the clipmap's picture of the square is from the exact mesh's, over the pixels
        // either draws (not the clear sky around the square): the mean difference per channel,
        // and the share of pixels off by more than 24 levels.
        std::uint8_t sky[3];  // the clear colour as read back
        for (std::size_t ch = 0; ch < 3; ++ch) sky[ch] = static_cast<std::uint8_t>(std::lround(255.0f * render::TerrainRenderer::kSky[ch]));
        double sum = 0;
        std::size_t off = 0, drawn = 0;
        const auto& a = equal_area[s].image.rgb;
        for (std::size_t px = 0; px + 2 < a.size(); px += 3) {
          bool clear = true;
          for (std::size_t ch = 0; ch < 3; ++ch) clear = clear && a[px + ch] == sky[ch] && brute.rgb[px + ch] == sky[ch];
          if (clear) continue;
          ++drawn;
          int worst = 0;
          for (std::size_t ch = 0; ch < 3; ++ch) {
            const int d = std::abs(static_cast<int>(a[px + ch]) - static_cast<int>(brute.rgb[px + ch]));
            sum += d, worst = std::max(worst, d);
          }
          off += worst > 24;
        }
        eq_render.push_back(equal_area[s].render_ms);
        eq_tris.push_back(equal_area[s].triangles);
        eq_diff.push_back(drawn ? sum / static_cast<double>(3 * drawn) : 0.0);
        eq_differing.push_back(drawn ? static_cast<double>(off) / static_cast<double>(drawn) : 0.0);
        eq_drawn.push_back(static_cast<double>(drawn) / static_cast<double>(a.size() / 3));
      }
    }
    if (!b_render.empty()) {
      const double clip_frame = percentile(cpu_ms, 0.5) + percentile(render_ms, 0.5);
      const double brute_frame = percentile(b_build, 0.5) + percentile(b_render, 0.5);
      j["brute_force"] = {
          {"frames", b_render.size()},
          {"region_m", region_m},
          {"cpu_update_ms_p50", percentile(b_build, 0.5)},
          {"cpu_update_ms_max", percentile(b_build, 1.0)},
          {"render_ms_p50", percentile(b_render, 0.5)},
          {"triangles_p50", percentile(b_tris, 0.5)},
          {"fps", brute_frame > 0 ? 1000.0 / brute_frame : 0},
          {"frames_written", b_frames},
          {"render_ratio_clipmap_vs_brute", percentile(b_render, 0.5) > 0 ? percentile(render_ms, 0.5) / percentile(b_render, 0.5) : 0},
          {"frame_ratio_clipmap_vs_brute", brute_frame > 0 ? clip_frame / brute_frame : 0},
          {"triangle_ratio_clipmap_vs_brute", percentile(b_tris, 0.5) > 0 ? percentile(tris, 0.5) / percentile(b_tris, 0.5) : 0},
      };
      if (!eq_render.empty()) {
        // The clipmap over the same square only: equal area. The image difference is what its
        // levels' error (and its shading: normals from the level's gradients, the trails'
        // tint) leaves against the exact mesh.
        j["brute_force"]["equal_area"] = {
            {"render_ms_p50", percentile(eq_render, 0.5)},
            {"triangles_p50", percentile(eq_tris, 0.5)},
            {"render_ratio_clipmap_vs_brute", percentile(b_render, 0.5) > 0 ? percentile(eq_render, 0.5) / percentile(b_render, 0.5) : 0},
            {"triangle_ratio_clipmap_vs_brute", percentile(b_tris, 0.5) > 0 ? percentile(eq_tris, 0.5) / percentile(b_tris, 0.5) : 0},
            {"pixels_drawn", percentile(eq_drawn, 0.5)},  // the share of the frame the square covers
            {"mean_channel_difference", percentile(eq_diff, 0.5)},
            {"pixels_off_by_more_than_24", percentile(eq_differing, 0.5)},
        };
      }
    }
  } else if (renderer && o.brute_force) {
    j["brute_force"] = {{"reason", "no frames were sampled (use --out)"}};
  } else {
    j["brute_force"] = {{"reason", o.render ? "disabled" : "--no-render"}};
  }

  if (!o.out.empty()) {
    std::vector<render::PlotSeries> series = {{"CPU UPDATE", cpu_ms, 40, 90, 200}};
    if (!render_ms.empty()) series.push_back({"RENDER", render_ms, 210, 70, 40});
    const fs::path plot = fs::path(o.out) / "frame_times.png";
    if (auto s = render::write_line_plot(plot, "FRAME TIMES " + o.path + " " + std::to_string(static_cast<int>(o.speed_mps)) + " M/S",
                                         "MS", series);
        s)
      j["plot"] = plot.string();
    std::ofstream(fs::path(o.out) / "fly.json") << j.dump(2) << "\n";
  }
  if (png) {
    if (auto s = png->finish(); !s) return std::move(s).error();
  }
  return j;
}

}  // namespace furrow::cli

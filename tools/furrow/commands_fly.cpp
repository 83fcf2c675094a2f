// furrow fly: a flythrough benchmark. With --no-render it runs the camera path with streaming
// (and, once they exist, clipmap updates) but no drawing.

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <thread>

#include "camera_path.h"
#include "commands.h"
#include "furrow/streaming/pager.h"
#include "progress.h"

namespace furrow::cli {

using nlohmann::json;

namespace {

double percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0;
  const auto k = static_cast<std::size_t>(p * static_cast<double>(v.size() - 1));
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(k), v.end());
  return v[k];
}

// Single-thread read + decode rate on the same tiles [decoded bytes/s]: the limit a pager
// worker could reach.
double read_decode_limit(const std::string& db_path, const std::vector<tdb::TileId>& ids) {
  auto db = tdb::TerrainDb::open(db_path);
  if (!db || ids.empty()) return 0;
  std::vector<std::uint8_t> blob, scratch;
  std::vector<std::int32_t> out;
  std::uint64_t bytes = 0;
  const auto t0 = std::chrono::steady_clock::now();
  for (const auto& id : ids) {
    if (!db->read_blob_into(tdb::Layer::kHeight, id, blob)) continue;
    auto hdr = tdb::read_height_header(blob);
    if (!hdr) continue;
    out.resize(std::size_t{hdr->width} * hdr->height);
    if (tdb::decode_height_tile_into(blob, out, scratch)) bytes += out.size() * 4;
  }
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return s > 0 ? static_cast<double>(bytes) / s : 0;
}

}  // namespace

void add_fly_command(CLI::App& app, Outcome& outcome) {
  struct Args {
    std::string db, path = "orbit", size = "1280x720", out;
    std::uint32_t frames = 600;
    double speed = 300, cache_mb = 256, fps = 60;
    bool no_render = false, json = false, no_pacing = false;
  };
  auto a = std::make_shared<Args>();
  CLI::App* cmd = app.add_subcommand("fly", "Flythrough benchmark: streaming (and rendering) along a camera path");
  cmd->add_option("DB", a->db, "World database")->required();
  cmd->add_option("--path", a->path, "Camera path: orbit, straight, low, high")->capture_default_str();
  cmd->add_option("--frames", a->frames, "Frames to run")->capture_default_str();
  cmd->add_option("--speed", a->speed, "Camera speed [m/s]")->capture_default_str();
  cmd->add_option("--fps", a->fps, "Frame rate the path is paced at")->capture_default_str();
  cmd->add_option("--size", a->size, "Frame size WxH")->capture_default_str();
  cmd->add_option("--cache-mb", a->cache_mb, "Pager budget [MiB]")->capture_default_str();
  cmd->add_option("--out", a->out, "Folder for the JSON report (and frames)");
  cmd->add_flag("--no-render", a->no_render, "Stream along the path without drawing");
  cmd->add_flag("--no-pacing", a->no_pacing, "Do not wait for each frame's deadline (stress the pager)");
  cmd->add_flag("--json", a->json, "Print figures as JSON");
  cmd->callback([a, &outcome] {
    if (!a->no_render) return void(outcome.exit_code = fail("rendering is not in this build yet: run with --no-render"));
    if (!(a->cache_mb > 0) || !std::isfinite(a->cache_mb) || a->cache_mb > 1e6)
      return void(outcome.exit_code = fail("--cache-mb must be a positive number of MiB"));
    if (!(a->speed > 0) || !std::isfinite(a->speed) || a->speed > 1e5)
      return void(outcome.exit_code = fail("--speed must be positive and below 100 km/s"));
    if (!(a->fps > 0) || !std::isfinite(a->fps) || a->fps > 10000) return void(outcome.exit_code = fail("--fps must be positive"));
    if (a->frames == 0) return void(outcome.exit_code = fail("--frames must be at least 1"));
    unsigned w = 0, h = 0;
    if (std::sscanf(a->size.c_str(), "%ux%u", &w, &h) != 2 || w == 0 || h == 0 || w > 16384 || h > 16384)
      return void(outcome.exit_code = fail("--size must be WxH, e.g. 1280x720"));

    stream::PagerConfig config;
    config.budget_bytes = static_cast<std::uint64_t>(a->cache_mb * 1024 * 1024);
    auto pager = stream::Pager::open(a->db, config);
    if (!pager) return void(outcome.exit_code = fail(pager.error()));
    stream::Pager& p = **pager;
    const auto& m = p.meta();
    const double ex = (m.width - 1) * m.spacing_x_m, ey = (m.height - 1) * m.spacing_y_m;
    auto path = CameraPath::make(a->path, ex, ey);
    if (!path) return void(outcome.exit_code = fail("--path must be orbit, straight, low or high, got '" + a->path + "'"));

    const double dt = 1.0 / a->fps;
    const double fov = 1.0;  // vertical field of view [rad]
    std::vector<double> update_ms;
    std::uint64_t fallback_frames = 0;
    Progress bar("fly");
    auto next = std::chrono::steady_clock::now();
    const double k = h / (2.0 * std::tan(fov / 2));
    for (std::uint32_t f = 0; f < a->frames; ++f) {
      const PathPoint pt = path->at(a->speed * dt * f);
      auto ground = p.height_at(pt.x_m, pt.y_m, 0);
      const double z = (ground ? ground->height_m : m.sea_level_m) + pt.agl_m;
      stream::Viewer v;
      v.x_m = pt.x_m;
      v.y_m = pt.y_m;
      v.z_m = z;
      v.vx_mps = pt.dx * a->speed;
      v.vy_mps = pt.dy * a->speed;
      v.dir_x = pt.dx * std::cos(pt.pitch_rad);
      v.dir_y = pt.dy * std::cos(pt.pitch_rad);
      v.dir_z = std::sin(pt.pitch_rad);
      v.fov_y_rad = fov;
      v.screen_height_px = h;
      const auto t0 = std::chrono::steady_clock::now();
      p.update({&v, 1});
      update_ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());

      // Probe the ground the viewer sees: points ahead at growing distances, each asked at the
      // level the pager's error metric wants there. An answer from a coarser level is a fallback.
      bool fell_back = false;
      for (int r = 0; r < 8 && !fell_back; ++r) {
        const double d = 20.0 * std::pow(2.0, r);
        const double qx = std::clamp(pt.x_m + pt.dx * d, 0.0, ex), qy = std::clamp(pt.y_m + pt.dy * d, 0.0, ey);
        const double dist = std::hypot(d, pt.agl_m);
        std::uint32_t level = 0;
        while (level + 1 < m.levels && stream::level_error_m(m, level + 1) * k / dist <= config.pixel_error) ++level;
        auto s = p.height_at(qx, qy, level);
        if (s && s->fallback) fell_back = true;
      }
      if (fell_back) ++fallback_frames;
      bar.update(f + 1, a->frames);
      if (!a->no_pacing) {
        next += std::chrono::duration_cast<std::chrono::steady_clock::duration>(std::chrono::duration<double>(dt));
        std::this_thread::sleep_until(next);
      }
    }
    bar.finish();
    const stream::PagerStats& st = p.stats();
    // The limit: a bare single-thread read+decode loop over the first level-0 tiles.
    std::vector<tdb::TileId> sample;
    const auto g0 = tdb::level_grid(m, 0);
    for (std::uint32_t y = 0; y < g0.tiles_y && sample.size() < 200; ++y)
      for (std::uint32_t x = 0; x < g0.tiles_x && sample.size() < 200; ++x) sample.push_back({0, x, y});
    const double limit = read_decode_limit(a->db, sample);
    const double pager_rate = st.worker_busy_s > 0 ? static_cast<double>(st.bytes_decoded) / st.worker_busy_s : 0;
    json j = {
        {"frames", a->frames},
        {"path", a->path},
        {"speed_mps", a->speed},
        {"budget_bytes", config.budget_bytes},
        {"peak_resident_bytes", st.peak_resident_bytes},
        {"peak_rss_bytes", peak_rss_bytes()},
        {"ancestor_fallback_frames", fallback_frames},
        {"ancestor_fallbacks", st.ancestor_fallbacks},
        {"max_main_thread_stall_ms", percentile(update_ms, 1.0)},
        {"pager_update_ms_p50", percentile(update_ms, 0.5)},
        {"tiles_loaded", st.tiles_loaded},
        {"tiles_evicted", st.tiles_evicted},
        {"tiles_failed", st.tiles_failed},
        {"requests_cancelled", st.requests_cancelled},
        {"bytes_read", st.bytes_read},
        {"bytes_decoded", st.bytes_decoded},
        {"load_latency_ms_p50", st.load_latency_ms_p50},
        {"load_latency_ms_p99", st.load_latency_ms_p99},
        {"pagein_bytes_per_s_per_worker", pager_rate},
        {"limit_bytes_per_s", limit},
        {"pagein_ratio_vs_limit", limit > 0 ? pager_rate / limit : 0},
        {"pinned_over_budget", st.pinned_over_budget},
        {"failures", st.failures},
        {"rendered", false},
    };
    if (!a->out.empty()) {
      std::error_code ec;
      std::filesystem::create_directories(a->out, ec);
      std::ofstream(std::filesystem::path(a->out) / "fly.json") << j.dump(2) << "\n";
    }
    if (a->json) print_json(j);
    else
      std::printf("%u frames on the %s path at %.0f m/s: %llu tiles loaded, peak %.1f of %.1f MiB, %llu fallback frames, "
                  "max stall %.2f ms, load latency p50 %.1f ms p99 %.1f ms, page-in %.2fx the limit\n",
                  a->frames, a->path.c_str(), a->speed, static_cast<unsigned long long>(st.tiles_loaded),
                  static_cast<double>(st.peak_resident_bytes) / 1048576.0, static_cast<double>(config.budget_bytes) / 1048576.0,
                  static_cast<unsigned long long>(fallback_frames), percentile(update_ms, 1.0), st.load_latency_ms_p50,
                  st.load_latency_ms_p99, limit > 0 ? pager_rate / limit : 0);
  });
}

}  // namespace furrow::cli

// furrow drive DB: vehicles drive over the world through the pager, each wheel step lays a patch
// from terramechanics, and the trail writer stitches them into the tiles' tracks layer as the
// vehicles leave the tiles (see src/vehicles/include/furrow/vehicles/trail.h).

#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <memory>
#include <numbers>

#include "commands.h"
#include "furrow/streaming/pager.h"
#include "furrow/terramechanics/soil_map.h"
#include "furrow/vehicles/trail.h"
#include "furrow/vehicles/vehicle.h"
#include "progress.h"

namespace furrow::cli {
namespace {

// The finest tread feature (a lug's groove) is about 1.7 cm wide: meshes coarser than this alias it.
constexpr double kTreadResolution_m = 0.02;

struct WheelTrail {
  bool started = false;
  std::array<veh::Point, 2> ends{};
  double since_m = 0, along_m = 0;
  veh::Point last{};
};

}  // namespace

Result<nlohmann::json> drive(const DriveArgs& a) {
  auto fail = [](const std::string& m) -> Error { return make_error(ErrorCode::kInvalidArgument, m); };
  auto failed = [](const Error& e) -> Error { return e; };
  if (!(a.km > 0) || !std::isfinite(a.km) || a.km > 1e5) return fail("--km must be positive (at most 100000)");
  if (!(a.speed_mps > 0) || !std::isfinite(a.speed_mps) || a.speed_mps > 100) return fail("--speed must be in (0, 100] m/s");
  if (!(a.cache_mb > 0) || !std::isfinite(a.cache_mb) || a.cache_mb > 1e6) return fail("--cache-mb must be a positive number of MiB");
  if (!(a.resolution_m >= 0.01) || !std::isfinite(a.resolution_m) || a.resolution_m > 5) return fail("--resolution must be in [0.01, 5] m");
  if (!(a.dt_s > 0) || !std::isfinite(a.dt_s) || a.dt_s > 1) return fail("--dt must be in (0, 1] s");
  if (a.vehicles < 1 || a.vehicles > 16) return fail("--vehicles must be 1..16");
  if (a.max_open_tiles < 1 || a.max_open_tiles > 4096) return fail("--open-tiles must be 1..4096");
  auto spec = veh::preset(a.vehicle);
  if (!spec) return failed(spec.error());
  const bool use_map = a.soil == "map";
  std::optional<terra::SoilParams> soil = use_map ? std::optional<terra::SoilParams>(terra::SoilParams{}) : terra::find_soil(a.soil);
  if (!soil) return fail("unknown --soil '" + a.soil + "' (map, grass, mud, sand, snow, or a row of Wong's table)");
  if (a.depth_model != "bekker" && a.depth_model != "seed") return fail("--depth-model must be bekker or seed");
  if (!(a.tread_m < 0.2) || !std::isfinite(a.tread_m)) return fail("--tread must be below 0.2 m");
  const bool krotkov = a.depth_model == "seed";
  auto db = tdb::TerrainDb::open(a.db, tdb::OpenMode::kReadWrite);
  if (!db) return failed(db.error());
  // The soil map reads through a second connection (the trail writer's connection writes).
  std::optional<tdb::TerrainDb> soil_db;
  std::optional<terra::SoilMap> soil_map;
  if (use_map) {
    auto opened = tdb::TerrainDb::open(a.db, tdb::OpenMode::kReadOnly);
    if (!opened) return failed(opened.error());
    soil_db.emplace(std::move(*opened));
    auto m = terra::SoilMap::open(*soil_db);
    if (!m) return failed(m.error());
    soil_map.emplace(std::move(*m));
  }
  std::map<std::string, std::uint64_t> steps_by_soil;
  stream::PagerConfig pc;
  pc.budget_bytes = static_cast<std::uint64_t>(a.cache_mb * 1048576.0);
  auto pager = stream::Pager::open(a.db, pc);
  if (!pager) return failed(pager.error());
  const auto& meta = db->meta();
  const double ex = (meta.width - 1) * meta.spacing_x_m, ey = (meta.height - 1) * meta.spacing_y_m;
  if (std::abs(meta.spacing_x_m - meta.spacing_y_m) > 1e-12) return fail("furrow drive needs square cells (spacing x = spacing y)");
  // Routes, one per vehicle.
  std::vector<veh::Vehicle> vs;
  for (unsigned k = 0; k < a.vehicles; ++k) {
    Result<veh::Route> route = make_error(ErrorCode::kInvalidArgument, "");
    const veh::Point centre{ex / 2, ey / 2};
    if (a.route == "loop") {
      const double r = std::min(ex, ey) * (0.3 - 0.04 * k);
      std::vector<veh::Point> pts;
      for (int i = 0; i < 720; ++i) {
        const double t = 2 * std::numbers::pi * i / 720;
        pts.push_back({centre.x + r * std::cos(t), centre.y + r * std::sin(t)});
      }
      route = veh::Route::polyline(pts, true);
    } else if (a.route == "random") {
      auto land = [&](double x, double y) {
        auto h = db->height_at(x, y);
        return h && *h > meta.sea_level_m + 0.5;
      };
      route = veh::Route::random_walk({centre.x + 5.0 * k, centre.y}, a.km * 1000 + 50, a.seed + k, ex, ey, land);
    } else {
      route = veh::Route::from_file(a.route);
    }
    if (!route) return failed(route.error());
    vs.emplace_back(*spec, std::move(*route), a.speed_mps);
  }
  std::FILE* log = nullptr;
  if (!a.commit_log.empty()) {
    log = std::fopen(a.commit_log.c_str(), "a");
    if (!log) return fail("cannot write --commit-log '" + a.commit_log + "'");
  }
  veh::TrailOptions to;
  to.resolution_m = a.resolution_m;
  to.max_open_tiles = a.max_open_tiles;
  std::map<std::string, std::string> last_hash;
  veh::TrailWriter trail(*db, to, [&](const std::vector<std::string>& tiles) {
    if (!log) return;
    for (const auto& t : tiles) std::fprintf(log, "%s\n", t.c_str());
    std::fflush(log);
    fsync(fileno(log));
  });
  std::vector<std::vector<WheelTrail>> wt(vs.size(), std::vector<WheelTrail>(spec->wheels.size()));
  // Wheels that run in the same track (front and rear on one side): the rearmost lays the rut,
  // as deep as all of them together make it (the multi-pass law z_k = z_1 k^alpha).
  std::vector<int> passes(spec->wheels.size(), 0);
  for (std::size_t w = 0; w < spec->wheels.size(); ++w) {
    std::size_t rear = w;
    int count = 0;
    for (std::size_t o = 0; o < spec->wheels.size(); ++o)
      if (std::abs(spec->wheels[o].y_m - spec->wheels[w].y_m) < 0.05) {
        ++count;
        if (spec->wheels[o].x_m < spec->wheels[rear].x_m) rear = o;
      }
    if (rear == w) passes[w] = count;
  }
  const double goal_m = a.km * 1000;
  Progress progress("drive", !a.json);
  std::uint64_t wheel_steps = 0, steps = 0;
  const auto t0 = std::chrono::steady_clock::now();
  double driven = 0, next_sample_m = 0;
  nlohmann::json rss_by_km = nlohmann::json::array();  // [km, resident set bytes now, pager resident bytes]
  auto current_rss = [] {
    std::ifstream statm("/proc/self/statm");
    std::uint64_t pages = 0, resident = 0;
    statm >> pages >> resident;
    return resident * static_cast<std::uint64_t>(sysconf(_SC_PAGESIZE));
  };
  for (;;) {
    bool all_done = true;
    for (const auto& v : vs) all_done = all_done && (v.finished() || v.state().distance_m >= goal_m);
    if (all_done) break;
    // The finest tiles under every vehicle, before it steps: the same surface whatever the timing.
    std::vector<stream::VehicleRequest> reqs;
    for (const auto& v : vs) reqs.push_back(v.request());
    (*pager)->update({}, reqs);
    for (int tries = 0; tries < 50; ++tries) {
      bool ready = true;
      for (const auto& v : vs)
        for (const auto& w : v.state().wheels.empty() ? std::vector<veh::WheelState>{{v.state().position}} : v.state().wheels) {
          auto h = (*pager)->height_at(w.position.x, w.position.y, 0);
          ready = ready && h && !h->fallback;
        }
      if (ready) break;
      (*pager)->drain();
      (*pager)->update({}, reqs);
    }
    veh::Ground ground{pager->get(), *soil, soil_map ? &*soil_map : nullptr, {}};
    ground.surface_offset = [&trail](double x, double y) { return trail.displacement_at(x, y); };
    for (std::size_t k = 0; k < vs.size(); ++k) {
      auto& v = vs[k];
      if (v.finished() || v.state().distance_m >= goal_m) continue;
      const double before = v.state().distance_m;
      if (auto st = v.step(a.dt_s, ground); !st) return failed(st.error());
      driven += v.state().distance_m - before;
      wheel_steps += v.spec().wheels.size();
      const double yaw = v.state().yaw_rad;
      const veh::Point left{-std::sin(yaw), std::cos(yaw)};
      for (std::size_t w = 0; w < v.spec().wheels.size(); ++w) {
        const auto& ws = v.state().wheels[w];
        const auto& spec_w = v.spec().wheels[w];
        WheelTrail& tr = wt[k][w];
        if (tr.started) {
          const double step = std::hypot(ws.position.x - tr.last.x, ws.position.y - tr.last.y);
          tr.since_m += step;
          tr.along_m += step;
        }
        tr.last = ws.position;
        if (passes[w] == 0) continue;  // a wheel ahead of another in the same track
        if (tr.started && tr.since_m < 0.5) continue;
        if (!(ws.load_n > 0)) continue;  // airborne (or not settled yet): no track
        const terra::SoilParams& ground_soil = *ws.soil;
        ++steps_by_soil[ground_soil.name];
        // The rut and its rims from terramechanics.
        auto contact = terra::rigid_wheel_contact(ground_soil, {ws.load_n, spec_w.width_m, spec_w.radius_m, a.speed_mps});
        if (!contact) return failed(contact.error());
        // First-pass depth: Bekker's (with the contact solved together), or the seed's Krotkov law.
        const double z1 = krotkov && ground_soil.krotkov_k > 0 ? terra::krotkov_depth_m(ground_soil, ws.load_n) : contact->sinkage_m;
        // Multi-pass: a rut already there of depth d_prev = z1 k^alpha counts as k passes; this
        // step adds its own (and the wheels following in the track), so each pass adds less.
        const double alpha = ground_soil.multipass_alpha;
        const double d_prev = std::max(0.0, -trail.displacement_at(ws.position.x, ws.position.y));
        const double k_prev = z1 > 0 && alpha > 0 ? std::pow(d_prev / z1, 1 / alpha) : 0.0;
        const double compressed = std::max(d_prev, z1 * std::pow(std::max(1.0, k_prev + passes[w]), alpha));
        const double rut_area = 2.0 / 3.0 * compressed * spec_w.width_m;
        const terra::RimResult rim = terra::rims(ground_soil, *contact, rut_area, spec_w.width_m, a.speed_mps);
        // Debris thrown by the wheel falls back and partly refills the rut (seed eq. 3-15): the
        // floor rises by the refill's cross-section over the rut's width (never above an older rut).
        const double depth = std::max(d_prev, compressed - rim.refill_area_m2 / (2.0 / 3.0 * spec_w.width_m));
        const double half = spec_w.width_m / 2 + std::max(rim.rim_width_m, 0.02);
        const std::array<veh::Point, 2> now{veh::Point{ws.position.x + left.x * half, ws.position.y + left.y * half},
                                            veh::Point{ws.position.x - left.x * half, ws.position.y - left.y * half}};
        if (tr.started) {
          auto p = veh::wheel_patch(tr.ends, now, depth, rim.rim_height_m, std::max(rim.rim_width_m, 0.02) / (2 * half),
                                    tr.along_m);
          // The tire's tread imprints the rut floor, at most half the rut deep, where the mesh is
          // fine enough to carry its lugs (5 cm apart): a coarser mesh would only alias them.
          const double tread = a.tread_m >= 0 ? a.tread_m : spec_w.tread_m;
          if (a.resolution_m <= kTreadResolution_m) p.groove_m = std::min(tread, 0.5 * depth);
          if (tracks::is_convex_ccw(p.quad)) {
            if (auto st = trail.lay(p); !st) return failed(st.error());
          }
        }
        tr.ends = now;
        tr.started = true;
        tr.since_m = 0;
      }
    }
    if (driven >= next_sample_m) {
      rss_by_km.push_back({driven / 1000, current_rss(), (*pager)->stats().resident_bytes});
      next_sample_m += std::max(100.0, goal_m * static_cast<double>(vs.size()) / 50);
    }
    if (++steps % 20 == 0) {
      std::vector<veh::Point> where;
      for (const auto& v : vs) where.push_back(v.state().position);
      if (auto st = trail.settle(where); !st) return failed(st.error());
      progress.update(static_cast<std::uint64_t>(driven), static_cast<std::uint64_t>(goal_m * static_cast<double>(vs.size())));
    }
  }
  if (auto st = trail.flush_all(); !st) return failed(st.error());
  progress.finish();
  if (log) std::fclose(log);
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const auto& s = trail.stats();
  const double km = driven / 1000;
  nlohmann::json hashes = nlohmann::json::object();
  for (const auto& [k, h] : s.hashes) hashes[k] = h;
  nlohmann::json j = {{"km", km},
                      {"seconds", secs},
                      {"vehicles", vs.size()},
                      {"vehicle", a.vehicle},
                      {"soil", use_map ? std::string("map") : soil->name},
                      {"wheel_steps_by_soil", steps_by_soil},
                      {"depth_model", a.depth_model},
                      {"wheel_steps", wheel_steps},
                      {"wheel_steps_per_s", secs > 0 ? static_cast<double>(wheel_steps) / secs : 0.0},
                      {"patches", s.patches},
                      {"patches_dropped", s.patches_dropped},
                      {"tiles_touched", s.hashes.size()},
                      {"tile_writes", s.tiles_written},
                      {"tiles_revisited", s.tiles_revisited},
                      {"revisit_mismatches", s.revisit_mismatches},
                      {"write_failures", s.write_failures},
                      {"patches_degenerate", s.patches_degenerate},
                      {"relief_writes", s.relief_writes},
                      {"peak_open_tiles", s.peak_open_tiles},
                      {"track_bytes", s.track_bytes()},
                      {"track_bytes_per_km", km > 0 ? static_cast<double>(s.track_bytes()) / km : 0.0},
                      {"peak_rss_bytes", peak_rss_bytes()},
                      {"peak_resident_bytes", (*pager)->stats().peak_resident_bytes},
                      {"rss_by_km", rss_by_km},
                      {"tile_hashes", hashes}};
  if (s.write_failures > 0) j["last_write_failure"] = trail.last_error();
  if (s.revisit_mismatches > 0)
    return make_error(ErrorCode::kCorrupt, "tracks read back differently from what was written (" + std::to_string(s.revisit_mismatches) + " tiles)");
  return j;
}

void add_drive_command(CLI::App& app, Outcome& outcome) {
  auto a = std::make_shared<DriveArgs>();
  CLI::App* cmd = app.add_subcommand("drive", "Drive vehicles over a world, laying tracks into its tracks layer");
  cmd->add_option("DB", a->db, "World database (opened read-write)")->required();
  cmd->add_option("--km", a->km, "Distance each vehicle drives [km]")->capture_default_str();
  cmd->add_option("--vehicle", a->vehicle, "car, truck, rover or wheel")->capture_default_str();
  cmd->add_option("--vehicles", a->vehicles, "Vehicles driving at once")->capture_default_str();
  cmd->add_option("--route", a->route, "loop (around the centre), random (a walk on land), or a file of x y lines")->capture_default_str();
  cmd->add_option("--speed", a->speed_mps, "Speed [m/s]")->capture_default_str();
  cmd->add_option("--soil", a->soil, "map (the world's soil map), or one soil everywhere: grass, mud, sand, snow, or a row of Wong's table")
      ->capture_default_str();
  cmd->add_option("--depth-model", a->depth_model, "bekker (pressure-sinkage with the contact), or seed (Krotkov's power law)")
      ->capture_default_str();
  cmd->add_option("--tread", a->tread_m, "Tread groove depth [m] (default: the vehicle's tires')");
  cmd->add_option("--cache-mb", a->cache_mb, "Pager budget [MiB]")->capture_default_str();
  cmd->add_option("--open-tiles", a->max_open_tiles, "Tiles with tracks in memory at most")->capture_default_str();
  cmd->add_option("--resolution", a->resolution_m, "Longest edge of the patch meshes [m]")->capture_default_str();
  cmd->add_option("--dt", a->dt_s, "Simulation step [s]")->capture_default_str();
  cmd->add_option("--seed", a->seed, "Seed of the random route")->capture_default_str();
  cmd->add_option("--commit-log", a->commit_log, "Append each committed tile's id to this file (fsync'd)");
  cmd->add_flag("--json", a->json, "Print figures as JSON");
  cmd->callback([a, &outcome] {
    auto j = drive(*a);
    if (!j) return void(outcome.exit_code = fail(j.error()));
    if (a->json) {
      print_json(*j);
      return;
    }
    std::printf("drove %.2f km (%zu %s on %s) in %.1f s: %llu wheel steps (%.0f/s), %llu patches, %zu tiles, %.1f kB of tracks (%.1f kB/km)\n",
                (*j)["km"].get<double>(), (*j)["vehicles"].get<std::size_t>(), a->vehicle.c_str(), (*j)["soil"].get<std::string>().c_str(),
                (*j)["seconds"].get<double>(), (*j)["wheel_steps"].get<unsigned long long>(), (*j)["wheel_steps_per_s"].get<double>(),
                (*j)["patches"].get<unsigned long long>(), (*j)["tile_hashes"].size(), (*j)["track_bytes"].get<double>() / 1e3,
                (*j)["track_bytes_per_km"].get<double>() / 1e3);
  });
}

}  // namespace furrow::cli

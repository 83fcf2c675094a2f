// furrow drive DB: parses, builds the routes and a veh::Drive (src/vehicles: the physics and
// the tracks), steps it to the distance asked, and prints its figures.

#include <unistd.h>

#include <algorithm>
#include <array>
#include <thread>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <memory>
#include <numbers>
#include <set>

#include "commands.h"
#include "drive_loop.h"
#include "furrow/dust/drive_dust.h"
#include "furrow/streaming/pager.h"
#include "furrow/terrain_db/grid_layers.h"
#include "furrow/terramechanics/soil_map.h"
#include "furrow/vehicles/drive.h"
#include "furrow/vehicles/vehicle.h"
#include "progress.h"

namespace furrow::cli {
namespace {

// --dust needs every soil the vehicles may meet to have dust parameters: the one soil, or the
// world's default and every soil its soil tiles name.
Status check_dust_soils(tdb::TerrainDb& db, const std::optional<terra::SoilParams>& soil) {
  std::set<std::string> names;
  if (soil) {
    names.insert(soil->name);
  } else {
    names.insert(db.meta().default_soil);
    FURROW_TRY(db.for_each_tile(tdb::Layer::kSoil, 0u, [&](const tdb::TileInfo& t) -> Status {
      auto blob = db.read_blob(tdb::Layer::kSoil, t.id);
      if (!blob) return blob.error();
      auto tile = tdb::decode_soil_tile(*blob);
      if (!tile) return make_error(ErrorCode::kCorrupt, "soil tile " + t.id.to_string() + ": " + tile.error().message);
      names.insert(tile->palette.begin(), tile->palette.end());
      return Status::Ok();
    }));
  }
  for (const auto& n : names) {
    auto s = soil && n == soil->name ? soil : terra::find_soil(n);
    if (s && !s->dust) return make_error(ErrorCode::kInvalidArgument, "--dust: soil '" + n + "' has no dust parameters (grass, mud, sand, snow and dry sand have)");
  }
  return Status::Ok();
}

nlohmann::json dust_json(const dust::DriveDustReport& r, double vehicle_mass_kg) {
  const dust::ClassBalance t = r.balance.total();
  nlohmann::json snaps = nlohmann::json::array();
  for (const auto& f : r.snapshots)
    snaps.push_back({{"path_bt", f.bt.string()}, {"path_ot", f.ot.string()}, {"time_s", f.time_s},
                     {"origin_m", {f.origin.x, f.origin.y, f.origin.z}}, {"resolution_m", f.resolution_m}});
  nlohmann::json settled_by_class = nlohmann::json::object();
  for (std::size_t k = 0; k < dust::kClasses; ++k)
    settled_by_class[dust::class_spec(static_cast<dust::SizeClass>(k)).name] = r.balance.by_class[k].settled_g / 1e3;
  const double balance_error = t.emitted_g > 0 ? std::abs(t.emitted_g - t.airborne_g - t.settled_g - t.escaped_g) / t.emitted_g : 0.0;
  return {{"dust_emitted_kg", t.emitted_g / 1e3},
          {"dust_airborne_kg", t.airborne_g / 1e3},
          {"dust_settled_kg", t.settled_g / 1e3},
          {"dust_escaped_kg", t.escaped_g / 1e3},
          {"dust_escaped_kg_by_reason", {{"left_world", r.balance.left_world_g / 1e3}, {"above_ceiling", r.balance.above_ceiling_g / 1e3},
                                         {"outlived", r.balance.outlived_g / 1e3}, {"dispersed", r.balance.dispersed_g / 1e3}}},
          {"dust_mass_balance_error", balance_error},
          // Cumulative, as AP-42 counts them (PM30 includes PM10, which includes PM2.5); spray apart.
          {"dust_emitted_kg_by_class", {{"pm2_5", r.ap42_pm2_5_g / 1e3}, {"pm10", r.ap42_pm10_g / 1e3}, {"pm30", r.ap42_pm30_g / 1e3},
                                        {"spray", r.emitted_g[3] / 1e3}}},
          {"dust_settled_kg_by_bin", settled_by_class},
          {"dust_ap42_clamped", r.ap42_clamped},
          {"dust_soil", r.dusty_soil},
          {"dust_silt_percent", r.dusty_soil_silt_percent},
          {"vehicle_mass_kg", vehicle_mass_kg},
          {"dust_deposit_kg", r.deposit_applied_g / 1e3},
          {"dust_deposit_outside_kg", r.deposit_dropped_g / 1e3},
          {"dust_deposit_tile_edits", r.deposit_tile_edits},
          {"dust_peak_voxels", r.plume.voxels_peak},
          {"dust_peak_bytes", r.plume.tree_bytes_peak},
          {"dust_regions_peak", r.plume.regions_peak},
          {"dust_parcels_peak", r.plume.parcels_peak},
          {"dust_voxel_updates", r.plume.voxel_updates},
          {"dust_tree_seconds", r.plume.tree_seconds},
          {"dust_transport_seconds", r.plume.transport_seconds},
          {"dust_snapshots", snaps}};
}

}  // namespace

Result<nlohmann::json> drive(const DriveArgs& a) {
  auto fail = [](const std::string& m) -> Error { return make_error(ErrorCode::kInvalidArgument, m); };
  if (!(a.km > 0) || !std::isfinite(a.km) || a.km > 1e5) return fail("--km must be positive (at most 100000)");
  if (!(a.speed_mps > 0) || !std::isfinite(a.speed_mps) || a.speed_mps > 100) return fail("--speed must be in (0, 100] m/s");
  if (!(a.cache_mb > 0) || !std::isfinite(a.cache_mb) || a.cache_mb > 1e6) return fail("--cache-mb must be a positive number of MiB");
  if (!(a.resolution_m >= 0.01) || !std::isfinite(a.resolution_m) || a.resolution_m > 5) return fail("--resolution must be in [0.01, 5] m");
  if (!(a.dt_s >= 1e-4) || !std::isfinite(a.dt_s) || a.dt_s > 1) return fail("--dt must be in [0.0001, 1] s");
  if (!(a.pace == 0 || (a.pace >= 1e-3 && a.pace <= 1e6)))
    return fail("--pace must be 0 (as fast as it goes) or in [0.001, 1000000] simulated seconds a second");
  if (a.vehicles < 1 || a.vehicles > 16) return fail("--vehicles must be 1..16");
  if (a.max_open_tiles < 1 || a.max_open_tiles > 4096) return fail("--open-tiles must be 1..4096");
  if (!(a.keep_free_mb >= 0) || a.keep_free_mb > 1e6) return fail("--keep-free-mb must be a number of MiB in [0, 1000000]");
  // Unset is -1; given, a heartbeat is a number of seconds (nan silently meant the default).
  if (a.heartbeat_s != -1 && !(a.heartbeat_s >= 0 && a.heartbeat_s <= 3600)) return fail("--heartbeat must be in [0, 3600] s");
  if (a.presence_timeout_s != -1 && !(a.presence_timeout_s >= 0 && a.presence_timeout_s <= 86400))
    return fail("--presence-timeout must be in [0, 86400] s");
  auto spec = veh::preset(a.vehicle);
  if (!spec) return spec.error();
  const bool use_map = a.soil == "map";
  std::optional<terra::SoilParams> soil;
  if (!use_map) {
    auto parsed = terra::parse_soil(a.soil);
    if (!parsed) return fail("--soil: " + parsed.error().message + "; or map, the world's soil map");
    soil = *parsed;
  }
  if (a.depth_model != "bekker" && a.depth_model != "seed") return fail("--depth-model must be bekker or seed");
  if (a.wheel_model != "arc" && a.wheel_model != "ellipse") return fail("--wheel-model must be arc or ellipse");
  if (a.bulldozing && a.wheel_model != "arc") return fail("--bulldozing needs --wheel-model arc");
  if (!(a.tread_m < 0.2) || !std::isfinite(a.tread_m)) return fail("--tread must be below 0.2 m");
  if (!std::isfinite(a.tyre_pressure_kpa)) return fail("--tyre-pressure must be 0 (rigid) to 2000 kPa");
  if (a.tyre_pressure_kpa >= 0 && a.wheel_model != "arc") return fail("--tyre-pressure needs --wheel-model arc");
  if (a.tyre_pressure_kpa >= 0)
    for (auto& w : spec->wheels) w.tyre_pressure_pa = a.tyre_pressure_kpa * 1e3;
  std::pair<double, double> wind{0, 0};
  if (a.dust) {
    auto w = parse_wind(a.wind);
    if (!w) return w.error();
    wind = *w;
    if (!(a.dust_snapshot_s >= 0) || !std::isfinite(a.dust_snapshot_s)) return fail("--dust-snapshot-s must be a positive number of seconds");
    if (!(a.dust_resolution_m >= 0.1 && a.dust_resolution_m <= 10)) return fail("--dust-resolution must be in [0.1, 10] m");
    if (!(a.dust_lifetime_s > 0 && a.dust_lifetime_s <= 86400)) return fail("--dust-lifetime must be in (0, 86400] s");
    if (!a.dust_out.empty()) {
      std::error_code ec;
      if (std::filesystem::exists(a.dust_out, ec) && !std::filesystem::is_directory(a.dust_out, ec))
        return fail("--dust-out '" + a.dust_out + "' is not a directory");
    }
  } else if (!a.dust_out.empty() || a.dust_snapshot_s > 0 || a.wind != "0,0") {
    return fail("--wind, --dust-out and --dust-snapshot-s need --dust");
  }
  auto db = tdb::TerrainDb::open(a.db, tdb::OpenMode::kReadWrite);
  if (!db) return db.error();
  if (a.presence_timeout_s >= 0) db->set_presence_timeout(a.presence_timeout_s);
  if (a.dust)
    if (auto st = check_dust_soils(*db, soil); !st) return st.error();
  stream::PagerConfig pc;
  pc.budget_bytes = static_cast<std::uint64_t>(a.cache_mb * 1048576.0);
  pc.max_ready_buffers = 4;  // a vehicle crosses a tile every few seconds, not every frame
  auto pager = stream::Pager::open(a.db, pc);
  if (!pager) return pager.error();
  const auto& meta = db->meta();
  const double ex = (meta.width - 1) * meta.spacing_x_m, ey = (meta.height - 1) * meta.spacing_y_m;
  // Routes, one per vehicle. The loop: drive_loop.h's (kept to land where it can be).
  // A tile that cannot be read is not water: a route that crosses one stops the drive before it
  // starts (the loop was planned around damaged tiles without a word); one met only while trying
  // other loops is named in the JSON.
  std::optional<Error> unreadable;
  auto land = [&](double x, double y) {
    auto h = db->height_at(x, y);
    if (!h && h.error().code != ErrorCode::kInvalidArgument && h.error().code != ErrorCode::kNotFound && !unreadable) unreadable = h.error();
    return h && *h > meta.sea_level_m + 0.5;
  };
  nlohmann::json loops = nlohmann::json::array();
  std::string planning_unreadable;
  std::vector<veh::Vehicle> vs;
  for (unsigned k = 0; k < a.vehicles; ++k) {
    Result<veh::Route> route = make_error(ErrorCode::kInvalidArgument, "");
    veh::Point centre{ex / 2, ey / 2};
    if (a.route == "loop") {
      const DriveLoop loop = default_loop(ex, ey, k, land);
      centre = {loop.centre_x_m, loop.centre_y_m};
      const double r = loop.radius_m;
      const int wet_points = loop.water_points;
      std::vector<veh::Point> pts;
      for (int i = 0; i < 720; ++i) {
        const double t = 2 * std::numbers::pi * i / 720;
        pts.push_back({centre.x + r * std::cos(t), centre.y + r * std::sin(t)});
      }
      loops.push_back({{"centre_m", {centre.x, centre.y}}, {"radius_m", r}, {"water_points", wet_points}});
      if (unreadable) planning_unreadable = unreadable->message;
      unreadable.reset();
      for (const auto& p : pts) land(p.x, p.y);  // the chosen loop itself
      route = veh::Route::polyline(pts, true);
    } else if (a.route == "random") {
      route = veh::Route::random_walk({centre.x + 5.0 * k, centre.y}, a.km * 1000 + 50, a.seed + k, ex, ey, land);
    } else {
      route = veh::Route::from_file(a.route);
    }
    if (unreadable) return make_error(unreadable->code, "cannot plan the route: " + unreadable->message + " (run furrow db verify " + a.db + ")");
    if (!route) return route.error();
    vs.emplace_back(*spec, std::move(*route), a.speed_mps);
  }
  std::FILE* log = nullptr;
  if (!a.commit_log.empty()) {
    log = std::fopen(a.commit_log.c_str(), "a");
    if (!log) return fail("cannot write --commit-log '" + a.commit_log + "'");
  }
  std::unique_ptr<std::FILE, int (*)(std::FILE*)> log_closer(log, [](std::FILE* f) { return f ? std::fclose(f) : 0; });
  // --soil map: the world's soil map, paged with the heights (the drive adds the soil layer).
  veh::DriveWorld world{&*db, pager->get(), nullptr, soil, {}};
  world.on_commit = [log](const std::vector<std::string>& tiles) {
    if (!log) return;
    for (const auto& t : tiles) std::fprintf(log, "%s\n", t.c_str());
    std::fflush(log);
    fsync(fileno(log));
  };
  veh::DriveConfig dc;
  dc.dt_s = a.dt_s;
  dc.trail.resolution_m = a.resolution_m;
  dc.trail.max_open_tiles = a.max_open_tiles;
  dc.trail.kept_free_bytes = static_cast<std::size_t>(a.keep_free_mb * 1048576.0);
  dc.trail.build_threads = a.build_threads;
  dc.depth_model = a.depth_model == "seed" ? veh::DepthModel::kKrotkov : veh::DepthModel::kBekker;
  dc.tread_m = a.tread_m;
  dc.wheel_model = a.wheel_model == "ellipse" ? veh::WheelModel::kEllipse : veh::WheelModel::kArc;
  dc.bulldozing = a.bulldozing;
  dc.heartbeat_s = a.heartbeat_s >= 0 ? a.heartbeat_s : db->shared() ? 1.0 : 0.0;
  auto drive = veh::Drive::create(std::move(world), dc, std::move(vs));
  if (!drive) return drive.error();
  veh::Drive& d = **drive;
  std::unique_ptr<dust::DriveDust> dusty;
  if (a.dust) {
    dust::DriveDustOptions o;
    o.plume.wind_x_mps = wind.first;
    o.plume.wind_y_mps = wind.second;
    o.plume.resolution_m = a.dust_resolution_m;
    o.plume.lifetime_s = a.dust_lifetime_s;
    o.plume.seed = a.seed;
    o.out_dir = a.dust_out;
    o.snapshot_every_s = a.dust_snapshot_s;
    auto attached = dust::DriveDust::attach(d, o);
    if (!attached) return attached.error();
    dusty = std::move(*attached);
  }

  const double goal_m = a.km * 1000;
  const double total_m = goal_m * static_cast<double>(a.vehicles);
  Progress progress("drive", !a.json);
  const auto t0 = std::chrono::steady_clock::now();
  double next_sample_m = 0;
  nlohmann::json rss_by_km = nlohmann::json::array();  // [km, resident set bytes now, pager resident bytes]
  auto current_rss = [] { return veh::resident_bytes(); };
  // How long each step takes on this thread (the vehicles' physics, the tracks laid, a tile write
  // waited for): a histogram of 8 buckets per doubling from 1 us, for its 99th percentile and most.
  std::array<std::uint64_t, 256> step_hist{};
  double step_ms_max = 0;
  std::uint64_t steps_timed = 0;
  while (!d.done(goal_m)) {
    const auto s0 = std::chrono::steady_clock::now();
    if (auto st = d.step(goal_m); !st) return st.error();
    if (dusty)
      if (auto st = dusty->after_step(); !st) return st.error();
    const double step_us = std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - s0).count();
    step_ms_max = std::max(step_ms_max, step_us / 1000);
    ++step_hist[static_cast<std::size_t>(std::clamp(std::floor(8 * std::log2(std::max(step_us, 1.0))), 0.0, 255.0))];
    ++steps_timed;
    if (a.pace > 0)  // no faster than --pace simulated seconds a second
      std::this_thread::sleep_until(t0 + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                                             std::chrono::duration<double>(static_cast<double>(d.stats().steps) * a.dt_s / a.pace)));
    const double driven = d.stats().driven_m;
    if (driven >= next_sample_m) {
      rss_by_km.push_back({driven / 1000, current_rss(), (*pager)->stats().resident_bytes});
      next_sample_m += std::max(100.0, total_m / 50);
    }
    if (d.stats().steps % 20 == 0) progress.update(static_cast<std::uint64_t>(driven), static_cast<std::uint64_t>(total_m));
  }
  if (auto st = d.finish(); !st) return st.error();
  if (dusty)
    if (auto st = dusty->finish(); !st) return st.error();
  progress.finish();
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  double step_ms_p99 = 0;  // the upper edge of the bucket holding the 99th percentile
  for (std::uint64_t k = 0, seen = 0; steps_timed > 0 && k < step_hist.size(); ++k)
    if ((seen += step_hist[k]) * 100 >= steps_timed * 99) {
      step_ms_p99 = std::exp2(static_cast<double>(k + 1) / 8) / 1000;
      break;
    }
  const auto& s = d.trail().stats();
  const double km = d.stats().driven_m / 1000;
  const std::uint64_t wheel_steps = d.stats().wheel_steps;
  nlohmann::json hashes = nlohmann::json::object();
  for (const auto& [k, h] : s.hashes) hashes[k] = h;
  nlohmann::json j = {{"km", km},
                      {"seconds", secs},
                      {"vehicles", d.vehicles().size()},
                      {"vehicle", a.vehicle},
                      {"soil", use_map ? std::string("map") : soil->name},
                      {"wheel_steps_by_soil", d.stats().wheel_steps_by_soil},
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
                      {"patches_near_copies", s.patches_near_copies},
                      {"drop_excess_m", s.drop_excess_m},
                      {"relief_writes", s.relief_writes},
                      {"relief_s", s.relief_s},
                      {"tile_build_s", s.build_s},
                      {"tile_commit_s", s.commit_s},
                      {"tile_write_s_max", s.write_s_max},
                      {"build_threads", d.trail().builder_threads()},
                      {"background_tile_writes", s.background_writes},
                      {"step_ms_max", step_ms_max},
                      {"step_ms_p99", step_ms_p99},
                      {"tile_build_wait_s", s.build_wait_s},
                      {"peak_open_patches", s.peak_open_patches},
                      {"peak_open_bytes", s.peak_open_bytes},
                      {"peak_built_tile_bytes", s.peak_built_tile_bytes},
                      {"peak_open_tiles", s.peak_open_tiles},
                      {"track_bytes", s.track_bytes()},
                      {"track_bytes_per_km", km > 0 ? static_cast<double>(s.track_bytes()) / km : 0.0},
                      {"peak_rss_bytes", peak_rss_bytes()},
                      {"peak_free_heap_bytes", s.peak_free_heap_bytes},
                      {"heap_trims", s.heap_trims},
                      {"peak_resident_bytes", (*pager)->stats().peak_resident_bytes},
                      {"rss_by_km", rss_by_km},
                      {"tile_hashes", hashes}};
  // Who the ground stopped, where, after how far, and why; the mean slip of the driven wheels.
  nlohmann::json stuck = nlohmann::json::array();
  double slip_sum = 0;
  std::uint64_t slip_n = 0;
  for (std::size_t k = 0; k < d.vehicles().size(); ++k) {
    const veh::VehicleState& state = d.vehicles()[k].state();
    if (d.vehicles()[k].stuck())
      stuck.push_back({{"vehicle", k}, {"position_m", {state.position.x, state.position.y}}, {"km", state.distance_m / 1000}, {"cause", veh::to_string(state.stuck)}});
  }
  slip_sum = d.stats().slip_sum;
  slip_n = d.stats().slip_samples;
  j["vehicles_stuck"] = stuck.size();
  j["stuck"] = stuck;
  j["slip_mean"] = slip_n > 0 ? slip_sum / static_cast<double>(slip_n) : 0.0;
  j["wheel_model"] = a.wheel_model;
  j["bulldozing"] = a.bulldozing;
  j["tyre_pressure_kpa"] = spec->wheels.empty() ? 0.0 : spec->wheels.front().tyre_pressure_pa / 1e3;
  if (!loops.empty()) j["loops"] = loops;
  if (!planning_unreadable.empty()) j["planning_unreadable"] = planning_unreadable;  // a loop tried and left for it
  j["store"] = d.db().shared() ? "postgresql" : "sqlite";
  if (d.db().shared()) {
    // Other hosts' published patches that nobody was left to stitch, stitched at the end (not
    // in the figures above, which are this drive's own tracks).
    j["tiles_settled"] = s.tiles_settled;
    j["settle_failures"] = s.settle_failures;
    j["settle_s"] = s.settle_s;
  }
  j["stored_bytes"] = d.db().file_bytes();
  if (dc.heartbeat_s > 0) {
    // A host among others: what it committed and what it took in from them.
    const auto& ds = d.stats();
    std::vector<double> lat = ds.change_latency_s;
    std::sort(lat.begin(), lat.end());
    auto pct = [&](double q) { return lat.empty() ? 0.0 : lat[std::min(lat.size() - 1, static_cast<std::size_t>(q * static_cast<double>(lat.size())))] * 1e3; };
    j["heartbeat_s"] = dc.heartbeat_s;
    j["heartbeats"] = ds.heartbeats;
    j["server_round_trips"] = d.db().round_trips();  // every statement and pipeline, opening included
    j["changes_seen"] = ds.changes_seen;
    j["tiles_merged"] = s.tiles_merged;
    j["tiles_refreshed"] = s.tiles_refreshed;
    j["tiles_left_to_others"] = s.tiles_left_to_others;
    j["tiles_taken_over"] = s.tiles_taken_over;
    j["patches_from_others"] = s.patches_from_others;
    j["patch_placements"] = s.patch_placements;
    j["patches_published"] = s.patches_published;
    j["change_latency_ms_p50"] = pct(0.5);
    j["change_latency_ms_p99"] = pct(0.99);
    j["change_latency_samples"] = lat.size();
  }
  if (dusty) j.update(dust_json(dusty->report(), d.vehicles().front().spec().mass_kg));  // water_points > 0: no loop on land; vehicles stop at the shore
  if (s.write_failures > 0) j["last_write_failure"] = d.trail().last_error();
  if (s.settle_failures > 0) j["last_settle_failure"] = d.trail().last_settle_error();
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
  cmd->add_option("--soil", a->soil, "map (the world's soil map), or one soil everywhere: grass, mud, sand, snow, or a row of Wong's table (SOIL@DEPTH: a layer DEPTH m deep over a firm base)")
      ->capture_default_str();
  cmd->add_option("--depth-model", a->depth_model, "bekker (pressure-sinkage with the contact), or seed (Krotkov's power law)")
      ->capture_default_str();
  cmd->add_option("--wheel-model", a->wheel_model,
                  "arc (the rigid wheel's stresses over its contact arc: slip, traction, getting stuck) or ellipse (the seed's mean "
                  "pressure, at the set speed)")
      ->capture_default_str();
  cmd->add_flag("--bulldozing", a->bulldozing,
               "With --wheel-model arc: add Bekker's bulldozing resistance of the soil pushed ahead of each wheel (derived for deep "
               "sinkage; too large at small sinkage in cohesive soils)");
  cmd->add_option("--tyre-pressure", a->tyre_pressure_kpa,
                  "Every tyre's inflation plus carcass pressure [kPa] (0: rigid wheels; default: the vehicle's, car 250, truck 500); "
                  "a tyre flattens on ground that pushes back harder")
      ->check(CLI::Range(0.0, 2000.0));
  cmd->add_option("--tread", a->tread_m, "Tread groove depth [m] (default: the vehicle's tires')")->check(CLI::NonNegativeNumber);
  cmd->add_option("--cache-mb", a->cache_mb, "Pager budget [MiB]")->capture_default_str();
  cmd->add_option("--open-tiles", a->max_open_tiles, "Tiles with tracks in memory at most")->capture_default_str();
  cmd->add_option("--keep-free-mb", a->keep_free_mb,
                  "Freed memory kept for the next tile's stitch [MiB]; holding more after a write, the drive hands all of it back "
                  "(0: after every write, 40 MB smaller and 1.4 times slower: each stitch faults its pages in again)")
      ->capture_default_str();
  cmd->add_option("--build-threads", a->build_threads,
                  "Tiles the vehicles leave are stitched beside the drive, this many writes at once, and committed in order "
                  "(0: on the drive's thread, the drive waiting; a shared world always writes at once); the tiles are the same")
      ->check(CLI::Range(0, 16))
      ->capture_default_str();
  cmd->add_option("--resolution", a->resolution_m, "Longest edge of the patch meshes [m]")->capture_default_str();
  cmd->add_option("--dt", a->dt_s, "Simulation step [s]")->capture_default_str();
  cmd->add_option("--pace", a->pace,
                  "Drive no faster than this many simulated seconds a second (1: real time, as a simulator steps it; 0: as fast as it "
                  "goes); step_ms_max and step_ms_p99 in --json say how long a step took");
  cmd->add_option("--seed", a->seed, "Seed of the random route")->capture_default_str();
  cmd->add_option("--heartbeat", a->heartbeat_s,
                  "On a world other hosts share: commit the open tiles and take in the others' every this many simulated seconds "
                  "(default 1 on a server world; 0: only as the vehicles leave tiles)");
  cmd->add_option("--presence-timeout", a->presence_timeout_s,
                  "On a world other hosts share: another host silent this long [s, wall time] counts as gone from its tiles, "
                  "which this host may then stitch (default 60, FURROW_PRESENCE_TIMEOUT_S; 0: never)");
  cmd->add_option("--commit-log", a->commit_log, "Append each committed tile's id to this file (fsync'd)");
  cmd->add_flag("--dust", a->dust, "Raise dust (AP-42 by size class): a plume in OctoMap octrees, the deposit in the dust layer");
  cmd->add_option("--wind", a->wind, "Wind VX,VY [m/s] that carries the dust")->capture_default_str();
  cmd->add_option("--dust-out", a->dust_out, "Folder for the plume's snapshots (.bt and .ot per region)");
  cmd->add_option("--dust-snapshot-s", a->dust_snapshot_s, "Snapshot every this many simulated seconds (and at the end)");
  cmd->add_option("--dust-resolution", a->dust_resolution_m, "Voxel edge of the dust octrees [m]")->capture_default_str();
  cmd->add_option("--dust-lifetime", a->dust_lifetime_s, "Airborne dust older than this escapes the simulation [s]")->capture_default_str();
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
    // A vehicle the ground stopped is what a reader of this line most needs to know.
    for (const auto& st : (*j)["stuck"])
      std::printf("vehicle %zu stuck (%s) at %.1f, %.1f after %.2f km\n", st["vehicle"].get<std::size_t>(), st["cause"].get<std::string>().c_str(),
                  st["position_m"][0].get<double>(), st["position_m"][1].get<double>(), st["km"].get<double>());
  });
}

}  // namespace furrow::cli

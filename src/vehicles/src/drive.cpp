#include "furrow/vehicles/drive.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numbers>

#include "furrow/streaming/layer_loaders.h"
#include "furrow/terramechanics/sinkage.h"
#include "furrow/tracks/patch.h"

namespace furrow::veh {
namespace {

Error invalid(const std::string& m) { return make_error(ErrorCode::kInvalidArgument, m); }

// The ground a pass meets under the wheel: the state the deepest stored rut there left (v3
// tracks), else one reconstructed from a rut laid before ground states were stored (v1/v2: its
// depth counts as the passes the multi-pass law needs to reach it at this pass's first-pass
// sinkage), else virgin soil.
terra::GroundState ground_under(const TrackProbe& probe, const terra::SoilParams& soil, const terra::PassLoad& load) {
  terra::GroundState g;
  const double d_prev = std::max(0.0, -probe.displacement_m);
  // A patch's ground state is its rut's floor; a wheel that only meets the rut's wall (less than
  // 90 % of the patch's depth under it) rebuilds the state from the depth it meets instead.
  const bool on_floor = probe.deepest && d_prev >= 0.9 * probe.deepest->depth_m;
  if (on_floor && probe.deepest->ground_passes > 0) {
    g.max_pressure_pa = probe.deepest->ground_max_pressure_pa;
    g.virgin_sinkage_m = probe.deepest->ground_virgin_sinkage_m;
    g.sinkage_m = std::max(probe.deepest->ground_sinkage_m, d_prev);
    g.passes = probe.deepest->ground_passes;
  } else if (d_prev > 0 && load.virgin_sinkage_m > 0 && soil.multipass_alpha > 0) {
    g.max_pressure_pa = load.pressure_pa;
    g.virgin_sinkage_m = load.virgin_sinkage_m;
    g.sinkage_m = d_prev;
    // At most kMaxPasses (a tracks tile stores no more): a dry sand's small alpha makes the
    // power explode for a rut a few times the first-pass depth.
    const double k = std::pow(d_prev / load.virgin_sinkage_m, 1 / soil.multipass_alpha);
    g.passes = static_cast<std::uint32_t>(std::floor(std::min(k, static_cast<double>(tracks::kMaxGroundPasses))));
  }
  return g;
}

}  // namespace

Drive::Drive(DriveWorld world, DriveConfig config, std::vector<Vehicle> vehicles)
    : world_(std::move(world)), config_(config), vehicles_(std::move(vehicles)) {
  trail_ = std::make_unique<TrailWriter>(*world_.db, config_.trail, [this](const std::vector<std::string>& tiles) {
    if (world_.on_commit) world_.on_commit(tiles);
    for (const auto& hook : commit_hooks_) hook(tiles);
  });
  if (!world_.soil_map && !world_.soil) {
    // The world's soil map, paged: wait_for_tiles has the soil tiles under the wheels resident.
    stream::Pager* pager = world_.pager;
    auto map = terra::SoilMap::over(pager->meta(), [this, pager](tdb::TileId id) -> Result<const tdb::SoilTile*> {
      // Resident for the wheels that wait_for_tiles waited for; a wheel that moved onto another
      // tile in this step (or the first step, before any wheel stood anywhere) waits for it here.
      for (int round = 0; round < 50; ++round) {
        if (const tdb::SoilTile* t = stream::find_soil(*pager, id)) return t;
        if (pager->state(tdb::Layer::kSoil, id) == stream::TileState::kFailed)
          return make_error(ErrorCode::kCorrupt, "soil tile " + id.to_string() + " is damaged (furrow db verify names it)");
        pump_pager({}, {{tdb::Layer::kSoil, id, 1e7}});
      }
      return make_error(ErrorCode::kIo, "soil tile " + id.to_string() + " did not load (the pager's budget is too small?)");
    });
    if (map) paged_soil_.emplace(std::move(*map));
  }
  ground_ = Ground{};
  ground_.pager = world_.pager;
  // A wheel that moved onto a tile still loading waits for it (wait_for_tiles covers where the
  // wheels stood before the step), with the vehicles' own requests so nothing else stops being wanted.
  ground_.height_m = [this](double x, double y) -> Result<double> {
    stream::Pager& pager = *world_.pager;
    for (std::uint32_t round = 0;; ++round) {
      auto h = pager.height_at(x, y, 0);
      if (!h) return std::move(h).error();
      if (!h->fallback || round >= config_.max_wait_rounds) return h->height_m;
      // A damaged tile does not load: the coarser level answers, as wait_for_tiles lets it.
      if (pager.state(tdb::tile_at(pager.meta(), 0, x, y).id) == stream::TileState::kFailed) return h->height_m;
      pump_pager({{x, y, 0, 0, 1}}, {});
    }
  };
  ground_.wheel_model = config_.wheel_model;
  ground_.bulldozing = config_.bulldozing;
  ground_.sea_level_m = world_.db->meta().sea_level_m;
  ground_.soil = world_.soil.value_or(terra::SoilParams{});
  ground_.soil_map = paged_soil_ ? &*paged_soil_ : world_.soil_map;
  ground_.surface_offset = [this](double x, double y) {
    const double tracks = trail_->displacement_at(x, y);
    double above = 0;
    for (const auto& layer : surfaces_) above += layer(x, y, tracks);
    return tracks + above;
  };
  for (const auto& v : vehicles_) {
    const auto& wheels = v.spec().wheels;
    tracks_.emplace_back(wheels.size());
    // Wheels that run in the same track (front and rear on one side): the rearmost lays the rut,
    // one pass for each of them.
    std::vector<int> passes(wheels.size(), 0);
    for (std::size_t w = 0; w < wheels.size(); ++w) {
      std::size_t rear = w;
      int count = 0;
      for (std::size_t o = 0; o < wheels.size(); ++o)
        if (std::abs(wheels[o].y_m - wheels[w].y_m) < 0.05) {
          ++count;
          if (wheels[o].x_m < wheels[rear].x_m) rear = o;
        }
      if (rear == w) passes[w] = count;
    }
    passes_.push_back(std::move(passes));
  }
}

Result<std::unique_ptr<Drive>> Drive::create(DriveWorld world, DriveConfig config, std::vector<Vehicle> vehicles) {
  if (!world.db || !world.pager) return invalid("a drive needs a world and a pager");
  if (!world.soil_map && !world.soil && !world.pager->pages(tdb::Layer::kSoil))
    FURROW_TRY(world.pager->add_layer(stream::make_soil_loader()));
  const auto& meta = world.db->meta();
  if (std::abs(meta.spacing_x_m - meta.spacing_y_m) > 1e-12)
    return invalid("furrow drive needs square cells (spacing x = spacing y); import the DEM resampled to a square grid");
  // Below 0.1 ms a drive is billions of steps (a hang, not a finer answer): 10 kHz is past any wheel's dynamics.
  if (!(config.dt_s >= 1e-4) || !std::isfinite(config.dt_s) || config.dt_s > 1) return invalid("the step must be in [0.0001, 1] s");
  if (!(config.patch_spacing_m > 0) || !std::isfinite(config.patch_spacing_m)) return invalid("the patch spacing must be positive");
  if (!(config.trail.resolution_m >= 0.01) || !std::isfinite(config.trail.resolution_m) || config.trail.resolution_m > 5)
    return invalid("the resolution must be in [0.01, 5] m");
  if (!(config.tread_m < 0.2) || !std::isfinite(config.tread_m)) return invalid("the tread must be below 0.2 m");
  if (vehicles.empty()) return invalid("a drive needs a vehicle");
  if (config.settle_every_steps == 0) config.settle_every_steps = 1;
  // A host among others drives on while the server is away, its patches queued.
  if (world.db->shared() && config.heartbeat_s > 0) world.db->set_retry_limit(config.server_wait_s);
  auto drive = std::unique_ptr<Drive>(new Drive(std::move(world), config, std::move(vehicles)));
  if (!drive->world_.soil_map && !drive->world_.soil && !drive->paged_soil_)
    return invalid("the world's default soil '" + meta.default_soil + "' is unknown");
  return drive;
}

bool Drive::done(double goal_m) const {
  return std::all_of(vehicles_.begin(), vehicles_.end(), [goal_m](const Vehicle& v) { return v.finished() || v.state().distance_m >= goal_m; });
}

// The finest tiles under every vehicle, before it steps: the same surface whatever the timing.
Status Drive::wait_for_tiles() {
  std::vector<stream::VehicleRequest> reqs;
  for (const auto& v : vehicles_) reqs.push_back(v.request());
  stream::Pager& pager = *world_.pager;
  const std::vector<stream::LayerRequest> layers = layer_requests();
  pager.update({}, reqs, {}, layers);
  auto resident_at = [&](Point p) {
    auto h = pager.height_at(p.x, p.y, 0);
    if (!h || h->fallback) return false;
    const tdb::TileId id = tdb::tile_at(pager.meta(), 0, p.x, p.y).id;
    auto ready = [&](tdb::Layer layer) {
      const stream::TileState s = pager.state(layer, id);
      return s == stream::TileState::kResident || s == stream::TileState::kDirty || s == stream::TileState::kWriting ||
             s == stream::TileState::kFailed;  // a damaged tile: the step reports it
    };
    if (paged_soil_ && !ready(tdb::Layer::kSoil)) return false;
    for (tdb::Layer layer : wheel_layers_)
      if (!ready(layer)) return false;
    return true;
  };
  for (std::uint32_t tries = 0; tries < config_.max_wait_rounds; ++tries) {
    bool ready = true;
    for (const auto& v : vehicles_) {
      const auto& wheels = v.state().wheels;
      if (wheels.empty()) ready = ready && resident_at(v.state().position);
      for (const auto& w : wheels) ready = ready && resident_at(w.position);
    }
    if (ready) break;
    pager.drain();
    pager.update({}, reqs, {}, layers);
  }
  return Status::Ok();
}

void Drive::pump_pager(const std::vector<stream::VehicleRequest>& extra_vehicles, const std::vector<stream::LayerRequest>& extra_layers) {
  std::vector<stream::VehicleRequest> reqs;
  for (const auto& v : vehicles_) reqs.push_back(v.request());
  reqs.insert(reqs.end(), extra_vehicles.begin(), extra_vehicles.end());
  std::vector<stream::LayerRequest> layers = layer_requests();
  layers.insert(layers.end(), extra_layers.begin(), extra_layers.end());
  world_.pager->update({}, reqs, {}, layers);
  world_.pager->drain();
}

std::vector<stream::LayerRequest> Drive::layer_requests() const {
  std::vector<stream::LayerRequest> out;
  for (const auto& source : request_sources_) source(out);
  return out;
}

Status Drive::step(double goal_m) {
  FURROW_TRY(wait_for_tiles());
  for (std::size_t k = 0; k < vehicles_.size(); ++k) {
    Vehicle& v = vehicles_[k];
    if (v.finished() || v.state().distance_m >= goal_m) continue;
    const double before = v.state().distance_m;
    // Each track starts where its wheel starts (the first patch reaches back to it).
    for (std::size_t w = 0; w < v.spec().wheels.size(); ++w) {
      WheelTrack& tr = tracks_[k][w];
      if (tr.started) continue;
      const Point at = v.state().wheels[w].position;
      const double half = v.spec().wheels[w].width_m / 2 + 0.02, yaw = v.state().yaw_rad;
      const Point left{-std::sin(yaw), std::cos(yaw)};
      tr.ends = {Point{at.x + left.x * half, at.y + left.y * half}, Point{at.x - left.x * half, at.y - left.y * half}};
      tr.last = at;
      tr.started = true;
    }
    FURROW_TRY(v.step(config_.dt_s, ground_));
    // Where it stops (stuck, the route's end, the goal), each track's last patch reaches it.
    const bool halted = v.stuck() || v.finished() || v.state().distance_m >= goal_m;
    stats_.driven_m += v.state().distance_m - before;
    stats_.wheel_steps += v.spec().wheels.size();
    for (std::size_t w = 0; w < v.spec().wheels.size(); ++w) {
      const WheelState& ws = v.state().wheels[w];
      WheelContact c;
      c.vehicle = k;
      c.wheel = w;
      c.time_s = v.state().time_s;
      c.position = ws.position;
      c.ground_m = ws.ground_m;
      c.load_n = ws.load_n;
      c.sinkage_m = ws.sinkage_m;
      c.slip = ws.slip;
      if (ws.load_n > 0) stats_.slip_sum += ws.slip, ++stats_.slip_samples;
      c.speed_mps = ws.speed_mps;
      c.width_m = v.spec().wheels[w].width_m;
      c.soil = ws.soil;
      WheelTrack& tr = tracks_[k][w];
      if (tr.started) {
        const double moved = std::hypot(ws.position.x - tr.last.x, ws.position.y - tr.last.y);
        tr.since_m += moved;
        tr.along_m += moved;
      }
      tr.last = ws.position;
      // The rearmost wheel of each track lays a patch every patch_spacing_m, where it carries load,
      // and a last one up to where it stands when the vehicle stops.
      const double every = halted ? 0.01 : config_.patch_spacing_m;
      if (passes_[k][w] > 0 && tr.since_m >= every && ws.load_n > 0 && ws.soil) FURROW_TRY(lay(k, w, *ws.soil, c));
      for (const auto& hook : hooks_) hook(c);
    }
  }
  if (config_.heartbeat_s > 0) {
    double t = 0;
    for (const auto& v : vehicles_) t = std::max(t, v.state().time_s);
    if (t >= next_heartbeat_s_) {
      FURROW_TRY(heartbeat());
      next_heartbeat_s_ = t + config_.heartbeat_s;
    }
  }
  if (++stats_.steps % config_.settle_every_steps == 0) {
    std::vector<Point> where;
    for (const auto& v : vehicles_) where.push_back(v.state().position);
    FURROW_TRY(trail_->settle(where));
  }
  // A wheel's probe that had to commit a write building beside the drive, and failed, has no
  // error to return: the step that saw it ends the drive.
  return trail_->write_status();
}

Status Drive::lay(std::size_t k, std::size_t w, const terra::SoilParams& soil, WheelContact& c) {
  const Vehicle& v = vehicles_[k];
  const WheelState& ws = v.state().wheels[w];
  const WheelSpec& spec = v.spec().wheels[w];
  WheelTrack& tr = tracks_[k][w];
  const double b = spec.width_m;
  ++stats_.wheel_steps_by_soil[soil.name];
  // The contact: the rigid wheel's over its arc, at this step's slip (what the vehicle sank by), or
  // the seed's ellipse solved with its sinkage; a wheel that sank through to its axle or the base
  // lays what it sank.
  terra::Contact contact;
  if (config_.wheel_model == WheelModel::kArc || v.stuck()) {
    contact.sinkage_m = ws.sinkage_m;
    contact.half_length_m = std::max(ws.contact_length_m, 1e-3);
    contact.area_m2 = std::numbers::pi * contact.half_length_m * b / 2;
    contact.pressure_pa = ws.load_n / contact.area_m2;
  } else {
    auto solved = terra::rigid_wheel_contact(soil, {ws.load_n, b, spec.radius_m, ws.speed_mps});
    if (!solved) return std::move(solved).error();
    contact = *solved;
  }
  // First-pass sinkage: the wheel model's, or the seed's Krotkov law.
  const bool krotkov = config_.depth_model == DepthModel::kKrotkov && soil.krotkov_k > 0;
  const terra::PassLoad load{contact.pressure_pa, krotkov ? terra::krotkov_depth_m(soil, ws.load_n) : contact.sinkage_m};
  // Multi-pass (MODEL.md 1.2): the ground continues from the state the ruts there left; each
  // wheel running in this track is one pass.
  const TrackProbe probe = trail_->probe(ws.position.x, ws.position.y);
  const double d_prev = std::max(0.0, -probe.displacement_m);
  terra::GroundState g = ground_under(probe, soil, load);
  for (int pass = 0; pass < passes_[k][w]; ++pass) (void)terra::apply_pass(soil, load, g);
  // No deeper than the soil's layer: below it lies the firm base.
  const double compressed = std::min(std::max(d_prev, g.sinkage_m), std::max(d_prev, soil.layer_depth_m));
  const double rut_area = 2.0 / 3.0 * compressed * b;
  const terra::RimResult rim = terra::rims(soil, contact, rut_area, b, ws.speed_mps);
  // Debris thrown by the wheel falls back and partly refills the rut (seed eq. 3-15): the floor
  // rises by the refill's cross-section over the rut's width (never above an older rut).
  const double depth = std::max(d_prev, compressed - rim.refill_area_m2 / (2.0 / 3.0 * b));
  const double rim_w = std::max(rim.rim_width_m, 0.02);
  const double half = b / 2 + rim_w;
  const double yaw = v.state().yaw_rad;
  const Point left{-std::sin(yaw), std::cos(yaw)};
  const std::array<Point, 2> now{Point{ws.position.x + left.x * half, ws.position.y + left.y * half},
                                 Point{ws.position.x - left.x * half, ws.position.y - left.y * half}};
  if (tr.started) {
    tracks::TrackPatch p = wheel_patch(tr.ends, now, depth, rim.rim_height_m, rim_w / (2 * half), tr.along_m);
    // The rut's section is the contact's Froehlich profile (tracks::make_cross_section).
    p.froehlich_nu = soil.nu;
    p.contact_aspect = contact.half_length_m / b;
    p.ground_max_pressure_pa = g.max_pressure_pa;
    p.ground_virgin_sinkage_m = g.virgin_sinkage_m;
    p.ground_sinkage_m = g.sinkage_m;
    p.ground_passes = g.passes;
    // The tire's tread imprints the rut floor, at most half the rut deep, where the mesh is fine
    // enough to carry its lugs (5 cm apart): a coarser mesh would only alias them.
    const double tread = config_.tread_m >= 0 ? config_.tread_m : spec.tread_m;
    if (config_.trail.resolution_m <= config_.tread_resolution_m) p.groove_m = std::min(tread, 0.5 * depth);
    if (tracks::is_convex_ccw(p.quad)) {
      FURROW_TRY(trail_->lay(p));
      c.laid_patch = true;
      c.rut_depth_m = depth;
      c.contact_pressure_pa = contact.pressure_pa;
    }
  }
  tr.ends = now;
  tr.started = true;
  tr.since_m = 0;
  return Status::Ok();
}

Status Drive::heartbeat() {
  ++stats_.heartbeats;
  const std::uint64_t deferred = trail_->stats().offline_commits;
  FURROW_TRY(trail_->commit_open());
  auto changes = world_.db->poll_changes();
  if (!changes && changes.error().code == ErrorCode::kIo) {
    ++stats_.offline_heartbeats;  // the server is away: drive on, on what this host has
    return Status::Ok();
  }
  if (trail_->stats().offline_commits > deferred) ++stats_.offline_heartbeats;
  if (!changes) return std::move(changes).error();
  if (changes->empty()) return Status::Ok();
  stats_.changes_seen += changes->size();
  FURROW_TRY(trail_->refresh(*changes));
  const double now = std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
  for (const tdb::TileChange& c : *changes)
    if ((c.layer == tdb::Layer::kTracks || c.layer == tdb::Layer::kTrackPatches) && c.committed_unix_s > 0)
      stats_.change_latency_s.push_back(std::max(0.0, now - c.committed_unix_s));
  return Status::Ok();
}

Drive::~Drive() {
  // The layers that added commit hooks may be gone already (their owners are made after the
  // drive, so destroyed before it): the world's on_commit alone hears of this last commit.
  commit_hooks_.clear();
  if (trail_) (void)trail_->finish_writes();
}

Status Drive::finish() {
  if (world_.db->shared()) world_.db->set_retry_limit(30);  // the last commit waits for the server
  Status flushed = trail_->flush_all();
  if (world_.db->shared() && config_.heartbeat_s > 0) world_.db->set_retry_limit(config_.server_wait_s);
  FURROW_TRY(std::move(flushed));
  if (config_.heartbeat_s > 0) {
    // The last word from the other hosts, so that the figures count what arrived meanwhile.
    auto changes = world_.db->poll_changes();
    if (changes) stats_.changes_seen += changes->size();
    FURROW_TRY(trail_->reread_hashes());
  }
  return Status::Ok();
}

}  // namespace furrow::veh

#include "furrow/dust/drive_dust.h"

#include <algorithm>
#include <cmath>
#include <list>
#include <unordered_map>

#include "furrow/terrain_db/database.h"

namespace furrow::dust {
// Level-0 height tiles read through the dust's own connection, a few at a time: the plume's
// ground is the terrain as stored, whatever the pager holds at the moment (so the plume does
// not depend on timing).
struct DriveDust::GroundCache {
  tdb::TerrainDb* db = nullptr;
  std::list<std::pair<tdb::TileId, tdb::HeightTile>> tiles;  // most recent first
  static constexpr std::size_t kTiles = 16;
  std::string error;

  double at(double x, double y) {
    const tdb::WorldMeta& m = db->meta();
    const double u = std::clamp(x / m.spacing_x_m, 0.0, static_cast<double>(m.width - 1));
    const double v = std::clamp(y / m.spacing_y_m, 0.0, static_cast<double>(m.height - 1));
    const auto i = std::min(static_cast<std::uint32_t>(u), m.width - 2), j = std::min(static_cast<std::uint32_t>(v), m.height - 2);
    const tdb::LevelGrid g = tdb::level_grid(m, 0);
    const tdb::TileId id{0, std::min(i / m.tile_size, g.tiles_x - 1), std::min(j / m.tile_size, g.tiles_y - 1)};
    auto it = tiles.begin();
    if (tiles.empty() || !(it->first == id)) it = std::find_if(tiles.begin(), tiles.end(), [&](const auto& t) { return t.first == id; });
    if (it == tiles.end()) {
      auto t = db->read_height(id);
      if (!t) {
        if (error.empty()) error = t.error().message;
        return 0;
      }
      tiles.emplace_front(id, std::move(*t));
      if (tiles.size() > kTiles) tiles.pop_back();
      it = tiles.begin();
    } else if (it != tiles.begin()) {
      tiles.splice(tiles.begin(), tiles, it);
      it = tiles.begin();
    }
    const tdb::HeightTile& t = it->second;
    const std::uint32_t li = i - g.tile_first(id.x), lj = j - g.tile_first(id.y);
    return tdb::cell_height(t.height_m(li, lj), t.height_m(li + 1, lj), t.height_m(li, lj + 1), t.height_m(li + 1, lj + 1), u - i, v - j);
  }
};

DriveDust::DriveDust(veh::Drive& drive, DriveDustOptions options) : drive_(drive), options_(std::move(options)) {}
DriveDust::~DriveDust() = default;

Result<std::unique_ptr<DriveDust>> DriveDust::attach(veh::Drive& drive, DriveDustOptions options) {
  if (!(options.release_interval_s > 0 && options.release_interval_s <= 10))
    return make_error(ErrorCode::kInvalidArgument, "dust release interval must be in (0, 10] s");
  if (options.snapshot_every_s < 0 || !std::isfinite(options.snapshot_every_s))
    return make_error(ErrorCode::kInvalidArgument, "--dust-snapshot-s must be a positive number of seconds");
  auto heights = tdb::TerrainDb::open(drive.db().path());
  if (!heights) return heights.error();
  const tdb::WorldMeta& meta = drive.db().meta();
  options.plume.extent_x_m = (meta.width - 1) * meta.spacing_x_m;
  options.plume.extent_y_m = (meta.height - 1) * meta.spacing_y_m;
  auto self = std::unique_ptr<DriveDust>(new DriveDust(drive, options));
  self->heights_ = std::make_unique<tdb::TerrainDb>(std::move(*heights));
  self->ground_ = std::make_unique<GroundCache>();
  self->ground_->db = self->heights_.get();
  stream::Pager& pager = drive.pager();
  if (!pager.pages(tdb::Layer::kDust)) FURROW_TRY(pager.add_layer(make_dust_loader()));
  DriveDust* d = self.get();
  self->deposit_ = std::make_unique<DepositLayer>(pager, [&drive](double x, double y) {
    // The tracks alone (the deposit fills them): the drive's surface less the layers above them.
    return drive.trail().displacement_at(x, y);
  });
  auto plume = Plume::create(
      options.plume, [d](double x, double y) { return d->ground_->at(x, y); },
      [d](double x, double y, double grams, const terra::SoilDust& soil) { d->deposit_->add(x, y, grams, soil.deposit_density_kg_m3); });
  if (!plume) return plume.error();
  self->plume_ = std::move(*plume);
  drive.add_wheel_layer(tdb::Layer::kDust);
  drive.add_commit_hook([d](const std::vector<std::string>&) { d->tracks_committed_ = true; });
  drive.add_layer_requests([d](std::vector<stream::LayerRequest>& out) { d->deposit_->requests(out); });
  drive.add_surface([d](double x, double y, double tracks_m) { return d->deposit_->raise_m(x, y, tracks_m); });
  drive.add_wheel_hook([d](const veh::WheelContact& c) {
    if (!c.soil || !(c.load_n > 0)) return;
    ++d->steps_by_soil_[c.soil->name];
    if (!c.soil->dust) {
      if (d->error_.empty())
        d->error_ = "soil '" + c.soil->name + "' has no dust parameters (--dust knows grass, mud, sand, snow and dry sand)";
      return;
    }
    const terra::SoilDust& sd = *c.soil->dust;
    d->silt_by_soil_[c.soil->name] = sd.silt_percent;
    if (c.speed_mps < sd.threshold_mps || sd.wet) return;
    const veh::Vehicle& v = d->drive_.vehicles()[c.vehicle];
    const double mass = v.spec().mass_kg;
    const BinRates rates = bin_rates(sd, mass);
    d->ap42_clamped_ = d->ap42_clamped_ || rates.clamped;
    // AP-42's rate is per vehicle distance: the vehicle's travel this step, spread over its wheels
    // by their share of the load it stands on now (the shares add up to one).
    const double km = v.state().speed_mps * d->drive_.config().dt_s / 1000;
    double total_load = 0;
    for (const veh::WheelState& w : v.state().wheels) total_load += std::max(0.0, w.load_n);
    const double share = total_load > 0 ? c.load_n / total_load : 0.0;
    Release r;
    r.contact = {c.position.x, c.position.y, c.ground_m};
    r.heading_x = std::cos(v.state().yaw_rad);
    r.heading_y = std::sin(v.state().yaw_rad);
    r.speed_mps = c.speed_mps;
    r.width_m = c.width_m;
    r.wake_height_m = d->options_.wake_height_m;
    r.soil = &sd;
    Gathered& g = d->gathered_[{c.vehicle, c.wheel}];
    const std::array<double, kClasses> before = g.since_s > 0 ? g.release.grams : std::array<double, kClasses>{};
    g.release = r;  // where the wheel is now, with the mass gathered since the last parcel
    for (std::size_t k = 0; k < kClasses; ++k) g.release.grams[k] = before[k] + rates.g_per_vkm[k] * km * share;
    g.since_s += d->drive_.config().dt_s;
    if (g.since_s + 1e-9 >= d->options_.release_interval_s) {
      d->pending_.push_back(g.release);
      g = Gathered{};
    }
  });
  return self;
}

Status DriveDust::after_step() {
  if (!error_.empty()) return make_error(ErrorCode::kInvalidArgument, error_);
  double t = time_s_;
  for (const auto& v : drive_.vehicles()) t = std::max(t, v.state().time_s);
  for (const Release& r : pending_) FURROW_TRY(plume_->release(r, t));
  pending_.clear();
  FURROW_TRY(plume_->advance_to(t));
  time_s_ = t;
  if (!ground_->error.empty()) return make_error(ErrorCode::kCorrupt, "dust ground: " + ground_->error);
  // Deposits reach the dust layer's tiles once a tree interval (pending mass already raises the
  // surface the wheels see: raise_m counts it).
  if (time_s_ + 1e-9 >= next_apply_s_) {
    FURROW_TRY(deposit_->apply());
    next_apply_s_ = time_s_ + options_.plume.tree_interval_s;
  }
  // The tracks were committed: the deposit merged so far (at the last tree interval) follows
  // them to the disk now (its own transaction, right after theirs), not at the pager's next
  // write-back. Only written, not merged: the merges stay on the tree interval's schedule, so
  // the float sums in the dust tiles do not depend on when the trail writer commits (at once, or
  // beside the drive with however many builder threads).
  if (tracks_committed_) {
    tracks_committed_ = false;
    FURROW_TRY(drive_.pager().flush());
  }
  if (!options_.out_dir.empty() && options_.snapshot_every_s > 0 && time_s_ + 1e-9 >= next_snapshot_s_ + options_.snapshot_every_s) {
    next_snapshot_s_ += options_.snapshot_every_s;
    plume_->update_trees();
    FURROW_TRY(snapshot());
  }
  return Status::Ok();
}

Status DriveDust::snapshot() {
  auto files = plume_->snapshot(options_.out_dir);
  if (!files) return files.error();
  for (auto& f : *files) snapshots_.push_back(std::move(f));
  return Status::Ok();
}

Status DriveDust::finish() {
  if (!error_.empty()) return make_error(ErrorCode::kInvalidArgument, error_);
  // What the wheels gathered since their last parcel.
  for (auto& [wheel, g] : gathered_)
    if (g.since_s > 0) FURROW_TRY(plume_->release(g.release, time_s_));
  gathered_.clear();
  plume_->update_trees();
  if (!options_.out_dir.empty()) FURROW_TRY(snapshot());
  // Deposits on tiles not resident yet: ask for them and merge.
  stream::Pager& pager = drive_.pager();
  for (int round = 0; round < 200 && deposit_->grams_pending() > 1e-12; ++round) {
    FURROW_TRY(deposit_->apply());
    std::vector<stream::LayerRequest> want;
    deposit_->requests(want);
    if (want.empty()) break;
    pager.update({}, {}, {}, want);
    pager.drain();
  }
  FURROW_TRY(deposit_->apply());
  return pager.flush();
}

DriveDustReport DriveDust::report() const {
  DriveDustReport r;
  r.balance = plume_->balance();
  for (std::size_t k = 0; k < kClasses; ++k) r.emitted_g[k] = r.balance.by_class[k].emitted_g;
  r.ap42_pm2_5_g = r.emitted_g[0];
  r.ap42_pm10_g = r.emitted_g[0] + r.emitted_g[1];
  r.ap42_pm30_g = r.ap42_pm10_g + r.emitted_g[2];
  r.ap42_clamped = ap42_clamped_;
  r.deposit_added_g = deposit_->grams_added();
  r.deposit_applied_g = deposit_->grams_applied();
  r.deposit_dropped_g = deposit_->grams_dropped();
  r.deposit_tile_edits = deposit_->tiles_edited();
  std::uint64_t most = 0;
  for (const auto& [soil, n] : steps_by_soil_)
    if (n > most) most = n, r.dusty_soil = soil;
  if (auto it = silt_by_soil_.find(r.dusty_soil); it != silt_by_soil_.end()) r.dusty_soil_silt_percent = it->second;
  r.plume = plume_->stats();
  r.snapshots = snapshots_;
  return r;
}

}  // namespace furrow::dust

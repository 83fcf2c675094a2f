#include "furrow/dust/plume.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <numbers>
#include <unordered_map>

namespace furrow::dust {
namespace {

constexpr double kGravity = 9.80665;
// Grains settling faster than this do not follow the turbulence to the ground: they land where
// they touch it [m/s].
constexpr double kInertialSettlingMps = 0.1;
constexpr double kMinParcelGrams = 1e-9;
// The steepest ground a parcel is assumed not to meet between two questions of the ground (rise
// over run: 2 is 63 degrees).
constexpr double kMaxSlope = 2.0;

using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

Error invalid(const std::string& m) { return make_error(ErrorCode::kInvalidArgument, m); }

std::int64_t block_of(double v, double size) { return static_cast<std::int64_t>(std::floor(v / size)); }

}  // namespace

ClassBalance MassBalance::total() const {
  ClassBalance t;
  for (const auto& c : by_class) {
    t.emitted_g += c.emitted_g;
    t.airborne_g += c.airborne_g;
    t.settled_g += c.settled_g;
    t.escaped_g += c.escaped_g;
  }
  return t;
}

const TreeView* view_at(std::span<const TreeView> views, double x, double y) {
  for (const auto& v : views)
    if (std::abs(x - v.origin.x) <= v.block_m / 2 && std::abs(y - v.origin.y) <= v.block_m / 2) return &v;
  return nullptr;
}

const DustNode* voxel_at(std::span<const TreeView> views, const Vec3d& p, bool* inside) {
  const TreeView* v = view_at(views, p.x, p.y);
  if (inside) *inside = v != nullptr;
  if (!v) return nullptr;
  octomap::OcTreeKey key;
  if (!v->tree->coordToKeyChecked(p.x - v->origin.x, p.y - v->origin.y, p.z - v->origin.z, key)) {
    if (inside) *inside = false;
    return nullptr;
  }
  return v->tree->search(key);
}

LineOfSight line_of_sight(std::span<const TreeView> views, const Vec3d& a, const Vec3d& b) {
  LineOfSight r;
  const double d[3] = {b.x - a.x, b.y - a.y, b.z - a.z};
  r.length_m = std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
  for (const auto& v : views) {
    if (!v.tree || v.tree->size() == 0 || !(r.length_m > 0)) continue;
    // The segment's parameters inside the block (x, y) and the tree's key range (z).
    const double res = v.tree->getResolution();
    const double half = v.block_m / 2, zhalf = 32767.0 * res;
    const double o[3] = {a.x - v.origin.x, a.y - v.origin.y, a.z - v.origin.z};
    const double lo[3] = {-half, -half, -zhalf}, hi[3] = {half, half, zhalf};
    double t0 = 0, t1 = 1;
    for (int k = 0; k < 3; ++k) {
      if (d[k] == 0) {
        if (o[k] < lo[k] || o[k] > hi[k]) t0 = 2;
        continue;
      }
      double ta = (lo[k] - o[k]) / d[k], tb = (hi[k] - o[k]) / d[k];
      if (ta > tb) std::swap(ta, tb);
      t0 = std::max(t0, ta);
      t1 = std::min(t1, tb);
    }
    if (!(t0 < t1)) continue;
    // Amanatides-Woo over the voxels from t0 to t1.
    long long cell[3];
    int step[3];
    double t_next[3], t_delta[3];
    for (int k = 0; k < 3; ++k) {
      const double p = o[k] + t0 * d[k];
      cell[k] = static_cast<long long>(std::floor(p / res));
      if (d[k] > 0) {
        step[k] = 1;
        t_next[k] = ((static_cast<double>(cell[k]) + 1) * res - o[k]) / d[k];
        t_delta[k] = res / d[k];
      } else if (d[k] < 0) {
        step[k] = -1;
        t_next[k] = (static_cast<double>(cell[k]) * res - o[k]) / d[k];
        t_delta[k] = -res / d[k];
      } else {
        step[k] = 0;
        t_next[k] = t_delta[k] = std::numeric_limits<double>::infinity();
      }
    }
    double t = t0;
    while (t < t1) {
      const int k = t_next[0] < t_next[1] ? (t_next[0] < t_next[2] ? 0 : 2) : (t_next[1] < t_next[2] ? 1 : 2);
      const double t_end = std::min(t_next[k], t1);
      bool in_range = true;
      octomap::OcTreeKey key;
      for (int q = 0; q < 3; ++q) {
        const long long kk = cell[q] + 32768;
        if (kk < 0 || kk > 65535) in_range = false;
        else key[static_cast<unsigned>(q)] = static_cast<octomap::key_type>(kk);
      }
      if (in_range)
        if (const DustNode* n = v.tree->search(key); n && !v.tree->nodeHasChildren(n))
          r.optical_depth += static_cast<double>(n->extinction_per_m()) * (t_end - t) * r.length_m;
      t = t_end;
      cell[k] += step[k];
      t_next[k] += t_delta[k];
    }
  }
  r.transmittance = std::exp(-r.optical_depth);
  r.visibility_m = r.optical_depth > 0 ? 3.912 * r.length_m / r.optical_depth : std::numeric_limits<double>::infinity();
  return r;
}

Result<std::unique_ptr<Plume>> Plume::create(PlumeConfig c, Ground ground, Deposit on_deposit) {
  auto positive = [](double v, double hi) { return v > 0 && std::isfinite(v) && v <= hi; };
  if (!positive(c.dt_s, 10)) return invalid("dust step must be in (0, 10] s");
  if (!(c.resolution_m >= 0.05 && c.resolution_m <= 10)) return invalid("dust resolution must be in [0.05, 10] m");
  if (!positive(c.tree_interval_s, 3600)) return invalid("dust tree interval must be positive");
  if (!std::isfinite(c.wind_x_mps) || !std::isfinite(c.wind_y_mps) || std::hypot(c.wind_x_mps, c.wind_y_mps) > 60)
    return invalid("wind must be finite and at most 60 m/s");
  if (!(c.diffusivity_h_m2_s >= 0 && c.diffusivity_h_m2_s < 1e3) || !positive(c.diffusivity_v_m2_s, 1e3))
    return invalid("diffusivities must be finite (vertical positive)");
  if (!(c.dry_deposition_mps >= 0 && c.dry_deposition_mps < 1)) return invalid("dry deposition speed must be in [0, 1) m/s");
  if (!positive(c.lifetime_s, 1e6) || !positive(c.ceiling_m, 1e4)) return invalid("dust lifetime and ceiling must be positive");
  if (!(c.background_mg_m3 >= 0 && c.background_mg_m3 < 1e3) || !positive(c.initial_spread_m, 100))
    return invalid("dust background must be in [0, 1000) mg/m^3 and the initial spread positive");
  // The block and the ceiling must lie within the keys' +-32768 voxels.
  if (!positive(c.region_size_m, 1e5) || c.region_size_m / 2 > 32000 * c.resolution_m || c.ceiling_m + 1e3 > 32000 * c.resolution_m)
    return invalid("dust region too large for OctoMap's 16-bit keys at this resolution");
  if (!(c.occupied_visibility_m > 0)) return invalid("occupied visibility must be positive");
  if (!ground) return invalid("a plume needs the ground");
  return std::unique_ptr<Plume>(new Plume(c, std::move(ground), std::move(on_deposit)));
}

Plume::Plume(PlumeConfig config, Ground ground, Deposit on_deposit)
    : config_(config), ground_(std::move(ground)), on_deposit_(std::move(on_deposit)), random_(config.seed) {}

std::uint32_t Plume::soil_index(const terra::SoilDust& soil) {
  for (std::size_t k = 0; k < soils_.size(); ++k) {
    const auto& s = soils_[k];
    if (s.particle_density_kg_m3 == soil.particle_density_kg_m3 && s.spray_settling_mps == soil.spray_settling_mps &&
        s.spray_deposits == soil.spray_deposits && s.deposit_density_kg_m3 == soil.deposit_density_kg_m3)
      return static_cast<std::uint32_t>(k);
  }
  soils_.push_back(soil);
  return static_cast<std::uint32_t>(soils_.size() - 1);
}

Status Plume::release(const Release& r, double time_s) {
  if (!r.soil) return invalid("dust release without its soil");
  if (!std::isfinite(r.contact.x) || !std::isfinite(r.contact.y) || !std::isfinite(r.contact.z) || !std::isfinite(r.speed_mps))
    return invalid("dust release at a point that is not finite");
  const std::uint32_t soil = soil_index(*r.soil);
  const double px = -r.heading_y, py = r.heading_x;  // left of the heading
  for (std::size_t c = 0; c < kClasses; ++c) {
    const double g = r.grams[c];
    if (!(g > 0)) continue;
    if (!std::isfinite(g)) return invalid("dust release of a mass that is not finite");
    const auto klass = static_cast<SizeClass>(c);
    Parcel p{};
    const double lateral = (random_() - 0.5) * r.width_m, back = random_() * 0.3;
    p.x = r.contact.x + lateral * px - back * r.heading_x;
    p.y = r.contact.y + lateral * py - back * r.heading_y;
    // Spray leaves the tread low; fine dust is mixed through the vehicle's wake.
    p.z = r.contact.z + (klass == SizeClass::kSpray ? 0.05 + 0.1 * random_() : 0.1 + random_() * (r.wake_height_m - 0.1));
    // The tread throws grains up and a little forward (a point at the rear of a rolling wheel
    // moves up in the ground frame); the throw scales with speed.
    const double up = r.speed_mps * (0.15 + 0.15 * random_()), ahead = r.speed_mps * 0.1 * (random_() - 0.25);
    p.vx = ahead * r.heading_x;
    p.vy = ahead * r.heading_y;
    p.vz = up;
    p.grams = g;
    p.settling_mps = settling_speed_mps(klass, *r.soil);
    p.deposition_mps = p.settling_mps + config_.dry_deposition_mps;
    p.age_s = std::max(0.0, time_s_ - time_s);  // released during the step being moved
    p.ground_z = r.contact.z;
    p.ground_x = r.contact.x;
    p.ground_y = r.contact.y;
    p.soil = soil;
    p.klass = static_cast<std::uint8_t>(c);
    parcels_.push_back(p);
    balance_.by_class[c].emitted_g += g;
    balance_.by_class[c].airborne_g += g;
  }
  stats_.parcels = parcels_.size();
  stats_.parcels_peak = std::max(stats_.parcels_peak, stats_.parcels);
  trees_stale_ = true;
  return {};
}

void Plume::escape(Parcel& p, Escape why) {
  balance_.by_class[p.klass].airborne_g -= p.grams;
  balance_.by_class[p.klass].escaped_g += p.grams;
  (why == Escape::kWorld ? balance_.left_world_g
   : why == Escape::kCeiling ? balance_.above_ceiling_g
   : why == Escape::kLifetime ? balance_.outlived_g
                               : balance_.dispersed_g) += p.grams;
  p.grams = 0;
}

void Plume::transport(double dt) {
  const double wx = config_.wind_x_mps, wy = config_.wind_y_mps;
  // Uniform steps in [-w, w] with w = sqrt(3) sigma have the variance 2 K dt of the Gaussian's.
  const double sh = 2 * std::sqrt(3 * 2 * config_.diffusivity_h_m2_s * dt), sv = 2 * std::sqrt(3 * 2 * config_.diffusivity_v_m2_s * dt);
  const double contact_share = std::sqrt(std::numbers::pi * dt / config_.diffusivity_v_m2_s);
  const double s0 = config_.initial_spread_m * config_.initial_spread_m;
  // Peak of a Gaussian puff [mg/m^3 per gram]: 1e3 / ((2 pi)^1.5 sigma_h^2 sigma_v).
  const double puff = 1e3 / std::pow(2 * std::numbers::pi, 1.5);
  for (std::size_t k = 0; k < parcels_.size();) {
    Parcel& p = parcels_[k];
    // Relaxation to the air's motion plus settling, exact over the step.
    const double vt = p.settling_mps, tau = vt / kGravity;
    const double eq[3] = {wx, wy, -vt};
    double* v[3] = {&p.vx, &p.vy, &p.vz};
    double* x[3] = {&p.x, &p.y, &p.z};
    const double e = tau > 0 && dt < 50 * tau ? std::exp(-dt / tau) : 0;
    for (int q = 0; q < 3; ++q) {
      const double rel = *v[q] - eq[q];
      *x[q] += eq[q] * dt + rel * tau * (1 - e);
      *v[q] = eq[q] + rel * e;
    }
    // Turbulence: inertial grains do not follow it.
    const bool inertial = vt > kInertialSettlingMps;
    const double damp = inertial ? 0.0 : 1.0;
    p.x += damp * sh * (random_() - 0.5);
    p.y += damp * sh * (random_() - 0.5);
    p.z += damp * sv * (random_() - 0.5);
    p.age_s += dt;
    const bool outside = config_.extent_x_m > 0 && (p.x < 0 || p.y < 0 || p.x > config_.extent_x_m || p.y > config_.extent_y_m);
    // The ground is asked again only where it could have risen to the parcel: no terrain rises
    // by more than kMaxSlope times the distance moved since it was last asked.
    if (!outside && p.z - p.ground_z <= kMaxSlope * (std::abs(p.x - p.ground_x) + std::abs(p.y - p.ground_y)) + 0.05) {
      p.ground_z = ground_(p.x, p.y);
      p.ground_x = p.x;
      p.ground_y = p.y;
    }
    const double sh2 = s0 + 2 * config_.diffusivity_h_m2_s * p.age_s, sv2 = s0 + 2 * config_.diffusivity_v_m2_s * p.age_s;
    if (outside) {
      escape(p, Escape::kWorld);
    } else if (p.z > p.ground_z + config_.ceiling_m) {
      escape(p, Escape::kCeiling);
    } else if (p.age_s > config_.lifetime_s) {
      escape(p, Escape::kLifetime);
    } else if (puff * p.grams / (sh2 * std::sqrt(sv2)) < config_.background_mg_m3) {
      escape(p, Escape::kDispersed);
    } else if (p.z <= p.ground_z) {
      ++stats_.ground_contacts;
      const double share = inertial ? 1.0 : std::min(1.0, p.deposition_mps * contact_share);
      double g = share * p.grams;
      if (p.grams - g < kMinParcelGrams) g = p.grams;
      ClassBalance& b = balance_.by_class[p.klass];
      b.airborne_g -= g;
      b.settled_g += g;
      p.grams -= g;
      const terra::SoilDust& soil = soils_[p.soil];
      if (on_deposit_ && (p.klass != static_cast<std::uint8_t>(SizeClass::kSpray) || soil.spray_deposits)) on_deposit_(p.x, p.y, g, soil);
      p.z = 2 * p.ground_z - p.z;  // reflected
      p.vz = std::abs(p.vz);
    }
    if (p.grams <= 0) {
      p = parcels_.back();
      parcels_.pop_back();
      continue;
    }
    ++k;
  }
  stats_.parcels = parcels_.size();
}

Status Plume::advance_to(double time_s) {
  if (!std::isfinite(time_s)) return invalid("dust time must be finite");
  while (time_s_ + 1e-9 < time_s) {
    const auto t0 = Clock::now();
    transport(std::min(config_.dt_s, time_s - time_s_));
    time_s_ += std::min(config_.dt_s, time_s - time_s_);
    trees_stale_ = true;
    stats_.transport_seconds += seconds_since(t0);
    if (time_s_ + 1e-9 >= next_tree_s_) {
      update_trees();
      next_tree_s_ = time_s_ + config_.tree_interval_s;
    }
  }
  return {};
}

std::size_t Plume::region_index(std::int64_t bx, std::int64_t by, double x, double y) {
  for (std::size_t k = 0; k < regions_.size(); ++k)
    if (regions_[k].bx == bx && regions_[k].by == by) return k;
  Region r;
  r.bx = bx;
  r.by = by;
  const double res = config_.resolution_m, size = config_.region_size_m;
  // On the voxel lattice, so that neighbouring trees' voxels line up.
  r.origin.x = std::round((static_cast<double>(bx) + 0.5) * size / res) * res;
  r.origin.y = std::round((static_cast<double>(by) + 0.5) * size / res) * res;
  r.origin.z = std::round(ground_(x, y) / res) * res;
  r.tree = std::make_unique<DustOcTree>(res);
  r.tree->set_occupied_visibility_m(config_.occupied_visibility_m);
  regions_.push_back(std::move(r));
  stats_.regions_peak = std::max<std::uint64_t>(stats_.regions_peak, regions_.size());
  return regions_.size() - 1;
}

void Plume::update_trees() {
  if (!trees_stale_) return;
  const auto t0 = Clock::now();
  const double res = config_.resolution_m, volume = res * res * res;
  // Each parcel's share of each of its 8 voxels, tagged with its region, then sorted: equal
  // voxels meet and are summed, and the trees are written in key order (no hash maps).
  // Share: region index << 48 | x << 32 | y << 16 | z, the mass and Q_k m_k [m^2].
  shares_.clear();
  shares_.reserve(parcels_.size() * 8);
  std::vector<std::uint64_t> parcels_in(regions_.size() + 16, 0);
  for (const Parcel& p : parcels_) {
    const std::int64_t bx = block_of(p.x, config_.region_size_m), by = block_of(p.y, config_.region_size_m);
    const std::size_t ri = region_index(bx, by, p.x, p.y);
    const Region& r = regions_[ri];
    // Cloud-in-cell: the parcel's mass over the 8 voxels around it, by trilinear weights (the
    // voxel centres at (k + 0.5) res), so the field is smooth and its mass stays the parcel's.
    const double u[3] = {(p.x - r.origin.x) / res - 0.5, (p.y - r.origin.y) / res - 0.5, (p.z - r.origin.z) / res - 0.5};
    long long i0[3];
    double f[3];
    bool inside = true;
    for (int q = 0; q < 3; ++q) {
      i0[q] = static_cast<long long>(std::floor(u[q]));
      f[q] = u[q] - static_cast<double>(i0[q]);
      inside = inside && i0[q] + 32768 >= 0 && i0[q] + 32769 <= 65535;
    }
    if (!inside) continue;  // cannot happen: the block and the ceiling lie within the key range
    if (ri >= parcels_in.size()) parcels_in.resize(ri + 16, 0);
    ++parcels_in[ri];
    const double q_m = class_spec(static_cast<SizeClass>(p.klass)).extinction_m2_g;
    for (int corner = 0; corner < 8; ++corner) {
      double w = 1;
      std::uint64_t key = static_cast<std::uint64_t>(ri) << 48;
      for (int q = 0; q < 3; ++q) {
        const int up = (corner >> q) & 1;
        w *= up ? f[q] : 1 - f[q];
        key |= static_cast<std::uint64_t>(i0[q] + up + 32768) << (32 - 16 * q);
      }
      if (w > 0) shares_.push_back({key, w * p.grams, w * p.grams * q_m});
    }
  }
  std::sort(shares_.begin(), shares_.end(), [](const Share& a, const Share& b) { return a.region_key < b.region_key; });
  // Rebuild each region's tree: OctoMap's deleteNode leaves an emptied node's child array behind
  // (its destructor then asserts), and a rebuild costs what a diff would, since nearly every
  // parcel moves to another voxel between updates.
  std::vector<std::uint64_t> voxels_in(regions_.size(), 0);
  for (Region& r : regions_) {
    stats_.voxel_updates += r.voxels;  // removed
    r.tree->clear();
  }
  for (std::size_t k = 0; k < shares_.size();) {
    const std::uint64_t key = shares_[k].region_key;
    double grams = 0, ext = 0;
    for (; k < shares_.size() && shares_[k].region_key == key; ++k) grams += shares_[k].grams, ext += shares_[k].extinction_g;
    const std::size_t ri = static_cast<std::size_t>(key >> 48);
    const octomap::OcTreeKey tree_key(static_cast<octomap::key_type>(key >> 32), static_cast<octomap::key_type>(key >> 16),
                                      static_cast<octomap::key_type>(key));
    // g/m^3 -> mg/m^3; extinction Q C [1/m].
    regions_[ri].tree->set_voxel(tree_key, static_cast<float>(grams / volume * 1e3), static_cast<float>(ext / volume));
    ++voxels_in[ri];
    ++stats_.voxel_updates;
  }
  std::uint64_t voxels = 0, bytes = 0;
  std::vector<Region> kept;
  kept.reserve(regions_.size());
  for (std::size_t k = 0; k < regions_.size(); ++k) {
    Region& r = regions_[k];
    if (voxels_in[k] == 0) continue;  // its dust is gone: drop the tree
    r.voxels = voxels_in[k];
    r.parcels = parcels_in[k];
    r.tree->update_inner();
    voxels += r.voxels;
    // OctoMap's memoryUsage() without its walk over the leaves: the nodes, and a child array of
    // eight pointers for every inner node.
    const std::size_t nodes = r.tree->size();
    bytes += sizeof(DustOcTree) + nodes * sizeof(DustNode) + (nodes - r.voxels) * 8 * sizeof(void*);
    kept.push_back(std::move(r));
  }
  regions_ = std::move(kept);
  stats_.regions = regions_.size();
  stats_.voxels = voxels;
  stats_.voxels_peak = std::max(stats_.voxels_peak, voxels);
  stats_.tree_bytes = bytes;
  stats_.tree_bytes_peak = std::max(stats_.tree_bytes_peak, bytes);
  stats_.tree_seconds += seconds_since(t0);
  trees_stale_ = false;
}

std::vector<TreeView> Plume::views() const {
  std::vector<TreeView> v;
  v.reserve(regions_.size());
  for (const auto& r : regions_) v.push_back({r.tree.get(), r.origin, config_.region_size_m});
  return v;
}

double Plume::concentration_mg_m3(const Vec3d& p) const {
  const auto v = views();
  const DustNode* n = voxel_at(v, p);
  return n ? static_cast<double>(n->concentration_mg_m3()) : 0.0;
}

LineOfSight Plume::line_of_sight(const Vec3d& a, const Vec3d& b) const { return dust::line_of_sight(views(), a, b); }

std::vector<LineOfSight> Plume::scan(const Vec3d& o, std::span<const Vec3d> directions, double range_m) const {
  const auto v = views();
  std::vector<LineOfSight> out;
  out.reserve(directions.size());
  for (const Vec3d& d : directions) {
    const double n = std::sqrt(d.x * d.x + d.y * d.y + d.z * d.z);
    if (!(n > 0)) {
      out.push_back({});
      continue;
    }
    out.push_back(dust::line_of_sight(v, o, {o.x + d.x / n * range_m, o.y + d.y / n * range_m, o.z + d.z / n * range_m}));
  }
  return out;
}

Result<std::vector<SnapshotFile>> Plume::snapshot(const std::filesystem::path& dir) const {
  std::vector<SnapshotFile> files;
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) return make_error(ErrorCode::kIo, "cannot create " + dir.string() + ": " + ec.message());
  for (const auto& r : regions_) {
    char name[96];
    std::snprintf(name, sizeof name, "dust-%09.3f-%lld_%lld", time_s_, static_cast<long long>(r.bx), static_cast<long long>(r.by));
    SnapshotFile f;
    f.bt = dir / (std::string(name) + ".bt");
    f.ot = dir / (std::string(name) + ".ot");
    f.time_s = time_s_;
    f.origin = r.origin;
    f.resolution_m = config_.resolution_m;
    const SnapshotFrame frame{r.origin.x, r.origin.y, r.origin.z, time_s_, config_.region_size_m};
    if (auto st = write_ot(f.ot, *r.tree, frame); !st) return st.error();
    if (auto st = write_bt(f.bt, *r.tree, frame); !st) return st.error();
    files.push_back(std::move(f));
  }
  return files;
}

}  // namespace furrow::dust

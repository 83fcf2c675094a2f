#include "furrow/terramechanics/wheel.h"

#include <algorithm>
#include <cmath>
#include <iterator>
#include <numbers>

namespace furrow::terra {
namespace {

constexpr int kArcSteps = 96;  // midpoint rule over the contact arc

struct Integrals {
  double vertical = 0, horizontal_shear = 0, horizontal_normal = 0, shear = 0, max_sigma = 0;
};

// The stresses over [0, theta_1] (no rear rebound: the soil does not spring back behind the axle).
Integrals integrate(const SoilParams& s, const RigidWheelQuery& q, double theta1) {
  const double r = q.radius_m, b = q.width_m, i = q.slip;
  const double k = (s.k_c_n / b + s.k_phi_n) * std::pow(r, s.n);
  const double theta_m = std::clamp(q.c1 + q.c2 * i, 0.0, 1.0) * theta1;
  const double tan_phi = std::tan(s.friction_angle_rad), K = std::max(s.shear_modulus_m, 1e-6);
  const double cos1 = std::cos(theta1), sin1 = std::sin(theta1);
  Integrals out;
  const double h = theta1 / kArcSteps;
  for (int step = 0; step < kArcSteps; ++step) {
    const double t = (step + 0.5) * h;
    // Front region: the arc's own depth; rear region: mirrored onto the front's stresses.
    const double te = t >= theta_m ? t : theta1 - (t / std::max(theta_m, 1e-12)) * (theta1 - theta_m);
    const double sigma = k * std::pow(std::max(std::cos(te) - cos1, 0.0), s.n);
    double tau = 0;
    if (q.shear) {
      const double j = q.displacement == RigidWheelQuery::ShearDisplacement::kJanosi ? i * r * (sin1 - std::sin(t))
                                                                                      : r * ((theta1 - t) - (1 - i) * (sin1 - std::sin(t)));
      const double limit = s.cohesion_pa + sigma * tan_phi;
      tau = std::copysign(limit * (1 - std::exp(-std::abs(j) / K)), j);
    }
    const double c = std::cos(t), sn = std::sin(t);
    out.vertical += (sigma * c + tau * sn) * h;
    out.horizontal_shear += tau * c * h;
    out.horizontal_normal += sigma * sn * h;
    out.shear += tau * h;
    out.max_sigma = std::max(out.max_sigma, sigma);
  }
  const double rb = r * b;
  out.vertical *= rb;
  out.horizontal_shear *= rb;
  out.horizontal_normal *= rb;
  out.shear *= rb * r;
  return out;
}

// The rigid wheel of q's radius: theta_1 solved from the load, the stresses' forces (no base
// friction, no bulldozing: rigid_wheel_forces adds them).
RigidWheelForces solve_rigid(const SoilParams& s, const RigidWheelQuery& q, double depth) {
  const double r = q.radius_m;
  // The deepest entry angle: the axle's depth, or the firm base's.
  const double axle = std::numbers::pi / 2;
  const double base = depth <= r ? std::acos(1 - depth / r) : axle;
  const double theta_max = std::min(axle, base);
  RigidWheelForces f;
  double lo = 0, hi = theta_max;
  Integrals at_hi = integrate(s, q, hi);
  if (at_hi.vertical < q.load_n) {
    f.on_base = depth <= r;
    f.carried = f.on_base;
  } else {
    for (int it = 0; it < 60 && hi - lo > 1e-10; ++it) {
      const double mid = 0.5 * (lo + hi);
      (integrate(s, q, mid).vertical < q.load_n ? lo : hi) = mid;
    }
    at_hi = integrate(s, q, hi);
  }
  f.entry_angle_rad = hi;
  f.sinkage_m = r * (1 - std::cos(hi));
  f.contact_length_m = r * std::sin(hi);
  f.thrust_n = at_hi.horizontal_shear;
  f.compaction_resistance_n = at_hi.horizontal_normal;
  f.torque_nm = at_hi.shear;
  f.soil_load_n = std::min(at_hi.vertical, q.load_n);
  f.base_load_n = f.on_base ? q.load_n - f.soil_load_n : 0;
  f.max_normal_stress_pa = at_hi.max_sigma;
  return f;
}

// The flattened tyre (Wong's elastic mode) at deflection delta with its flat at depth z: the
// undeflected circle's front arc from the flat's front edge (theta_f) to the surface (theta_1)
// with Bekker's pressure at its depth, and the flat, whose soil pushes back p_flat_soil (the
// caller adds what the flat itself carries). Shear over both: on the arc the query's shear
// displacement, on the flat Janosi-Hanamoto's increment i dx from the arc's end.
struct TyreIntegrals {
  double arc_vertical = 0, thrust = 0, compaction = 0, torque = 0;
  double theta1 = 0, half_flat = 0;
  bool past_axle = false;
};

TyreIntegrals integrate_tyre(const SoilParams& s, const RigidWheelQuery& q, double z, double p_flat_soil, double delta) {
  constexpr int kFlatSteps = 48;
  const double r = q.radius_m, b = q.width_m, i = q.slip;
  const double k_b = s.k_c_n / b + s.k_phi_n;
  const double tan_phi = std::tan(s.friction_angle_rad), K = std::max(s.shear_modulus_m, 1e-6);
  const double theta_f = std::acos(std::clamp(1 - delta / r, -1.0, 1.0));
  TyreIntegrals out;
  const double bottom = z + delta;  // the undeflected circle's lowest point below the surface
  out.past_axle = bottom > r;
  out.theta1 = std::acos(std::clamp(1 - bottom / r, 0.0, 1.0));
  out.half_flat = r * std::sin(theta_f);
  const double theta1 = out.theta1, cos1 = std::cos(theta1), sin1 = std::sin(theta1);
  auto shear = [&](double sigma, double j) {
    if (!q.shear) return 0.0;
    return std::copysign((s.cohesion_pa + sigma * tan_phi) * (1 - std::exp(-std::abs(j) / K)), j);
  };
  auto displacement = [&](double t) {
    return q.displacement == RigidWheelQuery::ShearDisplacement::kJanosi ? i * r * (sin1 - std::sin(t))
                                                                           : r * ((theta1 - t) - (1 - i) * (sin1 - std::sin(t)));
  };
  if (theta1 > theta_f) {
    const double h = (theta1 - theta_f) / kArcSteps;
    for (int step = 0; step < kArcSteps; ++step) {
      const double t = theta_f + (step + 0.5) * h;
      const double sigma = k_b * std::pow(std::max(r * (std::cos(t) - cos1), 0.0), s.n);
      const double tau = shear(sigma, displacement(t));
      const double c = std::cos(t), sn = std::sin(t);
      out.arc_vertical += (sigma * c + tau * sn) * h * r * b;
      out.thrust += tau * c * h * r * b;
      out.compaction += sigma * sn * h * r * b;
      out.torque += tau * h * r * r * b;
    }
  }
  if (out.half_flat > 0) {
    const double du = 2 * out.half_flat / kFlatSteps, j0 = displacement(std::min(theta_f, theta1));
    for (int step = 0; step < kFlatSteps; ++step) {
      const double tau = shear(p_flat_soil, j0 + i * (step + 0.5) * du);
      out.thrust += tau * du * b;
      out.torque += tau * du * b * (r - delta);  // the flat is r - delta under the axle
    }
  }
  return out;
}

// Wong's elastic mode: the deflection that carries the load, and the forces there. Replaces `f`
// (the round tyre's answer, whose pressure under the axle exceeded p_g). The flat sits where the
// soil's pressure is p_g, z0 = (p_g / k_b)^(1/n); where it cannot flatten further (its deflection
// limit) the carcass is bottomed out and the flat sinks deeper, pressing as the soil pushes back
// (k_b z^n > p_g), until the load is carried, the firm base takes the rest, or it sinks to the axle.
void flatten_tyre(const SoilParams& s, const RigidWheelQuery& q, double depth, RigidWheelForces& f) {
  const double r = q.radius_m, b = q.width_m, p_g = q.tyre_pressure_pa;
  const double k_b = s.k_c_n / b + s.k_phi_n;
  const double limit = q.tyre_max_deflection_m > 0 ? std::min(q.tyre_max_deflection_m, r) : 0.15 * r;
  auto soil_pressure = [&](double z) { return k_b * std::pow(z, s.n); };
  // The load carried with the flat at depth z pressing p_flat (the soil gives at most its own).
  TyreIntegrals at;
  auto carried_at = [&](double z, double p_flat, double delta) {
    at = integrate_tyre(s, q, z, std::min(p_flat, soil_pressure(z)), delta);
    return at.arc_vertical + p_flat * 2 * at.half_flat * b;
  };
  const double z0 = std::min(std::pow(p_g / k_b, 1 / s.n), depth);
  const bool base_at_z0 = z0 >= depth;
  double z = z0, delta = limit, p_flat = p_g;
  bool on_base = base_at_z0, carried = true;
  if (carried_at(z0, p_g, limit) >= q.load_n) {
    double lo = 0, hi = limit;  // the deflection that carries it, at z0 and p_g
    for (int it = 0; it < 50 && hi - lo > 1e-9; ++it) {
      const double mid = 0.5 * (lo + hi);
      (carried_at(z0, p_g, mid) < q.load_n ? lo : hi) = mid;
    }
    delta = hi;
  } else if (base_at_z0) {
    // Bottomed out on the firm base: the flat presses what the load needs; the base takes it.
    (void)carried_at(z0, p_g, limit);
    p_flat = (q.load_n - at.arc_vertical) / (2 * at.half_flat * b);
  } else {
    // Bottomed out in the soil: the flat sinks below z0, pressing as the soil pushes back.
    const double z_max = std::min(depth, r - limit);
    if (carried_at(z_max, soil_pressure(z_max), limit) < q.load_n) {
      on_base = depth <= r - limit;
      carried = on_base;  // else sunk to the axle
      z = z_max;
      p_flat = on_base ? (q.load_n - at.arc_vertical) / (2 * at.half_flat * b) : soil_pressure(z_max);
    } else {
      double lo = z0, hi = z_max;
      for (int it = 0; it < 60 && hi - lo > 1e-10; ++it) {
        const double mid = 0.5 * (lo + hi);
        (carried_at(mid, soil_pressure(mid), limit) < q.load_n ? lo : hi) = mid;
      }
      z = hi;
      p_flat = soil_pressure(z);
    }
  }
  (void)carried_at(z, p_flat, delta);
  const double p_soil = std::min(p_flat, soil_pressure(z));
  f = RigidWheelForces{};
  f.carried = carried && !at.past_axle;
  f.sinkage_m = z;
  f.entry_angle_rad = at.theta1;
  f.tyre_deflection_m = delta;
  f.flat_length_m = 2 * at.half_flat;
  f.contact_length_m = r * std::sin(at.theta1) + at.half_flat;
  f.thrust_n = at.thrust;
  f.compaction_resistance_n = at.compaction;
  f.torque_nm = at.torque;
  f.soil_load_n = std::min(at.arc_vertical + p_soil * 2 * at.half_flat * b, q.load_n);
  f.on_base = on_base;
  f.base_load_n = on_base ? std::max(q.load_n - f.soil_load_n, 0.0) : 0;
  f.max_normal_stress_pa = p_soil;
}

}  // namespace

Result<RigidWheelForces> rigid_wheel_forces(const SoilParams& s, const RigidWheelQuery& q) {
  if (!(q.load_n > 0) || !(q.radius_m > 0) || !(q.width_m > 0) || !std::isfinite(q.load_n + q.radius_m + q.width_m))
    return make_error(ErrorCode::kInvalidArgument, "wheel load, radius and width must be positive and finite");
  if (!(q.slip >= -1 && q.slip < 1)) return make_error(ErrorCode::kInvalidArgument, "slip must lie in [-1, 1)");
  if (!(q.layer_depth_m >= 0)) return make_error(ErrorCode::kInvalidArgument, "layer depth must not be negative");
  if (!(q.tyre_pressure_pa >= 0) || !std::isfinite(q.tyre_pressure_pa))
    return make_error(ErrorCode::kInvalidArgument, "tyre pressure must be finite and not negative (0: a rigid wheel)");
  const double depth = q.layer_depth_m > 0 ? q.layer_depth_m : s.layer_depth_m;
  const double r = q.radius_m;
  // A tyre is Wong's: round, its normal stress peaking under the axle (theta_m = 0, as his closed
  // form), until that stress would exceed p_g; then flattened, continuous with the round one.
  RigidWheelQuery round = q;
  if (q.tyre_pressure_pa > 0) round.c1 = round.c2 = 0;
  RigidWheelForces f = solve_rigid(s, round, depth);
  // On the firm base the base pushes back harder than any tyre holds: it flattens there too.
  if (q.tyre_pressure_pa > 0 && (f.max_normal_stress_pa > q.tyre_pressure_pa || f.base_load_n > 0)) flatten_tyre(s, q, depth, f);
  f.bulldozing_resistance_n = q.bulldozing ? bulldozing_resistance_n(s, f.sinkage_m, r, q.width_m) : 0;
  f.motion_resistance_n = f.compaction_resistance_n + f.bulldozing_resistance_n;
  f.drawbar_pull_n = f.thrust_n - f.motion_resistance_n;
  if (f.base_load_n > 0 && q.shear) {
    // The firm base's friction under the part of the load it carries, mobilised with slip as
    // the soil's shear is (Janosi-Hanamoto over the contact's length).
    const double friction = s.base_friction * f.base_load_n * (1 - std::exp(-std::max(q.slip, 0.0) * f.contact_length_m / std::max(s.shear_modulus_m, 1e-6)));
    f.thrust_n += friction;
    f.torque_nm += friction * (r - f.tyre_deflection_m);  // at the flattened tyre's height over its contact
    f.drawbar_pull_n = f.thrust_n - f.motion_resistance_n;
  }
  return f;
}

Result<RigidWheelTable> RigidWheelTable::build(const SoilParams& soil, const RigidWheelQuery& wheel, double nominal_load_n) {
  if (!(nominal_load_n > 0) || !std::isfinite(nominal_load_n)) return make_error(ErrorCode::kInvalidArgument, "wheel table: the load must be positive");
  RigidWheelTable t;
  t.load0_ = nominal_load_n / 40;
  t.dlog_ = std::log(240.0) / (kLoads - 1);
  t.entries_.reserve(std::size_t{kLoads} * kSlips);
  for (int l = 0; l < kLoads; ++l)
    for (int k = 0; k < kSlips; ++k) {
      RigidWheelQuery q = wheel;
      q.load_n = t.load0_ * std::exp(t.dlog_ * l);
      q.slip = kMaxSlip * k / (kSlips - 1);
      auto f = rigid_wheel_forces(soil, q);
      if (!f) return std::move(f).error();
      t.entries_.push_back(*f);
    }
  return t;
}

RigidWheelForces RigidWheelTable::at(double load_n, double slip) const {
  if (entries_.empty()) {  // never built: no soil to stand on
    RigidWheelForces none;
    none.carried = false;
    return none;
  }
  const double fl = std::clamp(std::log(std::max(load_n, 1e-9) / load0_) / dlog_, 0.0, kLoads - 1.0);
  const double fs = std::clamp(slip / kMaxSlip, 0.0, 1.0) * (kSlips - 1);
  const int l = std::min(static_cast<int>(fl), kLoads - 2), k = std::min(static_cast<int>(fs), kSlips - 2);
  const double u = fl - l, v = fs - k;
  auto e = [&](int a, int b) -> const RigidWheelForces& { return entries_[static_cast<std::size_t>(a * kSlips + b)]; };
  auto mix = [&](auto member) {
    return (1 - u) * ((1 - v) * e(l, k).*member + v * e(l, k + 1).*member) + u * ((1 - v) * e(l + 1, k).*member + v * e(l + 1, k + 1).*member);
  };
  RigidWheelForces f;
  // Forces scale with the load between entries: interpolate per newton, then scale.
  const double load_lo = load0_ * std::exp(dlog_ * l), load_hi = load0_ * std::exp(dlog_ * (l + 1));
  const double table_load = (1 - u) * load_lo + u * load_hi;
  const double scale = load_n > 0 ? load_n / table_load : 0;
  f.sinkage_m = mix(&RigidWheelForces::sinkage_m);
  f.entry_angle_rad = mix(&RigidWheelForces::entry_angle_rad);
  f.contact_length_m = mix(&RigidWheelForces::contact_length_m);
  f.thrust_n = mix(&RigidWheelForces::thrust_n) * scale;
  f.compaction_resistance_n = mix(&RigidWheelForces::compaction_resistance_n) * scale;
  f.bulldozing_resistance_n = mix(&RigidWheelForces::bulldozing_resistance_n) * scale;
  f.motion_resistance_n = f.compaction_resistance_n + f.bulldozing_resistance_n;
  f.drawbar_pull_n = f.thrust_n - f.motion_resistance_n;
  f.torque_nm = mix(&RigidWheelForces::torque_nm) * scale;
  f.soil_load_n = mix(&RigidWheelForces::soil_load_n) * scale;
  f.base_load_n = mix(&RigidWheelForces::base_load_n) * scale;
  f.max_normal_stress_pa = mix(&RigidWheelForces::max_normal_stress_pa);
  f.tyre_deflection_m = mix(&RigidWheelForces::tyre_deflection_m);
  f.flat_length_m = mix(&RigidWheelForces::flat_length_m);
  const RigidWheelForces& nearest = e(l + (u >= 0.5), k + (v >= 0.5));
  f.on_base = nearest.on_base;
  f.carried = nearest.carried;
  return f;
}

BearingCapacityFactors terzaghi_factors(double friction_angle_rad) {
  // Terzaghi's N_gamma (Terzaghi 1943; as tabulated in Bowles, Foundation Analysis and Design, and
  // Das, Principles of Foundation Engineering) at 0, 5, ..., 50 degrees, with 34 and 48 between.
  struct Entry {
    double deg, n_gamma;
  };
  static constexpr Entry kGamma[] = {{0, 0.0},    {5, 0.5},     {10, 1.2},    {15, 2.5},    {20, 5.0},   {25, 9.7},   {30, 19.7},
                                     {34, 36.0},  {35, 42.4},   {40, 100.4},  {45, 297.5},  {48, 780.1}, {50, 1153.2}};
  constexpr double kDeg = std::numbers::pi / 180;
  const double deg = std::clamp(std::isfinite(friction_angle_rad) ? friction_angle_rad / kDeg : 0.0, 0.0, 50.0);
  const double phi = deg * kDeg;
  BearingCapacityFactors f;
  const double a = std::exp((0.75 * std::numbers::pi - phi / 2) * std::tan(phi));
  const double c = std::cos(std::numbers::pi / 4 + phi / 2);
  f.n_q = a * a / (2 * c * c);
  f.n_c = phi > 1e-6 ? (f.n_q - 1) / std::tan(phi) : 1.5 * std::numbers::pi + 1;  // the limit at phi = 0
  std::size_t k = 1;
  while (k + 1 < std::size(kGamma) && kGamma[k].deg < deg) ++k;
  const Entry& lo = kGamma[k - 1];
  const Entry& hi = kGamma[k];
  const double u = (deg - lo.deg) / (hi.deg - lo.deg);
  // Geometric between the table's entries (N_gamma grows about exponentially), linear from 0.
  f.n_gamma = lo.n_gamma > 0 ? lo.n_gamma * std::pow(hi.n_gamma / lo.n_gamma, u) : u * hi.n_gamma;
  return f;
}

double bulldozing_resistance_n(const SoilParams& s, double sinkage_m, double radius_m, double width_m) {
  const double D = 2 * radius_m;
  if (!(sinkage_m > 0) || !(D > 0) || !(width_m > 0)) return 0;
  constexpr double kG = 9.80665;
  // The wheel's front face as a blade: past the axle the formula's geometry no longer holds.
  const double z = std::min(sinkage_m, radius_m);
  // phi clamped once, for the factors and the angles alike (tan phi divides K_gamma).
  const double phi = std::clamp(std::isfinite(s.friction_angle_rad) ? s.friction_angle_rad : 0.0, 1e-4, 50 * std::numbers::pi / 180);
  const BearingCapacityFactors nf = terzaghi_factors(phi);
  const double tan_phi = std::tan(phi), cos2 = std::cos(phi) * std::cos(phi);
  const double k_c = (nf.n_c - tan_phi) * cos2;
  const double k_gamma = (2 * nf.n_gamma / tan_phi + 1) * cos2;
  const double gamma = s.density_kg_m3 * kG;
  const double c = s.cohesion_pa;
  // alpha = acos(1 - 2 z / D), its sine without the cancellation of 1 - cos at small z.
  const double u = z / D;
  const double sin_a = 2 * std::sqrt(u * (1 - u)), cos_a = 1 - 2 * u;
  const double sin_a_phi = sin_a * std::cos(phi) + cos_a * std::sin(phi);
  const double t = std::tan(std::numbers::pi / 4 - phi / 2);
  const double l_r = z * t * t;
  const double front = width_m * sin_a_phi / (2 * sin_a * std::cos(phi)) * (2 * z * c * k_c + gamma * z * z * k_gamma);
  const double sides = l_r * l_r * l_r * gamma / 3 * (std::numbers::pi / 2 - phi) + c * l_r * l_r * (1 + std::tan(std::numbers::pi / 4 + phi / 2));
  return std::max(front + sides, 0.0);
}

double bekker_closed_form_sinkage_m(const SoilParams& s, double load_n, double radius_m, double width_m) {
  const double D = 2 * radius_m;
  return std::pow(3 * load_n / ((3 - s.n) * (s.k_c_n + width_m * s.k_phi_n) * std::sqrt(D)), 2 / (2 * s.n + 1));
}

double max_thrust_n(const SoilParams& s, double area_m2, double load_n) {
  return area_m2 * s.cohesion_pa + load_n * std::tan(s.friction_angle_rad);
}

}  // namespace furrow::terra

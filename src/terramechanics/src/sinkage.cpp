#include "furrow/terramechanics/sinkage.h"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <limits>
#include <numbers>
#include <string>

namespace furrow::terra {

double bekker_pressure_pa(const SoilParams& s, double z, double b) {
  assert(b > 0);
  return (s.k_c_n / b + s.k_phi_n) * std::pow(std::max(z, 0.0), s.n);  // Bekker: p = (k_c/b + k_phi) z^n
}

double bekker_sinkage_m(const SoilParams& s, double p, double b) {
  assert(b > 0);
  if (p <= 0) return 0;
  return std::pow(p / (s.k_c_n / b + s.k_phi_n), 1.0 / s.n);
}

double krotkov_depth_m(const SoilParams& s, double f) {
  if (f <= 0 || s.krotkov_k <= 0) return 0;
  return std::pow(f / s.krotkov_k, 1.0 / s.krotkov_n);  // Krotkov: x = (f / k)^(1/n)
}

Result<Contact> rigid_wheel_contact(const SoilParams& s, const WheelLoad& w) {
  if (!(w.load_n > 0) || !(w.width_m > 0) || !(w.radius_m > 0) || !std::isfinite(w.load_n + w.width_m + w.radius_m))
    return make_error(ErrorCode::kInvalidArgument, "wheel load, width and radius must be positive and finite");
  const double b = w.width_m, r = w.radius_m, W = w.load_n;
  // The soil's resistance K z^n (Bekker) equals the demanded pressure W / (pi a b / 2) over the
  // contact ellipse of half-length a = sqrt(2 r z): K z^n = C z^(-1/2) with C = 2 W / (pi b
  // sqrt(2 r)), so z = (C / K)^(1 / (n + 1/2)), exactly (it was bisected, 40 powers a wheel step).
  const double K = s.k_c_n / b + s.k_phi_n;
  const double C = 2 * W / (std::numbers::pi * b * std::sqrt(2 * r));
  const double z = K > 0 && s.n >= 0 ? std::pow(C / K, 1 / (s.n + 0.5)) : std::numeric_limits<double>::infinity();
  if (!(z <= r)) return make_error(ErrorCode::kInvalidArgument, "the wheel sinks deeper than its radius in " + s.name + ": the soil cannot carry it");
  Contact c;
  c.sinkage_m = std::max(z, 1e-12);  // a load too small to sink it still has a contact
  c.half_length_m = std::sqrt(2 * r * c.sinkage_m);
  c.area_m2 = std::numbers::pi * c.half_length_m * b / 2;
  c.pressure_pa = W / c.area_m2;
  return c;
}

PassResult apply_pass(const SoilParams& s, double p, double b, GroundState& g) {
  return apply_pass(s, PassLoad{p, bekker_sinkage_m(s, p, b)}, g);
}

PassResult apply_pass(const SoilParams& s, const PassLoad& load, GroundState& g) {
  PassResult out;
  const double p = load.pressure_pa;
  if (p > g.max_pressure_pa) {
    // Beyond the largest pressure seen: plastic, along the virgin curve.
    g.max_pressure_pa = p;
    g.virgin_sinkage_m = load.virgin_sinkage_m;
  }
  ++g.passes;
  // Multi-pass law: z_k = z_1 k^alpha. Below the previous maximum the reload is elastic and
  // adds only the creep of this law.
  const double target = g.virgin_sinkage_m * std::pow(static_cast<double>(g.passes), s.multipass_alpha);
  out.added_m = std::max(0.0, target - g.sinkage_m);
  g.sinkage_m += out.added_m;
  out.elastic_m = std::min(p, g.max_pressure_pa) / s.k_elastic_pa_per_m;
  out.depth_m = g.sinkage_m;
  return out;
}

std::vector<double> froehlich_profile(const SoilParams& s, const Contact& c, double b, std::span<const double> offsets) {
  // Froehlich (1934): sigma_z = nu P / (2 pi R^2) cos^nu(theta), cos(theta) = z0 / R, summed over
  // the contact ellipse (half-length a along travel, half-width b/2 across) under a uniform
  // pressure, at reference depth z0 = b: the depth of the compacted layer that shapes the rut,
  // where a larger concentration factor focuses the stress toward the wheel's axis.
  constexpr int kSteps = 32;
  const double a = std::max(c.half_length_m, 1e-4), hb = b / 2, z0 = b;
  auto stress = [&](double y) {
    double sum = 0;
    for (int i = 0; i < kSteps; ++i)
      for (int j = 0; j < kSteps; ++j) {
        const double u = -1 + (2.0 * i + 1) / kSteps, v = -1 + (2.0 * j + 1) / kSteps;
        if (u * u + v * v > 1) continue;
        const double xe = u * a, ye = v * hb;
        const double r2 = xe * xe + (y - ye) * (y - ye) + z0 * z0;
        const double cos_t = z0 / std::sqrt(r2);
        sum += s.nu / (2 * std::numbers::pi * r2) * std::pow(cos_t, s.nu);
      }
    return sum;
  };
  const double centre = stress(0);
  std::vector<double> out;
  out.reserve(offsets.size());
  for (double y : offsets) out.push_back(std::abs(y) > hb ? 0.0 : stress(y) / centre);
  return out;
}

RimResult rims(const SoilParams& s, const Contact& c, double rut_area_m2, double b, double speed_mps, const RimParams& p) {
  RimResult r;
  r.rut_area_m2 = rut_area_m2;
  // The soil's compaction holds at the reference contact area; a smaller patch pushes more soil
  // aside (seed: rim larger for a smaller contact area).
  const double area_factor = std::pow(p.reference_area_m2 / std::max(c.area_m2, 1e-6), p.area_exponent);
  r.displaced_fraction = std::clamp((1 - s.compaction) * area_factor, 0.0, 1.0);
  const double displaced = r.displaced_fraction * rut_area_m2;
  // Longer loading (slower) leaves more in the rims; a fast wheel throws part of it, and the
  // debris falls back into the rut (seed eq. 3-15).
  const double thrown = speed_mps / (speed_mps + p.debris_speed_mps);
  r.rim_area_m2 = displaced * (1 - thrown);
  r.refill_area_m2 = displaced * thrown;
  r.rim_width_m = b / 2;
  // Each rim: h(s) = H sin^2(pi s / w), area H w / 2, two of them.
  r.rim_height_m = r.rim_area_m2 / r.rim_width_m;
  return r;
}

double rim_height_at(const RimResult& rim, double s) {
  if (s <= 0 || s >= rim.rim_width_m) return 0;
  const double t = std::sin(std::numbers::pi * s / rim.rim_width_m);
  return rim.rim_height_m * t * t;
}

}  // namespace furrow::terra

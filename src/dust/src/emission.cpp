#include "furrow/dust/emission.h"

#include <algorithm>
#include <cmath>

namespace furrow::dust {

const ClassSpec& class_spec(SizeClass c) noexcept {
  static const std::array<ClassSpec, kClasses> specs = {{
      {"pm2_5", 1.5e-6, 1.0},
      {"pm2_5_10", 5.5e-6, 0.6},
      {"pm10_30", 17e-6, 0.2},
      {"spray", 3e-4, 0.01},
  }};
  return specs[static_cast<std::size_t>(c)];
}

Ap42 ap42_unpaved(double silt_percent, double vehicle_mass_kg) noexcept {
  Ap42 r;
  const double w_tons = vehicle_mass_kg / kKgPerShortTon;
  const double s = std::clamp(silt_percent, 1.8, 25.2);
  const double w = std::clamp(w_tons, 2.0, 290.0);
  r.clamped = s != silt_percent || w != w_tons;
  auto e = [&](double k, double a, double b) { return k * std::pow(s / 12.0, a) * std::pow(w / 3.0, b) * kGramsPerLbPerVmt; };
  r.pm2_5_g_per_vkm = e(0.15, 0.9, 0.45);
  r.pm10_g_per_vkm = e(1.5, 0.9, 0.45);
  r.pm30_g_per_vkm = e(4.9, 0.7, 0.45);
  return r;
}

BinRates bin_rates(const terra::SoilDust& soil, double vehicle_mass_kg) noexcept {
  BinRates r;
  if (soil.wet) return r;
  if (soil.silt_percent > 0) {
    const Ap42 e = ap42_unpaved(soil.silt_percent, vehicle_mass_kg);
    r.clamped = e.clamped;
    const double f = std::clamp(soil.released_fraction, 0.0, 1.0);
    r.g_per_vkm[0] = f * e.pm2_5_g_per_vkm;
    r.g_per_vkm[1] = f * std::max(0.0, e.pm10_g_per_vkm - e.pm2_5_g_per_vkm);
    r.g_per_vkm[2] = f * std::max(0.0, e.pm30_g_per_vkm - e.pm10_g_per_vkm);
  }
  if (soil.spray_g_per_vkm > 0)
    r.g_per_vkm[3] = soil.spray_g_per_vkm * std::pow(std::max(vehicle_mass_kg, 1.0) / (3.0 * kKgPerShortTon), 0.45);
  return r;
}

double terminal_speed_mps(double d, double rho_p) noexcept {
  constexpr double g = 9.80665, mu = kAirViscosityPaS, rho = kAirDensityKgM3;
  if (!(d > 0) || !(rho_p > rho)) return 0;
  const double stokes = (rho_p - rho) * g * d * d / (18 * mu);
  if (rho * stokes * d / mu < 0.5) return stokes;
  // Weight = drag: (pi/6) d^3 (rho_p - rho) g = C_D(Re) (pi/8) rho v^2 d^2; f(v) grows with v.
  auto excess = [&](double v) {
    const double re = rho * v * d / mu;
    const double cd = 24.0 / re * (1 + 0.15 * std::pow(re, 0.687));
    return cd * rho * v * v * 3.0 / 4.0 - d * (rho_p - rho) * g;
  };
  double lo = 0, hi = stokes;  // drag beyond Stokes is larger: the speed is below Stokes'
  for (int k = 0; k < 200 && hi - lo > 1e-12 * hi; ++k) {
    const double mid = 0.5 * (lo + hi);
    (excess(mid) > 0 ? hi : lo) = mid;
  }
  return 0.5 * (lo + hi);
}

double settling_speed_mps(SizeClass c, const terra::SoilDust& soil) noexcept {
  if (c == SizeClass::kSpray) return soil.spray_settling_mps;
  return terminal_speed_mps(class_spec(c).diameter_m, soil.particle_density_kg_m3);
}

}  // namespace furrow::dust

#include "furrow/terramechanics/soil.h"

#include <array>
#include <numbers>

namespace furrow::terra {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

// name, n, k_c [kN/m^(n+1)], k_phi [kN/m^(n+2)], c [kPa], phi [deg], K [m], nu, compaction, alpha,
// bulk density [kg/m^3]
SoilParams row(const char* name, double n, double kc, double kphi, double c_kpa, double phi_deg, double shear_k_m, double nu,
               double compaction, double alpha, double density) {
  SoilParams s;
  s.name = name;
  s.n = n;
  s.k_c_n = kc * 1000.0;
  s.k_phi_n = kphi * 1000.0;
  s.cohesion_pa = c_kpa * 1000.0;
  s.friction_angle_rad = phi_deg * kDeg;
  s.shear_modulus_m = shear_k_m;
  s.nu = nu;
  s.compaction = compaction;
  s.multipass_alpha = alpha;
  s.density_kg_m3 = density;
  return s;
}

// Dry sand: silt 4 % (MODEL.md 1.5.1); dust rises above walking pace.
SoilDust dry_sand_dust() { return SoilDust{.silt_percent = 4, .threshold_mps = 2.0}; }

const std::array<SoilParams, 10>& wong() {
  // Wong, Theory of Ground Vehicles: pressure-sinkage and shear parameters (MODEL.md 1.6); the
  // densities are typical bulk densities of such soils (dry sand 1.6 t/m^3, wet clays 1.65-2.0,
  // settled snow 0.3-0.35), which the table does not give.
  static const std::array<SoilParams, 10> t = {
      row("dry sand", 1.1, 0.99, 1528.43, 1.04, 28, 0.025, 6, 0.15, 0.10, 1600),
      row("sandy loam, 15 % moisture", 0.7, 5.27, 1515.04, 1.72, 29, 0.010, 1, 0.60, 0.15, 1700),
      row("sandy loam, 22 % moisture", 0.2, 2.56, 43.12, 1.38, 38, 0.010, 1, 0.60, 0.15, 1850),
      row("clayey soil, 38 % moisture", 0.5, 13.19, 692.15, 4.14, 13, 0.006, 3, 0.45, 0.25, 1800),
      row("clayey soil, 55 % moisture", 0.7, 16.03, 1262.53, 2.07, 10, 0.006, 3, 0.40, 0.25, 1650),
      row("heavy clay, 25 % moisture", 0.13, 12.70, 1555.95, 68.95, 34, 0.006, 3, 0.40, 0.20, 2000),
      row("heavy clay, 40 % moisture", 0.11, 1.84, 103.27, 20.69, 6, 0.006, 3, 0.40, 0.25, 1800),
      row("LETE sand", 0.79, 102, 5301, 1.3, 31.1, 0.010, 6, 0.15, 0.10, 1600),
      row("snow (US)", 1.6, 4.37, 196.72, 1.03, 19.7, 0.020, 3, 0.95, 0.20, 300),
      row("snow (Sweden)", 1.44, 10.55, 66.08, 6.0, 20.7, 0.020, 3, 0.95, 0.20, 350),
  };
  return t;
}
const std::array<SoilParams, 10>& wong_with_dust() {
  // Of Wong's rows only dry sand has dust parameters of MODEL.md's; the others have none.
  static const std::array<SoilParams, 10> t = [] {
    auto rows = wong();
    rows[0].dust = dry_sand_dust();
    return rows;
  }();
  return t;
}

const std::array<SoilParams, 4>& seed() {
  static const std::array<SoilParams, 4> t = [] {
    auto named = [](const char* wong_name, const char* name) {
      SoilParams s = *wong_soil(wong_name);
      s.name = name;
      return s;
    };
    SoilParams grass = named("sandy loam, 15 % moisture", "grass");
    grass.krotkov_k = 2.0e6;  // [N/m]: stiff turf
    grass.layer_depth_m = 0.3;  // topsoil over a firm subsoil
    // Sandy loam (silt 10 %) under a grass cover that holds 90 % of it back (MODEL.md 1.5.1).
    grass.dust = SoilDust{.silt_percent = 10, .threshold_mps = 3.0, .released_fraction = 0.1};
    SoilParams mud = named("clayey soil, 55 % moisture", "mud");
    mud.krotkov_k = 1.5e6;
    mud.layer_depth_m = 0.5;  // over firm clay
    mud.dust = SoilDust{.silt_percent = 0, .threshold_mps = 0, .wet = true};
    SoilParams sand = named("dry sand", "sand");
    sand.dust = dry_sand_dust();
    sand.krotkov_k = 5.0e5;
    SoilParams snow = named("snow (US)", "snow");
    // No AP-42 dust: a spray of snow grains (settling at about 0.5 m/s, gone when it lands).
    snow.dust = SoilDust{.silt_percent = 0, .threshold_mps = 5.0, .spray_g_per_vkm = 2000, .spray_settling_mps = 0.5,
                         .particle_density_kg_m3 = 917, .deposit_density_kg_m3 = 300};
    snow.krotkov_k = 8.0e4;
    snow.layer_depth_m = 0.3;  // a snow cover over frozen ground
    snow.base_friction = 0.3;
    return std::array<SoilParams, 4>{grass, mud, sand, snow};
  }();
  return t;
}

}  // namespace

std::span<const SoilParams> wong_soils() { return wong_with_dust(); }

std::optional<SoilParams> wong_soil(std::string_view name) {
  for (const auto& s : wong_with_dust())
    if (s.name == name) return s;
  return std::nullopt;
}

std::span<const SoilParams> seed_soils() { return seed(); }

std::optional<SoilParams> seed_soil(std::string_view name) {
  for (const auto& s : seed())
    if (s.name == name) return s;
  return std::nullopt;
}

}  // namespace furrow::terra

#pragma once
// Soils as named Bekker-Wong parameter sets (J. Y. Wong, Theory of Ground Vehicles, table of
// pressure-sinkage parameters; MODEL.md section 1.6), with the seed's four soils (grass, mud,
// sand, snow) as defaults a user can change. SI units throughout: the table's k values are in
// kN/m^(n+1) and kN/m^(n+2) and are stored here times 1000.

#include <limits>
#include <optional>
#include <span>
#include <string>
#include <string_view>

namespace furrow::terra {

// The dust a soil gives off (MODEL.md 1.5.1: AP-42 13.2.2 for silt, the seed for spray).
struct SoilDust {
  double silt_percent = 0;          // AP-42's s: surface material passing a 75 um sieve [%]
  double threshold_mps = 0;         // below this wheel speed no dust rises [m/s]
  double released_fraction = 1;     // of the AP-42 rate that leaves the surface (a grass cover holds most back) [-]
  bool wet = false;                 // wet soil emits nothing (mud)
  // Coarse spray thrown by the tread (snow grains) at 3 short tons, scaling with (W/3)^0.45 as
  // AP-42 does [g per vehicle km]; it falls back within seconds and leaves no deposit.
  double spray_g_per_vkm = 0;
  double spray_settling_mps = 0.5;  // terminal speed of the spray [m/s]
  bool spray_deposits = false;      // spray that lands adds to the deposit (snow grains: no, they are the surface)
  double particle_density_kg_m3 = 2650;  // the dust's grains (quartz)
  double deposit_density_kg_m3 = 1400;   // bulk density of settled dust [kg/m^3]
};

struct SoilParams {
  std::string name;
  double n = 1.0;                    // sinkage exponent [-]
  double k_c_n = 0;                  // cohesive modulus k_c [N/m^(n+1)]
  double k_phi_n = 0;                // frictional modulus k_phi [N/m^(n+2)]
  double cohesion_pa = 0;            // c [Pa]
  double friction_angle_rad = 0;     // phi [rad]
  double shear_modulus_m = 0.025;    // Janosi-Hanamoto K [m]
  double k_elastic_pa_per_m = 5e7;   // unloading/reloading stiffness [Pa/m] (at least k_phi)
  double nu = 3;                     // Froehlich concentration factor [-]
  double compaction = 0.5;           // fraction of rut volume compacted rather than displaced [0, 1]
  double multipass_alpha = 0.2;      // z_k = z_1 k^alpha over k identical passes [-]
  // What the surface gives off under wheels (MODEL.md 1.5.1); empty: no dust parameters known
  // (a drive with dust refuses such a soil rather than guessing).
  std::optional<SoilDust> dust;
  double krotkov_k = 0;              // seed depth model: x = (f / k)^(1/krotkov_n), k [N/m^krotkov_n]
  double krotkov_n = 1;              // [-] (1 is Hooke's law)
  // A layer over a firm base (snow over frozen ground, mud over clay): the most a wheel can sink
  // [m] (the layer compacted to its limiting density). Infinity: no base within reach.
  double layer_depth_m = std::numeric_limits<double>::infinity();
  double base_friction = 0.4;        // the firm base's friction coefficient under a wheel on it [-]
  // Bulk density of the soil in place [kg/m^3]: its unit weight gamma = density g drives the
  // bulldozing resistance (wheel.h). Wong's table gives none: typical values for each row.
  double density_kg_m3 = 1600;
};

// Every row of Wong's table (MODEL.md 1.6), by name ("dry sand", "snow (US)", ...).
std::span<const SoilParams> wong_soils();
std::optional<SoilParams> wong_soil(std::string_view name);

// The seed's soils: "grass" (sandy loam, 15 % moisture, nu 1), "mud" (clayey soil, 55 %,
// nu 3), "sand" (dry sand, nu 6), "snow" (snow (US), nu 3, compacts almost fully).
std::span<const SoilParams> seed_soils();
std::optional<SoilParams> seed_soil(std::string_view name);

}  // namespace furrow::terra

#pragma once
// Dust emission and settling (MODEL.md 1.5.1, 1.5.2): the US EPA AP-42 (13.2.2) unpaved-road
// factors by size class, spread over a vehicle's wheels by load, and the terminal speed of a
// grain in air (Stokes, Schiller-Naumann beyond).
//
// Size classes are bins of the cumulative AP-42 classes: the PM2.5 bin, the PM2.5-10 bin, the
// PM10-30 bin (PM30 taken as total suspended), and the coarse spray a tread throws (snow grains;
// a dry soil's coarse debris is the rut refill of MODEL.md 1.4, not dust). Each bin has a
// representative diameter for settling and a mass extinction efficiency for visibility.

#include <array>
#include <cstddef>
#include <string>

#include "furrow/terramechanics/soil.h"

namespace furrow::dust {

enum class SizeClass : std::uint8_t { kPm2_5 = 0, kPm10 = 1, kPm30 = 2, kSpray = 3 };
inline constexpr std::size_t kClasses = 4;

struct ClassSpec {
  const char* name;           // "pm2_5" (the bin), "pm10_bin" ...
  double diameter_m;          // representative (mass median) diameter of the bin [m]
  double extinction_m2_g;     // mass extinction efficiency Q_m [m^2/g] (MODEL.md 1.5.3)
};
// The bins: PM2.5 (1.5 um, 1.0 m^2/g), PM2.5-10 (5.5 um, 0.6), PM10-30 (17 um, 0.2: geometric
// optics scales Q_m as 1/D), spray (its speed comes from the soil; 0.01 m^2/g).
const ClassSpec& class_spec(SizeClass c) noexcept;

inline constexpr double kGramsPerLbPerVmt = 281.9;  // 1 lb per vehicle mile = 281.9 g per vehicle km
inline constexpr double kKgPerShortTon = 907.18474;

// AP-42 13.2.2 eq. 1a for a cumulative class (PM2.5, PM10 or PM30): E = k (s/12)^a (W/3)^b
// [g per vehicle km]. s and W are clamped to the equation's range (1.8..25.2 %, 2..290 short
// tons); `clamped` says whether either was.
struct Ap42 {
  double pm2_5_g_per_vkm = 0, pm10_g_per_vkm = 0, pm30_g_per_vkm = 0;
  bool clamped = false;
};
Ap42 ap42_unpaved(double silt_percent, double vehicle_mass_kg) noexcept;

// Grams per vehicle km in each bin for a vehicle on a soil: the AP-42 bins times the soil's
// released fraction, and its spray; zero for a wet soil.
struct BinRates {
  std::array<double, kClasses> g_per_vkm{};
  bool clamped = false;
};
BinRates bin_rates(const terra::SoilDust& soil, double vehicle_mass_kg) noexcept;

// Terminal settling speed of a sphere [m/s] in air at 20 C (mu 1.81e-5 Pa s, rho 1.204 kg/m^3):
// Stokes while its particle Reynolds number is below 0.5, else the speed at which
// Schiller-Naumann drag (C_D = 24/Re (1 + 0.15 Re^0.687)) balances its weight.
double terminal_speed_mps(double diameter_m, double particle_density_kg_m3) noexcept;
inline constexpr double kAirViscosityPaS = 1.81e-5;
inline constexpr double kAirDensityKgM3 = 1.204;

// The settling speed of a bin on a soil: the bin's diameter in the soil's grain density, or
// the soil's spray speed.
double settling_speed_mps(SizeClass c, const terra::SoilDust& soil) noexcept;

}  // namespace furrow::dust

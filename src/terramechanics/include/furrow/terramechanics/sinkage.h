#pragma once
// Vertical compression under a wheel: Bekker's pressure-sinkage law, the contact patch of a
// rigid wheel solved together with its sinkage, the two-layer plastic/elastic ground with a
// multi-pass law, the Froehlich stress distribution that shapes the rut across the track, rims
// from the displaced volume, and the seed's Krotkov depth model. MODEL.md section 1.

#include <cstdint>
#include <span>
#include <vector>

#include "furrow/terramechanics/soil.h"
#include "furrow/terrain_db/result.h"

namespace furrow::terra {

// Bekker 1956/1969: p = (k_c / b + k_phi) z^n, b the smaller dimension of the contact [m].
double bekker_pressure_pa(const SoilParams& soil, double sinkage_m, double width_m);
double bekker_sinkage_m(const SoilParams& soil, double pressure_pa, double width_m);

// Krotkov's force-displacement power law x = (f / k)^(1/n): the seed's depth model.
double krotkov_depth_m(const SoilParams& soil, double force_n);

struct WheelLoad {
  double load_n = 0;          // vertical load W [N]
  double width_m = 0.3;       // tire width b [m]
  double radius_m = 0.5;      // r [m]
  double speed_mps = 0;       // S [m/s]
};

struct Contact {
  double sinkage_m = 0;       // z
  double half_length_m = 0;   // a, along travel: sqrt(2 r z) for a rigid wheel
  double pressure_pa = 0;     // mean ground pressure W / (pi a b / 2)
  double area_m2 = 0;         // the ellipse, pi a b / 2
};

// Rigid wheel on virgin soil: z and a solved together (the pressure falls as the patch grows
// with sinkage; the residual is monotonic in z, so bisection always converges).
Result<Contact> rigid_wheel_contact(const SoilParams& soil, const WheelLoad& wheel);

// The ground under a wheel track: plastic down to the deepest pressure seen, elastic above
// it, and a multi-pass law for identical passes, z_k = z_1 k^alpha (alpha per soil), so each
// pass adds less than the one before and none adds a negative amount.
struct GroundState {
  double max_pressure_pa = 0;   // the largest pressure this ground has carried
  double virgin_sinkage_m = 0;  // Bekker sinkage at that pressure
  double sinkage_m = 0;         // total plastic sinkage so far
  std::uint32_t passes = 0;
};
struct PassResult {
  double added_m = 0;           // plastic sinkage added by this pass (>= 0)
  double elastic_m = 0;         // elastic compression under the load, recovered after it
  double depth_m = 0;           // permanent rut depth after the pass
};
PassResult apply_pass(const SoilParams& soil, double pressure_pa, double width_m, GroundState& ground);
// The same with the virgin sinkage at the pass's pressure given by another first-pass law than
// Bekker's plate sinkage (the rigid wheel's contact solved with its sinkage, the seed's Krotkov
// depth): what drives use.
struct PassLoad {
  double pressure_pa = 0;       // mean ground pressure of this pass
  double virgin_sinkage_m = 0;  // the first-pass sinkage on virgin soil at that pressure
};
PassResult apply_pass(const SoilParams& soil, const PassLoad& load, GroundState& ground);

// The rut across the track: relative depth at lateral offsets y [m] from the wheel centre,
// from the vertical stress of the Froehlich distribution sigma_z = nu W / (2 pi R^2) cos^nu(theta)
// summed over the contact ellipse, at a reference depth b below it. 1 at the centre, falling
// toward the edges; more concentrated for larger nu.
std::vector<double> froehlich_profile(const SoilParams& soil, const Contact& contact, double width_m,
                                      std::span<const double> offsets_m);

// Rims from the displaced volume per metre of track: the part of the rut volume not compacted
// goes to the rims; a smaller contact area and a longer loading (slower wheel) displace more,
// and fast wheels throw debris that falls back into the rut (seed eq. 3-15).
struct RimParams {
  double reference_area_m2 = 0.05;  // contact area at which the soil's compaction applies as given
  double area_exponent = 0.3;       // displaced fraction grows as (A_ref / A)^exponent
  double reference_speed_mps = 5;   // loading-time effect: displaced fraction / (1 + S / S_ref) relative to S = 0
  double debris_speed_mps = 10;     // speed at which half of the lifted debris refills the rut
};
struct RimResult {
  double rut_area_m2 = 0;       // cross-section of the rut [m^2] (= volume per metre)
  double rim_area_m2 = 0;       // both rims together [m^2]
  double refill_area_m2 = 0;    // debris back in the rut [m^2]
  double rim_height_m = 0;      // peak of each rim
  double rim_width_m = 0;       // each rim, from the rut edge to where it meets the surface
  double displaced_fraction = 0;
};
RimResult rims(const SoilParams& soil, const Contact& contact, double rut_area_m2, double width_m, double speed_mps,
               const RimParams& params = {});

// The rim's cross-section: height at distance s [m] from the rut edge, smooth and zero (with
// zero slope) at both ends, so the patch meets the undisturbed surface without a step.
double rim_height_at(const RimResult& rim, double s_m);

}  // namespace furrow::terra

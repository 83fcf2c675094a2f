#pragma once
// Hydrostatics by exact clipping of the hull's triangles at a water plane (MODEL.md 3.3, 3.4):
// the submerged part's volume and centroid from tetrahedra with their apex on the plane (the
// plane's own cap adds nothing to them), the waterplane's area and moments from the waterline
// segments by Green's theorem. Right for any closed mesh, a 12-triangle box included.
//
// Equilibrium: the draft and trim at which the hull displaces the mass with its centre of
// buoyancy under G. GZ: at constant displacement with free trim, at every whole degree of heel
// (to starboard), the horizontal lever between G and B (positive: righting). IMO 2008 IS Code
// general criteria from the curve.

#include <optional>
#include <vector>

#include "furrow/mesh/mesh.h"
#include "furrow/ships/hull.h"
#include "furrow/terrain_db/result.h"

namespace furrow::ships {

inline constexpr double kSeawaterDensity = 1025.0;  // [kg/m^3]
inline constexpr double kGravity = 9.81;             // [m/s^2] (MODEL.md 4's)

// The water plane in the hull's frame: submerged where dot(normal, p) <= offset (normal: unit,
// the world's up seen from the ship).
struct WaterPlane {
  mesh::Vec3 normal{0, 0, 1};
  double offset = 0;
};

struct Submerged {
  double volume_m3 = 0;
  mesh::Vec3 buoyancy;        // centre of buoyancy (hull frame)
  double waterplane_area_m2 = 0;
  mesh::Vec3 flotation;       // centroid of the waterplane (hull frame)
  double i_transverse_m4 = 0; // second moment of the waterplane about its longitudinal axis through its centroid
  double i_longitudinal_m4 = 0;
};
Submerged submerged(const Hull& hull, const WaterPlane& plane);

struct LoadCase {
  double mass_kg = 0;
  double kg_m = 0;                  // centre of gravity above the keel
  std::optional<double> lcg_m = std::nullopt;  // along x; default: where the hull floats on an even keel
  std::optional<std::array<double, 3>> gyration_m = std::nullopt;  // radii of gyration about x, y, z; default 0.35 B, 0.25 L, 0.25 L
  double density = kSeawaterDensity;
};

struct Hydrostatics {
  double volume_m3 = 0, waterplane_area_m2 = 0;
  double draft_m = 0;               // at amidships (the middle of the hull's length)
  double trim_deg = 0;              // positive by the stern
  double lcg_m = 0, lcb_m = 0, lcf_m = 0;
  double kb_m = 0, bm_m = 0, bm_l_m = 0, gm_m = 0, gm_l_m = 0;
  std::array<double, 3> gyration_m{};
  // Natural periods (MODEL.md 3.3) with added mass A33 = m, A55 = m r_y^2 and A44 = 0.2 m r_x^2
  // (rules of thumb: MODEL.md 4 takes A33 = m for the barge; a ship's roll added inertia is
  // 10-30 % of its own).
  double heave_period_s = 0, roll_period_s = 0, pitch_period_s = 0;
  std::vector<std::pair<double, double>> gz;  // [heel_deg, gz_m] at 0, 1, ... 90
  double gz_max_m = 0, gz_max_deg = 0;
  double avs_deg = 0;               // angle of vanishing stability (up to 180; 180 when GZ stays positive)
  struct Imo {
    double area_0_30_m_rad = 0, area_0_40_m_rad = 0, area_30_40_m_rad = 0, gz_30_m = 0, gz_max_deg = 0, gm0_m = 0;
    bool pass = false;
  } imo;
};

// Fails (kInvalidArgument, one line) on a mass that is not positive, more than the hull can
// float, a KG outside the hull's depth or that leaves it unstable upright (the negative GM said).
Result<Hydrostatics> hydrostatics(const Hull& hull, const LoadCase& load);

}  // namespace furrow::ships

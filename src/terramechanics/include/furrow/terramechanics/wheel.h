#pragma once
// The rigid wheel on soft soil as the textbooks have it (Wong and Reece 1967; J. Y. Wong, Theory
// of Ground Vehicles, ch. 2; the model Chrono's SCM and rover studies use): normal stress from
// Bekker's pressure-sinkage law along the contact arc, in a front region (theta_m, theta_1] and a
// rear region [0, theta_m] around the angle of the largest stress theta_m = (c1 + c2 i) theta_1;
// shear stress from Mohr-Coulomb with the Janosi-Hanamoto shear displacement,
//   tau = (c + sigma tan phi) (1 - exp(-j / K)),  j(theta) = i r (sin theta_1 - sin theta)
// (or Wong-Reece's arc form, RigidWheelQuery::displacement);
// vertical equilibrium W = r b Int (sigma cos + tau sin) gives the entry angle theta_1 and the
// sinkage z = r (1 - cos theta_1); the horizontal components give thrust and the compaction
// resistance, their difference the drawbar pull, and r^2 b Int tau the driving torque. MODEL.md 1.2.
//
// Ahead of a deeply sunk wheel the soil fails in passive shear and is pushed forward: Bekker's
// bulldozing resistance (Wong, Theory of Ground Vehicles, sec. 2.4), from Terzaghi's bearing
// capacity factors and the soil's unit weight, can be added to the compaction resistance.
//
// A pneumatic tyre (RigidWheelQuery::tyre_pressure_pa, its inflation pressure plus the carcass's
// stiffness pressure p_g = p_i + p_c) is Wong's (Theory of Ground Vehicles, sec. 2.6, after
// Bekker): round, a rigid wheel whose normal stress peaks under the axle (theta_m = 0, as his
// closed form), while that stress stays below p_g; flattened where it would exceed it (the
// elastic mode): a flat at the sinkage where the soil's pressure is p_g,
// z0 = (p_g / (k_c / b + k_phi))^(1/n), carrying p_g, behind the undeflected circle's front arc,
// the deflection solved from the load. Its compaction resistance is then Wong's
// b (k_c / b + k_phi) z0^(n+1) / (n + 1), and on firm ground the flat is W / (b p_g) long. The two
// modes meet where the round tyre's pressure under the axle is p_g. A stiff tyre is therefore not
// the default rigid wheel (whose stress peaks ahead of the axle, Wong-Reece): in dry sand the car's
// tyre at 2 MPa sinks 9.1 cm, its rigid wheel 11.9 cm. The carcass flattens at most
// tyre_max_deflection_m; beyond, the flat presses as hard as the soil pushes back and sinks below
// z0. Its flexing costs nothing (no hysteresis loss).
//
// A soil may be a layer over a firm base (SoilParams::layer_depth_m): the wheel sinks no deeper
// than the layer (compacted to its limit), the base carries what the layer cannot, and its
// friction (SoilParams::base_friction) adds to the thrust, mobilised with slip.

#include <cmath>
#include <vector>

#include "furrow/terramechanics/soil.h"
#include "furrow/terrain_db/result.h"

namespace furrow::terra {

struct RigidWheelQuery {
  double load_n = 0;       // vertical load W [N]
  double radius_m = 0.5;   // r
  double width_m = 0.4;    // b
  double slip = 0;         // i = 1 - v / (omega r), in [-1, 1): positive driving, negative braking
  // The compressible depth under the wheel [m]: the soil's layer depth (infinity: no firm base),
  // less what earlier passes compacted.
  double layer_depth_m = 0;  // 0: the soil's own (SoilParams::layer_depth_m)
  // Wong-Reece's angle of the largest normal stress, theta_m = (c1 + c2 i) theta_1 (0.4 and 0.3
  // for sands and clays in Wong's fits); c1 = c2 = 0 and no shear reduce it to Bekker's closed form.
  double c1 = 0.4, c2 = 0.3;
  bool shear = true;       // false: normal stress alone (the closed form's assumption)
  // Add Bekker's bulldozing resistance (bulldozing_resistance_n) to the compaction resistance.
  // Off by default: the formula is derived for a large sinkage, and at small ones it is far too
  // large in a cohesive soil (its front term grows as sqrt(z)): 3.2 kN, two thirds of the load,
  // for the 0.5 m, 500 kg wheel in dry sand at 20 % slip (8.3 cm), against 1.3 kN of compaction.
  bool bulldozing = false;
  // A pneumatic tyre's ground pressure limit p_i + p_c [Pa] (inflation plus carcass stiffness);
  // 0: a rigid wheel.
  double tyre_pressure_pa = 0;
  // How far the tyre can flatten [m] before its carcass bottoms out (about half its section
  // height); 0: 0.15 r. Beyond it the flat presses as hard as the soil pushes back.
  double tyre_max_deflection_m = 0;
  // The shear displacement at theta: Janosi and Hanamoto's j = i x, x the distance from the
  // contact's front along travel, r (sin theta_1 - sin theta) (no shear without slip: the default),
  // or Wong and Reece's arc form r [(theta_1 - theta) - (1 - i)(sin theta_1 - sin theta)], which
  // adds the sliding of a curved rim rolling without slip (some thrust at zero slip).
  enum class ShearDisplacement { kJanosi, kWongReece } displacement = ShearDisplacement::kJanosi;
};

struct RigidWheelForces {
  double sinkage_m = 0;            // z = r (1 - cos theta_1)
  double entry_angle_rad = 0;      // theta_1
  double contact_length_m = 0;     // r sin theta_1 (and the flat's rear half): the contact's length along travel (projected)
  double thrust_n = 0;             // r b Int tau cos theta: the soil's shear forward (and the base's friction)
  double motion_resistance_n = 0;  // compaction and bulldozing resistance together
  double compaction_resistance_n = 0;  // r b Int sigma sin theta: the work of pressing the rut
  double bulldozing_resistance_n = 0;  // the soil pushed ahead of the wheel (bulldozing_resistance_n())
  double drawbar_pull_n = 0;       // thrust - resistance: what pulls the vehicle
  double torque_nm = 0;            // r^2 b Int tau: what the axle must give
  double soil_load_n = 0;          // the vertical load the soil carries
  double base_load_n = 0;          // the rest, on the firm base under the layer (0 without one)
  double max_normal_stress_pa = 0;
  double tyre_deflection_m = 0;    // delta: how far the tyre is flattened (0: round, or rigid)
  double flat_length_m = 0;        // the flattened tyre's flat, 2 sqrt(2 r delta - delta^2)
  bool on_base = false;            // sunk through the layer to the firm base
  bool carried = true;             // false: sinks past its axle (theta_1 = pi / 2) and still not carried
};

// The forces on the wheel at its slip, theta_1 solved from the load. kInvalidArgument for bad input
// (non-positive or non-finite load, radius, width; slip outside [-1, 1)). A wheel the soil
// cannot carry is not an error: carried = false, at the sinkage of the axle.
Result<RigidWheelForces> rigid_wheel_forces(const SoilParams& soil, const RigidWheelQuery& query);

// rigid_wheel_forces tabulated for one soil and wheel (radius, width, bulldozing, tyre pressure of
// `wheel`; its load and slip are the table's) over loads (log-spaced) and driving slips,
// for simulations that ask every wheel every step: bilinear in (log load, slip) between entries
// solved exactly (whether the soil carries the wheel and whether it stands on the base: the
// nearest entry's). Outside the table's loads the angles and sinkage are the end entry's and the
// forces scale with the load; slips are clamped to [0, max_slip].
class RigidWheelTable {
 public:
  static constexpr int kLoads = 28, kSlips = 20;
  static constexpr double kMaxSlip = 0.95;
  // Loads from nominal_load_n / 40 to nominal_load_n * 6.
  static Result<RigidWheelTable> build(const SoilParams& soil, const RigidWheelQuery& wheel, double nominal_load_n);
  // A default-constructed (never built) table answers carried = false and no forces.
  RigidWheelForces at(double load_n, double slip) const;

 private:
  double load0_ = 1, dlog_ = 1;
  std::vector<RigidWheelForces> entries_;  // [load][slip]
};

// Terzaghi's bearing capacity factors for general shear failure at friction angle phi: N_c and N_q
// in his closed form (a = exp((3 pi / 4 - phi / 2) tan phi), N_q = a^2 / (2 cos^2(pi / 4 + phi / 2)),
// N_c = (N_q - 1) cot phi, 5.71 at phi = 0) and N_gamma interpolated in his published table
// (0 to 50 degrees; beyond that clamped). Angles outside [0, pi / 2) are clamped to [0, 50 deg].
struct BearingCapacityFactors {
  double n_c = 0, n_q = 0, n_gamma = 0;
};
BearingCapacityFactors terzaghi_factors(double friction_angle_rad);

// Bekker's bulldozing resistance of a wheel of diameter D and width b sunk by z (Wong, Theory of
// Ground Vehicles, eq. 2.60 in the 4th edition):
//   R_b = b sin(alpha + phi) / (2 sin alpha cos phi) (2 z c K_c + gamma z^2 K_gamma)
//         + l_r^3 gamma / 3 (pi / 2 - phi) + c l_r^2 (1 + tan(pi / 4 + phi / 2)),
// alpha = acos(1 - 2 z / D) the angle of the wheel's front face, l_r = z tan^2(pi / 4 - phi / 2) the
// distance of the rupture ahead, K_c = (N_c - tan phi) cos^2 phi, K_gamma = (2 N_gamma / tan phi + 1)
// cos^2 phi, gamma = density g. 0 for z <= 0; z is clamped to r (past the axle the blade fails).
double bulldozing_resistance_n(const SoilParams& soil, double sinkage_m, double radius_m, double width_m);

// Bekker's closed form for the rigid wheel's sinkage (normal stress alone, small angles):
// z0 = [3 W / ((3 - n) (k_c + b k_phi) sqrt(D))]^(2 / (2n + 1)).
double bekker_closed_form_sinkage_m(const SoilParams& soil, double load_n, double radius_m, double width_m);

// The Mohr-Coulomb limit of the thrust on a contact of area A carrying W: A c + W tan phi.
double max_thrust_n(const SoilParams& soil, double area_m2, double load_n);

}  // namespace furrow::terra

// The rigid wheel as the textbooks have it (terra::rigid_wheel_forces), against numbers from
// outside the code: Bekker's closed form for the sinkage, the Mohr-Coulomb limit of the thrust,
// the shape of the drawbar-pull curve, and the firm base under a layer.

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "furrow/terramechanics/soil.h"
#include "furrow/terramechanics/soil_map.h"
#include "furrow/terramechanics/wheel.h"
#include "test_support.h"

namespace furrow::terra {
namespace {

using test::kG;

// Chrono SCM's single wheel: 0.5 m radius, 0.4 m wide, 500 kg, on Wong's dry sand.
RigidWheelQuery scm_wheel(double slip) {
  RigidWheelQuery q;
  q.load_n = 500 * kG;
  q.radius_m = 0.5;
  q.width_m = 0.4;
  q.slip = slip;
  return q;
}

// Bekker's closed form, z0 = [3 W / ((3 - n)(k_c + b k_phi) sqrt(D))]^(2 / (2n + 1)), is 6.5 cm
// for this wheel (the issue's figure); the arc integral reproduces it under the closed form's
// assumptions (normal stress alone, its largest at the bottom), within the closed form's own
// approximation.
TEST(RigidWheelArc, NormalStressAloneIsBekkersClosedForm) {
  const SoilParams sand = *wong_soil("dry sand");
  EXPECT_NEAR(bekker_closed_form_sinkage_m(sand, 500 * kG, 0.5, 0.4), 0.065, 0.001);
  for (const char* name : {"dry sand", "sandy loam, 15 % moisture", "clayey soil, 55 % moisture"})
    for (double load : {2000.0, 4905.0, 8000.0}) {
      const SoilParams s = *wong_soil(name);
      RigidWheelQuery q = scm_wheel(0);
      q.load_n = load;
      q.shear = false;
      q.c1 = q.c2 = 0;
      auto f = rigid_wheel_forces(s, q);
      ASSERT_TRUE(f);
      const double z0 = bekker_closed_form_sinkage_m(s, load, 0.5, 0.4);
      // The closed form truncates a series in z / D: within 1 % for the sand's n = 1.1, within 6 %
      // for the loam's 0.7 and the clay's 0.5.
      EXPECT_NEAR(f->sinkage_m, z0, (s.n > 1 ? 0.01 : 0.06) * z0) << name << " " << load;
    }
  // With Wong-Reece's stress distribution (largest ahead of the bottom) the wheel sinks more.
  auto full = rigid_wheel_forces(sand, scm_wheel(0));
  ASSERT_TRUE(full);
  EXPECT_GT(full->sinkage_m, bekker_closed_form_sinkage_m(sand, 500 * kG, 0.5, 0.4));
}

// Thrust never exceeds A c + W tan(phi) (A the contact's area, W the load the soil carries) and
// approaches it at large slip as Janosi-Hanamoto saturates; drawbar pull grows with slip over
// the working range (to 30 %: it peaks near 35 % in the clay, whose K is 6 mm, and 60 % in the
// sand) and at zero slip is minus the motion resistance; torque is positive driving.
TEST(RigidWheelArc, ThrustKeepsUnderMohrCoulombAndDrawbarPullGrowsWithSlip) {
  for (const char* name : {"sand", "grass", "mud"}) {
    const SoilParams s = *seed_soil(name);
    double last_dp = -1e300, last_sinkage = 0;
    for (int k = 0; k <= 99; ++k) {
      const double slip = k / 100.0;
      auto f = rigid_wheel_forces(s, scm_wheel(slip));
      ASSERT_TRUE(f) << name;
      const double limit = max_thrust_n(s, f->contact_length_m * 0.4, f->soil_load_n);
      EXPECT_LE(f->thrust_n, limit) << name << " slip " << slip;
      EXPECT_GE(f->torque_nm, 0);
      if (k == 0) {
        EXPECT_NEAR(f->thrust_n, 0, 1e-9);
        EXPECT_NEAR(f->drawbar_pull_n, -f->motion_resistance_n, 1e-9);
      }
      if (slip <= 0.3) {  // the working range; beyond it the shear saturates and slip sinkage adds resistance
        EXPECT_GT(f->drawbar_pull_n, last_dp) << name << " slip " << slip;
        last_dp = f->drawbar_pull_n;
      }
      if (k >= 10) {  // ruts deepen with slip
        EXPECT_GE(f->sinkage_m, last_sinkage - 1e-9) << "slip sinkage, " << name;
        last_sinkage = f->sinkage_m;
      }
      if (k == 99) {
        EXPECT_GT(f->thrust_n, 0.75 * limit) << name;
      }
    }
  }
}

// A layer over a firm base: the wheel sinks no deeper than the layer, the base carries the rest
// of the load, and without a base a soil that cannot carry the wheel leaves it at its axle,
// carried = false, rather than failing.
TEST(RigidWheelArc, SinkageStopsAtTheLayerAndTheBaseCarriesTheRest) {
  const SoilParams snow = *seed_soil("snow");
  EXPECT_DOUBLE_EQ(snow.layer_depth_m, 0.3);
  for (double depth : {0.05, 0.1, 0.2, 0.3})
    for (double slip : {0.0, 0.3, 0.8}) {
      RigidWheelQuery q = scm_wheel(slip);
      q.layer_depth_m = depth;
      auto f = rigid_wheel_forces(snow, q);
      ASSERT_TRUE(f);
      EXPECT_LE(f->sinkage_m, depth + 1e-12);
      EXPECT_TRUE(f->carried);
      EXPECT_NEAR(f->soil_load_n + f->base_load_n, q.load_n, 1e-6 * q.load_n);
      if (f->on_base) {
        EXPECT_NEAR(f->sinkage_m, depth, 1e-9);
      }
    }
  SoilParams bottomless = snow;
  bottomless.layer_depth_m = std::numeric_limits<double>::infinity();
  RigidWheelQuery heavy = scm_wheel(0.2);
  heavy.load_n = 2e5;  // 20 t on one wheel in snow
  auto f = rigid_wheel_forces(bottomless, heavy);
  ASSERT_TRUE(f);
  EXPECT_FALSE(f->carried);
  EXPECT_NEAR(f->sinkage_m, 0.5, 1e-9);
  // A deep sand bed carries the SCM wheel long before any base.
  auto sand = rigid_wheel_forces(*seed_soil("sand"), scm_wheel(0.2));
  ASSERT_TRUE(sand);
  EXPECT_FALSE(sand->on_base);
  EXPECT_DOUBLE_EQ(sand->base_load_n, 0);
}

// "SOIL@DEPTH" names a soil as a layer of that depth over a firm base (what a soil map's tiles
// store per cell): the wheel sinks no deeper.
TEST(RigidWheelArc, ASoilNamedWithItsDepthIsThatLayer) {
  auto shallow = find_soil("snow@0.12");
  ASSERT_TRUE(shallow);
  EXPECT_EQ(shallow->name, "snow@0.12");
  EXPECT_DOUBLE_EQ(shallow->layer_depth_m, 0.12);
  EXPECT_DOUBLE_EQ(shallow->k_phi_n, find_soil("snow")->k_phi_n);
  auto f = rigid_wheel_forces(*shallow, scm_wheel(0.2));
  ASSERT_TRUE(f);
  EXPECT_TRUE(f->on_base);
  EXPECT_NEAR(f->sinkage_m, 0.12, 1e-9);
  EXPECT_TRUE(find_soil("dry sand@2"));
  for (const char* bad : {"snow@0", "snow@-1", "snow@x", "snow@", "@1", "snow@0.5@1", "slush@1", "snow@1e9", "snow@nan"})
    EXPECT_FALSE(find_soil(bad)) << bad;
}

// Terzaghi's bearing capacity factors as his table gives them (Terzaghi 1943; Das, Principles of
// Foundation Engineering; Bowles): N_c and N_q from the closed form, N_gamma from the table.
TEST(Bulldozing, TerzaghisFactorsAreHisTables) {
  constexpr double kDeg = std::numbers::pi / 180;
  struct Row {
    double deg, n_c, n_q, n_gamma;
  };
  for (const Row r : {Row{0, 5.70, 1.00, 0.0}, Row{10, 9.61, 2.69, 1.2}, Row{20, 17.69, 7.44, 5.0}, Row{30, 37.16, 22.46, 19.7},
                      Row{35, 57.75, 41.44, 42.4}, Row{40, 95.66, 81.27, 100.4}}) {
    const BearingCapacityFactors f = terzaghi_factors(r.deg * kDeg);
    EXPECT_NEAR(f.n_c, r.n_c, 0.005 * r.n_c + 0.01) << r.deg;
    EXPECT_NEAR(f.n_q, r.n_q, 0.005 * r.n_q) << r.deg;
    EXPECT_NEAR(f.n_gamma, r.n_gamma, 1e-9) << r.deg;
  }
  double last = -1;
  for (double deg = 0; deg <= 50; deg += 0.5) {
    const double g = terzaghi_factors(deg * kDeg).n_gamma;
    EXPECT_GT(g, last) << deg;
    last = g;
  }
  EXPECT_NEAR(terzaghi_factors(80 * kDeg).n_gamma, 1153.2, 1e-9);  // clamped to the table's end
  EXPECT_NEAR(terzaghi_factors(std::nan("")).n_c, 5.71, 0.01);
}

// Bekker's bulldozing resistance (Wong, Theory of Ground Vehicles): values worked out apart from
// the code (a Python transcription of the textbook's formula, the same Terzaghi factors), its
// growth with sinkage and width, and what it does to the wheel when asked for.
TEST(Bulldozing, BekkersResistanceAheadOfTheWheel) {
  SoilParams s = *wong_soil("dry sand");  // c 1.04 kPa, phi 28 deg
  EXPECT_NEAR(s.density_kg_m3, 1600, 1e-9);
  EXPECT_NEAR(bulldozing_resistance_n(s, 0.065, 0.5, 0.4), 2409.7, 1.0);
  s.friction_angle_rad = 30 * std::numbers::pi / 180;  // on the table's entry: no interpolation
  s.cohesion_pa = 0;
  EXPECT_NEAR(bulldozing_resistance_n(s, 0.1, 0.5, 0.4), 2884.4, 1.0);
  s.cohesion_pa = 1000;
  EXPECT_NEAR(bulldozing_resistance_n(s, 0.1, 0.5, 0.4), 4829.9, 1.0);
  s.friction_angle_rad = 20 * std::numbers::pi / 180;
  s.cohesion_pa = 2000;
  s.density_kg_m3 = 1800;
  EXPECT_NEAR(bulldozing_resistance_n(s, 0.2, 0.3, 0.3), 5131.4, 1.0);
  // None without sinkage; more with more sinkage; the width's share is linear (the sides' is not).
  const SoilParams sand = *wong_soil("dry sand");
  EXPECT_EQ(bulldozing_resistance_n(sand, 0, 0.5, 0.4), 0);
  EXPECT_EQ(bulldozing_resistance_n(sand, -0.1, 0.5, 0.4), 0);
  double last = 0;
  for (double z = 0.01; z <= 0.5; z += 0.01) {
    const double r = bulldozing_resistance_n(sand, z, 0.5, 0.4);
    EXPECT_GT(r, last) << z;
    last = r;
  }
  const double r1 = bulldozing_resistance_n(sand, 0.08, 0.5, 0.2), r2 = bulldozing_resistance_n(sand, 0.08, 0.5, 0.4),
               r3 = bulldozing_resistance_n(sand, 0.08, 0.5, 0.6);
  EXPECT_NEAR(r3 - r2, r2 - r1, 1e-6 * r3);
  EXPECT_GT(r1, r2 - r1);  // the sides' share: a wheel of no width still pushes soil at its edges

  // The wheel: the same sinkage (bulldozing is horizontal), the resistance the sum, the pull
  // less by exactly the bulldozing.
  RigidWheelQuery q = scm_wheel(0.2);
  auto plain = rigid_wheel_forces(sand, q);
  q.bulldozing = true;
  auto pushed = rigid_wheel_forces(sand, q);
  ASSERT_TRUE(plain && pushed);
  EXPECT_EQ(plain->bulldozing_resistance_n, 0);
  EXPECT_EQ(pushed->sinkage_m, plain->sinkage_m);
  EXPECT_EQ(pushed->compaction_resistance_n, plain->compaction_resistance_n);
  EXPECT_NEAR(pushed->bulldozing_resistance_n, bulldozing_resistance_n(sand, plain->sinkage_m, 0.5, 0.4), 1e-9);
  EXPECT_NEAR(pushed->motion_resistance_n, pushed->compaction_resistance_n + pushed->bulldozing_resistance_n, 1e-9);
  EXPECT_NEAR(plain->drawbar_pull_n - pushed->drawbar_pull_n, pushed->bulldozing_resistance_n, 1e-9);
  // The table a drive uses carries it too.
  RigidWheelQuery wheel = scm_wheel(0);
  wheel.bulldozing = true;
  auto table = RigidWheelTable::build(sand, wheel, 500 * kG);
  ASSERT_TRUE(table);
  const RigidWheelForces t = table->at(500 * kG, 0.2);
  EXPECT_NEAR(t.bulldozing_resistance_n, pushed->bulldozing_resistance_n, 0.03 * pushed->bulldozing_resistance_n);
  EXPECT_NEAR(t.motion_resistance_n, t.compaction_resistance_n + t.bulldozing_resistance_n, 1e-9);
}

// A car's tyre: 0.33 m radius, 0.21 m wide, a quarter of 1500 kg.
RigidWheelQuery car_tyre(double pressure_pa, double slip) {
  RigidWheelQuery q;
  q.load_n = 1500 * kG / 4;
  q.radius_m = 0.33;
  q.width_m = 0.21;
  q.slip = slip;
  q.tyre_pressure_pa = pressure_pa;
  return q;
}

// Wong's flattened tyre (elastic mode) against his closed forms: the sinkage where the soil's
// pressure is p_g, z0 = (p_g / (k_c / b + k_phi))^(1/n); the compaction resistance
// b (k_c / b + k_phi) z0^(n+1) / (n + 1); the flat's length from the deflection; the load carried.
TEST(Tyre, FlattenedItSinksAndResistsAsWongsElasticMode) {
  for (const char* name : {"dry sand", "sandy loam, 15 % moisture", "clayey soil, 55 % moisture"})
    for (double p : {40e3, 70e3, 100e3}) {
      const SoilParams s = *wong_soil(name);
      RigidWheelQuery q = car_tyre(p, 0.1);
      q.tyre_max_deflection_m = 0.25;  // a carcass that does not bottom out here: the elastic mode alone
      auto f = rigid_wheel_forces(s, q);
      ASSERT_TRUE(f);
      ASSERT_TRUE(f->carried) << name << " " << p;
      ASSERT_LT(f->tyre_deflection_m, 0.25) << name << " " << p;
      const double k_b = s.k_c_n / q.width_m + s.k_phi_n;
      const double z0 = std::pow(p / k_b, 1 / s.n);
      EXPECT_GT(f->tyre_deflection_m, 0) << name << " " << p;
      EXPECT_NEAR(f->sinkage_m, z0, 1e-9) << name << " " << p;
      EXPECT_NEAR(f->compaction_resistance_n, q.width_m * k_b * std::pow(z0, s.n + 1) / (s.n + 1), 0.01 * f->compaction_resistance_n)
          << name << " " << p;
      const double d = f->tyre_deflection_m, r = q.radius_m;
      EXPECT_NEAR(f->flat_length_m, 2 * std::sqrt(2 * r * d - d * d), 1e-9);
      EXPECT_NEAR(f->soil_load_n + f->base_load_n, q.load_n, 1e-3 * q.load_n) << name << " " << p;
      EXPECT_NEAR(f->max_normal_stress_pa, p, 1e-6 * p);
      EXPECT_LE(f->thrust_n, max_thrust_n(s, f->contact_length_m * q.width_m, q.load_n) + 1e-6);
    }
}

// While the soil pushes back less than p_g the tyre is round: Wong's rigid wheel with its stress
// peaking under the axle. The modes meet where that stress is p_g: no step in sinkage or forces.
TEST(Tyre, RoundUntilTheSoilPushesBackHarderAndNoStepBetween) {
  const SoilParams sand = *wong_soil("dry sand");
  RigidWheelQuery round = car_tyre(0, 0.2);
  round.c1 = round.c2 = 0;
  auto rigid = rigid_wheel_forces(sand, round);
  auto stiff = rigid_wheel_forces(sand, car_tyre(1e6, 0.2));
  ASSERT_TRUE(rigid && stiff);
  EXPECT_EQ(stiff->tyre_deflection_m, 0);
  EXPECT_EQ(stiff->sinkage_m, rigid->sinkage_m);
  EXPECT_EQ(stiff->drawbar_pull_n, rigid->drawbar_pull_n);
  const double p_switch = rigid->max_normal_stress_pa;
  auto above = rigid_wheel_forces(sand, car_tyre(p_switch * 1.001, 0.2));
  auto below = rigid_wheel_forces(sand, car_tyre(p_switch * 0.999, 0.2));
  ASSERT_TRUE(above && below);
  EXPECT_EQ(above->tyre_deflection_m, 0);
  EXPECT_GT(below->tyre_deflection_m, 0);
  EXPECT_NEAR(below->sinkage_m, above->sinkage_m, 0.002 * above->sinkage_m);
  EXPECT_NEAR(below->compaction_resistance_n, above->compaction_resistance_n, 0.02 * above->compaction_resistance_n);
  EXPECT_NEAR(below->thrust_n, above->thrust_n, 0.02 * above->thrust_n);
}

// Lower pressure in soft soil: a longer, shallower contact, less compaction resistance and more
// drawbar pull (why drivers air down in sand). On firm ground the flat carries the load at p_g:
// W / (b p_g) long. On a firm base under a layer it flattens on the base.
TEST(Tyre, LowerPressureFloatsInSandAndTheFlatCarriesOnFirmGround) {
  const SoilParams sand = *wong_soil("dry sand");
  double last_z = 1, last_r = 1e9, last_dp = -1e9, last_len = 0;
  for (double p : {200e3, 100e3, 80e3, 60e3, 40e3}) {  // round at 200 kPa (the soil gives 0.11 MPa), flattened below
    auto f = rigid_wheel_forces(sand, car_tyre(p, 0.2));
    ASSERT_TRUE(f);
    EXPECT_LT(f->sinkage_m, last_z) << p;
    EXPECT_LT(f->compaction_resistance_n, last_r) << p;
    EXPECT_GT(f->drawbar_pull_n, last_dp) << p;
    EXPECT_GT(f->contact_length_m, last_len) << p;
    last_z = f->sinkage_m, last_r = f->compaction_resistance_n, last_dp = f->drawbar_pull_n, last_len = f->contact_length_m;
  }
  const SoilParams clay = *wong_soil("heavy clay, 25 % moisture");  // n = 0.13: firm at any sinkage
  for (double p : {250e3, 100e3}) {
    const RigidWheelQuery q = car_tyre(p, 0.1);
    auto f = rigid_wheel_forces(clay, q);
    ASSERT_TRUE(f);
    EXPECT_NEAR(f->flat_length_m, q.load_n / (q.width_m * p), 0.03 * f->flat_length_m) << p;
  }
  const SoilParams snow = *seed_soil("snow");  // 0.3 m over frozen ground
  auto rigid = rigid_wheel_forces(snow, car_tyre(0, 0.1));
  auto tyre = rigid_wheel_forces(snow, car_tyre(60e3, 0.1));
  ASSERT_TRUE(rigid && tyre);
  EXPECT_TRUE(rigid->on_base && tyre->on_base);
  EXPECT_GT(tyre->tyre_deflection_m, 0);
  EXPECT_NEAR(tyre->sinkage_m, 0.3, 1e-9);
  EXPECT_GT(tyre->contact_length_m, rigid->contact_length_m);
  EXPECT_GT(tyre->base_load_n, 0);
  EXPECT_NEAR(tyre->soil_load_n + tyre->base_load_n, car_tyre(60e3, 0.1).load_n, 1e-6);
  // Bad pressures are refused.
  for (double p : {-1.0, std::nan(""), HUGE_VAL}) EXPECT_FALSE(rigid_wheel_forces(sand, car_tyre(p, 0.1))) << p;
}

// Where it cannot flatten further (0.15 r by default) the carcass bottoms out: the flat sinks
// below z0, pressing as the soil pushes back, and still carries the load; on a firm base the
// base takes what the soil does not. Braking turns the shear; Wong-Reece's displacement meets the
// round tyre's at the switch as Janosi's does.
TEST(Tyre, BottomedOutItSinksDeeperBrakesAndShearsEitherWay) {
  const SoilParams sand = *wong_soil("dry sand");
  const RigidWheelQuery q = car_tyre(10e3, 0.1);
  auto f = rigid_wheel_forces(sand, q);
  ASSERT_TRUE(f);
  const double k_b = sand.k_c_n / q.width_m + sand.k_phi_n;
  EXPECT_TRUE(f->carried);
  EXPECT_NEAR(f->tyre_deflection_m, 0.15 * q.radius_m, 1e-9);
  EXPECT_GT(f->sinkage_m, 1.5 * std::pow(10e3 / k_b, 1 / sand.n));
  EXPECT_NEAR(f->soil_load_n, q.load_n, 1e-3 * q.load_n);
  EXPECT_NEAR(f->max_normal_stress_pa, k_b * std::pow(f->sinkage_m, sand.n), 1e-6 * f->max_normal_stress_pa);
  RigidWheelQuery stiff_carcass = q;
  stiff_carcass.tyre_max_deflection_m = 0.3;  // a tyre that can flatten almost to the axle
  auto deep = rigid_wheel_forces(sand, stiff_carcass);
  ASSERT_TRUE(deep);
  EXPECT_LT(deep->sinkage_m, f->sinkage_m);
  // The truck on snow aired down to 60 kPa rides on the frozen ground, carried.
  const SoilParams snow = *seed_soil("snow");
  RigidWheelQuery truck = car_tyre(60e3, 0.1);
  truck.load_n = 12000 * kG / 6;
  truck.radius_m = 0.5;
  truck.width_m = 0.35;
  auto t = rigid_wheel_forces(snow, truck);
  ASSERT_TRUE(t);
  EXPECT_TRUE(t->carried && t->on_base);
  EXPECT_NEAR(t->soil_load_n + t->base_load_n, truck.load_n, 1e-6 * truck.load_n);
  // Braking: the shear turns, within the Mohr-Coulomb limit.
  auto brake = rigid_wheel_forces(sand, car_tyre(60e3, -0.2));
  ASSERT_TRUE(brake);
  EXPECT_LT(brake->thrust_n, 0);
  EXPECT_LT(brake->torque_nm, 0);
  EXPECT_LE(-brake->thrust_n, max_thrust_n(sand, brake->contact_length_m * 0.21, brake->soil_load_n));
  // Wong-Reece's arc form across the switch.
  RigidWheelQuery round = car_tyre(0, 0.2);
  round.c1 = round.c2 = 0;
  round.displacement = RigidWheelQuery::ShearDisplacement::kWongReece;
  auto r0 = rigid_wheel_forces(sand, round);
  ASSERT_TRUE(r0);
  RigidWheelQuery above = car_tyre(r0->max_normal_stress_pa * 1.001, 0.2), below = car_tyre(r0->max_normal_stress_pa * 0.999, 0.2);
  above.displacement = below.displacement = RigidWheelQuery::ShearDisplacement::kWongReece;
  auto a = rigid_wheel_forces(sand, above);
  auto b = rigid_wheel_forces(sand, below);
  ASSERT_TRUE(a && b);
  EXPECT_GT(b->tyre_deflection_m, 0);
  EXPECT_NEAR(b->drawbar_pull_n, a->drawbar_pull_n, 0.03 * std::abs(a->drawbar_pull_n) + 5);
  EXPECT_NEAR(b->torque_nm, a->torque_nm, 0.03 * a->torque_nm);
}

// The bulldozing resistance stays finite where the blade is all but flat (a flattened tyre's
// tiny sinkage on firm soil), and continuous at phi -> 0.
TEST(Bulldozing, FiniteAtTinySinkageAndContinuousAtNoFriction) {
  SoilParams clay = *wong_soil("heavy clay, 40 % moisture");
  for (double z : {1e-19, 1e-12, 1e-6}) {
    const double r = bulldozing_resistance_n(clay, z, 0.33, 0.21);
    EXPECT_TRUE(std::isfinite(r)) << z;
    EXPECT_LT(r, 50) << z;
  }
  RigidWheelQuery q = car_tyre(1e3, 0.1);
  q.bulldozing = true;
  auto f = rigid_wheel_forces(clay, q);
  ASSERT_TRUE(f);
  EXPECT_TRUE(std::isfinite(f->drawbar_pull_n));
  clay.friction_angle_rad = 0;
  const double at0 = bulldozing_resistance_n(clay, 0.05, 0.5, 0.4);
  clay.friction_angle_rad = 0.01 * std::numbers::pi / 180;
  EXPECT_NEAR(bulldozing_resistance_n(clay, 0.05, 0.5, 0.4), at0, 0.01 * at0);
}

TEST(RigidWheelArc, RefusesBadInput) {
  const SoilParams sand = *seed_soil("sand");
  for (double load : {0.0, -1.0, std::nan(""), HUGE_VAL}) {
    RigidWheelQuery q = scm_wheel(0.1);
    q.load_n = load;
    EXPECT_FALSE(rigid_wheel_forces(sand, q)) << load;
  }
  for (double slip : {1.0, 1.5, -1.5, std::nan("")}) EXPECT_FALSE(rigid_wheel_forces(sand, scm_wheel(slip))) << slip;
  RigidWheelQuery q = scm_wheel(0.1);
  q.radius_m = 0;
  EXPECT_FALSE(rigid_wheel_forces(sand, q));
  q = scm_wheel(0.1);
  q.layer_depth_m = -0.1;
  EXPECT_FALSE(rigid_wheel_forces(sand, q));
}

}  // namespace
}  // namespace furrow::terra

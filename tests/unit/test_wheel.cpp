// The rigid wheel as the textbooks have it (terra::rigid_wheel_forces), against numbers from
// outside the code: Bekker's closed form for the sinkage, the Mohr-Coulomb limit of the thrust,
// the shape of the drawbar-pull curve, and the firm base under a layer.

#include <gtest/gtest.h>

#include <cmath>

#include "furrow/terramechanics/soil.h"
#include "furrow/terramechanics/soil_map.h"
#include "furrow/terramechanics/wheel.h"

namespace furrow::terra {
namespace {

constexpr double kG = 9.81;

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

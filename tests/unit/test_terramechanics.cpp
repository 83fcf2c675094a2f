// terramechanics: against numbers from outside the code (Wong's table, MODEL.md's check
// values, Bekker's law in closed form) and the seed's qualitative rules.

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "furrow/terramechanics/sinkage.h"
#include "furrow/terramechanics/soil.h"
#include "test_support.h"

namespace furrow::terra {
namespace {

using test::kG;

SoilParams seed(const char* name) {
  auto s = seed_soil(name);
  EXPECT_TRUE(s) << name;
  return *s;
}

TEST(Soils, WongsTableInSiUnits) {
  EXPECT_EQ(wong_soils().size(), 10u);
  const auto sand = wong_soil("dry sand");
  ASSERT_TRUE(sand);
  EXPECT_DOUBLE_EQ(sand->n, 1.1);
  EXPECT_DOUBLE_EQ(sand->k_c_n, 990.0);
  EXPECT_DOUBLE_EQ(sand->k_phi_n, 1528430.0);
  EXPECT_DOUBLE_EQ(sand->cohesion_pa, 1040.0);
  EXPECT_NEAR(sand->friction_angle_rad, 28.0 * std::numbers::pi / 180.0, 1e-12);
  const auto lete = wong_soil("LETE sand");
  ASSERT_TRUE(lete);
  EXPECT_DOUBLE_EQ(lete->k_phi_n, 5301000.0);
  for (const auto& s : wong_soils()) EXPECT_GE(s.k_elastic_pa_per_m, s.k_phi_n) << s.name;  // MODEL 1.6
  EXPECT_FALSE(wong_soil("moon dust"));
  EXPECT_EQ(seed_soils().size(), 4u);
  EXPECT_DOUBLE_EQ(seed("grass").nu, 1);
  EXPECT_DOUBLE_EQ(seed("mud").nu, 3);
  EXPECT_DOUBLE_EQ(seed("sand").nu, 6);
  EXPECT_GT(seed("snow").compaction, 0.9);
  // MODEL.md 1.5.1: silt of the seed soils; mud is wet; snow throws spray, no silt.
  ASSERT_TRUE(seed("sand").dust && seed("grass").dust && seed("mud").dust && seed("snow").dust);
  EXPECT_DOUBLE_EQ(seed("sand").dust->silt_percent, 4);
  EXPECT_DOUBLE_EQ(seed("grass").dust->silt_percent, 10);
  EXPECT_DOUBLE_EQ(seed("grass").dust->released_fraction, 0.1);
  EXPECT_TRUE(seed("mud").dust->wet);
  EXPECT_DOUBLE_EQ(seed("snow").dust->silt_percent, 0);
  EXPECT_GT(seed("snow").dust->spray_g_per_vkm, 0);
  EXPECT_FALSE(wong_soil("heavy clay, 25 % moisture")->dust);
}

// MODEL.md 1.6: "a 0.3 m wide patch at 100 kPa sinks about 2.0 cm in grass, 2.5 cm in mud,
// 8.4 cm in sand and 63 cm in snow by the Bekker equation alone".
TEST(Bekker, MatchesTheModelsCheckValues) {
  struct Case { const char* soil; double sinkage_m, tolerance_m; };
  for (const Case c : {Case{"grass", 0.020, 0.0005}, Case{"mud", 0.025, 0.0005}, Case{"sand", 0.084, 0.0005},
                       Case{"snow", 0.63, 0.005}})
    EXPECT_NEAR(bekker_sinkage_m(seed(c.soil), 100e3, 0.3), c.sinkage_m, c.tolerance_m) << c.soil;
}

TEST(Bekker, PressureAndSinkageAreInverse) {
  for (const auto& s : wong_soils())
    for (double p : {1e3, 3e4, 2e5}) {
      const double z = bekker_sinkage_m(s, p, 0.25);
      EXPECT_NEAR(bekker_pressure_pa(s, z, 0.25), p, 1e-9 * p) << s.name;
    }
  EXPECT_DOUBLE_EQ(bekker_sinkage_m(seed("sand"), 0, 0.3), 0);
}

TEST(RigidWheel, SeedOrderingGrassMudSandSnow) {
  const WheelLoad w{500 * kG, 0.3, 0.5, 2.0};
  double last = 0;
  for (const char* name : {"grass", "mud", "sand", "snow"}) {
    auto c = rigid_wheel_contact(seed(name), w);
    ASSERT_TRUE(c) << name << ": " << c.error().message;
    EXPECT_GT(c->sinkage_m, last) << name;
    last = c->sinkage_m;
    // The solution satisfies both the contact geometry and Bekker's law.
    EXPECT_NEAR(c->half_length_m, std::sqrt(2 * w.radius_m * c->sinkage_m), 1e-12);
    EXPECT_NEAR(c->pressure_pa, bekker_pressure_pa(seed(name), c->sinkage_m, w.width_m), 1e-6 * c->pressure_pa) << name;
  }
}

TEST(RigidWheel, MonotonicInLoadAndLessForWiderTires) {
  const SoilParams sand = seed("sand");
  double last = 0;
  for (double kg : {100.0, 250.0, 500.0, 1000.0, 2000.0}) {
    auto c = rigid_wheel_contact(sand, {kg * kG, 0.3, 0.5, 0});
    ASSERT_TRUE(c);
    EXPECT_GT(c->sinkage_m, last) << kg;
    last = c->sinkage_m;
  }
  last = 1e9;
  for (double b : {0.15, 0.2, 0.3, 0.4, 0.6}) {
    auto c = rigid_wheel_contact(sand, {500 * kG, b, 0.5, 0});
    ASSERT_TRUE(c);
    EXPECT_LT(c->sinkage_m, last) << b;
    last = c->sinkage_m;
  }
}

TEST(RigidWheel, RefusesBadInputAndSoilThatCannotCarryTheWheel) {
  EXPECT_FALSE(rigid_wheel_contact(seed("sand"), {0, 0.3, 0.5, 0}));
  EXPECT_FALSE(rigid_wheel_contact(seed("sand"), {1000, -0.3, 0.5, 0}));
  EXPECT_FALSE(rigid_wheel_contact(seed("sand"), {1000, 0.3, std::nan(""), 0}));
  auto sunk = rigid_wheel_contact(seed("snow"), {50000 * kG, 0.1, 0.3, 0});
  ASSERT_FALSE(sunk);
  EXPECT_NE(sunk.error().message.find("radius"), std::string::npos);
}

TEST(MultiPass, EachPassAddsLessAndNeverANegativeAmount) {
  for (const auto& soil : seed_soils()) {
    GroundState g;
    double last_added = 1e9;
    double z1 = 0;
    for (int k = 1; k <= 6; ++k) {
      const PassResult r = apply_pass(soil, 80e3, 0.3, g);
      if (k == 1) z1 = r.depth_m;
      EXPECT_GT(r.added_m, 0) << soil.name << " pass " << k;
      EXPECT_LT(r.added_m, last_added) << soil.name << " pass " << k;
      EXPECT_NEAR(r.depth_m, z1 * std::pow(k, soil.multipass_alpha), 1e-12) << soil.name;
      last_added = r.added_m;
    }
    EXPECT_NEAR(z1, bekker_sinkage_m(soil, 80e3, 0.3), 1e-12);
  }
}

TEST(MultiPass, ALighterPassIsElasticAndAHeavierOneIsPlastic) {
  const SoilParams mud = seed("mud");
  GroundState g;
  const double first = apply_pass(mud, 100e3, 0.3, g).depth_m;
  const PassResult light = apply_pass(mud, 30e3, 0.3, g);
  EXPECT_GE(light.added_m, 0);
  EXPECT_LT(light.added_m, 0.25 * first);  // only the multi-pass creep
  EXPECT_NEAR(light.elastic_m, 30e3 / mud.k_elastic_pa_per_m, 1e-15);
  const PassResult heavy = apply_pass(mud, 250e3, 0.3, g);
  EXPECT_GT(heavy.depth_m, bekker_sinkage_m(mud, 250e3, 0.3));  // beyond the virgin curve: plastic, plus creep
}

TEST(Froehlich, DeepestUnderTheCentreAndMoreConcentratedForLargerNu) {
  const std::vector<double> y = {0.0, 0.05, 0.1, 0.14, 0.2};
  auto profile = [&](const char* name) {
    auto c = rigid_wheel_contact(seed(name), {500 * kG, 0.3, 0.5, 0});
    return froehlich_profile(seed(name), *c, 0.3, y);
  };
  const auto grass = profile("grass"), sand = profile("sand");
  EXPECT_DOUBLE_EQ(grass[0], 1.0);
  EXPECT_DOUBLE_EQ(sand[0], 1.0);
  for (std::size_t k = 1; k < 4; ++k) {
    EXPECT_LT(grass[k], grass[k - 1]);
    EXPECT_LT(sand[k], sand[k - 1]);
    EXPECT_LT(sand[k], grass[k]) << "nu = 6 must fall off faster than nu = 1";
  }
  EXPECT_DOUBLE_EQ(grass[4], 0.0);  // outside the tire
}

TEST(Rims, VolumeFollowsCompactionAreaAndSpeed) {
  const SoilParams sand = seed("sand"), snow = seed("snow");
  Contact ref;
  RimParams p;
  ref.area_m2 = p.reference_area_m2;
  const double rut = 0.01;  // [m^2] cross-section
  // At the reference area and at rest: V_rim = (1 - compaction) V_rut (MODEL.md 1.4).
  const RimResult still = rims(sand, ref, rut, 0.3, 0.0, p);
  EXPECT_NEAR(still.rim_area_m2, (1 - sand.compaction) * rut, 1e-15);
  EXPECT_DOUBLE_EQ(still.refill_area_m2, 0);
  EXPECT_LT(rims(snow, ref, rut, 0.3, 0.0, p).rim_area_m2, 0.1 * still.rim_area_m2);  // snow compacts
  // Smaller contact area: larger rim. Faster: smaller rim, the difference refills the rut.
  Contact small = ref;
  small.area_m2 = ref.area_m2 / 4;
  EXPECT_GT(rims(sand, small, rut, 0.3, 0.0, p).rim_area_m2, still.rim_area_m2);
  const RimResult fast = rims(sand, ref, rut, 0.3, 15.0, p);
  EXPECT_LT(fast.rim_area_m2, still.rim_area_m2);
  EXPECT_GT(fast.refill_area_m2, 0);
  EXPECT_NEAR(fast.rim_area_m2 + fast.refill_area_m2, still.rim_area_m2, 1e-15);  // volume is conserved
  // The profile meets the surface at zero height at both ends, and holds the rim's area.
  EXPECT_DOUBLE_EQ(rim_height_at(still, 0), 0);
  EXPECT_DOUBLE_EQ(rim_height_at(still, still.rim_width_m), 0);
  double area = 0;
  constexpr int kSteps = 2000;
  for (int k = 0; k < kSteps; ++k) area += rim_height_at(still, (k + 0.5) * still.rim_width_m / kSteps) * still.rim_width_m / kSteps;
  EXPECT_NEAR(2 * area, still.rim_area_m2, 1e-6 * still.rim_area_m2);
}

TEST(Krotkov, SeedDepthModelOrderingAndHooke) {
  double last = 0;
  for (const char* name : {"grass", "mud", "sand", "snow"}) {
    const double x = krotkov_depth_m(seed(name), 5000);
    EXPECT_GT(x, last) << name;
    last = x;
  }
  const SoilParams g = seed("grass");  // n = 1: Hooke's law
  EXPECT_NEAR(krotkov_depth_m(g, 2000), 2 * krotkov_depth_m(g, 1000), 1e-15);
  EXPECT_DOUBLE_EQ(krotkov_depth_m(g, 0), 0);
}

}  // namespace
}  // namespace furrow::terra

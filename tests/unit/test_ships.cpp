// furrow::ships: hulls checked as closed single shells, and hydrostatics by clipping against the
// numbers of MODEL.md 4 and 3.4: the box barge (V, A_wp, KB, BM, draft, heave period), its GZ
// against the wall-sided formula up to deck-edge immersion, trim from an offset LCG, the IMO
// criteria, and the errors a user meets.

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "furrow/mesh/mesh_io.h"
#include "furrow/ships/hydrostatics.h"
#include "test_support.h"

namespace furrow::ships {
namespace {

constexpr double kDeg = std::numbers::pi / 180;

Hull barge(double depth = 10) {
  auto h = make_hull(box_mesh(100, 20, depth));
  EXPECT_TRUE(h) << (h ? "" : h.error().message);
  return *h;
}

TEST(Hull, BoxIsClosedAndKeelDown) {
  const Hull h = barge();
  EXPECT_DOUBLE_EQ(h.length_m, 100);
  EXPECT_DOUBLE_EQ(h.beam_m, 20);
  EXPECT_DOUBLE_EQ(h.depth_m, 10);
  EXPECT_NEAR(h.volume_m3, 20000, 1e-9);
}

TEST(Hull, RefusesOpenFlippedSeveralShellsAndEmpty) {
  mesh::TriMesh open = box_mesh(10, 4, 3);
  open.triangles.pop_back();
  auto a = make_hull(open);
  ASSERT_FALSE(a);
  EXPECT_NE(a.error().message.find("open"), std::string::npos) << a.error().message;
  mesh::TriMesh flipped = box_mesh(10, 4, 3);
  std::swap(flipped.triangles[3][0], flipped.triangles[3][1]);
  auto b = make_hull(flipped);
  ASSERT_FALSE(b);
  EXPECT_NE(b.error().message.find("oriented"), std::string::npos) << b.error().message;
  mesh::TriMesh inside_out = box_mesh(10, 4, 3);
  for (auto& t : inside_out.triangles) std::swap(t[0], t[1]);
  auto c = make_hull(inside_out);
  ASSERT_FALSE(c);
  EXPECT_NE(c.error().message.find("inside out"), std::string::npos) << c.error().message;
  mesh::TriMesh two = box_mesh(10, 4, 3), second = box_mesh(10, 4, 3);
  const auto base = static_cast<std::uint32_t>(two.vertices.size());
  for (auto v : second.vertices) two.vertices.push_back({v.x + 50, v.y, v.z});
  for (auto t : second.triangles) two.triangles.push_back({t[0] + base, t[1] + base, t[2] + base});
  auto d = make_hull(two);
  ASSERT_FALSE(d);
  EXPECT_NE(d.error().message.find("shells"), std::string::npos) << d.error().message;
  EXPECT_FALSE(make_hull(mesh::TriMesh{}));
}

// MODEL.md 4: 100 x 20 m, 5 m draft: V 10,000 m^3, A_wp 2000 m^2, KB 2.5 m, BM = B^2 / 12T =
// 6.667 m; with A_33 = m the heave period is about 6.34 s.
TEST(Hydrostatics, BoxBargeMatchesTheModelsNumbers) {
  const Hull h = barge();
  auto r = hydrostatics(h, {.mass_kg = 10000 * kSeawaterDensity, .kg_m = 4.0});
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_NEAR(r->volume_m3, 10000, 1e-6);
  EXPECT_NEAR(r->waterplane_area_m2, 2000, 1e-6);
  EXPECT_NEAR(r->draft_m, 5, 1e-9);
  EXPECT_NEAR(r->trim_deg, 0, 1e-9);
  EXPECT_NEAR(r->kb_m, 2.5, 1e-9);
  EXPECT_NEAR(r->bm_m, 400.0 / 60, 1e-9);
  EXPECT_NEAR(r->bm_l_m, 100.0 * 100 / 60, 1e-6);
  EXPECT_NEAR(r->gm_m, 2.5 + 400.0 / 60 - 4, 1e-9);
  EXPECT_NEAR(r->heave_period_s, 6.34, 0.01);
  EXPECT_NEAR(r->lcb_m, 0, 1e-9);
}

// MODEL.md 3.4: a wall-sided hull has GZ = sin(phi) (GM + BM tan^2(phi) / 2) until the deck edge
// immerses (here at atan(5 / 10) = 26.6 degrees).
TEST(Hydrostatics, BargeGzFollowsTheWallSidedFormulaToDeckEdgeImmersion) {
  const Hull h = barge();
  auto r = hydrostatics(h, {.mass_kg = 10000 * kSeawaterDensity, .kg_m = 4.0});
  ASSERT_TRUE(r);
  ASSERT_EQ(r->gz.size(), 91u);
  for (int d = 0; d <= 26; ++d) {
    const double expected = wall_sided_gz(d * kDeg, r->gm_m, r->bm_m);
    EXPECT_NEAR(r->gz[static_cast<std::size_t>(d)].second, expected, 1e-6) << d << " degrees";
  }
  // Past the deck edge the barge loses what the formula promises.
  EXPECT_LT(r->gz[40].second, wall_sided_gz(40 * kDeg, r->gm_m, r->bm_m));
  EXPECT_GT(r->avs_deg, 40);
  EXPECT_LT(r->avs_deg, 180);
}

TEST(Hydrostatics, AnLcgAftOfTheBuoyancyTrimsByTheStern) {
  const Hull h = barge();
  auto r = hydrostatics(h, {.mass_kg = 10000 * kSeawaterDensity, .kg_m = 4.0, .lcg_m = -2.0});
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_GT(r->trim_deg, 0);
  // B under G: B - G along the trimmed plane's normal, so B lies aft of G by (KG - KB) tan(trim).
  EXPECT_NEAR(r->lcb_m, -2.0 + (r->kb_m - 4.0) * std::tan(r->trim_deg * kDeg), 1e-6);
  EXPECT_NEAR(r->volume_m3, 10000, 1e-6);
  // Small-angle check: trim moment = W (LCG - LCB0) = rho g V GM_L tan(theta).
  const double tan_expected = 2.0 / r->gm_l_m;
  EXPECT_NEAR(std::tan(r->trim_deg * kDeg), tan_expected, 0.05 * tan_expected);
}

TEST(Hydrostatics, ImoCriteriaPassAStiffBargeAndFailATenderOne) {
  const Hull h = barge(12);
  auto stiff = hydrostatics(h, {.mass_kg = 10000 * kSeawaterDensity, .kg_m = 5.0});
  ASSERT_TRUE(stiff);
  EXPECT_TRUE(stiff->imo.pass);
  EXPECT_GE(stiff->imo.area_0_30_m_rad, 0.055);
  auto tender = hydrostatics(h, {.mass_kg = 10000 * kSeawaterDensity, .kg_m = 9.1});  // GM 0.07 m
  ASSERT_TRUE(tender);
  EXPECT_LT(tender->gm_m, 0.15);
  EXPECT_FALSE(tender->imo.pass);
}

TEST(Hydrostatics, SaysWhatIsWrongWithTheLoad) {
  const Hull h = barge();
  auto sink = hydrostatics(h, {.mass_kg = 30000 * kSeawaterDensity, .kg_m = 4.0});
  ASSERT_FALSE(sink);
  EXPECT_NE(sink.error().message.find("cannot float"), std::string::npos) << sink.error().message;
  auto unstable = hydrostatics(h, {.mass_kg = 10000 * kSeawaterDensity, .kg_m = 12.0});
  ASSERT_FALSE(unstable);
  EXPECT_NE(unstable.error().message.find("GM = -"), std::string::npos) << unstable.error().message;
  EXPECT_FALSE(hydrostatics(h, {.mass_kg = -1, .kg_m = 4}));
  EXPECT_FALSE(hydrostatics(h, {.mass_kg = 1e6, .kg_m = 4, .lcg_m = 80.0}));
}

// A ship-shaped hull: the Wigley hull's volume is (4/9) L B T (block coefficient 4/9) below its
// design draft; its waterplane (2/3) L B.
TEST(Hydrostatics, WigleyHullHasItsBlockAndWaterplaneCoefficients) {
  auto h = make_hull(wigley_mesh(100, 10, 6.25, 10, 80, 24));
  ASSERT_TRUE(h) << h.error().message;
  const double v = 4.0 / 9 * 100 * 10 * 6.25;
  auto r = hydrostatics(*h, {.mass_kg = v * kSeawaterDensity, .kg_m = 3.0});
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_NEAR(r->draft_m, 6.25, 0.05);
  EXPECT_NEAR(r->waterplane_area_m2, 2.0 / 3 * 100 * 10, 0.01 * 2.0 / 3 * 1000);
  EXPECT_NEAR(r->trim_deg, 0, 1e-6);
  EXPECT_GT(r->gm_m, 0);
  EXPECT_EQ(r->gz.size(), 91u);
  EXPECT_GT(r->gz_max_m, 0);
}

TEST(Hull, ReadsThroughAssimpAndTurnsAYUpMesh) {
  test::TempDir dir;
  // The barge written y up (as glTF holds it): turned back by 90 degrees about x.
  mesh::TriMesh yup = box_mesh(100, 20, 10);
  for (auto& v : yup.vertices) v = {v.x, v.z, -v.y};
  const std::string path = (dir / "barge.obj").string();
  ASSERT_TRUE(mesh::write_mesh(yup, path));
  auto h = load_hull(path, {.rotate_deg = {90, 0, 0}});
  ASSERT_TRUE(h) << h.error().message;
  EXPECT_NEAR(h->beam_m, 20, 1e-4);
  EXPECT_NEAR(h->depth_m, 10, 1e-4);
  EXPECT_FALSE(load_hull((dir / "missing.obj").string()));
}

}  // namespace
}  // namespace furrow::ships

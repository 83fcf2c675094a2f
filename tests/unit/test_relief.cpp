// The relief layer's values from patches (tracks::rasterise_ruts) and its pyramid step
// (tracks::reduce_relief): coverage as the union of the ruts' floors, mass kept level to level.
#include <gtest/gtest.h>

#include <cmath>
#include <map>

#include "furrow/tracks/relief.h"

namespace furrow::tracks {
namespace {

// A straight rut along x from x0 to x1, centred on y, quad width w (rims of `rim` each side).
TrackPatch rut(double x0, double x1, double y, double w, double depth, double rim = 0.2) {
  TrackPatch p;
  p.quad.corners = {Point2{x0, y + w / 2}, Point2{x0, y - w / 2}, Point2{x1, y - w / 2}, Point2{x1, y + w / 2}};
  p.depth_m = depth;
  p.rim_fraction = rim;
  return p;
}

std::map<std::pair<std::int64_t, std::int64_t>, ReliefValue> by_sample(const std::vector<ReliefSample>& s) {
  std::map<std::pair<std::int64_t, std::int64_t>, ReliefValue> m;
  for (const auto& x : s) m[{x.i, x.j}] = x.value;
  return m;
}

double area_of(const std::vector<ReliefSample>& s, double cell) {
  double a = 0;
  for (const auto& x : s) a += x.value.coverage / 255.0 * cell * cell;
  return a;
}

TEST(Relief, CoverageIsTheFloorsShareOfTheCell) {
  // 0.5 m wide, rims 0.1 m each: a floor 0.3 m wide at y = 10, across 1 m cells.
  const auto s = rasterise_ruts(std::vector{rut(2, 8, 10, 0.5, 0.06, 0.2)}, 1.0, 1.0, 20, 20);
  const auto m = by_sample(s);
  ASSERT_TRUE(m.count({5, 10}));
  EXPECT_EQ(m.at({5, 10}).depth_mm, -60);
  EXPECT_NEAR(m.at({5, 10}).coverage, 0.3 * 255, 255.0 / 10);  // 20 x 20 jittered points a cell
  EXPECT_FALSE(m.count({5, 9}));
  EXPECT_FALSE(m.count({5, 11}));
  EXPECT_NEAR(area_of(s, 1.0), 0.3 * 6, 0.1);
  // The rims are not rut: with the narrowest rims the mesh has (2 % each) the floor is nearly the
  // quad's whole width.
  const auto bare = by_sample(rasterise_ruts(std::vector{rut(2, 8, 10, 0.5, 0.06, 0.0)}, 1.0, 1.0, 20, 20));
  EXPECT_NEAR(bare.at({5, 10}).coverage, 0.96 * 0.5 * 255, 255.0 / 10);
}

TEST(Relief, RutsOverlappingCountOnce) {
  // A rear wheel in the front wheel's rut, and a second pass a little deeper: the union.
  const auto one = rasterise_ruts(std::vector{rut(2, 8, 10, 0.5, 0.06)}, 1.0, 1.0, 20, 20);
  const auto two = rasterise_ruts(std::vector{rut(2, 8, 10, 0.5, 0.06), rut(2, 8, 10, 0.5, 0.09)}, 1.0, 1.0, 20, 20);
  ASSERT_EQ(one.size(), two.size());
  for (std::size_t k = 0; k < one.size(); ++k) {
    EXPECT_EQ(one[k].value.coverage, two[k].value.coverage);
    EXPECT_EQ(two[k].value.depth_mm, -90);
  }
  // Side by side they add.
  const auto wide = rasterise_ruts(std::vector{rut(2, 8, 10.0, 0.5, 0.06), rut(2, 8, 10.3, 0.5, 0.06)}, 1.0, 1.0, 20, 20);
  EXPECT_NEAR(area_of(wide, 1.0), 2 * 0.3 * 6, 0.15);
}

TEST(Relief, NarrowRutOnACoarseGridStillLowersIt) {
  // A 30 m DEM: the floor covers 1 % of a cell, and its centre line lowers the samples it passes.
  const auto s = rasterise_ruts(std::vector{rut(100, 400, 300, 0.5, 0.05)}, 30.0, 30.0, 40, 40);
  ASSERT_FALSE(s.empty());
  for (const auto& x : s) {
    EXPECT_EQ(x.j, 10);
    EXPECT_EQ(x.value.depth_mm, -50);
    EXPECT_LE(x.value.coverage, 10);
  }
  // One jittered point in each 0.94 m sub-cell: about a third of a row's points fall in the 0.3 m
  // floor, so the area comes out right to the sampling's noise.
  EXPECT_NEAR(area_of(s, 30.0), 0.3 * 300, 0.3 * 300 * 0.3);
}

TEST(Relief, BadPatchesLowerNothing) {
  EXPECT_TRUE(rasterise_ruts(std::vector{rut(2, 8, 10, 0.5, 0.0)}, 1, 1, 20, 20).empty());
  EXPECT_TRUE(rasterise_ruts(std::vector{rut(2, 8, 10, 0.5, NAN)}, 1, 1, 20, 20).empty());
  EXPECT_TRUE(rasterise_ruts(std::vector{rut(NAN, 8, 10, 0.5, 0.1)}, 1, 1, 20, 20).empty());
  EXPECT_TRUE(rasterise_ruts(std::vector{rut(50, 60, 50, 0.5, 0.1)}, 1, 1, 20, 20).empty());  // outside the grid
  EXPECT_TRUE(rasterise_ruts(std::vector{rut(2, 8, 10, 0.5, 0.1)}, 0, 1, 20, 20).empty());
  EXPECT_TRUE(rasterise_ruts(std::vector{rut(2, 8, 10, 0.5, 0.1)}, INFINITY, 1, 20, 20).empty());
  EXPECT_TRUE(rasterise_ruts(std::vector{rut(2, 8, 10, 0.5, 1e300)}, 1, 1, 20, 20).size() > 0);  // as deep as a tile stores
  EXPECT_TRUE(rasterise_ruts(std::vector{rut(-1e300, 1e300, 10, 0.5, 0.1)}, 1, 1, 20, 20).empty());  // absurd: no cast overflows
  EXPECT_TRUE(rasterise_ruts(std::vector{rut(2, 800, 10, 0.5, 0.1)}, 1, 1, 2000, 20).empty());     // 798 samples across
  // Partly outside: only the samples inside.
  for (const auto& x : rasterise_ruts(std::vector{rut(-5, 5, 10, 0.5, 0.1)}, 1, 1, 20, 20)) EXPECT_GE(x.i, 0);
}

// Rasterised and reduced twice (4 m samples): the ruts' floor area at every level.
TEST(Relief, PyramidKeepsTheFloorAreaOverLevels) {
  std::vector<TrackPatch> ruts;
  for (int k = 0; k < 40; ++k) {
    const double x = 10 + 0.5 * k, y = 20 + 0.07 * k;  // a slightly slanted pair
    ruts.push_back(rut(x, x + 0.5, y, 0.5, 0.05));
    ruts.push_back(rut(x, x + 0.5, y + 1.8, 0.5, 0.05));
  }
  std::map<std::pair<std::int64_t, std::int64_t>, ReliefValue> level = by_sample(rasterise_ruts(ruts, 1.0, 1.0, 64, 64));
  double cell = 1.0;
  for (int l = 0; l <= 2; ++l) {
    double area = 0;
    for (const auto& [ij, v] : level) area += v.coverage / 255.0 * cell * cell;
    EXPECT_NEAR(area, 2 * 0.3 * 20, 0.6) << "level " << l;
    std::map<std::pair<std::int64_t, std::int64_t>, ReliefValue> up;
    auto get = [&](std::int64_t i, std::int64_t j) {
      auto it = level.find({i, j});
      return it == level.end() ? ReliefValue{} : it->second;
    };
    for (std::int64_t j = 0; j < 32; ++j)
      for (std::int64_t i = 0; i < 32; ++i)
        if (auto v = reduce_relief(get, i, j); v.depth_mm < 0) up[{i, j}] = v;
    level = std::move(up);
    cell *= 2;
  }
}

TEST(Relief, PyramidStepIsATentThatKeepsTheMass) {
  std::map<std::pair<std::int64_t, std::int64_t>, ReliefValue> fine;
  fine[{10, 10}] = {-40, 255};  // on coarse sample (5, 5)
  fine[{11, 10}] = {-70, 128};  // between coarse samples 5 and 6 along x
  auto get = [&](std::int64_t i, std::int64_t j) {
    auto it = fine.find({i, j});
    return it == fine.end() ? ReliefValue{} : it->second;
  };
  const ReliefValue c55 = reduce_relief(get, 5, 5), c65 = reduce_relief(get, 6, 5), c75 = reduce_relief(get, 7, 5);
  EXPECT_EQ(c55.depth_mm, -70);
  EXPECT_EQ(c55.coverage, (4 * 255 + 2 * 128 + 8) / 16);  // the centre 4/16, a side 2/16
  EXPECT_EQ(c65.depth_mm, -70);
  EXPECT_EQ(c65.coverage, (2 * 128 + 8) / 16);
  EXPECT_EQ(c75, ReliefValue{});
  // Mass: a coarse cell is four fine cells.
  double coarse = 0;
  for (std::int64_t j = 3; j <= 7; ++j)
    for (std::int64_t i = 3; i <= 8; ++i) coarse += 4.0 * reduce_relief(get, i, j).coverage;
  EXPECT_NEAR(coarse, 255 + 128, 8);
}

}  // namespace
}  // namespace furrow::tracks

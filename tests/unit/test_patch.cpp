// tracks: the patch quad's fine mesh (rut, rims, tread) built from terramechanics.

#include <gtest/gtest.h>

#include <cmath>
#include <map>

#include "furrow/tracks/patch.h"
#include "test_support.h"

namespace furrow::tracks {
namespace {

using test::kG;

struct Rut {
  CrossSection section;
  double depth_m = 0;
};

Rut sand_rut() {
  const terra::SoilParams sand = *terra::seed_soil("sand");
  const double b = 0.3;
  auto contact = terra::rigid_wheel_contact(sand, {500 * kG, b, 0.5, 3.0});
  EXPECT_TRUE(contact);
  const double rut_area = 0.6 * contact->sinkage_m * b;
  const terra::RimResult rim = terra::rims(sand, *contact, rut_area, b, 3.0);
  return {make_cross_section(sand, *contact, b, contact->sinkage_m, rim), contact->sinkage_m};
}

PatchQuad rectangle(double x0, double y0, double width, double length) {
  // Travelling north: back-left, back-right, front-right, front-left.
  return {{Point2{x0, y0}, Point2{x0 + width, y0}, Point2{x0 + width, y0 + length}, Point2{x0, y0 + length}}};
}

TEST(CrossSectionTest, ZeroAtTheEdgesDeepestAtTheCentreRimsUp) {
  const Rut r = sand_rut();
  const CrossSection& s = r.section;
  ASSERT_GE(s.offset_m.size(), 10u);
  EXPECT_DOUBLE_EQ(s.displacement_m.front(), 0);
  EXPECT_DOUBLE_EQ(s.displacement_m.back(), 0);
  for (std::size_t k = 1; k < s.offset_m.size(); ++k) EXPECT_GT(s.offset_m[k], s.offset_m[k - 1]);
  const double deepest = *std::min_element(s.displacement_m.begin(), s.displacement_m.end());
  EXPECT_NEAR(deepest, -r.depth_m, 1e-12);
  EXPECT_GT(*std::max_element(s.displacement_m.begin(), s.displacement_m.end()), 0);  // the rims
  // No step anywhere: neighbouring samples differ by less than a quarter of the largest amplitude.
  double amplitude = 0;
  for (double d : s.displacement_m) amplitude = std::max(amplitude, std::abs(d));
  for (std::size_t k = 1; k < s.offset_m.size(); ++k)
    EXPECT_LT(std::abs(s.displacement_m[k] - s.displacement_m[k - 1]), 0.25 * amplitude) << k;
}

TEST(PatchTest, MeshCoversTheQuadCounterClockwiseWithItsBorderOnTheSurface) {
  const Rut r = sand_rut();
  const PatchQuad q = rectangle(10, 20, r.section.width_m(), 0.5);
  auto m = build_patch(q, r.section, {}, {});
  ASSERT_TRUE(m) << m.error().message;
  double area = 0;
  for (std::size_t t = 0; t < m->triangles.size(); t += 3) {
    const Point2 a = m->xy[m->triangles[t]], b = m->xy[m->triangles[t + 1]], c = m->xy[m->triangles[t + 2]];
    const double cr = (b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x);
    ASSERT_GT(cr, 0) << "triangle " << t / 3 << " is not counter-clockwise";
    area += cr / 2;
  }
  EXPECT_NEAR(area, signed_area(q), 1e-12);
  ASSERT_FALSE(m->border.empty());
  for (std::uint32_t v : m->border) EXPECT_DOUBLE_EQ(m->displacement_m[v], 0) << "border vertex " << v;
  const double deepest = *std::min_element(m->displacement_m.begin(), m->displacement_m.end());
  EXPECT_LT(deepest, -0.5 * r.depth_m);
  EXPECT_GE(deepest, -r.depth_m - 1e-12);
}

TEST(PatchTest, ChainedPatchesMatchAlongTheirSharedEdge) {
  const Rut r = sand_rut();
  const double w = r.section.width_m();
  PatchOptions first, second;
  first.taper_front = false;
  second.taper_back = false;
  second.distance_along_m = 0.5;
  const Tread tread = Tread::chevron(0.01);
  auto a = build_patch(rectangle(0, 0, w, 0.5), r.section, tread, first);
  // The next quad turns slightly: it shares the first one's front edge.
  const PatchQuad turned{{Point2{0, 0.5}, Point2{w, 0.5}, Point2{w + 0.05, 1.0}, Point2{0.05, 1.0}}};
  auto b = build_patch(turned, r.section, tread, second);
  ASSERT_TRUE(a && b);
  const std::size_t cols = r.section.offset_m.size();
  const std::size_t last_row = a->xy.size() - cols;
  for (std::size_t c = 0; c < cols; ++c) {
    EXPECT_NEAR(a->xy[last_row + c].x, b->xy[c].x, 1e-12);
    EXPECT_NEAR(a->xy[last_row + c].y, b->xy[c].y, 1e-12);
    EXPECT_NEAR(a->displacement_m[last_row + c], b->displacement_m[c], 1e-12) << c;
  }
}

TEST(PatchTest, TreadGroovesTheRutFloorOnly) {
  const Rut r = sand_rut();
  PatchOptions o;
  o.samples_along = 40;
  auto smooth = build_patch(rectangle(0, 0, r.section.width_m(), 0.6), r.section, {}, o);
  auto treaded = build_patch(rectangle(0, 0, r.section.width_m(), 0.6), r.section, Tread::chevron(0.012), o);
  ASSERT_TRUE(smooth && treaded);
  double min_smooth = 0, min_tread = 0;
  for (std::size_t k = 0; k < smooth->displacement_m.size(); ++k) {
    min_smooth = std::min(min_smooth, smooth->displacement_m[k]);
    min_tread = std::min(min_tread, treaded->displacement_m[k]);
    if (smooth->displacement_m[k] >= 0) {
      EXPECT_DOUBLE_EQ(treaded->displacement_m[k], smooth->displacement_m[k]) << "tread on a rim";
    }
  }
  EXPECT_LT(min_tread, min_smooth - 0.005);
}

// tread_at says where a point lies in the tread exactly as the displacement samples it: the
// field with the tread is the field without plus weight times the pattern there, at every point
// of a slanted, tapered quad; off the rut floor and outside the quad there is none.
TEST(PatchTest, TreadPointIsWhereTheDisplacementSamplesTheTread) {
  const Rut r = sand_rut();
  const double w = r.section.width_m();
  // Travelling north-east, 0.8 m long, starting 12.34 m along the path.
  const double c = std::cos(0.6), s = std::sin(0.6);
  auto at = [&](double across, double along) { return Point2{10 + across * s + along * c, 20 - across * c + along * s}; };
  PatchField with{{{at(0, 0), at(w, 0), at(w, 0.8), at(0, 0.8)}}, r.section, Tread::chevron(0.015), {}};
  with.options.distance_along_m = 12.34;
  PatchField without = with;
  without.tread = {};
  ASSERT_GT(signed_area(with.quad), 0);
  int on_floor = 0, off_floor = 0;
  for (int i = 0; i <= 40; ++i)
    for (int j = 0; j <= 60; ++j) {
      const Point2 p = at(w * (i + 0.37) / 41.0, 0.8 * (j + 0.41) / 61.0);
      TreadPoint tp;
      ASSERT_TRUE(with.tread_at(p, tp));
      if (tp.weight > 0) {
        ++on_floor;
        EXPECT_NEAR(with.at(p), without.at(p) + tp.weight * with.tread.at(tp.across, tp.along_m), 1e-12);
        EXPECT_NEAR(tp.depth_m, 0.015 * tp.weight, 1e-12);
        EXPECT_NEAR(tp.dir_x, c, 1e-9);
        EXPECT_NEAR(tp.dir_y, s, 1e-9);
        EXPECT_GE(tp.along_m, 12.34);
        EXPECT_LE(tp.along_m, 12.34 + 0.8 + 1e-9);
        EXPECT_GT(tp.width_m, 0.2 * w);
        EXPECT_LT(tp.width_m, w);
      } else {
        ++off_floor;
        EXPECT_NEAR(with.at(p), without.at(p), 1e-12) << "no tread where tread_at's weight is 0";
        EXPECT_EQ(tp.depth_m, 0);
        EXPECT_NEAR(tp.dir_x, c, 1e-9);  // the coordinates still there, for interpolation
      }
    }
  EXPECT_GT(on_floor, 1000);
  EXPECT_GT(off_floor, 100);  // the rims
  TreadPoint tp;
  EXPECT_FALSE(with.tread_at(at(-0.1, 0.4), tp));
  ASSERT_TRUE(without.tread_at(at(w / 2, 0.4), tp));
  EXPECT_EQ(tp.weight, 0);
}

TEST(PatchTest, RefusesBadQuadsAndSections) {
  const Rut r = sand_rut();
  const PatchQuad clockwise{{Point2{0, 0}, Point2{0, 1}, Point2{1, 1}, Point2{1, 0}}};
  EXPECT_FALSE(build_patch(clockwise, r.section, {}, {}));
  const PatchQuad dart{{Point2{0, 0}, Point2{1, 0}, Point2{0.2, 0.2}, Point2{0, 1}}};
  EXPECT_FALSE(is_convex_ccw(dart));
  EXPECT_FALSE(build_patch(dart, r.section, {}, {}));
  CrossSection open = r.section;
  open.displacement_m.back() = -0.01;
  EXPECT_FALSE(build_patch(rectangle(0, 0, 1, 1), open, {}, {}));
}

}  // namespace
}  // namespace furrow::tracks

// The stitcher: the seed's 20 [Q,T,P] cases and the degenerate contacts, each built on purpose;
// many quads (chains along a curve, crossings, a quad laid again, a quad inside one triangle);
// random quads by the thousand. Every result passes the height-field check (and CGAL's), covers
// the original area exactly, and leaves the terrain outside the quads where it was.

#include <gtest/gtest.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <numbers>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <tuple>

#include "furrow/tracks/mesh_check.h"
#include "furrow/tracks/stitch.h"
#include "mesh_support.h"

namespace furrow::tracks {
namespace {

#include "seed_cases.h"



// --- independent references ---------------------------------------------------------------

double poly_area(const std::vector<Point2>& p) {
  double a = 0;
  for (std::size_t i = 0; i < p.size(); ++i) a += p[i].x * p[(i + 1) % p.size()].y - p[(i + 1) % p.size()].x * p[i].y;
  return a / 2;
}

// Area of a union of convex polygons by vertical slabs: between consecutive x of all vertices
// and pairwise edge crossings, the union's length along a vertical line is linear in x.
double union_area(const std::vector<std::vector<Point2>>& polys) {
  std::vector<double> xs;
  std::vector<std::pair<Point2, Point2>> edges;
  for (const auto& p : polys)
    for (std::size_t i = 0; i < p.size(); ++i) {
      xs.push_back(p[i].x);
      edges.emplace_back(p[i], p[(i + 1) % p.size()]);
    }
  for (std::size_t i = 0; i < edges.size(); ++i)
    for (std::size_t j = i + 1; j < edges.size(); ++j) {
      const auto [a, b] = edges[i];
      const auto [c, d] = edges[j];
      const double den = (b.x - a.x) * (d.y - c.y) - (b.y - a.y) * (d.x - c.x);
      if (den == 0) continue;
      const double t = ((c.x - a.x) * (d.y - c.y) - (c.y - a.y) * (d.x - c.x)) / den;
      const double u = ((c.x - a.x) * (b.y - a.y) - (c.y - a.y) * (b.x - a.x)) / den;
      if (t > 0 && t < 1 && u > 0 && u < 1) xs.push_back(a.x + t * (b.x - a.x));
    }
  std::sort(xs.begin(), xs.end());
  double area = 0;
  for (std::size_t k = 0; k + 1 < xs.size(); ++k) {
    const double x0 = xs[k], x1 = xs[k + 1];
    if (x1 - x0 < 1e-15) continue;
    const double xm = 0.5 * (x0 + x1);
    std::vector<std::pair<double, double>> iv;
    for (const auto& p : polys) {
      double lo = 1e300, hi = -1e300;
      for (std::size_t i = 0; i < p.size(); ++i) {
        const Point2 a = p[i], b = p[(i + 1) % p.size()];
        if ((a.x - xm) * (b.x - xm) > 0 || a.x == b.x) continue;
        const double y = a.y + (xm - a.x) / (b.x - a.x) * (b.y - a.y);
        lo = std::min(lo, y), hi = std::max(hi, y);
      }
      if (hi > lo) iv.emplace_back(lo, hi);
    }
    std::sort(iv.begin(), iv.end());
    double len = 0, cur_lo = -1e300, cur_hi = -1e300;
    for (const auto& [lo, hi] : iv) {
      if (lo > cur_hi) {
        if (cur_hi > cur_lo) len += cur_hi - cur_lo;
        cur_lo = lo, cur_hi = hi;
      } else {
        cur_hi = std::max(cur_hi, hi);
      }
    }
    if (cur_hi > cur_lo) len += cur_hi - cur_lo;
    area += len * (x1 - x0);
  }
  return area;
}

bool inside_any(const std::vector<std::vector<Point2>>& polys, Point2 p, double tol) {
  for (const auto& q : polys) {
    bool in = true;
    for (std::size_t i = 0; i < q.size() && in; ++i) {
      const Point2 a = q[i], b = q[(i + 1) % q.size()];
      const double len = std::hypot(b.x - a.x, b.y - a.y);
      in = ((b.x - a.x) * (p.y - a.y) - (b.y - a.y) * (p.x - a.x)) / len > -tol;
    }
    if (in) return true;
  }
  return false;
}

// The terrain's height at p by brute force over its triangles.
double terrain_z(const TriMesh& m, Point2 p) {
  for (const auto& t : m.triangles) {
    const Vec3 &a = m.vertices[t[0]], &b = m.vertices[t[1]], &c = m.vertices[t[2]];
    const double det = (b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x);
    const double l1 = ((p.x - a.x) * (c.y - a.y) - (p.y - a.y) * (c.x - a.x)) / det;
    const double l2 = ((b.x - a.x) * (p.y - a.y) - (b.y - a.y) * (p.x - a.x)) / det;
    if (l1 >= -1e-9 && l2 >= -1e-9 && l1 + l2 <= 1 + 1e-9) return a.z + l1 * (b.z - a.z) + l2 * (c.z - a.z);
  }
  return std::nan("");
}

// --- meshes -------------------------------------------------------------------------------

// The seed's triangle (0,0) (10,0) (0,10) set in a square [-20, 30]^2, as triangle 0.
TriMesh case_mesh() {
  TriMesh m;
  m.vertices = {{0, 0, 1}, {10, 0, 2}, {0, 10, 3}, {-20, -20, 0}, {30, -20, 0.5}, {30, 30, 1.5}, {-20, 30, 1}};
  m.triangles = {{0, 1, 2}, {3, 4, 1}, {3, 1, 0}, {4, 5, 1}, {1, 5, 2}, {5, 6, 2}, {6, 0, 2}, {6, 3, 0}};
  return m;
}

using test::wavy_grid;

struct Checked {
  StitchResult r;
  bool float_ok = false;
  double patch_area = 0, remainder_area = 0;
};

// Stitches and checks everything the issue asks of a stitched mesh.
Checked stitch_and_check(const TriMesh& terrain, const std::vector<std::vector<Point2>>& polys, const std::vector<double>& depths,
                         const StitchOptions& opt = {}, bool allow_float_failure = false) {
  std::vector<PatchField> fields;
  fields.reserve(polys.size());
  std::vector<Patch> patches;
  for (std::size_t i = 0; i < polys.size(); ++i) {
    PatchQuad q;
    if (polys[i].size() == 4) std::copy(polys[i].begin(), polys[i].end(), q.corners.begin());
    fields.push_back(plain_rut_field(q, depths[i]));
  }
  for (std::size_t i = 0; i < polys.size(); ++i) patches.push_back({polys[i], polys[i].size() == 4 ? &fields[i] : nullptr});
  auto res = stitch(terrain, patches, opt);
  Checked c;
  EXPECT_TRUE(res.ok()) << (res.ok() ? "" : res.error().message);
  if (!res.ok()) return c;
  c.r = std::move(res.value());
  const auto border = border_edges(terrain);
  const MeshReport rep = check_height_field(c.r.mesh, border);
  EXPECT_TRUE(rep.ok) << rep.message;
  // It survives rounding to 32-bit floats (what assimp writes and the tracks layer stores).
  TriMesh rounded = c.r.mesh;
  for (Vec3& v : rounded.vertices) v = {static_cast<float>(v.x), static_cast<float>(v.y), static_cast<float>(v.z)};
  const MeshReport rep32 = check_height_field(rounded, border);
  c.float_ok = rep32.ok;
  if (!allow_float_failure) {
    EXPECT_TRUE(rep32.ok) << "as floats: " << rep32.message;
  }
  if (opt.max_edge_m >= 0.2 && c.r.mesh.triangles.size() < 60000) {
    const MeshReport cg = cgal_check(c.r.mesh, -1, border_edges(terrain).empty() ? 0 : 1);
    EXPECT_TRUE(cg.ok) << cg.message;
  }
  double terrain_area = 0;
  for (const auto& t : terrain.triangles) {
    const Vec3 &a = terrain.vertices[t[0]], &b = terrain.vertices[t[1]], &cc = terrain.vertices[t[2]];
    terrain_area += 0.5 * ((b.x - a.x) * (cc.y - a.y) - (b.y - a.y) * (cc.x - a.x));
  }
  const auto& m = c.r.mesh;
  for (std::size_t t = 0; t < m.triangles.size(); ++t) {
    const Vec3 &a = m.vertices[m.triangles[t][0]], &b = m.vertices[m.triangles[t][1]], &cc = m.vertices[m.triangles[t][2]];
    const double area = 0.5 * ((b.x - a.x) * (cc.y - a.y) - (b.y - a.y) * (cc.x - a.x));
    (c.r.is_patch[t] ? c.patch_area : c.remainder_area) += area;
  }
  const double scale = std::max(1.0, terrain_area);
  EXPECT_NEAR(c.patch_area + c.remainder_area, terrain_area, 1e-9 * scale);
  EXPECT_NEAR(c.patch_area, union_area(polys), 1e-7 * scale);
  // Outside the quads the terrain is where it was: remainder triangles lie outside every quad and
  // on the terrain surface.
  for (std::size_t t = 0; t < m.triangles.size(); ++t) {
    Point2 cen{0, 0};
    for (std::uint32_t v : m.triangles[t]) cen.x += m.vertices[v].x / 3, cen.y += m.vertices[v].y / 3;
    if (c.r.is_patch[t]) {
      EXPECT_TRUE(inside_any(polys, cen, 1e-6)) << "patch triangle " << t << " outside the quads";
    } else {
      EXPECT_FALSE(inside_any(polys, cen, -1e-9)) << "remainder triangle " << t << " inside a quad";
      for (std::uint32_t v : m.triangles[t]) {
        const Vec3& p = m.vertices[v];
        // Within what merging points closer than 2^-22 of the extent can move a vertex, times the slope.
        EXPECT_NEAR(p.z, terrain_z(terrain, {p.x, p.y}), 5e-5) << "terrain moved at vertex " << v;
      }
    }
  }
  return c;
}

std::vector<Point2> to_poly(const Quad& q) { return {q.begin(), q.end()}; }

// --- the seed's table ---------------------------------------------------------------------

const std::array<Point2, 3> kTri = {{{0, 0}, {10, 0}, {0, 10}}};

// The area of the triangle left outside the quad, by Sutherland-Hodgman in doubles.
double remainder_of_triangle(const Quad& q) {
  std::vector<Point2> poly(kTri.begin(), kTri.end());
  for (std::size_t e = 0; e < 4; ++e) {
    const Point2 a = q[e], b = q[(e + 1) % 4];
    std::vector<Point2> out;
    auto side = [&](Point2 p) { return (b.x - a.x) * (p.y - a.y) - (b.y - a.y) * (p.x - a.x); };
    for (std::size_t i = 0; i < poly.size(); ++i) {
      const Point2 p = poly[i], n = poly[(i + 1) % poly.size()];
      const double sp = side(p), sn = side(n);
      if (sp >= 0) out.push_back(p);
      if ((sp > 0 && sn < 0) || (sp < 0 && sn > 0)) {
        const double t = sp / (sp - sn);
        out.push_back({p.x + t * (n.x - p.x), p.y + t * (n.y - p.y)});
      }
    }
    poly = out;
  }
  return 50 - (poly.size() >= 3 ? poly_area(poly) : 0.0);
}

class SeedCase : public ::testing::TestWithParam<CaseRow> {};

TEST_P(SeedCase, ClassifiesAndStitches) {
  const CaseRow& row = GetParam();
  const QtpCase c = classify(kTri, row.quad);
  EXPECT_EQ(c.name(), row.name);
  EXPECT_FALSE(c.degenerate);
  const TriMesh terrain = case_mesh();
  Checked r = stitch_and_check(terrain, {to_poly(row.quad)}, {0.05}, {0.5, false});
  // What is left of the seed's triangle: the remainder triangles inside it.
  double inside = 0;
  const auto& m = r.r.mesh;
  for (std::size_t t = 0; t < m.triangles.size(); ++t) {
    if (r.r.is_patch[t]) continue;
    Point2 cen{0, 0};
    for (std::uint32_t v : m.triangles[t]) cen.x += m.vertices[v].x / 3, cen.y += m.vertices[v].y / 3;
    if (cen.x > 0 && cen.y > 0 && cen.x + cen.y < 10) {
      const Vec3 &a = m.vertices[m.triangles[t][0]], &b = m.vertices[m.triangles[t][1]], &cc = m.vertices[m.triangles[t][2]];
      inside += 0.5 * ((b.x - a.x) * (cc.y - a.y) - (b.y - a.y) * (cc.x - a.x));
    }
  }
  EXPECT_NEAR(inside, remainder_of_triangle(row.quad), 1e-9) << row.name;
}

// The geometry shader's algorithm on the CPU: the same case and the same area as the stitcher.
TEST_P(SeedCase, SingleQuadCutAgrees) {
  const CaseRow& row = GetParam();
  const std::array<Vec3, 3> tri = {Vec3{0, 0, 1}, Vec3{10, 0, 2}, Vec3{0, 10, 3}};
  const QuadCut cut = cut_triangle_by_quad(tri, row.quad);
  EXPECT_EQ(cut.qtp.name(), row.name);
  double area = 0;
  for (const auto& t : cut.remainder) {
    const double a = 0.5 * ((t[1].x - t[0].x) * (t[2].y - t[0].y) - (t[1].y - t[0].y) * (t[2].x - t[0].x));
    EXPECT_GT(a, 0) << row.name;
    area += a;
    for (const Vec3& v : t) EXPECT_NEAR(v.z, 1 + 0.1 * v.x + 0.2 * v.y, 1e-9);
  }
  EXPECT_NEAR(area, remainder_of_triangle(row.quad), 1e-9) << row.name;
}

INSTANTIATE_TEST_SUITE_P(Table, SeedCase, ::testing::ValuesIn(kCases), [](const auto& param_info) {
  std::string n = param_info.param.name;
  std::string s;
  for (char ch : n)
    if (std::isalnum(static_cast<unsigned char>(ch))) s += ch;
  return "Q" + s;
});

TEST(Stitch, TableCoversEverySeedCase) {
  std::vector<std::string> names;
  for (const auto& row : kCases) names.emplace_back(row.name);
  for (const char* n : seed_case_names()) EXPECT_NE(std::find(names.begin(), names.end(), n), names.end()) << n;
  EXPECT_EQ(seed_case_names().size(), 20u);
}

// --- degenerate contacts ------------------------------------------------------------------

struct DegenerateRow {
  const char* what;
  Quad quad;
};

const DegenerateRow kDegenerate[] = {
    {"quad corner on a triangle edge", {{{4, 0}, {7, -3}, {9, 1}, {6, 3}}}},
    {"triangle corner on a quad edge", {{{8, -2}, {12, -2}, {12, 2}, {8, 2}}}},
    {"shared corner", {{{0, 0}, {3, 1}, {2, 4}, {-1, 2}}}},
    {"quad corner on the triangle's corner, edges along both legs", {{{0, 0}, {4, 0}, {4, 4}, {0, 4}}}},
    {"collinear overlapping edges", {{{2, 0}, {6, 0}, {6, 3}, {2, 3}}}},
    {"collinear edge beyond the triangle", {{{-3, 0}, {13, 0}, {13, -4}, {-3, -4}}}},
    {"quad edge along the hypotenuse", {{{10, 0}, {14, 0}, {4, 10}, {0, 10}}}},
    {"quad edge through a corner", {{{-2, 2}, {2, -2}, {6, 2}, {2, 6}}}},
    {"quad covering the triangle, sharing an edge", {{{0, 0}, {10, 0}, {10, 10}, {0, 10}}}},
    {"quad corner on the hypotenuse, inside", {{{5, 5}, {3, 4}, {2, 2}, {4, 2}}}},
    {"all four corners on the triangle's edges", {{{2, 0}, {8, 2}, {4, 6}, {0, 3}}}},
    {"quad touching the triangle at a corner only", {{{10, 0}, {14, -3}, {16, 0}, {13, 2}}}},
    {"quad touching an edge from outside", {{{3, -3}, {7, -3}, {7, 0}, {3, 0}}}},
};

class Degenerate : public ::testing::TestWithParam<DegenerateRow> {};

TEST_P(Degenerate, GivesAValidMesh) {
  const DegenerateRow& row = GetParam();
  Quad q = row.quad;
  // Counter-clockwise whatever the table says.
  if (poly_area(to_poly(q)) < 0) std::reverse(q.begin(), q.end());
  EXPECT_TRUE(classify(kTri, q).degenerate) << row.what;
  stitch_and_check(case_mesh(), {to_poly(q)}, {0.05}, {0.5, false});
}

INSTANTIATE_TEST_SUITE_P(Table, Degenerate, ::testing::ValuesIn(kDegenerate), [](const auto& param_info) {
  std::string s;
  for (const char* p = param_info.param.what; *p; ++p)
    if (std::isalnum(static_cast<unsigned char>(*p))) s += *p;
  return s;
});

// --- many quads ---------------------------------------------------------------------------

// A chain of quads along a path: consecutive quads share their edge exactly.
std::vector<std::vector<Point2>> chain(const std::vector<Point2>& path, double width) {
  std::vector<std::pair<Point2, Point2>> ends;  // left, right at each path point
  for (std::size_t i = 0; i < path.size(); ++i) {
    const Point2 a = path[i == 0 ? 0 : i - 1], b = path[i + 1 < path.size() ? i + 1 : i];
    const double dx = b.x - a.x, dy = b.y - a.y, l = std::hypot(dx, dy);
    const Point2 n{-dy / l * width / 2, dx / l * width / 2};
    ends.push_back({{path[i].x + n.x, path[i].y + n.y}, {path[i].x - n.x, path[i].y - n.y}});
  }
  std::vector<std::vector<Point2>> q;
  for (std::size_t i = 0; i + 1 < path.size(); ++i)
    q.push_back({ends[i].first, ends[i].second, ends[i + 1].second, ends[i + 1].first});
  for (auto& p : q) {
    // back-left, back-right, front-right, front-left is clockwise for a left normal: fix the order.
    if (poly_area(p) < 0) std::reverse(p.begin(), p.end());
  }
  return q;
}

std::vector<Point2> arc(Point2 c, double r, double a0, double a1, double step) {
  std::vector<Point2> p;
  const int n = std::max(1, static_cast<int>(std::abs(a1 - a0) * r / step));
  for (int i = 0; i <= n; ++i) {
    const double a = a0 + (a1 - a0) * i / n;
    p.push_back({c.x + r * std::cos(a), c.y + r * std::sin(a)});
  }
  return p;
}

TEST(Stitch, ChainAlongACurve) {
  const TriMesh terrain = wavy_grid(33, 1.0);
  auto q = chain(arc({16, 16}, 9, 0.2, 2.6, 0.5), 0.6);
  Checked c = stitch_and_check(terrain, q, std::vector<double>(q.size(), 0.06));
  EXPECT_GT(c.r.stats.patch_triangles, q.size() * 20);
}

TEST(Stitch, CrossingTracksAndARepeatedPass) {
  const TriMesh terrain = wavy_grid(33, 1.0);
  auto a = chain(arc({16, 16}, 9, 0.0, 3.0, 0.5), 0.6);
  auto b = chain({{4, 4}, {8, 9}, {12, 14}, {16, 19}, {20, 24}, {24, 28.5}}, 0.8);
  auto again = a;  // the same trail driven again, deeper
  std::vector<std::vector<Point2>> all = a;
  all.insert(all.end(), b.begin(), b.end());
  all.insert(all.end(), again.begin(), again.end());
  std::vector<double> depth(a.size(), 0.04);
  depth.insert(depth.end(), b.size(), 0.05);
  depth.insert(depth.end(), again.size(), 0.08);
  Checked c = stitch_and_check(terrain, all, depth);
  // The deeper rut wins: the deepest point is the second pass's.
  double lowest = 0;
  for (std::size_t t = 0; t < c.r.mesh.triangles.size(); ++t)
    if (c.r.is_patch[t])
      for (std::uint32_t v : c.r.mesh.triangles[t]) {
        const Vec3& p = c.r.mesh.vertices[v];
        lowest = std::min(lowest, p.z - terrain_z(terrain, {p.x, p.y}));
      }
  EXPECT_LT(lowest, -0.07);
  EXPECT_GT(lowest, -0.081);
}

TEST(Stitch, QuadInsideOneTriangleLeavesAHole) {
  const TriMesh terrain = wavy_grid(5, 4.0);
  Checked c = stitch_and_check(terrain, {{{4.6, 0.4}, {5.6, 0.5}, {5.5, 1.2}, {4.7, 1.1}}}, {0.05});
  EXPECT_GT(c.r.stats.remainder_triangles, 3u);
}

// At fine resolutions the patch mesh is well shaped and no larger than its resolution needs. The
// points of a terrain triangle's finely split border alone triangulated into needles, which
// bisection keeps (it at most halves the smallest angle): a 2 m^2 quad at 1 cm made 1.09 million
// triangles, at 5 mm 8 GB, and 2 km from the origin its needles turned over as 32-bit floats. What
// no memory holds is refused before anything is built.
TEST(Stitch, FineResolutionsGiveWellShapedMeshesOfTheSizeTheyNeed) {
  const TriMesh near_origin = wavy_grid(33, 0.5);
  const TriMesh far = [&] {  // where a float's step is 0.12 mm
    TriMesh m = near_origin;
    for (Vec3& v : m.vertices) v.x += 1000, v.y += 2000;
    return m;
  }();
  for (const auto& [terrain, x0, y0] : {std::tuple{&near_origin, 0.0, 0.0}, std::tuple{&far, 1000.0, 2000.0}})
  for (double h : {0.02, 0.01}) {
    const std::vector<Point2> quad = {{x0 + 8.0, y0 + 8.0}, {x0 + 10.0, y0 + 8.0}, {x0 + 10.0, y0 + 9.0}, {x0 + 8.0, y0 + 9.0}};
    const Checked c = stitch_and_check(*terrain, {quad}, {0.02}, {h});
    const auto& m = c.r.mesh;
    std::size_t patch = 0;
    double smallest_deg = 180, longest = 0;
    for (std::size_t t = 0; t < m.triangles.size(); ++t) {
      if (!c.r.is_patch[t]) continue;
      ++patch;
      std::array<double, 3> len;
      for (std::size_t k = 0; k < 3; ++k) {
        const Vec3 &a = m.vertices[m.triangles[t][k]], &b = m.vertices[m.triangles[t][(k + 1) % 3]];
        len[k] = std::hypot(b.x - a.x, b.y - a.y);
      }
      longest = std::max({longest, len[0], len[1], len[2]});
      for (std::size_t k = 0; k < 3; ++k) {  // the angle opposite edge k
        const double a = len[k], b = len[(k + 1) % 3], d = len[(k + 2) % 3];
        smallest_deg = std::min(smallest_deg, std::acos(std::clamp((b * b + d * d - a * a) / (2 * b * d), -1.0, 1.0)) * 180 / std::numbers::pi);
      }
    }
    // An equilateral triangle of side h covers 0.43 h^2; 2 m^2 at 0.3 h^2 a triangle leaves room
    // for the border's smaller ones (measured: 0.36 h^2 at 1 cm).
    EXPECT_LE(static_cast<double>(patch), 2.0 / (0.3 * h * h)) << "at " << h << " m, " << x0 << " m out";
    EXPECT_GE(smallest_deg, 20.0) << "at " << h << " m, " << x0 << " m out";
    EXPECT_LE(longest, h * (1 + 1e-6)) << "at " << h << " m, " << x0 << " m out";
  }
  const TriMesh& terrain = near_origin;
  const std::vector<Point2> quad = {{8.0, 8.0}, {10.0, 8.0}, {10.0, 9.0}, {8.0, 9.0}};
  const PatchField field = plain_rut_field(PatchQuad{{quad[0], quad[1], quad[2], quad[3]}}, 0.02);
  const std::vector<Patch> patches = {{quad, &field}};
  const auto refused = stitch(terrain, patches, {1e-4});
  ASSERT_FALSE(refused.ok());
  EXPECT_NE(refused.error().message.find("use a coarser resolution"), std::string::npos) << refused.error().message;
}

TEST(Stitch, RandomQuadsByTheThousand) {
  std::mt19937_64 rng(42);
  std::uniform_real_distribution<double> u(0, 1);
  const TriMesh terrain = wavy_grid(17, 1.0);
  int stitched = 0, float_failures = 0;
  const int rounds = std::getenv("FURROW_STITCH_ROUNDS") ? std::atoi(std::getenv("FURROW_STITCH_ROUNDS")) : 40;
  for (int round = 0; round < rounds; ++round) {
    std::vector<std::vector<Point2>> quads;
    const int n = 5 + static_cast<int>(u(rng) * 45);
    for (int i = 0; i < n; ++i) {
      // Random size, orientation and position; a random convex quad from four angles on an ellipse.
      const double cx = 1.5 + u(rng) * 13, cy = 1.5 + u(rng) * 13, rx = 0.1 + u(rng) * 1.4, ry = 0.1 + u(rng) * 1.4, rot = u(rng) * 6.3;
      std::array<double, 4> ang;
      for (auto& a : ang) a = u(rng) * 2 * std::numbers::pi;
      std::sort(ang.begin(), ang.end());
      std::vector<Point2> q;
      for (double a : ang) {
        const double x = rx * std::cos(a), y = ry * std::sin(a);
        q.push_back({cx + x * std::cos(rot) - y * std::sin(rot), cy + x * std::sin(rot) + y * std::cos(rot)});
      }
      if (poly_area(q) < 1e-3) continue;
      quads.push_back(q);
    }
    std::vector<double> depth(quads.size());
    for (auto& d : depth) d = 0.01 + u(rng) * 0.1;
    const Checked c = stitch_and_check(terrain, quads, depth, {0.2, false}, true);
    float_failures += c.float_ok ? 0 : 1;
    stitched += static_cast<int>(quads.size());
    if (::testing::Test::HasFailure()) {
      ADD_FAILURE() << "round " << round;
      break;
    }
  }
  EXPECT_GT(stitched, 900);
  // In double precision every mesh is valid (above). Rounded to 32-bit floats a mesh can fail
  // where random quads put a crossing within float precision of a line (these quads include
  // corners of nearly 180 degrees); on 2000 rounds that is under 1 % (see the issue note).
  std::printf("random quads: %d rounds, %d quads, %d meshes not valid as 32-bit floats\n", rounds, stitched, float_failures);
  EXPECT_LE(float_failures, std::max(1, rounds / 100));
}

}  // namespace
}  // namespace furrow::tracks

namespace furrow::tracks {
namespace {

// The checks themselves must fail on broken meshes.
TEST(MeshCheck, RejectsBrokenMeshes) {
  const TriMesh terrain = wavy_grid(9, 1.0);
  const auto border = border_edges(terrain);
  auto res = stitch(terrain, std::vector<Patch>{{{{2.2, 2.1}, {4.9, 2.4}, {4.6, 3.3}, {2.3, 3.0}}, nullptr}});
  ASSERT_TRUE(res.ok());
  TriMesh good = res->mesh;
  EXPECT_TRUE(check_height_field(good, border).ok);
  EXPECT_TRUE(cgal_check(good, 64.0, 1).ok);
  {
    TriMesh m = good;  // a triangle missing: a hole
    m.triangles.erase(m.triangles.begin() + static_cast<std::ptrdiff_t>(m.triangles.size() / 2));
    EXPECT_FALSE(check_height_field(m, border).ok);
    EXPECT_FALSE(cgal_check(m, 64.0, 1).ok);  // CGAL agrees
  }
  {
    TriMesh m = good;  // a triangle flipped
    std::swap(m.triangles[3][0], m.triangles[3][1]);
    EXPECT_FALSE(check_height_field(m, border).ok);
    EXPECT_FALSE(cgal_check(m, 64.0, 1).ok);  // CGAL agrees
  }
  {
    TriMesh m = good;  // a triangle twice
    m.triangles.push_back(m.triangles[5]);
    EXPECT_FALSE(check_height_field(m, border).ok);
    EXPECT_FALSE(cgal_check(m, 64.0, 1).ok);  // CGAL agrees
  }
  {
    TriMesh m = good;  // a vertex moved so that its triangles fold over
    const std::uint32_t v = m.triangles[m.triangles.size() - 1][0];
    m.vertices[v].x += 3.0;
    EXPECT_FALSE(check_height_field(m, border).ok);
    EXPECT_FALSE(cgal_check(m, 64.0, 1).ok);  // CGAL agrees
  }
  {
    TriMesh m = good;  // a crack: one triangle's vertex split off into a copy slightly away
    const std::uint32_t v = m.triangles[10][1];
    m.vertices.push_back(m.vertices[v]);
    m.vertices.back().x += 1e-7;
    m.triangles[10][1] = static_cast<std::uint32_t>(m.vertices.size() - 1);
    EXPECT_FALSE(check_height_field(m, border).ok);
    EXPECT_FALSE(cgal_check(m, 64.0, 1).ok);  // CGAL agrees
  }
}

TEST(Stitch, RefusesBadInput) {
  const TriMesh terrain = wavy_grid(9, 1.0);
  auto one = [&](std::vector<Point2> poly) { return stitch(terrain, std::vector<Patch>{{std::move(poly), nullptr}}); };
  EXPECT_FALSE(one({{2, 2}, {2, 3}, {3, 3}, {3, 2}}).ok());              // clockwise
  EXPECT_FALSE(one({{2, 2}, {4, 2}, {3, 2.5}, {4, 4}, {2, 4}}).ok());    // not convex
  EXPECT_FALSE(one({{2, 2}, {3, 2}, {4, 2}}).ok());                      // collinear
  EXPECT_FALSE(one({{20, 20}, {21, 20}, {21, 21}, {20, 21}}).ok());      // off the mesh
  EXPECT_FALSE(one({{7, 7}, {9.5, 7}, {9.5, 8}, {7, 8}}).ok());          // across the border
  EXPECT_FALSE(one({{2, 2}, {3, std::nan("")}, {3, 3}, {2, 3}}).ok());   // NaN
  EXPECT_TRUE(stitch(terrain, std::vector<Patch>{{{{7, 7}, {9.5, 7}, {9.5, 8}, {7, 8}}, nullptr}}, {0.05, true}).ok());
  TriMesh folded = terrain;
  std::swap(folded.triangles[7][1], folded.triangles[7][2]);
  EXPECT_FALSE(stitch(folded, {}).ok());
  TriMesh doubled = terrain;
  doubled.triangles.push_back(doubled.triangles[3]);
  EXPECT_FALSE(stitch(doubled, {}).ok());
}

}  // namespace
}  // namespace furrow::tracks

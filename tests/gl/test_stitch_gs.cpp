// The seed's geometry-shader stitcher (shaders/stitch.geom) on llvmpipe, through transform
// feedback, against the CPU: the same [Q,T,P] case for every triangle, the same remainder
// triangles as cut_triangle_by_quad (within float tolerance), and the same remainder area as the
// exact stitcher.

#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <random>

#include "furrow/render/context.h"
#include "furrow/render/stitch_gs.h"
#include "furrow/tracks/stitch.h"

namespace furrow::tracks {
namespace {

#include "../unit/seed_cases.h"

int code_of(const QtpCase& c) { return c.q * 100 + c.t * 10 + c.p + (c.q == 2 && c.t == 0 && c.p == 4 && c.adjacent ? 1000 : 0); }

class GsStitch : public ::testing::Test {
 protected:
  void SetUp() override {
    auto ctx = render::GlContext::create_headless();
    ASSERT_TRUE(ctx) << ctx.error().message;
    ctx_ = std::make_unique<render::GlContext>(std::move(*ctx));
    auto gs = render::GsStitcher::create();
    ASSERT_TRUE(gs) << gs.error().message;
    gs_ = std::move(*gs);
  }

  // Compares the shader with the CPU on every triangle; returns the shader's remainder area.
  double compare(const std::vector<std::array<Vec3, 3>>& tris, const Quad& quad) {
    std::vector<float> xyz;
    for (const auto& t : tris)
      for (const Vec3& v : t) xyz.insert(xyz.end(), {static_cast<float>(v.x), static_cast<float>(v.y), static_cast<float>(v.z)});
    std::array<float, 8> q{};
    for (std::size_t k = 0; k < 4; ++k) q[2 * k] = static_cast<float>(quad[k].x), q[2 * k + 1] = static_cast<float>(quad[k].y);
    auto r = gs_->cut(xyz, q);
    EXPECT_TRUE(r) << r.error().message;
    if (!r) return 0;
    EXPECT_EQ(r->case_code.size(), tris.size());
    // Emitted triangles come in input order; walk them alongside the CPU's.
    std::size_t at = 0;
    double area = 0;
    for (std::size_t i = 0; i < tris.size(); ++i) {
      const QuadCut cpu = cut_triangle_by_quad(tris[i], quad);
      EXPECT_EQ(r->case_code[i], code_of(cpu.qtp)) << "triangle " << i << " CPU " << cpu.qtp.name();
      for (const auto& ct : cpu.remainder) {
        if (at >= r->remainder_source.size()) {
          ADD_FAILURE() << "the shader emitted fewer triangles than the CPU for triangle " << i;
          return area;
        }
        EXPECT_EQ(r->remainder_source[at], static_cast<int>(i));
        for (std::size_t k = 0; k < 3; ++k) {
          const float* g = &r->remainder_xyz[at * 9 + k * 3];
          EXPECT_NEAR(static_cast<double>(g[0]), ct[k].x, 1e-4 * (1 + std::abs(ct[k].x))) << "triangle " << i;
          EXPECT_NEAR(static_cast<double>(g[1]), ct[k].y, 1e-4 * (1 + std::abs(ct[k].y))) << "triangle " << i;
          EXPECT_NEAR(static_cast<double>(g[2]), ct[k].z, 1e-4 * (1 + std::abs(ct[k].z))) << "triangle " << i;
        }
        const float* g = &r->remainder_xyz[at * 9];
        area += 0.5 * static_cast<double>((g[3] - g[0]) * (g[7] - g[1]) - (g[4] - g[1]) * (g[6] - g[0]));
        ++at;
      }
    }
    EXPECT_EQ(at, r->remainder_source.size()) << "the shader emitted more triangles than the CPU";
    return area;
  }

  std::unique_ptr<render::GlContext> ctx_;
  std::unique_ptr<render::GsStitcher> gs_;
};

TEST_F(GsStitch, EverySeedCaseMatchesTheCpu) {
  const std::array<Vec3, 3> tri = {Vec3{0, 0, 1}, Vec3{10, 0, 2}, Vec3{0, 10, 3}};
  for (const CaseRow& row : kCases) {
    SCOPED_TRACE(row.name);
    compare({tri}, row.quad);
  }
}

TEST_F(GsStitch, RandomQuadsOverAGridMatchTheCpuAndTheExactStitcher) {
  std::vector<float> h(17 * 17);
  for (std::size_t i = 0; i < h.size(); ++i) h[i] = static_cast<float>(std::sin(static_cast<double>(i) * 0.37));
  const TriMesh grid = grid_mesh(h, 17, 17, 1.0, 1.0);
  std::vector<std::array<Vec3, 3>> tris;
  for (const auto& t : grid.triangles) tris.push_back({grid.vertices[t[0]], grid.vertices[t[1]], grid.vertices[t[2]]});
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> u(0, 1);
  for (int k = 0; k < 25; ++k) {
    // A generic quad: a rotated, sheared box well inside the grid.
    const double cx = 3 + 10 * u(rng), cy = 3 + 10 * u(rng), a = 0.3 + 2 * u(rng), b = 0.3 + 2 * u(rng), rot = 6.28 * u(rng), sh = 0.4 * (u(rng) - 0.5);
    Quad q;
    const double px[4] = {-a, a, a, -a}, py[4] = {-b, -b, b, b};
    for (std::size_t c = 0; c < 4; ++c) {
      const double x = px[c] + sh * py[c], y = py[c];
      q[c] = {cx + x * std::cos(rot) - y * std::sin(rot), cy + x * std::sin(rot) + y * std::cos(rot)};
    }
    SCOPED_TRACE("quad " + std::to_string(k));
    const double gs_area = compare(tris, q);
    auto exact = stitch(grid, std::vector<Patch>{{{q.begin(), q.end()}, nullptr}}, {100.0, false});
    ASSERT_TRUE(exact) << exact.error().message;
    double rem = 0;
    for (std::size_t t = 0; t < exact->mesh.triangles.size(); ++t) {
      if (exact->is_patch[t]) continue;
      const auto& tr = exact->mesh.triangles[t];
      const Vec3 &p0 = exact->mesh.vertices[tr[0]], &p1 = exact->mesh.vertices[tr[1]], &p2 = exact->mesh.vertices[tr[2]];
      rem += 0.5 * ((p1.x - p0.x) * (p2.y - p0.y) - (p1.y - p0.y) * (p2.x - p0.x));
    }
    EXPECT_NEAR(gs_area, rem, 1e-3);
  }
}

}  // namespace
}  // namespace furrow::tracks

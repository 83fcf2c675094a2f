// The mesh module alone (furrow::mesh, no physics): exact orientation, the grid and its border,
// the height-field check and CGAL's on broken meshes, the 32-bit rounding, "deeper wins", and mesh
// files in and out through assimp (every format, placed and local, and what a bad file gives).

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <random>
#include <sstream>
#include <string>
#include <tuple>
#include <unistd.h>
#include <vector>

#include <nlohmann/json.hpp>

#include "furrow/mesh/mesh.h"
#include "furrow/mesh/mesh_io.h"
#include "mesh_support.h"

namespace furrow::mesh {
namespace {

namespace fs = std::filesystem;

using test::wavy_grid;

// --- exact orientation --------------------------------------------------------------------

// The sign of (b - a) x (c - a) in integers: coordinates in [0, 32) that are multiples of 2^-53
// are integers below 2^58 once scaled, their differences' products below 2^116.
bool on_the_lattice(double v) { return v >= 0 && v < 32 && std::ldexp(v, 53) == std::floor(std::ldexp(v, 53)); }

__extension__ typedef __int128 Int128;  // g++'s 128-bit integers (-pedantic wants them named so)

int exact_orient(double ax, double ay, double bx, double by, double cx, double cy) {
  auto i = [](double v) { return static_cast<Int128>(std::ldexp(v, 53)); };
  const Int128 d = (i(bx) - i(ax)) * (i(cy) - i(ay)) - (i(by) - i(ay)) * (i(cx) - i(ax));
  return d > 0 ? 1 : (d < 0 ? -1 : 0);
}

int naive_orient(double ax, double ay, double bx, double by, double cx, double cy) {
  const double d = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax);
  return d > 0 ? 1 : (d < 0 ? -1 : 0);
}

// Kettner et al.'s classic ("Classroom examples of robustness problems in geometric
// computations"): a 256 x 256 grid of points a few ulps around (0.5, 0.5) against the line
// through (12, 12) and (24, 24). The naive determinant gets many
// signs wrong there, orient2d none; and the obvious cases (counter-clockwise, clockwise, exactly
// collinear far from the origin) come out as they must.
TEST(Orient2d, ExactNearACollinearLine) {
  const double ulp = std::ldexp(1.0, -53);
  int naive_wrong = 0, checked = 0;
  for (int i = 0; i < 256; ++i)
    for (int j = 0; j < 256; ++j) {
      const double px = 0.5 + i * ulp, py = 0.5 + j * ulp;
      const double bx = 12, by = 12, cx = 24, cy = 24;
      const int want = exact_orient(px, py, bx, by, cx, cy);
      ASSERT_EQ(orient2d(px, py, bx, by, cx, cy), want) << i << " " << j;
      // The same triangle from its other corners: the sign of a cyclic turn is the same.
      ASSERT_EQ(orient2d(bx, by, cx, cy, px, py), want);
      ASSERT_EQ(orient2d(cx, cy, px, py, bx, by), want);
      ASSERT_EQ(orient2d(px, py, cx, cy, bx, by), -want);
      naive_wrong += naive_orient(px, py, bx, by, cx, cy) != want;
      ++checked;
    }
  EXPECT_GT(naive_wrong, 100) << "the test must be hard for plain doubles (" << checked << " points)";
  EXPECT_EQ(orient2d(0, 0, 1, 0, 0, 1), 1);
  EXPECT_EQ(orient2d(0, 0, 0, 1, 1, 0), -1);
  EXPECT_EQ(orient2d(512345.25, 5012345.5, 512346.25, 5012346.5, 512347.25, 5012347.5), 0);
  EXPECT_EQ(orient2d(1, 1, 1, 1, 2, 3), 0);  // two points the same
}

// Random near-degenerate triangles: points on a line, nudged by an ulp or not.
TEST(Orient2d, AgreesWithIntegerArithmeticOnRandomNearlyFlatTriangles) {
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> u(1.0, 2.0);  // one ulp, 2^-52, over the whole range
  int used = 0;
  for (int k = 0; k < 20000; ++k) {
    auto q = [](double v) { return std::ldexp(std::floor(std::ldexp(v, 52)), -52); };  // onto 2^-52
    const double ax = q(u(rng)), ay = q(u(rng)), bx = q(u(rng)), by = q(u(rng));
    const double t = u(rng);
    double cx = q(ax + t * (bx - ax)), cy = q(ay + t * (by - ay));
    if (k % 3 == 1) cx = std::nextafter(cx, 2.0);
    if (k % 3 == 2) cy = std::nextafter(cy, -1.0);
    if (!on_the_lattice(cx) || !on_the_lattice(cy)) continue;  // nudged below 2^-53's reach
    ASSERT_EQ(orient2d(ax, ay, bx, by, cx, cy), exact_orient(ax, ay, bx, by, cx, cy)) << k;
    ++used;
  }
  EXPECT_GT(used, 19000);
}

// --- the grid and the checks --------------------------------------------------------------

TEST(MeshGrid, TwoCounterClockwiseTrianglesPerCellOnTheSouthWestDiagonal) {
  const std::vector<float> h = {0, 1, 2, 3, 4, 5};  // 3 x 2 samples, row-major from the south-west
  const TriMesh g = grid_mesh(h, 3, 2, 2.0, 0.5, 100, 200);
  ASSERT_EQ(g.vertices.size(), 6u);
  ASSERT_EQ(g.triangles.size(), 4u);
  EXPECT_EQ(g.vertices[4].x, 102.0);
  EXPECT_EQ(g.vertices[4].y, 200.5);
  EXPECT_EQ(g.vertices[4].z, 4.0);
  for (const auto& t : g.triangles) {
    const Vec3 &a = g.vertices[t[0]], &b = g.vertices[t[1]], &c = g.vertices[t[2]];
    EXPECT_EQ(orient2d(a.x, a.y, b.x, b.y, c.x, c.y), 1);
  }
  // Every cell is split by the edge from its south-west to its north-east corner.
  for (std::uint32_t cell = 0; cell < 2; ++cell) {
    const std::uint32_t sw = cell, ne = cell + 3 + 1;
    int holding = 0;
    for (const auto& t : g.triangles)
      holding += std::count(t.begin(), t.end(), sw) && std::count(t.begin(), t.end(), ne);
    EXPECT_EQ(holding, 2) << cell;
  }
  const MeshReport rep = check_height_field(g, grid_border(3, 2, 2.0, 0.5, 100, 200));
  EXPECT_TRUE(rep.ok) << rep.message;
  EXPECT_DOUBLE_EQ(rep.area_m2, 4.0 * 0.5);
  const MeshReport cg = cgal_check(g, 2.0, 1);
  EXPECT_TRUE(cg.ok) << cg.message;
  EXPECT_EQ(cg.border_loops, 1u);
}

// Both checks refuse what is broken, each in one line saying where (the cheap check), and agree.
TEST(MeshCheck, BrokenGridsAreRefusedByBothChecks) {
  const TriMesh good = wavy_grid(9, 1.0);
  const auto border = border_edges(good);
  ASSERT_TRUE(check_height_field(good, border).ok);
  ASSERT_TRUE(cgal_check(good, 64.0, 1).ok);
  auto refused = [&](const TriMesh& m, const char* what) {
    const MeshReport rep = check_height_field(m, border);
    EXPECT_FALSE(rep.ok) << what;
    EXPECT_FALSE(rep.message.empty()) << what;
    EXPECT_EQ(rep.message.find('\n'), std::string::npos) << what;
    EXPECT_TRUE(rep.has_where) << what << ": " << rep.message;
    EXPECT_FALSE(cgal_check(m, 64.0, 1).ok) << what << " (CGAL)";
  };
  {
    TriMesh m = good;
    m.triangles.erase(m.triangles.begin() + 40);
    refused(m, "a hole");
  }
  {
    TriMesh m = good;
    std::swap(m.triangles[17][0], m.triangles[17][1]);
    refused(m, "a flipped triangle");
  }
  {
    TriMesh m = good;
    m.triangles.push_back(m.triangles[23]);
    refused(m, "a triangle twice");
  }
  {
    TriMesh m = good;
    m.vertices[4 * 9 + 4].x += 1.5;  // an inner vertex past its neighbour: its triangles fold
    refused(m, "a fold");
  }
  {
    TriMesh m = good;  // a crack: one corner split into a copy 0.1 um away
    const std::uint32_t t = 2 * (4 * 8 + 4);  // in cell (4, 4): none of its corners on the border
    const std::uint32_t v = m.triangles[t][1];
    m.vertices.push_back(m.vertices[v]);
    m.vertices.back().x += 1e-7;
    m.triangles[t][1] = static_cast<std::uint32_t>(m.vertices.size() - 1);
    refused(m, "a crack");
  }
  {
    TriMesh m = good;  // two vertices on one point: a zero-area triangle
    m.vertices[3 * 9 + 3] = m.vertices[3 * 9 + 4];
    refused(m, "a degenerate triangle");
  }
  // A whole mesh whose border is not the expected one (a row short): the cheap check refuses,
  // CGAL's too when given the expected area, and passes it at its own.
  const TriMesh shorter = grid_mesh(std::vector<float>(9 * 8, 0.5f), 9, 8, 1.0, 1.0);
  EXPECT_FALSE(check_height_field(shorter, border).ok);
  EXPECT_FALSE(cgal_check(shorter, 64.0, 1).ok);
  EXPECT_TRUE(cgal_check(shorter, 56.0, 1).ok);
  // A vertex index past the vertices is refused, not read.
  TriMesh wild = good;
  wild.triangles[0][2] = 1000;
  EXPECT_FALSE(check_height_field(wild, border).ok);
}

// The grid's border without the grid is the grid's border: the same edges, points and
// orientation, for square and long grids, unit and odd spacings, at the origin and far from it;
// and check_height_field's bucketed match still refuses a border edge off the expected border.
TEST(MeshCheck, GridBorderIsTheGridMeshsBorder) {
  struct Case {
    std::uint32_t nx, ny;
    double sx, sy, ox, oy;
  };
  for (const Case& c : {Case{2, 2, 1, 1, 0, 0}, Case{257, 257, 1, 1, 512, 768}, Case{33, 5, 0.3, 0.7, 512345.5, 5012345.25}, Case{9, 17, 4, 4, -64, 0}}) {
    const TriMesh grid = grid_mesh(std::vector<float>(std::size_t{c.nx} * c.ny, 1.f), c.nx, c.ny, c.sx, c.sy, c.ox, c.oy);
    auto order = [](std::vector<Segment2> v) {
      auto key = [](const Segment2& e) { return std::array<double, 4>{e.a.x, e.a.y, e.b.x, e.b.y}; };
      std::sort(v.begin(), v.end(), [&](const Segment2& a, const Segment2& b) { return key(a) < key(b); });
      std::vector<std::array<double, 4>> out;
      for (const auto& e : v) out.push_back(key(e));
      return out;
    };
    const auto border = mesh::grid_border(c.nx, c.ny, c.sx, c.sy, c.ox, c.oy);
    EXPECT_EQ(order(border), order(border_edges(grid))) << c.nx << "x" << c.ny;
    EXPECT_TRUE(check_height_field(grid, border).ok) << c.nx << "x" << c.ny;
    // Without its last row the grid's border runs inside the expected one: refused.
    TriMesh cut = grid;
    cut.triangles.resize(cut.triangles.size() - 2 * (c.nx - 1));
    if (!cut.triangles.empty()) {
      EXPECT_FALSE(check_height_field(cut, border).ok) << c.nx << "x" << c.ny;
    }
  }
}


// float_rounded gives 32-bit floats in loops the vectorizer packs (Debian's g++ 12.2 drops the
// plain static_cast round trip there: stitch.h): every result has a float's 24-bit mantissa.
TEST(MeshNumbers, FloatRoundedHoldsInVectorisedLoops) {
  struct P {
    double x, y, z;
  };
  for (std::size_t n : {1u, 3u, 7u, 1001u}) {
    std::vector<P> v(n);
    for (std::size_t i = 0; i < n; ++i) v[i] = {704.610172958017 + 1e-7 * static_cast<double>(i), 699.301162910992, 1.23456789};
    const double ox = static_cast<double>(n % 2);  // not a constant the compiler can fold
    for (P& p : v) p = {float_rounded(p.x - ox), float_rounded(p.y), float_rounded(p.z)};
    for (const P& p : v)
      for (double c : {p.x, p.y, p.z}) EXPECT_EQ(std::bit_cast<std::uint64_t>(c) & ((std::uint64_t{1} << 29) - 1), 0u) << c;
  }
}

// The mesh module's "deeper wins" (MODEL.md 2.3): the deepest cut where any cuts, else the
// highest rim; commutative and associative (a tile is the same whatever order its patches merge).
TEST(MeshRules, DeeperWinsIsTheDeepestCutElseTheHighestRim) {
  EXPECT_EQ(mesh::deeper_wins(-0.05, -0.02), -0.05);
  EXPECT_EQ(mesh::deeper_wins(0.03, -0.02), -0.02);  // a cut beats a rim
  EXPECT_EQ(mesh::deeper_wins(0.01, 0.03), 0.03);
  EXPECT_EQ(mesh::deeper_wins(0.0, 0.0), 0.0);
  std::mt19937 rng(4);
  std::uniform_real_distribution<double> d(-0.1, 0.05);
  for (int k = 0; k < 1000; ++k) {
    const double a = d(rng), b = d(rng), c = d(rng);
    EXPECT_EQ(mesh::deeper_wins(a, b), mesh::deeper_wins(b, a));
    EXPECT_EQ(mesh::deeper_wins(mesh::deeper_wins(a, b), c), mesh::deeper_wins(a, mesh::deeper_wins(b, c)));
  }
}

// One topology under several sets of positions (a tile as computed and as floats): the same
// verdicts as checking each set alone, in order, and the failing set named.
TEST(MeshCheck, SeveralPositionSetsAreCheckedAsEachAlone) {
  const TriMesh good = wavy_grid(9, 1.0);
  const auto border = border_edges(good);
  // The second set: the mesh scaled by 2 about the origin and shifted by (100, 50), with its
  // border alike (four times the area).
  auto moved = [](double x, double y) { return Point2{2 * x + 100, 2 * y + 50}; };
  std::vector<Vec3> shifted = good.vertices;
  for (Vec3& v : shifted) {
    const Point2 p = moved(v.x, v.y);
    v.x = p.x, v.y = p.y;
  }
  std::vector<Segment2> shifted_border(border.begin(), border.end());
  for (Segment2& e : shifted_border) e = {moved(e.a.x, e.a.y), moved(e.b.x, e.b.y)};
  std::array<mesh::HeightFieldPositions, 2> both{{{good.vertices, border}, {shifted, shifted_border}}};
  std::size_t failed = 9;
  const MeshReport ok = check_height_field(good.triangles, both, &failed);
  EXPECT_TRUE(ok.ok) << ok.message;
  EXPECT_NEAR(ok.area_m2, 64.0, 1e-9);  // the first set's
  // Fails, naming set `index`, with the message of checking `positions` against `expected` alone.
  auto fails_as = [&](std::span<const mesh::HeightFieldPositions> sets, const std::vector<std::array<std::uint32_t, 3>>& triangles,
                      std::size_t index, const std::vector<Vec3>& positions, std::span<const Segment2> expected) {
    std::size_t which = 9;
    const MeshReport rep = check_height_field(triangles, sets, &which);
    EXPECT_FALSE(rep.ok);
    EXPECT_EQ(which, index);
    TriMesh alone{positions, triangles};
    EXPECT_EQ(rep.message, check_height_field(alone, expected).message);
  };
  // The second set's border not where it is expected: the first set passes, the second fails.
  both[1].expected_border = border;
  fails_as(both, good.triangles, 1, shifted, border);
  // A vertex of the second set moved so that its triangles fold over.
  both[1].expected_border = shifted_border;
  std::vector<Vec3> folded_set = shifted;
  folded_set[good.triangles.back()[0]].x += 6.0;
  both[1].vertices = folded_set;
  fails_as(both, good.triangles, 1, folded_set, shifted_border);
  // The first set folded, the second fine: the first fails.
  std::vector<Vec3> first_folded = good.vertices;
  first_folded[good.triangles.back()[0]].x += 3.0;
  const std::array<mesh::HeightFieldPositions, 2> first_bad{{{first_folded, border}, {shifted, shifted_border}}};
  fails_as(first_bad, good.triangles, 0, first_folded, border);
  // A broken topology fails in the first set, as checking it alone would.
  both[1].vertices = shifted;
  std::vector<std::array<std::uint32_t, 3>> twice = good.triangles;
  twice.push_back(twice[5]);
  fails_as(both, twice, 0, good.vertices, border);
  // Sets of different sizes are refused, naming the second.
  shifted.pop_back();
  both[1].vertices = shifted;
  failed = 9;
  const MeshReport sizes = check_height_field(good.triangles, both, &failed);
  EXPECT_FALSE(sizes.ok);
  EXPECT_EQ(failed, 1u);
  EXPECT_NE(sizes.message.find("number of vertices"), std::string::npos) << sizes.message;
}

// --- mesh files ---------------------------------------------------------------------------

class MeshFiles : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("furrow_mesh_" + std::to_string(::getpid()) + "_" +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string path(const std::string& name) const { return (dir_ / name).string(); }
  static std::string text(const std::string& p) {
    std::ifstream f(p, std::ios::binary);
    std::stringstream s;
    s << f.rdbuf();
    return s.str();
  }
  fs::path dir_;
};

// The mesh read back, vertex for vertex by position, each triangle with the same corners in the
// same turn (the reader welds and may renumber).
void expect_same_mesh(const TriMesh& want, const TriMesh& got, const std::string& what) {
  ASSERT_EQ(got.vertices.size(), want.vertices.size()) << what;
  ASSERT_EQ(got.triangles.size(), want.triangles.size()) << what;
  std::map<std::tuple<double, double, double>, std::uint32_t> at;
  for (std::uint32_t i = 0; i < got.vertices.size(); ++i) at[{got.vertices[i].x, got.vertices[i].y, got.vertices[i].z}] = i;
  std::vector<std::uint32_t> id(want.vertices.size());
  for (std::uint32_t i = 0; i < want.vertices.size(); ++i) {
    const Vec3& v = want.vertices[i];
    auto it = at.find({float_rounded(v.x), float_rounded(v.y), float_rounded(v.z)});
    ASSERT_NE(it, at.end()) << what << ": vertex " << i << " not read back as its float";
    id[i] = it->second;
  }
  auto canonical = [](std::array<std::uint32_t, 3> t) {  // the same triangle from its lowest corner
    while (t[0] > t[1] || t[0] > t[2]) t = {t[1], t[2], t[0]};
    return t;
  };
  std::vector<std::array<std::uint32_t, 3>> a, b;
  for (const auto& t : want.triangles) a.push_back(canonical({id[t[0]], id[t[1]], id[t[2]]}));
  for (const auto& t : got.triangles) b.push_back(canonical(t));
  std::sort(a.begin(), a.end());
  std::sort(b.begin(), b.end());
  EXPECT_EQ(a, b) << what;
}

// Every format furrow writes reads back as the mesh written (as floats, z up, counter-clockwise),
// through assimp; the exporter and precision each path gets are the ones documented.
TEST_F(MeshFiles, EveryFormatReadsBackAsWritten) {
  const TriMesh m = wavy_grid(17, 0.5);
  for (const char* name : {"m.obj", "m.ply", "m.gltf", "m.glb", "m.stl", "M.OBJ"}) {
    const std::string p = path(name);
    ASSERT_TRUE(write_mesh(m, p).ok()) << name;
    EXPECT_EQ(precision_for(p, {}), MeshPrecision::kLocalFloat) << name;
    auto back = read_mesh(p);
    ASSERT_TRUE(back.ok()) << name << ": " << back.error().message;
    expect_same_mesh(m, *back, name);
    EXPECT_TRUE(check_height_field(*back, border_edges(m)).ok) << name;
  }
  EXPECT_EQ(exporter_for("a.ply"), "plyb");
  EXPECT_EQ(exporter_for("a.GLB"), "glb2");
  EXPECT_EQ(exporter_for("a.fbx"), "");
  EXPECT_STREQ(to_string(precision_for("a.glb", {5e5, 5e6})), "local-float32+node-translation");
  EXPECT_STREQ(to_string(precision_for("a.obj", {5e5, 5e6})), "world-float64");
  EXPECT_STREQ(to_string(precision_for("a.stl", {5e5, 5e6})), "world-float32");
}

// Placed at a UTM origin, OBJ and PLY hold every world coordinate as the double it is (floats
// would be off by up to 0.25 m at 5,000 km); glTF holds the local floats and the origin in two
// node translations whose sum is the origin to a micrometre, under the root that turns z up to
// glTF's y up.
TEST_F(MeshFiles, PlacedMeshesKeepWorldCoordinatesToTheMicrometre) {
  TriMesh m = wavy_grid(5, 0.37);
  const MeshPlacement at{512345.678901, 5012345.123457};
  // OBJ: the decimal text is the shortest that reads back as the sum in doubles.
  ASSERT_TRUE(write_mesh(m, path("w.obj"), at).ok());
  std::istringstream obj(text(path("w.obj")));
  std::vector<Vec3> read;
  for (std::string line; std::getline(obj, line);)
    if (line.rfind("v ", 0) == 0) {
      Vec3 v;
      std::istringstream(line.substr(2)) >> v.x >> v.y >> v.z;
      read.push_back(v);
    }
  ASSERT_EQ(read.size(), m.vertices.size());
  for (std::size_t i = 0; i < read.size(); ++i) {
    EXPECT_EQ(read[i].x, at.origin_x + m.vertices[i].x) << i;
    EXPECT_EQ(read[i].y, at.origin_y + m.vertices[i].y) << i;
    EXPECT_EQ(read[i].z, m.vertices[i].z) << i;
  }
  // PLY: binary doubles after the header.
  ASSERT_TRUE(write_mesh(m, path("w.ply"), at).ok());
  const std::string ply = text(path("w.ply"));
  const std::size_t body = ply.find("end_header\n");
  ASSERT_NE(body, std::string::npos);
  EXPECT_NE(ply.find("property double x"), std::string::npos);
  const std::size_t stride = 3 * sizeof(double) + 3 * sizeof(float);
  ASSERT_GE(ply.size(), body + 11 + stride * m.vertices.size());
  for (std::size_t i = 0; i < m.vertices.size(); ++i) {
    double xyz[3];
    std::memcpy(xyz, ply.data() + body + 11 + i * stride, sizeof xyz);
    EXPECT_EQ(xyz[0], at.origin_x + m.vertices[i].x) << i;
    EXPECT_EQ(xyz[1], at.origin_y + m.vertices[i].y) << i;
  }
  // assimp reads the PLY (as floats): the same mesh, placed.
  auto back = read_mesh(path("w.ply"));
  ASSERT_TRUE(back.ok()) << back.error().message;
  EXPECT_EQ(back->triangles.size(), m.triangles.size());
  EXPECT_NEAR(back->vertices[0].x, at.origin_x, 0.5);
  // glTF: nodes tile_origin and tile_origin_remainder under a root turning z up into y up.
  ASSERT_TRUE(write_mesh(m, path("w.gltf"), at).ok());
  const auto doc = nlohmann::json::parse(text(path("w.gltf")));
  double sx = 0, sy = 0;
  int found = 0;
  bool turned = false;
  for (const auto& node : doc.at("nodes")) {
    const std::string name = node.value("name", "");
    if (name == "tile_origin" || name == "tile_origin_remainder") {
      ++found;
      const auto& t = node.contains("translation") ? node.at("translation") : nlohmann::json::array();
      if (node.contains("matrix")) {
        sx += node.at("matrix")[12].get<double>(), sy += node.at("matrix")[13].get<double>();
      } else if (t.size() == 3) {
        sx += t[0].get<double>(), sy += t[1].get<double>();
      }
    } else if (node.contains("matrix")) {
      const auto& r = node.at("matrix");  // column-major: y (column 1) goes to -z, z (column 2) to +y
      turned = turned || (r[6].get<double>() == -1 && r[9].get<double>() == 1);
    } else if (node.contains("rotation")) {
      turned = true;
    }
  }
  EXPECT_EQ(found, 2);
  EXPECT_TRUE(turned) << doc.at("nodes").dump();
  EXPECT_NEAR(sx, at.origin_x, 1e-6);
  EXPECT_NEAR(sy, at.origin_y, 1e-6);
  // The glTF's own vertices are local: read back, they are the local mesh.
  auto local = read_mesh(path("w.gltf"));
  ASSERT_TRUE(local.ok()) << local.error().message;
  expect_same_mesh(m, *local, "placed glTF");
}

// A failed write says why in one line and leaves the file that was there; bad files read as one
// line each, never as a mesh.
TEST_F(MeshFiles, BadPathsAndBadFilesAreOneLineErrors) {
  const TriMesh m = wavy_grid(3, 1.0);
  auto one_line = [](const auto& r, ErrorCode code, const char* what) {
    ASSERT_FALSE(r.ok()) << what;
    EXPECT_EQ(r.error().code, code) << what << ": " << r.error().message;
    EXPECT_EQ(r.error().message.find('\n'), std::string::npos) << what;
  };
  one_line(write_mesh(m, path("m.fbx")), ErrorCode::kInvalidArgument, "unknown extension");
  one_line(write_mesh(m, path("no/such/dir/m.obj"), {10, 10}), ErrorCode::kIo, "missing folder, placed");
  one_line(write_mesh(m, path("no/such/dir/m.glb")), ErrorCode::kIo, "missing folder, local");
  // A placed write that fails leaves the file that was there: over a file whose partial cannot
  // be made (a folder of that name), and over a folder (the rename fails), no partial left.
  ASSERT_TRUE(write_mesh(m, path("keep.obj"), {10, 10}).ok());
  const std::string before = text(path("keep.obj"));
  fs::create_directories(path("keep.obj.partial"));
  one_line(write_mesh(wavy_grid(5, 1.0), path("keep.obj"), {20, 20}), ErrorCode::kIo, "partial blocked");
  EXPECT_EQ(text(path("keep.obj")), before);
  // The same for what assimp writes (local meshes, glTF placed): staged in a folder beside it.
  for (const char* name : {"keep.glb", "keep.gltf", "keep.stl", "keep_local.obj"}) {
    ASSERT_TRUE(write_mesh(m, path(name)).ok()) << name;
    const std::string was = text(path(name));
    std::ofstream(path(std::string(".") + name + ".partial")) << "a file where the stage folder would go";
    const MeshPlacement at = std::string(name).ends_with(".obj") ? MeshPlacement{} : MeshPlacement{20, 20};  // a placed OBJ is furrow's own
    one_line(write_mesh(wavy_grid(5, 1.0), path(name), at), ErrorCode::kIo, name);
    EXPECT_EQ(text(path(name)), was) << name;
    fs::remove(path(std::string(".") + name + ".partial"));
    ASSERT_TRUE(write_mesh(wavy_grid(5, 1.0), path(name)).ok()) << name;  // and then it writes
    EXPECT_NE(text(path(name)), was) << name;
    EXPECT_FALSE(fs::exists(path(std::string(".") + name + ".partial"))) << name;
  }
  EXPECT_TRUE(fs::exists(path("keep.bin")));  // the glTF's buffer, beside it, as its URI says
  EXPECT_TRUE(read_mesh(path("keep.gltf")).ok());
  fs::create_directories(path("dir.obj"));
  one_line(write_mesh(m, path("dir.obj"), {10, 10}), ErrorCode::kIo, "onto a folder");
  // A glTF whose file cannot be replaced keeps its old buffer too (the .bin goes first).
  ASSERT_TRUE(write_mesh(m, path("pair.gltf")).ok());
  const std::string bin_was = text(path("pair.bin"));
  fs::rename(path("pair.gltf"), path("pair.gltf.kept"));
  fs::create_directories(path("pair.gltf"));
  one_line(write_mesh(wavy_grid(5, 1.0), path("pair.gltf")), ErrorCode::kIo, "glTF onto a folder");
  EXPECT_EQ(text(path("pair.bin")), bin_was);
  EXPECT_FALSE(fs::exists(path("dir.obj.partial")));
  EXPECT_TRUE(fs::is_directory(path("dir.obj")));

  one_line(read_mesh(path("absent.obj")), ErrorCode::kNotFound, "missing file");
  auto write_text = [&](const char* name, const std::string& body) {
    std::ofstream(path(name), std::ios::binary) << body;
    return path(name);
  };
  one_line(read_mesh(write_text("junk.ply", "ply\nformat gibberish\n\x01\x02")), ErrorCode::kCorrupt, "junk PLY");
  one_line(read_mesh(write_text("lines.obj", "v 0 0 0\nv 1 0 0\nv 1 1 0\nl 1 2\nl 2 3\n")), ErrorCode::kCorrupt,
           "no triangles");
  one_line(read_mesh(write_text("empty.stl", "")), ErrorCode::kCorrupt, "empty STL");
  // Coordinates that are no finite number are refused, not read as a mesh (assimp's OBJ parser
  // reads "nan" as nothing and takes the next token: a triangle silently degenerate).
  for (const char* bad : {"nan", "-inf", "1e999", "abc", "0x1p3", "+-1"}) {
    const std::string body = std::string("v 0 0 0\nv 1 0 ") + bad + "\nv 1 1 0\nf 1 2 3\n";
    const auto r = read_mesh(write_text("bad.obj", body));
    one_line(r, ErrorCode::kCorrupt, bad);
    if (!r) {
      EXPECT_NE(r.error().message.find("line 2"), std::string::npos) << r.error().message;
    }
  }
  auto fine = read_mesh(write_text("fine.obj", "# comment\nv 0 0 0 1\nv 1e0 +0 -0.5\r\nv\t1. 0.5E-0 0\nvn 0 0 1\nvt 0.5 0.5\nf 1 2 3\n"));
  ASSERT_TRUE(fine.ok()) << fine.error().message;  // a w, a CR, a tab, '+', '1.', exponents, normals, uvs: fine
  EXPECT_EQ(fine->vertices.size(), 3u);
  // A vertex of 2 or 5 numbers (assimp would drop it and shift every later index) is refused.
  for (const char* body : {"v 0 0\nv 1 0 0\nv 1 1 0\nf 1 2 3\n", "v 0 0 0 1 2\nv 1 0 0\nv 1 1 0\nf 1 2 3\n"}) {
    const auto r = read_mesh(write_text("count.obj", body));
    one_line(r, ErrorCode::kCorrupt, body);
    if (!r) {
      EXPECT_NE(r.error().message.find("line 1"), std::string::npos) << r.error().message;
    }
  }
  ASSERT_TRUE(read_mesh(write_text("colour.obj", "v 0 0 0 1 0 0 # red\nv 1 0 0 0 1 0\nv 1 1 0 0 0 1\nf 1 2 3\n")).ok());
}

}  // namespace
}  // namespace furrow::mesh

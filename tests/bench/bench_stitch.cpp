// furrow_bench_stitch: stitched quads per second on a 256 x 256-cell terrain tile with a realistic
// trail (two vehicles, two wheel tracks each, chains of 0.5 m quads along curved paths that cross,
// and a stretch driven twice), against CGAL's own Boolean operation on the same input in the same
// run: the union of the quads (Polygon_set_2, exact), extruded into a closed prism, cut into the
// terrain with PMP::split, and the faces under the quads removed. Both must cover the same area.
//
//   furrow_bench_stitch [--reps N] [--cells N] [--out FILE.json] [--no-cgal] [--seed N]
//
// Prints one JSON object: medians over the repetitions (interleaved), their ratio, and the covered
// areas. CGAL's cut is only the cut; furrow's time also builds the patch meshes (5 cm edges).

#include <CGAL/Boolean_set_operations_2.h>
#include <CGAL/Constrained_Delaunay_triangulation_2.h>
#include <CGAL/Exact_predicates_exact_constructions_kernel.h>
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Polygon_mesh_processing/clip.h>
#include <CGAL/Polygon_mesh_processing/triangulate_faces.h>
#include <CGAL/Polygon_set_2.h>
#include <CGAL/Side_of_triangle_mesh.h>
#include <CGAL/Surface_mesh.h>
#include <CGAL/Triangulation_face_base_with_info_2.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <random>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "furrow/tracks/mesh_check.h"
#include "furrow/tracks/stitch.h"

namespace {

using namespace furrow::tracks;
namespace PMP = CGAL::Polygon_mesh_processing;
using EK = CGAL::Exact_predicates_exact_constructions_kernel;
using IK = CGAL::Exact_predicates_inexact_constructions_kernel;
using Mesh = CGAL::Surface_mesh<IK::Point_3>;

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0 : v[v.size() / 2];
}

// A smooth random path: a heading that wanders, steps of 0.5 m.
std::vector<Point2> wander(std::mt19937_64& rng, Point2 start, double heading, double length, double lo, double hi) {
  std::normal_distribution<double> turn(0, 0.02);
  std::vector<Point2> p{start};
  double h = heading, curl = 0;
  for (double s = 0; s < length; s += 0.5) {
    curl = 0.9 * curl + turn(rng);
    h += curl;
    Point2 n{p.back().x + 0.5 * std::cos(h), p.back().y + 0.5 * std::sin(h)};
    if (n.x < lo || n.x > hi || n.y < lo || n.y > hi) {  // turn back inside
      h += 2.5;
      continue;
    }
    p.push_back(n);
  }
  return p;
}

// The two wheel tracks of a vehicle along a path: chains of quads sharing their edges.
void wheel_tracks(const std::vector<Point2>& path, double track_m, double width_m, std::vector<std::vector<Point2>>& out) {
  for (double side : {-0.5, 0.5}) {
    std::vector<std::pair<Point2, Point2>> ends;
    for (std::size_t i = 0; i < path.size(); ++i) {
      const Point2 a = path[i == 0 ? 0 : i - 1], b = path[i + 1 < path.size() ? i + 1 : i];
      const double dx = b.x - a.x, dy = b.y - a.y, l = std::hypot(dx, dy);
      const Point2 n{-dy / l, dx / l};
      const Point2 c{path[i].x + n.x * side * track_m, path[i].y + n.y * side * track_m};
      ends.push_back({{c.x + n.x * width_m / 2, c.y + n.y * width_m / 2}, {c.x - n.x * width_m / 2, c.y - n.y * width_m / 2}});
    }
    for (std::size_t i = 0; i + 1 < path.size(); ++i) {
      // back-left, back-right, front-right, front-left: counter-clockwise seen from above.
      std::vector<Point2> q{ends[i].first, ends[i].second, ends[i + 1].second, ends[i + 1].first};
      double a = 0;
      for (std::size_t k = 0; k < 4; ++k) a += q[k].x * q[(k + 1) % 4].y - q[(k + 1) % 4].x * q[k].y;
      bool convex = a > 0;
      for (std::size_t k = 0; k < 4 && convex; ++k) {
        const Point2 p0 = q[k], p1 = q[(k + 1) % 4], p2 = q[(k + 2) % 4];
        convex = (p1.x - p0.x) * (p2.y - p0.y) - (p1.y - p0.y) * (p2.x - p0.x) > 0;
      }
      if (convex) out.push_back(std::move(q));
    }
  }
}

// CGAL's way: union of the quads, a closed prism over it, split the terrain along it, drop the
// faces inside. Returns the remaining (uncovered) projected area.
double cgal_cut(const TriMesh& terrain, const std::vector<std::vector<Point2>>& quads, std::size_t& faces_out) {
  CGAL::Polygon_set_2<EK> set;
  std::vector<CGAL::Polygon_2<EK>> polys;
  for (const auto& q : quads) {
    CGAL::Polygon_2<EK> p;
    for (const Point2& c : q) p.push_back(EK::Point_2(c.x, c.y));
    polys.push_back(std::move(p));
  }
  set.join(polys.begin(), polys.end());
  std::vector<CGAL::Polygon_with_holes_2<EK>> pwh;
  set.polygons_with_holes(std::back_inserter(pwh));
  // The prism: each polygon with holes triangulated (constrained Delaunay) for the caps, walls
  // along every boundary edge.
  Mesh tool;
  const double z0 = -1e3, z1 = 1e3;
  using Fb = CGAL::Triangulation_face_base_with_info_2<int, IK, CGAL::Constrained_triangulation_face_base_2<IK>>;
  using Tds = CGAL::Triangulation_data_structure_2<CGAL::Triangulation_vertex_base_2<IK>, Fb>;
  using CDT = CGAL::Constrained_Delaunay_triangulation_2<IK, Tds, CGAL::Exact_predicates_tag>;
  for (const auto& P : pwh) {
    CDT cdt;
    auto add_ring = [&](const CGAL::Polygon_2<EK>& ring) {
      std::vector<IK::Point_2> pts;
      for (auto v = ring.vertices_begin(); v != ring.vertices_end(); ++v) pts.emplace_back(CGAL::to_double(v->x()), CGAL::to_double(v->y()));
      for (std::size_t i = 0; i < pts.size(); ++i) cdt.insert_constraint(pts[i], pts[(i + 1) % pts.size()]);
    };
    add_ring(P.outer_boundary());
    for (auto h = P.holes_begin(); h != P.holes_end(); ++h) add_ring(*h);
    // Mark the domain: faces reached from outside across an odd number of constraints.
    for (auto f = cdt.all_faces_begin(); f != cdt.all_faces_end(); ++f) f->info() = -1;
    std::vector<std::pair<CDT::Face_handle, int>> stack{{cdt.infinite_face(), 0}};
    while (!stack.empty()) {
      auto [f, level] = stack.back();
      stack.pop_back();
      if (f->info() != -1) continue;
      f->info() = level;
      for (int i = 0; i < 3; ++i) {
        auto n = f->neighbor(i);
        if (n->info() != -1) continue;
        stack.push_back({n, cdt.is_constrained(CDT::Edge(f, i)) ? level + 1 : level});
      }
    }
    std::map<CDT::Vertex_handle, std::pair<Mesh::Vertex_index, Mesh::Vertex_index>> vid;
    for (auto v = cdt.finite_vertices_begin(); v != cdt.finite_vertices_end(); ++v)
      vid[v] = {tool.add_vertex({v->point().x(), v->point().y(), z0}), tool.add_vertex({v->point().x(), v->point().y(), z1})};
    for (auto f = cdt.finite_faces_begin(); f != cdt.finite_faces_end(); ++f) {
      if (f->info() % 2 != 1) continue;
      const auto a = vid[f->vertex(0)], b = vid[f->vertex(1)], c = vid[f->vertex(2)];
      tool.add_face(a.second, b.second, c.second);  // top, facing up
      tool.add_face(a.first, c.first, b.first);     // bottom, facing down
      for (int i = 0; i < 3; ++i) {
        if (!cdt.is_constrained(CDT::Edge(f, i))) continue;
        const auto p = vid[f->vertex((i + 1) % 3)], q = vid[f->vertex((i + 2) % 3)];
        tool.add_face(p.first, q.first, q.second);  // wall, facing out
        tool.add_face(p.first, q.second, p.second);
      }
    }
  }
  Mesh tm;
  std::vector<Mesh::Vertex_index> vs;
  for (const Vec3& v : terrain.vertices) vs.push_back(tm.add_vertex({v.x, v.y, v.z}));
  for (const auto& t : terrain.triangles) tm.add_face(vs[t[0]], vs[t[1]], vs[t[2]]);
  PMP::split(tm, tool);
  PMP::triangulate_faces(tm);
  CGAL::Side_of_triangle_mesh<Mesh, IK> inside(tool);
  double area = 0;
  faces_out = 0;
  for (auto f : tm.faces()) {
    auto h = tm.halfedge(f);
    const auto &a = tm.point(tm.source(h)), &b = tm.point(tm.target(h)), &c = tm.point(tm.target(tm.next(h)));
    const IK::Point_3 cen((a.x() + b.x() + c.x()) / 3, (a.y() + b.y() + c.y()) / 3, (a.z() + b.z() + c.z()) / 3);
    if (inside(cen) == CGAL::ON_BOUNDED_SIDE) continue;
    area += 0.5 * ((b.x() - a.x()) * (c.y() - a.y()) - (b.y() - a.y()) * (c.x() - a.x()));
    ++faces_out;
  }
  return area;
}

}  // namespace

int main(int argc, char** argv) {
  int reps = 5;
  std::uint32_t cells = 256;
  std::string out_path;
  bool with_cgal = true;
  unsigned seed = 7;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--reps" && i + 1 < argc) reps = std::max(1, std::atoi(argv[++i]));
    else if (a == "--cells" && i + 1 < argc) cells = static_cast<std::uint32_t>(std::max(8, std::atoi(argv[++i])));
    else if (a == "--out" && i + 1 < argc) out_path = argv[++i];
    else if (a == "--no-cgal") with_cgal = false;
    else if (a == "--seed" && i + 1 < argc) seed = static_cast<unsigned>(std::atoi(argv[++i]));
    else {
      std::fprintf(stderr, "usage: furrow_bench_stitch [--reps N] [--cells N] [--out FILE.json] [--no-cgal] [--seed N]\n");
      return a == "--help" || a == "-h" ? 0 : 2;
    }
  }
  // The tile: 1 m cells of rolling ground.
  const std::uint32_t n = cells + 1;
  std::vector<float> h(std::size_t{n} * n);
  for (std::uint32_t j = 0; j < n; ++j)
    for (std::uint32_t i = 0; i < n; ++i)
      h[std::size_t{j} * n + i] = static_cast<float>(3 * std::sin(i * 0.05) * std::cos(j * 0.04) + 0.3 * std::sin(i * 0.7 + j * 0.3));
  const TriMesh terrain = grid_mesh(h, n, n, 1.0, 1.0);
  // The trail: two vehicles across the tile, one of them coming back over its own trail.
  std::mt19937_64 rng(seed);
  const double size = cells;
  std::vector<std::vector<Point2>> quads;
  auto p1 = wander(rng, {size * 0.1, size * 0.2}, 0.5, size * 1.2, 3, size - 3);
  auto p2 = wander(rng, {size * 0.8, size * 0.1}, 2.0, size * 1.2, 3, size - 3);
  std::vector<Point2> back(p1.rbegin(), p1.rbegin() + static_cast<std::ptrdiff_t>(p1.size() / 3));
  for (auto& p : back) p.x += 0.15;  // a little to the side: the ruts overlap
  wheel_tracks(p1, 1.6, 0.6, quads);
  wheel_tracks(p2, 1.9, 0.7, quads);
  wheel_tracks(back, 1.6, 0.6, quads);
  std::vector<PatchField> fields;
  fields.reserve(quads.size());
  std::vector<Patch> patches;
  for (const auto& q : quads) {
    PatchQuad pq;
    std::copy(q.begin(), q.end(), pq.corners.begin());
    fields.push_back(plain_rut_field(pq, 0.06));
  }
  for (std::size_t i = 0; i < quads.size(); ++i) patches.push_back({quads[i], &fields[i]});

  std::vector<double> t_furrow, t_furrow_cut, t_cgal, t_check, t_cgal_check;
  double furrow_covered = 0, cgal_covered = 0;
  std::size_t furrow_tris = 0, cgal_faces = 0;
  bool valid = true;
  std::string why;
  const double tile_area = size * size;
  for (int r = 0; r < reps; ++r) {
    auto t0 = std::chrono::steady_clock::now();
    auto res = stitch(terrain, patches, {0.05, false});
    t_furrow.push_back(seconds_since(t0));
    if (!res) {
      std::fprintf(stderr, "furrow_bench_stitch: stitch failed: %s\n", res.error().message.c_str());
      return 1;
    }
    t0 = std::chrono::steady_clock::now();
    auto coarse = stitch(terrain, patches, {10.0, false});  // the cut alone: no patch refinement
    t_furrow_cut.push_back(seconds_since(t0));
    furrow_tris = res->mesh.triangles.size();
    furrow_covered = 0;
    for (std::size_t t = 0; t < res->mesh.triangles.size(); ++t) {
      if (!res->is_patch[t]) continue;
      const auto& tri = res->mesh.triangles[t];
      const Vec3 &a = res->mesh.vertices[tri[0]], &b = res->mesh.vertices[tri[1]], &c = res->mesh.vertices[tri[2]];
      furrow_covered += 0.5 * ((b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x));
    }
    t0 = std::chrono::steady_clock::now();
    const auto rep = check_height_field(res->mesh, border_edges(terrain));
    t_check.push_back(seconds_since(t0));
    if (!rep.ok) {
      valid = false, why = rep.message;
      std::fprintf(stderr, "triangulation failures %llu, slivers flipped %llu\n", static_cast<unsigned long long>(res->stats.triangulation_failures),
                   static_cast<unsigned long long>(res->stats.slivers_flipped));
      unsigned a = 0, b = 0;
      if (std::sscanf(rep.message.c_str(), "border edge %u-%u", &a, &b) == 2)
        std::fprintf(stderr, "crack at (%.9f %.9f) - (%.9f %.9f)\n", res->mesh.vertices[a].x, res->mesh.vertices[a].y,
                     res->mesh.vertices[b].x, res->mesh.vertices[b].y);
    }
    if (r == 0 && with_cgal) {
      t0 = std::chrono::steady_clock::now();
      const auto cg = cgal_check(res->mesh, tile_area, 1);
      t_cgal_check.push_back(seconds_since(t0));
      if (!cg.ok) valid = false, why = cg.message;
    }
    t0 = std::chrono::steady_clock::now();
    if (with_cgal) cgal_covered = tile_area - cgal_cut(terrain, quads, cgal_faces);
    t_cgal.push_back(seconds_since(t0));
    std::fprintf(stderr, "rep %d: furrow %.1f ms (cut alone %.1f ms), CGAL %.1f ms\n", r, t_furrow.back() * 1e3, t_furrow_cut.back() * 1e3,
                 t_cgal.back() * 1e3);
  }
  const double tf = median(t_furrow), tc = median(t_cgal), tcut = median(t_furrow_cut);
  nlohmann::json j = {{"tile_cells", cells},
                      {"terrain_triangles", terrain.triangles.size()},
                      {"quads", quads.size()},
                      {"repetitions", reps},
                      {"furrow_ms_median", tf * 1e3},
                      {"furrow_cut_only_ms_median", tcut * 1e3},
                      {"furrow_quads_per_s", static_cast<double>(quads.size()) / tf},
                      {"furrow_triangles_out", furrow_tris},
                      {"cgal_boolean_ms_median", tc * 1e3},
                      {"cgal_quads_per_s", static_cast<double>(quads.size()) / tc},
                      {"cgal_faces_out", cgal_faces},
                      {"speedup_vs_cgal", tc / tf},
                      {"speedup_cut_only_vs_cgal", tc / tcut},
                      {"furrow_covered_m2", furrow_covered},
                      {"cgal_covered_m2", cgal_covered},
                      {"covered_area_rel_diff", std::abs(furrow_covered - cgal_covered) / std::max(cgal_covered, 1e-12)},
                      {"height_field_check_ms_median", median(t_check) * 1e3},
                      {"cgal_check_ms", t_cgal_check.empty() ? 0.0 : t_cgal_check[0] * 1e3},
                      {"valid", valid}};
  if (!valid) j["invalid_reason"] = why;
  const std::string text = j.dump(2);
  std::printf("%s\n", text.c_str());
  if (!out_path.empty()) std::ofstream(out_path) << text << "\n";
  return valid ? 0 : 1;
}

// The CGAL check of a stitched mesh (MODEL.md 2.4), the one translation unit that includes CGAL's
// polygon-mesh processing (about 40 s to compile; see PLATFORM.md).

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Polygon_mesh_processing/self_intersections.h>
#include <CGAL/Polygon_mesh_processing/shape_predicates.h>
#include <CGAL/Surface_mesh.h>
#include <CGAL/boost/graph/helpers.h>

#include <cmath>
#include <vector>

#include "furrow/mesh/mesh.h"

namespace furrow::mesh {

namespace PMP = CGAL::Polygon_mesh_processing;
using K = CGAL::Exact_predicates_inexact_constructions_kernel;
using Mesh = CGAL::Surface_mesh<K::Point_3>;

MeshReport cgal_check(const TriMesh& in, double expected_area, std::size_t expected_loops) {
  MeshReport r;
  auto fail = [&r](std::string m) {
    r.ok = false;
    r.message = std::move(m);
    return r;
  };
  Mesh mesh;
  std::vector<Mesh::Vertex_index> vs;
  vs.reserve(in.vertices.size());
  for (const Vec3& v : in.vertices) vs.push_back(mesh.add_vertex(K::Point_3(v.x, v.y, v.z)));
  for (std::size_t t = 0; t < in.triangles.size(); ++t) {
    const auto& tri = in.triangles[t];
    if (tri[0] >= vs.size() || tri[1] >= vs.size() || tri[2] >= vs.size()) return fail("triangle " + std::to_string(t) + " refers to a missing vertex");
    if (mesh.add_face(vs[tri[0]], vs[tri[1]], vs[tri[2]]) == Mesh::null_face())
      return fail("triangle " + std::to_string(t) + " cannot be added: the mesh is not an oriented 2-manifold there");
  }
  if (!CGAL::is_valid_polygon_mesh(mesh)) return fail("CGAL: not a valid polygon mesh");
  for (Mesh::Face_index f : mesh.faces())
    if (PMP::is_degenerate_triangle_face(f, mesh)) return fail("CGAL: degenerate face " + std::to_string(static_cast<std::size_t>(f)));
  if (PMP::does_self_intersect(mesh)) return fail("CGAL: faces intersect");
  // Border loops, and the projected area.
  std::size_t loops = 0;
  std::vector<bool> seen(mesh.number_of_halfedges(), false);
  for (Mesh::Halfedge_index h : mesh.halfedges()) {
    if (!mesh.is_border(h) || seen[static_cast<std::size_t>(h)]) continue;
    ++loops;
    for (Mesh::Halfedge_index g = h; !seen[static_cast<std::size_t>(g)]; g = mesh.next(g)) seen[static_cast<std::size_t>(g)] = true;
  }
  r.border_loops = loops;
  if (expected_loops != 0 && loops != expected_loops)
    return fail("CGAL: " + std::to_string(loops) + " border loops, expected " + std::to_string(expected_loops) + " (a crack or a hole)");
  for (Mesh::Face_index f : mesh.faces()) {
    auto h = mesh.halfedge(f);
    const auto &a = mesh.point(mesh.source(h)), &b = mesh.point(mesh.target(h)), &c = mesh.point(mesh.target(mesh.next(h)));
    const double area = 0.5 * ((b.x() - a.x()) * (c.y() - a.y()) - (b.y() - a.y()) * (c.x() - a.x()));
    if (!(area > 0)) return fail("CGAL: face " + std::to_string(static_cast<std::size_t>(f)) + " does not face up");
    r.area_m2 += area;
  }
  if (expected_area >= 0 && std::abs(r.area_m2 - expected_area) > 1e-9 * std::max(1.0, expected_area))
    return fail("CGAL: projected area " + std::to_string(r.area_m2) + " m^2, expected " + std::to_string(expected_area));
  r.ok = true;
  return r;
}

}  // namespace furrow::mesh

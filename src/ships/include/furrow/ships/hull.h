#pragma once
// A ship's hull as a closed triangle mesh in MODEL.md 3.4's conventions: metres, x forward (bow
// at +x), y to port, z up, the keel at the lowest point (z = 0 after loading). Read through
// assimp (OBJ, PLY, glTF, STL: furrow::mesh::read_mesh), turned and scaled as asked, and checked:
// every edge shared by exactly two faces running opposite ways (closed and consistently
// oriented), one shell, a positive enclosed volume (outward faces).

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "furrow/mesh/mesh.h"
#include "furrow/terrain_db/result.h"

namespace furrow::ships {

struct HullOptions {
  std::array<double, 3> rotate_deg{0, 0, 0};  // about x, then y, then z (a y-up glTF: 90, 0, 0)
  double scale = 1.0;
};

struct Hull {
  mesh::TriMesh mesh;                // keel at z = 0
  double length_m = 0, beam_m = 0, depth_m = 0;  // extents along x, y, z
  double x_min = 0, x_max = 0, y_min = 0, y_max = 0;
  double volume_m3 = 0;              // enclosed
};

// Checks a mesh and moves it keel-down: kInvalidArgument for an empty mesh, an open or
// non-manifold edge, faces oriented against their neighbours, several shells, an inside-out hull.
Result<Hull> make_hull(mesh::TriMesh mesh, const HullOptions& options = {});
Result<Hull> load_hull(const std::string& path, const HullOptions& options = {});
// A hull by name, as `furrow ship` takes it: a mesh file (load_hull), or a built-in test hull:
// "box:LxBxD" (box_mesh) or "wigley:LxBxTxD" (wigley_mesh, 80 x 24 panels a side).
Result<Hull> open_hull(const std::string& spec, const HullOptions& options = {});

// A box L x B x D (12 triangles, outward), keel at z = 0, centred on x and y: the validation barge.
mesh::TriMesh box_mesh(double length_m, double beam_m, double depth_m);
// A Wigley hull y = B/2 (1 - (2x/L)^2) (1 - (z/T)^2) below the design draft T, wall-sided above
// it up to the depth D, closed by a flat deck: a ship-shaped test hull (nx x nz panels a side).
mesh::TriMesh wigley_mesh(double length_m, double beam_m, double draft_m, double depth_m, int nx = 40, int nz = 12);

}  // namespace furrow::ships

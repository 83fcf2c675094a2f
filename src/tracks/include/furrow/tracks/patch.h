#pragma once
// Track patches (seed 3.4, MODEL.md 2.1): a chain of quads laid along a wheel's path, each
// holding a fine triangle mesh of the rut, its rims and the tread. Across the track the mesh
// follows a cross-section profile whose ends meet the undisturbed surface at zero height (the
// rims taper to nothing), so the patch border lies on the surface and stitching leaves no step.
// Displacements are relative to the undisturbed surface: negative is down (the rut), positive
// up (the rims).

#include <array>
#include <cstdint>
#include <span>
#include <vector>

#include "furrow/mesh/mesh.h"
#include "furrow/terramechanics/sinkage.h"
#include "furrow/terrain_db/result.h"

namespace furrow::tracks {

using mesh::Point2;

// A patch quad: corners counter-clockwise seen from above, in the order back-left, back-right,
// front-right, front-left relative to the wheel's travel. Convex.
struct PatchQuad {
  std::array<Point2, 4> corners;
};

// The cross-section across the track: offsets from the left edge (0) to the right edge
// (total width), and the displacement at each [m]. The first and last displacements are 0.
struct CrossSection {
  std::vector<double> offset_m;
  std::vector<double> displacement_m;
  double width_m() const { return offset_m.empty() ? 0 : offset_m.back(); }
};

// From terramechanics: a rut of the given depth [m] under a tire of width b, shaped by the
// Froehlich profile of the contact, with a rim on each side from `rim` (width and height).
// `samples_across_rut` samples span the tire, and as many each rim.
CrossSection make_cross_section(const terra::SoilParams& soil, const terra::Contact& contact, double width_m,
                                double depth_m, const terra::RimResult& rim, std::uint32_t samples_across_rut = 16);

// A tread pattern: a repeating height map [m] (negative is a groove) across the tire and along
// the travel, with its period along the travel [m]. Empty: a smooth rut.
struct Tread {
  std::uint32_t across = 0, along = 0;  // samples
  std::vector<double> depth_m;          // across x along, row-major by along
  double period_m = 0.3;
  // A chevron-lug pattern of a given groove depth [m] (an off-road tire's), `lugs` per period.
  static Tread chevron(double groove_m, std::uint32_t lugs = 6);
  // The pattern's height at u across the floor (0 at its left edge, 1 at its right) and along_m
  // metres along the travel (periodic): the sample it falls in. 0 for an empty pattern.
  double at(double u, double along_m) const;
};

// Where a point lies in a patch's tread: across the rut floor (0 at its left edge, 1 at its right
// seen along the travel), the distance along the travel [m] (the tread's phase), the floor's
// width [m], the travel's direction (unit), and the share of the pattern's depth that prints
// there (faded toward the rut's walls and at the tapers, as the displacement fades it): the
// displacement is the section's plus weight * tread.at(across, along_m); depth_m is weight times
// the pattern's deepest groove. What a renderer needs to draw the tread where its mesh is too
// coarse for it (a normal map).
struct TreadPoint {
  double across = 0, along_m = 0, width_m = 0, dir_x = 1, dir_y = 0, weight = 0, depth_m = 0;
};

struct PatchMesh {
  std::vector<Point2> xy;               // vertex positions
  std::vector<double> displacement_m;   // below (<0) or above (>0) the undisturbed surface
  std::vector<std::uint32_t> triangles; // counter-clockwise seen from above
  std::vector<std::uint32_t> border;    // the border vertices, counter-clockwise, all at displacement 0
};

struct PatchOptions {
  std::uint32_t samples_along = 8;   // rows of vertices along the travel (at least 2)
  double distance_along_m = 0;       // where the patch starts on the path, for the tread's phase
  bool taper_back = true;            // the rut ramps in from zero at the back edge
  bool taper_front = true;           // and out at the front: a patch on its own meets the surface all round
};

// The displacement a patch makes, as a field over the plane: the section across the quad, the
// tread on the rut floor and the tapers at the ends, at any point (the stitcher samples it at
// the vertices it makes) or at quad coordinates u (across, 0 at the left edge) and v (along, 0 at
// the back edge). build_patch samples the same field.
struct PatchField {
  PatchQuad quad;
  CrossSection section;
  Tread tread;
  PatchOptions options;

  double at_uv(double u, double v) const;
  // 0 outside the quad.
  double at(Point2 p) const;
  // The tread at p (its coordinates also off the floor and without a tread, where its weight is
  // 0, so that they interpolate smoothly across a mesh); false outside the quad or for a section
  // without a floor.
  bool tread_at(Point2 p, TreadPoint& out) const;
  bool tread_at_uv(double u, double v, TreadPoint& out) const;  // at quad coordinates
};

// A plain rut of the given depth [m] with a low rim on each side, for quads that come with a
// depth only (`furrow stitch`): the rut spans the middle 60 % of the width, each rim 20 %.
PatchField plain_rut_field(const PatchQuad& quad, double depth_m, const PatchOptions& options = {});

// Where patches overlap, "deeper wins" (MODEL.md 2.3): the mesh module's rule.
using mesh::deeper_wins;

// Quad coordinates of p, by inverting the bilinear map; false when p is outside the quad.
bool quad_uv(const PatchQuad& quad, Point2 p, double& u, double& v);

// The fine mesh of one quad. Fails on a quad that is not convex and counter-clockwise, or a
// section that does not start and end at zero.
Result<PatchMesh> build_patch(const PatchQuad& quad, const CrossSection& section, const Tread& tread,
                              const PatchOptions& options = {});

// Signed area of the quad [m^2] (positive when counter-clockwise) and whether it is convex.
double signed_area(const PatchQuad& quad);
bool is_convex_ccw(const PatchQuad& quad);

// The part of a convex polygon inside the box [x0, x1] x [y0, y1] (Sutherland-Hodgman against its
// four sides); empty when they do not meet.
std::vector<Point2> clip_to_box(std::span<const Point2> polygon, double x0, double y0, double x1, double y1);

}  // namespace furrow::tracks

#pragma once
// The sea surface as a mesh for a renderer: a camera-centred grid whose spacing grows with the
// distance from the camera, each vertex on the sea surface (the same SeaSurface the ships feel:
// the drawn sea is the one they float on), with its normal from the surface's slope and a foam
// weight where the sea is steep (|grad eta| from 0.2 to 0.4, where crests begin to break),
// displaced horizontally as Gerstner waves (SurfaceGrid::choppiness).
// Vertices are relative to the camera, so floats keep their precision anywhere in the world.

#include <cstdint>
#include <vector>

#include "furrow/ocean/waves.h"

namespace furrow::ocean {

struct SurfaceMesh {
  std::vector<float> vertices;        // per vertex: x, y, z (camera-relative) [m], nx, ny, nz, foam
  std::vector<std::uint32_t> indices;  // triangles, counter-clockwise seen from above
  static constexpr std::size_t kStride = 7;
};

struct SurfaceGrid {
  double cam_x_m = 0, cam_y_m = 0, cam_z_m = 0;
  double sea_level_m = 0;
  double radius_m = 4000;
  int cells = 128;                     // per side
  // Gerstner's horizontal displacement, times this (0: the linear surface; 1: full orbits). It
  // sharpens crests and flattens troughs as a picture; the heights the ships feel are eta at the
  // undisplaced point, which the displaced surface carries to a nearby one (a few centimetres of
  // difference in moderate seas).
  double choppiness = 0.6;
  // The surface is kept inside this rectangle (the world's extent), in the sea's frame.
  double x0_m = -1e30, y0_m = -1e30, x1_m = 1e30, y1_m = 1e30;
};

SurfaceMesh build_surface_mesh(const SeaSurface& sea, const SurfaceGrid& grid, double t_s);

}  // namespace furrow::ocean

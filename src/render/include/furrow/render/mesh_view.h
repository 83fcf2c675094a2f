#pragma once
// A picture of a triangle mesh (a stitched tile, a patch): shaded faces, coloured by a label per
// triangle (0 terrain, 1 patch), with the wireframe drawn over them, like the seed's figure 3.11.
// Needs a current GL context (GlContext). Orbit camera around a focus point.

#include <cstdint>
#include <span>

#include "furrow/render/image.h"
#include "furrow/terrain_db/result.h"

namespace furrow::render {

struct MeshView {
  std::uint32_t width = 1200, height = 800;
  double focus_x = 0, focus_y = 0, focus_z = 0;  // what the camera looks at [m]
  double distance_m = 10;
  double yaw_deg = -60, pitch_deg = 35;          // camera direction seen from the focus
  double fov_y_deg = 35;
  double z_exaggeration = 1;                     // vertical scale (ruts are shallow)
  bool wireframe = true;
};

// xyz: 3 floats per vertex, relative to any origin you like (subtract a large one: floats);
// triangles: 3 indices each; labels: one per triangle (may be empty).
Result<Image> render_mesh_view(std::span<const float> xyz, std::span<const std::uint32_t> triangles,
                               std::span<const std::uint8_t> labels, const MeshView& view);

}  // namespace furrow::render

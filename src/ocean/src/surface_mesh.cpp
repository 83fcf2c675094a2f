#include "furrow/ocean/surface_mesh.h"

#include <algorithm>
#include <cmath>

namespace furrow::ocean {

SurfaceMesh build_surface_mesh(const SeaSurface& sea, const SurfaceGrid& g, double t) {
  SurfaceMesh m;
  const int n = std::clamp(g.cells, 2, 2048);
  // Grid coordinate u in [-1, 1] to metres: spacing 0.15 R (2 / n) at the camera, growing
  // linearly to 1.85 R (2 / n) at the rim.
  auto offset = [&](int i) {
    const double u = -1 + 2.0 * i / n;
    return g.radius_m * u * (0.15 + 0.85 * std::abs(u));
  };
  const auto row = static_cast<std::size_t>(n + 1);
  m.vertices.reserve(row * row * SurfaceMesh::kStride);
  for (int j = 0; j <= n; ++j)
    for (int i = 0; i <= n; ++i) {
      const double x = std::clamp(g.cam_x_m + offset(i), g.x0_m, g.x1_m), y = std::clamp(g.cam_y_m + offset(j), g.y0_m, g.y1_m);
      const SeaSurface::Point p = sea.surface(x, y, t);
      const double eta = p.eta_m, dx = p.slope_x, dy = p.slope_y, hx = p.shift_x_m, hy = p.shift_y_m;
      const double len = std::sqrt(dx * dx + dy * dy + 1);
      const double steep = std::sqrt(dx * dx + dy * dy);
      const double f = std::clamp((steep - 0.2) / 0.2, 0.0, 1.0);
      const double px = x - g.choppiness * hx, py = y - g.choppiness * hy;
      for (double v : {px - g.cam_x_m, py - g.cam_y_m, g.sea_level_m + eta - g.cam_z_m, -dx / len, -dy / len, 1 / len, f * f * (3 - 2 * f)})
        m.vertices.push_back(static_cast<float>(v));
    }
  m.indices.reserve(static_cast<std::size_t>(n) * static_cast<std::size_t>(n) * 6);
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      const auto a = static_cast<std::uint32_t>(static_cast<std::size_t>(j) * row + static_cast<std::size_t>(i));
      const auto b = a + 1, c = a + static_cast<std::uint32_t>(row), d = c + 1;
      for (std::uint32_t v : {a, b, d, a, d, c}) m.indices.push_back(v);
    }
  return m;
}

}  // namespace furrow::ocean

#include "furrow/mesh/mesh.h"

namespace furrow::mesh {

TriMesh grid_mesh(std::span<const float> h, std::uint32_t nx, std::uint32_t ny, double sx, double sy, double ox, double oy) {
  TriMesh m;
  m.vertices.reserve(std::size_t{nx} * ny);
  for (std::uint32_t j = 0; j < ny; ++j)
    for (std::uint32_t i = 0; i < nx; ++i)
      m.vertices.push_back({ox + i * sx, oy + j * sy, static_cast<double>(h[std::size_t{j} * nx + i])});
  m.triangles.reserve(std::size_t{2} * (nx - 1) * (ny - 1));
  for (std::uint32_t j = 0; j + 1 < ny; ++j)
    for (std::uint32_t i = 0; i + 1 < nx; ++i) {
      const std::uint32_t a = j * nx + i, b = a + 1, c = a + nx + 1, d = a + nx;
      m.triangles.push_back({a, b, c});  // south-west to north-east diagonal
      m.triangles.push_back({a, c, d});
    }
  return m;
}

}  // namespace furrow::mesh

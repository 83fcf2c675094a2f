#pragma once
// A wavy height grid as a mesh: the terrain the stitcher's and the mesh module's tests cut and break.

#include <cmath>
#include <cstdint>
#include <vector>

#include "furrow/mesh/mesh.h"

namespace furrow::test {

inline mesh::TriMesh wavy_grid(std::uint32_t n, double spacing) {
  std::vector<float> h(std::size_t{n} * n);
  for (std::uint32_t j = 0; j < n; ++j)
    for (std::uint32_t i = 0; i < n; ++i)
      h[std::size_t{j} * n + i] = static_cast<float>(std::sin(i * 0.37) + 0.5 * std::cos(j * 0.23) + 0.01 * i);
  return mesh::grid_mesh(h, n, n, spacing, spacing);
}

}  // namespace furrow::test

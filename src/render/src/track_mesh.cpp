#include "furrow/render/track_mesh.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>

namespace furrow::render {

TrackTileMesh make_track_tile_mesh(std::uint64_t key, const mesh::TriMesh& m, double cx, double cy, double w, double h,
                                   const std::function<double(double, double)>& terrain_z, double skirt_m) {
  TrackTileMesh t;
  t.key = key;
  t.origin_x_m = cx, t.origin_y_m = cy;
  double zmin = std::numeric_limits<double>::infinity();
  for (const auto& v : m.vertices) zmin = std::min(zmin, v.z);
  t.origin_z_m = std::isfinite(zmin) ? zmin - skirt_m : 0.0;
  t.x0_m = cx, t.y0_m = cy, t.x1_m = cx + w, t.y1_m = cy + h;
  // Area-weighted vertex normals.
  std::vector<mesh::Vec3> normals(m.vertices.size());
  for (const auto& tri : m.triangles) {
    const auto& a = m.vertices[tri[0]];
    const auto& b = m.vertices[tri[1]];
    const auto& c = m.vertices[tri[2]];
    const double ux = b.x - a.x, uy = b.y - a.y, uz = b.z - a.z, vx = c.x - a.x, vy = c.y - a.y, vz = c.z - a.z;
    const mesh::Vec3 n{uy * vz - uz * vy, uz * vx - ux * vz, ux * vy - uy * vx};
    for (std::uint32_t k : tri) normals[k].x += n.x, normals[k].y += n.y, normals[k].z += n.z;
  }
  auto push = [&](const mesh::Vec3& p, const mesh::Vec3& n, double offset) {
    const double len = std::sqrt(n.x * n.x + n.y * n.y + n.z * n.z);
    for (double v : {p.x, p.y, p.z - t.origin_z_m, len > 0 ? n.x / len : 0.0, len > 0 ? n.y / len : 0.0, len > 0 ? n.z / len : 1.0, offset})
      t.vertices.push_back(static_cast<float>(v));
  };
  for (std::size_t k = 0; k < m.vertices.size(); ++k) push(m.vertices[k], normals[k], m.vertices[k].z - terrain_z(m.vertices[k].x, m.vertices[k].y));
  // Each triangle (and later its skirt quad) goes to the block its first vertex lies in.
  constexpr std::uint32_t B = TrackTileMesh::kBlocks;
  std::vector<std::vector<std::uint32_t>> by_block(B * B);
  auto block_of = [&](std::uint32_t v) {
    const auto& p = m.vertices[v];
    const auto bx = static_cast<std::uint32_t>(std::clamp(p.x / w * B, 0.0, B - 1.0));  // positions from the corner
    const auto by = static_cast<std::uint32_t>(std::clamp(p.y / h * B, 0.0, B - 1.0));
    return by * B + bx;
  };
  for (const auto& tri : m.triangles) {
    auto& list = by_block[block_of(tri[0])];
    for (std::uint32_t k : tri) list.push_back(k);
  }
  // Skirts: below each border edge (an edge of one triangle), a quad skirt_m deep.
  if (skirt_m > 0) {
    std::map<std::pair<std::uint32_t, std::uint32_t>, int> uses;
    for (const auto& tri : m.triangles)
      for (std::size_t k = 0; k < 3; ++k) ++uses[std::minmax(tri[k], tri[(k + 1) % 3])];
    std::map<std::uint32_t, std::uint32_t> below;  // a border vertex's copy under it
    auto under = [&](std::uint32_t v) {
      auto it = below.find(v);
      if (it != below.end()) return it->second;
      const auto index = static_cast<std::uint32_t>(t.vertices.size() / TrackTileMesh::kStride);
      mesh::Vec3 p = m.vertices[v];
      p.z -= skirt_m;
      push(p, normals[v], 0.0);
      return below[v] = index;
    };
    for (const auto& [edge, count] : uses) {
      if (count != 1) continue;
      const std::uint32_t a = edge.first, b = edge.second, a2 = under(a), b2 = under(b);
      auto& list = by_block[block_of(a)];
      for (std::uint32_t v : {a, b, b2, a, b2, a2}) list.push_back(v);
    }
  }
  for (const auto& list : by_block) {
    if (list.empty()) continue;
    TrackTileMesh::Block b;
    b.first = static_cast<std::uint32_t>(t.indices.size());
    b.count = static_cast<std::uint32_t>(list.size());
    for (int k = 0; k < 3; ++k) b.lo[k] = std::numeric_limits<float>::infinity(), b.hi[k] = -std::numeric_limits<float>::infinity();
    for (std::uint32_t v : list) {
      t.indices.push_back(v);
      for (std::size_t k = 0; k < 3; ++k) {
        const float c = t.vertices[std::size_t{v} * TrackTileMesh::kStride + k];
        b.lo[k] = std::min(b.lo[k], c), b.hi[k] = std::max(b.hi[k], c);
      }
    }
    t.blocks.push_back(b);
  }
  return t;
}

}  // namespace furrow::render

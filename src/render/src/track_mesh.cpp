#include "furrow/render/track_mesh.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>

namespace furrow::render {

namespace {

// Whether a triangle is the terrain's own: corners on grid samples of one grid cell, at the
// untracked height. Sets that cell's lower-left sample.
bool terrain_triangle(const mesh::TriMesh& m, const std::array<std::uint32_t, 3>& tri, const TrackTileFrame& f,
                      const std::vector<double>& offset, std::int64_t& i0, std::int64_t& j0) {
  std::int64_t lo_i = std::numeric_limits<std::int64_t>::max(), hi_i = std::numeric_limits<std::int64_t>::min();
  std::int64_t lo_j = lo_i, hi_j = hi_i;
  for (std::uint32_t v : tri) {
    if (!(std::abs(offset[v]) < 1e-3)) return false;
    const double fi = m.vertices[v].x / f.spacing_x_m, fj = m.vertices[v].y / f.spacing_y_m;
    if (!(std::abs(fi) < 1e9 && std::abs(fj) < 1e9)) return false;
    const double ri = std::round(fi), rj = std::round(fj);
    if (std::abs(fi - ri) > 1e-4 || std::abs(fj - rj) > 1e-4) return false;
    const auto ii = static_cast<std::int64_t>(ri), jj = static_cast<std::int64_t>(rj);
    lo_i = std::min(lo_i, ii), hi_i = std::max(hi_i, ii), lo_j = std::min(lo_j, jj), hi_j = std::max(hi_j, jj);
  }
  i0 = lo_i, j0 = lo_j;
  return hi_i - lo_i <= 1 && hi_j - lo_j <= 1 && lo_i >= 0 && lo_j >= 0;
}

}  // namespace

TrackTileMesh make_track_tile_mesh(std::uint64_t key, const mesh::TriMesh& m, const TrackTileFrame& f,
                                   const std::function<double(double, double)>& terrain_z, double skirt_m,
                                   std::span<const TreadVertex> tread) {
  TrackTileMesh t;
  t.key = key;
  t.surface_triangles = m.triangles.size();
  const std::uint32_t cells_x = std::max(f.width, 2u) - 1, cells_y = std::max(f.height, 2u) - 1;  // grid cells
  const double w = cells_x * f.spacing_x_m, h = cells_y * f.spacing_y_m;
  t.origin_x_m = f.corner_x_m, t.origin_y_m = f.corner_y_m;
  t.x0_m = f.corner_x_m, t.y0_m = f.corner_y_m, t.x1_m = f.corner_x_m + w, t.y1_m = f.corner_y_m + h;
  // Mask cells of c x c grid cells (edges on the grid's lines), at most kCells a side.
  constexpr std::uint32_t K = TrackTileMesh::kCells;
  const std::uint32_t c = std::max((std::max(cells_x, cells_y) + K - 1) / K, 1u);
  const std::uint32_t nx = (cells_x + c - 1) / c, ny = (cells_y + c - 1) / c;
  t.cell_x_m = c * f.spacing_x_m, t.cell_y_m = c * f.spacing_y_m;

  std::vector<double> offset(m.vertices.size());
  for (std::size_t k = 0; k < m.vertices.size(); ++k) offset[k] = m.vertices[k].z - terrain_z(m.vertices[k].x, m.vertices[k].y);
  // Mark the cells the tracks changed; remember each terrain triangle's cell.
  auto cell_index = [](double v, double size, std::uint32_t n) {
    const double q = std::floor(v / size);
    return static_cast<std::uint32_t>(std::clamp(std::isfinite(q) ? q : 0.0, 0.0, n - 1.0));
  };
  constexpr std::uint32_t kTracked = ~0u;
  std::vector<std::uint32_t> cell_of(m.triangles.size(), kTracked);  // a terrain triangle's cell
  for (std::size_t k = 0; k < m.triangles.size(); ++k) {
    const auto& tri = m.triangles[k];
    std::int64_t i0 = 0, j0 = 0;
    if (terrain_triangle(m, tri, f, offset, i0, j0)) {
      const auto cx = std::min(static_cast<std::uint32_t>(i0 / c), nx - 1), cy = std::min(static_cast<std::uint32_t>(j0 / c), ny - 1);
      cell_of[k] = cy * K + cx;
      continue;
    }
    double lo_x = std::numeric_limits<double>::infinity(), hi_x = -lo_x, lo_y = lo_x, hi_y = -lo_x;
    for (std::uint32_t v : tri) {
      lo_x = std::min(lo_x, m.vertices[v].x), hi_x = std::max(hi_x, m.vertices[v].x);
      lo_y = std::min(lo_y, m.vertices[v].y), hi_y = std::max(hi_y, m.vertices[v].y);
    }
    const std::uint32_t x0 = cell_index(lo_x - f.spacing_x_m, t.cell_x_m, nx), x1 = cell_index(hi_x + f.spacing_x_m, t.cell_x_m, nx);
    const std::uint32_t y0 = cell_index(lo_y - f.spacing_y_m, t.cell_y_m, ny), y1 = cell_index(hi_y + f.spacing_y_m, t.cell_y_m, ny);
    for (std::uint32_t cy = y0; cy <= y1; ++cy)
      for (std::uint32_t cx = x0; cx <= x1; ++cx) t.mask[cy] |= 1u << cx;
  }
  auto marked = [&](std::uint32_t cell) { return (t.mask[cell / K] >> (cell % K) & 1u) != 0; };
  std::vector<std::array<std::uint32_t, 3>> kept;
  std::vector<bool> tracked_vertex(m.vertices.size(), false);  // a corner of a triangle the tracks changed
  for (std::size_t k = 0; k < m.triangles.size(); ++k) {
    if (cell_of[k] == kTracked)
      for (std::uint32_t v : m.triangles[k]) tracked_vertex[v] = true;
    if (cell_of[k] == kTracked || marked(cell_of[k])) kept.push_back(m.triangles[k]);
  }
  if (kept.empty()) return t;

  // Vertices: the kept triangles' (area-weighted normals over the kept triangles).
  std::vector<std::uint32_t> remap(m.vertices.size(), ~0u);
  std::vector<mesh::Vec3> normals;
  std::vector<std::uint32_t> source;  // new vertex -> surface vertex
  for (auto& tri : kept) {
    for (std::uint32_t& v : tri) {
      if (remap[v] == ~0u) remap[v] = static_cast<std::uint32_t>(source.size()), source.push_back(v);
      v = remap[v];
    }
  }
  normals.resize(source.size());
  double zmin = std::numeric_limits<double>::infinity();
  for (std::uint32_t v : source) zmin = std::min(zmin, m.vertices[v].z);
  t.origin_z_m = std::isfinite(zmin) ? zmin - skirt_m : 0.0;
  for (const auto& tri : kept) {
    const auto& a = m.vertices[source[tri[0]]];
    const auto& b = m.vertices[source[tri[1]]];
    const auto& cc = m.vertices[source[tri[2]]];
    const double ux = b.x - a.x, uy = b.y - a.y, uz = b.z - a.z, vx = cc.x - a.x, vy = cc.y - a.y, vz = cc.z - a.z;
    const mesh::Vec3 n{uy * vz - uz * vy, uz * vx - ux * vz, ux * vy - uy * vx};
    for (std::uint32_t k : tri) normals[k].x += n.x, normals[k].y += n.y, normals[k].z += n.z;
  }
  const bool has_tread = tread.size() == m.vertices.size();
  auto push = [&](const mesh::Vec3& p, const mesh::Vec3& n, double off, std::uint32_t surface_vertex) {
    const double len = std::sqrt(n.x * n.x + n.y * n.y + n.z * n.z);
    for (double v : {p.x, p.y, p.z - t.origin_z_m, len > 0 ? n.x / len : 0.0, len > 0 ? n.y / len : 0.0, len > 0 ? n.z / len : 1.0, off})
      t.vertices.push_back(static_cast<float>(v));
    const TreadVertex tv = has_tread ? tread[surface_vertex] : TreadVertex{};
    for (float v : {tv.across, tv.along_m, tv.depth_m, tv.width_m, tv.dir_x, tv.dir_y}) t.vertices.push_back(v);
  };
  // Untracked ground takes the clipmap's normal, the central differences of the grid at the sample
  // (the clipmap interpolates them bilinearly, which along a cell's edge is what the mesh's
  // interpolation gives): no seam where the mesh meets the clipmap, where a slope's colour turns
  // to rock at a threshold, however little the triangles' own normals differ.
  for (std::size_t k = 0; k < source.size(); ++k) {
    const mesh::Vec3& p = m.vertices[source[k]];
    if (!tracked_vertex[source[k]]) {
      const double sx = f.spacing_x_m, sy = f.spacing_y_m;
      const double x0 = std::max(p.x - sx, 0.0), x1 = std::min(p.x + sx, w), y0 = std::max(p.y - sy, 0.0), y1 = std::min(p.y + sy, h);
      const double gx = x1 > x0 ? (terrain_z(x1, p.y) - terrain_z(x0, p.y)) / (x1 - x0) : 0.0;
      const double gy = y1 > y0 ? (terrain_z(p.x, y1) - terrain_z(p.x, y0)) / (y1 - y0) : 0.0;
      normals[k] = {-gx, -gy, 1.0};
    }
    push(p, normals[k], offset[source[k]], source[k]);
  }
  // Each triangle (and later its skirt quad) goes to the culling block its first vertex lies in.
  constexpr std::uint32_t B = TrackTileMesh::kBlocks;
  std::vector<std::vector<std::uint32_t>> by_block(B * B);
  auto block_of = [&](std::uint32_t v) {
    const auto& p = m.vertices[source[v]];
    const auto bx = static_cast<std::uint32_t>(std::clamp(p.x / w * B, 0.0, B - 1.0));  // positions from the corner
    const auto by = static_cast<std::uint32_t>(std::clamp(p.y / h * B, 0.0, B - 1.0));
    return by * B + bx;
  };
  for (const auto& tri : kept) {
    auto& list = by_block[block_of(tri[0])];
    for (std::uint32_t k : tri) list.push_back(k);
  }
  // Skirts: below each border edge of the kept part (an edge of one kept triangle), a quad
  // skirt_m deep.
  if (skirt_m > 0) {
    std::vector<std::uint64_t> edges;  // (lower vertex, higher vertex) of every kept triangle's edges
    edges.reserve(kept.size() * 3);
    for (const auto& tri : kept)
      for (std::size_t k = 0; k < 3; ++k) {
        const auto [a, b] = std::minmax(tri[k], tri[(k + 1) % 3]);
        edges.push_back((std::uint64_t{a} << 32) | b);
      }
    std::sort(edges.begin(), edges.end());
    std::map<std::uint32_t, std::uint32_t> below;  // a border vertex's copy under it
    auto under = [&](std::uint32_t v) {
      auto it = below.find(v);
      if (it != below.end()) return it->second;
      const auto index = static_cast<std::uint32_t>(t.vertices.size() / TrackTileMesh::kStride);
      mesh::Vec3 p = m.vertices[source[v]];
      p.z -= skirt_m;
      push(p, normals[v], 0.0, source[v]);
      return below[v] = index;
    };
    for (std::size_t k = 0; k < edges.size();) {
      std::size_t e = k + 1;
      while (e < edges.size() && edges[e] == edges[k]) ++e;
      if (e - k == 1) {
        const auto a = static_cast<std::uint32_t>(edges[k] >> 32), b = static_cast<std::uint32_t>(edges[k] & 0xffffffffu);
        const std::uint32_t a2 = under(a), b2 = under(b);
        auto& list = by_block[block_of(a)];
        for (std::uint32_t v : {a, b, b2, a, b2, a2}) list.push_back(v);
      }
      k = e;
    }
  }
  // Each block's triangles in Morton order of their centroids, and the vertices numbered in the
  // order the index stream first uses them: a software rasteriser's small direct-mapped vertex
  // cache (see lod::build_level_mesh) then finds a triangle's corners among the last vertices it
  // shaded (the stitcher's order shaded each vertex of a trail's mesh about 2.7 times on llvmpipe).
  auto spread = [](std::uint32_t v) {  // the low 16 bits of v to the even bits
    v &= 0xffffu;
    v = (v | (v << 8)) & 0x00ff00ffu;
    v = (v | (v << 4)) & 0x0f0f0f0fu;
    v = (v | (v << 2)) & 0x33333333u;
    return (v | (v << 1)) & 0x55555555u;
  };
  for (auto& list : by_block) {
    std::vector<std::pair<std::uint32_t, std::uint32_t>> order;  // (Morton key, first index)
    order.reserve(list.size() / 3);
    for (std::size_t k = 0; k + 2 < list.size(); k += 3) {
      double cx = 0, cy = 0;
      for (std::size_t corner = 0; corner < 3; ++corner) {
        cx += static_cast<double>(t.vertices[std::size_t{list[k + corner]} * TrackTileMesh::kStride]) / 3.0;
        cy += static_cast<double>(t.vertices[std::size_t{list[k + corner]} * TrackTileMesh::kStride + 1]) / 3.0;
      }
      const auto qx = static_cast<std::uint32_t>(std::clamp(cx / w * 65535.0, 0.0, 65535.0));
      const auto qy = static_cast<std::uint32_t>(std::clamp(cy / h * 65535.0, 0.0, 65535.0));
      order.emplace_back(spread(qx) | (spread(qy) << 1), static_cast<std::uint32_t>(k));
    }
    std::stable_sort(order.begin(), order.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
    std::vector<std::uint32_t> sorted;
    sorted.reserve(list.size());
    for (const auto& [morton, k] : order) sorted.insert(sorted.end(), {list[k], list[k + 1], list[k + 2]});
    list = std::move(sorted);
  }
  {
    constexpr auto kUnset = std::numeric_limits<std::uint32_t>::max();
    std::vector<std::uint32_t> renumbered(t.vertices.size() / TrackTileMesh::kStride, kUnset);
    std::vector<float> vertices;
    vertices.reserve(t.vertices.size());
    for (auto& list : by_block)
      for (std::uint32_t& v : list) {
        if (renumbered[v] == kUnset) {
          renumbered[v] = static_cast<std::uint32_t>(vertices.size() / TrackTileMesh::kStride);
          const auto from = t.vertices.begin() + static_cast<std::ptrdiff_t>(std::size_t{v} * TrackTileMesh::kStride);
          vertices.insert(vertices.end(), from, from + TrackTileMesh::kStride);
        }
        v = renumbered[v];
      }
    t.vertices = std::move(vertices);  // every vertex is a kept triangle's or a skirt's: none is dropped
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
        const float coord = t.vertices[std::size_t{v} * TrackTileMesh::kStride + k];
        b.lo[k] = std::min(b.lo[k], coord), b.hi[k] = std::max(b.hi[k], coord);
      }
    }
    t.blocks.push_back(b);
  }
  return t;
}

}  // namespace furrow::render

#include "furrow/ships/hull.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <map>
#include <numbers>
#include <optional>
#include <vector>

#include "furrow/mesh/mesh_io.h"
#include "common.h"

namespace furrow::ships {

Result<Hull> make_hull(mesh::TriMesh m, const HullOptions& o) {
  if (m.triangles.empty() || m.vertices.empty()) return invalid("the hull mesh is empty");
  if (!(o.scale > 0) || !std::isfinite(o.scale)) return invalid("the hull's scale must be positive");
  for (double r : o.rotate_deg)
    if (!std::isfinite(r)) return invalid("the hull's rotation must be finite");
  // Turn (x, then y, then z) and scale.
  const double rx = o.rotate_deg[0] * std::numbers::pi / 180, ry = o.rotate_deg[1] * std::numbers::pi / 180,
               rz = o.rotate_deg[2] * std::numbers::pi / 180;
  for (auto& v : m.vertices) {
    if (!std::isfinite(v.x) || !std::isfinite(v.y) || !std::isfinite(v.z)) return invalid("the hull mesh has a vertex that is not finite");
    double x = v.x, y = v.y * std::cos(rx) - v.z * std::sin(rx), z = v.y * std::sin(rx) + v.z * std::cos(rx);
    double x2 = x * std::cos(ry) + z * std::sin(ry), z2 = -x * std::sin(ry) + z * std::cos(ry);
    x = x2, z = z2;
    x2 = x * std::cos(rz) - y * std::sin(rz);
    const double y2 = x * std::sin(rz) + y * std::cos(rz);
    v = {x2 * o.scale, y2 * o.scale, z * o.scale};
  }
  // Closed and consistently oriented: every directed edge once, its reverse once.
  std::map<std::pair<std::uint32_t, std::uint32_t>, int> directed;
  for (const auto& t : m.triangles) {
    for (std::uint32_t i : t)
      if (i >= m.vertices.size()) return invalid("the hull mesh has a face with a vertex index out of range");
    if (t[0] == t[1] || t[1] == t[2] || t[0] == t[2]) continue;  // degenerate: no area, no edge
    for (std::size_t k = 0; k < 3; ++k)
      if (++directed[{t[k], t[(k + 1) % 3]}] > 1) return invalid("the hull mesh has faces oriented against their neighbours (or an edge shared by more than two faces)");
  }
  for (const auto& [e, n] : directed)
    if (!directed.count({e.second, e.first})) return invalid("the hull mesh is open: an edge belongs to one face only (a hole)");
  // One shell: faces connected through their edges.
  std::vector<std::uint32_t> parent(m.vertices.size());
  for (std::uint32_t i = 0; i < parent.size(); ++i) parent[i] = i;
  auto find = [&](std::uint32_t i) {
    while (parent[i] != i) i = parent[i] = parent[parent[i]];
    return i;
  };
  std::vector<bool> used(m.vertices.size(), false);
  for (const auto& t : m.triangles)
    for (std::size_t k = 0; k < 3; ++k) {
      used[t[k]] = true;
      parent[find(t[k])] = find(t[(k + 1) % 3]);
    }
  std::uint32_t root = UINT32_MAX;
  for (std::uint32_t i = 0; i < used.size(); ++i) {
    if (!used[i]) continue;
    if (root == UINT32_MAX) root = find(i);
    else if (find(i) != root) return invalid("the hull mesh has several shells (give one closed hull)");
  }
  Hull h;
  double zmin = INFINITY, zmax = -INFINITY;
  h.x_min = h.y_min = INFINITY;
  h.x_max = h.y_max = -INFINITY;
  for (std::uint32_t i = 0; i < used.size(); ++i) {
    if (!used[i]) continue;
    const auto& v = m.vertices[i];
    h.x_min = std::min(h.x_min, v.x), h.x_max = std::max(h.x_max, v.x);
    h.y_min = std::min(h.y_min, v.y), h.y_max = std::max(h.y_max, v.y);
    zmin = std::min(zmin, v.z), zmax = std::max(zmax, v.z);
  }
  for (auto& v : m.vertices) v.z -= zmin;
  h.length_m = h.x_max - h.x_min;
  h.beam_m = h.y_max - h.y_min;
  h.depth_m = zmax - zmin;
  double v6 = 0;
  for (const auto& t : m.triangles) v6 += dot(m.vertices[t[0]], cross(m.vertices[t[1]], m.vertices[t[2]]));
  h.volume_m3 = v6 / 6;
  if (!(h.length_m > 0 && h.beam_m > 0 && h.depth_m > 0)) return invalid("the hull mesh is flat");
  if (h.volume_m3 <= 0) return invalid("the hull mesh is inside out (its faces point inwards)");
  h.mesh = std::move(m);
  return h;
}

Result<Hull> load_hull(const std::string& path, const HullOptions& options) {
  auto m = mesh::read_mesh(path);
  if (!m) return m.error();
  auto h = make_hull(std::move(*m), options);
  if (!h) return make_error(h.error().code, path + ": " + h.error().message);
  return h;
}

mesh::TriMesh box_mesh(double l, double b, double d) {
  mesh::TriMesh m;
  for (int k = 0; k < 8; ++k) m.vertices.push_back({(k & 1 ? 0.5 : -0.5) * l, (k & 2 ? 0.5 : -0.5) * b, k & 4 ? d : 0.0});
  m.triangles = {{0, 2, 1}, {1, 2, 3}, {4, 5, 6}, {5, 7, 6}, {0, 1, 4}, {1, 5, 4}, {2, 6, 3}, {3, 6, 7}, {0, 4, 2}, {2, 4, 6}, {1, 3, 5}, {3, 7, 5}};
  return m;
}

mesh::TriMesh wigley_mesh(double l, double b, double t, double d, int nx, int nz) {
  // Half-breadth at (x, z): Wigley below the draft, the waterline's breadth above it (wall-sided).
  auto half = [&](double x, double z) {
    const double xi = 2 * x / l, zeta = std::min(z, t) / t;
    return b / 2 * (1 - xi * xi) * (1 - (1 - zeta) * (1 - zeta));
  };
  // z measured up from the keel here; Wigley's (1 - (z/T)^2) with z down from the waterline is
  // (1 - (1 - zeta)^2) with zeta up from the keel.
  mesh::TriMesh m;
  const int nzz = nz + 2;  // rows of vertices: keel .. draft (nz panels), then the deck
  auto zrow = [&](int k) { return k <= nz ? t * k / nz : d; };
  // Vertex (i, k, side): x from aft to fore; the keel row and both ends collapse to the centreline.
  auto id = [&](int i, int k, int side) { return static_cast<std::uint32_t>((side * (nx + 1) + i) * nzz + k); };
  for (int side = 0; side < 2; ++side)
    for (int i = 0; i <= nx; ++i)
      for (int k = 0; k < nzz; ++k) {
        const double x = -l / 2 + l * i / nx, z = zrow(k);
        const double y = half(x, z);
        m.vertices.push_back({x, side == 0 ? y : -y, z});
      }
  auto tri = [&](std::uint32_t a, std::uint32_t b2, std::uint32_t c) {
    const auto& A = m.vertices[a];
    const auto& B = m.vertices[b2];
    const auto& C = m.vertices[c];
    const mesh::Vec3 n = cross(sub(B, A), sub(C, A));
    // A face in the centre plane (where the keel meets the stem) would be a fin both sides make.
    const bool centre = std::abs(A.y) < 1e-12 && std::abs(B.y) < 1e-12 && std::abs(C.y) < 1e-12;
    if (dot(n, n) > 1e-24 && !centre) m.triangles.push_back({a, b2, c});
  };
  // Sides: port (y > 0) faces +y; starboard mirrored.
  for (int i = 0; i < nx; ++i)
    for (int k = 0; k + 1 < nzz; ++k) {
      tri(id(i, k, 0), id(i + 1, k + 1, 0), id(i + 1, k, 0));
      tri(id(i, k, 0), id(i, k + 1, 0), id(i + 1, k + 1, 0));
      tri(id(i, k, 1), id(i + 1, k, 1), id(i + 1, k + 1, 1));
      tri(id(i, k, 1), id(i + 1, k + 1, 1), id(i, k + 1, 1));
    }
  // Deck: between the two top rows, facing up.
  for (int i = 0; i < nx; ++i) {
    tri(id(i, nzz - 1, 0), id(i + 1, nzz - 1, 1), id(i + 1, nzz - 1, 0));
    tri(id(i, nzz - 1, 0), id(i, nzz - 1, 1), id(i + 1, nzz - 1, 1));
  }
  // Weld the centreline (keel row, both ends) so the two sides share those vertices.
  std::map<std::tuple<double, double, double>, std::uint32_t> weld;
  std::vector<std::uint32_t> remap(m.vertices.size());
  mesh::TriMesh out;
  for (std::uint32_t v = 0; v < m.vertices.size(); ++v) {
    const auto& p = m.vertices[v];
    auto [it, fresh] = weld.try_emplace(std::make_tuple(p.x, std::abs(p.y) < 1e-12 ? 0.0 : p.y, p.z), static_cast<std::uint32_t>(out.vertices.size()));
    if (fresh) out.vertices.push_back({p.x, std::abs(p.y) < 1e-12 ? 0.0 : p.y, p.z});
    remap[v] = it->second;
  }
  for (const auto& f : m.triangles) {
    const std::array<std::uint32_t, 3> g{remap[f[0]], remap[f[1]], remap[f[2]]};
    if (g[0] != g[1] && g[1] != g[2] && g[0] != g[2]) out.triangles.push_back(g);
  }
  return out;
}

namespace {
// "AxBxC": exactly `count` positive finite numbers separated by 'x'.
std::optional<std::vector<double>> sizes(const std::string& text, std::size_t count) {
  std::vector<double> out;
  std::size_t pos = 0;
  while (true) {
    const std::size_t end = text.find('x', pos);
    const std::string part = text.substr(pos, end == std::string::npos ? std::string::npos : end - pos);
    char* stop = nullptr;
    const double v = std::strtod(part.c_str(), &stop);
    if (part.empty() || *stop != '\0' || !std::isfinite(v) || !(v > 0)) return std::nullopt;
    out.push_back(v);
    if (end == std::string::npos) break;
    pos = end + 1;
  }
  if (out.size() != count) return std::nullopt;
  return out;
}
}  // namespace

Result<Hull> open_hull(const std::string& spec, const HullOptions& o) {
  if (spec.rfind("box:", 0) == 0) {
    auto v = sizes(spec.substr(4), 3);
    if (!v) return make_error(ErrorCode::kInvalidArgument, "box:LxBxD needs three positive sizes in metres, not '" + spec.substr(0, 60) + "'");
    return make_hull(box_mesh((*v)[0], (*v)[1], (*v)[2]), o);
  }
  if (spec.rfind("wigley:", 0) == 0) {
    auto v = sizes(spec.substr(7), 4);
    if (!v || (*v)[3] < (*v)[2]) return make_error(ErrorCode::kInvalidArgument, "wigley:LxBxTxD needs four positive sizes in metres and D >= T, not '" + spec.substr(0, 60) + "'");
    return make_hull(wigley_mesh((*v)[0], (*v)[1], (*v)[2], (*v)[3], 80, 24), o);
  }
  return load_hull(spec, o);
}

}  // namespace furrow::ships

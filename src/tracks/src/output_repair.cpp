// Sliver flips for rounded output (stitcher.h lists the stitcher's translation units).

#include "stitcher.h"

namespace furrow::tracks::detail {

// A triangle thinner than min_height, or one that turns over when its corners are rounded to
// 32-bit floats (a vertex within rounding distance of the opposite edge: a near-incidence the
// exact arithmetic kept apart), is removed by flipping its longest edge with the neighbour
// across it. Returns the flips made.
std::uint64_t remove_slivers(TriMesh& m, std::vector<std::uint8_t>& label, std::size_t check_upto, double min_height,
                             const StitchOptions& options) {
  auto rx = [&](double v) { return round_output(v, options.output_origin_x, options.output_grid_m); };
  auto ry = [&](double v) { return round_output(v, options.output_origin_y, options.output_grid_m); };
  auto good = [&](std::uint32_t a, std::uint32_t b, std::uint32_t c) {
    const Vec3 &p = m.vertices[a], &q = m.vertices[b], &w = m.vertices[c];
    const double area2 = (q.x - p.x) * (w.y - p.y) - (q.y - p.y) * (w.x - p.x);
    const double l2 = std::max({(q.x - p.x) * (q.x - p.x) + (q.y - p.y) * (q.y - p.y), (w.x - q.x) * (w.x - q.x) + (w.y - q.y) * (w.y - q.y),
                                (p.x - w.x) * (p.x - w.x) + (p.y - w.y) * (p.y - w.y)});
    if (!(area2 > 0) || area2 * area2 < min_height * min_height * l2) return false;
    return orient2d(rx(p.x), ry(p.y), rx(q.x), ry(q.y), rx(w.x), ry(w.y)) > 0;
  };
  std::vector<std::uint32_t> bad;
  for (std::uint32_t t = 0; t < check_upto; ++t)
    if (!good(m.triangles[t][0], m.triangles[t][1], m.triangles[t][2])) bad.push_back(t);
  if (bad.empty()) return 0;
  // The neighbourhood: the triangles around the bad triangles' corners (a flip only touches the
  // triangle across an edge, which shares two corners).
  std::vector<std::uint8_t> near(m.vertices.size(), 0);
  for (std::uint32_t t : bad)
    for (std::uint32_t v : m.triangles[t]) near[v] = 1;
  EdgeMap directed(bad.size() * 64);  // (a, b) -> the triangle with edge a -> b
  auto dkey = [](std::uint32_t a, std::uint32_t b) { return (std::uint64_t{a} << 32) | b; };
  auto index = [&](std::uint32_t t) {
    for (int k = 0; k < 3; ++k)
      directed.try_emplace(dkey(m.triangles[t][static_cast<std::size_t>(k)], m.triangles[t][static_cast<std::size_t>((k + 1) % 3)]))
          .first->second[0] = t;
  };
  auto unindex = [&](std::uint32_t t) {
    for (int k = 0; k < 3; ++k)
      if (auto* e = directed.find(dkey(m.triangles[t][static_cast<std::size_t>(k)], m.triangles[t][static_cast<std::size_t>((k + 1) % 3)])))
        directed.erase(e);
  };
  for (std::uint32_t t = 0; t < m.triangles.size(); ++t)
    if (near[m.triangles[t][0]] || near[m.triangles[t][1]] || near[m.triangles[t][2]]) index(t);
  std::uint64_t flips = 0;
  for (int pass = 0; pass < 8 && !bad.empty(); ++pass) {
    std::vector<std::uint32_t> again;
    for (std::uint32_t t : bad) {
      const auto tri = m.triangles[t];
      if (good(tri[0], tri[1], tri[2])) continue;
      // The longest edge (a, b) and the corner c opposite it.
      int k = 0;
      double best = -1;
      for (int e = 0; e < 3; ++e) {
        const Vec3 &p = m.vertices[tri[static_cast<std::size_t>(e)]], &q = m.vertices[tri[static_cast<std::size_t>((e + 1) % 3)]];
        const double l = (q.x - p.x) * (q.x - p.x) + (q.y - p.y) * (q.y - p.y);
        if (l > best) best = l, k = e;
      }
      const std::uint32_t a = tri[static_cast<std::size_t>(k)], b = tri[static_cast<std::size_t>((k + 1) % 3)],
                          c = tri[static_cast<std::size_t>((k + 2) % 3)];
      const auto* it = directed.find(dkey(b, a));
      if (it == nullptr) {
        again.push_back(t);
        continue;
      }
      const std::uint32_t u = it->second[0];
      std::uint32_t d = m.triangles[u][0];
      for (std::uint32_t v : m.triangles[u])
        if (v != a && v != b) d = v;
      // (a, b, c) + (b, a, d) -> (a, d, c) + (d, b, c)
      if (!good(a, d, c) || !good(d, b, c)) {
        again.push_back(t);
        continue;
      }
      unindex(t);
      unindex(u);
      const std::uint8_t lab = label[u];
      m.triangles[t] = {a, d, c};
      m.triangles[u] = {d, b, c};
      label[t] = label[u] = lab;
      index(t);
      index(u);
      ++flips;
    }
    bad.swap(again);
  }
  return flips;
}

}  // namespace furrow::tracks::detail

namespace furrow::tracks {

std::uint64_t repair_for_output(TriMesh& mesh, std::vector<std::uint8_t>& label, const StitchOptions& options) {
  label.resize(mesh.triangles.size(), 0);
  return detail::remove_slivers(mesh, label, mesh.triangles.size(), 0.0, options);
}

}  // namespace furrow::tracks

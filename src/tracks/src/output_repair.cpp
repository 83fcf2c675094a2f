// Sliver flips for rounded output (stitcher.h lists the stitcher's translation units).

#include "stitcher.h"

#include <algorithm>
#include <limits>
#include <unordered_map>

namespace furrow::tracks::detail {

// A triangle thinner than min_height, or one that turns over when its corners are rounded to
// 32-bit floats (a vertex within rounding distance of the opposite edge: a near-incidence the
// exact arithmetic kept apart), is removed by flipping its longest edge with the neighbour
// across it, one of [0, check_upto) too. Returns the flips made.
std::uint64_t remove_slivers(TriMesh& m, std::vector<std::uint8_t>& label, std::size_t check_upto, double min_height,
                             const StitchOptions& options) {
  auto good = [&](std::uint32_t a, std::uint32_t b, std::uint32_t c) {
    const Vec3 &p = m.vertices[a], &q = m.vertices[b], &w = m.vertices[c];
    const double area2 = (q.x - p.x) * (w.y - p.y) - (q.y - p.y) * (w.x - p.x);
    const double l2 = std::max({(q.x - p.x) * (q.x - p.x) + (q.y - p.y) * (q.y - p.y), (w.x - q.x) * (w.x - q.x) + (w.y - q.y) * (w.y - q.y),
                                (p.x - w.x) * (p.x - w.x) + (p.y - w.y) * (p.y - w.y)});
    if (!(area2 > 0) || area2 * area2 < min_height * min_height * l2) return false;
    return rounded_ccw(p.x, p.y, q.x, q.y, w.x, w.y, options);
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
      if (u >= check_upto) {
        // Across the edge lies a triangle the output keeps as the input's (the untouched
        // terrain): flipping into it would leave the output claiming it unchanged (a tile's
        // stored mesh would overlap the grid triangle it still draws: an edge with two
        // triangles on one side). Taking it in among the new ones instead was tried: on the
        // lap tile of the tests it dropped as many patches.
        again.push_back(t);
        continue;
      }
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

// A triangle still bad after the flips (two of its corners within rounding distance of each
// other: points the exact arithmetic kept apart, made on different segments) loses its shortest
// edge, max_edge long at most, by an edge collapse: one end moves onto the other, the triangles
// on the edge go, and every other triangle around the moved end must be good after. An end that
// must not move: a `fixed` one (the input mesh's own vertices) or one on the border of
// [0, check_upto) (which meets triangles beyond it, or the mesh's edge). Triangles removed leave
// [0, check_upto) compacted, the rest moved down after it; the new check_upto is returned
// through it. Returns the collapses made.
std::uint64_t collapse_slivers(TriMesh& m, std::vector<std::uint8_t>& label, std::size_t& check_upto, double max_edge,
                               const std::vector<std::uint8_t>& fixed, const StitchOptions& options) {
  // Here only what the checks refuse counts: a triangle turned over or flat as stored.
  auto good = [&](std::uint32_t a, std::uint32_t b, std::uint32_t c) {
    if (a == b || b == c || c == a) return false;
    const Vec3 &p = m.vertices[a], &q = m.vertices[b], &w = m.vertices[c];
    return orient2d(p.x, p.y, q.x, q.y, w.x, w.y) > 0 && rounded_ccw(p.x, p.y, q.x, q.y, w.x, w.y, options);
  };
  std::vector<std::uint32_t> bad;
  for (std::uint32_t t = 0; t < check_upto; ++t)
    if (!good(m.triangles[t][0], m.triangles[t][1], m.triangles[t][2])) bad.push_back(t);
  if (bad.empty()) return 0;
  // The vertices that stay: fixed ones, and the ends of every edge of [0, check_upto) with no
  // twin there.
  std::vector<std::uint8_t> stays(m.vertices.size(), 0);
  for (std::size_t v = 0; v < fixed.size() && v < stays.size(); ++v) stays[v] = fixed[v];
  {
    EdgeMap directed(check_upto * 3 + 16);
    auto dkey = [](std::uint32_t a, std::uint32_t b) { return (std::uint64_t{a} << 32) | b; };
    for (std::uint32_t t = 0; t < check_upto; ++t)
      for (int k = 0; k < 3; ++k)
        directed.try_emplace(dkey(m.triangles[t][static_cast<std::size_t>(k)], m.triangles[t][static_cast<std::size_t>((k + 1) % 3)]));
    for (std::uint32_t t = 0; t < check_upto; ++t)
      for (int k = 0; k < 3; ++k) {
        const std::uint32_t a = m.triangles[t][static_cast<std::size_t>(k)], b = m.triangles[t][static_cast<std::size_t>((k + 1) % 3)];
        if (directed.find(dkey(b, a)) == nullptr) stays[a] = stays[b] = 1;
      }
  }
  // The triangles of [0, check_upto) around each vertex that a collapse may touch.
  std::vector<std::uint8_t> near(m.vertices.size(), 0);
  for (std::uint32_t t : bad)
    for (std::uint32_t v : m.triangles[t]) near[v] = 1;
  std::unordered_map<std::uint32_t, std::vector<std::uint32_t>> around;
  for (std::uint32_t t = 0; t < check_upto; ++t)
    for (std::uint32_t v : m.triangles[t])
      if (near[v]) around[v].push_back(t);
  std::vector<std::uint8_t> gone(check_upto, 0);
  std::uint64_t collapses = 0;
  for (std::uint32_t t : bad) {
    if (gone[t]) continue;
    const auto tri = m.triangles[t];
    if (good(tri[0], tri[1], tri[2])) continue;
    // The shortest edge (a, b).
    int k = 0;
    double best = std::numeric_limits<double>::infinity();
    for (int e = 0; e < 3; ++e) {
      const Vec3 &p = m.vertices[tri[static_cast<std::size_t>(e)]], &q = m.vertices[tri[static_cast<std::size_t>((e + 1) % 3)]];
      const double l = std::hypot(q.x - p.x, q.y - p.y);
      if (l < best) best = l, k = e;
    }
    if (!(best <= max_edge)) continue;
    const std::uint32_t a = tri[static_cast<std::size_t>(k)], b = tri[static_cast<std::size_t>((k + 1) % 3)];
    // Move `from` onto `to`: the triangles around `from` without `to` must all be good after.
    auto try_collapse = [&](std::uint32_t from, std::uint32_t to) {
      if (from == to || stays[from]) return false;
      auto it = around.find(from);
      if (it == around.end()) return false;
      for (std::uint32_t u : it->second) {
        if (gone[u]) continue;
        auto x = m.triangles[u];
        if (x[0] == to || x[1] == to || x[2] == to) continue;  // on the edge: goes
        for (std::uint32_t& v : x)
          if (v == from) v = to;
        if (!good(x[0], x[1], x[2])) return false;
      }
      for (std::uint32_t u : it->second) {
        if (gone[u]) continue;
        auto& x = m.triangles[u];
        if (x[0] == to || x[1] == to || x[2] == to) {
          gone[u] = 1;
          continue;
        }
        for (std::uint32_t& v : x)
          if (v == from) v = to;
        around[to].push_back(u);
      }
      around.erase(from);
      return true;
    };
    if (try_collapse(b, a) || try_collapse(a, b)) ++collapses;
  }
  if (collapses == 0) return 0;
  // Compact: [0, check_upto) without the triangles gone, then the rest as they were.
  std::size_t out = 0;
  for (std::size_t t = 0; t < m.triangles.size(); ++t) {
    if (t < check_upto && gone[t]) continue;
    m.triangles[out] = m.triangles[t];
    label[out] = label[t];
    ++out;
  }
  check_upto -= static_cast<std::size_t>(std::count(gone.begin(), gone.end(), std::uint8_t{1}));
  m.triangles.resize(out);
  label.resize(out);
  return collapses;
}

}  // namespace furrow::tracks::detail

namespace furrow::tracks {

std::uint64_t repair_for_output(TriMesh& mesh, std::vector<std::uint8_t>& label, const StitchOptions& options) {
  label.resize(mesh.triangles.size(), 0);
  return detail::remove_slivers(mesh, label, mesh.triangles.size(), 0.0, options);
}

}  // namespace furrow::tracks

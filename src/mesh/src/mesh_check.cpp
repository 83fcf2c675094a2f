#include "furrow/mesh/mesh.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <unordered_map>

namespace furrow::mesh {

namespace {

std::uint64_t key(std::uint32_t a, std::uint32_t b) { return (std::uint64_t{a} << 32) | b; }

}  // namespace

std::vector<Segment2> border_edges(const TriMesh& m) {
  std::unordered_map<std::uint64_t, int> count;
  count.reserve(m.triangles.size() * 3);
  for (const auto& t : m.triangles)
    for (int k = 0; k < 3; ++k) ++count[key(t[static_cast<std::size_t>(k)], t[static_cast<std::size_t>((k + 1) % 3)])];
  std::vector<Segment2> out;
  for (const auto& t : m.triangles)
    for (int k = 0; k < 3; ++k) {
      const std::uint32_t a = t[static_cast<std::size_t>(k)], b = t[static_cast<std::size_t>((k + 1) % 3)];
      if (count.find(key(b, a)) == count.end())
        out.push_back({{m.vertices[a].x, m.vertices[a].y}, {m.vertices[b].x, m.vertices[b].y}});
    }
  return out;
}

namespace {

// (c) for one set of positions: every border edge collinear with and inside one expected segment,
// each expected segment covered by border edges of the same total length. `border` holds the
// mesh's border edges (directed, the mesh on their left), computed once from the topology.
bool border_on_expected(std::span<const Vec3> vertices, std::span<const std::pair<std::uint32_t, std::uint32_t>> border,
                        std::span<const Segment2> expected, MeshReport& r) {
  auto fail = [&r](std::string msg) {
    r.ok = false;
    r.message = std::move(msg);
    return false;
  };
  // The expected segments in buckets of a grid over their bounds (each in every bucket its box
  // touches, widened by a hair), so that a border edge tries the few segments near its first
  // point instead of all of them.
  double bx0 = 1e300, by0 = 1e300, bx1 = -1e300, by1 = -1e300;
  for (const Segment2& e : expected)
    for (const Point2& p : {e.a, e.b}) bx0 = std::min(bx0, p.x), by0 = std::min(by0, p.y), bx1 = std::max(bx1, p.x), by1 = std::max(by1, p.y);
  const std::size_t side = std::clamp<std::size_t>(static_cast<std::size_t>(std::sqrt(static_cast<double>(expected.size()))), 1, 1024);
  const double cw = std::max(bx1 - bx0, 1e-300) / static_cast<double>(side), ch = std::max(by1 - by0, 1e-300) / static_cast<double>(side);
  auto cell = [&](double v, double lo, double size) {
    const double c = std::floor((v - lo) / size);
    return static_cast<std::size_t>(std::clamp(c, 0.0, static_cast<double>(side - 1)));
  };
  std::vector<std::vector<std::uint32_t>> buckets(expected.empty() ? 0 : side * side);
  for (std::size_t s = 0; s < expected.size(); ++s) {
    const Segment2& e = expected[s];
    const double hx = 1e-9 * (std::abs(e.a.x) + std::abs(e.b.x) + cw), hy = 1e-9 * (std::abs(e.a.y) + std::abs(e.b.y) + ch);
    const std::size_t i0 = cell(std::min(e.a.x, e.b.x) - hx, bx0, cw), i1 = cell(std::max(e.a.x, e.b.x) + hx, bx0, cw);
    const std::size_t j0 = cell(std::min(e.a.y, e.b.y) - hy, by0, ch), j1 = cell(std::max(e.a.y, e.b.y) + hy, by0, ch);
    for (std::size_t j = j0; j <= j1; ++j)
      for (std::size_t i = i0; i <= i1; ++i) buckets[j * side + i].push_back(static_cast<std::uint32_t>(s));
  }
  std::vector<double> covered(expected.size(), 0.0);
  const std::vector<std::uint32_t> none;
  for (const auto& [a, b] : border) {
    const Vec3 &pa = vertices[a], &pb = vertices[b];
    // A point off the bounds cannot lie on a segment: its clamped bucket holds none it lies on.
    const auto& near = buckets.empty() ? none : buckets[cell(pa.y, by0, ch) * side + cell(pa.x, bx0, cw)];
    bool on = false;
    for (const std::uint32_t s : near) {
      const Segment2& e = expected[s];
      if (orient2d(e.a.x, e.a.y, e.b.x, e.b.y, pa.x, pa.y) != 0 || orient2d(e.a.x, e.a.y, e.b.x, e.b.y, pb.x, pb.y) != 0) continue;
      const double dx = e.b.x - e.a.x, dy = e.b.y - e.a.y, l2 = dx * dx + dy * dy;
      const double ta = ((pa.x - e.a.x) * dx + (pa.y - e.a.y) * dy) / l2, tb = ((pb.x - e.a.x) * dx + (pb.y - e.a.y) * dy) / l2;
      if (ta < -1e-12 || tb > 1 + 1e-12 || tb <= ta) continue;  // same direction, inside
      covered[s] += (tb - ta);
      on = true;
      break;
    }
    if (!on) {
      r.has_where = true;
      r.where_x = (pa.x + pb.x) / 2;
      r.where_y = (pa.y + pb.y) / 2;
      return fail("border edge " + std::to_string(a) + "-" + std::to_string(b) + " is not on the mesh's outer border (a crack or a hole)");
    }
  }
  for (std::size_t s = 0; s < expected.size(); ++s)
    if (std::abs(covered[s] - 1) > 1e-9) return fail("the outer border is not covered exactly (segment " + std::to_string(s) + ")");
  return true;
}

}  // namespace

MeshReport check_height_field(const TriMesh& m, std::span<const Segment2> expected) {
  const HeightFieldPositions one{m.vertices, expected};
  return check_height_field(m.triangles, {&one, 1});
}

MeshReport check_height_field(std::span<const std::array<std::uint32_t, 3>> triangles, std::span<const HeightFieldPositions> versions,
                              std::size_t* failed_version) {
  MeshReport r;
  std::size_t current = 0;
  auto fail = [&](std::string msg) {
    r.ok = false;
    r.message = std::move(msg);
    if (failed_version) *failed_version = current;
    return r;
  };
  // Finite positions and (a), every triangle strictly counter-clockwise from above, for one set.
  auto faces_up = [&](std::span<const Vec3> vs, double& area) -> bool {
    auto at = [&](std::initializer_list<std::uint32_t> ids) {
      double x = 0, y = 0;
      for (std::uint32_t v : ids) x += vs[v].x, y += vs[v].y;
      r.has_where = true;
      r.where_x = x / static_cast<double>(ids.size());
      r.where_y = y / static_cast<double>(ids.size());
    };
    for (std::size_t v = 0; v < vs.size(); ++v) {
      const Vec3& p = vs[v];
      if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.z)) {
        fail("vertex " + std::to_string(v) + " is not finite");
        return false;
      }
    }
    area = 0;
    for (std::size_t t = 0; t < triangles.size(); ++t) {
      const auto& tri = triangles[t];
      for (std::uint32_t v : tri)
        if (v >= vs.size()) {
          fail("triangle " + std::to_string(t) + " refers to a missing vertex");
          return false;
        }
      const Vec3 &a = vs[tri[0]], &b = vs[tri[1]], &c = vs[tri[2]];
      const int o = orient2d(a.x, a.y, b.x, b.y, c.x, c.y);
      if (o <= 0) {
        at({tri[0], tri[1], tri[2]});
        fail("triangle " + std::to_string(t) + " is " + (o == 0 ? "degenerate" : "clockwise") + " seen from above");
        return false;
      }
      area += 0.5 * ((b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x));
    }
    return true;
  };
  if (versions.empty()) return fail("no positions to check");
  for (std::size_t k = 1; k < versions.size(); ++k)
    if (versions[k].vertices.size() != versions[0].vertices.size()) {
      current = k;
      return fail("the positions to check differ in their number of vertices");
    }
  const std::span<const Vec3> v0 = versions[0].vertices;
  double area0 = 0;
  if (!faces_up(v0, area0)) return r;
  r.area_m2 = area0;
  // (b) every directed edge once (the topology, the same for every set of positions); the border
  // is where the reverse is missing, and its loops close.
  std::vector<std::pair<std::uint32_t, std::uint32_t>> border;
  {
    // Each edge under its lower vertex, in arrays indexed by vertex (a tile's triangles come in
    // grid order, so this walks memory nearly in order; a hash map of its 400,000 edges missed
    // the cache at nearly every probe): its other vertex and its direction.
    if (triangles.size() > std::numeric_limits<std::uint32_t>::max() / 3) return fail("too many triangles to check");
    struct Half {
      std::uint32_t other;
      std::uint32_t up;  // 1: from the lower vertex to the higher
    };
    const std::size_t nv = v0.size();
    std::vector<std::uint32_t> first(nv + 1, 0);
    for (const auto& tri : triangles)
      for (int k = 0; k < 3; ++k) ++first[std::min(tri[static_cast<std::size_t>(k)], tri[static_cast<std::size_t>((k + 1) % 3)]) + 1];
    for (std::size_t v = 0; v < nv; ++v) first[v + 1] += first[v];
    std::vector<Half> halves(first[nv]);
    {
      std::vector<std::uint32_t> next(first.begin(), first.end() - 1);
      for (const auto& tri : triangles)
        for (int k = 0; k < 3; ++k) {
          const std::uint32_t a = tri[static_cast<std::size_t>(k)], b = tri[static_cast<std::size_t>((k + 1) % 3)];
          halves[next[std::min(a, b)]++] = {std::max(a, b), a < b ? 1u : 0u};
        }
    }
    for (std::size_t v = 0; v < nv; ++v) {
      Half* lo = halves.data() + first[v];
      Half* hi = halves.data() + first[v + 1];
      std::sort(lo, hi, [](const Half& x, const Half& y) { return x.other != y.other ? x.other < y.other : x.up < y.up; });
      for (Half* h = lo; h != hi;) {
        Half* e = h;
        while (e != hi && e->other == h->other) ++e;
        // h..e: the edge between v and h->other, each direction at most once.
        const auto a = static_cast<std::uint32_t>(v);
        const std::uint32_t b = h->other;
        bool down = false, up = false;
        for (const Half* x = h; x != e; ++x) {
          bool& seen = x->up ? up : down;
          if (seen) {
            const std::uint32_t from = x->up ? a : b, to = x->up ? b : a;
            r.has_where = true;
            r.where_x = (v0[from].x + v0[to].x) / 2;
            r.where_y = (v0[from].y + v0[to].y) / 2;
            return fail("edge " + std::to_string(from) + "-" + std::to_string(to) + " has two triangles on one side");
          }
          seen = true;
        }
        if (up != down) border.emplace_back(up ? a : b, up ? b : a);  // one side only: the mesh on its left
        h = e;
      }
    }
  }
  // (c) for the first set, then that the border closes, then (a) and (c) for the others.
  if (!border_on_expected(v0, border, versions[0].expected_border, r)) return fail(r.message);
  {
    std::unordered_map<std::uint32_t, int> degree;
    for (const auto& [a, b] : border) ++degree[a], --degree[b];
    for (const auto& [v, d] : degree)
      if (d != 0) {
        r.has_where = true;
        r.where_x = v0[v].x;
        r.where_y = v0[v].y;
        return fail("the border does not close at vertex " + std::to_string(v));
      }
  }
  for (current = 1; current < versions.size(); ++current) {
    double area = 0;
    if (!faces_up(versions[current].vertices, area)) return r;
    if (!border_on_expected(versions[current].vertices, border, versions[current].expected_border, r)) return fail(r.message);
  }
  r.ok = true;
  return r;
}

}  // namespace furrow::mesh

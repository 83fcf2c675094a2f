// cut_triangle_by_quad: the geometry shader's algorithm (shaders/stitch.geom) step for step, in
// double precision, so that the GL tests can compare the two triangle by triangle.

#include <algorithm>
#include <cmath>

#include "furrow/tracks/stitch.h"

namespace furrow::tracks {
namespace {

struct V2 {
  double x, y;
  bool operator==(const V2&) const = default;
};
double orient(V2 a, V2 b, V2 c) { return (b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x); }

struct Cutter {
  V2 T[3];
  double Tz[3];
  V2 Q[4];
  std::vector<V2> P;
  std::vector<std::array<Vec3, 3>>* out;

  double plane_z(V2 p) const {
    const double det = orient(T[0], T[1], T[2]);
    const double l1 = orient(T[0], p, T[2]) / det, l2 = orient(T[0], T[1], p) / det;
    return Tz[0] + l1 * (Tz[1] - Tz[0]) + l2 * (Tz[2] - Tz[0]);
  }
  bool in_tri(V2 p) const { return orient(T[0], T[1], p) > 0 && orient(T[1], T[2], p) > 0 && orient(T[2], T[0], p) > 0; }
  bool in_quad(V2 p) const {
    for (int j = 0; j < 4; ++j)
      if (!(orient(Q[j], Q[(j + 1) % 4], p) > 0)) return false;
    return true;
  }
  void emit(V2 a, V2 b, V2 c) {
    out->push_back({Vec3{a.x, a.y, plane_z(a)}, Vec3{b.x, b.y, plane_z(b)}, Vec3{c.x, c.y, plane_z(c)}});
  }
  void clip_ears() {
    int guard = 0;
    while (P.size() > 3 && guard++ < 64) {
      bool found = false;
      const std::size_t n = P.size();
      for (std::size_t i = 0; i < n && !found; ++i) {
        const V2 a = P[(i + n - 1) % n], b = P[i], c = P[(i + 1) % n];
        if (!(orient(a, b, c) > 0)) continue;
        bool empty = true;
        for (std::size_t j = 0; j < n && empty; ++j) {
          const V2 w = P[j];
          if (w == a || w == b || w == c) continue;
          if (orient(a, b, w) >= 0 && orient(b, c, w) >= 0 && orient(c, a, w) >= 0) empty = false;
        }
        if (!empty) continue;
        emit(a, b, c);
        P.erase(P.begin() + static_cast<std::ptrdiff_t>(i));
        found = true;
      }
      if (!found) break;
    }
    if (P.size() == 3 && orient(P[0], P[1], P[2]) > 0) emit(P[0], P[1], P[2]);
  }
};

}  // namespace

QuadCut cut_triangle_by_quad(const std::array<Vec3, 3>& tri, const std::array<Point2, 4>& quad) {
  QuadCut r;
  Cutter k;
  k.out = &r.remainder;
  for (int i = 0; i < 3; ++i) {
    k.T[i] = {tri[static_cast<std::size_t>(i)].x, tri[static_cast<std::size_t>(i)].y};
    k.Tz[i] = tri[static_cast<std::size_t>(i)].z;
  }
  for (int j = 0; j < 4; ++j) k.Q[j] = {quad[static_cast<std::size_t>(j)].x, quad[static_cast<std::size_t>(j)].y};
  int q = 0, t = 0, first_in = -1, last_in = -1;
  for (int j = 0; j < 4; ++j)
    if (k.in_tri(k.Q[j])) {
      if (first_in < 0) first_in = j;
      last_in = j;
      ++q;
    }
  for (int i = 0; i < 3; ++i)
    if (k.in_quad(k.T[i])) ++t;
  struct X {
    double tkey, qkey;
    V2 p;
    bool enter;
  };
  std::vector<X> xs;
  for (int i = 0; i < 3; ++i) {
    const V2 a = k.T[i], b = k.T[(i + 1) % 3];
    for (int j = 0; j < 4; ++j) {
      const V2 c = k.Q[j], d = k.Q[(j + 1) % 4];
      const double o1 = orient(a, b, c), o2 = orient(a, b, d), o3 = orient(c, d, a), o4 = orient(c, d, b);
      if (o1 * o2 < 0 && o3 * o4 < 0) {
        const double s = o3 / (o3 - o4), u = o1 / (o1 - o2);
        xs.push_back({i + s, j + u, {a.x + s * (b.x - a.x), a.y + s * (b.y - a.y)}, o3 < 0});
      }
    }
  }
  const int m = static_cast<int>(xs.size());
  r.qtp = {q, t, m, q == 2 && t == 0 && m == 4 && (last_in - first_in) % 2 == 1, false};
  if (t == 3) return r;
  if (m == 0) {
    if (q == 0) {
      k.emit(k.T[0], k.T[1], k.T[2]);
      return r;
    }
    int c = 0;
    auto dist = [](V2 a, V2 b) { return std::hypot(a.x - b.x, a.y - b.y); };
    for (int j = 1; j < 4; ++j)
      if (dist(k.T[0], k.Q[j]) < dist(k.T[0], k.Q[c])) c = j;
    k.P = {k.T[0], k.T[1], k.T[2], k.T[0]};
    for (int j = 0; j <= 4; ++j) k.P.push_back(k.Q[(c - j + 8) % 4]);
    k.clip_ears();
    return r;
  }
  std::stable_sort(xs.begin(), xs.end(), [](const X& a, const X& b) { return a.tkey < b.tkey; });
  std::vector<bool> used(xs.size(), false);
  for (int start = 0; start < m; ++start) {
    if (xs[static_cast<std::size_t>(start)].enter || used[static_cast<std::size_t>(start)]) continue;
    k.P.clear();
    int x = start;
    for (int step = 0; step < 8; ++step) {
      const auto ux = static_cast<std::size_t>(x);
      used[ux] = true;
      k.P.push_back(xs[ux].p);
      const int e = (x + 1) % m;
      const auto ue = static_cast<std::size_t>(e);
      const int i0 = static_cast<int>(std::floor(xs[ux].tkey));
      int i1 = static_cast<int>(std::floor(xs[ue].tkey));
      if (e <= x) i1 += 3;
      for (int i = i0 + 1; i <= i1; ++i) k.P.push_back(k.T[i % 3]);
      k.P.push_back(xs[ue].p);
      used[ue] = true;
      int best = -1;
      double best_gap = 10;
      for (int c = 0; c < m; ++c) {
        if (c == e) continue;
        double gap = xs[ue].qkey - xs[static_cast<std::size_t>(c)].qkey;
        if (gap <= 0) gap += 4;
        if (gap < best_gap) best_gap = gap, best = c;
      }
      const int j0 = static_cast<int>(std::floor(xs[ue].qkey));
      int j1 = static_cast<int>(std::floor(xs[static_cast<std::size_t>(best)].qkey));
      if (xs[static_cast<std::size_t>(best)].qkey >= xs[ue].qkey) j1 -= 4;
      for (int j = j0; j > j1; --j) k.P.push_back(k.Q[(j + 8) % 4]);
      x = best;
      if (x == start) break;
    }
    k.clip_ears();
  }
  return r;
}

}  // namespace furrow::tracks

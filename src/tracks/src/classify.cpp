// The seed's [Q,T,P] classification of a triangle against a quad (stitch.h).

#include "stitcher.h"

namespace furrow::tracks {

using namespace detail;

// --------------------------------------------------------------------------------------------
// the seed's classification

std::string QtpCase::name() const {
  char buf[32];
  std::snprintf(buf, sizeof buf, "[%d,%d,%d%s]", q, t, p, (q == 2 && t == 0 && p == 4) ? (adjacent ? "a" : "b") : "");
  return buf;
}

std::span<const char* const> seed_case_names() {
  static constexpr const char* kNames[] = {"[0,3,0]", "[0,0,0]", "[0,0,4]", "[0,0,6]", "[1,0,2]",  "[1,0,4]", "[1,0,6]",
                                           "[2,0,2]", "[2,0,4a]", "[2,0,4b]", "[3,0,2]", "[4,0,0]", "[0,1,2]", "[0,1,4]",
                                           "[1,1,2]", "[2,1,2]", "[2,1,4]", "[3,1,2]", "[0,2,2]", "[1,2,2]"};
  return kNames;
}

QtpCase classify(const std::array<Point2, 3>& tri, const std::array<Point2, 4>& quad) {
  QtpCase c;
  auto o = [](Point2 a, Point2 b, Point2 p) { return orient2d(a.x, a.y, b.x, b.y, p.x, p.y); };
  auto on_segment = [&](Point2 a, Point2 b, Point2 p) {
    return o(a, b, p) == 0 && std::min(a.x, b.x) <= p.x && p.x <= std::max(a.x, b.x) && std::min(a.y, b.y) <= p.y &&
           p.y <= std::max(a.y, b.y);
  };
  int inside_idx[4] = {};
  for (int k = 0; k < 4; ++k) {
    const Point2 p = quad[static_cast<std::size_t>(k)];
    if (o(tri[0], tri[1], p) > 0 && o(tri[1], tri[2], p) > 0 && o(tri[2], tri[0], p) > 0) inside_idx[c.q++] = k;
    for (int e = 0; e < 3; ++e)
      if (on_segment(tri[static_cast<std::size_t>(e)], tri[static_cast<std::size_t>((e + 1) % 3)], p)) c.degenerate = true;
  }
  for (int k = 0; k < 3; ++k) {
    const Point2 p = tri[static_cast<std::size_t>(k)];
    bool in = true;
    for (int e = 0; e < 4; ++e) in = in && o(quad[static_cast<std::size_t>(e)], quad[static_cast<std::size_t>((e + 1) % 4)], p) > 0;
    if (in) ++c.t;
    for (int e = 0; e < 4; ++e)
      if (on_segment(quad[static_cast<std::size_t>(e)], quad[static_cast<std::size_t>((e + 1) % 4)], p)) c.degenerate = true;
  }
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 4; ++j) {
      const Point2 a = tri[static_cast<std::size_t>(i)], b = tri[static_cast<std::size_t>((i + 1) % 3)];
      const Point2 p = quad[static_cast<std::size_t>(j)], q = quad[static_cast<std::size_t>((j + 1) % 4)];
      const int o1 = o(a, b, p), o2 = o(a, b, q), o3 = o(p, q, a), o4 = o(p, q, b);
      if (o1 * o2 < 0 && o3 * o4 < 0) ++c.p;
    }
  if (c.q == 2) c.adjacent = (inside_idx[1] - inside_idx[0]) % 2 == 1;
  return c;
}

}  // namespace furrow::tracks

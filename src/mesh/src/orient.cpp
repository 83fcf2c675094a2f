// Exact orientation of three double-precision points: a floating-point filter (Shewchuk's
// ccwerrboundA), then an exact evaluation with error-free transformations (two-sum, two-product
// by fma) summed into a non-overlapping expansion whose largest component carries the sign.

#include <array>
#include <cmath>
#include <cstddef>

#include "furrow/mesh/mesh.h"

namespace furrow::mesh {
namespace {

struct Two {
  double hi, lo;
};
Two two_diff(double a, double b) {
  const double x = a - b, bv = a - x, av = x + bv, br = bv - b, ar = a - av;
  return {x, ar + br};
}
Two two_product(double a, double b) {
  const double p = a * b;
  return {p, std::fma(a, b, -p)};
}
Two two_sum(double a, double b) {
  const double x = a + b, bv = x - a, av = x - bv, br = b - bv, ar = a - av;
  return {x, ar + br};
}

// Shewchuk's Grow-Expansion with zero elimination: e holds a non-overlapping expansion in
// increasing magnitude; adds b exactly.
std::size_t grow(std::array<double, 40>& e, std::size_t n, double b) {
  double q = b;
  std::size_t m = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const Two s = two_sum(q, e[i]);
    q = s.hi;
    if (s.lo != 0) e[m++] = s.lo;
  }
  if (q != 0) e[m++] = q;
  return m;
}

}  // namespace

int orient2d(double ax, double ay, double bx, double by, double cx, double cy) {
  const double detleft = (ax - cx) * (by - cy), detright = (ay - cy) * (bx - cx);
  const double det = detleft - detright;
  const double detsum = std::abs(detleft) + std::abs(detright);
  const double bound = 3.3306690738754716e-16 * detsum;
  if (det > bound) return 1;
  if (-det > bound) return -1;
  if (detsum == 0) return 0;  // a factor is exactly zero (a difference of doubles is 0 only when they are equal)
  const Two acx = two_diff(ax, cx), bcy = two_diff(by, cy), acy = two_diff(ay, cy), bcx = two_diff(bx, cx);
  const double l[2] = {acx.hi, acx.lo}, r[2] = {bcy.hi, bcy.lo}, u[2] = {acy.hi, acy.lo}, w[2] = {bcx.hi, bcx.lo};
  std::array<double, 40> e{};
  std::size_t n = 0;
  for (double i : l)
    for (double j : r) {
      const Two p = two_product(i, j);
      n = grow(e, n, p.lo);
      n = grow(e, n, p.hi);
    }
  for (double i : u)
    for (double j : w) {
      const Two p = two_product(i, j);
      n = grow(e, n, -p.lo);
      n = grow(e, n, -p.hi);
    }
  if (n == 0) return 0;
  return e[n - 1] > 0 ? 1 : -1;
}

}  // namespace furrow::mesh

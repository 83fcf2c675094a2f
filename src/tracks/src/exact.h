#pragma once
// Exact arithmetic for the stitcher (internal): lattice points with integer coordinates below
// 2^28, their orientation in 64 bits, and rational parameters along a segment compared in 128
// bits. Bounds: coordinates in [0, 2^28] give differences up to 2^28, orientations up to 2^57,
// crossing parameters N / D with N, D up to 2^58 and cross-multiplied comparisons up to 2^117.

#include <cstdint>

namespace furrow::tracks::exact {

__extension__ typedef __int128 i128;
using i64 = std::int64_t;

inline constexpr int kLatticeBits = 28;

struct LP {
  i64 x = 0, y = 0;
  friend bool operator==(LP a, LP b) { return a.x == b.x && a.y == b.y; }
};

inline i64 orient(LP a, LP b, LP c) { return (b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x); }
inline int sign(i64 v) { return (v > 0) - (v < 0); }
inline i64 dot(LP o, LP a, LP b) { return (a.x - o.x) * (b.x - o.x) + (a.y - o.y) * (b.y - o.y); }

// A parameter n / d along a segment, d > 0.
struct Param {
  i64 n = 0, d = 1;
  double value() const { return static_cast<double>(n) / static_cast<double>(d); }
};
inline Param make_param(i64 n, i64 d) { return d < 0 ? Param{-n, -d} : Param{n, d}; }
inline int compare(Param a, Param b) {
  const i128 l = static_cast<i128>(a.n) * b.d, r = static_cast<i128>(b.n) * a.d;
  return (l > r) - (l < r);
}
inline bool less(Param a, Param b) { return compare(a, b) < 0; }

}  // namespace furrow::tracks::exact

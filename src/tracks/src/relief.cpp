#include "furrow/tracks/relief.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <unordered_map>

namespace furrow::tracks {
namespace {

// The footprint's point samples are at least this far apart (and 4 to 32 a side): a rut's floor
// is some 0.1 to 0.5 m wide.
constexpr double kMinSubsample = 0.05;

// Crossing-number test: the floor of a patch on a sharp turn may be a concave quad.
bool inside(const std::array<Point2, 4>& q, double x, double y) {
  bool in = false;
  for (std::size_t k = 0, l = 3; k < 4; l = k++) {
    const Point2& a = q[k];
    const Point2& b = q[l];
    if ((a.y > y) != (b.y > y) && x < (b.x - a.x) * (y - a.y) / (b.y - a.y) + a.x) in = !in;
  }
  return in;
}

// A point's place in its sub-cell, in [0, 1): jittered (stratified) sampling, so that a rut
// narrower than a sub-cell and parallel to the grid is caught in proportion to its width rather
// than always or never. The same point for every patch: overlaps still count once.
double jitter(std::int64_t I, std::int64_t J, int a, int b, int axis) {
  constexpr std::uint64_t kX = 0x9E3779B97F4A7C15u, kY = 0xC2B2AE3D27D4EB4Fu, kM1 = 0xBF58476D1CE4E5B9u, kM2 = 0x94D049BB133111EBu;
  const auto sub = static_cast<std::uint64_t>((static_cast<std::int64_t>(a) << 32) | (static_cast<std::int64_t>(b) << 8) | axis);
  std::uint64_t z = (static_cast<std::uint64_t>(I) * kX) ^ (static_cast<std::uint64_t>(J) * kY) ^ sub;
  z = (z ^ (z >> 30)) * kM1;  // splitmix64's finaliser
  z = (z ^ (z >> 27)) * kM2;
  z ^= z >> 31;
  return static_cast<double>(z >> 11) * 0x1.0p-53;
}

}  // namespace

std::vector<ReliefSample> rasterise_ruts(std::span<const TrackPatch> patches, double sx, double sy, std::int64_t width, std::int64_t height) {
  if (!(sx > 0) || !(sy > 0) || !std::isfinite(sx) || !std::isfinite(sy) || width <= 0 || height <= 0) return {};
  const int K = static_cast<int>(std::clamp(std::ceil(std::max(sx, sy) / kMinSubsample), 4.0, 32.0));
  const std::size_t words = (static_cast<std::size_t>(K) * static_cast<std::size_t>(K) + 63) / 64;
  struct Acc {
    std::int64_t i, j;
    std::int16_t depth;
    std::vector<std::uint64_t> bits;
  };
  std::vector<Acc> acc;
  std::unordered_map<std::uint64_t, std::size_t> index;
  auto at = [&](std::int64_t i, std::int64_t j) -> Acc& {
    const std::uint64_t key = static_cast<std::uint64_t>(j) * static_cast<std::uint64_t>(width) + static_cast<std::uint64_t>(i);
    auto [it, fresh] = index.emplace(key, acc.size());
    if (fresh) acc.push_back({i, j, 0, std::vector<std::uint64_t>(words, 0)});
    return acc[it->second];
  };
  for (const TrackPatch& p : patches) {
    if (!std::isfinite(p.depth_m)) continue;
    const auto mm = static_cast<std::int16_t>(-std::lround(std::clamp(p.depth_m, 0.0, 32.767) * 1000));
    if (mm == 0) continue;
    const auto& c = p.quad.corners;  // back-left, back-right, front-right, front-left
    const double f = std::clamp(p.rim_fraction, 0.02, 0.45);  // as track_field has the rims
    auto lerp = [](const Point2& a, const Point2& b, double t) { return Point2{a.x + t * (b.x - a.x), a.y + t * (b.y - a.y)}; };
    const std::array<Point2, 4> floor_{lerp(c[0], c[1], f), lerp(c[1], c[0], f), lerp(c[2], c[3], f), lerp(c[3], c[2], f)};
    if (!std::all_of(floor_.begin(), floor_.end(), [](const Point2& q) { return std::isfinite(q.x) && std::isfinite(q.y); })) continue;
    double x0 = floor_[0].x, x1 = x0, y0 = floor_[0].y, y1 = y0;
    for (const Point2& q : floor_) x0 = std::min(x0, q.x), x1 = std::max(x1, q.x), y0 = std::min(y0, q.y), y1 = std::max(y1, q.y);
    // Only patches that reach the grid, and of a size a wheel's step can have (256 samples a
    // side): the casts below stay in range.
    if (x1 < -sx || y1 < -sy || x0 > (static_cast<double>(width) + 1) * sx || y0 > (static_cast<double>(height) + 1) * sy) continue;
    if ((x1 - x0) / sx > 256 || (y1 - y0) / sy > 256) continue;
    {
      // The centre line lowers the samples it passes whatever the footprint's point samples
      // catch (a rut far narrower than a coarse DEM's spacing still lowers it).
      const Point2 a = lerp(floor_[0], floor_[1], 0.5), b = lerp(floor_[3], floor_[2], 0.5);
      const int n = 1 + static_cast<int>(std::ceil(std::hypot(b.x - a.x, b.y - a.y) / (0.5 * std::min(sx, sy))));
      for (int k = 0; k <= n; ++k) {
        const double t = static_cast<double>(k) / n;
        const auto I = static_cast<std::int64_t>(std::lround((a.x + t * (b.x - a.x)) / sx));
        const auto J = static_cast<std::int64_t>(std::lround((a.y + t * (b.y - a.y)) / sy));
        if (I < 0 || J < 0 || I >= width || J >= height) continue;
        Acc& s = at(I, J);
        s.depth = std::min(s.depth, mm);
      }
      // The footprints the floor's bounding box reaches: sample I spans [(I - 1/2) sx, (I + 1/2) sx].
      const std::int64_t i0 = std::max<std::int64_t>(0, static_cast<std::int64_t>(std::ceil(x0 / sx - 0.5)));
      const std::int64_t i1 = std::min<std::int64_t>(width - 1, static_cast<std::int64_t>(std::floor(x1 / sx + 0.5)));
      const std::int64_t j0 = std::max<std::int64_t>(0, static_cast<std::int64_t>(std::ceil(y0 / sy - 0.5)));
      const std::int64_t j1 = std::min<std::int64_t>(height - 1, static_cast<std::int64_t>(std::floor(y1 / sy + 0.5)));
      for (std::int64_t J = j0; J <= j1; ++J)
        for (std::int64_t I = i0; I <= i1; ++I) {
          // The footprint's point samples inside the floor's box.
          const double fx = (static_cast<double>(I) - 0.5) * sx, fy = (static_cast<double>(J) - 0.5) * sy;
          // The sub-cells the floor's box reaches (each holds one point somewhere inside it).
          const int a0 = std::max(0, static_cast<int>(std::floor((x0 - fx) / sx * K)));
          const int a1 = std::min(K - 1, static_cast<int>(std::floor((x1 - fx) / sx * K)));
          const int b0 = std::max(0, static_cast<int>(std::floor((y0 - fy) / sy * K)));
          const int b1 = std::min(K - 1, static_cast<int>(std::floor((y1 - fy) / sy * K)));
          Acc* s = nullptr;
          for (int bj = b0; bj <= b1; ++bj)
            for (int ai = a0; ai <= a1; ++ai) {
              const double px = fx + (ai + jitter(I, J, ai, bj, 0)) / K * sx, py = fy + (bj + jitter(I, J, ai, bj, 1)) / K * sy;
              if (!inside(floor_, px, py)) continue;
              if (!s) s = &at(I, J);
              const int bit = bj * K + ai;
              s->bits[static_cast<std::size_t>(bit / 64)] |= std::uint64_t{1} << (bit % 64);
            }
          if (s) s->depth = std::min(s->depth, mm);
        }
    }
  }
  std::vector<ReliefSample> out;
  out.reserve(acc.size());
  const double all = static_cast<double>(K) * K;
  for (const Acc& a : acc) {
    if (a.depth == 0) continue;
    int hits = 0;
    for (std::uint64_t w : a.bits) hits += std::popcount(w);
    out.push_back({a.i, a.j, {a.depth, static_cast<std::uint8_t>(std::lround(255.0 * hits / all))}});
  }
  std::sort(out.begin(), out.end(), [](const ReliefSample& a, const ReliefSample& b) { return a.j != b.j ? a.j < b.j : a.i < b.i; });
  return out;
}

ReliefValue reduce_relief(const std::function<ReliefValue(std::int64_t, std::int64_t)>& finer, std::int64_t I, std::int64_t J) {
  static constexpr int kWeight[3] = {1, 2, 1};  // the tent, in quarters along each axis
  int cover = 0;
  std::int16_t depth = 0;
  for (int b = -1; b <= 1; ++b)
    for (int a = -1; a <= 1; ++a) {
      const ReliefValue v = finer(2 * I + a, 2 * J + b);
      depth = std::min(depth, v.depth_mm);
      cover += kWeight[a + 1] * kWeight[b + 1] * v.coverage;
    }
  ReliefValue out;
  out.depth_mm = depth;
  out.coverage = depth < 0 ? static_cast<std::uint8_t>((cover + 8) / 16) : std::uint8_t{0};
  return out;
}

}  // namespace furrow::tracks

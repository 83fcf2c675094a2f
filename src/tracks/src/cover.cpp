// Patches a tile leaves out or drops: near copies of deeper ones (near_copies, track_tile.h) and
// how much a patch adds to the surface its neighbours make (surface_excess).

#include "cover.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <unordered_map>
#include <vector>

#include "furrow/tracks/patch.h"
#include "furrow/tracks/track_tile.h"

namespace furrow::tracks {
namespace {

// The rank that decides which of two near copies stays: the deeper rut, then the higher rim,
// then the later in the canonical order (which starts with the passes: the newer pass). A total
// order on distinct patches, so the patches a set keeps depend on the set alone.
bool ranks_above(const TrackPatch& a, const TrackPatch& b) {
  if (a.depth_m != b.depth_m) return a.depth_m > b.depth_m;
  if (a.rim_height_m != b.rim_height_m) return a.rim_height_m > b.rim_height_m;
  return patch_less(b, a);
}

bool near(Point2 a, Point2 b, double d) { return std::abs(a.x - b.x) <= d && std::abs(a.y - b.y) <= d && std::hypot(a.x - b.x, a.y - b.y) <= d; }

// b is a near copy of a: the same rut moved by at most kCopyShift_m, at most kCopyDepth_m
// shallower or lower (near_copies' terms).
bool is_near_copy(const TrackPatch& a, const TrackPatch& b) {
  for (std::size_t k = 0; k < 4; ++k)
    if (!near(a.quad.corners[k], b.quad.corners[k], kCopyShift_m)) return false;
  return a.taper_back == b.taper_back && a.taper_front == b.taper_front && a.froehlich_nu == b.froehlich_nu &&
         std::abs(a.contact_aspect - b.contact_aspect) <= kCopyAspect && std::abs(a.rim_fraction - b.rim_fraction) <= kCopyRimFraction &&
         a.groove_m == b.groove_m &&
         std::abs(a.distance_along_m - b.distance_along_m) <= kCopyShift_m && std::abs(a.depth_m - b.depth_m) <= kCopyDepth_m &&
         std::abs(a.rim_height_m - b.rim_height_m) <= kCopyDepth_m;
}

}  // namespace

std::vector<std::uint8_t> near_copies(std::span<const TrackPatch> patches) {
  const std::size_t n = patches.size();
  std::vector<std::uint8_t> copy(n, 0);
  if (n < 2) return copy;
  // Corners within kCopyShift_m of each other: bucket the back-left corner on a grid of cells
  // twice that size, and look in the cell and its neighbours.
  constexpr double kCell = 2 * kCopyShift_m;
  auto cell = [](double v) { return static_cast<std::int64_t>(std::floor(v / kCell)); };
  const auto key = detail::cell_key;
  std::unordered_map<std::uint64_t, std::vector<std::uint32_t>> grid;
  grid.reserve(n);
  for (std::size_t k = 0; k < n; ++k) {
    const Point2 c = patches[k].quad.corners[0];
    if (std::isfinite(c.x) && std::isfinite(c.y)) grid[key(cell(c.x), cell(c.y))].push_back(static_cast<std::uint32_t>(k));
  }
  for (std::size_t k = 0; k < n; ++k) {
    const Point2 c = patches[k].quad.corners[0];
    if (!(std::isfinite(c.x) && std::isfinite(c.y))) continue;  // the stitcher refuses it
    const std::int64_t i = cell(c.x), j = cell(c.y);
    for (std::int64_t di = -1; di <= 1 && copy[k] == 0; ++di)
      for (std::int64_t dj = -1; dj <= 1 && copy[k] == 0; ++dj)
        if (auto it = grid.find(key(i + di, j + dj)); it != grid.end())
          for (std::uint32_t o : it->second)
            if (o != k && ranks_above(patches[o], patches[k]) && is_near_copy(patches[o], patches[k])) {
              copy[k] = 1;
              break;
            }
  }
  return copy;
}

namespace detail {

double surface_excess(const PatchField& patch, std::span<const PatchField* const> others) {
  const auto& q = patch.quad.corners;
  // Across: a regular grid, the section's corners (where a rim crests or a rut bottoms) and the
  // middle of each piece between them; along: a regular grid.
  constexpr int kAcross = 8, kAlong = 32;
  std::vector<double> us;
  for (int a = 0; a <= kAcross; ++a) us.push_back(static_cast<double>(a) / kAcross);
  const CrossSection& cs = patch.section;
  const double w = cs.width_m();
  if (w > 0)
    for (std::size_t j = 0; j < cs.offset_m.size(); ++j) {
      us.push_back(std::clamp(cs.offset_m[j] / w, 0.0, 1.0));
      if (j + 1 < cs.offset_m.size()) us.push_back(std::clamp(0.5 * (cs.offset_m[j] + cs.offset_m[j + 1]) / w, 0.0, 1.0));
    }
  std::sort(us.begin(), us.end());
  us.erase(std::unique(us.begin(), us.end()), us.end());
  double worst = 0;
  for (double u : us)
    for (int l = 0; l <= kAlong; ++l) {
      const double v = static_cast<double>(l) / kAlong;
      const Point2 p{(1 - v) * ((1 - u) * q[0].x + u * q[1].x) + v * ((1 - u) * q[3].x + u * q[2].x),
                     (1 - v) * ((1 - u) * q[0].y + u * q[1].y) + v * ((1 - u) * q[3].y + u * q[2].y)};
      double rest = 0;
      for (const PatchField* o : others) rest = deeper_wins(rest, o->at(p));
      worst = std::max(worst, std::abs(deeper_wins(rest, patch.at_uv(u, v)) - rest));
    }
  return worst;
}

}  // namespace detail
}  // namespace furrow::tracks

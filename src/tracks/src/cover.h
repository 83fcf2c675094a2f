#pragma once
// Inside the tracks module: how much a patch adds to the surface (cover.cpp).

#include <cstdint>
#include <span>

#include "furrow/tracks/patch.h"

namespace furrow::tracks::detail {

// A cell of a square grid laid over patches' boxes, as a hash key (near_copies, the drop loop).
inline std::uint64_t cell_key(std::int64_t i, std::int64_t j) {
  return static_cast<std::uint64_t>(i) * 0x9E3779B97F4A7C15ull ^ static_cast<std::uint64_t>(j);
}

// Whether every corner of the quad lies strictly inside the square [x0, x1] x [y0, y1]: a tile
// leaves out or drops only such patches (one across its border is kept by the neighbour too).
inline bool wholly_inside(const PatchQuad& q, double x0, double y0, double x1, double y1) {
  for (const Point2& c : q.corners)
    if (!(c.x > x0 && c.y > y0 && c.x < x1 && c.y < y1)) return false;
  return true;
}

// The most the surface that `others` make ("deeper wins") changes where `patch` joins them,
// sampled on a grid of the patch's quad and at its section's corners [m]: 0 when the patch adds
// nothing. build_track_tile drops, of the patches at a failure, the one that adds least.
double surface_excess(const PatchField& patch, std::span<const PatchField* const> others);

}  // namespace furrow::tracks::detail

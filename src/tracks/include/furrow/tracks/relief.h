#pragma once
// The relief layer's values (tdb::ReliefTile) from track patches: what renderers shade trails by
// where the track meshes are not drawn.
//
// Level 0: each height sample's footprint is its cell, one spacing on a side centred on it. The
// sample holds the deepest rut whose floor (the quad without its rims) holds one of the
// footprint's points below (or whose centre line passes nearest it), and the share of the footprint the floors
// cover: the union of every patch's floor, point-sampled at one jittered point in each of K x K
// sub-cells of the footprint (K for sub-cells of 5 cm, 4 to 32), so that a rear wheel in a front
// wheel's rut or a second pass counts once, and a rut narrower than a sub-cell (a coarse DEM)
// is caught in proportion to its width.
//
// Coarser levels: a level's sample (I, J) sits on the finer level's sample (2I, 2J); its
// coverage is the finer level's under a tent filter (weights 1/4, 1/2, 1/4 along each axis) and
// its depth the deepest of those nine samples: a pyramid, as mipmaps are built, so that a trail
// keeps its mean darkness at every level instead of filling whole coarse footprints.

#include <cstdint>
#include <functional>
#include <span>
#include <vector>

#include "furrow/tracks/track_tile.h"

namespace furrow::tracks {

struct ReliefValue {
  std::int16_t depth_mm = 0;   // <= 0
  std::uint8_t coverage = 0;   // 255: the whole footprint is rut; 0 where depth_mm is 0

  bool operator==(const ReliefValue&) const = default;
};

struct ReliefSample {
  std::int64_t i = 0, j = 0;  // level-0 sample, from the world's south-west corner
  ReliefValue value;
};

// Level 0's values under the patches (world metres from the south-west corner), for the samples
// of a width x height grid at spacing (sx, sy); sorted by (j, i). Patches without a finite depth
// of a millimetre or more, with a corner that is not finite, off the grid or over 256 samples
// across (no wheel's step is) lower nothing.
std::vector<ReliefSample> rasterise_ruts(std::span<const TrackPatch> patches, double spacing_x_m, double spacing_y_m,
                                         std::int64_t width, std::int64_t height);

// One pyramid step: the coarser level's sample (I, J) from the finer level's values (`finer`
// answers 0 outside its grid).
ReliefValue reduce_relief(const std::function<ReliefValue(std::int64_t, std::int64_t)>& finer, std::int64_t I, std::int64_t J);

}  // namespace furrow::tracks

#pragma once
// Inside the tracks module: how much a patch adds to the surface (cover.cpp).

#include <span>

#include "furrow/tracks/patch.h"

namespace furrow::tracks::detail {

// The most the surface that `others` make ("deeper wins") changes where `patch` joins them,
// sampled on a grid of the patch's quad and at its section's corners [m]: 0 when the patch adds
// nothing. build_track_tile drops, of the patches at a failure, the one that adds least.
double surface_excess(const PatchField& patch, std::span<const PatchField* const> others);

}  // namespace furrow::tracks::detail

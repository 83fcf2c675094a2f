#pragma once
// The level pyramid: level k+1 takes every other sample of level k, so coarse samples coincide
// exactly with fine ones (the clipmap relies on this). Kinds combine upward: a coarse tile over
// terrain and ocean children is coast.

#include <cstdint>
#include <optional>
#include <span>

#include "furrow/terrain_db/database.h"
#include "furrow/terrain_db/pipeline.h"

namespace furrow::tdb {

// Builds levels 1..levels-1 from level 0 (which must be complete), committing level by level.
Status build_pyramid(TerrainDb& db, const PipelineOptions& options = {});

// Kind of a coarse tile from its children's kinds (absent children are skipped).
TileKind combine_kinds(std::span<const std::optional<TileKind>> children);

// Encodes a tile of quantised samples with the world's settings and classifies it.
// Level 0 kinds come from the samples; pass the children's kinds for coarser levels.
Result<TileWrite> make_height_write(const WorldMeta& meta, TileId id, std::span<const std::int32_t> q,
                                    std::uint32_t width, std::uint32_t height,
                                    std::optional<TileKind> kind_override = std::nullopt);

}  // namespace furrow::tdb

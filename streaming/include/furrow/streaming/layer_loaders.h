#pragma once
// Loaders for the layers terrain-db's codecs define (grid_layers.h): the soil map and the track
// relief, paged like heights (pager.h). Other modules bring their own loaders for their layers.

#include <memory>

#include "furrow/streaming/pager.h"
#include "furrow/terrain_db/grid_layers.h"

namespace furrow::stream {

struct SoilContent final : LayerContent {
  tdb::SoilTile tile;
  std::uint64_t bytes() const override;
};
struct ReliefContent final : LayerContent {
  tdb::ReliefTile tile;
  std::uint64_t bytes() const override;
};

// Soil tiles (level 0), wanted under the vehicles. A tile the world does not store is the
// world's default soil, uniform (WorldMeta::default_soil). Edits write soil tiles back.
std::unique_ptr<LayerLoader> make_soil_loader();
// Relief tiles (every level), wanted wherever heights are. A tile the world does not store has
// no relief (nullptr content). Checks each tile's size against its level's grid.
std::unique_ptr<LayerLoader> make_relief_loader();
// The relief as a height overlay (PagerConfig::height_overlays): each height tile lowered by its
// relief tile's depths as it loads, the relief kept beside it for shading (find_relief). The
// same decode and checks as the loader's; a relief tile of another size than its height tile
// fails the height tile.
std::shared_ptr<const HeightOverlay> make_relief_overlay();

// The content of a resident soil or relief tile (nullptr when not resident, or resident empty).
const tdb::SoilTile* find_soil(Pager& pager, TileId id);
const tdb::ReliefTile* find_relief(Pager& pager, TileId id);
// The relief a resident height tile was lowered by (make_relief_overlay), nullptr for none.
const tdb::ReliefTile* find_relief(const ResidentTile& tile);

}  // namespace furrow::stream

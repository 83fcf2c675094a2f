#pragma once
// The layer registry: what this build knows of each layer's tiles. A module that owns a layer
// (terrain-db: height, soil, relief; furrow::tracks: tracks; dust and ocean when they come)
// registers its codec; verify_world and `furrow db info` walk the registry, so adding a layer
// touches no lower module. A layer in a world that no registered codec knows is still reported,
// by its id.
//
// Codecs are plain values; a registry is built once (LayerRegistry::core() plus each module's
// register_...(registry)) and then only read, by any number of threads.

#include <cstdint>
#include <functional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "furrow/terrain_db/height_codec.h"
#include "furrow/terrain_db/result.h"
#include "furrow/terrain_db/tile_id.h"
#include "furrow/terrain_db/world.h"

namespace furrow::tdb {

// What a check sees of the world besides the blob.
struct LayerCheckContext {
  const WorldMeta& meta;
  TileId id;
  // The height tile with the same id (read on demand: layers that must match its grid ask).
  std::function<Result<HeightTile>()> height;
};

struct LayerCodec {
  Layer id = Layer::kHeight;
  std::string name;               // as in reports and JSON ("tracks")
  std::uint16_t newest_version = 1;  // the format version this build writes
  bool every_level = false;       // tiles at every pyramid level, or at level 0 only
  // Decodes a blob on its own and says whether it is whole (what the fuzz targets drive).
  std::function<Status(std::span<const std::uint8_t> blob)> decode;
  // Checks a blob against the world around it: its size against the level grid, a mesh against
  // the terrain. Empty: decode is the whole check.
  std::function<Status(std::span<const std::uint8_t> blob, const LayerCheckContext& context)> check;
  // One line about a decoded blob ("v2, 3 soils, 64 x 32 cells"); empty: the format version only.
  std::function<std::string(std::span<const std::uint8_t> blob)> describe;
};

class LayerRegistry {
 public:
  // The layers terrain-db owns: height (every level), soil (level 0), relief (every level).
  static LayerRegistry core();

  // Fails on a codec without a name or decode, or an id or name already registered.
  Status add(LayerCodec codec);
  const LayerCodec* find(Layer id) const noexcept;
  const LayerCodec* find(std::string_view name) const noexcept;
  std::span<const LayerCodec> codecs() const noexcept { return codecs_; }

 private:
  std::vector<LayerCodec> codecs_;
};

// The name of a layer id for reports: the registered codec's name, else "layer N (unknown)".
std::string layer_name(const LayerRegistry& registry, std::uint8_t id);

// The format version a blob says it is in, from the envelope or the legacy headers (each
// legacy magic names its layer); 0 when the blob is too short or not a furrow blob.
std::uint16_t blob_version(std::span<const std::uint8_t> blob) noexcept;

}  // namespace furrow::tdb

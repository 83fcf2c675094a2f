#pragma once
// Two small per-tile layers that hold one value per grid point or cell: the soil map and the
// track relief. Version 2 (written now) is the blob envelope (envelope.h) with an 8-byte layer
// header (width, height: u32 each, cells for soil, samples for relief) and a zstd payload;
// version 1 (a 32-byte header of its own: magic, version, size, payload sizes, CRC-32 of header
// and payload) is still read. Encoding is deterministic.
//
// Soil (Layer::kSoil, level 0): one soil id per terrain cell of the tile (cell (i, j) spans
// samples i..i+1, j..j+1, row-major from the south), and the tile's palette of soil names; a tile
// with one soil stores no ids. Cells of tiles without a soil tile take the world's default soil.
//
// Relief (Layer::kRelief, every level): the depression tracks make at each height sample of the
// tile [mm, <= 0]: the deepest rut inside the sample's footprint at that level, so that a rut
// narrower than the sample spacing still lowers the coarse surface and a trail stays visible
// from far away. Heights themselves stay as imported; renderers add the relief.

#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "furrow/terrain_db/result.h"
#include "furrow/terrain_db/tile_id.h"

namespace furrow::tdb {

inline constexpr std::uint16_t kSoilTileVersion = 2;
inline constexpr std::uint16_t kReliefTileVersion = 2;
inline constexpr std::size_t kMaxSoilPalette = 255;

struct SoilTile {
  std::uint32_t cells_x = 0, cells_y = 0;  // cells (samples - 1) per side
  std::vector<std::string> palette;        // soil names; ids index it
  std::vector<std::uint8_t> ids;           // cells_x * cells_y, or empty when the tile is uniform (palette[0])

  std::uint8_t id_at(std::uint32_t i, std::uint32_t j) const { return ids.empty() ? 0 : ids[std::size_t{j} * cells_x + i]; }
  const std::string& soil_at(std::uint32_t i, std::uint32_t j) const { return palette[id_at(i, j)]; }
};

// Fails on an empty palette, a palette over kMaxSoilPalette names, a name that is empty or over
// 64 bytes, ids of the wrong count or beyond the palette.
Result<std::vector<std::uint8_t>> encode_soil_tile(const SoilTile& tile);
// Checks every byte; kUnsupported for a newer version, kCorrupt for anything damaged.
Result<SoilTile> decode_soil_tile(std::span<const std::uint8_t> blob);

struct ReliefTile {
  std::uint32_t width = 0, height = 0;  // samples, as the height tile's
  std::vector<std::int16_t> depth_mm;   // width * height, row-major from the south, <= 0
  bool empty() const;
};

std::vector<std::uint8_t> encode_relief_tile(const ReliefTile& tile);
Result<ReliefTile> decode_relief_tile(std::span<const std::uint8_t> blob);
// Two writers' relief tiles merged (TileWrite::merge): each sample the deeper of the two.
// Commutative, associative and idempotent. A stored tile of another size is replaced.
Result<std::vector<std::uint8_t>> merge_relief_tiles(std::span<const std::uint8_t> stored, std::span<const std::uint8_t> incoming);

}  // namespace furrow::tdb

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
// narrower than the sample spacing still lowers the coarse surface (at a coarser level the deepest
// of the 3 x 3 finer samples it rests on); and (version 3) the share of
// the footprint the ruts cover [0, 255 = all], so that a renderer shades a coarse sample by how
// much of it is rut (two ruts stay two where the level resolves them and fade into one band
// where it does not) rather than darkening the whole footprint. Level 0's footprint is the
// sample's cell (spacing on a side, centred on it); a coarser level's is its tent filter over
// the finer level (the trail writer builds the pyramid, tracks::relief). Tiles of versions 1 and 2
// hold no coverage: they decode with every rutted sample covered (what they were drawn as).
// Heights themselves stay as imported; renderers add the relief.

#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "furrow/terrain_db/result.h"
#include "furrow/terrain_db/tile_id.h"

namespace furrow::tdb {

inline constexpr std::uint16_t kSoilTileVersion = 2;
inline constexpr std::uint16_t kReliefTileVersion = 3;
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
  // width * height: the footprint's share that is rut, 255 all of it; empty (when encoding): a
  // rutted sample is all covered. A decoded tile always has it.
  std::vector<std::uint8_t> coverage;
  bool empty() const;
};

// The merge rule of one sample (merge_relief_tiles, and every writer of relief): the deeper depth
// and the larger coverage. Whether the sample changed.
inline bool deepen_relief(ReliefTile& t, std::size_t k, std::int16_t depth_mm, std::uint8_t coverage) {
  bool changed = false;
  if (depth_mm < t.depth_mm[k]) t.depth_mm[k] = depth_mm, changed = true;
  if (coverage > t.coverage[k]) t.coverage[k] = coverage, changed = true;
  return changed;
}

// A coverage of the wrong count is written as none (every rutted sample covered).
std::vector<std::uint8_t> encode_relief_tile(const ReliefTile& tile);
// Checks every byte: a depth above 0, or coverage where no rut is, is kCorrupt.
Result<ReliefTile> decode_relief_tile(std::span<const std::uint8_t> blob);
// Two writers' relief tiles merged (TileWrite::merge): each sample the deeper of the two depths
// and the larger of the two coverages.
// Commutative, associative and idempotent. A stored tile of another size is replaced.
Result<std::vector<std::uint8_t>> merge_relief_tiles(std::span<const std::uint8_t> stored, std::span<const std::uint8_t> incoming);

}  // namespace furrow::tdb

#pragma once
// Settled dust in the world: the `dust` layer (Layer::kDust, level 0), one tile per level-0
// tile with the settled mass per terrain cell [g/m^2] and the deposit's bulk density.
//
// Layer format v1 (the blob envelope, envelope.h): a 16-byte layer header (cells x, cells y:
// u32; bulk density [kg/m^3]: f64) and a zstd payload of cells_x * cells_y little-endian
// float32 [g/m^2], row-major from the south (cell (i, j) spans samples i..i+1, j..j+1 of the
// height tile). Every value is finite and >= 0; the density lies in [10, 5000] kg/m^3.
//
//
// This header and dust_tile.cpp depend on terrain-db alone (the fuzz build instruments them).

#include <cstdint>
#include <span>
#include <vector>

#include "furrow/terrain_db/layer_registry.h"
#include "furrow/terrain_db/result.h"

namespace furrow::dust {

inline constexpr std::uint16_t kDustTileVersion = 1;

struct DustTile {
  std::uint32_t cells_x = 0, cells_y = 0;
  double density_kg_m3 = 1400;
  std::vector<float> grams_m2;  // cells_x * cells_y

  double total_grams(double cell_area_m2) const;
  double thickness_m(std::uint32_t i, std::uint32_t j) const {
    return static_cast<double>(grams_m2[std::size_t{j} * cells_x + i]) * 1e-3 / density_kg_m3;
  }
};

Result<std::vector<std::uint8_t>> encode_dust_tile(const DustTile& tile);
// Checks every byte; kUnsupported for a newer version, kCorrupt for anything damaged.
Result<DustTile> decode_dust_tile(std::span<const std::uint8_t> blob);

// Registers the dust layer's codec (decode, its cells against the height tile's, describe).
Status register_dust_layer(tdb::LayerRegistry& registry);

// The bulk densities a dust tile may hold [kg/m^3].
bool dust_density_ok(double density_kg_m3) noexcept;

}  // namespace furrow::dust

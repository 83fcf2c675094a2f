#pragma once
// The ocean layer (Layer::kOcean, level 0): one sea state per ocean or coast tile. The water's
// depth is not stored: it is sea level minus the sea floor of the height layer.
//
// Format v1 (the blob envelope, envelope.h; no layer header): a payload of 64 bytes,
// little-endian: u8 spectrum (SeaState's Spectrum), 7 bytes zero, then f64 Hs, Tp, gamma,
// direction [deg], spreading s, current x, current y [m/s]. Checked: a known spectrum, zero
// padding, finite values, Tp in (0, 100) s, Hs in (0, 50) m, gamma in [1, 10], spreading in
// [0, 100], a current under 10 m/s.

#include <cstdint>
#include <memory>
#include <span>
#include <vector>

#include "furrow/ocean/waves.h"
#include "furrow/streaming/pager.h"
#include "furrow/terrain_db/layer_registry.h"
#include "furrow/terrain_db/result.h"

namespace furrow::ocean {

inline constexpr std::uint16_t kOceanTileVersion = 1;

struct OceanTile {
  SeaState sea;
  double current_x_mps = 0, current_y_mps = 0;
};

Result<std::vector<std::uint8_t>> encode_ocean_tile(const OceanTile& tile);
Result<OceanTile> decode_ocean_tile(std::span<const std::uint8_t> blob);
// A state the codec refuses to decode, with its reason; encode also refuses what check_wave_shape
// does (tiles written before that check, with shorter or steeper seas, still read).
Status check_sea_state(const SeaState& sea);

// Registers the ocean layer's codec (decode; check: a level-0 tile whose height tile reaches the
// sea; describe).
Status register_ocean_layer(tdb::LayerRegistry& registry);

struct OceanContent final : stream::LayerContent {
  OceanTile tile;
  std::uint64_t bytes() const override { return sizeof(*this); }
};
// Ocean tiles (level 0), wanted on request. A tile the world stores no sea state for is calm
// (nullptr content).
std::unique_ptr<stream::LayerLoader> make_ocean_loader();

}  // namespace furrow::ocean

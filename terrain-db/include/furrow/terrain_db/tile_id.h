#pragma once
// Tile identity in the quadtree: small constexpr value types (after cesium-native's tile IDs).
// Level 0 is the finest level; level k+1 takes every other sample of level k, so a tile at
// level k+1 covers the 2 x 2 tiles beneath it.

#include <array>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <string>

namespace furrow::tdb {

struct TileId {
  std::uint32_t level = 0;
  std::uint32_t x = 0;  // column, increasing east
  std::uint32_t y = 0;  // row, increasing north

  constexpr bool operator==(const TileId&) const noexcept = default;
  constexpr auto operator<=>(const TileId&) const noexcept = default;

  constexpr TileId parent() const noexcept { return {level + 1, x / 2, y / 2}; }
  // Children in the order (0,0) (1,0) (0,1) (1,1); only meaningful for level > 0.
  constexpr std::array<TileId, 4> children() const noexcept {
    return {TileId{level - 1, 2 * x, 2 * y}, TileId{level - 1, 2 * x + 1, 2 * y},
            TileId{level - 1, 2 * x, 2 * y + 1}, TileId{level - 1, 2 * x + 1, 2 * y + 1}};
  }
  // Neighbour by offset on the same level; the caller checks it against the level's grid.
  constexpr TileId neighbour(int dx, int dy) const noexcept {
    return {level, static_cast<std::uint32_t>(static_cast<std::int64_t>(x) + dx),
            static_cast<std::uint32_t>(static_cast<std::int64_t>(y) + dy)};
  }
  // "level/x/y", the name used in reports and JSON.
  std::string to_string() const;
};

// Layers share one key scheme (layer, level, x, y). Values are stored on disk: never renumber.
enum class Layer : std::uint8_t {
  kHeight = 0,
  kTracks = 1,
  kSoil = 2,
  kDust = 3,
  kOcean = 4,
  kRelief = 5,  // track depressions per height sample, every level (grid_layers.h)
  kTrackPatches = 6,  // patches a host sharing a server published and no tracks tile holds yet (tracks/track_tile.h)
};
const char* to_string(Layer layer) noexcept;

// What a tile holds, decided by sea level at import. Stored on disk: never renumber.
enum class TileKind : std::uint8_t {
  kTerrain = 0,  // every sample above sea level
  kOcean = 1,    // every sample at or below sea level
  kCoast = 2,    // both
};
const char* to_string(TileKind kind) noexcept;

}  // namespace furrow::tdb

template <>
struct std::hash<furrow::tdb::TileId> {
  std::size_t operator()(const furrow::tdb::TileId& id) const noexcept {
    // level < 32 and x, y < 2^28 in any world furrow accepts: pack and mix (splitmix64 finaliser).
    std::uint64_t k = (std::uint64_t{id.level} << 58) ^ (std::uint64_t{id.x} << 29) ^ id.y;
    k ^= k >> 30; k *= 0xbf58476d1ce4e5b9ULL;
    k ^= k >> 27; k *= 0x94d049bb133111ebULL;
    k ^= k >> 31;
    return static_cast<std::size_t>(k);
  }
};

#pragma once
// What the tracks layer's blob stores, shared by its codec (track_codec.cpp) and the build policy
// that rounds meshes to it (track_tile.cpp).

#include <cmath>
#include <cstdint>
#include <limits>

namespace furrow::tracks::format {

inline constexpr double kGrid = 1.0 / 65536.0;  // stored positions [m]
inline constexpr double kZ = 1e-4;              // stored heights and depths [m]
inline constexpr std::uint32_t kNoGrid = std::numeric_limits<std::uint32_t>::max();

// v in whole steps, rounded to nearest.
inline std::int64_t q(double v, double step) { return static_cast<std::int64_t>(std::llround(v / step)); }

}  // namespace furrow::tracks::format

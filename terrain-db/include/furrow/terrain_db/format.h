#pragma once
// The on-disk format is an API. Each feature has a named constant: the format version that
// introduced it. Readers branch on these and refuse a version they do not know.

#include <cstdint>

namespace furrow::tdb::format {

// The database file format version, stored in SQLite's user_version and in meta.format_version.
inline constexpr std::uint32_t kVersion = 1;
// Oldest version this build still reads.
inline constexpr std::uint32_t kOldestReadable = 1;

// SQLite application_id, so a furrow reader refuses any other SQLite file: 'FRRW'.
inline constexpr std::int32_t kApplicationId = 0x46525257;

// Features and the version that introduced them.
inline constexpr std::uint32_t kFeatureHeightLayer = 1;      // layer 0: quantised heights
inline constexpr std::uint32_t kFeatureTileKinds = 1;        // terrain / ocean / coast per tile
inline constexpr std::uint32_t kFeaturePyramid = 1;          // levels by 2:1 decimation
inline constexpr std::uint32_t kFeatureMinMaxColumns = 1;    // min_m / max_m in the tile index
inline constexpr std::uint32_t kFeatureAnisotropicSpacing = 1;  // spacing_x_m and spacing_y_m

// Height tile codec (the blob in layer kHeight). The blob carries its own version byte.
inline constexpr std::uint8_t kHeightCodecVersion = 1;
inline constexpr char kHeightMagic[4] = {'F', 'R', 'H', 'T'};

}  // namespace furrow::tdb::format

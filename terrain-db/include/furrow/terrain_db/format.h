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

// SQLite's page size for new worlds (a file keeps its own: worlds of any page size read). 16 KiB:
// a 257^2 height tile's blob, about 24 KB, is one leaf cell and one overflow page, where 4 KiB
// pages (worlds made before) take a leaf cell and five or six overflow pages.
inline constexpr int kNewWorldPageSize = 16384;

// Features and the version that introduced them.
inline constexpr std::uint32_t kFeatureHeightLayer = 1;      // layer 0: quantised heights
inline constexpr std::uint32_t kFeatureTileKinds = 1;        // terrain / ocean / coast per tile
inline constexpr std::uint32_t kFeaturePyramid = 1;          // levels by 2:1 decimation
inline constexpr std::uint32_t kFeatureMinMaxColumns = 1;    // min_m / max_m in the tile index
inline constexpr std::uint32_t kFeatureAnisotropicSpacing = 1;  // spacing_x_m and spacing_y_m

// Every layer's blobs: the blob envelope (envelope.h), from these layer versions on. Blobs of
// the versions before keep their own headers and are still read.
inline constexpr std::uint16_t kFeatureEnvelopeHeight = 2;   // height codec version 2
inline constexpr std::uint16_t kFeatureEnvelopeGrid = 2;     // soil and relief version 2
inline constexpr std::uint16_t kFeatureEnvelopeTracks = 3;   // tracks version 3

// Height tile codec version 1's own magic (version 2 and later: the envelope's).
inline constexpr char kHeightMagic[4] = {'F', 'R', 'H', 'T'};

}  // namespace furrow::tdb::format

#pragma once
// GDAL adapters: rasters in (import), GeoTIFF out (export), shaded relief PNG. GDAL's types
// stay behind this header.

#include <array>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "furrow/terrain_db/result.h"
#include "furrow/terrain_db/tile_id.h"
#include "furrow/terrain_db/world.h"

namespace furrow::pre {

struct ImportOptions {
  std::optional<double> spacing_m;  // override the raster's spacing [m] (with a geographic raster: the resampled grid's)
  // A geographic raster (degrees) is resampled by default into the UTM zone of its centre, on
  // square cells at its finer spacing in metres (GDAL's warper, bilinear), so that drives,
  // tracks and the stitcher get square metric cells. true: import the source grid as it is,
  // with its spacing converted to metres at the centre latitude (cells are then rectangular).
  bool keep_grid = false;
  double quantum_m = 0.01;          // [m]
  double sea_level_m = 0.0;         // [m]
  int band = 1;
  bool overwrite = false;
  unsigned threads = 0;
  std::size_t gdal_cache_mb = 256;  // GDAL's block cache: import memory stays bounded by it
  std::function<void(std::uint64_t, std::uint64_t)> progress;
  // Called with the staged world's path once it is whole, before it is renamed over OUT (the
  // soil map of `db import --soil-raster`): an error leaves OUT as it was.
  std::function<Status(const std::filesystem::path& staged)> before_commit;
};

struct ImportReport {
  std::uint32_t width = 0, height = 0;
  double spacing_x_m = 0, spacing_y_m = 0;
  bool geographic = false;          // the source was in degrees
  std::string resampled_to;         // the projected grid a geographic source was resampled to ("UTM zone 16N"); empty: kept
  double centre_latitude_deg = 0;
  std::uint64_t nodata_filled = 0;  // samples that were nodata, filled by GDALFillNodata
  std::string data_type;            // GDAL's name (Int16, UInt16, Float32, ...)
  std::vector<std::string> notes;   // what a user should know (conversions, fills)
  double seconds = 0;
};

Result<ImportReport> import_raster(const std::filesystem::path& raster, const std::filesystem::path& out,
                                   const ImportOptions& options = {});

struct ExportOptions {
  std::uint32_t level = 0;
  std::function<void(std::uint64_t, std::uint64_t)> progress;
  // Changes a tile's heights before they are written (samples row-major, row 0 southmost): how
  // `furrow db export --with-tracks` burns the tracks in.
  std::function<void(tdb::TileId id, std::uint32_t width, std::uint32_t height, std::vector<float>& heights)> adjust;
  // The memory the export may use [MiB]: furrow's strips of 256 rows (two for 256-cell tiles) plus GDAL's block
  // cache, which gets the rest (GDAL's own default is 5 % of RAM, whatever the raster).
  std::uint32_t cache_mb = 256;
  // Threads compressing blocks (GDAL's NUM_THREADS); 0: every core.
  std::uint32_t threads = 0;
  // Cloud-Optimized GeoTIFF (GDAL's COG driver) with the pyramid's own levels as its overviews.
  bool cog = false;
};

struct ExportReport {
  std::uint32_t level = 0, width = 0, height = 0;
  std::uint32_t overviews = 0;       // COG: the pyramid levels stored as overviews
  std::uint64_t file_bytes = 0;
  std::uint64_t strip_bytes = 0;     // furrow's buffers
  std::uint64_t gdal_cache_bytes = 0;
  std::uint32_t threads = 0;
  double seconds = 0;
};

// A Float32 GeoTIFF (tiled 256 x 256, DEFLATE with the floating-point predictor) of one level,
// georeferenced when the world has a CRS, written block row by block row (each block once and
// whole) within options.cache_mb, compressed on options.threads; or a COG with overviews. Written
// to OUT.partial and renamed over OUT when complete: a failed export leaves OUT as it was.
Result<ExportReport> export_geotiff(const std::filesystem::path& db, const std::filesystem::path& out_tif,
                                    const ExportOptions& options = {});

// A soil map from a raster of class codes (band 1, integers; a land-cover map, say): each
// level-0 cell of the world takes the code of the raster pixel under its centre (the cell's CRS
// position through the raster's geotransform). Codes map to soil names through `classes`; cells
// outside the raster, on nodata, or with a code not in `classes` keep the world's default soil.
// Writes the soil layer's tiles (replacing those there), a transaction per row of tiles.
struct SoilRasterOptions {
  std::map<std::int64_t, std::string> classes;  // code -> soil name (the caller checks the names)
  std::string default_soil;                     // for cells the raster leaves out
  std::function<void(std::uint64_t, std::uint64_t)> progress;
};
struct SoilRasterReport {
  std::uint64_t tiles_written = 0;
  std::uint64_t cells_from_raster = 0;
  std::uint64_t cells_default = 0;              // outside, nodata, or an unmapped code
  std::map<std::string, std::uint64_t> cells_by_soil;
};
Result<SoilRasterReport> write_soil_from_raster(const std::filesystem::path& db, const std::filesystem::path& raster,
                                                const SoilRasterOptions& options);

struct ReliefOptions {
  std::uint32_t max_pixels = 1024;  // the longer side of the picture
};
// A shaded-relief picture (GDAL's hillshade over a hypsometric colour ramp) of the coarsest
// level that is at least max_pixels wide.
Status write_relief_png(const std::filesystem::path& db, const std::filesystem::path& out_png,
                        const ReliefOptions& options = {});

// Values of bands 1..bands of a raster at points in the world's local metres (the frame of
// `furrow height`): each point through the world's CRS (or taken as local metres when the world
// has none), into the raster's CRS when it has another, then through the raster's geotransform
// to the pixel under it. nullopt for a point outside the raster or on a band's nodata. Fails on a
// missing or unreadable raster, one with fewer bands, no geotransform, or a rotated one.
Result<std::vector<std::optional<std::vector<double>>>> sample_raster(const std::filesystem::path& raster, const tdb::WorldMeta& meta,
                                                                      const std::vector<std::array<double, 2>>& local_points, int bands);

}  // namespace furrow::pre

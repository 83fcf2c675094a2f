#pragma once
// The GDAL adapters shared by import, export, the relief picture and the soil raster: datasets
// as RAII handles, quiet error handling that turns GDAL's last message into an Error, and the
// geodesy of geographic rasters. GDAL is private to tools/preprocess: nothing here is public.

#include <cpl_conv.h>
#include <cpl_error.h>
#include <cpl_string.h>
#include <gdal.h>
#include <gdal_alg.h>
#include <gdal_utils.h>
#include <ogr_srs_api.h>

#include <filesystem>
#include <functional>
#include <memory>
#include <string>
#include <utility>

#include "furrow/preprocess/raster.h"
#include "furrow/terrain_db/database.h"
#include "furrow/terrain_db/result.h"

namespace furrow::pre::gdal {

struct DatasetCloser {
  void operator()(void* ds) const noexcept;
};
using Dataset = std::unique_ptr<void, DatasetCloser>;
inline GDALDatasetH h(const Dataset& d) { return static_cast<GDALDatasetH>(d.get()); }

struct SrsDeleter {
  void operator()(void* s) const noexcept;
};

// GDAL reports through a global handler; keep it quiet and turn the last message into an Error.
struct QuietGdal {
  QuietGdal();
  ~QuietGdal();
  QuietGdal(const QuietGdal&) = delete;
  QuietGdal& operator=(const QuietGdal&) = delete;
};

std::string gdal_message();
void register_gdal();
Result<Dataset> open_raster(const std::filesystem::path& path);
// Metres per degree of latitude and longitude at latitude phi on an ellipsoid (a, 1/f).
std::pair<double, double> metres_per_degree(double phi_deg, double a, double inv_f);

// Writes level `level` of `db` into `band` (which has the level's size), through options.adjust
// when set, in whole strips of strip_rows raster rows from the top (a block row of a tiled
// raster, so that each block is written once and whole), each tile read once; after_strip runs
// after each strip is written.
// The most strips write_level holds at once: those a tile row's tile_size + 1 rows reach.
constexpr std::uint32_t strips_open(std::uint32_t tile_size, std::uint32_t strip_rows) { return (tile_size + strip_rows - 1) / strip_rows + 1; }
Status write_level(tdb::TerrainDb& db, std::uint32_t level, GDALRasterBandH band, std::uint32_t strip_rows,
                   const std::function<void(std::uint64_t, std::uint64_t)>& progress, const ExportOptions& options,
                   const std::function<Status()>& after_strip = {});
// The geotransform and CRS of level `level` (sample centres to pixel corners).
void set_georeference(GDALDatasetH ds, const tdb::WorldMeta& m, std::uint32_t level, std::uint32_t height_samples);

}  // namespace furrow::pre::gdal

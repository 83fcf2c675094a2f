#include "furrow/preprocess/raster.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <memory>
#include <mutex>
#include <numbers>
#include <optional>

#include "furrow/terrain_db/database.h"
#include "furrow/terrain_db/grid_layers.h"
#include "furrow/terrain_db/pipeline.h"
#include "furrow/terrain_db/pyramid.h"
#include "gdal_support.h"
#include "staged_output.h"

namespace furrow::pre {

namespace fs = std::filesystem;
using namespace gdal;

Status export_geotiff(const fs::path& db_path, const fs::path& out_tif, const ExportOptions& options) {
  register_gdal();
  auto db = tdb::TerrainDb::open(db_path, tdb::OpenMode::kReadOnly);
  if (!db) return std::move(db).error();
  const tdb::WorldMeta& m = db->meta();
  if (options.level >= m.levels)
    return make_error(ErrorCode::kInvalidArgument, "--level " + std::to_string(options.level) + " does not exist (the world has " +
                                                       std::to_string(m.levels) + " levels, 0.." + std::to_string(m.levels - 1) + ")");
  const tdb::LevelGrid g = db->grid(options.level);
  QuietGdal quiet;
  GDALDriverH gtiff = GDALGetDriverByName("GTiff");
  const char* copts[] = {"TILED=YES", "BLOCKXSIZE=256", "BLOCKYSIZE=256", "COMPRESS=DEFLATE", "PREDICTOR=3", "BIGTIFF=IF_SAFER", nullptr};
  Dataset ds(GDALCreate(gtiff, out_tif.c_str(), static_cast<int>(g.width), static_cast<int>(g.height), 1, GDT_Float32,
                        const_cast<char**>(copts)));
  if (!ds) return make_error(ErrorCode::kIo, out_tif.string() + ": " + gdal_message());
  set_georeference(h(ds), m, options.level, g.height);
  GDALSetMetadataItem(h(ds), "FURROW_QUANTUM_M", std::to_string(m.quantum_m).c_str(), nullptr);
  GDALSetMetadataItem(h(ds), "FURROW_LEVEL", std::to_string(options.level).c_str(), nullptr);
  GDALSetMetadataItem(h(ds), "FURROW_SOURCE", m.source.c_str(), nullptr);
  FURROW_TRY(write_level(*db, options.level, h(ds), options.progress, options));
  GDALFlushCache(h(ds));
  if (CPLGetLastErrorType() >= CE_Failure) return make_error(ErrorCode::kIo, out_tif.string() + ": " + gdal_message());
  ds.reset();
  return Status::Ok();
}

}  // namespace furrow::pre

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

Result<SoilRasterReport> write_soil_from_raster(const fs::path& db_path, const fs::path& raster, const SoilRasterOptions& o) {
  register_gdal();
  if (o.classes.empty()) return make_error(ErrorCode::kInvalidArgument, "a soil raster needs classes (code=soil)");
  auto src = open_raster(raster);
  if (!src) return std::move(src).error();
  GDALDatasetH data = h(*src);  // the raster read below: the source, or the warp over it
  Dataset warped_ds;            // closed before the source it reads
  auto db = tdb::TerrainDb::open(db_path, tdb::OpenMode::kReadWrite);
  if (!db) return std::move(db).error();
  const tdb::WorldMeta meta = db->meta();
  QuietGdal quiet;
  GDALRasterBandH band = GDALGetRasterBand(data, 1);
  if (!band) return make_error(ErrorCode::kInvalidArgument, raster.string() + ": no band 1");
  const GDALDataType type = GDALGetRasterDataType(band);
  if (GDALDataTypeIsFloating(type) || GDALDataTypeIsComplex(type))
    return make_error(ErrorCode::kInvalidArgument, raster.string() + ": soil classes must be integer codes (it holds " +
                                                       GDALGetDataTypeName(type) + ")");
  double gt[6] = {0, 1, 0, 0, 0, -1};
  if (GDALGetGeoTransform(data, gt) != CE_None)
    return make_error(ErrorCode::kInvalidArgument, raster.string() + " has no geotransform: it cannot be placed on the world");
  if (gt[2] != 0.0 || gt[4] != 0.0 || !(gt[1] != 0.0) || !(gt[5] != 0.0) || !std::isfinite(gt[1] + gt[5] + gt[0] + gt[3]))
    return make_error(ErrorCode::kInvalidArgument, raster.string() + " is rotated or degenerate; warp it north-up first (gdalwarp)");
  const char* wkt = GDALGetProjectionRef(data);
  // A class raster in another CRS than the world (the DEM's geographic CRS, when the import
  // resampled the DEM to UTM) is warped onto the world's CRS at its cell size, nearest neighbour
  // (codes are not interpolated), through a VRT beside the world that is removed afterwards.
  struct Remover {
    fs::path p;
    ~Remover() { if (!p.empty()) { std::error_code e; fs::remove(p, e); } }
  } remove_vrt;
  if (wkt && *wkt && !meta.crs_wkt.empty()) {
    std::unique_ptr<void, SrsDeleter> a(OSRNewSpatialReference(wkt)), b(OSRNewSpatialReference(meta.crs_wkt.c_str()));
    if (a && b && !OSRIsSame(static_cast<OGRSpatialReferenceH>(a.get()), static_cast<OGRSpatialReferenceH>(b.get()))) {
      int src_nodata_set = 0;
      const double src_nodata = GDALGetRasterNoDataValue(band, &src_nodata_set);
      std::int64_t fill = 0;  // outside the source: a code that is no class (unless the source names its nodata)
      while (o.classes.count(fill)) ++fill;
      char tr_x[32], tr_y[32], nd[32];
      std::snprintf(tr_x, sizeof tr_x, "%.17g", meta.crs_spacing_x);
      std::snprintf(tr_y, sizeof tr_y, "%.17g", meta.crs_spacing_y);
      std::snprintf(nd, sizeof nd, "%.17g", src_nodata_set ? src_nodata : static_cast<double>(fill));
      std::vector<std::string> args = {"-of", "VRT", "-t_srs", meta.crs_wkt, "-tr", tr_x, tr_y, "-r", "near", "-dstnodata", nd, "-overwrite"};
      std::vector<char*> argv;
      for (auto& arg : args) argv.push_back(arg.data());
      argv.push_back(nullptr);
      std::unique_ptr<GDALWarpAppOptions, decltype(&GDALWarpAppOptionsFree)> wo(GDALWarpAppOptionsNew(argv.data(), nullptr), &GDALWarpAppOptionsFree);
      if (!wo) return make_error(ErrorCode::kIo, "GDAL warp options: " + gdal_message());
      remove_vrt.p = db_path.string() + ".soil.warp.tmp.vrt";
      GDALDatasetH in = data;
      int usage_error = 0;
      GDALDatasetH warped = GDALWarp(remove_vrt.p.c_str(), nullptr, 1, &in, wo.get(), &usage_error);
      if (!warped) return make_error(ErrorCode::kIo, raster.string() + ": warping onto the world's CRS failed (" + gdal_message() + ")");
      warped_ds.reset(warped);
      data = warped;
      band = GDALGetRasterBand(data, 1);
      if (GDALGetGeoTransform(data, gt) != CE_None) return make_error(ErrorCode::kIo, raster.string() + ": the warped raster has no geotransform");
    }
  }
  int has_nodata = 0;
  const double nodata = GDALGetRasterNoDataValue(band, &has_nodata);
  const int W = GDALGetRasterXSize(data), H = GDALGetRasterYSize(data);
  std::map<std::string, std::uint8_t> palette_index;
  SoilRasterReport report;
  const tdb::LevelGrid g = db->grid(0);
  std::vector<std::int32_t> window;
  for (std::uint32_t ty = 0; ty < g.tiles_y; ++ty) {
    std::vector<tdb::TileWrite> writes;
    for (std::uint32_t tx = 0; tx < g.tiles_x; ++tx) {
      const tdb::TileId id{0, tx, ty};
      const std::uint32_t cx = g.tile_width(tx) - 1, cy = g.tile_height(ty) - 1;
      if (cx == 0 || cy == 0) continue;
      // Pixel of each cell centre, and the window of pixels the tile needs.
      std::vector<std::int64_t> px(cx), py(cy);
      for (std::uint32_t i = 0; i < cx; ++i)
        px[i] = static_cast<std::int64_t>(std::floor((meta.origin_x + (g.tile_first(tx) + i + 0.5) * meta.crs_spacing_x - gt[0]) / gt[1]));
      for (std::uint32_t j = 0; j < cy; ++j)
        py[j] = static_cast<std::int64_t>(std::floor((meta.origin_y + (g.tile_first(ty) + j + 0.5) * meta.crs_spacing_y - gt[3]) / gt[5]));
      const auto [x0, x1] = std::minmax_element(px.begin(), px.end());
      const auto [y0, y1] = std::minmax_element(py.begin(), py.end());
      const std::int64_t wx0 = std::clamp<std::int64_t>(*x0, 0, W), wx1 = std::clamp<std::int64_t>(*x1 + 1, 0, W);
      const std::int64_t wy0 = std::clamp<std::int64_t>(*y0, 0, H), wy1 = std::clamp<std::int64_t>(*y1 + 1, 0, H);
      const int ww = static_cast<int>(wx1 - wx0), wh = static_cast<int>(wy1 - wy0);
      if (ww > 0 && wh > 0) {
        window.resize(static_cast<std::size_t>(ww) * static_cast<std::size_t>(wh));
        if (GDALRasterIO(band, GF_Read, static_cast<int>(wx0), static_cast<int>(wy0), ww, wh, window.data(), ww, wh, GDT_Int32, 0, 0) != CE_None)
          return make_error(ErrorCode::kIo, raster.string() + ": " + gdal_message());
      }
      tdb::SoilTile t;
      t.cells_x = cx;
      t.cells_y = cy;
      t.ids.resize(std::size_t{cx} * cy);
      std::map<std::string, std::uint8_t> local;
      auto id_of = [&](const std::string& name) {
        auto [it, fresh] = local.emplace(name, static_cast<std::uint8_t>(t.palette.size()));
        if (fresh) t.palette.push_back(name);
        return it->second;
      };
      for (std::uint32_t j = 0; j < cy; ++j)
        for (std::uint32_t i = 0; i < cx; ++i) {
          const std::string* soil = nullptr;
          if (px[i] >= wx0 && px[i] < wx1 && py[j] >= wy0 && py[j] < wy1) {
            const std::int32_t code = window[static_cast<std::size_t>(py[j] - wy0) * static_cast<std::size_t>(ww) + static_cast<std::size_t>(px[i] - wx0)];
            auto it = o.classes.find(code);
            if (!(has_nodata && static_cast<double>(code) == nodata) && it != o.classes.end()) soil = &it->second;
          }
          (soil ? report.cells_from_raster : report.cells_default)++;
          const std::string& name = soil ? *soil : o.default_soil;
          ++report.cells_by_soil[name];
          t.ids[std::size_t{j} * cx + i] = id_of(name);
        }
      if (t.palette.size() == 1) t.ids.clear();
      auto blob = tdb::encode_soil_tile(t);
      if (!blob) return std::move(blob).error();
      tdb::TileWrite w;
      w.layer = tdb::Layer::kSoil;
      w.id = id;
      w.blob = std::move(*blob);
      writes.push_back(std::move(w));
    }
    if (auto st = db->write_tiles(writes); !st) return std::move(st).error();
    report.tiles_written += writes.size();
    if (o.progress) o.progress(ty + 1, g.tiles_y);
  }
  return report;
}

}  // namespace furrow::pre

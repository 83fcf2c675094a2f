// pre::sample_raster (raster.h): a raster's bands at world points, for rasters of per-tile values
// (sea states for `furrow db sea --raster`).
#include <cmath>

#include "furrow/preprocess/raster.h"
#include "gdal_support.h"

namespace furrow::pre {

using namespace gdal;

Result<std::vector<std::optional<std::vector<double>>>> sample_raster(const std::filesystem::path& raster, const tdb::WorldMeta& meta,
                                                                      const std::vector<std::array<double, 2>>& points, int bands) {
  register_gdal();
  auto src = open_raster(raster);
  if (!src) return std::move(src).error();
  QuietGdal quiet;
  GDALDatasetH data = h(*src);
  if (GDALGetRasterCount(data) < bands)
    return make_error(ErrorCode::kInvalidArgument, raster.string() + " has " + std::to_string(GDALGetRasterCount(data)) + " bands, " +
                                                       std::to_string(bands) + " are needed");
  double gt[6] = {0, 1, 0, 0, 0, -1};
  if (GDALGetGeoTransform(data, gt) != CE_None)
    return make_error(ErrorCode::kInvalidArgument, raster.string() + " has no geotransform: it cannot be placed on the world");
  if (gt[2] != 0.0 || gt[4] != 0.0 || !(gt[1] != 0.0) || !(gt[5] != 0.0) || !std::isfinite(gt[1] + gt[5] + gt[0] + gt[3]))
    return make_error(ErrorCode::kInvalidArgument, raster.string() + " is rotated or degenerate; warp it north-up first (gdalwarp)");
  // The world's CRS to the raster's, when both have one and they differ.
  std::unique_ptr<void, SrsDeleter> world_srs, raster_srs;
  std::unique_ptr<void, decltype(&OCTDestroyCoordinateTransformation)> transform(nullptr, &OCTDestroyCoordinateTransformation);
  const char* wkt = GDALGetProjectionRef(data);
  if (wkt && *wkt && !meta.crs_wkt.empty()) {
    world_srs.reset(OSRNewSpatialReference(meta.crs_wkt.c_str()));
    raster_srs.reset(OSRNewSpatialReference(wkt));
    if (world_srs && raster_srs) {
      auto* a = static_cast<OGRSpatialReferenceH>(world_srs.get());
      auto* b = static_cast<OGRSpatialReferenceH>(raster_srs.get());
      OSRSetAxisMappingStrategy(a, OAMS_TRADITIONAL_GIS_ORDER);
      OSRSetAxisMappingStrategy(b, OAMS_TRADITIONAL_GIS_ORDER);
      if (!OSRIsSame(a, b)) {
        transform.reset(OCTNewCoordinateTransformation(a, b));
        if (!transform) return make_error(ErrorCode::kInvalidArgument, raster.string() + ": no transformation from the world's CRS (" + gdal_message() + ")");
      }
    }
  }
  const int width = GDALGetRasterXSize(data), height = GDALGetRasterYSize(data);
  std::vector<std::optional<std::vector<double>>> out;
  out.reserve(points.size());
  for (const auto& p : points) {
    double x = p[0], y = p[1];
    if (!meta.crs_wkt.empty()) {
      x = meta.origin_x + p[0] / meta.spacing_x_m * meta.crs_spacing_x;
      y = meta.origin_y + p[1] / meta.spacing_y_m * meta.crs_spacing_y;
    }
    if (transform && !OCTTransform(static_cast<OGRCoordinateTransformationH>(transform.get()), 1, &x, &y, nullptr)) {
      out.emplace_back();
      continue;
    }
    const double col = (x - gt[0]) / gt[1], row = (y - gt[3]) / gt[5];
    if (!(col >= 0 && row >= 0 && col < width && row < height)) {
      out.emplace_back();
      continue;
    }
    std::vector<double> values;
    for (int b = 1; b <= bands; ++b) {
      GDALRasterBandH band = GDALGetRasterBand(data, b);
      double v = 0;
      if (GDALRasterIO(band, GF_Read, static_cast<int>(col), static_cast<int>(row), 1, 1, &v, 1, 1, GDT_Float64, 0, 0) != CE_None)
        return make_error(ErrorCode::kIo, raster.string() + ": " + gdal_message());
      int has_nodata = 0;
      const double nodata = GDALGetRasterNoDataValue(band, &has_nodata);
      // Nodata as the band stores it (a Float32 band's nodata is a float: compare as one).
      const bool is_nodata = has_nodata && (GDALGetRasterDataType(band) == GDT_Float32 ? static_cast<float>(v) == static_cast<float>(nodata) : v == nodata);
      if (is_nodata || !std::isfinite(v)) break;
      values.push_back(v);
    }
    if (values.size() == static_cast<std::size_t>(bands)) out.emplace_back(std::move(values));
    else out.emplace_back();
  }
  return out;
}

}  // namespace furrow::pre

#include "gdal_support.h"

#include <functional>
#include <vector>

#include "furrow/terrain_db/database.h"

#include <algorithm>
#include <cmath>
#include <mutex>
#include <numbers>

namespace furrow::pre::gdal {

namespace fs = std::filesystem;

void DatasetCloser::operator()(void* ds) const noexcept {
  if (ds) GDALClose(static_cast<GDALDatasetH>(ds));
}
void SrsDeleter::operator()(void* s) const noexcept {
  if (s) OSRDestroySpatialReference(static_cast<OGRSpatialReferenceH>(s));
}
QuietGdal::QuietGdal() {
  CPLPushErrorHandler(CPLQuietErrorHandler);
  CPLErrorReset();
}
QuietGdal::~QuietGdal() { CPLPopErrorHandler(); }

std::string gdal_message() {
  std::string m = CPLGetLastErrorMsg();
  std::replace(m.begin(), m.end(), '\n', ' ');
  return m.empty() ? "unknown GDAL error" : m;
}

void register_gdal() {
  static std::once_flag once;
  std::call_once(once, [] { GDALAllRegister(); });
}

Result<Dataset> open_raster(const fs::path& path) {
  std::error_code ec;
  if (!fs::exists(path, ec)) return make_error(ErrorCode::kNotFound, path.string() + ": no such file");
  QuietGdal quiet;
  GDALDatasetH ds = GDALOpenEx(path.c_str(), GDAL_OF_RASTER | GDAL_OF_READONLY | GDAL_OF_VERBOSE_ERROR, nullptr, nullptr, nullptr);
  if (!ds) return make_error(ErrorCode::kInvalidArgument, path.string() + ": GDAL cannot read it as a raster (" + gdal_message() + ")");
  return Dataset(ds);
}

// Metres per degree of latitude and longitude at latitude phi on an ellipsoid.
std::pair<double, double> metres_per_degree(double phi_deg, double a, double inv_f) {
  const double f = inv_f > 0 ? 1.0 / inv_f : 0.0;
  const double e2 = f * (2 - f);
  const double phi = phi_deg * std::numbers::pi / 180.0;
  const double s = std::sin(phi);
  const double w = std::sqrt(1 - e2 * s * s);
  const double meridional = a * (1 - e2) / (w * w * w);  // M
  const double normal = a / w;                           // N
  return {meridional * std::numbers::pi / 180.0, normal * std::cos(phi) * std::numbers::pi / 180.0};
}


// Writes level `level` of `db` into band 1 of `ds` (which has the level's size), north row first.
Status write_level(tdb::TerrainDb& db, std::uint32_t level, GDALDatasetH ds,
                   const std::function<void(std::uint64_t, std::uint64_t)>& progress, const ExportOptions& options) {
  const tdb::LevelGrid g = db.grid(level);
  GDALRasterBandH band = GDALGetRasterBand(ds, 1);
  std::vector<float> buf;
  std::uint64_t done = 0;
  for (std::uint32_t y = 0; y < g.tiles_y; ++y) {
    for (std::uint32_t x = 0; x < g.tiles_x; ++x) {
      auto tile = db.read_height({level, x, y});
      if (!tile) return std::move(tile).error();
      const std::uint32_t w = tile->width, hh = tile->height;
      std::vector<float> south(std::size_t{w} * hh);
      for (std::uint32_t j = 0; j < hh; ++j)
        for (std::uint32_t i = 0; i < w; ++i) south[std::size_t{j} * w + i] = static_cast<float>(tile->height_m(i, j));
      if (options.adjust) options.adjust({level, x, y}, w, hh, south);
      buf.resize(std::size_t{w} * hh);
      for (std::uint32_t j = 0; j < hh; ++j)  // flip: raster rows run north to south
        for (std::uint32_t i = 0; i < w; ++i) buf[std::size_t{hh - 1 - j} * w + i] = south[std::size_t{j} * w + i];
      const int yoff = static_cast<int>(g.height - (g.tile_first(y) + hh));
      QuietGdal quiet;
      if (GDALRasterIO(band, GF_Write, static_cast<int>(g.tile_first(x)), yoff, static_cast<int>(w), static_cast<int>(hh),
                       buf.data(), static_cast<int>(w), static_cast<int>(hh), GDT_Float32, 0, 0) != CE_None)
        return make_error(ErrorCode::kIo, "writing raster: " + gdal_message());
      if (progress) progress(++done, g.tile_count());
    }
  }
  return Status::Ok();
}

void set_georeference(GDALDatasetH ds, const tdb::WorldMeta& m, std::uint32_t level, std::uint32_t height_samples) {
  const double f = std::ldexp(1.0, static_cast<int>(level));
  const double sx = m.crs_spacing_x * f, sy = m.crs_spacing_y * f;
  // Sample centres to pixel corners: sample (0, 0) is the centre of the south-west pixel.
  double gt[6] = {m.origin_x - 0.5 * sx, sx, 0.0, m.origin_y + (height_samples - 0.5) * sy, 0.0, -sy};
  GDALSetGeoTransform(ds, gt);
  if (!m.crs_wkt.empty()) GDALSetProjection(ds, m.crs_wkt.c_str());
}


}  // namespace furrow::pre::gdal

#include "gdal_support.h"

#include <functional>
#include <map>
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


// Writes level `level` of `db` into band 1 of `band`, in strips of `strip_rows` raster rows
// aligned from the raster's top (its blocks' rows), north first: each tile is read once, the
// samples a strip needs are copied into it (open strips: those a tile row's tile_size + 1 rows
// reach, strips_open()), and each strip is written whole, once, when its last row is in; after_strip
// then runs (the export flushes GDAL's cache there, so its memory stays bounded).
Status write_level(tdb::TerrainDb& db, std::uint32_t level, GDALRasterBandH band, std::uint32_t strip_rows,
                   const std::function<void(std::uint64_t, std::uint64_t)>& progress, const ExportOptions& options,
                   const std::function<Status()>& after_strip) {
  const tdb::LevelGrid g = db.grid(level);
  const std::uint32_t H = g.height, W = g.width;
  struct Strip {
    std::uint32_t first_row = 0, rows = 0;
    std::vector<float> samples;
  };
  std::map<std::uint32_t, Strip> open;  // by strip index
  std::uint64_t done = 0;
  std::vector<float> south;
  auto strip = [&](std::uint32_t b) -> Strip& {
    Strip& s = open[b];
    if (s.samples.empty()) {
      s.first_row = b * strip_rows;
      s.rows = std::min(strip_rows, H - s.first_row);
      s.samples.assign(std::size_t{W} * s.rows, 0.f);
    }
    return s;
  };
  for (std::uint32_t ty = g.tiles_y; ty-- > 0;) {  // north first
    std::uint32_t row_bottom = 0;  // the southmost raster row this tile row covers
    for (std::uint32_t tx = 0; tx < g.tiles_x; ++tx) {
      auto tile = db.read_height({level, tx, ty});
      if (!tile) return std::move(tile).error();
      const std::uint32_t w = tile->width, hh = tile->height, i0 = g.tile_first(tx);
      south.resize(std::size_t{w} * hh);
      for (std::uint32_t j = 0; j < hh; ++j)
        for (std::uint32_t i = 0; i < w; ++i) south[std::size_t{j} * w + i] = static_cast<float>(tile->height_m(i, j));
      if (options.adjust) options.adjust({level, tx, ty}, w, hh, south);
      row_bottom = H - 1 - g.tile_first(ty);
      for (std::uint32_t j = 0; j < hh; ++j) {  // raster rows run north to south
        const std::uint32_t r = H - 1 - (g.tile_first(ty) + j);
        Strip& s = strip(r / strip_rows);
        std::copy_n(south.data() + std::size_t{j} * w, w, s.samples.data() + std::size_t{r - s.first_row} * W + i0);
      }
      if (progress) progress(++done, g.tile_count());
    }
    // Strips whose last row is in are complete: every row above row_bottom is; row_bottom itself
    // is the next tile row's first (tiles share their edge rows), so a strip ending there waits
    // for it, unless this is the southmost tile row.
    while (!open.empty() && (open.begin()->second.first_row + open.begin()->second.rows - 1 < row_bottom || ty == 0)) {
      Strip& s = open.begin()->second;
      QuietGdal quiet;
      if (GDALRasterIO(band, GF_Write, 0, static_cast<int>(s.first_row), static_cast<int>(W), static_cast<int>(s.rows), s.samples.data(),
                       static_cast<int>(W), static_cast<int>(s.rows), GDT_Float32, 0, 0) != CE_None)
        return make_error(ErrorCode::kIo, "writing raster: " + gdal_message());
      open.erase(open.begin());
      if (after_strip) FURROW_TRY(after_strip());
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

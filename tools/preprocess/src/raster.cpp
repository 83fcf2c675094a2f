#include "furrow/preprocess/raster.h"

#include <cpl_conv.h>
#include <cpl_error.h>
#include <cpl_string.h>
#include <gdal.h>
#include <gdal_alg.h>
#include <gdal_utils.h>
#include <ogr_srs_api.h>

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
#include "staged_output.h"

namespace furrow::pre {
namespace {

namespace fs = std::filesystem;

struct DatasetCloser {
  void operator()(void* ds) const noexcept { if (ds) GDALClose(static_cast<GDALDatasetH>(ds)); }
};
using Dataset = std::unique_ptr<void, DatasetCloser>;
GDALDatasetH h(const Dataset& d) { return static_cast<GDALDatasetH>(d.get()); }

struct SrsDeleter {
  void operator()(void* s) const noexcept { if (s) OSRDestroySpatialReference(static_cast<OGRSpatialReferenceH>(s)); }
};

// GDAL reports through a global handler; keep it quiet and turn the last message into an Error.
struct QuietGdal {
  QuietGdal() { CPLPushErrorHandler(CPLQuietErrorHandler); CPLErrorReset(); }
  ~QuietGdal() { CPLPopErrorHandler(); }
  QuietGdal(const QuietGdal&) = delete;
  QuietGdal& operator=(const QuietGdal&) = delete;
};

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

}  // namespace

namespace {

// The import itself, from `raster` (the user's file, or the warped VRT over it), named `name` in
// messages and in the world's source.
Result<ImportReport> import_grid(const fs::path& raster, const std::string& name, const fs::path& out, const ImportOptions& options) {
  const auto t0 = std::chrono::steady_clock::now();
  register_gdal();
  GDALSetCacheMax64(static_cast<GIntBig>(options.gdal_cache_mb) * 1024 * 1024);
  ImportReport report;

  auto src = open_raster(raster);
  if (!src) return std::move(src).error();
  const int W = GDALGetRasterXSize(h(*src)), H = GDALGetRasterYSize(h(*src));
  if (options.band < 1 || options.band > GDALGetRasterCount(h(*src)))
    return make_error(ErrorCode::kInvalidArgument, name + " has no band " + std::to_string(options.band));
  if (W < static_cast<int>(tdb::kMinWorldSamples) || H < static_cast<int>(tdb::kMinWorldSamples) ||
      W > static_cast<int>(tdb::kMaxWorldSamples) || H > static_cast<int>(tdb::kMaxWorldSamples))
    return make_error(ErrorCode::kInvalidArgument, name + " is " + std::to_string(W) + "x" + std::to_string(H) +
                                                       " pixels; furrow takes 2.." + std::to_string(tdb::kMaxWorldSamples) +
                                                       " per side");
  GDALRasterBandH band = GDALGetRasterBand(h(*src), options.band);
  const GDALDataType type = GDALGetRasterDataType(band);
  report.data_type = GDALGetDataTypeName(type);
  if (GDALDataTypeIsComplex(type))
    return make_error(ErrorCode::kInvalidArgument, name + ": complex rasters are not heights");
  report.width = static_cast<std::uint32_t>(W);
  report.height = static_cast<std::uint32_t>(H);

  // Georeferencing.
  double gt[6] = {0, 1, 0, 0, 0, -1};
  const bool has_gt = GDALGetGeoTransform(h(*src), gt) == CE_None;
  if (gt[2] != 0.0 || gt[4] != 0.0)
    return make_error(ErrorCode::kInvalidArgument, name + " is rotated; warp it north-up first (gdalwarp)");
  if (!(std::isfinite(gt[1]) && std::isfinite(gt[5])) || gt[1] <= 0.0 || gt[5] == 0.0)
    return make_error(ErrorCode::kInvalidArgument, name + " has a degenerate geotransform");
  const bool north_up = gt[5] < 0;
  const std::string wkt = GDALGetProjectionRef(h(*src)) ? GDALGetProjectionRef(h(*src)) : "";
  double sx_m = gt[1], sy_m = std::fabs(gt[5]);
  if (!wkt.empty()) {
    std::unique_ptr<void, SrsDeleter> srs(OSRNewSpatialReference(wkt.c_str()));
    if (srs && OSRIsGeographic(static_cast<OGRSpatialReferenceH>(srs.get()))) {
      auto* s = static_cast<OGRSpatialReferenceH>(srs.get());
      OGRErr err = OGRERR_NONE;
      const double a = OSRGetSemiMajor(s, &err);
      const double inv_f = OSRGetInvFlattening(s, &err);
      const double lat_c = gt[3] + gt[5] * H / 2.0;
      const auto [m_lat, m_lon] = metres_per_degree(lat_c, a > 0 ? a : 6378137.0, inv_f);
      sx_m = gt[1] * m_lon;
      sy_m = std::fabs(gt[5]) * m_lat;
      report.geographic = true;
      report.centre_latitude_deg = lat_c;
      report.notes.push_back("geographic CRS: spacing " + std::to_string(gt[1]) + " x " + std::to_string(std::fabs(gt[5])) +
                             " deg converted to " + std::to_string(sx_m) + " x " + std::to_string(sy_m) +
                             " m at the raster's centre latitude " + std::to_string(lat_c));
    } else if (srs) {
      const double unit_m = OSRGetLinearUnits(static_cast<OGRSpatialReferenceH>(srs.get()), nullptr);
      if (unit_m > 0 && unit_m != 1.0) {
        sx_m *= unit_m;
        sy_m *= unit_m;
        report.notes.push_back("projected CRS in units of " + std::to_string(unit_m) + " m: spacing converted to metres");
      }
    }
  } else if (!has_gt && !options.spacing_m) {
    report.notes.push_back("no georeferencing: assuming 1 m spacing (use --spacing)");
  }
  if (options.spacing_m) {
    if (!(std::isfinite(*options.spacing_m) && *options.spacing_m > 0))
      return make_error(ErrorCode::kInvalidArgument, "--spacing must be positive, got " + std::to_string(*options.spacing_m));
    sx_m = sy_m = *options.spacing_m;
  }
  report.spacing_x_m = sx_m;
  report.spacing_y_m = sy_m;

  // Nodata: count it, refuse an empty raster, fill holes with GDAL's inverse-distance fill on a
  // temporary copy (the source is never modified).
  int has_nodata = 0;
  const double nodata = GDALGetRasterNoDataValue(band, &has_nodata);
  fs::path filled_path;
  Dataset filled;
  if (has_nodata) {
    std::vector<double> row(static_cast<std::size_t>(W) * 64);
    for (int r0 = 0; r0 < H; r0 += 64) {
      const int rows = std::min(64, H - r0);
      QuietGdal quiet;
      if (GDALRasterIO(band, GF_Read, 0, r0, W, rows, row.data(), W, rows, GDT_Float64, 0, 0) != CE_None)
        return make_error(ErrorCode::kIo, name + ": " + gdal_message());
      for (std::size_t k = 0; k < static_cast<std::size_t>(W) * static_cast<std::size_t>(rows); ++k)
        if (row[k] == nodata || (std::isnan(nodata) && std::isnan(row[k]))) ++report.nodata_filled;
    }
    if (report.nodata_filled == static_cast<std::uint64_t>(W) * static_cast<std::uint64_t>(H))
      return make_error(ErrorCode::kInvalidArgument, name + ": every pixel is nodata");
    if (report.nodata_filled > 0) {
      filled_path = out.string() + ".fill.tmp.tif";
      QuietGdal quiet;
      GDALDriverH gtiff = GDALGetDriverByName("GTiff");
      const char* copts[] = {"TILED=YES", "COMPRESS=ZSTD", "BIGTIFF=IF_SAFER", nullptr};
      GDALDatasetH copy = GDALCreateCopy(gtiff, filled_path.c_str(), h(*src), FALSE, const_cast<char**>(copts), nullptr, nullptr);
      if (!copy) return make_error(ErrorCode::kIo, "copying for the nodata fill: " + gdal_message());
      filled.reset(copy);
      const double max_dist = std::max(W, H);
      if (GDALFillNodata(GDALGetRasterBand(copy, options.band), nullptr, max_dist, 0, 0, nullptr, nullptr, nullptr) != CE_None)
        return make_error(ErrorCode::kIo, "filling nodata: " + gdal_message());
      GDALFlushCache(copy);
      report.notes.push_back(std::to_string(report.nodata_filled) + " nodata samples filled by inverse-distance interpolation");
    }
  }
  const fs::path read_path = filled ? filled_path : raster;
  filled.reset();
  struct TempRemover {
    fs::path p;
    ~TempRemover() { if (!p.empty()) { std::error_code e; fs::remove(p, e); } }
  } remove_temp{filled_path};

  tdb::WorldMeta meta;
  meta.width = report.width;
  meta.height = report.height;
  meta.spacing_x_m = sx_m;
  meta.spacing_y_m = sy_m;
  meta.crs_spacing_x = gt[1];
  meta.crs_spacing_y = std::fabs(gt[5]);
  meta.origin_x = gt[0] + 0.5 * gt[1];
  meta.origin_y = north_up ? gt[3] + (H - 0.5) * gt[5] : gt[3] + 0.5 * gt[5];
  meta.crs_wkt = wkt;
  meta.quantum_m = options.quantum_m;
  meta.sea_level_m = options.sea_level_m;
  meta.source = name;
  meta.levels = tdb::count_levels(meta.width, meta.height, meta.tile_size);
  FURROW_TRY(tdb::validate(meta));

  StagedOutput staged(out);
  FURROW_TRY(staged.prepare(options.overwrite));
  auto created = tdb::TerrainDb::create(staged.temp(), meta, tdb::CreateOptions{true, tdb::Durability::kNormal});
  if (!created) return std::move(created).error();
  tdb::TerrainDb& db = *created;
  const tdb::LevelGrid g0 = db.grid(0);
  const std::uint64_t total = tdb::total_tiles(meta);

  const unsigned threads = options.threads == 0 ? tdb::default_threads() : options.threads;
  std::vector<Dataset> handles(threads);  // GDAL datasets are used by one thread at a time
  tdb::PipelineOptions popts;
  popts.threads = threads;
  if (options.progress) popts.progress = [&](std::uint64_t done, std::uint64_t) { options.progress(done, total); };
  auto status = tdb::run_tile_pipeline(
      db, g0.tile_count(),
      [&](std::uint64_t item, unsigned worker) -> Result<std::vector<tdb::TileWrite>> {
        if (!handles[worker]) {
          auto d = open_raster(read_path);
          if (!d) return std::move(d).error();
          handles[worker] = std::move(*d);
        }
        const tdb::TileId id{0, static_cast<std::uint32_t>(item % g0.tiles_x), static_cast<std::uint32_t>(item / g0.tiles_x)};
        const std::uint32_t w = g0.tile_width(id.x), th = g0.tile_height(id.y);
        const std::uint32_t i0 = g0.tile_first(id.x), j0 = g0.tile_first(id.y);
        const int yoff = north_up ? static_cast<int>(report.height - (j0 + th)) : static_cast<int>(j0);
        std::vector<double> buf(std::size_t{w} * th);
        {
          QuietGdal quiet;
          if (GDALRasterIO(GDALGetRasterBand(h(handles[worker]), options.band), GF_Read, static_cast<int>(i0), yoff,
                           static_cast<int>(w), static_cast<int>(th), buf.data(), static_cast<int>(w), static_cast<int>(th),
                           GDT_Float64, 0, 0) != CE_None)
            return make_error(ErrorCode::kIo, name + ": " + gdal_message());
        }
        std::vector<std::int32_t> q(buf.size());
        const double inv = 1.0 / options.quantum_m;
        for (std::uint32_t j = 0; j < th; ++j) {
          const std::uint32_t r = north_up ? th - 1 - j : j;
          for (std::uint32_t i = 0; i < w; ++i) {
            const double v = buf[std::size_t{r} * w + i];
            const std::string where = "pixel (" + std::to_string(i0 + i) + ", " + std::to_string(yoff + static_cast<int>(r)) + ")";
            if (!std::isfinite(v))
              return make_error(ErrorCode::kInvalidArgument,
                                name + ": " + (std::isnan(v) ? "NaN" : "infinite") + " height at " + where +
                                    (std::isnan(v) ? " (declare NaN as nodata: gdal_edit.py -a_nodata nan)" : ""));
            const double qv = std::nearbyint(v * inv);
            if (std::fabs(qv) > 2.1e9)
              return make_error(ErrorCode::kInvalidArgument, name + ": height " + std::to_string(v) + " at " + where +
                                                                 " is out of range");
            q[std::size_t{j} * w + i] = static_cast<std::int32_t>(qv);
          }
        }
        auto tw = tdb::make_height_write(meta, id, q, w, th);
        if (!tw) return std::move(tw).error();
        std::vector<tdb::TileWrite> v;
        v.push_back(std::move(*tw));
        return v;
      },
      popts);
  handles.clear();
  if (status) {
    tdb::PipelineOptions pyr = popts;
    if (options.progress)
      pyr.progress = [&](std::uint64_t done, std::uint64_t) { options.progress(g0.tile_count() + done, total); };
    status = tdb::build_pyramid(db, pyr);
  }
  if (status) status = db.set_complete(true);
  if (status) status = staged.commit(std::move(db));
  if (!status) return std::move(status).error();  // the staged file is removed; OUT is untouched
  report.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return report;
}

// A geographic raster's UTM zone at its centre: (EPSG code, zone name).
std::pair<int, std::string> utm_zone(double lon_deg, double lat_deg) {
  const int zone = std::clamp(static_cast<int>(std::floor((lon_deg + 180.0) / 6.0)) + 1, 1, 60);
  const bool north = lat_deg >= 0;
  return {(north ? 32600 : 32700) + zone, "UTM zone " + std::to_string(zone) + (north ? "N" : "S")};
}

}  // namespace

Result<ImportReport> import_raster(const fs::path& raster, const fs::path& out, const ImportOptions& options) {
  register_gdal();
  if (options.keep_grid) return import_grid(raster, raster.string(), out, options);
  // A geographic raster (SRTM, Copernicus, 3DEP in degrees) has cells that are not square in
  // metres and a spacing that varies with latitude; tracks and the stitcher want a square metric
  // grid. Resample it through GDAL's warper into the UTM zone of its centre, at its finer
  // spacing in metres (or --spacing), bilinear; --keep-grid imports the source grid as it is.
  bool geographic = false;
  double lon_c = 0, lat_c = 0, fine_m = 0;
  int nodata_set = 0;
  double nodata = 0;
  {
    auto src = open_raster(raster);
    if (!src) return std::move(src).error();
    const char* wkt = GDALGetProjectionRef(h(*src));
    double gt[6];
    if (wkt && *wkt && GDALGetGeoTransform(h(*src), gt) == CE_None && gt[2] == 0 && gt[4] == 0) {
      std::unique_ptr<void, SrsDeleter> srs(OSRNewSpatialReference(wkt));
      if (srs && OSRIsGeographic(static_cast<OGRSpatialReferenceH>(srs.get()))) {
        geographic = true;
        const int W = GDALGetRasterXSize(h(*src)), H = GDALGetRasterYSize(h(*src));
        lon_c = gt[0] + gt[1] * W / 2.0;
        lat_c = gt[3] + gt[5] * H / 2.0;
        OGRErr err = OGRERR_NONE;
        const double a = OSRGetSemiMajor(static_cast<OGRSpatialReferenceH>(srs.get()), &err);
        const double inv_f = OSRGetInvFlattening(static_cast<OGRSpatialReferenceH>(srs.get()), &err);
        const auto [m_lat, m_lon] = metres_per_degree(lat_c, a > 0 ? a : 6378137.0, inv_f);
        fine_m = std::min(std::fabs(gt[1]) * m_lon, std::fabs(gt[5]) * m_lat);
        if (GDALGetRasterCount(h(*src)) >= options.band && options.band >= 1)
          nodata = GDALGetRasterNoDataValue(GDALGetRasterBand(h(*src), options.band), &nodata_set);
      }
    }
  }
  if (!geographic) return import_grid(raster, raster.string(), out, options);
  if (options.spacing_m && !(std::isfinite(*options.spacing_m) && *options.spacing_m > 0))
    return make_error(ErrorCode::kInvalidArgument, "--spacing must be positive, got " + std::to_string(*options.spacing_m));
  // Snapped to a dyadic step (1/16 m, or 1/1024 m below a metre): tracks tiles on dyadic grids
  // refine exactly when read, so their refined meshes need no second check before storing.
  const double step = fine_m >= 1 ? 1.0 / 16 : 1.0 / 1024;
  const double spacing = options.spacing_m.value_or(std::max(step, std::round(fine_m / step) * step));
  const auto [epsg, zone] = utm_zone(lon_c, lat_c);
  // The warp is a VRT beside the output (it reads the source on demand: memory stays bounded).
  const fs::path vrt = out.string() + ".warp.tmp.vrt";
  struct Remover {
    fs::path p;
    ~Remover() { std::error_code e; fs::remove(p, e); }
  } remove_vrt{vrt};
  {
    auto src = open_raster(raster);
    if (!src) return std::move(src).error();
    const std::string tr = std::to_string(spacing);
    // Float32 out, with a nodata value (the source's, else -99999 m: below any surface on Earth,
    // and exact in a float) that reads back exactly as the samples that hold it.
    char nd[64];
    std::snprintf(nd, sizeof nd, "%.17g", nodata_set ? nodata : -99999.0);
    const std::string t_srs = "EPSG:" + std::to_string(epsg);
    std::vector<std::string> args = {"-of", "VRT", "-ot", "Float32", "-t_srs", t_srs, "-tr", tr, tr, "-r", "bilinear", "-dstnodata", nd, "-overwrite"};
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    QuietGdal quiet;
    std::unique_ptr<GDALWarpAppOptions, decltype(&GDALWarpAppOptionsFree)> wo(GDALWarpAppOptionsNew(argv.data(), nullptr), &GDALWarpAppOptionsFree);
    if (!wo) return make_error(ErrorCode::kIo, "GDAL warp options: " + gdal_message());
    GDALDatasetH in = h(*src);
    int usage_error = 0;
    GDALDatasetH warped = GDALWarp(vrt.c_str(), nullptr, 1, &in, wo.get(), &usage_error);
    if (!warped) return make_error(ErrorCode::kIo, raster.string() + ": resampling to " + zone + " failed (" + gdal_message() + "); --keep-grid imports the source grid");
    GDALClose(warped);
  }
  ImportOptions o = options;
  o.spacing_m.reset();
  auto r = import_grid(vrt, raster.string(), out, o);
  if (!r) return r;
  r->geographic = true;
  r->centre_latitude_deg = lat_c;
  r->resampled_to = zone;
  r->notes.insert(r->notes.begin(), "geographic CRS: resampled to " + zone + " (EPSG:" + std::to_string(epsg) + ") at " + std::to_string(spacing) +
                                         " m square cells, bilinear (--keep-grid keeps the source grid in degrees)");
  return r;
}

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

Status write_relief_png(const fs::path& db_path, const fs::path& out_png, const ReliefOptions& options) {
  register_gdal();
  auto db = tdb::TerrainDb::open(db_path, tdb::OpenMode::kReadOnly);
  if (!db) return std::move(db).error();
  const tdb::WorldMeta& m = db->meta();
  std::uint32_t level = 0;
  while (level + 1 < m.levels) {
    const tdb::LevelGrid next = db->grid(level + 1);
    if (std::max(next.width, next.height) < options.max_pixels) break;
    ++level;
  }
  const tdb::LevelGrid g = db->grid(level);
  QuietGdal quiet;
  GDALDriverH mem = GDALGetDriverByName("MEM");
  Dataset dem(GDALCreate(mem, "", static_cast<int>(g.width), static_cast<int>(g.height), 1, GDT_Float32, nullptr));
  if (!dem) return make_error(ErrorCode::kIo, "relief: " + gdal_message());
  // A local metric frame so that hillshade slopes are true (even for geographic worlds).
  const double f = std::ldexp(1.0, static_cast<int>(level));
  double gt[6] = {0, m.spacing_x_m * f, 0, g.height * m.spacing_y_m * f, 0, -m.spacing_y_m * f};
  GDALSetGeoTransform(h(dem), gt);
  FURROW_TRY(write_level(*db, level, h(dem), nullptr, ExportOptions{}));

  auto top = db->tile_info(tdb::Layer::kHeight, {m.levels - 1, 0, 0});
  if (!top) return std::move(top).error();
  const double lo = top->min_m, hi = std::max(top->max_m, m.sea_level_m + 1.0), sea = m.sea_level_m;
  // Hypsometric tint: deep to shallow blue below sea level; sand, greens, browns, rock, snow above.
  const fs::path ramp = out_png.string() + ".ramp.tmp.txt";
  {
    std::ofstream r(ramp);
    auto land = [&](double t) { return sea + t * (hi - sea); };
    r << std::min(lo, sea - 1.0) << " 20 50 110\n" << sea - 0.01 << " 90 150 200\n" << sea << " 214 200 150\n" << sea + 2.0 << " 200 195 140\n"
      << sea + 6.0 << " 120 160 80\n" << land(0.25) << " 70 120 50\n" << land(0.5) << " 140 120 80\n"
      << land(0.75) << " 130 120 115\n" << land(0.92) << " 235 235 235\n" << hi << " 255 255 255\n";
  }
  struct Rm { fs::path p; ~Rm() { std::error_code e; fs::remove(p, e); } } rm_ramp{ramp};
  auto dem_op = [&](const char* op, const char* color, std::vector<const char*> args) -> Result<Dataset> {
    args.push_back(nullptr);
    GDALDEMProcessingOptions* o = GDALDEMProcessingOptionsNew(const_cast<char**>(args.data()), nullptr);
    GDALDatasetH out = GDALDEMProcessing("", h(dem), op, color, o, nullptr);
    GDALDEMProcessingOptionsFree(o);
    if (!out) return make_error(ErrorCode::kIo, std::string("relief ") + op + ": " + gdal_message());
    return Dataset(out);
  };
  auto shade = dem_op("hillshade", nullptr, {"-of", "MEM", "-z", "2", "-compute_edges", "-multidirectional"});
  if (!shade) return std::move(shade).error();
  auto colour = dem_op("color-relief", ramp.c_str(), {"-of", "MEM"});
  if (!colour) return std::move(colour).error();

  const std::size_t n = std::size_t{g.width} * g.height;
  std::vector<std::uint8_t> s(n), rgb(n);
  const int W = static_cast<int>(g.width), H = static_cast<int>(g.height);
  if (GDALRasterIO(GDALGetRasterBand(h(*shade), 1), GF_Read, 0, 0, W, H, s.data(), W, H, GDT_Byte, 0, 0) != CE_None)
    return make_error(ErrorCode::kIo, "relief: " + gdal_message());
  Dataset out_mem(GDALCreate(mem, "", W, H, 3, GDT_Byte, nullptr));
  for (int b = 1; b <= 3; ++b) {
    if (GDALRasterIO(GDALGetRasterBand(h(*colour), b), GF_Read, 0, 0, W, H, rgb.data(), W, H, GDT_Byte, 0, 0) != CE_None)
      return make_error(ErrorCode::kIo, "relief: " + gdal_message());
    for (std::size_t k = 0; k < n; ++k)
      rgb[k] = static_cast<std::uint8_t>(std::min(255.0, rgb[k] * (0.25 + 0.9 * s[k] / 255.0)));
    if (GDALRasterIO(GDALGetRasterBand(h(out_mem), b), GF_Write, 0, 0, W, H, rgb.data(), W, H, GDT_Byte, 0, 0) != CE_None)
      return make_error(ErrorCode::kIo, "relief: " + gdal_message());
  }
  Dataset png(GDALCreateCopy(GDALGetDriverByName("PNG"), out_png.c_str(), h(out_mem), FALSE, nullptr, nullptr, nullptr));
  if (!png) return make_error(ErrorCode::kIo, out_png.string() + ": " + gdal_message());
  png.reset();
  std::error_code ec;
  fs::remove(out_png.string() + ".aux.xml", ec);
  return Status::Ok();
}

}  // namespace furrow::pre

namespace furrow::pre {

Result<SoilRasterReport> write_soil_from_raster(const fs::path& db_path, const fs::path& raster, const SoilRasterOptions& o) {
  register_gdal();
  if (o.classes.empty()) return make_error(ErrorCode::kInvalidArgument, "a soil raster needs classes (code=soil)");
  auto src = open_raster(raster);
  if (!src) return std::move(src).error();
  auto db = tdb::TerrainDb::open(db_path, tdb::OpenMode::kReadWrite);
  if (!db) return std::move(db).error();
  const tdb::WorldMeta meta = db->meta();
  QuietGdal quiet;
  GDALRasterBandH band = GDALGetRasterBand(h(*src), 1);
  if (!band) return make_error(ErrorCode::kInvalidArgument, raster.string() + ": no band 1");
  const GDALDataType type = GDALGetRasterDataType(band);
  if (GDALDataTypeIsFloating(type) || GDALDataTypeIsComplex(type))
    return make_error(ErrorCode::kInvalidArgument, raster.string() + ": soil classes must be integer codes (it holds " +
                                                       GDALGetDataTypeName(type) + ")");
  double gt[6] = {0, 1, 0, 0, 0, -1};
  if (GDALGetGeoTransform(h(*src), gt) != CE_None)
    return make_error(ErrorCode::kInvalidArgument, raster.string() + " has no geotransform: it cannot be placed on the world");
  if (gt[2] != 0.0 || gt[4] != 0.0 || !(gt[1] != 0.0) || !(gt[5] != 0.0) || !std::isfinite(gt[1] + gt[5] + gt[0] + gt[3]))
    return make_error(ErrorCode::kInvalidArgument, raster.string() + " is rotated or degenerate; warp it north-up first (gdalwarp)");
  const char* wkt = GDALGetProjectionRef(h(*src));
  if (wkt && *wkt && !meta.crs_wkt.empty()) {
    std::unique_ptr<void, SrsDeleter> a(OSRNewSpatialReference(wkt)), b(OSRNewSpatialReference(meta.crs_wkt.c_str()));
    if (a && b && !OSRIsSame(static_cast<OGRSpatialReferenceH>(a.get()), static_cast<OGRSpatialReferenceH>(b.get())))
      return make_error(ErrorCode::kInvalidArgument, raster.string() + " is in another CRS than the world; warp it to the world's first (gdalwarp -t_srs)");
  }
  int has_nodata = 0;
  const double nodata = GDALGetRasterNoDataValue(band, &has_nodata);
  const int W = GDALGetRasterXSize(h(*src)), H = GDALGetRasterYSize(h(*src));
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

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
  // Removes the fill's copy however the import ends (declared before the dataset, so that the
  // dataset is closed first).
  struct TempRemover {
    fs::path p;
    ~TempRemover() { if (!p.empty()) { std::error_code e; fs::remove(p, e); } }
  } remove_temp;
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
      remove_temp.p = filled_path;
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

  FURROW_TRY(check_output(out, {raster}));
  StagedOutput staged(out);
  FURROW_TRY(staged.prepare(options.overwrite));
  auto created = tdb::TerrainDb::create(staged.temp(), meta, tdb::CreateOptions{true, tdb::Durability::kNormal});
  if (!created) return std::move(created).error();
  tdb::TerrainDb& db = *created;
  const tdb::LevelGrid g0 = db.grid(0);
  const std::uint64_t total = tdb::total_tiles(meta);

  const unsigned threads = tdb::resolve_threads(options.threads);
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
  if (status && options.before_commit) status = options.before_commit(staged.temp());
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
  FURROW_TRY(check_output(out, {raster}));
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
    char tr_text[32];
    std::snprintf(tr_text, sizeof tr_text, "%.17g", spacing);  // exact: a dyadic spacing stays dyadic
    const std::string tr = tr_text;
    // Float32 out, with a nodata value (the source's, else -99999 m: below any surface on Earth,
    // and exact in a float) that reads back exactly as the samples that hold it.
    char nd[64];
    // The source's nodata as a float (what the Float32 warp holds), unless a float cannot hold it.
    const double nd_value = nodata_set && std::isfinite(static_cast<float>(nodata)) ? static_cast<double>(static_cast<float>(nodata)) : -99999.0;
    std::snprintf(nd, sizeof nd, "%.17g", nd_value);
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

}  // namespace furrow::pre

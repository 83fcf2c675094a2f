#include "furrow/preprocess/raster.h"

#include <algorithm>
#include <chrono>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <memory>
#include <mutex>
#include <numbers>
#include <optional>
#include <string>
#include <thread>
#include <vector>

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

constexpr std::uint32_t kBlock = 256;

// GDAL's block cache bound for the export's lifetime (a process-wide setting), restored after.
class CacheBound {
 public:
  explicit CacheBound(std::int64_t bytes) : before_(GDALGetCacheMax64()) { GDALSetCacheMax64(bytes); }
  ~CacheBound() { GDALSetCacheMax64(before_); }
  CacheBound(const CacheBound&) = delete;
  CacheBound& operator=(const CacheBound&) = delete;

 private:
  std::int64_t before_;
};

struct Removed {
  fs::path path;
  ~Removed() {
    std::error_code ec;
    if (!path.empty()) fs::remove(path, ec);
  }
};

Status set_furrow_metadata(GDALDatasetH ds, const tdb::WorldMeta& m, std::uint32_t level) {
  GDALSetMetadataItem(ds, "FURROW_QUANTUM_M", std::to_string(m.quantum_m).c_str(), nullptr);
  GDALSetMetadataItem(ds, "FURROW_LEVEL", std::to_string(level).c_str(), nullptr);
  GDALSetMetadataItem(ds, "FURROW_SOURCE", m.source.c_str(), nullptr);
  return Status::Ok();
}

}  // namespace

Result<ExportReport> export_geotiff(const fs::path& db_path, const fs::path& out_tif, const ExportOptions& options) {
  const auto t0 = std::chrono::steady_clock::now();
  FURROW_TRY(check_output(out_tif, {db_path}));
  {
    // What is written is a GeoTIFF, whatever the name says: a name that promises another format
    // (x.xyz, x.png) would hold a TIFF that the next program misreads.
    std::string ext = out_tif.extension().string();
    for (char& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    if (ext != ".tif" && ext != ".tiff")
      return make_error(ErrorCode::kInvalidArgument, "the export writes a GeoTIFF: name " + out_tif.string() + " .tif or .tiff");
  }
  register_gdal();
  auto db = tdb::TerrainDb::open(db_path, tdb::OpenMode::kReadOnly);
  if (!db) return std::move(db).error();
  const tdb::WorldMeta& m = db->meta();
  if (options.level >= m.levels)
    return make_error(ErrorCode::kInvalidArgument, "--level " + std::to_string(options.level) + " does not exist (the world has " +
                                                       std::to_string(m.levels) + " levels, 0.." + std::to_string(m.levels - 1) + ")");
  const tdb::LevelGrid g = db->grid(options.level);
  ExportReport rep;
  rep.level = options.level;
  rep.width = g.width;
  rep.height = g.height;
  rep.threads = options.threads > 0 ? options.threads : std::max(1u, std::thread::hardware_concurrency());
  // Memory: the open strips of one block row each, and GDAL's cache for the blocks being compressed.
  constexpr std::uint64_t kMinGdalCache = 16u << 20;
  rep.strip_bytes = std::uint64_t{strips_open(m.tile_size, kBlock)} * g.width * kBlock * sizeof(float);
  const std::uint64_t budget = std::uint64_t{options.cache_mb} << 20;
  if (budget < rep.strip_bytes + kMinGdalCache)
    return make_error(ErrorCode::kInvalidArgument, "--cache-mb " + std::to_string(options.cache_mb) + " is too small for level " +
                                                       std::to_string(options.level) + " (" + std::to_string(g.width) +
                                                       " samples wide): it needs at least " +
                                                       std::to_string((rep.strip_bytes + kMinGdalCache + (1u << 20) - 1) >> 20));
  // GDAL's COG path (a first GeoTIFF with overview bands, then the COG driver over it) keeps about
  // 90 MB of its own beside the block cache (measured at 16385^2: 320 MB peak for a 223 MB cache,
  // 182 MB for 95 MB): the COG's cache gets what the budget leaves after that too.
  constexpr std::uint64_t kCogOverhead = 96u << 20;
  const std::uint64_t reserve = options.cog ? kCogOverhead : 0;
  rep.gdal_cache_bytes = std::max<std::uint64_t>(kMinGdalCache, budget - rep.strip_bytes > reserve ? budget - rep.strip_bytes - reserve : 0);
  CacheBound bound(static_cast<std::int64_t>(rep.gdal_cache_bytes));
  QuietGdal quiet;
  const std::string threads = "NUM_THREADS=" + std::to_string(rep.threads);
  const fs::path partial = out_tif.string() + ".partial";
  Removed cleanup{partial};
  GDALDriverH gtiff = GDALGetDriverByName("GTiff");
  // The COG is translated from a first GeoTIFF holding the level and the pyramid's levels above
  // it as overviews; it is compressed fast (ZSTD level 1) since it is read once.
  const fs::path first = options.cog ? fs::path(out_tif.string() + ".cog-source.partial") : partial;
  Removed cleanup_first{options.cog ? first : fs::path()};
  {
    std::vector<std::string> co = {"TILED=YES", "BLOCKXSIZE=256", "BLOCKYSIZE=256", "BIGTIFF=IF_SAFER", threads};
    if (options.cog) co.insert(co.end(), {"COMPRESS=ZSTD", "ZSTD_LEVEL=1", "PREDICTOR=3"});
    else co.insert(co.end(), {"COMPRESS=DEFLATE", "PREDICTOR=3"});
    std::vector<const char*> copts;
    for (const auto& c : co) copts.push_back(c.c_str());
    copts.push_back(nullptr);
    std::error_code ec;
    fs::remove(first, ec);
    Dataset ds(GDALCreate(gtiff, first.c_str(), static_cast<int>(g.width), static_cast<int>(g.height), 1, GDT_Float32,
                          const_cast<char**>(copts.data())));
    if (!ds) return make_error(ErrorCode::kIo, out_tif.string() + ": " + gdal_message());
    set_georeference(h(ds), m, options.level, g.height);
    FURROW_TRY(set_furrow_metadata(h(ds), m, options.level));
    auto flush = [&]() -> Status {
      GDALFlushCache(h(ds));
      if (CPLGetLastErrorType() >= CE_Failure) return make_error(ErrorCode::kIo, out_tif.string() + ": " + gdal_message());
      return Status::Ok();
    };
    // Progress over every level written (the COG's overviews are a third more samples at most).
    std::uint64_t total = g.tile_count(), base = 0;
    if (options.cog)
      for (std::uint32_t l = options.level + 1; l < m.levels; ++l) total += db->grid(l).tile_count();
    auto progress = [&](std::uint64_t d, std::uint64_t) {
      if (options.progress) options.progress(base + d, total);
    };
    GDALRasterBandH band = GDALGetRasterBand(h(ds), 1);
    FURROW_TRY(write_level(*db, options.level, band, kBlock, progress, options, flush));
    base += g.tile_count();
    if (options.cog && options.level + 1 < m.levels) {
      // Overview bands of the pyramid's sizes (GDAL's ceil(n / 2^k) is the pyramid's), left
      // uncomputed (resampling NONE), then filled with the pyramid's own levels.
      std::vector<int> factors;
      for (std::uint32_t l = options.level + 1; l < m.levels; ++l) factors.push_back(1 << (l - options.level));
      if (GDALBuildOverviews(h(ds), "NONE", static_cast<int>(factors.size()), factors.data(), 0, nullptr, nullptr, nullptr) != CE_None)
        return make_error(ErrorCode::kIo, out_tif.string() + ": overviews: " + gdal_message());
      for (std::size_t k = 0; k < factors.size(); ++k) {
        const std::uint32_t l = options.level + 1 + static_cast<std::uint32_t>(k);
        GDALRasterBandH ov = GDALGetOverview(band, static_cast<int>(k));
        const tdb::LevelGrid gl = db->grid(l);
        if (ov == nullptr || GDALGetRasterBandXSize(ov) != static_cast<int>(gl.width) || GDALGetRasterBandYSize(ov) != static_cast<int>(gl.height))
          return make_error(ErrorCode::kIo, out_tif.string() + ": GDAL's overview " + std::to_string(k + 1) + " is not level " + std::to_string(l) + "'s size");
        FURROW_TRY(write_level(*db, l, ov, kBlock, progress, options, flush));
        base += gl.tile_count();
      }
      rep.overviews = static_cast<std::uint32_t>(factors.size());
    }
    FURROW_TRY(flush());
  }
  if (options.cog) {
    // The translation holds no strips: the cache gets the budget less GDAL's own.
    GDALSetCacheMax64(static_cast<std::int64_t>(std::max<std::uint64_t>(kMinGdalCache, budget > kCogOverhead ? budget - kCogOverhead : 0)));
    std::vector<std::string> args = {"-of", "COG", "-co", "COMPRESS=DEFLATE", "-co", "PREDICTOR=YES", "-co", "BLOCKSIZE=256", "-co",
                                     "OVERVIEWS=FORCE_USE_EXISTING", "-co", "BIGTIFF=IF_SAFER", "-co", threads};
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    GDALTranslateOptions* topts = GDALTranslateOptionsNew(argv.data(), nullptr);
    if (!topts) return make_error(ErrorCode::kIo, "COG options: " + gdal_message());
    Dataset src(GDALOpen(first.c_str(), GA_ReadOnly));
    if (!src) {
      GDALTranslateOptionsFree(topts);
      return make_error(ErrorCode::kIo, first.string() + ": " + gdal_message());
    }
    int failed = 0;
    std::error_code ec;
    fs::remove(partial, ec);
    Dataset cog(GDALTranslate(partial.c_str(), h(src), topts, &failed));
    GDALTranslateOptionsFree(topts);
    if (!cog || failed) return make_error(ErrorCode::kIo, out_tif.string() + ": COG: " + gdal_message());
  }
  std::error_code ec;
  fs::rename(partial, out_tif, ec);
  if (ec) return make_error(ErrorCode::kIo, "renaming " + partial.string() + " to " + out_tif.string() + ": " + ec.message());
  cleanup.path.clear();
  rep.file_bytes = fs::file_size(out_tif, ec);
  rep.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return rep;
}

}  // namespace furrow::pre

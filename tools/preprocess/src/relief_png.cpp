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
  FURROW_TRY(write_level(*db, level, GDALGetRasterBand(h(dem), 1), 256, nullptr, ExportOptions{}));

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

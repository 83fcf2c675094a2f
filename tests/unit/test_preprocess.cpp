// preprocess: synthetic worlds (determinism, shared edges, odd sizes), GeoTIFF import/export
// round trips through GDAL (Int16, UInt16, Float32; projected and geographic CRS; north-up and
// south-up), nodata filling, refusal of bad rasters, level export and the shaded relief.

#include <cpl_conv.h>
#include <cpl_error.h>
#include <gdal.h>
#include <ogr_srs_api.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include "test_support.h"

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>
#include <mutex>
#include <numbers>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include "furrow/preprocess/raster.h"
#include "furrow/preprocess/synth.h"
#include "furrow/terrain_db/database.h"
#include "furrow/terrain_db/verify.h"

namespace {

namespace fs = std::filesystem;
using namespace furrow;

// ---- tolerances -------------------------------------------------------------------------------
constexpr double kQuantum = 0.01;                                    // the default height quantum [m]
constexpr double kFloatEps = std::numeric_limits<float>::epsilon();  // relative, per float rounding
constexpr double kGeoTransformRelTol = 1e-9;                         // geotransform numbers, relative
constexpr double kSpacingRelTol = 1e-3;                              // geographic spacing vs closed form (0.1%)

// |a - b| within a quantum/2 plus two float roundings (the source's and the export's) of |ref|.
double sample_tolerance(double ref) { return kQuantum / 2 + 2 * kFloatEps * std::max(1.0, std::fabs(ref)); }

bool rel_close(double a, double b, double rel) { return std::fabs(a - b) <= rel * std::max({1.0, std::fabs(a), std::fabs(b)}); }

// ---- temp directories -------------------------------------------------------------------------
using furrow::test::TempDir;

std::string file_bytes(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::string s(static_cast<std::size_t>(fs::file_size(p)), '\0');
  in.read(s.data(), static_cast<std::streamsize>(s.size()));
  return s;
}

bool world_files_absent(const fs::path& db) {
  for (const char* suffix : {"", "-wal", "-shm", "-journal", ".fill.tmp.tif"})
    if (fs::exists(db.string() + suffix)) return false;
  return true;
}

// ---- GDAL helpers -----------------------------------------------------------------------------
void register_gdal() {
  static std::once_flag once;
  std::call_once(once, [] { GDALAllRegister(); });
}

struct SrsHandle {
  OGRSpatialReferenceH h = nullptr;
  explicit SrsHandle(OGRSpatialReferenceH s) : h(s) {}
  ~SrsHandle() { if (h) OSRDestroySpatialReference(h); }
  SrsHandle(const SrsHandle&) = delete;
  SrsHandle& operator=(const SrsHandle&) = delete;
};

std::string epsg_wkt(int epsg) {
  SrsHandle srs(OSRNewSpatialReference(nullptr));
  EXPECT_EQ(OSRImportFromEPSG(srs.h, epsg), OGRERR_NONE) << "EPSG:" << epsg;
  char* wkt = nullptr;
  EXPECT_EQ(OSRExportToWkt(srs.h, &wkt), OGRERR_NONE);
  std::string s = wkt ? wkt : "";
  CPLFree(wkt);
  return s;
}

bool same_crs(const std::string& wkt_a, const std::string& wkt_b) {
  SrsHandle a(OSRNewSpatialReference(wkt_a.c_str())), b(OSRNewSpatialReference(wkt_b.c_str()));
  return a.h && b.h && OSRIsSame(a.h, b.h);
}

using GeoTransform = std::array<double, 6>;

struct RasterSpec {
  GDALDataType type = GDT_Float32;
  int width = 0, height = 0;
  GeoTransform gt{500000.0, 10.0, 0.0, 5000000.0, 0.0, -10.0};
  int epsg = 32633;  // 0: no CRS
  std::optional<double> nodata;
};

// Writes a one-band GeoTIFF; `values` are row-major in the raster's own row order (row 0 first).
void write_geotiff(const fs::path& path, const RasterSpec& spec, const std::vector<double>& values) {
  register_gdal();
  ASSERT_EQ(values.size(), static_cast<std::size_t>(spec.width) * static_cast<std::size_t>(spec.height));
  GDALDriverH drv = GDALGetDriverByName("GTiff");
  ASSERT_NE(drv, nullptr);
  GDALDatasetH ds = GDALCreate(drv, path.c_str(), spec.width, spec.height, 1, spec.type, nullptr);
  ASSERT_NE(ds, nullptr) << CPLGetLastErrorMsg();
  GeoTransform gt = spec.gt;
  EXPECT_EQ(GDALSetGeoTransform(ds, gt.data()), CE_None);
  if (spec.epsg != 0) {
    EXPECT_EQ(GDALSetProjection(ds, epsg_wkt(spec.epsg).c_str()), CE_None);
  }
  GDALRasterBandH band = GDALGetRasterBand(ds, 1);
  if (spec.nodata) {
    EXPECT_EQ(GDALSetRasterNoDataValue(band, *spec.nodata), CE_None);
  }
  std::vector<double> buf = values;
  EXPECT_EQ(GDALRasterIO(band, GF_Write, 0, 0, spec.width, spec.height, buf.data(), spec.width, spec.height, GDT_Float64, 0, 0),
            CE_None);
  GDALClose(ds);
}

struct RasterRead {
  int width = 0, height = 0, bands = 0;
  GDALDataType type = GDT_Unknown;
  std::string driver;
  GeoTransform gt{};
  bool has_gt = false;
  std::string wkt;
  std::vector<double> values;  // band 1, row-major, raster row order
};

RasterRead read_raster(const fs::path& path) {
  register_gdal();
  RasterRead r;
  GDALDatasetH ds = GDALOpenEx(path.c_str(), GDAL_OF_RASTER | GDAL_OF_READONLY, nullptr, nullptr, nullptr);
  EXPECT_NE(ds, nullptr) << path << ": " << CPLGetLastErrorMsg();
  if (!ds) return r;
  r.width = GDALGetRasterXSize(ds);
  r.height = GDALGetRasterYSize(ds);
  r.bands = GDALGetRasterCount(ds);
  r.driver = GDALGetDriverShortName(GDALGetDatasetDriver(ds));
  r.has_gt = GDALGetGeoTransform(ds, r.gt.data()) == CE_None;
  const char* wkt = GDALGetProjectionRef(ds);
  r.wkt = wkt ? wkt : "";
  if (r.bands > 0) {
    GDALRasterBandH band = GDALGetRasterBand(ds, 1);
    r.type = GDALGetRasterDataType(band);
    r.values.resize(static_cast<std::size_t>(r.width) * static_cast<std::size_t>(r.height));
    EXPECT_EQ(GDALRasterIO(band, GF_Read, 0, 0, r.width, r.height, r.values.data(), r.width, r.height, GDT_Float64, 0, 0),
              CE_None);
  }
  GDALClose(ds);
  return r;
}

// A smooth test surface [m] at raster pixel (c, r), shaped to the data type's range.
double test_height(GDALDataType type, int c, int r) {
  const double s = std::sin(c * 0.047) * std::cos(r * 0.031) + 0.3 * std::sin((c + 2 * r) * 0.011);
  switch (type) {
    case GDT_Int16: return std::round(-150.0 + 900.0 * s);   // integers, sea and land
    case GDT_UInt16: return std::round(1200.0 + 800.0 * s);  // integers, all positive
    default: return -40.0 + 650.0 * s + 0.0137 * c - 0.0071 * r;  // fractional metres
  }
}

std::vector<double> test_surface(GDALDataType type, int w, int h) {
  std::vector<double> v(static_cast<std::size_t>(w) * static_cast<std::size_t>(h));
  for (int r = 0; r < h; ++r)
    for (int c = 0; c < w; ++c) v[static_cast<std::size_t>(r) * static_cast<std::size_t>(w) + static_cast<std::size_t>(c)] = test_height(type, c, r);
  return v;
}

// ---- world helpers ----------------------------------------------------------------------------
// One level of a world as a grid with row 0 southmost: sample (i, j) at [j * width + i] [m].
struct Level {
  std::uint32_t width = 0, height = 0;
  std::vector<double> h;
  double at(std::uint32_t i, std::uint32_t j) const { return h[std::size_t{j} * width + i]; }
};

Level read_level(tdb::TerrainDb& db, std::uint32_t level) {
  const tdb::LevelGrid g = db.grid(level);
  Level out;
  out.width = g.width;
  out.height = g.height;
  out.h.assign(std::size_t{g.width} * g.height, std::numeric_limits<double>::quiet_NaN());
  for (std::uint32_t y = 0; y < g.tiles_y; ++y)
    for (std::uint32_t x = 0; x < g.tiles_x; ++x) {
      auto t = db.read_height({level, x, y});
      EXPECT_TRUE(t) << (t ? "" : t.error().message);
      if (!t) continue;
      for (std::uint32_t j = 0; j < t->height; ++j)
        for (std::uint32_t i = 0; i < t->width; ++i)
          out.h[std::size_t{g.tile_first(y) + j} * g.width + g.tile_first(x) + i] = t->height_m(i, j);
    }
  return out;
}

tdb::TerrainDb open_db(const fs::path& p) {
  auto db = tdb::TerrainDb::open(p);
  EXPECT_TRUE(db) << (db ? "" : db.error().message);
  return std::move(db).value();
}

::testing::AssertionResult verifies(const fs::path& p) {
  auto r = tdb::verify_world(p);
  if (!r) return ::testing::AssertionFailure() << p << ": " << r.error().message;
  if (!r->ok || !r->complete) {
    auto f = ::testing::AssertionFailure() << p << " does not verify (complete=" << r->complete << ")";
    for (const auto& e : r->errors) f << "\n  " << e;
    return f;
  }
  return ::testing::AssertionSuccess();
}

void synth_or_fail(const fs::path& out, std::uint32_t size, std::uint64_t seed, unsigned threads = 2) {
  pre::SynthParams p;
  p.size = size;
  p.seed = seed;
  pre::SynthOptions o;
  o.threads = threads;
  auto r = pre::synth_world(out, p, o);
  ASSERT_TRUE(r) << r.error().message;
}

std::uint64_t expected_tile_total(std::uint32_t w, std::uint32_t h, std::uint32_t tile) {
  std::uint64_t total = 0;
  for (;;) {
    total += std::uint64_t{(w - 2) / tile + 1} * ((h - 2) / tile + 1);
    if (w <= tile + 1 && h <= tile + 1) return total;
    w = (w - 1) / 2 + 1;
    h = (h - 1) / 2 + 1;
  }
}

// =============================================================================================
// synth
// =============================================================================================

// Every blob of every layer-0 height tile of `db`, by tile id.
std::vector<std::pair<tdb::TileId, std::vector<std::uint8_t>>> all_blobs(const fs::path& p) {
  auto db = open_db(p);
  std::vector<std::pair<tdb::TileId, std::vector<std::uint8_t>>> out;
  for (std::uint32_t l = 0; l < db.meta().levels; ++l) {
    const auto g = db.grid(l);
    for (std::uint32_t y = 0; y < g.tiles_y; ++y)
      for (std::uint32_t x = 0; x < g.tiles_x; ++x) {
        auto b = db.read_blob(tdb::Layer::kHeight, {l, x, y});
        EXPECT_TRUE(b) << (b ? "" : b.error().message);
        out.emplace_back(tdb::TileId{l, x, y}, b ? *b : std::vector<std::uint8_t>{});
      }
  }
  return out;
}

TEST(Synth, SameSeedGivesIdenticalBlobsWhateverTheThreadCount) {
  TempDir dir;
  synth_or_fail(dir / "a.furrow", 513, 7, 1);
  synth_or_fail(dir / "b.furrow", 513, 7, 2);
  const auto a = all_blobs(dir / "a.furrow"), b = all_blobs(dir / "b.furrow");
  ASSERT_EQ(a.size(), b.size());
  ASSERT_EQ(a.size(), expected_tile_total(513, 513, 256));
  for (std::size_t k = 0; k < a.size(); ++k) {
    EXPECT_EQ(a[k].first, b[k].first);
    EXPECT_TRUE(a[k].second == b[k].second) << "tile " << a[k].first.to_string() << " differs between two runs of seed 7";
  }
}

TEST(Synth, DifferentSeedsGiveDifferentTiles) {
  TempDir dir;
  synth_or_fail(dir / "a.furrow", 513, 7);
  synth_or_fail(dir / "c.furrow", 513, 8);
  const auto a = all_blobs(dir / "a.furrow"), c = all_blobs(dir / "c.furrow");
  ASSERT_EQ(a.size(), c.size());
  std::size_t differing = 0;
  for (std::size_t k = 0; k < a.size(); ++k) differing += a[k].second != c[k].second;
  EXPECT_EQ(differing, a.size()) << "seeds 7 and 8 share " << a.size() - differing << " identical tiles";
}

TEST(Synth, SharedTileEdgesAgreeAndSamplesArePureFunctionsOfPosition) {
  TempDir dir;
  const fs::path p = dir / "w.furrow";
  pre::SynthParams params;
  params.size = 700;
  params.seed = 11;
  pre::SynthOptions o;
  o.threads = 2;
  ASSERT_TRUE(pre::synth_world(p, params, o));
  auto db = open_db(p);
  for (std::uint32_t l = 0; l < db.meta().levels; ++l) {
    const auto g = db.grid(l);
    for (std::uint32_t y = 0; y < g.tiles_y; ++y)
      for (std::uint32_t x = 0; x < g.tiles_x; ++x) {
        auto t = db.read_height({l, x, y});
        ASSERT_TRUE(t) << t.error().message;
        if (x + 1 < g.tiles_x) {
          auto e = db.read_height({l, x + 1, y});
          ASSERT_TRUE(e);
          ASSERT_EQ(t->height, e->height);
          for (std::uint32_t j = 0; j < t->height; ++j)
            ASSERT_EQ(t->q[std::size_t{j} * t->width + t->width - 1], e->q[std::size_t{j} * e->width])
                << "east edge of " << l << "/" << x << "/" << y << " row " << j;
        }
        if (y + 1 < g.tiles_y) {
          auto n = db.read_height({l, x, y + 1});
          ASSERT_TRUE(n);
          ASSERT_EQ(t->width, n->width);
          for (std::uint32_t i = 0; i < t->width; ++i)
            ASSERT_EQ(t->q[std::size_t{t->height - 1} * t->width + i], n->q[i])
                << "north edge of " << l << "/" << x << "/" << y << " column " << i;
        }
      }
  }
  // Level 0 samples are the field's heights, quantised, wherever they are computed.
  const pre::SynthField field(params);
  const Level l0 = read_level(db, 0);
  for (std::uint32_t j = 0; j < l0.height; j += 37)
    for (std::uint32_t i = 0; i < l0.width; i += 41)
      EXPECT_NEAR(l0.at(i, j), field.sample_m(i, j), kQuantum / 2 + 1e-9)
          << "sample (" << i << ", " << j << ")";
}

TEST(Synth, OddSizeBuildsVerifiesAndHasTheExpectedLevelGrid) {
  TempDir dir;
  const fs::path p = dir / "odd.furrow";
  constexpr std::uint32_t kSize = 700;  // not 2^k * 256 + 1
  synth_or_fail(p, kSize, 3);
  EXPECT_TRUE(verifies(p));
  auto db = open_db(p);
  const auto& m = db.meta();
  EXPECT_EQ(m.width, kSize);
  EXPECT_EQ(m.height, kSize);
  EXPECT_TRUE(m.complete);
  ASSERT_EQ(m.levels, 3u);  // 700 -> 350 -> 175 samples; 175 fits one tile of 257
  struct Expect { std::uint32_t samples, tiles, last_tile_samples; };
  const std::array<Expect, 3> table{{{700, 3, 700 - 512}, {350, 2, 350 - 256}, {175, 1, 175}}};
  std::uint64_t total = 0;
  for (std::uint32_t l = 0; l < m.levels; ++l) {
    const auto g = db.grid(l);
    const Expect& e = table[l];
    EXPECT_EQ(g.width, e.samples) << "level " << l;
    EXPECT_EQ(g.height, e.samples) << "level " << l;
    EXPECT_EQ(g.tiles_x, e.tiles) << "level " << l;
    EXPECT_EQ(g.tiles_y, e.tiles) << "level " << l;
    auto counts = db.count_tiles(tdb::Layer::kHeight, l);
    ASSERT_TRUE(counts);
    EXPECT_EQ(counts->total(), g.tile_count()) << "level " << l;
    total += counts->total();
    auto last = db.read_height({l, e.tiles - 1, e.tiles - 1});
    ASSERT_TRUE(last) << last.error().message;
    EXPECT_EQ(last->width, e.last_tile_samples) << "level " << l;
    EXPECT_EQ(last->height, e.last_tile_samples) << "level " << l;
    if (e.tiles > 1) {
      auto first = db.read_height({l, 0, 0});
      ASSERT_TRUE(first);
      EXPECT_EQ(first->width, m.tile_size + 1);
    }
  }
  EXPECT_EQ(total, expected_tile_total(kSize, kSize, m.tile_size));
}

struct BadSynthCase {
  const char* name;
  std::uint32_t size;
  double spacing_m;
};
void PrintTo(const BadSynthCase& c, std::ostream* os) { *os << c.name; }

class SynthRejects : public ::testing::TestWithParam<BadSynthCase> {};

TEST_P(SynthRejects, BadParametersWithoutLeavingAFile) {
  TempDir dir;
  const fs::path p = dir / "bad.furrow";
  pre::SynthParams params;
  params.size = GetParam().size;
  params.spacing_m = GetParam().spacing_m;
  auto r = pre::synth_world(p, params);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, ErrorCode::kInvalidArgument) << r.error().message;
  EXPECT_EQ(r.error().message.find('\n'), std::string::npos);
  EXPECT_TRUE(world_files_absent(p));
}

INSTANTIATE_TEST_SUITE_P(Table, SynthRejects,
                         ::testing::Values(BadSynthCase{"size_zero", 0, 2.0}, BadSynthCase{"size_one", 1, 2.0},
                                           BadSynthCase{"size_million", 1000000, 2.0},
                                           BadSynthCase{"spacing_negative", 65, -1.0},
                                           BadSynthCase{"spacing_zero", 65, 0.0},
                                           BadSynthCase{"spacing_nan", 65, std::numeric_limits<double>::quiet_NaN()},
                                           BadSynthCase{"spacing_inf", 65, std::numeric_limits<double>::infinity()}),
                         [](const auto& p) { return std::string(p.param.name); });

// =============================================================================================
// GeoTIFF round trip
// =============================================================================================

struct RoundTripCase {
  const char* name;
  GDALDataType type;
  bool south_up;
};
void PrintTo(const RoundTripCase& c, std::ostream* os) { *os << c.name; }

class GeoTiffRoundTrip : public ::testing::TestWithParam<RoundTripCase> {};

TEST_P(GeoTiffRoundTrip, EverySampleGeotransformAndCrsSurvive) {
  const RoundTripCase& c = GetParam();
  TempDir dir;
  constexpr int kW = 300, kH = 280;  // two tiles each way, partial east and north tiles
  RasterSpec spec;
  spec.type = c.type;
  spec.width = kW;
  spec.height = kH;
  if (c.south_up) spec.gt = {500000.0, 10.0, 0.0, 5000000.0 - kH * 10.0, 0.0, 10.0};
  const std::vector<double> src = test_surface(c.type, kW, kH);
  const fs::path tif = dir / "in.tif", db = dir / "w.furrow", out = dir / "out.tif";
  write_geotiff(tif, spec, src);
  {
    const RasterRead check = read_raster(tif);  // the fixture itself is what we meant
    ASSERT_TRUE(check.has_gt);
    for (int k = 0; k < 6; ++k) ASSERT_DOUBLE_EQ(check.gt[static_cast<std::size_t>(k)], spec.gt[static_cast<std::size_t>(k)]);
  }

  pre::ImportOptions o;
  o.threads = 2;
  auto rep = pre::import_raster(tif, db, o);
  ASSERT_TRUE(rep) << rep.error().message;
  EXPECT_EQ(rep->width, static_cast<std::uint32_t>(kW));
  EXPECT_EQ(rep->height, static_cast<std::uint32_t>(kH));
  EXPECT_EQ(rep->data_type, GDALGetDataTypeName(c.type));
  EXPECT_FALSE(rep->geographic);
  EXPECT_EQ(rep->nodata_filled, 0u);
  EXPECT_DOUBLE_EQ(rep->spacing_x_m, 10.0);
  EXPECT_DOUBLE_EQ(rep->spacing_y_m, 10.0);
  EXPECT_TRUE(verifies(db));

  ASSERT_TRUE(pre::export_geotiff(db, out));
  const RasterRead back = read_raster(out);
  ASSERT_EQ(back.width, kW);
  ASSERT_EQ(back.height, kH);
  EXPECT_EQ(back.type, GDT_Float32);
  ASSERT_TRUE(back.has_gt);
  // Export is always north-up: the same pixel grid, rows in north-to-south order.
  const GeoTransform expect_gt = c.south_up ? GeoTransform{spec.gt[0], spec.gt[1], 0.0, spec.gt[3] + kH * spec.gt[5], 0.0, -spec.gt[5]}
                                            : spec.gt;
  for (std::size_t k = 0; k < 6; ++k)
    EXPECT_TRUE(rel_close(back.gt[k], expect_gt[k], kGeoTransformRelTol)) << "gt[" << k << "] " << back.gt[k] << " vs " << expect_gt[k];
  EXPECT_TRUE(same_crs(back.wkt, epsg_wkt(spec.epsg))) << back.wkt;

  std::size_t bad = 0;
  double worst = 0;
  for (int r = 0; r < kH; ++r)
    for (int col = 0; col < kW; ++col) {
      const int src_row = c.south_up ? kH - 1 - r : r;
      const double want = src[static_cast<std::size_t>(src_row) * kW + static_cast<std::size_t>(col)];
      const double got = back.values[static_cast<std::size_t>(r) * kW + static_cast<std::size_t>(col)];
      const double err = std::fabs(got - want);
      worst = std::max(worst, err);
      if (err > sample_tolerance(want) && bad++ < 5)
        ADD_FAILURE() << "pixel (" << col << ", " << r << "): exported " << got << ", source " << want;
    }
  EXPECT_EQ(bad, 0u) << "worst error " << worst << " m";
}

INSTANTIATE_TEST_SUITE_P(Table, GeoTiffRoundTrip,
                         ::testing::Values(RoundTripCase{"Int16", GDT_Int16, false}, RoundTripCase{"UInt16", GDT_UInt16, false},
                                           RoundTripCase{"Float32", GDT_Float32, false},
                                           RoundTripCase{"Float32_south_up", GDT_Float32, true},
                                           RoundTripCase{"Int16_south_up", GDT_Int16, true}),
                         [](const auto& p) { return std::string(p.param.name); });

TEST(GeoTiffImport, GeographicCrsSpacingIsConvertedAtTheCentreLatitudeOnTheKeptGrid) {
  TempDir dir;
  constexpr int kW = 120, kH = 100;
  constexpr double kArcSecond = 1.0 / 3600.0;
  constexpr double kCentreLat = 45.0;
  RasterSpec spec;
  spec.width = kW;
  spec.height = kH;
  spec.epsg = 4326;
  spec.gt = {10.0, kArcSecond, 0.0, kCentreLat + kH / 2.0 * kArcSecond, 0.0, -kArcSecond};
  write_geotiff(dir / "geo.tif", spec, test_surface(GDT_Float32, kW, kH));
  pre::ImportOptions o;
  o.threads = 2;
  o.keep_grid = true;
  auto rep = pre::import_raster(dir / "geo.tif", dir / "geo.furrow", o);
  ASSERT_TRUE(rep) << rep.error().message;
  EXPECT_TRUE(rep->geographic);
  EXPECT_NEAR(rep->centre_latitude_deg, kCentreLat, 1e-9);

  // Closed form on WGS84: meridional radius M and prime-vertical radius N at latitude phi.
  constexpr double a = 6378137.0, f = 1.0 / 298.257223563, e2 = f * (2 - f);
  const double phi = kCentreLat * std::numbers::pi / 180.0;
  const double w = std::sqrt(1 - e2 * std::sin(phi) * std::sin(phi));
  const double M = a * (1 - e2) / (w * w * w), N = a / w;
  const double expect_y = M * kArcSecond * std::numbers::pi / 180.0;
  const double expect_x = N * std::cos(phi) * kArcSecond * std::numbers::pi / 180.0;
  EXPECT_TRUE(rel_close(rep->spacing_x_m, expect_x, kSpacingRelTol)) << rep->spacing_x_m << " vs " << expect_x;
  EXPECT_TRUE(rel_close(rep->spacing_y_m, expect_y, kSpacingRelTol)) << rep->spacing_y_m << " vs " << expect_y;
  EXPECT_NEAR(rep->spacing_x_m, 21.9, 0.05);
  EXPECT_NEAR(rep->spacing_y_m, 30.9, 0.05);

  bool noted = false;
  for (const auto& n : rep->notes) noted |= n.find("geographic") != std::string::npos && n.find("convert") != std::string::npos;
  EXPECT_TRUE(noted) << "no note says the degrees were converted to metres";

  auto db = open_db(dir / "geo.furrow");
  EXPECT_DOUBLE_EQ(db.meta().spacing_x_m, rep->spacing_x_m);
  EXPECT_DOUBLE_EQ(db.meta().spacing_y_m, rep->spacing_y_m);
  EXPECT_DOUBLE_EQ(db.meta().crs_spacing_x, kArcSecond);
  EXPECT_TRUE(same_crs(db.meta().crs_wkt, epsg_wkt(4326)));

  // The export keeps the geographic georeferencing.
  ASSERT_TRUE(pre::export_geotiff(dir / "geo.furrow", dir / "geo_out.tif"));
  const RasterRead back = read_raster(dir / "geo_out.tif");
  for (std::size_t k = 0; k < 6; ++k)
    EXPECT_TRUE(rel_close(back.gt[k], spec.gt[k], kGeoTransformRelTol)) << "gt[" << k << "] " << back.gt[k] << " vs " << spec.gt[k];
  EXPECT_TRUE(same_crs(back.wkt, epsg_wkt(4326)));
}

// By default a geographic raster is resampled into the UTM zone of its centre on square cells
// at its finer spacing in metres: a 3-arc-second DEM at 36.6 deg N (the USGS DEM of the
// Jacksboro fault: 74.6 x 92.5 m cells) becomes 74.6 m squares in UTM zone 16N, the heights
// interpolated from the source.
TEST(GeoTiffImport, GeographicRasterIsResampledToSquareUtmCells) {
  TempDir dir;
  constexpr int kW = 160, kH = 120;
  constexpr double kArc3 = 3.0 / 3600.0;
  constexpr double kLon0 = -84.3, kLatTop = 36.6 + kH / 2.0 * kArc3;
  RasterSpec spec;
  spec.width = kW;
  spec.height = kH;
  spec.epsg = 4326;
  spec.gt = {kLon0, kArc3, 0.0, kLatTop, 0.0, -kArc3};
  // A plane in degrees: height = 300 + 2000 * (lon - lon0) + 1000 * (lat - lat_top) [m].
  std::vector<double> v(static_cast<std::size_t>(kW) * kH);
  for (int r = 0; r < kH; ++r)
    for (int c = 0; c < kW; ++c)
      v[static_cast<std::size_t>(r) * kW + static_cast<std::size_t>(c)] = 300 + 2000 * (c + 0.5) * kArc3 - 1000 * (r + 0.5) * kArc3;
  write_geotiff(dir / "jacksboro.tif", spec, v);
  pre::ImportOptions o;
  o.threads = 2;
  auto rep = pre::import_raster(dir / "jacksboro.tif", dir / "j.furrow", o);
  ASSERT_TRUE(rep) << rep.error().message;
  EXPECT_TRUE(rep->geographic);
  EXPECT_EQ(rep->resampled_to, "UTM zone 16N");
  EXPECT_NEAR(rep->spacing_x_m, 74.6, 0.2);
  EXPECT_DOUBLE_EQ(rep->spacing_x_m, rep->spacing_y_m);
  auto db = open_db(dir / "j.furrow");
  EXPECT_DOUBLE_EQ(db.meta().spacing_x_m, db.meta().spacing_y_m);
  EXPECT_TRUE(same_crs(db.meta().crs_wkt, epsg_wkt(32616)));
  EXPECT_EQ(db.meta().source, (dir / "jacksboro.tif").string());
  // Inside the source footprint the heights are the plane's at each sample's lon/lat (bilinear
  // on a plane is exact; the tolerance covers the 1 cm quantum and the projection's curvature
  // over one cell).
  std::unique_ptr<void, void (*)(void*)> utm(OSRNewSpatialReference(epsg_wkt(32616).c_str()), [](void* p) { OSRDestroySpatialReference(static_cast<OGRSpatialReferenceH>(p)); });
  std::unique_ptr<void, void (*)(void*)> geo(OSRNewSpatialReference(epsg_wkt(4326).c_str()), [](void* p) { OSRDestroySpatialReference(static_cast<OGRSpatialReferenceH>(p)); });
  OSRSetAxisMappingStrategy(static_cast<OGRSpatialReferenceH>(geo.get()), OAMS_TRADITIONAL_GIS_ORDER);
  OSRSetAxisMappingStrategy(static_cast<OGRSpatialReferenceH>(utm.get()), OAMS_TRADITIONAL_GIS_ORDER);
  std::unique_ptr<void, void (*)(void*)> ct(OCTNewCoordinateTransformation(static_cast<OGRSpatialReferenceH>(utm.get()), static_cast<OGRSpatialReferenceH>(geo.get())),
                                           [](void* p) { OCTDestroyCoordinateTransformation(static_cast<OGRCoordinateTransformationH>(p)); });
  ASSERT_TRUE(ct);
  const auto& m = db.meta();
  int checked = 0;
  double worst = 0;
  for (std::uint32_t j = 10; j + 10 < m.height; j += 13)
    for (std::uint32_t i = 10; i + 10 < m.width; i += 17) {
      double x = m.origin_x + i * m.crs_spacing_x, y = m.origin_y + j * m.crs_spacing_y;
      ASSERT_TRUE(OCTTransform(static_cast<OGRCoordinateTransformationH>(ct.get()), 1, &x, &y, nullptr));
      const double c = (x - kLon0) / kArc3, r = (kLatTop - y) / kArc3;
      if (c < 2 || r < 2 || c > kW - 2 || r > kH - 2) continue;  // the warp's edge: filled, not interpolated
      auto hgt = db.height_at(i * m.spacing_x_m, j * m.spacing_y_m);
      ASSERT_TRUE(hgt);
      worst = std::max(worst, std::abs(*hgt - (300 + 2000 * (x - kLon0) - 1000 * (kLatTop - y))));
      ++checked;
    }
  EXPECT_GT(checked, 20);
  EXPECT_LT(worst, 0.05) << "resampled heights differ from the source plane by " << worst << " m";
}

// =============================================================================================
// nodata
// =============================================================================================

struct HoleCase {
  const char* name;
  GDALDataType type;
  double nodata;
};
void PrintTo(const HoleCase& c, std::ostream* os) { *os << c.name; }

class NodataHole : public ::testing::TestWithParam<HoleCase> {};

TEST_P(NodataHole, IsFilledWithinTheRangeOfItsSurroundingsAndReported) {
  const HoleCase& c = GetParam();
  TempDir dir;
  constexpr int kW = 300, kH = 300;
  // The hole straddles the tile boundary at column 256.
  constexpr int kC0 = 250, kC1 = 262, kR0 = 140, kR1 = 150;  // [c0, c1) x [r0, r1)
  constexpr std::uint64_t kHoleSize = (kC1 - kC0) * (kR1 - kR0);
  RasterSpec spec;
  spec.type = c.type;
  spec.width = kW;
  spec.height = kH;
  spec.nodata = c.nodata;
  std::vector<double> v = test_surface(c.type, kW, kH);
  auto in_hole = [&](int col, int r) { return col >= kC0 && col < kC1 && r >= kR0 && r < kR1; };
  double ring_lo = std::numeric_limits<double>::infinity(), ring_hi = -ring_lo;
  for (int r = kR0 - 1; r <= kR1; ++r)
    for (int col = kC0 - 1; col <= kC1; ++col) {
      const std::size_t k = static_cast<std::size_t>(r) * kW + static_cast<std::size_t>(col);
      if (in_hole(col, r)) {
        v[k] = c.nodata;
      } else {
        ring_lo = std::min(ring_lo, v[k]);
        ring_hi = std::max(ring_hi, v[k]);
      }
    }
  const std::vector<double> truth = test_surface(c.type, kW, kH);
  write_geotiff(dir / "hole.tif", spec, v);
  const fs::path db_path = dir / "hole.furrow";
  pre::ImportOptions o;
  o.threads = 2;
  auto rep = pre::import_raster(dir / "hole.tif", db_path, o);
  ASSERT_TRUE(rep) << rep.error().message;
  EXPECT_EQ(rep->nodata_filled, kHoleSize);
  bool noted = false;
  for (const auto& n : rep->notes) noted |= n.find("nodata") != std::string::npos;
  EXPECT_TRUE(noted);
  EXPECT_FALSE(fs::exists(db_path.string() + ".fill.tmp.tif")) << "the fill's temporary copy was left behind";
  EXPECT_TRUE(verifies(db_path));

  auto db = open_db(db_path);
  const Level l0 = read_level(db, 0);
  for (int r = 0; r < kH; ++r)
    for (int col = 0; col < kW; ++col) {
      const double got = l0.at(static_cast<std::uint32_t>(col), static_cast<std::uint32_t>(kH - 1 - r));
      if (in_hole(col, r)) {
        EXPECT_GE(got, ring_lo - kQuantum / 2) << "filled pixel (" << col << ", " << r << ")";
        EXPECT_LE(got, ring_hi + kQuantum / 2) << "filled pixel (" << col << ", " << r << ")";
      } else {
        const double want = truth[static_cast<std::size_t>(r) * kW + static_cast<std::size_t>(col)];
        ASSERT_NEAR(got, want, sample_tolerance(want)) << "valid pixel (" << col << ", " << r << ") changed";
      }
    }
}

INSTANTIATE_TEST_SUITE_P(Table, NodataHole,
                         ::testing::Values(HoleCase{"Int16", GDT_Int16, -32768.0}, HoleCase{"UInt16", GDT_UInt16, 0.0},
                                           HoleCase{"Float32", GDT_Float32, -9999.0},
                                           HoleCase{"Float32_nan_nodata", GDT_Float32, std::numeric_limits<double>::quiet_NaN()}),
                         [](const auto& p) { return std::string(p.param.name); });

// =============================================================================================
// bad input to import
// =============================================================================================

struct BadImportCase {
  const char* name;
  // Writes the bad input into `dir` and returns its path; may set options.
  std::function<fs::path(const fs::path& dir, pre::ImportOptions& options)> make;
  ErrorCode code;
  const char* message_has;
};
void PrintTo(const BadImportCase& c, std::ostream* os) { *os << c.name; }

fs::path plain_raster(const fs::path& dir, const char* name, GDALDataType type, std::optional<double> nodata,
                      const std::function<void(std::vector<double>&)>& edit = {}) {
  RasterSpec spec;
  spec.type = type;
  spec.width = 64;
  spec.height = 48;
  spec.nodata = nodata;
  std::vector<double> v = test_surface(type, spec.width, spec.height);
  if (edit) edit(v);
  const fs::path p = dir / name;
  write_geotiff(p, spec, v);
  return p;
}

const BadImportCase kBadImports[] = {
    {"missing_file", [](const fs::path& d, pre::ImportOptions&) { return d / "no_such.tif"; }, ErrorCode::kNotFound, "no such file"},
    {"text_file",
     [](const fs::path& d, pre::ImportOptions&) {
       std::ofstream(d / "notes.tif") << "this is not a raster\njust some text\n";
       return d / "notes.tif";
     },
     ErrorCode::kInvalidArgument, "supported file format"},  // GDAL's own reason, not "unknown GDAL error"
    {"rotated_geotransform",
     [](const fs::path& d, pre::ImportOptions&) {
       RasterSpec spec;
       spec.width = 64;
       spec.height = 48;
       spec.gt = {500000.0, 10.0, 0.5, 5000000.0, 0.5, -10.0};
       write_geotiff(d / "rotated.tif", spec, test_surface(GDT_Float32, 64, 48));
       return d / "rotated.tif";
     },
     ErrorCode::kInvalidArgument, "rotated"},
    {"negative_spacing",
     [](const fs::path& d, pre::ImportOptions& o) {
       o.spacing_m = -5.0;
       return plain_raster(d, "ok.tif", GDT_Float32, std::nullopt);
     },
     ErrorCode::kInvalidArgument, "--spacing"},
    {"nan_spacing",
     [](const fs::path& d, pre::ImportOptions& o) {
       o.spacing_m = std::numeric_limits<double>::quiet_NaN();
       return plain_raster(d, "ok.tif", GDT_Float32, std::nullopt);
     },
     ErrorCode::kInvalidArgument, "--spacing"},
    {"missing_band",
     [](const fs::path& d, pre::ImportOptions& o) {
       o.band = 2;
       return plain_raster(d, "ok.tif", GDT_Float32, std::nullopt);
     },
     ErrorCode::kInvalidArgument, "band"},
    {"one_pixel",
     [](const fs::path& d, pre::ImportOptions&) {
       RasterSpec spec;
       spec.width = 1;
       spec.height = 1;
       write_geotiff(d / "dot.tif", spec, {5.0});
       return d / "dot.tif";
     },
     ErrorCode::kInvalidArgument, "pixels"},
    {"all_nodata",
     [](const fs::path& d, pre::ImportOptions&) {
       return plain_raster(d, "empty.tif", GDT_Int16, -32768.0, [](std::vector<double>& v) { std::fill(v.begin(), v.end(), -32768.0); });
     },
     ErrorCode::kInvalidArgument, "nodata"},
    {"nan_without_nodata",
     [](const fs::path& d, pre::ImportOptions&) {
       return plain_raster(d, "nan.tif", GDT_Float32, std::nullopt,
                           [](std::vector<double>& v) { v[v.size() / 2 + 7] = std::numeric_limits<double>::quiet_NaN(); });
     },
     ErrorCode::kInvalidArgument, "NaN"},
    {"positive_infinity",
     [](const fs::path& d, pre::ImportOptions&) {
       return plain_raster(d, "inf.tif", GDT_Float32, std::nullopt,
                           [](std::vector<double>& v) { v[100] = std::numeric_limits<double>::infinity(); });
     },
     ErrorCode::kInvalidArgument, "infinite"},
    {"negative_infinity_with_nodata",
     [](const fs::path& d, pre::ImportOptions&) {
       return plain_raster(d, "ninf.tif", GDT_Float32, -9999.0, [](std::vector<double>& v) {
         v[5] = -9999.0;
         v[v.size() - 3] = -std::numeric_limits<double>::infinity();
       });
     },
     ErrorCode::kInvalidArgument, "infinite"},
};

class ImportRejects : public ::testing::TestWithParam<BadImportCase> {};

TEST_P(ImportRejects, WithOneLineAndNoOutputAndLeavesAGoodWorldAlone) {
  const BadImportCase& c = GetParam();
  TempDir dir;
  pre::ImportOptions o;
  o.threads = 2;
  const fs::path input = c.make(dir.path(), o);

  // A fresh output: refused, and nothing is left behind.
  const fs::path out = dir / "out.furrow";
  auto r = pre::import_raster(input, out, o);
  ASSERT_FALSE(r) << c.name << " was accepted";
  EXPECT_EQ(r.error().code, c.code) << r.error().message;
  EXPECT_NE(r.error().message.find(c.message_has), std::string::npos) << r.error().message;
  EXPECT_EQ(r.error().message.find('\n'), std::string::npos) << r.error().message;
  EXPECT_TRUE(world_files_absent(out)) << "a failed import left files for " << out;

  // An existing good world at the output, overwrite off: refused, untouched, still good.
  const fs::path good = dir / "good.furrow";
  synth_or_fail(good, 65, 5);
  const std::string before = file_bytes(good);
  auto again = pre::import_raster(input, good, o);
  EXPECT_FALSE(again);
  EXPECT_TRUE(file_bytes(good) == before) << "a failed import changed an existing world";
  EXPECT_TRUE(verifies(good));
}

INSTANTIATE_TEST_SUITE_P(Table, ImportRejects, ::testing::ValuesIn(kBadImports),
                         [](const auto& p) { return std::string(p.param.name); });

TEST(GeoTiffImport, NanDeclaredAsNodataIsFilled) {
  TempDir dir;
  constexpr int kNans = 3;
  const fs::path tif = plain_raster(dir.path(), "nan_nodata.tif", GDT_Float32, std::numeric_limits<double>::quiet_NaN(),
                                    [](std::vector<double>& v) {
                                      for (int k = 0; k < kNans; ++k) v[v.size() / 2 + static_cast<std::size_t>(k) * 9] = std::nan("");
                                    });
  auto rep = pre::import_raster(tif, dir / "w.furrow");
  ASSERT_TRUE(rep) << rep.error().message;
  EXPECT_EQ(rep->nodata_filled, static_cast<std::uint64_t>(kNans));
  EXPECT_TRUE(verifies(dir / "w.furrow"));
}

TEST(GeoTiffImport, ExistingOutputIsReplacedOnlyWithOverwrite) {
  TempDir dir;
  const fs::path tif = plain_raster(dir.path(), "ok.tif", GDT_Float32, std::nullopt);
  const fs::path good = dir / "good.furrow";
  synth_or_fail(good, 65, 5);
  const std::string before = file_bytes(good);
  auto refused = pre::import_raster(tif, good);
  ASSERT_FALSE(refused);
  EXPECT_NE(refused.error().message.find("already exists"), std::string::npos) << refused.error().message;
  EXPECT_TRUE(file_bytes(good) == before);
  pre::ImportOptions o;
  o.overwrite = true;
  auto replaced = pre::import_raster(tif, good, o);
  ASSERT_TRUE(replaced) << replaced.error().message;
  EXPECT_EQ(open_db(good).meta().width, 64u);
  EXPECT_TRUE(verifies(good));
}

// =============================================================================================
// export
// =============================================================================================

TEST(GeoTiffExport, LevelBeyondThePyramidFailsClearly) {
  TempDir dir;
  const fs::path db = dir / "w.furrow";
  synth_or_fail(db, 513, 2);  // levels 0 and 1
  for (std::uint32_t level : {2u, 3u, 1000u}) {
    const fs::path out = dir / ("level" + std::to_string(level) + ".tif");
    pre::ExportOptions o;
    o.level = level;
    auto s = pre::export_geotiff(db, out, o);
    ASSERT_FALSE(s) << "level " << level;
    EXPECT_EQ(s.error().code, ErrorCode::kInvalidArgument);
    EXPECT_NE(s.error().message.find("--level " + std::to_string(level)), std::string::npos) << s.error().message;
    EXPECT_NE(s.error().message.find("2 levels"), std::string::npos) << s.error().message;
    EXPECT_FALSE(fs::exists(out));
  }
}

// Band `band`'s overview `ov` (-1: the band itself) of a raster, row-major, raster rows.
std::vector<float> read_band(GDALDatasetH ds, int ov, int& w, int& h) {
  GDALRasterBandH b = GDALGetRasterBand(ds, 1);
  if (ov >= 0) b = GDALGetOverview(b, ov);
  w = GDALGetRasterBandXSize(b);
  h = GDALGetRasterBandYSize(b);
  std::vector<float> v(static_cast<std::size_t>(w) * static_cast<std::size_t>(h));
  EXPECT_EQ(GDALRasterIO(b, GF_Read, 0, 0, w, h, v.data(), w, h, GDT_Float32, 0, 0), CE_None);
  return v;
}

// Every sample of a level, exactly as the database decodes it (as a float), north row first.
::testing::AssertionResult same_as_level(tdb::TerrainDb& db, std::uint32_t level, const std::vector<float>& got, int w, int h) {
  const Level l = read_level(db, level);
  if (static_cast<std::uint32_t>(w) != l.width || static_cast<std::uint32_t>(h) != l.height)
    return ::testing::AssertionFailure() << "level " << level << " is " << l.width << " x " << l.height << ", the raster " << w << " x " << h;
  for (std::uint32_t j = 0; j < l.height; ++j)
    for (std::uint32_t i = 0; i < l.width; ++i) {
      const float want = static_cast<float>(l.at(i, j));
      const float v = got[std::size_t{l.height - 1 - j} * l.width + i];
      if (!(v == want)) return ::testing::AssertionFailure() << "level " << level << " sample (" << i << ", " << j << "): " << v << " vs " << want;
    }
  return ::testing::AssertionSuccess();
}

// Export writes whole block rows (strips of 256 raster rows from the top) from tiles whose rows
// run from the south, each tile read once: on worlds whose size is and is not 256 k + 1 (strips
// that straddle two tile rows, a strip ending on the row two tile rows share, partial last strips
// and columns), the GeoTIFF and the COG hold
// every sample of the level exactly, tiled 256 x 256 with DEFLATE, and the COG's overviews are the
// pyramid's own levels; within a small --cache-mb.
TEST(GeoTiffExport, BlockRowsHoldEverySampleAndTheCogTheWholePyramid) {
  TempDir dir;
  const fs::path square = dir / "sq.furrow", odd = dir / "odd.furrow", even = dir / "even.furrow";
  synth_or_fail(square, 600, 5);
  synth_or_fail(even, 512, 6);  // 512 rows: a strip ends on the row two tile rows share
  RasterSpec spec;
  spec.width = 300;
  spec.height = 280;
  write_geotiff(dir / "in.tif", spec, test_surface(GDT_Float32, 300, 280));
  ASSERT_TRUE(pre::import_raster(dir / "in.tif", odd));
  for (const fs::path& world : {square, odd, even})
    for (bool cog : {false, true})
      for (std::uint32_t level : {0u, 1u}) {
        const fs::path out = dir / (world.stem().string() + (cog ? "_cog" : "") + std::to_string(level) + ".tif");
        pre::ExportOptions o;
        o.level = level;
        o.cog = cog;
        o.cache_mb = 20;
        o.threads = 2;
        auto rep = pre::export_geotiff(world, out, o);
        ASSERT_TRUE(rep) << rep.error().message;
        EXPECT_FALSE(fs::exists(out.string() + ".partial"));
        EXPECT_FALSE(fs::exists(out.string() + ".cog-source.partial"));
        EXPECT_EQ(rep->file_bytes, fs::file_size(out));
        auto db = open_db(world);
        register_gdal();
        GDALDatasetH ds = GDALOpen(out.c_str(), GA_ReadOnly);
        ASSERT_NE(ds, nullptr);
        int bx = 0, by = 0;
        GDALGetBlockSize(GDALGetRasterBand(ds, 1), &bx, &by);
        EXPECT_EQ(bx, 256);
        EXPECT_EQ(by, 256);
        const char* comp = GDALGetMetadataItem(ds, "COMPRESSION", "IMAGE_STRUCTURE");
        EXPECT_STREQ(comp ? comp : "", "DEFLATE");
        int w = 0, h = 0;
        const std::vector<float> band = read_band(ds, -1, w, h);
        EXPECT_TRUE(same_as_level(db, level, band, w, h)) << out;
        if (cog) {
          const char* layout = GDALGetMetadataItem(ds, "LAYOUT", "IMAGE_STRUCTURE");
          EXPECT_STREQ(layout ? layout : "", "COG");
          const int n = GDALGetOverviewCount(GDALGetRasterBand(ds, 1));
          EXPECT_EQ(static_cast<std::uint32_t>(n), db.meta().levels - 1 - level);
          EXPECT_EQ(rep->overviews, static_cast<std::uint32_t>(n));
          for (int k = 0; k < n; ++k) {
            const std::vector<float> ov = read_band(ds, k, w, h);
            EXPECT_TRUE(same_as_level(db, level + 1 + static_cast<std::uint32_t>(k), ov, w, h)) << out;
          }
        } else {
          EXPECT_EQ(GDALGetOverviewCount(GDALGetRasterBand(ds, 1)), 0);
        }
        GDALClose(ds);
      }
}

// A --cache-mb below one block row's strips is refused before anything is written, and a failed
// export leaves the file already at OUT as it was.
TEST(GeoTiffExport, TooLittleCacheIsRefusedAndTheOldFileStays) {
  TempDir dir;
  const fs::path db = dir / "w.furrow", out = dir / "out.tif";
  synth_or_fail(db, 513, 2);
  { std::ofstream(out) << "an older file"; }
  pre::ExportOptions o;
  o.cache_mb = 1;
  auto rep = pre::export_geotiff(db, out, o);
  ASSERT_FALSE(rep);
  EXPECT_EQ(rep.error().code, ErrorCode::kInvalidArgument);
  EXPECT_NE(rep.error().message.find("--cache-mb 1"), std::string::npos) << rep.error().message;
  std::ifstream in(out);
  std::string line;
  std::getline(in, line);
  EXPECT_EQ(line, "an older file");
  EXPECT_FALSE(fs::exists(out.string() + ".partial"));
}

TEST(GeoTiffExport, MissingDatabaseFails) {
  TempDir dir;
  auto s = pre::export_geotiff(dir / "none.furrow", dir / "out.tif");
  ASSERT_FALSE(s);
  EXPECT_EQ(s.error().code, ErrorCode::kNotFound);
  EXPECT_FALSE(fs::exists(dir / "out.tif"));
}

TEST(GeoTiffExport, LevelOneHasHalfTheResolutionAndTheLevelOneSamples) {
  TempDir dir;
  constexpr int kW = 300, kH = 280;
  RasterSpec spec;
  spec.width = kW;
  spec.height = kH;
  const std::vector<double> src = test_surface(GDT_Float32, kW, kH);
  write_geotiff(dir / "in.tif", spec, src);
  const fs::path db_path = dir / "w.furrow";
  ASSERT_TRUE(pre::import_raster(dir / "in.tif", db_path));
  pre::ExportOptions o;
  o.level = 1;
  ASSERT_TRUE(pre::export_geotiff(db_path, dir / "l1.tif", o));
  const RasterRead back = read_raster(dir / "l1.tif");
  constexpr int kW1 = (kW - 1) / 2 + 1, kH1 = (kH - 1) / 2 + 1;  // 150 x 140
  ASSERT_EQ(back.width, kW1);
  ASSERT_EQ(back.height, kH1);
  // Level-1 sample (i, j) is level-0 sample (2i, 2j), j counted from the south: the top level-1
  // row is source row kH - 1 - 2 (kH1 - 1), and pixels are twice as large.
  const int top_src_row = kH - 1 - 2 * (kH1 - 1);
  const GeoTransform expect_gt{spec.gt[0] + 0.5 * spec.gt[1] - spec.gt[1], 2 * spec.gt[1], 0.0,
                               spec.gt[3] + (top_src_row + 0.5) * spec.gt[5] - spec.gt[5], 0.0, 2 * spec.gt[5]};
  for (std::size_t k = 0; k < 6; ++k)
    EXPECT_TRUE(rel_close(back.gt[k], expect_gt[k], kGeoTransformRelTol)) << "gt[" << k << "] " << back.gt[k] << " vs " << expect_gt[k];
  EXPECT_TRUE(same_crs(back.wkt, epsg_wkt(spec.epsg)));

  auto db = open_db(db_path);
  const Level l1 = read_level(db, 1);
  ASSERT_EQ(l1.width, static_cast<std::uint32_t>(kW1));
  ASSERT_EQ(l1.height, static_cast<std::uint32_t>(kH1));
  for (int r = 0; r < kH1; ++r)
    for (int c = 0; c < kW1; ++c) {
      const double got = back.values[static_cast<std::size_t>(r) * kW1 + static_cast<std::size_t>(c)];
      const double level1 = l1.at(static_cast<std::uint32_t>(c), static_cast<std::uint32_t>(kH1 - 1 - r));
      ASSERT_NEAR(got, level1, 2 * kFloatEps * std::max(1.0, std::fabs(level1))) << "pixel (" << c << ", " << r << ")";
      const double source = src[static_cast<std::size_t>(top_src_row + 2 * r) * kW + static_cast<std::size_t>(2 * c)];
      ASSERT_NEAR(got, source, sample_tolerance(source)) << "pixel (" << c << ", " << r << ") vs source";
    }
}

// =============================================================================================
// relief
// =============================================================================================

TEST(Relief, PngIsAThreeBandImageOfTheRightLevel) {
  TempDir dir;
  const fs::path db = dir / "w.furrow";
  synth_or_fail(db, 513, 9);
  struct Case { std::uint32_t max_pixels; int expect_side; };
  for (const Case c : {Case{1024, 513}, Case{200, 257}}) {
    const fs::path png = dir / ("relief" + std::to_string(c.max_pixels) + ".png");
    pre::ReliefOptions o;
    o.max_pixels = c.max_pixels;
    auto s = pre::write_relief_png(db, png, o);
    ASSERT_TRUE(s) << s.error().message;
    ASSERT_TRUE(fs::exists(png));
    const RasterRead img = read_raster(png);
    EXPECT_EQ(img.driver, "PNG");
    EXPECT_EQ(img.bands, 3);
    EXPECT_EQ(img.type, GDT_Byte);
    EXPECT_EQ(img.width, c.expect_side) << "max_pixels " << c.max_pixels;
    EXPECT_EQ(img.height, c.expect_side) << "max_pixels " << c.max_pixels;
    const std::set<double> shades(img.values.begin(), img.values.end());
    EXPECT_GT(shades.size(), 20u) << "the relief is nearly blank";
  }
  // No temporary files are left next to the pictures.
  for (const auto& e : fs::directory_iterator(dir.path())) {
    const std::string name = e.path().filename().string();
    EXPECT_TRUE(name == "w.furrow" || name.ends_with(".png") || name.starts_with("w.furrow-")) << "left behind: " << name;
  }
}

}  // namespace

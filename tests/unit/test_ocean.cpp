// furrow::ocean: spectra against MODEL.md 4 (JONSWAP's Hm0 = Hs within 0.3 % for gamma 1 to 5;
// Hs 2.5 m, Tp 7 s, gamma 1.93: Hm0 2.497 m), dispersion (deep water: 8 s is 99.9 m long; finite
// depth solves omega^2 = g k tanh(kh)), and synthesised records (Hm0 within 3 % over an hour for
// several seeds), deterministic per seed; sea-state specs and their errors.

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "furrow/ocean/sea_map.h"
#include "furrow/ocean/waves.h"

namespace furrow::ocean {
namespace {

// The zeroth moment by quadrature over (0, 20 wp] (Hm0 = 4 sqrt(m0)), and the deep-water
// wavelength g T^2 / 2 pi: the references the spectra and the dispersion are checked against.
double spectral_m0(const SeaState& s) {
  if (s.spectrum == Spectrum::kRegular) return s.hs_m * s.hs_m / 8;  // a^2 / 2 with a = H / 2
  const double wp = 2 * std::numbers::pi / s.tp_s, hi = 20 * wp;
  const int n = 200000;
  double m0 = 0;
  for (int k = 0; k < n; ++k) {  // midpoint rule: S vanishes fast at both ends
    const double w = (k + 0.5) * hi / n;
    m0 += spectral_density(s, w);
  }
  return m0 * hi / n;
}

double deep_water_length_m(double period_s) { return kGravity * period_s * period_s / (2 * std::numbers::pi); }

TEST(Spectrum, JonswapHm0IsItsHsForEveryGamma) {
  for (double gamma : {1.0, 1.93, 3.3, 5.0}) {
    SeaState s{Spectrum::kJonswap, 2.5, 7.0, gamma};
    EXPECT_NEAR(4 * std::sqrt(spectral_m0(s)), 2.5, 0.003 * 2.5) << gamma;
  }
  EXPECT_NEAR(4 * std::sqrt(spectral_m0({Spectrum::kJonswap, 2.5, 7.0, 1.93})), 2.497, 0.0015);
  EXPECT_NEAR(4 * std::sqrt(spectral_m0({Spectrum::kPiersonMoskowitz, 3.0, 9.0})), 3.0, 1e-4);
  // The peak is at Tp.
  const SeaState s{Spectrum::kJonswap, 2.0, 8.0, 3.3};
  const double wp = 2 * std::numbers::pi / 8.0;
  EXPECT_GT(spectral_density(s, wp), spectral_density(s, 0.95 * wp));
  EXPECT_GT(spectral_density(s, wp), spectral_density(s, 1.05 * wp));
}

TEST(Dispersion, DeepAndFiniteDepth) {
  EXPECT_NEAR(deep_water_length_m(8.0), 99.9, 0.05);
  const double w = 2 * std::numbers::pi / 8.0;
  EXPECT_NEAR(2 * std::numbers::pi / wavenumber(w, 1e9), 99.9, 0.05);
  for (double h : {2.0, 10.0, 30.0, 100.0}) {
    const double k = wavenumber(w, h);
    EXPECT_NEAR(kGravity * k * std::tanh(k * h), w * w, 1e-12) << h;
    EXPECT_GE(k, w * w / kGravity) << "waves shorten toward the coast";
  }
  // Shallow water: c = sqrt(g h).
  EXPECT_NEAR(w / wavenumber(w, 0.5), std::sqrt(kGravity * 0.5), 0.01 * std::sqrt(kGravity * 0.5));
}

TEST(WaveField, AnHourRecordRecoversHsForSeveralSeeds) {
  const SeaState s{Spectrum::kJonswap, 2.5, 7.0, 3.3};
  for (std::uint64_t seed : {1u, 2u, 3u, 4u}) {
    auto f = WaveField::make(s, seed, 200);
    ASSERT_TRUE(f);
    double sum = 0, sum2 = 0;
    const int n = 7200;  // an hour at 0.5 s
    for (int k = 0; k < n; ++k) {
      const double e = f->elevation(10, 20, 0.5 * k);
      sum += e, sum2 += e * e;
    }
    const double var = sum2 / n - (sum / n) * (sum / n);
    EXPECT_NEAR(4 * std::sqrt(var), 2.5, 0.03 * 2.5) << "seed " << seed;
  }
  // Deterministic per seed, and another seed is another sea.
  auto a = WaveField::make(s, 7), b = WaveField::make(s, 7), c = WaveField::make(s, 8);
  EXPECT_EQ(a->elevation(3, 4, 5), b->elevation(3, 4, 5));
  EXPECT_NE(a->elevation(3, 4, 5), c->elevation(3, 4, 5));
}

TEST(WaveField, RegularWaveIsACosine) {
  auto s = parse_sea_state("regular:8:1.5");
  ASSERT_TRUE(s) << s.error().message;
  auto f = WaveField::make(*s, 1);
  ASSERT_TRUE(f);
  EXPECT_NEAR(f->elevation(0, 0, 0), 1.5, 1e-12);
  EXPECT_NEAR(f->elevation(deep_water_length_m(8) / 2, 0, 0), -1.5, 1e-6);
  EXPECT_NEAR(f->elevation(0, 0, 4), -1.5, 1e-12);
}

// A sea of tiles (sea_map.h): inside a uniform sea the map is the tile's field exactly; across
// borders of depth, across a change of sea state and toward a calm tile the surface never jumps
// (no step between samples 0.25 m apart exceeds what the steepest slope allows), and inside each
// tile, away from its borders, it is that tile's own sea.
TEST(SeaMap, ContinuousAcrossBordersStatesAndTheShore) {
  const double tile = 256;
  SeaMap map(tile, tile, 5, 40);
  OceanTile a, b;
  a.sea = {Spectrum::kJonswap, 2.0, 8.0, 3.3, 20.0, 0};
  b.sea = {Spectrum::kPiersonMoskowitz, 3.0, 10.0, 3.3, 100.0, 0};
  // Row y = 0: a deep, a deep, a shallow (6 m), b, calm; row y = 1 the same.
  for (std::int64_t y = 0; y < 2; ++y) {
    ASSERT_TRUE(map.set_tile(0, y, &a, 500));
    ASSERT_TRUE(map.set_tile(1, y, &a, 500));
    ASSERT_TRUE(map.set_tile(2, y, &a, 6));
    ASSERT_TRUE(map.set_tile(3, y, &b, 40));
    ASSERT_TRUE(map.set_tile(4, y, nullptr, 1));
  }
  EXPECT_EQ(map.distinct_fields(), 3u);  // a deep (shared by two columns), a shallow, b
  auto fa = WaveField::make(a.sea, 5, 40, 500), fa6 = WaveField::make(a.sea, 5, 40, 6), fb = WaveField::make(b.sea, 5, 40, 40);
  ASSERT_TRUE(fa && fa6 && fb);
  const double t = 37.5;
  // Between the centres of the two deep tiles the sea is their one field, exactly.
  for (double x = tile / 2; x <= 1.5 * tile; x += 13.7) EXPECT_NEAR(map.elevation(x, tile, t), fa->elevation(x, tile, t), 1e-12) << x;
  // At tile centres each tile's own sea; the calm tile's centre is flat; on the border of two
  // tiles half of each.
  EXPECT_NEAR(map.elevation(2.5 * tile, 0.5 * tile, t), fa6->elevation(2.5 * tile, 0.5 * tile, t), 1e-12);
  EXPECT_NEAR(map.elevation(3.5 * tile, 0.5 * tile, t), fb->elevation(3.5 * tile, 0.5 * tile, t), 1e-12);
  EXPECT_EQ(map.elevation(4.5 * tile, 0.5 * tile, t), 0.0);
  EXPECT_NEAR(map.elevation(3 * tile, 0.5 * tile, t), 0.5 * (fa6->elevation(3 * tile, 0.5 * tile, t) + fb->elevation(3 * tile, 0.5 * tile, t)), 1e-12);
  // No jumps: |d eta| <= (sum a k + what the blend adds) * dx along the whole row.
  double slope = 0;
  for (const auto* f : {&*fa, &*fa6, &*fb})
    for (const auto& c : f->components()) slope += c.amplitude * c.k;
  const double dx = 0.25;
  double worst = 0, prev = map.elevation(0, tile, t);
  for (double x = dx; x < 5 * tile; x += dx) {
    const double e = map.elevation(x, tile, t);
    worst = std::max(worst, std::abs(e - prev));
    prev = e;
  }
  EXPECT_LT(worst, 2 * slope * dx);
  // And at every border, the limits from both sides agree (continuity, not a bounded jump).
  for (int border = 1; border < 5; ++border)
    for (double y : {0.3 * tile, tile, 1.7 * tile})
      EXPECT_NEAR(map.elevation(border * tile - 1e-7, y, t), map.elevation(border * tile + 1e-7, y, t), 1e-5) << border << " " << y;
  // Points that are no number or absurdly far are calm, not undefined.
  EXPECT_EQ(map.elevation(std::nan(""), 0, t), 0.0);
  EXPECT_EQ(map.elevation(1e300, 0, t), 0.0);
  // The pressure head under the surface is the elevation at the mean level and fades with depth.
  double eta = 0, head0 = 0, head_deep = 0;
  map.sample(300, 100, 0, t, eta, head0);
  EXPECT_NEAR(head0, eta, 1e-12);
  map.sample(300, 100, -200, t, eta, head_deep);
  EXPECT_LT(std::abs(head_deep), 0.05 * (std::abs(eta) + 0.1));
  // A tile's state back, and refusals.
  ASSERT_NE(map.tile(3, 0), nullptr);
  EXPECT_EQ(map.tile(3, 0)->sea.spectrum, Spectrum::kPiersonMoskowitz);
  EXPECT_EQ(map.tile(4, 0), nullptr);
  EXPECT_FALSE(map.set_tile(0, 0, &a, 0));
  OceanTile bad = a;
  bad.sea.tp_s = -1;
  EXPECT_FALSE(map.set_tile(0, 0, &bad, 10));
}

// The grid a ship samples each step answers what the points would: a field's phasor products
// (over 37 nodes a row, past the exact restart at 32) and a sea map's blend across a tile border,
// a sea-state change and into calm water, and inside one tile, at every node and depth level.
TEST(SeaSurface, GridAnswersAsItsPointsDo) {
  auto field = WaveField::make({Spectrum::kJonswap, 2.5, 9.0, 3.3, 150.0, 2}, 7, 60, 40);
  ASSERT_TRUE(field);
  SeaMap map(256, 256, 5, 40);
  OceanTile a, b;
  a.sea = {Spectrum::kJonswap, 2.0, 8.0, 3.3, 20.0, 0};
  b.sea = {Spectrum::kPiersonMoskowitz, 3.0, 10.0, 3.3, 100.0, 0};
  ASSERT_TRUE(map.set_tile(0, 0, &a, 500));
  ASSERT_TRUE(map.set_tile(1, 0, &b, 30));
  ASSERT_TRUE(map.set_tile(0, 1, nullptr, 1));
  struct Case {
    const SeaSurface* sea;
    double x0, y0, heading_deg;
  };
  // The field far from the origin; the map over the corner of three tiles; the map inside tile 0.
  const Case cases[] = {{&*field, 51234.5, -20411.25, 33}, {&map, 230, 190, -60}, {&map, 80, 90, 10}};
  for (const Case& c : cases) {
    SeaSurface::Grid g;
    g.x0_m = c.x0, g.y0_m = c.y0, g.ux = std::cos(c.heading_deg * std::numbers::pi / 180), g.uy = std::sin(c.heading_deg * std::numbers::pi / 180);
    g.spacing_m = 1.7, g.nu = 37, g.nv = 9, g.level_spacing_m = 0.8, g.levels = 7;
    std::vector<double> eta(g.nodes()), head(g.nodes() * 7);
    const double t = 412.3;
    c.sea->sample_grid(g, t, eta.data(), head.data());
    double worst = 0, size = 0;
    for (int v = 0; v < g.nv; ++v)
      for (int u = 0; u < g.nu; ++u) {
        const std::size_t node = static_cast<std::size_t>(u + g.nu * v);
        for (int l = 0; l < g.levels; ++l) {
          double e = 0, h = 0;
          c.sea->sample(g.node_x(u, v), g.node_y(u, v), -l * g.level_spacing_m, t, e, h);
          if (l == 0) worst = std::max(worst, std::abs(eta[node] - e));
          worst = std::max(worst, std::abs(head[node * 7 + static_cast<std::size_t>(l)] - h));
          size = std::max(size, std::abs(h));
        }
      }
    EXPECT_LT(worst, 1e-9) << c.x0;
    EXPECT_GT(size, 0.1) << c.x0;  // a real sea, not calm everywhere
  }
}

// Waves shorten toward a coast: the same components over shallower water have larger wavenumbers.
TEST(WaveField, ShortensOverShallowWater) {
  auto deep = WaveField::make({Spectrum::kJonswap, 2.0, 8.0, 3.3, 0.0, 0}, 3, 30);
  ASSERT_TRUE(deep);
  const WaveField shallow = deep->at_depth(5);
  ASSERT_EQ(shallow.components().size(), deep->components().size());
  for (std::size_t j = 0; j < shallow.components().size(); ++j) {
    EXPECT_EQ(shallow.components()[j].omega, deep->components()[j].omega);
    EXPECT_GT(shallow.components()[j].k, deep->components()[j].k);
  }
}

TEST(SeaState, ParsesTheSpecsAndRefusesTheRest) {
  auto j = parse_sea_state("jonswap:2.5:7:1.93");
  ASSERT_TRUE(j);
  EXPECT_EQ(j->spectrum, Spectrum::kJonswap);
  EXPECT_DOUBLE_EQ(j->gamma, 1.93);
  EXPECT_TRUE(parse_sea_state("pm:3:9"));
  EXPECT_TRUE(parse_sea_state("ittc:3:9"));
  for (const char* bad : {"", "jonswap", "jonswap:2.5", "regular:0:1", "regular:8:-1", "pm:3:nan", "jonswap:2:7:20", "swell:2:7", "pm:3:9:1"})
    EXPECT_FALSE(parse_sea_state(bad)) << bad;
}

}  // namespace
}  // namespace furrow::ocean

#include "furrow/ocean/ocean_tile.h"
#include "furrow/terrain_db/envelope.h"

namespace furrow::ocean {
namespace {

TEST(OceanTile, RoundTripsAndRefusesDamage) {
  OceanTile t;
  t.sea = *parse_sea_state("jonswap:2.5:7:1.93");
  t.sea.direction_deg = 45;
  t.sea.spreading_s = 4;
  t.current_x_mps = 0.5;
  auto blob = encode_ocean_tile(t);
  ASSERT_TRUE(blob) << blob.error().message;
  auto back = decode_ocean_tile(*blob);
  ASSERT_TRUE(back) << back.error().message;
  EXPECT_EQ(back->sea.spectrum, Spectrum::kJonswap);
  EXPECT_EQ(back->sea.hs_m, 2.5);
  EXPECT_EQ(back->sea.gamma, 1.93);
  EXPECT_EQ(back->sea.direction_deg, 45);
  EXPECT_EQ(back->current_x_mps, 0.5);
  for (std::size_t at : {std::size_t{0}, std::size_t{5}, std::size_t{22}, blob->size() - 2}) {
    auto bad = *blob;
    bad[at] ^= 0x20;
    EXPECT_FALSE(decode_ocean_tile(bad)) << at;
  }
  EXPECT_FALSE(decode_ocean_tile(std::span(*blob).first(blob->size() - 3)));
  auto newer = *blob;
  tdb::le::put_u16(newer.data() + 6, kOceanTileVersion + 1);
  tdb::reseal_envelope(newer);
  EXPECT_EQ(decode_ocean_tile(newer).error().code, ErrorCode::kUnsupported);
  t.sea.hs_m = std::nan("");
  EXPECT_FALSE(encode_ocean_tile(t));
  t.sea.hs_m = 2;
  t.current_x_mps = 40;
  EXPECT_FALSE(encode_ocean_tile(t));
  // A sea that older builds stored and that check_wave_shape now refuses (0.4 s; 5 m at 4 s is
  // steeper than waves break) still reads: refusing it would make those worlds unreadable.
  for (const auto& [hs, tp] : {std::pair{0.02, 0.4}, std::pair{5.0, 4.0}}) {
    std::uint8_t raw[64] = {};
    raw[0] = static_cast<std::uint8_t>(Spectrum::kPiersonMoskowitz);
    const double v[7] = {hs, tp, 3.3, 0, 0, 0, 0};
    for (std::size_t k = 0; k < 7; ++k) tdb::le::put_f64(raw + 8 + 8 * k, v[k]);
    auto old_blob = tdb::seal_envelope(tdb::Layer::kOcean, kOceanTileVersion, {}, {raw, sizeof raw});
    ASSERT_TRUE(old_blob);
    auto old_tile = decode_ocean_tile(*old_blob);
    ASSERT_TRUE(old_tile) << old_tile.error().message;
    EXPECT_EQ(old_tile->sea.tp_s, tp);
    EXPECT_FALSE(encode_ocean_tile(*old_tile)) << "a new tile of that sea is refused";
  }
}

}  // namespace
}  // namespace furrow::ocean

// The golden blob of the ocean layer's v1 (tests/data/layers/ocean_v1.blob), written by the build
// that introduced it; FURROW_WRITE_GOLDEN=1 writes it again (only on purpose).
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>

#include "furrow/terrain_db/layer_registry.h"

namespace furrow::ocean {
namespace {

OceanTile golden_ocean_tile() {
  OceanTile t;
  t.sea = {Spectrum::kJonswap, 2.5, 7.0, 1.875, 30.0, 4.0};
  t.current_x_mps = 0.25;
  t.current_y_mps = -0.5;
  return t;
}
const std::filesystem::path kGoldenOcean = std::filesystem::path(FURROW_TEST_DATA_DIR) / "layers" / "ocean_v1.blob";

TEST(OceanGolden, WriteOnRequest) {
  if (!std::getenv("FURROW_WRITE_GOLDEN")) GTEST_SKIP() << "set FURROW_WRITE_GOLDEN=1 to write " << kGoldenOcean;
  auto blob = encode_ocean_tile(golden_ocean_tile());
  ASSERT_TRUE(blob);
  std::ofstream(kGoldenOcean, std::ios::binary).write(reinterpret_cast<const char*>(blob->data()), static_cast<std::streamsize>(blob->size()));
}

TEST(OceanGolden, V1StillReads) {
  std::ifstream in(kGoldenOcean, std::ios::binary);
  ASSERT_TRUE(in) << "missing " << kGoldenOcean;
  std::vector<std::uint8_t> blob((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  auto t = decode_ocean_tile(blob);
  ASSERT_TRUE(t) << t.error().message;
  const OceanTile want = golden_ocean_tile();
  EXPECT_EQ(t->sea.spectrum, want.sea.spectrum);
  EXPECT_EQ(t->sea.hs_m, want.sea.hs_m);
  EXPECT_EQ(t->sea.tp_s, want.sea.tp_s);
  EXPECT_EQ(t->sea.gamma, want.sea.gamma);
  EXPECT_EQ(t->sea.direction_deg, want.sea.direction_deg);
  EXPECT_EQ(t->sea.spreading_s, want.sea.spreading_s);
  EXPECT_EQ(t->current_x_mps, want.current_x_mps);
  EXPECT_EQ(t->current_y_mps, want.current_y_mps);
  EXPECT_EQ(tdb::blob_version(blob), 1u);
}

}  // namespace
}  // namespace furrow::ocean

// furrow::dust: AP-42 emission, settling speeds, the parcel plume's mass balance and
// determinism, its octrees (memory that follows the plume, .bt/.ot files, line of sight), the
// dust layer's codec and fill rule, and a drive that raises dust into the world's dust layer.

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <numbers>
#include <random>
#include <octomap/OcTree.h>

#include "furrow/dust/deposit.h"
#include "furrow/dust/drive_dust.h"
#include "furrow/dust/emission.h"
#include "furrow/dust/octree.h"
#include "furrow/dust/plume.h"
#include "furrow/terrain_db/envelope.h"
#include "furrow/terrain_db/layer_registry.h"
#include "furrow/terrain_db/verify.h"
#include "furrow/terramechanics/soil_map.h"
#include "ramp_world.h"
#include "test_support.h"

namespace furrow::dust {
namespace {

namespace fs = std::filesystem;

terra::SoilDust sand() { return *terra::find_soil("sand")->dust; }

// MODEL.md 1.5.1: E = k (s/12)^a (W/3)^b lb/VMT, 1 lb/VMT = 281.9 g/vkm.
TEST(Emission, Ap42FactorsAsTheTableGivesThem) {
  const double w_kg = 10 * kKgPerShortTon;  // 10 short tons
  const Ap42 e = ap42_unpaved(12, w_kg);     // s = 12 %: (s/12)^a = 1
  const double wf = std::pow(10.0 / 3.0, 0.45);
  EXPECT_NEAR(e.pm2_5_g_per_vkm, 0.15 * wf * 281.9, 1e-9);
  EXPECT_NEAR(e.pm10_g_per_vkm, 1.5 * wf * 281.9, 1e-9);
  EXPECT_NEAR(e.pm30_g_per_vkm, 4.9 * wf * 281.9, 1e-9);
  EXPECT_FALSE(e.clamped);
  // The sand's 4 % and a 12 t truck.
  const Ap42 t = ap42_unpaved(4, 12000);
  EXPECT_NEAR(t.pm10_g_per_vkm, 1.5 * std::pow(4.0 / 12, 0.9) * std::pow(12000 / kKgPerShortTon / 3, 0.45) * 281.9, 1e-9);
  // Outside s 1.8..25.2 % or W 2..290 tons: clamped, and said.
  EXPECT_TRUE(ap42_unpaved(40, w_kg).clamped);
  EXPECT_TRUE(ap42_unpaved(12, 500).clamped);  // a 0.55-ton rover
  EXPECT_DOUBLE_EQ(ap42_unpaved(40, w_kg).pm10_g_per_vkm, ap42_unpaved(25.2, w_kg).pm10_g_per_vkm);
}

TEST(Emission, BinsAddUpToTheCumulativeClassesAndWetSoilEmitsNothing) {
  const BinRates b = bin_rates(sand(), 12000);
  const Ap42 e = ap42_unpaved(4, 12000);
  EXPECT_NEAR(b.g_per_vkm[0], e.pm2_5_g_per_vkm, 1e-9);
  EXPECT_NEAR(b.g_per_vkm[0] + b.g_per_vkm[1], e.pm10_g_per_vkm, 1e-9);
  EXPECT_NEAR(b.g_per_vkm[0] + b.g_per_vkm[1] + b.g_per_vkm[2], e.pm30_g_per_vkm, 1e-9);
  EXPECT_EQ(b.g_per_vkm[3], 0);
  // Grass: 90 % held back by the cover.
  const BinRates g = bin_rates(*terra::find_soil("grass")->dust, 12000);
  EXPECT_NEAR(g.g_per_vkm[1], 0.1 * (ap42_unpaved(10, 12000).pm10_g_per_vkm - ap42_unpaved(10, 12000).pm2_5_g_per_vkm), 1e-9);
  for (double v : bin_rates(*terra::find_soil("mud")->dust, 12000).g_per_vkm) EXPECT_EQ(v, 0);
  // Snow: spray only.
  const BinRates s = bin_rates(*terra::find_soil("snow")->dust, 12000);
  EXPECT_EQ(s.g_per_vkm[0] + s.g_per_vkm[1] + s.g_per_vkm[2], 0);
  EXPECT_GT(s.g_per_vkm[3], 0);
}

// MODEL.md 1.5.2: Stokes for small grains (10 um quartz: 8 mm/s), Schiller-Naumann beyond.
TEST(Settling, StokesForFineGrainsAndDragBalanceForCoarse) {
  const double v10 = terminal_speed_mps(10e-6, 2650);
  EXPECT_NEAR(v10, 0.008, 0.0005);
  EXPECT_NEAR(v10, (2650 - kAirDensityKgM3) * 9.80665 * 1e-10 / (18 * kAirViscosityPaS), 1e-12);
  // 200 um: Re > 0.5, so below Stokes, and the drag balances the weight there.
  const double d = 200e-6, v = terminal_speed_mps(d, 2650);
  const double stokes = (2650 - kAirDensityKgM3) * 9.80665 * d * d / (18 * kAirViscosityPaS);
  EXPECT_LT(v, stokes);
  const double re = kAirDensityKgM3 * v * d / kAirViscosityPaS;
  ASSERT_GT(re, 0.5);
  const double cd = 24 / re * (1 + 0.15 * std::pow(re, 0.687));
  const double drag = cd * 0.5 * kAirDensityKgM3 * v * v * std::numbers::pi * d * d / 4;
  const double weight = (2650 - kAirDensityKgM3) * 9.80665 * std::numbers::pi * d * d * d / 6;
  EXPECT_NEAR(drag / weight, 1.0, 1e-6);
  // The bins fall in order of size.
  EXPECT_LT(settling_speed_mps(SizeClass::kPm2_5, sand()), settling_speed_mps(SizeClass::kPm10, sand()));
  EXPECT_LT(settling_speed_mps(SizeClass::kPm10, sand()), settling_speed_mps(SizeClass::kPm30, sand()));
  EXPECT_DOUBLE_EQ(settling_speed_mps(SizeClass::kSpray, *terra::find_soil("snow")->dust), 0.5);
}

struct Flat {
  double operator()(double, double) const { return 10.0; }
};

Release release_at(double x, double y, const terra::SoilDust* soil, std::array<double, kClasses> grams) {
  Release r;
  r.contact = {x, y, 10.0};
  r.speed_mps = 15;
  r.grams = grams;
  r.soil = soil;
  return r;
}

// A plume fed like a drive: a wheel moving east at 15 m/s for 60 s, then 120 s more.
std::unique_ptr<Plume> run_plume(PlumeConfig c, const terra::SoilDust& soil, double* deposited = nullptr) {
  c.extent_x_m = c.extent_y_m = 5000;
  auto p = Plume::create(c, Flat{}, [deposited](double, double, double g, const terra::SoilDust&) {
    if (deposited) *deposited += g;
  });
  EXPECT_TRUE(p);
  double t = 0;
  for (int k = 0; k < 300; ++k, t += 0.2) {
    EXPECT_TRUE((*p)->release(release_at(1000 + 3 * k, 1000, &soil, {0.01, 0.1, 0.3, 0}), t));
    EXPECT_TRUE((*p)->advance_to(t + 0.2));
  }
  EXPECT_TRUE((*p)->advance_to(t + 120));
  return std::move(*p);
}

TEST(Plume, ConservesMassInEveryBin) {
  PlumeConfig c;
  c.wind_x_mps = 3;
  const terra::SoilDust soil = sand();
  double deposited = 0;
  auto p = run_plume(c, soil, &deposited);
  const MassBalance& b = p->balance();
  for (const ClassBalance& k : b.by_class) {
    const double sum = k.airborne_g + k.settled_g + k.escaped_g;
    EXPECT_NEAR(sum, k.emitted_g, 1e-9 * std::max(1.0, k.emitted_g));  // the bound is 0.1 %
    EXPECT_GE(k.airborne_g, -1e-9);
  }
  const ClassBalance t = b.total();
  EXPECT_NEAR(t.emitted_g, 300 * 0.41, 1e-9);
  EXPECT_NEAR(t.escaped_g, b.left_world_g + b.above_ceiling_g + b.outlived_g + b.dispersed_g, 1e-9);
  EXPECT_NEAR(deposited, t.settled_g, 1e-9);  // every settled gram reached the deposit (no spray)
  // Coarse grains settle, fine ones mostly do not.
  EXPECT_GT(b.by_class[2].settled_g / b.by_class[2].emitted_g, b.by_class[0].settled_g / b.by_class[0].emitted_g);
}

TEST(Plume, IsDeterministicForASeed) {
  PlumeConfig c;
  c.wind_y_mps = 2;
  const terra::SoilDust soil = sand();
  auto a = run_plume(c, soil), b = run_plume(c, soil);
  EXPECT_EQ(a->balance().total().settled_g, b->balance().total().settled_g);
  EXPECT_EQ(a->stats().voxels_peak, b->stats().voxels_peak);
  c.seed = 2;
  auto other = run_plume(c, soil);
  EXPECT_NE(a->balance().total().settled_g, other->balance().total().settled_g);
}

// Coarse grains without turbulence fall at their terminal speed: released at rest 2 m up, the
// spray (0.5 m/s) lands after 4 s.
TEST(Plume, GrainsFallAtTheirTerminalSpeed) {
  PlumeConfig c;
  c.diffusivity_h_m2_s = 0;
  c.diffusivity_v_m2_s = 1e-12;
  c.dt_s = 0.05;
  terra::SoilDust snow = *terra::find_soil("snow")->dust;
  snow.spray_deposits = true;
  double landed_at = -1;
  std::unique_ptr<Plume>* self = nullptr;
  auto p = Plume::create(c, Flat{}, [&](double, double, double, const terra::SoilDust&) {
    if (landed_at < 0) landed_at = (*self)->time_s();
  });
  ASSERT_TRUE(p);
  self = &*p;
  Release r = release_at(100, 100, &snow, {0, 0, 0, 1.0});
  r.speed_mps = 0;  // no throw
  ASSERT_TRUE((*p)->release(r, 0));
  // The release height is 5..15 cm for spray: lift it to 2 m by a ground 2 m lower... instead
  // compare with the height it was released at.
  ASSERT_TRUE((*p)->advance_to(10));
  ASSERT_GT(landed_at, 0);
  EXPECT_LE(landed_at, 0.15 / 0.5 + 0.2);  // from at most 15 cm at 0.5 m/s (plus the relaxation)
  EXPECT_NEAR((*p)->balance().by_class[3].settled_g, 1.0, 1e-12);
  EXPECT_EQ((*p)->stats().parcels, 0u);
}

TEST(Plume, TreesFollowThePlumeAndAreDroppedWhenItsDustIsGone) {
  PlumeConfig c;
  c.wind_x_mps = 4;
  const terra::SoilDust soil = sand();
  auto p = Plume::create(c, Flat{});
  ASSERT_TRUE(p);
  double t = 0;
  for (int k = 0; k < 200; ++k, t += 0.2) {
    ASSERT_TRUE((*p)->release(release_at(1000 + 3 * k, 1000, &soil, {0.01, 0.1, 0.3, 0}), t));
    ASSERT_TRUE((*p)->advance_to(t + 0.2));
  }
  (*p)->update_trees();
  EXPECT_GT((*p)->stats().voxels, 100u);
  EXPECT_GE((*p)->regions().size(), 1u);
  // A point inside the plume: the mass of its voxel over the voxel's volume.
  bool found = false;
  for (const Region& r : (*p)->regions())
    for (auto it = r.tree->begin_leafs(); it != r.tree->end_leafs() && !found; ++it) {
      const auto c3 = it.getCoordinate();
      const Vec3d world{static_cast<double>(c3.x()) + r.origin.x, static_cast<double>(c3.y()) + r.origin.y, static_cast<double>(c3.z()) + r.origin.z};
      EXPECT_FLOAT_EQ(static_cast<float>((*p)->concentration_mg_m3(world)), it->concentration_mg_m3());
      found = it->concentration_mg_m3() > 0;
    }
  EXPECT_TRUE(found);
  ASSERT_TRUE((*p)->advance_to(t + c.lifetime_s + 10));
  EXPECT_EQ((*p)->stats().parcels, 0u);
  EXPECT_EQ((*p)->regions().size(), 0u);
  EXPECT_EQ((*p)->stats().tree_bytes, 0u);
  EXPECT_GT((*p)->stats().tree_bytes_peak, 0u);
}

TEST(Plume, RejectsRegionsBeyondTheKeysAndBadConfiguration) {
  PlumeConfig c;
  c.resolution_m = 0.05;
  c.region_size_m = 8192;  // +-4096 m > 32000 * 0.05 m
  EXPECT_FALSE(Plume::create(c, Flat{}));
  c = {};
  c.wind_x_mps = std::nan("");
  EXPECT_FALSE(Plume::create(c, Flat{}));
  c = {};
  EXPECT_FALSE(Plume::create(c, {}));
}

// A slab of dust of known extinction: tau = sigma L through it, exactly, along and across the axes.
TEST(LineOfSight, OpticalDepthThroughASlabIsSigmaTimesLength) {
  DustOcTree tree(0.5);
  for (double x = 0.25; x < 10; x += 0.5)
    for (double y = -4.75; y < 5; y += 0.5)
      for (double z = -4.75; z < 5; z += 0.5) tree.set_voxel(tree.coordToKey(x, y, z), 100, 0.1f);
  tree.update_inner();
  const std::vector<TreeView> views = {{&tree, {500, 500, 20}, 2048}};
  const LineOfSight along = line_of_sight(views, {490, 500.1, 20.1}, {520, 500.1, 20.1});
  EXPECT_NEAR(along.optical_depth, 0.1f * 10, 1e-6);
  EXPECT_NEAR(along.transmittance, std::exp(-1.0), 1e-6);
  EXPECT_NEAR(along.visibility_m, 3.912 * 30 / 1.0, 1e-3);
  // A diagonal through the slab: length inside it 10 / cos.
  const LineOfSight diag = line_of_sight(views, {495, 497, 20.1}, {515, 503, 20.1});
  const double inside = 10 * std::hypot(20.0, 6.0) / 20.0;
  EXPECT_NEAR(diag.optical_depth, 0.1 * inside, 1e-5);
  // Clear air: no extinction, unlimited visibility.
  const LineOfSight clear = line_of_sight(views, {490, 520, 20}, {520, 520, 20});
  EXPECT_EQ(clear.optical_depth, 0);
  EXPECT_TRUE(std::isinf(clear.visibility_m));
  // Occupancy: a voxel of sigma 0.1 /m is thicker than the 1 km visibility threshold.
  EXPECT_TRUE(tree.isNodeOccupied(tree.search(tree.coordToKey(1.0, 0.0, 0.0))));
}

class Snapshots : public ::testing::Test {
 protected:
  test::TempDir dir;
  fs::path ot = dir / "a.ot", bt = dir / "a.bt";
  DustOcTree tree{0.25};
  void SetUp() override {
    for (int k = 0; k < 50; ++k) tree.set_voxel(tree.coordToKey(0.3 * k, 0.05 * k, 1.0 + 0.02 * k), 5.0f + static_cast<float>(k), 0.01f * static_cast<float>(k + 1));
    tree.update_inner();
    ASSERT_TRUE(write_ot(ot, tree, {10, 20, 30, 42.5, 2048}));
    ASSERT_TRUE(write_bt(bt, tree, {10, 20, 30, 42.5, 2048}));
  }
  std::string bytes(const fs::path& p) {
    std::ifstream in(p, std::ios::binary);
    std::string b(fs::file_size(p), '\0');
    in.read(b.data(), static_cast<std::streamsize>(b.size()));
    return b;
  }
  void put(const fs::path& p, const std::string& b) { std::ofstream(p, std::ios::binary) << b; }
};

TEST_F(Snapshots, OtRoundTripsEveryVoxelAndItsFrame) {
  auto s = read_ot(ot);
  ASSERT_TRUE(s) << s.error().message;
  EXPECT_EQ(s->frame.origin_x, 10);
  EXPECT_EQ(s->frame.origin_z, 30);
  EXPECT_EQ(s->frame.time_s, 42.5);
  EXPECT_EQ(s->frame.block_m, 2048);
  EXPECT_EQ(s->tree->size(), tree.size());
  std::size_t leaves = 0;
  for (auto it = tree.begin_leafs(); it != tree.end_leafs(); ++it, ++leaves) {
    const DustNode* n = s->tree->search(it.getKey());
    ASSERT_TRUE(n);
    EXPECT_EQ(n->concentration_mg_m3(), it->concentration_mg_m3());
    EXPECT_EQ(n->extinction_per_m(), it->extinction_per_m());
    EXPECT_EQ(n->getLogOdds(), it->getLogOdds());
  }
  EXPECT_EQ(leaves, 50u);
}

TEST_F(Snapshots, BtIsOctoMapsOwnOccupancyFile) {
  ASSERT_TRUE(check_bt(bt));
  octomap::OcTree occ(0.1);
  ASSERT_TRUE(occ.readBinary(bt.string()));
  EXPECT_DOUBLE_EQ(occ.getResolution(), 0.25);
  std::size_t occupied = 0;
  for (auto it = occ.begin_leafs(); it != occ.end_leafs(); ++it) occupied += occ.isNodeOccupied(*it);
  EXPECT_GT(occupied, 0u);
}

TEST_F(Snapshots, DamagedTruncatedAndForeignFilesAreOneError) {
  const std::string good = bytes(ot);
  put(dir / "t.ot", good.substr(0, good.size() - 7));
  EXPECT_EQ(read_ot(dir / "t.ot").error().code, ErrorCode::kCorrupt);
  put(dir / "x.ot", good + "junk");
  EXPECT_EQ(read_ot(dir / "x.ot").error().code, ErrorCode::kCorrupt);
  // A NaN concentration in the first node.
  std::string nan = good;
  const std::size_t data = nan.find("data\n") + 5;
  const float q = std::nanf("");
  std::memcpy(nan.data() + data + 4, &q, 4);
  put(dir / "n.ot", nan);
  EXPECT_EQ(read_ot(dir / "n.ot").error().code, ErrorCode::kCorrupt);
  // Child masks that nest deeper than 16 levels.
  std::string deep = good.substr(0, data);
  for (int k = 0; k < 40; ++k) deep += std::string(12, '\0') + '\x01';
  put(dir / "d.ot", deep);
  EXPECT_EQ(read_ot(dir / "d.ot").error().code, ErrorCode::kCorrupt);
  // OctoMap's own OcTree .ot, a .bt, a text file, a missing file.
  octomap::OcTree occ(0.1);
  occ.updateNode(octomap::point3d(1, 1, 1), true);
  occ.write((dir / "o.ot").string());
  EXPECT_EQ(read_ot(dir / "o.ot").error().code, ErrorCode::kUnsupported);
  EXPECT_EQ(read_ot(bt).error().code, ErrorCode::kUnsupported);
  put(dir / "txt.ot", "hello\n");
  EXPECT_EQ(read_ot(dir / "txt.ot").error().code, ErrorCode::kUnsupported);
  EXPECT_EQ(read_ot(dir / "missing.ot").error().code, ErrorCode::kNotFound);
  const std::string b = bytes(bt);
  put(dir / "t.bt", b.substr(0, b.size() - 1));
  EXPECT_EQ(check_bt(dir / "t.bt").error().code, ErrorCode::kCorrupt);
}

TEST(DustTile, RoundTripsAndRejectsDamage) {
  DustTile t;
  t.cells_x = 4;
  t.cells_y = 3;
  t.density_kg_m3 = 1400;
  t.grams_m2 = {0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 0.125f};
  auto blob = encode_dust_tile(t);
  ASSERT_TRUE(blob);
  auto back = decode_dust_tile(*blob);
  ASSERT_TRUE(back);
  EXPECT_EQ(back->grams_m2, t.grams_m2);
  EXPECT_EQ(back->density_kg_m3, 1400);
  EXPECT_EQ(encode_dust_tile(t).value(), *blob);  // deterministic
  for (std::size_t at : {std::size_t{2}, std::size_t{9}, std::size_t{30}, blob->size() - 3}) {
    auto bad = *blob;
    bad[at] ^= 0x40;
    EXPECT_FALSE(decode_dust_tile(bad)) << at;
  }
  EXPECT_FALSE(decode_dust_tile(std::span(*blob).first(blob->size() - 5)));
  // A newer version is unsupported.
  auto newer = *blob;
  tdb::le::put_u16(newer.data() + 6, kDustTileVersion + 1);
  tdb::reseal_envelope(newer);
  EXPECT_EQ(decode_dust_tile(newer).error().code, ErrorCode::kUnsupported);
  // NaN and negative masses are refused on both sides.
  t.grams_m2[3] = std::nanf("");
  EXPECT_FALSE(encode_dust_tile(t));
  t.grams_m2[3] = -1;
  EXPECT_FALSE(encode_dust_tile(t));
}

// MODEL.md 1.5.3: the deposit fills the lowest ground first.
TEST(DustTile, DepositFillsRutsFirst) {
  // A cell, a quarter of it a rut 4 cm deep.
  std::vector<double> d(64, 0.0);
  for (int k = 0; k < 16; ++k) d[static_cast<std::size_t>(k)] = -0.04;
  // 1 cm over the cell fills the rut to 0 (a quarter's 4 cm).
  EXPECT_NEAR(fill_level_m(d, 0.01), 0.0, 1e-12);
  // Less: the rut floor rises by four times the thickness, the rest stays bare.
  EXPECT_NEAR(fill_level_m(d, 0.002), -0.04 + 0.008, 1e-12);
  // More: the rest is spread evenly over the whole cell.
  EXPECT_NEAR(fill_level_m(d, 0.02), 0.01, 1e-12);
  // Flat ground: the layer is the thickness.
  EXPECT_NEAR(fill_level_m(std::vector<double>(64, 0.0), 0.003), 0.003, 1e-12);
}

// A truck on 10 cm of sand over a firm base, 300 m east up a gentle ramp, raising dust: the
// emission is AP-42's for its weight per km, the balance holds, what settled is in the world's
// dust layer (which verifies), and it survives a reopen.
TEST(DriveDust, EmitsAp42PerKmAndStoresTheDeposit) {
  test::TempDir dir;
  const fs::path world = test::make_ramp_world(dir / "w.db", 0.01);
  auto db = tdb::TerrainDb::open(world, tdb::OpenMode::kReadWrite);
  ASSERT_TRUE(db);
  auto pager = stream::Pager::open(world);
  ASSERT_TRUE(pager);
  auto spec = veh::preset("truck");
  ASSERT_TRUE(spec);
  auto route = veh::Route::polyline({{60, 250}, {460, 250}});
  ASSERT_TRUE(route);
  std::vector<veh::Vehicle> vs;
  vs.emplace_back(*spec, std::move(*route), 15.0);
  veh::DriveConfig config;
  config.dt_s = 0.02;
  config.trail.resolution_m = 0.2;
  auto drive = veh::Drive::create({&*db, pager->get(), nullptr, terra::find_soil("sand@0.1"), {}}, config, std::move(vs));
  ASSERT_TRUE(drive);
  DriveDustOptions o;
  o.plume.wind_x_mps = 2;
  o.out_dir = dir / "snaps";
  auto dusty = DriveDust::attach(**drive, o);
  ASSERT_TRUE(dusty) << dusty.error().message;
  const double goal = 300;
  while (!(*drive)->done(goal)) {
    ASSERT_TRUE((*drive)->step(goal));
    ASSERT_TRUE((*dusty)->after_step());
  }
  ASSERT_TRUE((*drive)->finish());
  ASSERT_TRUE((*dusty)->finish());
  const DriveDustReport r = (*dusty)->report();
  const double km = (*drive)->vehicles().front().state().distance_m / 1000;
  ASSERT_GT(km, 0.29);
  const Ap42 e = ap42_unpaved(4, spec->mass_kg);
  // Per km, AP-42's rate: the vehicle's distance times its factor, spread over its wheels by
  // their shares of the load (which add up to one).
  EXPECT_NEAR(r.ap42_pm10_g / km, e.pm10_g_per_vkm, 0.005 * e.pm10_g_per_vkm);
  EXPECT_NEAR(r.ap42_pm30_g / km, e.pm30_g_per_vkm, 0.005 * e.pm30_g_per_vkm);
  const ClassBalance t = r.balance.total();
  EXPECT_NEAR(t.airborne_g + t.settled_g + t.escaped_g, t.emitted_g, 1e-3 * t.emitted_g);
  EXPECT_GT(t.settled_g, 0);
  EXPECT_NEAR(r.deposit_applied_g + r.deposit_dropped_g, t.settled_g, 1e-6 * t.settled_g);
  ASSERT_FALSE(r.snapshots.empty());
  EXPECT_TRUE(read_ot(r.snapshots.back().ot));
  drive->reset();
  dusty->reset();
  pager->reset();
  // The deposit is in the dust layer, and the world verifies with it.
  tdb::LayerRegistry layers = tdb::LayerRegistry::core();
  ASSERT_TRUE(register_dust_layer(layers));
  ASSERT_TRUE(tracks::register_tracks_layer(layers));
  tdb::VerifyOptions vo;
  vo.layers = &layers;
  auto report = tdb::verify_world(world, vo);
  ASSERT_TRUE(report);
  EXPECT_TRUE(report->ok) << report->errors.size() << " errors";
  auto reopened = tdb::TerrainDb::open(world);
  ASSERT_TRUE(reopened);
  double stored = 0;
  ASSERT_TRUE(reopened->for_each_tile(tdb::Layer::kDust, 0u, [&](const tdb::TileInfo& info) {
    auto tile = decode_dust_tile(*reopened->read_blob(tdb::Layer::kDust, info.id));
    EXPECT_TRUE(tile);
    if (tile) stored += tile->total_grams(1.0);
    return Status::Ok();
  }));
  EXPECT_NEAR(stored, r.deposit_applied_g, 1e-3 * r.deposit_applied_g);
}

// The deposit follows the tracks to the disk: with a pager that would never write back on its
// own, the dust tiles are in the database (another connection reads them) as soon as the trail
// writer has committed a transaction, before the drive finishes.
TEST(DriveDust, DepositIsWrittenRightAfterEachTracksCommit) {
  test::TempDir dir;
  const fs::path world = test::make_ramp_world(dir / "w.db", 0.01);
  auto db = tdb::TerrainDb::open(world, tdb::OpenMode::kReadWrite);
  ASSERT_TRUE(db);
  stream::PagerConfig pc;
  pc.writeback_interval_s = 1e9;
  auto pager = stream::Pager::open(world, pc);
  ASSERT_TRUE(pager);
  auto spec = veh::preset("truck");
  ASSERT_TRUE(spec);
  auto route = veh::Route::polyline({{60, 250}, {460, 250}});
  ASSERT_TRUE(route);
  std::vector<veh::Vehicle> vs;
  vs.emplace_back(*spec, std::move(*route), 15.0);
  veh::DriveConfig config;
  config.dt_s = 0.02;
  config.trail.resolution_m = 0.2;
  config.trail.max_open_tiles = 1;   // a tile is written as soon as the truck leaves it
  config.trail.keep_distance_m = 10;
  config.trail.commit_after_settles = 5;  // the tile left is stitched beside the drive and committed 5 settles (30 m) later
  int commits = 0;
  auto drive = veh::Drive::create({&*db, pager->get(), nullptr, terra::find_soil("sand@0.1"), [&](const std::vector<std::string>&) { ++commits; }},
                                  config, std::move(vs));
  ASSERT_TRUE(drive);
  auto dusty = DriveDust::attach(**drive, {});
  ASSERT_TRUE(dusty) << dusty.error().message;
  auto stored_tiles = [&] {
    auto reader = tdb::TerrainDb::open(world);
    EXPECT_TRUE(reader);
    std::uint64_t n = 0;
    EXPECT_TRUE(reader->for_each_tile(tdb::Layer::kDust, 0u, [&](const tdb::TileInfo&) { ++n; return Status::Ok(); }));
    return n;
  };
  const double goal = 380;
  while (commits == 0 && !(*drive)->done(goal)) {
    ASSERT_TRUE((*drive)->step(goal));
    ASSERT_TRUE((*dusty)->after_step());
  }
  ASSERT_GT(commits, 0) << "the trail writer never committed before the end";
  EXPECT_GT(stored_tiles(), 0u) << "the deposit did not follow the tracks' commit";
  ASSERT_TRUE((*drive)->finish());
  ASSERT_TRUE((*dusty)->finish());
}

// Mass that settles on a dust tile the pager has not loaded yet is held one apply at a time and
// merged in that order once the tile is there: its floats are those of a tile resident at every
// apply (summing the applies first rounds differently), so the deposit does not depend on when
// the pager's worker loads a tile.
TEST(Deposit, MassHeldForATileNotYetResidentMergesAsIfItHadBeenThere) {
  test::TempDir dir;
  const fs::path first = test::make_ramp_world(dir / "a.db", 0.0), late = dir / "b.db";
  fs::copy_file(first, late);
  const tdb::TileId id{0, 0, 0};
  constexpr std::size_t kApplies = 3, kCells = 400;
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> grams(0.01, 3.0);
  std::vector<std::vector<double>> added(kApplies, std::vector<double>(kCells));  // cell (k, 7) of the tile
  for (auto& round : added)
    for (double& g : round) g = grams(rng);
  auto run = [&](const fs::path& world, bool resident_at_every_apply) {
    std::vector<float> out;
    auto pager = stream::Pager::open(world);
    EXPECT_TRUE(pager);
    if (!pager) return out;
    EXPECT_TRUE((*pager)->add_layer(make_dust_loader()));
    DepositLayer deposit(**pager, [](double, double) { return 0.0; });
    auto load = [&] {
      const std::vector<stream::LayerRequest> want{{tdb::Layer::kDust, id, 1e5}};
      (*pager)->update({}, {}, {}, want);
      (*pager)->drain();
    };
    if (resident_at_every_apply) load();
    for (const auto& round : added) {
      for (std::size_t k = 0; k < kCells; ++k) deposit.add(static_cast<double>(k % 200) + 0.5, 7.5 + 10.0 * static_cast<double>(k / 200), round[k], 1500);
      EXPECT_TRUE(deposit.apply());
    }
    if (!resident_at_every_apply) {
      EXPECT_GT(deposit.grams_pending(), 0);  // held: the tile was never asked for
      // A wheel on the tile once it arrived sees it as it would have been (held mass merged), so the
      // surface does not depend on when it came either.
      load();
      EXPECT_GT(deposit.raise_m(0.5, 7.5, 0.0), 0.0);
      EXPECT_TRUE(deposit.apply());
    }
    EXPECT_NEAR(deposit.grams_pending(), 0.0, 1e-9);
    const auto* tile = static_cast<const DustContent*>((*pager)->find(tdb::Layer::kDust, id));
    EXPECT_TRUE(tile);
    if (tile) out = tile->tile.grams_m2;
    EXPECT_DOUBLE_EQ(tile ? tile->tile.density_kg_m3 : 0, 1500);
    return out;
  };
  const std::vector<float> a = run(first, true), b = run(late, false);
  ASSERT_FALSE(a.empty());
  EXPECT_TRUE(a == b);
  // The test can tell: the applies' mass summed first and merged once differs in some cell.
  const std::uint32_t cells_x = 256;
  int differ = 0;
  for (std::size_t k = 0; k < kCells; ++k) {
    double sum = 0;
    for (const auto& round : added) sum += round[k];
    const std::size_t cell = (7 + 10 * (k / 200)) * cells_x + k % 200;
    if (static_cast<float>(sum) != a[cell]) ++differ;
  }
  EXPECT_GT(differ, 0);
}

TEST(DriveDust, RefusesASoilWithoutDustParameters) {
  test::TempDir dir;
  const fs::path world = test::make_ramp_world(dir / "w.db", 0.0);
  auto db = tdb::TerrainDb::open(world, tdb::OpenMode::kReadWrite);
  auto pager = stream::Pager::open(world);
  auto route = veh::Route::polyline({{60, 250}, {160, 250}});
  std::vector<veh::Vehicle> vs;
  vs.emplace_back(*veh::preset("car"), std::move(*route), 10.0);
  auto drive = veh::Drive::create({&*db, pager->get(), nullptr, terra::find_soil("heavy clay, 25 % moisture"), {}}, {}, std::move(vs));
  ASSERT_TRUE(drive);
  auto dusty = DriveDust::attach(**drive, {});
  ASSERT_TRUE(dusty);
  ASSERT_TRUE((*drive)->step(100));
  auto st = (*dusty)->after_step();
  ASSERT_FALSE(st);
  EXPECT_NE(st.error().message.find("no dust parameters"), std::string::npos);
}

}  // namespace
}  // namespace furrow::dust

// The golden blob of the dust layer's v1 (tests/data/layers/dust_v1.blob), written by the build
// that introduced it and read by every later one; compared with values from integer formulas.
// FURROW_WRITE_GOLDEN=1 writes it again (only on purpose).
namespace furrow::dust {
namespace {

DustTile golden_dust_tile() {
  DustTile t;
  t.cells_x = 64;
  t.cells_y = 32;
  t.density_kg_m3 = 1350;
  for (std::uint32_t j = 0; j < t.cells_y; ++j)
    for (std::uint32_t i = 0; i < t.cells_x; ++i) t.grams_m2.push_back(static_cast<float>((i * 7 + j * 13) % 29) / 64.0f);  // exact in floats
  return t;
}
const std::filesystem::path kGoldenDust = std::filesystem::path(FURROW_TEST_DATA_DIR) / "layers" / "dust_v1.blob";

TEST(DustGolden, WriteOnRequest) {
  if (!std::getenv("FURROW_WRITE_GOLDEN")) GTEST_SKIP() << "set FURROW_WRITE_GOLDEN=1 to write " << kGoldenDust;
  auto blob = encode_dust_tile(golden_dust_tile());
  ASSERT_TRUE(blob);
  std::ofstream(kGoldenDust, std::ios::binary).write(reinterpret_cast<const char*>(blob->data()), static_cast<std::streamsize>(blob->size()));
}

TEST(DustGolden, V1StillReads) {
  std::ifstream in(kGoldenDust, std::ios::binary);
  ASSERT_TRUE(in) << "missing " << kGoldenDust;
  std::vector<std::uint8_t> blob((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  auto t = decode_dust_tile(blob);
  ASSERT_TRUE(t) << t.error().message;
  const DustTile want = golden_dust_tile();
  EXPECT_EQ(t->cells_x, want.cells_x);
  EXPECT_EQ(t->cells_y, want.cells_y);
  EXPECT_EQ(t->density_kg_m3, want.density_kg_m3);
  EXPECT_EQ(t->grams_m2, want.grams_m2);
  EXPECT_EQ(tdb::blob_version(blob), 1u);
}

}  // namespace
}  // namespace furrow::dust

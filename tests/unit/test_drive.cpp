// veh::Drive: the ruts it lays are terramechanics' (the Froehlich section of the contact, the
// multi-pass law continued from the stored ground state), and its wheel hooks see every wheel at
// every step.

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

#include "furrow/terramechanics/sinkage.h"
#include "furrow/terramechanics/wheel.h"
#include "furrow/tracks/patch.h"
#include "furrow/tracks/track_tile.h"
#include "furrow/vehicles/drive.h"
#include "export_support.h"
#include "furrow/terrain_db/verify.h"
#include "layers_support.h"
#include "ramp_world.h"
#include "test_support.h"

namespace furrow::veh {
namespace {

namespace fs = std::filesystem;
using test::kG;
constexpr double kSectionTolerance_m = 1e-3;  // the bound: stored rut vs make_cross_section

// The section's displacement at offset o [m] from its left edge (linear between samples).
double section_at(const tracks::CrossSection& s, double o) {
  for (std::size_t k = 1; k < s.offset_m.size(); ++k)
    if (o <= s.offset_m[k]) {
      const double span = s.offset_m[k] - s.offset_m[k - 1];
      const double f = span > 0 ? (o - s.offset_m[k - 1]) / span : 0;
      return s.displacement_m[k - 1] + f * (s.displacement_m[k] - s.displacement_m[k - 1]);
    }
  return 0;
}

struct DriveRun {
  std::vector<WheelContact> contacts;  // their soil pointers live only as long as the drive: see soils
  std::vector<std::string> soils;      // the soil of each contact, by name
  std::uint64_t patches = 0;
  VehicleState last;  // the vehicle at the end
};

// One vehicle from `from` towards `to` for `metres`, on one soil, through a Drive.
DriveRun drive_line(const fs::path& world, const std::string& vehicle, const terra::SoilParams& soil, Point from, Point to, double metres,
                    double resolution_m = 0.1, WheelModel model = WheelModel::kArc, bool bulldozing = false,
                    double tyre_pressure_pa = -1) {
  DriveRun out;
  auto db = tdb::TerrainDb::open(world, tdb::OpenMode::kReadWrite);
  EXPECT_TRUE(db);
  auto pager = stream::Pager::open(world);
  EXPECT_TRUE(pager);
  auto spec = preset(vehicle);
  EXPECT_TRUE(spec);
  if (spec && tyre_pressure_pa >= 0)
    for (auto& w : spec->wheels) w.tyre_pressure_pa = tyre_pressure_pa;
  auto route = Route::polyline({from, to});
  EXPECT_TRUE(route);
  std::vector<Vehicle> vs;
  vs.emplace_back(*spec, std::move(*route), 2.0);
  DriveConfig config;
  config.trail.resolution_m = resolution_m;
  config.wheel_model = model;
  config.bulldozing = bulldozing;
  auto drive = Drive::create({&*db, pager->get(), nullptr, soil, {}}, config, std::move(vs));
  EXPECT_TRUE(drive) << (drive ? "" : drive.error().message);
  if (!drive) return out;
  (*drive)->add_wheel_hook([&out](const WheelContact& c) {
    out.contacts.push_back(c);
    out.soils.push_back(c.soil ? c.soil->name : std::string());
  });
  while (!(*drive)->done(metres)) {
    auto st = (*drive)->step(metres);
    EXPECT_TRUE(st) << (st ? "" : st.error().message);
    if (!st) break;
  }
  EXPECT_TRUE((*drive)->finish());
  out.patches = (*drive)->trail().stats().patches;
  out.last = (*drive)->vehicles().front().state();
  return out;
}

// One vehicle east along y = 300 from x = 100 for `metres`.
DriveRun drive_east(const fs::path& world, const std::string& vehicle, const terra::SoilParams& soil, double metres,
                    double resolution_m = 0.1, WheelModel model = WheelModel::kArc) {
  return drive_line(world, vehicle, soil, {100, 300}, {100 + metres + 10, 300}, metres, resolution_m, model);
}

// The patches stored in the tracks tile under (x, y).
std::vector<tracks::TrackPatch> stored_patches(const fs::path& world, double x, double y) {
  auto db = tdb::TerrainDb::open(world);
  EXPECT_TRUE(db);
  const tdb::TileId id{0, static_cast<std::uint32_t>(x / 256), static_cast<std::uint32_t>(y / 256)};
  auto blob = db->read_blob(tdb::Layer::kTracks, id);
  EXPECT_TRUE(blob) << id.to_string();
  if (!blob) return {};
  auto t = tracks::decode_track_tile(*blob);
  EXPECT_TRUE(t);
  return t ? t->patches : std::vector<tracks::TrackPatch>{};
}

// A patch whose quad contains (x, y).
const tracks::TrackPatch* patch_at(const std::vector<tracks::TrackPatch>& patches, double x, double y) {
  for (const auto& p : patches) {
    double u = 0, v = 0;
    if (tracks::quad_uv(p.quad, {x, y}, u, v)) return &p;
  }
  return nullptr;
}

// The rut a single rigid wheel (Chrono SCM's: 0.5 m, 0.4 m, 500 kg) lays in sand on level
// ground is the Froehlich section of its contact (tracks::make_cross_section, the tested model),
// at the depth terramechanics gives: sampled across a patch, within 1 mm.
TEST(Drive, LaysTheFroehlichSectionOfTheContact) {
  test::TempDir dir;
  const fs::path world = test::make_ramp_world(dir / "flat.furrow", 0.0);
  const terra::SoilParams sand = *terra::find_soil("sand");
  drive_east(world, "wheel", sand, 30, 0.1, WheelModel::kEllipse);  // the seed's contact: its sinkage below
  const auto patches = stored_patches(world, 115, 300);
  const tracks::TrackPatch* p = patch_at(patches, 115, 300);
  ASSERT_NE(p, nullptr);

  // What terramechanics says for this wheel on virgin sand, computed here from its parts.
  const double load = 500 * kG, b = 0.4, r = 0.5, speed = 2.0;
  auto contact = terra::rigid_wheel_contact(sand, {load, b, r, speed});
  ASSERT_TRUE(contact);
  const double z1 = contact->sinkage_m;  // one pass on virgin soil
  terra::RimResult rim = terra::rims(sand, *contact, 2.0 / 3.0 * z1 * b, b, speed);
  const double depth = z1 - rim.refill_area_m2 / (2.0 / 3.0 * b);
  rim.rim_width_m = std::max(rim.rim_width_m, 0.02);
  const tracks::CrossSection want = tracks::make_cross_section(sand, *contact, b, depth, rim);
  EXPECT_NEAR(p->depth_m, depth, 1e-4);
  EXPECT_NEAR(p->froehlich_nu, sand.nu, 1e-9);

  // The stored patch's field (what the stitcher samples) across its middle.
  const tracks::PatchField field = tracks::track_field(*p);
  double worst = 0;
  for (int k = 0; k <= 40; ++k) {
    const double u = k / 40.0;
    const double got = field.at_uv(u, 0.5);
    const double expect = section_at(want, u * want.width_m());
    worst = std::max(worst, std::abs(got - expect));
  }
  EXPECT_LT(worst, kSectionTolerance_m) << "the stored rut differs from make_cross_section by " << worst << " m";

  // And the stitched surface: the rut's floor on the wheel's centre line, from the tile's mesh.
  auto db = tdb::TerrainDb::open(world);
  ASSERT_TRUE(db);
  auto height = db->read_height({0, 0, 1});
  auto blob = db->read_blob(tdb::Layer::kTracks, {0, 0, 1});
  ASSERT_TRUE(height && blob);
  auto tile = tracks::decode_track_tile(*blob);
  ASSERT_TRUE(tile);
  double z = 0;
  ASSERT_TRUE(tracks::track_height_at(*tile, tracks::tile_heights_m(*height), 115, 300, z));
  EXPECT_NEAR(z, 50.0 - depth, 2e-3);
  EXPECT_TRUE(test::every_tracks_tile_exports(world));
}

// A second drive along the same line continues the multi-pass law from the ground state the
// first stored (terra::apply_pass): after two passes the plastic sinkage is z1 2^alpha.
TEST(Drive, ASecondPassContinuesTheStoredGroundState) {
  test::TempDir dir;
  const fs::path world = test::make_ramp_world(dir / "flat.furrow", 0.0);
  const terra::SoilParams mud = *terra::find_soil("mud");
  drive_east(world, "wheel", mud, 20, 0.1, WheelModel::kEllipse);  // the SCM wheel cannot pull itself through this clay
  const auto first = stored_patches(world, 110, 300);
  const tracks::TrackPatch* p1 = patch_at(first, 110, 300);
  ASSERT_NE(p1, nullptr);
  EXPECT_EQ(p1->ground_passes, 1u);
  const double z1 = p1->ground_sinkage_m;
  drive_east(world, "wheel", mud, 20, 0.1, WheelModel::kEllipse);
  const auto second = stored_patches(world, 110, 300);
  const tracks::TrackPatch* deepest = nullptr;
  for (const auto& p : second) {
    double u = 0, v = 0;
    if (tracks::quad_uv(p.quad, {110, 300}, u, v) && (!deepest || p.ground_passes > deepest->ground_passes)) deepest = &p;
  }
  ASSERT_NE(deepest, nullptr);
  EXPECT_EQ(deepest->ground_passes, 2u);
  EXPECT_NEAR(deepest->ground_sinkage_m, z1 * std::pow(2.0, mud.multipass_alpha), 2e-4);
  EXPECT_GT(deepest->depth_m, p1->depth_m);
  EXPECT_TRUE(test::every_tracks_tile_exports(world));
}

// Hooks see each wheel of each vehicle at every step, with its load and soil: a rover's six
// wheels carry its weight, and the patches the hooks see laid are the trail's.
TEST(Drive, WheelHooksSeeEveryWheelEveryStep) {
  test::TempDir dir;
  const fs::path world = test::make_ramp_world(dir / "flat.furrow", 0.0);
  const terra::SoilParams sand = *terra::find_soil("sand");
  const DriveRun run = drive_east(world, "rover", sand, 10, 0.1, WheelModel::kEllipse);  // at its set speed
  auto spec = preset("rover");
  ASSERT_TRUE(spec);
  const std::size_t wheels = spec->wheels.size();
  ASSERT_EQ(run.contacts.size() % wheels, 0u);
  const std::size_t steps = run.contacts.size() / wheels;
  EXPECT_NEAR(static_cast<double>(steps), 10 / (2.0 * 0.01), 2);  // 10 m at 2 m/s in 0.01 s steps
  std::uint64_t laid = 0;
  for (std::size_t s = steps / 2; s < steps; ++s) {  // settled on its wheels
    double total = 0;
    for (std::size_t w = 0; w < wheels; ++w) {
      const WheelContact& c = run.contacts[s * wheels + w];
      EXPECT_EQ(c.wheel, w);
      EXPECT_EQ(run.soils[s * wheels + w], "sand");
      total += c.load_n;
    }
    EXPECT_NEAR(total, spec->mass_kg * kG, 1e-6 * spec->mass_kg * kG);
  }
  for (const auto& c : run.contacts) laid += c.laid_patch ? 1 : 0;
  EXPECT_EQ(laid, run.patches);
  EXPECT_GT(laid, 0u);
}

// The densest case for exports: passes that cross each other at the finest resolution (0.02 m)
// on a world of 4 m cells, where a tile spans 1024 m and 32-bit floats in its frame step by
// 61 um; every tile the drives wrote verifies and exports, as floats in the tile's frame and as
// doubles in the world.
TEST(Drive, CrossingPassesAtTheFinestResolutionExport) {
  test::TempDir dir;
  const fs::path world = test::make_ramp_world(dir / "coarse.furrow", 0.01, 4.0);
  const terra::SoilParams sand = *terra::find_soil("sand");
  drive_line(world, "wheel", sand, {700, 700}, {760, 700}, 40, 0.02);
  drive_line(world, "car", sand, {700, 698.5}, {760, 701.5}, 40, 0.02);
  drive_line(world, "rover", sand, {700, 701.2}, {760, 698.7}, 40, 0.02);
  tdb::VerifyOptions o;
  o.layers = &test::world_layers();
  auto v = tdb::verify_world(world, o);
  ASSERT_TRUE(v);
  EXPECT_TRUE(v->ok) << (v->errors.empty() ? "" : v->errors.front());
  std::size_t tiles = 0;
  EXPECT_TRUE(test::every_tracks_tile_exports(world, &tiles));
  EXPECT_GE(tiles, 1u);
}

// The rigid wheel over its contact arc (the default): the SCM wheel on sand rolls on at its 2 m/s
// with a little slip, and the first-pass sinkage its patches store is the arc's at that slip
// (terra::rigid_wheel_forces, through the vehicle's table).
TEST(Drive, ArcWheelLaysTheSinkageOfItsSlip) {
  test::TempDir dir;
  const fs::path world = test::make_ramp_world(dir / "flat.furrow", 0.0);
  const terra::SoilParams sand = *terra::find_soil("sand");
  const DriveRun run = drive_east(world, "wheel", sand, 30);
  EXPECT_EQ(run.last.stuck, StuckCause::kNone);
  EXPECT_NEAR(run.last.distance_m, 30, 0.05);
  EXPECT_NEAR(run.last.speed_mps, 2.0, 0.05);
  ASSERT_FALSE(run.contacts.empty());
  const double slip = run.contacts.back().slip;
  EXPECT_GT(slip, 0.05);  // the wheel must push: its resistance in sand is 1.3 kN
  EXPECT_LT(slip, 0.5);
  terra::RigidWheelQuery q;
  q.load_n = 500 * kG;
  q.slip = slip;
  auto f = terra::rigid_wheel_forces(sand, q);
  ASSERT_TRUE(f);
  EXPECT_NEAR(f->drawbar_pull_n, 0, 60);  // steady on level ground: the pull balances (within the table's step)
  const auto patches = stored_patches(world, 115, 300);
  const tracks::TrackPatch* p = patch_at(patches, 115, 300);
  ASSERT_NE(p, nullptr);
  EXPECT_NEAR(p->ground_virgin_sinkage_m, f->sinkage_m, 2e-3);
  EXPECT_GT(p->ground_virgin_sinkage_m, terra::bekker_closed_form_sinkage_m(sand, 500 * kG, 0.5, 0.4));
}

// Bekker's bulldozing resistance, asked for, is part of the drive's traction: the single wheel
// in dry sand (compaction 1.3 kN at 8.3 cm and 20 % slip; bulldozing 3.2 kN more) needs more than
// its Mohr-Coulomb limit (A c + W tan phi, 2.7 kN) and stops where it started, by traction.
TEST(Drive, BulldozingAskedForStopsTheWheelInDrySand) {
  test::TempDir dir;
  const fs::path world = test::make_ramp_world(dir / "flat.furrow", 0.0);
  const terra::SoilParams sand = *terra::find_soil("sand");
  terra::RigidWheelQuery q;
  q.load_n = 500 * kG;
  q.slip = terra::RigidWheelTable::kMaxSlip;
  q.bulldozing = true;
  auto f = terra::rigid_wheel_forces(sand, q);
  ASSERT_TRUE(f);
  EXPECT_LT(f->drawbar_pull_n, 0) << "even at the table's largest slip the wheel cannot pull";
  const DriveRun run = drive_line(world, "wheel", sand, {100, 300}, {140, 300}, 30, 0.1, WheelModel::kArc, true);
  EXPECT_EQ(run.last.stuck, StuckCause::kTraction);
  EXPECT_LT(run.last.distance_m, 2);
  ASSERT_FALSE(run.contacts.empty());
  EXPECT_GT(run.contacts.back().slip, 0.9);
}

// Aired down, the car's tyres flatten in dry sand: shallower ruts (the sinkage where the sand's
// pressure is the tyre's, z0 = (p_g / (k_c / b + k_phi))^(1/n)) and less slip for the same speed.
TEST(Drive, TyresAiredDownLeaveShallowerRutsInSand) {
  const terra::SoilParams sand = *terra::find_soil("sand");
  auto deepest_and_slip = [&](double pressure_pa) {
    test::TempDir dir;
    const fs::path world = test::make_ramp_world(dir / "flat.furrow", 0.0);
    const DriveRun run = drive_line(world, "car", sand, {100, 300}, {140, 300}, 25, 0.1, WheelModel::kArc, false, pressure_pa);
    EXPECT_EQ(run.last.stuck, StuckCause::kNone) << pressure_pa;
    double deepest = 0;
    for (const auto& p : stored_patches(world, 115, 300)) deepest = std::max(deepest, p.ground_virgin_sinkage_m);
    return std::make_pair(deepest, run.contacts.empty() ? 1.0 : run.contacts.back().slip);
  };
  const auto [z_road, slip_road] = deepest_and_slip(250e3);  // the preset's road pressure: round in sand
  const auto [z_sand, slip_sand] = deepest_and_slip(60e3);
  const double k_b = sand.k_c_n / 0.21 + sand.k_phi_n;
  EXPECT_NEAR(z_sand, std::pow(60e3 / k_b, 1 / sand.n), 2e-3);
  EXPECT_LT(z_sand, 0.75 * z_road);
  EXPECT_LT(slip_sand, slip_road);
}

// Vehicles the ground cannot carry or pull on stop, say why, and leave their last ruts as deep
// as the layer allows; the others drive on; water deeper than the wading depth stops them at its
// edge. None of it is an error.
TEST(Drive, VehiclesTheGroundStopsComeToRestAndSayWhy) {
  test::TempDir dir;
  const fs::path flat = test::make_ramp_world(dir / "flat.furrow", 0.0);
  const terra::SoilParams snow = *terra::find_soil("snow");
  // A car in 0.3 m of snow over frozen ground sinks to the base: deeper than its 0.15 m clearance.
  const DriveRun car = drive_east(flat, "car", snow, 30);
  EXPECT_EQ(car.last.stuck, StuckCause::kHighCentred);
  EXPECT_LT(car.last.distance_m, 30);
  EXPECT_EQ(car.last.speed_mps, 0);
  double deepest = 0;
  for (const auto& p : stored_patches(flat, 100, 300)) deepest = std::max(deepest, p.depth_m);
  EXPECT_NEAR(deepest, snow.layer_depth_m, 0.02) << "the stuck car's ruts reach the frozen ground";
  // The 6 x 6 truck on the same snow rides on the base and drives on.
  test::TempDir dir2;
  const DriveRun truck = drive_east(test::make_ramp_world(dir2 / "flat.furrow", 0.0), "truck", snow, 30);
  EXPECT_EQ(truck.last.stuck, StuckCause::kNone);
  EXPECT_NEAR(truck.last.distance_m, 30, 0.05);
  // Into the sea: the ground falls 0.2 m per metre below sea level at x = 250 m; the truck wades
  // to 0.8 m and stops where the water gets deeper.
  test::TempDir dir3;
  const fs::path shore = test::make_ramp_world(dir3 / "shore.furrow", -0.2);
  const DriveRun wet = drive_line(shore, "truck", *terra::find_soil("grass"), {200, 300}, {300, 300}, 90);
  EXPECT_EQ(wet.last.stuck, StuckCause::kWater);
  EXPECT_GT(wet.last.position.x, 245);
  EXPECT_LT(wet.last.position.x, 262);
  for (const auto& w : wet.last.wheels) EXPECT_LE(-w.ground_m, 0.8 + 1e-9) << "a wheel stands in water deeper than it wades";
}

TEST(Drive, RefusesWhatItCannotDrive) {
  test::TempDir dir;
  const fs::path world = test::make_ramp_world(dir / "flat.furrow", 0.0);
  auto db = tdb::TerrainDb::open(world, tdb::OpenMode::kReadWrite);
  auto pager = stream::Pager::open(world);
  ASSERT_TRUE(db && pager);
  auto route = Route::polyline({{100, 300}, {200, 300}});
  ASSERT_TRUE(route);
  auto make = [&](DriveWorld w, DriveConfig c) {
    std::vector<Vehicle> vs;
    vs.emplace_back(*preset("car"), *route, 2.0);
    return Drive::create(std::move(w), c, std::move(vs));
  };
  const DriveWorld ok{&*db, pager->get(), nullptr, *terra::find_soil("sand"), {}};
  EXPECT_TRUE(make(ok, {}));
  // No soil given: the world's soil map, through the pager's soil layer.
  EXPECT_TRUE(make({&*db, pager->get(), nullptr, std::nullopt, {}}, {}));
  EXPECT_TRUE((*pager)->pages(tdb::Layer::kSoil));
  DriveConfig bad;
  bad.dt_s = 0;
  EXPECT_FALSE(make(ok, bad));
  bad = {};
  bad.trail.resolution_m = 0.001;
  EXPECT_FALSE(make(ok, bad));
  EXPECT_FALSE(Drive::create(ok, {}, {}));  // no vehicle
}

}  // namespace
}  // namespace furrow::veh

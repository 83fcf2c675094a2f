// vehicles: presets, routes, and the fixed-step simulation on a paged world of known slope.

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>

#include "furrow/terrain_db/pyramid.h"
#include "furrow/terrain_db/verify.h"
#include "furrow/tracks/track_tile.h"
#include "furrow/vehicles/trail.h"
#include "furrow/vehicles/vehicle.h"
#include "test_support.h"

namespace furrow::veh {
namespace {

namespace fs = std::filesystem;
constexpr double kG = 9.81;
constexpr double kSlope = 0.1;  // the test world rises 10 cm per metre toward the east

// A 513 x 513 world at 1 m of height 0.1 x + 50 [m].
fs::path make_ramp(const test::TempDir& dir) {
  tdb::WorldMeta m;
  m.width = m.height = 513;
  m.levels = tdb::count_levels(513, 513, 256);
  m.source = "ramp";
  const fs::path p = dir / "ramp.furrow";
  auto db = tdb::TerrainDb::create(p, m);
  EXPECT_TRUE(db);
  const tdb::LevelGrid g = db->grid(0);
  std::vector<tdb::TileWrite> writes;
  for (std::uint32_t ty = 0; ty < g.tiles_y; ++ty)
    for (std::uint32_t tx = 0; tx < g.tiles_x; ++tx) {
      const std::uint32_t w = g.tile_width(tx), h = g.tile_height(ty);
      std::vector<std::int32_t> q(std::size_t{w} * h);
      for (std::uint32_t j = 0; j < h; ++j)
        for (std::uint32_t i = 0; i < w; ++i) q[std::size_t{j} * w + i] = static_cast<std::int32_t>(std::lround((kSlope * (g.tile_first(tx) + i) + 50) / 0.01));
      writes.push_back(*tdb::make_height_write(db->meta(), {0, tx, ty}, q, w, h));
    }
  EXPECT_TRUE(db->write_tiles(writes));
  EXPECT_TRUE(tdb::build_pyramid(*db));
  EXPECT_TRUE(db->set_complete(true));
  return p;
}

// Steps until the pager has the finest tiles under the vehicle.
void run(Vehicle& v, stream::Pager& pager, const terra::SoilParams& soil, int steps, double dt) {
  Ground g{&pager, soil, {}};
  for (int k = 0; k < steps; ++k) {
    const stream::VehicleRequest r = v.request();
    pager.update({}, {&r, 1});
    pager.drain();
    pager.update({}, {&r, 1});
    ASSERT_TRUE(v.step(dt, g));
  }
}

TEST(Vehicles, Presets) {
  for (const char* name : {"car", "truck", "rover"}) {
    auto v = preset(name);
    ASSERT_TRUE(v) << name;
    EXPECT_GT(v->mass_kg, 0);
  }
  EXPECT_EQ(preset("rover")->wheels.size(), 6u);
  EXPECT_EQ(preset("truck")->wheels.size(), 6u);
  EXPECT_FALSE(preset("hovercraft"));
}

TEST(Routes, PolylineLoopAndFile) {
  auto r = Route::polyline({{0, 0}, {30, 0}, {30, 40}});
  ASSERT_TRUE(r);
  EXPECT_DOUBLE_EQ(r->length_m(), 70);
  Point p, h;
  r->at(45, p, h);
  EXPECT_NEAR(p.x, 30, 1e-12);
  EXPECT_NEAR(p.y, 15, 1e-12);
  EXPECT_NEAR(h.y, 1, 1e-12);
  auto loop = Route::polyline({{0, 0}, {10, 0}, {10, 10}, {0, 10}}, true);
  ASSERT_TRUE(loop);
  EXPECT_DOUBLE_EQ(loop->length_m(), 40);
  loop->at(41, p, h);
  EXPECT_NEAR(p.x, 1, 1e-12);  // wrapped
  EXPECT_FALSE(Route::polyline({{0, 0}}));
  EXPECT_FALSE(Route::polyline({{0, 0}, {0, 0}}));
  EXPECT_FALSE(Route::polyline({{0, 0}, {NAN, 1}}));
  test::TempDir dir;
  std::ofstream(dir / "route.txt") << "# a square\n0 0\n20 0\n20 20\nloop\n";
  auto f = Route::from_file(dir / "route.txt");
  ASSERT_TRUE(f) << f.error().message;
  EXPECT_TRUE(f->loop());
  EXPECT_NEAR(f->length_m(), 40 + std::hypot(20, 20), 1e-9);
  std::ofstream(dir / "bad.txt") << "0 0\nnorth 5\n";
  auto bad = Route::from_file(dir / "bad.txt");
  ASSERT_FALSE(bad);
  EXPECT_NE(bad.error().message.find(":2:"), std::string::npos);
  EXPECT_FALSE(Route::from_file(dir / "missing.txt"));
}

TEST(Routes, RandomWalkStaysOnLandAndIsDeterministic) {
  auto land = [](double x, double) { return x < 400; };  // the sea east of x = 400
  auto a = Route::random_walk({200, 200}, 3000, 7, 1000, 1000, land);
  auto b = Route::random_walk({200, 200}, 3000, 7, 1000, 1000, land);
  ASSERT_TRUE(a && b);
  EXPECT_GE(a->length_m(), 3000);
  for (double s = 0; s < a->length_m(); s += 2.5) {
    Point p, h, q, hq;
    a->at(s, p, h);
    b->at(s, q, hq);
    ASSERT_LT(p.x, 400) << s;
    ASSERT_GE(p.y, 0);
    ASSERT_LE(p.y, 1000);
    ASSERT_DOUBLE_EQ(p.x, q.x);
  }
  EXPECT_FALSE(Route::random_walk({700, 200}, 100, 7, 1000, 1000, land));  // starts at sea
}

TEST(Simulation, SitsOnItsWheelsAndRidesLowerInSofterSoil) {
  test::TempDir dir;
  const fs::path world = make_ramp(dir);
  auto pager = stream::Pager::open(world);
  ASSERT_TRUE(pager);
  double z_grass = 0, z_sand = 0;
  for (const char* soil : {"grass", "sand"}) {
    Vehicle car(*preset("car"), *Route::polyline({{250, 100}, {250, 400}}), 5.0);  // north, across the slope
    run(car, **pager, *terra::seed_soil(soil), 20, 0.1);
    const VehicleState& s = car.state();
    double load = 0;
    for (const auto& w : s.wheels) {
      load += w.load_n;
      EXPECT_GT(w.sinkage_m, 0);
    }
    EXPECT_NEAR(load, 1500 * kG * std::cos(s.pitch_rad) * std::cos(s.roll_rad), 1e-6 * load);
    // Driving north on ground rising east: the right (east) side is higher: roll negative.
    EXPECT_NEAR(s.roll_rad, -std::atan(kSlope), 2e-3);
    EXPECT_NEAR(s.pitch_rad, 0, 2e-3);
    (std::string(soil) == "grass" ? z_grass : z_sand) = s.z_m;
  }
  EXPECT_LT(z_sand, z_grass);  // sand lets it sink deeper
}

TEST(Simulation, PitchesUphillAndShiftsLoadToTheRear) {
  test::TempDir dir;
  const fs::path world = make_ramp(dir);
  auto pager = stream::Pager::open(world);
  ASSERT_TRUE(pager);
  Vehicle truck(*preset("truck"), *Route::polyline({{100, 250}, {450, 250}}), 8.0);  // east, uphill
  run(truck, **pager, *terra::seed_soil("grass"), 10, 0.1);
  const VehicleState& s = truck.state();
  EXPECT_NEAR(s.pitch_rad, std::atan(kSlope), 2e-3);
  EXPECT_GT(s.wheels.back().load_n, s.wheels.front().load_n);  // rear axle carries more uphill
}

TEST(Simulation, FixedStepsGiveTheSameStateWhateverTheStepCount) {
  test::TempDir dir;
  const fs::path world = make_ramp(dir);
  auto pager = stream::Pager::open(world);
  ASSERT_TRUE(pager);
  const auto soil = *terra::seed_soil("mud");
  Vehicle a(*preset("rover"), *Route::polyline({{100, 100}, {300, 300}}), 2.0);
  Vehicle b(*preset("rover"), *Route::polyline({{100, 100}, {300, 300}}), 2.0);
  run(a, **pager, soil, 10, 0.2);
  run(b, **pager, soil, 40, 0.05);
  EXPECT_NEAR(a.state().distance_m, 4.0, 1e-12);
  EXPECT_NEAR(a.state().distance_m, b.state().distance_m, 1e-12);
  EXPECT_NEAR(a.state().z_m, b.state().z_m, 1e-9);
  EXPECT_NEAR(a.state().pitch_rad, b.state().pitch_rad, 1e-9);
}

}  // namespace
}  // namespace furrow::veh

namespace furrow::veh {
namespace {

// The trail writer: patches laid are seen by displacement_at (wheels ride in them), written to
// the tracks layer, and seen again by a new writer reading the tile back; the tile verifies.
TEST(Trail, LaidPatchesAreRutsNowAndAfterReopening) {
  test::TempDir dir;
  const fs::path world = make_ramp(dir);
  double before = 0;
  {
    auto db = tdb::TerrainDb::open(world, tdb::OpenMode::kReadWrite);
    ASSERT_TRUE(db);
    TrailWriter trail(*db, {});
    std::array<Point, 2> back{Point{100, 200.5}, Point{100, 199.5}};
    for (int k = 1; k <= 20; ++k) {
      const std::array<Point, 2> front{Point{100 + 0.5 * k, 200.5}, Point{100 + 0.5 * k, 199.5}};
      ASSERT_TRUE(trail.lay(wheel_patch(back, front, 0.05, 0.01, 0.2, 0.5 * k)));
      back = front;
    }
    before = trail.displacement_at(105.1, 200.0);
    EXPECT_LT(before, -0.03);
    EXPECT_GT(before, -0.051);
    EXPECT_EQ(trail.displacement_at(105.1, 203.0), 0.0);
    EXPECT_TRUE(trail.flush_all());
    EXPECT_EQ(trail.stats().tiles_written, 1u);
    EXPECT_EQ(trail.stats().write_failures, 0u);
  }
  auto db = tdb::TerrainDb::open(world, tdb::OpenMode::kReadWrite);
  ASSERT_TRUE(db);
  TrailWriter again(*db, {});
  EXPECT_NEAR(again.displacement_at(105.1, 200.0), before, 1e-4);  // patches are stored to 0.1 mm
  EXPECT_EQ(again.stats().tiles_revisited, 1u);
  tdb::VerifyOptions o;
  o.tracks = tracks::track_layer_checker();
  auto v = tdb::verify_world(world, o);
  ASSERT_TRUE(v);
  EXPECT_TRUE(v->ok) << (v->errors.empty() ? "" : v->errors.front());
}

}  // namespace
}  // namespace furrow::veh

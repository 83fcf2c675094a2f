// vehicles: presets, routes, and the fixed-step simulation on a paged world of known slope.

#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <thread>

#include "furrow/streaming/layer_loaders.h"
#include "furrow/terrain_db/pyramid.h"
#include "furrow/terrain_db/verify.h"
#include "furrow/tracks/track_tile.h"
#include "furrow/vehicles/trail.h"
#include "furrow/vehicles/vehicle.h"
#include "layers_support.h"
#include "ramp_world.h"
#include "test_support.h"

namespace furrow::veh {
namespace {

namespace fs = std::filesystem;
using test::kG;
constexpr double kSlope = 0.1;  // the test world rises 10 cm per metre toward the east

fs::path make_ramp(const test::TempDir& dir) { return test::make_ramp_world(dir / "ramp.furrow", kSlope); }

// Steps on the ground, each step once the pager has the finest tiles under the vehicle.
void run(Vehicle& v, const Ground& g, int steps, double dt) {
  for (int k = 0; k < steps; ++k) {
    const stream::VehicleRequest r = v.request();
    g.pager->update({}, {&r, 1});
    g.pager->drain();
    g.pager->update({}, {&r, 1});
    ASSERT_TRUE(v.step(dt, g));
  }
}
// The body's kinematics at a set speed: the seed's contact ellipse (WheelModel::kEllipse), whose
// sinkage and speed do not depend on the step; the traction model has tests of its own.
void run(Vehicle& v, stream::Pager& pager, const terra::SoilParams& soil, int steps, double dt) {
  Ground g{&pager, soil, nullptr, {}};
  g.wheel_model = WheelModel::kEllipse;
  run(v, g, steps, dt);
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


// A 10 m rut, 5 cm deep and 1 m wide with 1 cm rims, east from (100, 200), in 0.5 m patches
// (or from (100 + shift, y), `depth` deep).
void lay_straight_rut(TrailWriter& trail, double y = 200, double shift = 0, double depth = 0.05) {
  const double x0 = 100 + shift;
  std::array<Point, 2> back{Point{x0, y + 0.5}, Point{x0, y - 0.5}};
  for (int k = 1; k <= 20; ++k) {
    const std::array<Point, 2> front{Point{x0 + 0.5 * k, y + 0.5}, Point{x0 + 0.5 * k, y - 0.5}};
    ASSERT_TRUE(trail.lay(wheel_patch(back, front, depth, 0.01, 0.2, 0.5 * k)));
    back = front;
  }
}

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
    lay_straight_rut(trail);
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
  o.layers = &test::world_layers();
  auto v = tdb::verify_world(world, o);
  ASSERT_TRUE(v);
  EXPECT_TRUE(v->ok) << (v->errors.empty() ? "" : v->errors.front());
}

// A tile the vehicles leave is stitched on a thread of its own (TrailOptions::build_threads)
// and committed later; a wheel back on it first waits for that write and reads the tile as
// written (a probe, then a lay, each on a tile still building). Every tracks and relief
// tile, the hashes and the counts are those of a writer that stitches at once.
TEST(Trail, TilesStitchedBesideTheDriveAreThoseWrittenAtOnce) {
  test::TempDir dir;
  const fs::path beside = make_ramp(dir), at_once = dir / "at_once.furrow";
  fs::copy_file(beside, at_once);
  struct Run {
    TrailStats stats;
    double probed_m = 0;
    std::map<std::string, std::vector<std::uint8_t>> blobs;  // "layer level/x/y" -> blob
  };
  auto lay_and_leave = [](const fs::path& world, bool background) {
    Run out;
    auto db = tdb::TerrainDb::open(world, tdb::OpenMode::kReadWrite);
    EXPECT_TRUE(db);
    if (!db) return out;
    TrailOptions o;
    o.build_threads = background ? 1 : 0;
    std::vector<std::string> committed;
    TrailWriter trail(*db, o, [&committed](const std::vector<std::string>& tiles) { committed.insert(committed.end(), tiles.begin(), tiles.end()); });
    const std::vector<Point> far{{5000, 5000}};
    lay_straight_rut(trail);
    EXPECT_TRUE(trail.settle(far));
    // Beside the drive the tile is not stored yet (committed commit_after_settles later), at once it is.
    EXPECT_EQ(static_cast<bool>(db->read_blob(tdb::Layer::kTracks, {0, 0, 0})), !background);
    EXPECT_EQ(committed.size(), background ? 0u : 1u);
    out.probed_m = trail.displacement_at(105.1, 200.0);  // waits for the write, reads the tile back
    EXPECT_EQ(committed.size(), 1u);
    lay_straight_rut(trail, 203);
    EXPECT_TRUE(trail.settle(far));
    lay_straight_rut(trail, 206);  // a lay on the tile still building: waits, reads it back
    EXPECT_TRUE(trail.flush_all()) << trail.last_error();
    EXPECT_EQ(committed.size(), 3u);
    out.stats = trail.stats();
    for (tdb::Layer layer : {tdb::Layer::kTracks, tdb::Layer::kRelief})
      EXPECT_TRUE(db->for_each_tile(layer, std::nullopt, [&](const tdb::TileInfo& info) -> Status {
        auto blob = db->read_blob(layer, info.id);
        if (!blob) return std::move(blob).error();
        out.blobs[std::string(tdb::to_string(layer)) + " " + info.id.to_string()] = std::move(*blob);
        return Status::Ok();
      }));
    return out;
  };
  const Run a = lay_and_leave(at_once, false), b = lay_and_leave(beside, true);
  EXPECT_EQ(a.stats.background_writes, 0u);
  EXPECT_EQ(b.stats.background_writes, 2u);  // the last write, at the end, is at once
  EXPECT_LT(a.probed_m, -0.03);
  EXPECT_EQ(b.probed_m, a.probed_m);
  for (const Run* r : {&a, &b}) {
    EXPECT_EQ(r->stats.tiles_written, 3u);
    EXPECT_EQ(r->stats.tiles_revisited, 2u);
    EXPECT_EQ(r->stats.revisit_mismatches, 0u);
    EXPECT_EQ(r->stats.write_failures, 0u);
  }
  EXPECT_EQ(b.stats.hashes, a.stats.hashes);
  EXPECT_EQ(b.stats.relief_writes, a.stats.relief_writes);
  EXPECT_GT(a.blobs.size(), 2u);  // the tracks tile and relief tiles of several levels
  EXPECT_TRUE(b.blobs == a.blobs);
  tdb::VerifyOptions v;
  v.layers = &test::world_layers();
  auto verified = tdb::verify_world(beside, v);
  ASSERT_TRUE(verified);
  EXPECT_TRUE(verified->ok) << (verified->errors.empty() ? "" : verified->errors.front());
}

// A write beside the drive is committed at the commit_after_settles-th settle after its tile
// was left, with nothing else asking for it, however soon its build is done (here long before):
// the commits fall on the same steps on any machine. The tile is the one written at once.
TEST(Trail, ABackgroundWriteIsCommittedAtItsScheduledSettle) {
  test::TempDir dir;
  const fs::path beside = make_ramp(dir), at_once = dir / "at_once.furrow";
  fs::copy_file(beside, at_once);
  const std::vector<Point> far{{5000, 5000}};
  std::vector<std::uint8_t> want;
  {
    auto db = tdb::TerrainDb::open(at_once, tdb::OpenMode::kReadWrite);
    ASSERT_TRUE(db);
    TrailOptions o;
    o.build_threads = 0;
    TrailWriter trail(*db, o);
    lay_straight_rut(trail);
    ASSERT_TRUE(trail.settle(far));
    auto blob = db->read_blob(tdb::Layer::kTracks, {0, 0, 0});
    ASSERT_TRUE(blob);
    want = std::move(*blob);
  }
  auto db = tdb::TerrainDb::open(beside, tdb::OpenMode::kReadWrite);
  ASSERT_TRUE(db);
  TrailOptions o;
  o.build_threads = 2;
  o.commit_after_settles = 4;
  std::vector<std::size_t> committed_at;  // the settles after the leaving one at which a commit came
  std::size_t settles_after = 0;
  TrailWriter trail(*db, o, [&](const std::vector<std::string>&) { committed_at.push_back(settles_after); });
  lay_straight_rut(trail);
  ASSERT_TRUE(trail.settle(far));  // left: building beside
  for (settles_after = 1; settles_after <= 6; ++settles_after) {
    if (settles_after == 2) std::this_thread::sleep_for(std::chrono::milliseconds(300));  // the build is long done
    ASSERT_TRUE(trail.settle(far));
    EXPECT_EQ(static_cast<bool>(db->read_blob(tdb::Layer::kTracks, {0, 0, 0})), settles_after >= 4) << settles_after;
  }
  EXPECT_EQ(committed_at, std::vector<std::size_t>{4});
  EXPECT_EQ(trail.stats().background_writes, 1u);
  auto blob = db->read_blob(tdb::Layer::kTracks, {0, 0, 0});
  ASSERT_TRUE(blob);
  EXPECT_TRUE(*blob == want);
}

// A write whose commit fails (here: the stored relief tile its ruts deepen is damaged) fails
// beside the drive as at once, naming the tile, and nothing of it is stored: the tracks tile
// stays as committed before. Beside the drive every later write returns that error, as the
// drive that wrote at once would have stopped there, and so does write_status after a probe
// (which has no error channel) met the failure.
TEST(Trail, AFailedBackgroundCommitFailsEveryLaterWrite) {
  for (const bool background : {false, true}) {
    SCOPED_TRACE(background ? "beside the drive" : "at once");
    test::TempDir dir;
    const fs::path world = make_ramp(dir);
    auto db = tdb::TerrainDb::open(world, tdb::OpenMode::kReadWrite);
    ASSERT_TRUE(db);
    TrailOptions o;
    o.build_threads = background ? 2 : 0;
    std::size_t commits = 0;
    TrailWriter trail(*db, o, [&](const std::vector<std::string>&) { ++commits; });
    const std::vector<Point> far{{5000, 5000}};
    lay_straight_rut(trail);
    ASSERT_TRUE(trail.settle(far));
    ASSERT_TRUE(trail.finish_writes());
    ASSERT_EQ(commits, 1u);
    auto first = db->read_blob(tdb::Layer::kTracks, {0, 0, 0});
    ASSERT_TRUE(first);
    {
      auto blob = db->read_blob(tdb::Layer::kRelief, {1, 0, 0});
      ASSERT_TRUE(blob);
      (*blob)[blob->size() - 3] ^= 0x21;
      const tdb::TileWrite w{tdb::Layer::kRelief, {1, 0, 0}, tdb::TileKind::kTerrain, 0, 0, *blob, {}};
      ASSERT_TRUE(db->write_tiles({&w, 1}));
    }
    lay_straight_rut(trail, 203);
    Status st = trail.settle(far);
    if (background) {
      ASSERT_TRUE(st);  // left and building: its commit comes later
      EXPECT_EQ(trail.stats().tiles_written, 1u);
      EXPECT_TRUE(trail.write_status());
      // A wheel's probe there commits the write first; that fails, and the probe, which has no
      // error to return, sees no rut: write_status (which the drive's step returns) has it.
      EXPECT_EQ(trail.displacement_at(105.1, 203.0), 0.0);
      st = trail.write_status();
    }
    ASSERT_FALSE(st);
    EXPECT_NE(st.error().message.find("relief tile 1/0/0"), std::string::npos) << st.error().message;
    EXPECT_EQ(commits, 1u);
    EXPECT_EQ(trail.stats().tiles_written, 1u);
    auto stored = db->read_blob(tdb::Layer::kTracks, {0, 0, 0});
    ASSERT_TRUE(stored);
    EXPECT_TRUE(*stored == *first);
    if (background) {
      const std::array<Point, 2> back{Point{100, 206.5}, Point{100, 205.5}}, front{Point{100.5, 206.5}, Point{100.5, 205.5}};
      for (const Status& later : {trail.lay(wheel_patch(back, front, 0.05, 0.01, 0.2, 0.5)), trail.settle(far), trail.finish_writes(), trail.flush_all()}) {
        ASSERT_FALSE(later);
        EXPECT_EQ(later.error().message, st.error().message);
      }
      EXPECT_EQ(commits, 1u);
    }
  }
}

// A tile written again counts what it leaves out once, as built last: a rut and its near copy
// (half a millimetre aside, 0.3 mm shallower), written; another rut in the same tile, written
// again. The copies are stored, set aside (the tile is its whole patch set), and counted once.
TEST(Trail, LeftOutPatchesCountOnceWhenATileIsWrittenAgain) {
  test::TempDir dir;
  const fs::path world = make_ramp(dir);
  auto db = tdb::TerrainDb::open(world, tdb::OpenMode::kReadWrite);
  ASSERT_TRUE(db);
  TrailWriter trail(*db, {});
  lay_straight_rut(trail);
  lay_straight_rut(trail, 200, 5e-4, 0.0497);
  ASSERT_TRUE(trail.flush_all()) << trail.last_error();
  EXPECT_EQ(trail.stats().patches_near_copies, 20u);
  lay_straight_rut(trail, 210);
  ASSERT_TRUE(trail.flush_all()) << trail.last_error();
  EXPECT_EQ(trail.stats().tiles_written, 2u);
  EXPECT_EQ(trail.stats().patches_near_copies, 20u);
  EXPECT_EQ(trail.stats().write_failures, 0u);
  auto blob = db->read_blob(tdb::Layer::kTracks, {0, 0, 0});
  ASSERT_TRUE(blob);
  auto tile = tracks::decode_track_tile(*blob);
  ASSERT_TRUE(tile);
  EXPECT_EQ(tile->patches.size(), 40u);
  EXPECT_EQ(tile->set_aside.size(), 20u);
}

// What the tracks do to each level's samples (export --with-tracks burns these in), and to the
// surface at a point (furrow height): the rut's
// depth at the level-0 grid points under it, the deepest of the nearest fine points at level 1,
// nothing away from the rut, and an error for a level the world lacks.
TEST(Trail, LevelDisplacementsAreTheRutAtEveryLevel) {
  test::TempDir dir;
  const fs::path world = make_ramp(dir);
  {
    auto db = tdb::TerrainDb::open(world, tdb::OpenMode::kReadWrite);
    ASSERT_TRUE(db);
    TrailWriter trail(*db, {});
    lay_straight_rut(trail);
    ASSERT_TRUE(trail.flush_all());
  }
  auto db = tdb::TerrainDb::open(world);
  ASSERT_TRUE(db);
  auto at = [](const std::map<tdb::TileId, std::vector<tracks::SampleDisplacement>>& m, tdb::TileId id, std::uint32_t i, std::uint32_t j) {
    auto it = m.find(id);
    if (it == m.end()) return 0.0;
    for (const auto& s : it->second)
      if (s.i == i && s.j == j) return s.displacement_m;
    return 0.0;
  };
  auto l0 = tracks::level_displacements(*db, 0);
  ASSERT_TRUE(l0) << l0.error().message;
  EXPECT_NEAR(at(*l0, {0, 0, 0}, 105, 200), -0.05, 2e-3);  // the rut's floor
  EXPECT_EQ(at(*l0, {0, 0, 0}, 105, 203), 0.0);            // beside it
  auto l1 = tracks::level_displacements(*db, 1);
  ASSERT_TRUE(l1) << l1.error().message;
  EXPECT_NEAR(at(*l1, {1, 0, 0}, 52, 100), -0.05, 2e-3);   // level-1 sample (52, 100) is level-0 (104, 200)
  for (const auto& [id, samples] : *l1)
    for (const auto& s : samples) EXPECT_LE(s.displacement_m, 0.0106) << id.to_string() << " " << s.i << "," << s.j;  // no more than a rim
  EXPECT_FALSE(tracks::level_displacements(*db, 9));
  // The surface `furrow height` reports: the rut's floor on it, the terrain beside it.
  auto on = tracks::surface_height(*db, 105, 200);
  ASSERT_TRUE(on) << on.error().message;
  EXPECT_TRUE(on->on_tracks);
  EXPECT_NEAR(on->terrain_height_m, kSlope * 105 + 50, 0.01);
  EXPECT_NEAR(on->height_m, on->terrain_height_m - 0.05, 2e-3);
  auto off = tracks::surface_height(*db, 105, 230);  // the same tile, away from the rut
  ASSERT_TRUE(off);
  EXPECT_NEAR(off->height_m, off->terrain_height_m, 1e-4);
  auto other = tracks::surface_height(*db, 400, 400);  // a tile without tracks
  ASSERT_TRUE(other);
  EXPECT_FALSE(other->on_tracks);
  EXPECT_EQ(other->height_m, other->terrain_height_m);
}

// A vehicle rides lower in ruts already there: the same car over the same ground, once on the
// bare terrain and once along two ruts laid under its wheel lines, sits lower by about the
// ruts' depth, and a rut under one side only rolls it toward that side.
TEST(Simulation, RidesLowerInRutsAndRollsIntoOne) {
  test::TempDir dir;
  const fs::path world = make_ramp(dir);
  auto pager = stream::Pager::open(world);
  ASSERT_TRUE(pager);
  auto db = tdb::TerrainDb::open(world, tdb::OpenMode::kReadWrite);
  ASSERT_TRUE(db);
  // Grass: the car sinks 4 cm, so that the ruts and its sinkage stay within its 15 cm clearance.
  const auto soil = *terra::seed_soil("grass");
  constexpr double kDepth = 0.06;
  const double track = preset("car")->wheels.front().y_m;  // half the track width (left wheels at +y)
  // The car drives north along x = 250: its left wheels run at x = 250 - track.
  auto lay_rut = [&](TrailWriter& trail, double x) {
    std::array<Point, 2> back{Point{x - 0.2, 100}, Point{x + 0.2, 100}};
    for (int k = 1; k <= 200; ++k) {
      const std::array<Point, 2> front{Point{x - 0.2, 100 + 0.5 * k}, Point{x + 0.2, 100 + 0.5 * k}};
      // back-left, back-right, front-right, front-left for travel north: left is west.
      ASSERT_TRUE(trail.lay(wheel_patch({back[0], back[1]}, {front[0], front[1]}, kDepth, 0.0, 0.05, 0.5 * k)));
      back = front;
    }
  };
  auto ride = [&](TrailWriter* trail) {
    Vehicle car(*preset("car"), *Route::polyline({{250, 110}, {250, 190}}), 5.0);
    Ground g{&**pager, soil, nullptr, {}};
    if (trail) g.surface_offset = [trail](double x, double y) { return trail->displacement_at(x, y); };
    run(car, g, 30, 0.1);
    return car.state();
  };
  const VehicleState bare = ride(nullptr);
  TrailWriter both(*db, {});
  lay_rut(both, 250 - track);
  lay_rut(both, 250 + track);
  const VehicleState in_ruts = ride(&both);
  EXPECT_EQ(in_ruts.stuck, StuckCause::kNone);
  EXPECT_NEAR(bare.z_m - in_ruts.z_m, kDepth, 0.01 * kDepth + 1e-3);
  EXPECT_NEAR(in_ruts.roll_rad, bare.roll_rad, 1e-4);
  TrailWriter left_only(*db, {});
  lay_rut(left_only, 250 - track);
  const VehicleState one = ride(&left_only);
  // Left side lower: rolls left-down (negative roll) by about atan(depth / track width).
  EXPECT_NEAR(one.roll_rad - bare.roll_rad, -std::atan(kDepth / (2 * track)), 2e-3);
}

// The wheels feel the soil map (its own tests: test_soil_map.cpp): the same truck sinks deeper in
// the sand tile than on the world's default grass.
TEST(SoilMap, TheWheelsFeelTheSoilUnderEach) {
  test::TempDir dir;
  const fs::path world = make_ramp(dir);  // height 0.1 x + 50
  {
    auto db = tdb::TerrainDb::open(world, tdb::OpenMode::kReadWrite);
    ASSERT_TRUE(db);
    std::vector<tdb::TileWrite> w{{tdb::Layer::kSoil, {0, 0, 0}, tdb::TileKind::kTerrain, 0, 0,
                                   *tdb::encode_soil_tile(terra::uniform_soil_tile(256, 256, "sand")), {}}};
    ASSERT_TRUE(db->write_tiles(w));
    ASSERT_TRUE(db->set_meta_value("default_soil", "grass"));
  }
  auto db = tdb::TerrainDb::open(world);
  ASSERT_TRUE(db);
  auto map = terra::SoilMap::open(*db, 2);
  ASSERT_TRUE(map) << map.error().message;
  auto pager = stream::Pager::open(world);
  ASSERT_TRUE(pager);
  auto sinkage_at = [&](double x) {
    Vehicle truck(*preset("truck"), *Route::polyline({{x, 20}, {x, 200}}), 5.0);
    run(truck, Ground{&**pager, *terra::seed_soil("mud"), &*map, {}}, 10, 0.1);
    EXPECT_NE(truck.state().wheels.front().soil, nullptr);
    return std::make_pair(truck.state().wheels.front().sinkage_m, truck.state().wheels.front().soil->name);
  };
  const auto [z_sand, sand] = sinkage_at(30);
  const auto [z_grass, grass] = sinkage_at(300);
  EXPECT_EQ(sand, "sand");
  EXPECT_EQ(grass, "grass");
  EXPECT_GT(z_sand, z_grass);
}

// The relief layer: writing a tile's tracks writes, in the same transaction, the relief of every
// pyramid level under the ruts (the deepest rut in each sample's footprint); a pager asked for
// track relief lowers its heights by it (and refuses edits); a damaged relief tile fails that
// tile's load and verify names it.
TEST(Trail, ReliefReachesEveryLevelAndThePagerShowsIt) {
  test::TempDir dir;
  const fs::path world = make_ramp(dir);
  constexpr double kDepth = 0.08;
  {
    auto db = tdb::TerrainDb::open(world, tdb::OpenMode::kReadWrite);
    ASSERT_TRUE(db);
    TrailWriter trail(*db, {});
    // Two ruts 1.8 m apart, 0.4 m wide (0.24 m of floor between the rims), 50 m long.
    for (double y : {200.0, 201.8}) {
      std::array<Point, 2> back{Point{100, y + 0.2}, Point{100, y - 0.2}};
      for (int k = 1; k <= 100; ++k) {
        const std::array<Point, 2> front{Point{100 + 0.5 * k, y + 0.2}, Point{100 + 0.5 * k, y - 0.2}};
        ASSERT_TRUE(trail.lay(wheel_patch(back, front, kDepth, 0.01, 0.2, 0.5 * k)));
        back = front;
      }
    }
    ASSERT_TRUE(trail.flush_all());
    const TrailStats& st = trail.stats();
    EXPECT_EQ(st.relief_writes, db->meta().levels);  // one tile per level holds this rut
    // Where the write's time went and what the open tile held: 200 patches, the built tile more.
    EXPECT_GT(st.build_s, 0);
    EXPECT_GT(st.commit_s, 0);
    EXPECT_GE(st.write_s_max, st.build_s + st.relief_s + st.commit_s - 1e-9);  // one write: all of it
    EXPECT_EQ(st.peak_open_patches, 200u);
    EXPECT_GE(st.peak_open_bytes, 200 * (sizeof(tracks::TrackPatch) + sizeof(tracks::PatchField)));
    // The built tile at least holds what it stores: its patches and its mesh.
    auto blob = db->read_blob(tdb::Layer::kTracks, {0, 0, 0});
    ASSERT_TRUE(blob);
    auto stored = tracks::decode_track_tile(*blob);
    ASSERT_TRUE(stored);
    EXPECT_GE(st.peak_built_tile_bytes, stored->patches.size() * sizeof(tracks::TrackPatch) + stored->mesh.vertices.size() * sizeof(mesh::Vec3) +
                                            stored->mesh.triangles.size() * sizeof(stored->mesh.triangles[0]));
    EXPECT_GT(stored->mesh.triangles.size(), 1000u);  // so that the bound above is the mesh's
  }
  auto db = tdb::TerrainDb::open(world);
  ASSERT_TRUE(db);
  for (std::uint32_t level = 0; level < db->meta().levels; ++level) {
    auto blob = db->read_blob(tdb::Layer::kRelief, {level, 0, 0});
    ASSERT_TRUE(blob) << "level " << level;
    auto r = tdb::decode_relief_tile(*blob);
    ASSERT_TRUE(r);
    const std::uint32_t step = 1u << level;
    const std::int16_t under = r->depth_mm[std::size_t{200 / step} * r->width + 120 / step];
    EXPECT_EQ(under, -80) << "level " << level;
    EXPECT_EQ(r->depth_mm[std::size_t{240 / step} * r->width + 120 / step], 0) << "off the trail, level " << level;
    // Coverage: the ruts' floor area (2 x 0.24 m x 50 m) at every level (the pyramid keeps a
    // trail's mean darkness), to the rounding of a coverage and the ends' tapers.
    const double cell = db->meta().spacing_x_m * step;
    double area = 0;
    for (std::uint8_t c : r->coverage) area += c / 255.0 * cell * cell;
    EXPECT_NEAR(area, 24.0, 1.5) << "level " << level;
  }
  // At level 0 (1 m) the two ruts stay two: the sample between them is untouched; at level 1
  // (2 m) they are one band, lighter than either rut at level 0.
  auto r0 = tdb::decode_relief_tile(*db->read_blob(tdb::Layer::kRelief, {0, 0, 0}));
  auto r1 = tdb::decode_relief_tile(*db->read_blob(tdb::Layer::kRelief, {1, 0, 0}));
  ASSERT_TRUE(r0 && r1);
  auto at = [](const tdb::ReliefTile& t, std::uint32_t i, std::uint32_t j) { return t.coverage[std::size_t{j} * t.width + i]; };
  EXPECT_NEAR(at(*r0, 120, 200), 0.24 * 255, 8);
  EXPECT_NEAR(at(*r0, 120, 202), 0.24 * 255, 8);  // the floor at 201.68..201.92, in sample 202's cell
  EXPECT_EQ(at(*r0, 120, 201), 0);
  EXPECT_EQ(r0->depth_mm[std::size_t{201} * r0->width + 120], 0);
  EXPECT_GT(at(*r1, 60, 100), 0);
  EXPECT_GT(at(*r1, 60, 101), 0);
  EXPECT_LT(at(*r1, 60, 100), at(*r0, 120, 200));
  auto height = [&](bool relief, std::uint32_t level) {
    stream::PagerConfig pc;
    if (relief) pc.height_overlays.push_back(stream::make_relief_overlay());
    auto pager = stream::Pager::open(world, pc);
    EXPECT_TRUE(pager);
    stream::RegionRequest req{level, 110, 190, 130, 210, 1e6};
    (*pager)->update({}, {}, {&req, 1});
    (*pager)->drain();
    (*pager)->update({}, {}, {&req, 1});
    auto h = (*pager)->height_at(120, 200, level);
    EXPECT_TRUE(h);
    if (relief) {
      EXPECT_GT((*pager)->stats().overlay_tiles_applied, 0u);
      const stream::ResidentTile* tile = (*pager)->find({level, 0, 0});
      EXPECT_NE(tile, nullptr);
      if (tile) {
        EXPECT_NE(stream::find_relief(*tile), nullptr);
        EXPECT_FALSE((*pager)->edit(tile->id, tile->tile));
      }
    }
    return h ? h->height_m : 0.0;
  };
  for (std::uint32_t level : {0u, 1u}) EXPECT_NEAR(height(false, level) - height(true, level), kDepth, 0.006) << "level " << level;
  tdb::VerifyOptions o;
  o.layers = &test::world_layers();
  auto v = tdb::verify_world(world, o);
  ASSERT_TRUE(v);
  EXPECT_TRUE(v->ok) << (v->errors.empty() ? "" : v->errors.front());
  // Damage the level-1 relief tile: verify names it, and a pager showing relief fails that tile.
  {
    auto rw = tdb::TerrainDb::open(world, tdb::OpenMode::kReadWrite);
    auto blob = *rw->read_blob(tdb::Layer::kRelief, {1, 0, 0});
    blob[blob.size() - 3] ^= 0x21;
    const tdb::TileWrite w{tdb::Layer::kRelief, {1, 0, 0}, tdb::TileKind::kTerrain, 0, 0, blob, {}};
    ASSERT_TRUE(rw->write_tiles({&w, 1}));
  }
  auto bad = tdb::verify_world(world, o);
  ASSERT_TRUE(bad);
  EXPECT_FALSE(bad->ok);
  ASSERT_FALSE(bad->errors.empty());
  EXPECT_NE(bad->errors.front().find("relief tile 1/0/0"), std::string::npos) << bad->errors.front();
}

// Two ruts either side of a tile seam (x = 256 m), both in the footprint of the seam's samples:
// those samples hold the union of both floors whichever tile writes them.
TEST(Trail, ReliefOnATileSeamIsTheUnionOfBothSides) {
  test::TempDir dir;
  const fs::path world = make_ramp(dir);
  {
    auto db = tdb::TerrainDb::open(world, tdb::OpenMode::kReadWrite);
    ASSERT_TRUE(db);
    ASSERT_EQ(db->meta().tile_size, 256u);
    ASSERT_EQ(db->meta().spacing_x_m, 1.0);
    TrailWriter trail(*db, {});
    for (double x : {255.7, 256.3}) {  // each rut in one tile only, both floors in the seam samples' footprints
      std::array<Point, 2> back{Point{x - 0.2, 100}, Point{x + 0.2, 100}};
      for (int k = 1; k <= 100; ++k) {
        const std::array<Point, 2> front{Point{x - 0.2, 100 + 0.5 * k}, Point{x + 0.2, 100 + 0.5 * k}};
        ASSERT_TRUE(trail.lay(wheel_patch(back, front, 0.05, 0.01, 0.2, 0.5 * k)));
        back = front;
      }
    }
    ASSERT_TRUE(trail.flush_all());
  }
  auto db = tdb::TerrainDb::open(world);
  ASSERT_TRUE(db);
  auto west = tdb::decode_relief_tile(*db->read_blob(tdb::Layer::kRelief, {0, 0, 0}));
  auto east = tdb::decode_relief_tile(*db->read_blob(tdb::Layer::kRelief, {0, 1, 0}));
  ASSERT_TRUE(west && east);
  for (std::uint32_t j : {120u, 130u}) {
    EXPECT_NEAR(west->coverage[std::size_t{j} * west->width + 256], 2 * 0.24 * 255, 12) << j;
    EXPECT_NEAR(east->coverage[std::size_t{j} * east->width + 0], 2 * 0.24 * 255, 12) << j;
  }
}

}  // namespace
}  // namespace furrow::veh

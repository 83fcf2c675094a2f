// Golden blobs of every layer, one file per layer and format version, in tests/data/layers/.
// Each was written by the build that introduced its version and must stay readable by every
// later build: the test decodes it and compares with values made here from integer formulas
// (not with what the code printed last time). Regenerate only on purpose: FURROW_WRITE_GOLDEN=1
// writes the blobs of the versions this build writes; older files are never rewritten.

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>

#include "furrow/terrain_db/envelope.h"
#include "furrow/terrain_db/format.h"
#include "furrow/terrain_db/grid_layers.h"
#include "furrow/terrain_db/height_codec.h"
#include "furrow/tracks/track_tile.h"

namespace furrow {
namespace {

namespace fs = std::filesystem;
const fs::path kDir = fs::path(FURROW_TEST_DATA_DIR) / "layers";

std::vector<std::uint8_t> read_file(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}
void write_file(const fs::path& p, const std::vector<std::uint8_t>& b) {
  fs::create_directories(p.parent_path());
  std::ofstream out(p, std::ios::binary);
  out.write(reinterpret_cast<const char*>(b.data()), static_cast<std::streamsize>(b.size()));
}

// --- the tiles, from integer formulas ----------------------------------------------------------
constexpr std::uint32_t kW = 65, kH = 33;  // a partial tile: 65 x 33 samples
std::int32_t height_q(std::uint32_t i, std::uint32_t j) {
  const auto a = static_cast<std::int32_t>(i), b = static_cast<std::int32_t>(j);
  return 12000 + 7 * a - 3 * b + (a * 7919 + b * 104729) % 41 - 20;
}
tdb::SoilTile soil_tile() {
  tdb::SoilTile t;
  t.cells_x = kW - 1;
  t.cells_y = kH - 1;
  t.palette = {"grass", "sand", "mud"};
  for (std::uint32_t j = 0; j < t.cells_y; ++j)
    for (std::uint32_t i = 0; i < t.cells_x; ++i) t.ids.push_back(static_cast<std::uint8_t>((i / 8 + j / 5) % 3));
  return t;
}
std::int16_t relief_mm(std::uint32_t i, std::uint32_t j) { return static_cast<std::int16_t>(i % 7 == 3 ? -static_cast<int>(10 + j % 90) : 0); }
// v3 adds each sample's coverage (versions 1 and 2 read as all covered where rutted).
std::uint8_t relief_coverage(std::uint32_t i, std::uint32_t j) { return relief_mm(i, j) < 0 ? static_cast<std::uint8_t>(1 + (i * 37 + j * 11) % 255) : std::uint8_t{0}; }
tdb::ReliefTile relief_tile(bool with_coverage) {
  tdb::ReliefTile t;
  t.width = kW;
  t.height = kH;
  for (std::uint32_t j = 0; j < kH; ++j)
    for (std::uint32_t i = 0; i < kW; ++i) {
      t.depth_mm.push_back(relief_mm(i, j));
      t.coverage.push_back(with_coverage ? relief_coverage(i, j) : relief_mm(i, j) < 0 ? 255 : 0);
    }
  return t;
}

// Tracks: a 16-cell tile at 1 m, south-west corner (512, 256), over heights of 100 m + a ramp.
constexpr std::uint32_t kCells = 16;
constexpr double kOx = 512, kOy = 256;
std::vector<float> track_heights() {
  std::vector<float> h;
  for (std::uint32_t j = 0; j <= kCells; ++j)
    for (std::uint32_t i = 0; i <= kCells; ++i) h.push_back(static_cast<float>(100.0 + 0.25 * i + 0.125 * j));
  return h;
}
// Two crossing ruts of 4 and 6 chain quads, corners on a millimetre grid.
std::vector<tracks::TrackPatch> track_patches() {
  std::vector<tracks::TrackPatch> out;
  for (int k = 0; k < 4; ++k) {  // west to east at y = 264
    tracks::TrackPatch p;
    const double x0 = kOx + 3 + 2 * k, x1 = x0 + 2;
    p.quad.corners = {tracks::Point2{x0, kOy + 8.25}, {x0, kOy + 7.75}, {x1, kOy + 7.75}, {x1, kOy + 8.25}};
    p.depth_m = 0.05;
    p.rim_height_m = 0.01;
    p.distance_along_m = 2.0 * k;
    p.taper_back = k == 0;
    p.taper_front = k == 3;
    out.push_back(p);
  }
  for (int k = 0; k < 6; ++k) {  // south to north at x = 520
    tracks::TrackPatch p;
    const double y0 = kOy + 2 + 2 * k, y1 = y0 + 2;
    p.quad.corners = {tracks::Point2{kOx + 7.7, y0}, {kOx + 8.3, y0}, {kOx + 8.3, y1}, {kOx + 7.7, y1}};
    p.depth_m = 0.08;
    p.rim_height_m = 0.02;
    p.distance_along_m = 2.0 * k;
    p.taper_back = k == 0;
    p.taper_front = k == 5;
    out.push_back(p);
  }
  return out;
}

// From v3 on, patches carry the Froehlich section's parameters and the ground state they leave.
std::vector<tracks::TrackPatch> track_patches_v3() {
  auto patches = track_patches();
  for (std::size_t k = 0; k < patches.size(); ++k) {
    auto& p = patches[k];
    p.froehlich_nu = k < 4 ? 6.0 : 3.0;
    p.contact_aspect = 0.9;
    p.ground_max_pressure_pa = 52340;
    p.ground_virgin_sinkage_m = 0.0412;
    p.ground_sinkage_m = p.depth_m + 0.004;
    p.ground_passes = static_cast<std::uint32_t>(1 + k % 3);
  }
  return patches;
}

// The patches of the v3 tile as a host publishes them at a heartbeat (track_patches v1).
tracks::TrackTile patch_set() {
  tracks::TrackTile t;
  t.cells = kCells;
  t.spacing_m = 1.0;
  t.origin_x = kOx;
  t.origin_y = kOy;
  t.patches = track_patches_v3();
  return t;
}

// From v4 on, the patches of the set the mesh leaves out are stored too: the v3 patches and a
// near copy of the second (a millimetre east and north, 0.2 mm shallower), set aside.
tracks::TrackPatch near_copy() {
  tracks::TrackPatch p = track_patches_v3()[1];
  for (auto& c : p.quad.corners) c = {c.x + 1e-3, c.y + 1e-3};
  p.depth_m -= 2e-4;
  return p;
}
Result<tracks::TrackTile> build_tracks_v4() {
  auto patches = track_patches_v3();
  patches.push_back(near_copy());
  return tracks::build_track_tile(track_heights(), kCells, 1.0, kOx, kOy, patches, 0.1);
}

Result<tracks::TrackTile> build_tracks(double resolution_m, bool v3 = false) {
  return tracks::build_track_tile(track_heights(), kCells, 1.0, kOx, kOy, v3 ? track_patches_v3() : track_patches(), resolution_m);
}

TEST(GoldenLayers, WriteOnRequest) {
  if (!std::getenv("FURROW_WRITE_GOLDEN")) GTEST_SKIP() << "set FURROW_WRITE_GOLDEN=1 to write tests/data/layers";
  const auto v = [](const char* layer, unsigned version) { return kDir / (std::string(layer) + "_v" + std::to_string(version) + ".blob"); };
  std::vector<std::int32_t> q;
  for (std::uint32_t j = 0; j < kH; ++j)
    for (std::uint32_t i = 0; i < kW; ++i) q.push_back(height_q(i, j));
  auto h = tdb::encode_height_tile(q, kW, kH, 0.01);
  ASSERT_TRUE(h);
  auto write_new = [](const fs::path& p, const std::vector<std::uint8_t>& b) {
    if (!fs::exists(p)) write_file(p, b);
  };
  write_new(v("height", tdb::kHeightCodecVersion), *h);
  auto s = tdb::encode_soil_tile(soil_tile());
  ASSERT_TRUE(s);
  write_new(v("soil", tdb::kSoilTileVersion), *s);
  write_new(v("relief", tdb::kReliefTileVersion), tdb::encode_relief_tile(relief_tile(true)));
  write_new(v("track_patches", tracks::kPatchSetVersion), tracks::encode_patch_set(patch_set()));
  auto coarse = build_tracks(0.5);  // stored as stitched: v1 had no refinement
  ASSERT_TRUE(coarse) << coarse.error().message;
  coarse->version = 1;
  write_new(v("tracks", 1), tracks::encode_track_tile(*coarse));
  auto fine = build_tracks(0.1);  // stored at 0.5 m, refined to 0.1 m when read
  ASSERT_TRUE(fine) << fine.error().message;
  fine->version = 2;
  write_new(v("tracks", 2), tracks::encode_track_tile(*fine));
  auto v3 = build_tracks(0.1, true);
  ASSERT_TRUE(v3) << v3.error().message;
  ASSERT_TRUE(v3->set_aside.empty());
  v3->version = 3;
  write_new(v("tracks", 3), tracks::encode_track_tile(*v3));
  auto v4 = build_tracks_v4();
  ASSERT_TRUE(v4) << v4.error().message;
  ASSERT_EQ(v4->set_aside.size(), 1u);
  write_new(v("tracks", tracks::kTrackTileVersion), tracks::encode_track_tile(*v4));
}

// --- every golden blob stays readable ---------------------------------------------------------

std::vector<std::uint8_t> golden(const char* name) {
  const auto b = read_file(kDir / name);
  EXPECT_FALSE(b.empty()) << "missing " << (kDir / name);
  return b;
}

void expect_height(const std::vector<std::uint8_t>& blob) {
  auto t = tdb::decode_height_tile(blob);
  ASSERT_TRUE(t) << t.error().message;
  ASSERT_EQ(t->width, kW);
  ASSERT_EQ(t->height, kH);
  EXPECT_EQ(t->quantum_m, 0.01);
  for (std::uint32_t j = 0; j < kH; ++j)
    for (std::uint32_t i = 0; i < kW; ++i) ASSERT_EQ(t->q[std::size_t{j} * kW + i], height_q(i, j)) << i << "," << j;
}

void expect_soil(const std::vector<std::uint8_t>& blob) {
  auto t = tdb::decode_soil_tile(blob);
  ASSERT_TRUE(t) << t.error().message;
  const auto want = soil_tile();
  EXPECT_EQ(t->cells_x, want.cells_x);
  EXPECT_EQ(t->cells_y, want.cells_y);
  EXPECT_EQ(t->palette, want.palette);
  EXPECT_EQ(t->ids, want.ids);
}

void expect_relief_with(const std::vector<std::uint8_t>& blob, bool with_coverage) {
  auto t = tdb::decode_relief_tile(blob);
  ASSERT_TRUE(t) << t.error().message;
  EXPECT_EQ(t->width, kW);
  EXPECT_EQ(t->height, kH);
  const auto want = relief_tile(with_coverage);
  EXPECT_EQ(t->depth_mm, want.depth_mm);
  EXPECT_EQ(t->coverage, want.coverage);
}
void expect_relief(const std::vector<std::uint8_t>& blob) { expect_relief_with(blob, false); }

// A tracks tile: the patches as laid (to the stored millimetre), a mesh that passes the tile
// check against its terrain, ruts as deep as laid where the two cross.
void expect_tracks(const std::vector<std::uint8_t>& blob, std::uint16_t version, double refine_m) {
  auto t = tracks::decode_track_tile(blob);
  ASSERT_TRUE(t) << t.error().message;
  EXPECT_EQ(t->version, version);
  EXPECT_EQ(t->cells, kCells);
  EXPECT_EQ(t->origin_x, kOx);
  EXPECT_EQ(t->origin_y, kOy);
  EXPECT_NEAR(t->refine_m, refine_m, 1e-9);
  const auto want = track_patches();
  ASSERT_EQ(t->patches.size(), want.size());
  // v1 to v3 in the order laid; v4 in the canonical order: each laid patch is there.
  if (version < 4)
    for (std::size_t k = 0; k < want.size(); ++k) {
      EXPECT_NEAR(t->patches[k].quad.corners[0].x, want[k].quad.corners[0].x, 5e-4) << k;
      EXPECT_NEAR(t->patches[k].depth_m, want[k].depth_m, 1e-4) << k;
    }
  for (const tracks::TrackPatch& w : want) {
    const bool found = std::any_of(t->patches.begin(), t->patches.end(), [&](const tracks::TrackPatch& p) {
      for (std::size_t c = 0; c < 4; ++c)
        if (std::abs(p.quad.corners[c].x - w.quad.corners[c].x) > 5e-4 || std::abs(p.quad.corners[c].y - w.quad.corners[c].y) > 5e-4) return false;
      return std::abs(p.depth_m - w.depth_m) <= 1e-4 && p.taper_back == w.taper_back;
    });
    EXPECT_TRUE(found) << "no patch at (" << w.quad.corners[0].x << ", " << w.quad.corners[0].y << ")";
  }
  const auto heights = track_heights();
  auto st = tracks::check_track_tile(blob, heights);
  EXPECT_TRUE(st) << st.error().message;
  // Mid-rut of the north-going track, away from the crossing and the tapers: 8 cm below the ramp.
  double z = 0;
  ASSERT_TRUE(tracks::track_height_at(*t, heights, kOx + 8, kOy + 4, z));
  EXPECT_NEAR(z, 100.0 + 0.25 * 8 + 0.125 * 4 - 0.08, 0.01);
}

TEST(GoldenLayers, HeightV1) { expect_height(golden("height_v1.blob")); }
TEST(GoldenLayers, SoilV1) { expect_soil(golden("soil_v1.blob")); }
TEST(GoldenLayers, ReliefV1) { expect_relief(golden("relief_v1.blob")); }
// Version 3: the coverage plane; written again byte for byte, and merged with a v2 tile of the
// same depths it keeps its own coverage (the larger) and the depths.
TEST(GoldenLayers, ReliefV3) {
  const auto b = golden("relief_v3.blob");
  EXPECT_TRUE(tdb::is_envelope(b));
  expect_relief_with(b, true);
  EXPECT_EQ(tdb::encode_relief_tile(relief_tile(true)), b);
  auto merged = tdb::merge_relief_tiles(golden("relief_v2.blob"), b);
  ASSERT_TRUE(merged) << merged.error().message;
  auto m = tdb::decode_relief_tile(*merged);
  ASSERT_TRUE(m);
  EXPECT_EQ(m->depth_mm, relief_tile(true).depth_mm);
  EXPECT_EQ(m->coverage, relief_tile(false).coverage);  // v2's rutted samples read as all covered: the larger
}
// Published patches: the set of the v3 tile's patches (in the canonical order, to the stored
// precision), no mesh; it passes the layer's registered check against its terrain.
TEST(GoldenLayers, TrackPatchesV1) {
  const auto b = golden("track_patches_v1.blob");
  EXPECT_TRUE(tdb::is_envelope(b));
  auto t = tracks::decode_patch_set(b);
  ASSERT_TRUE(t) << t.error().message;
  EXPECT_EQ(t->cells, kCells);
  EXPECT_EQ(t->origin_x, kOx);
  EXPECT_TRUE(t->mesh.triangles.empty());
  const auto want = track_patches_v3();
  ASSERT_EQ(t->patches.size(), want.size());
  EXPECT_TRUE(std::is_sorted(t->patches.begin(), t->patches.end(), tracks::patch_less));
  for (const auto& w : want) {
    const auto q = tracks::quantise(w, kOx, kOy);
    EXPECT_TRUE(std::any_of(t->patches.begin(), t->patches.end(), [&](const tracks::TrackPatch& p) { return tracks::same_patch(p, q); }));
  }
  EXPECT_EQ(tracks::encode_patch_set(*t), b);
  // Not a tracks tile, and a tracks tile is not a patch set.
  EXPECT_FALSE(tracks::decode_track_tile(b));
  EXPECT_FALSE(tracks::decode_patch_set(golden("tracks_v3.blob")));
}

TEST(GoldenLayers, TracksV1) { expect_tracks(golden("tracks_v1.blob"), 1, 0.0); }
TEST(GoldenLayers, TracksV2) { expect_tracks(golden("tracks_v2.blob"), 2, 0.1); }

// The envelope versions: every layer's blob in one envelope.
TEST(GoldenLayers, EnvelopeVersions) {
  const std::pair<const char*, void (*)(const std::vector<std::uint8_t>&)> cases[] = {
      {"height_v2.blob", expect_height}, {"soil_v2.blob", expect_soil}, {"relief_v2.blob", expect_relief}};
  for (const auto& [name, expect] : cases) {
    SCOPED_TRACE(name);
    const auto b = golden(name);
    EXPECT_TRUE(tdb::is_envelope(b));
    expect(b);
  }
}
// A tracks tile in the envelope (v3 on), checked as expect_tracks does; and decoded.
Result<tracks::TrackTile> enveloped_tracks(const std::vector<std::uint8_t>& b, std::uint16_t version) {
  EXPECT_TRUE(tdb::is_envelope(b));
  expect_tracks(b, version, 0.1);
  return tracks::decode_track_tile(b);
}
TEST(GoldenLayers, TracksV3) {
  auto t = enveloped_tracks(golden("tracks_v3.blob"), 3);
  ASSERT_TRUE(t);
  const auto want = track_patches_v3();
  for (std::size_t k = 0; k < want.size(); ++k) {
    EXPECT_NEAR(t->patches[k].froehlich_nu, want[k].froehlich_nu, 1e-9);
    EXPECT_NEAR(t->patches[k].contact_aspect, want[k].contact_aspect, 1e-9);
    EXPECT_NEAR(t->patches[k].ground_max_pressure_pa, want[k].ground_max_pressure_pa, 5);
    EXPECT_NEAR(t->patches[k].ground_virgin_sinkage_m, want[k].ground_virgin_sinkage_m, 1e-4);
    EXPECT_NEAR(t->patches[k].ground_sinkage_m, want[k].ground_sinkage_m, 1e-4);
    EXPECT_EQ(t->patches[k].ground_passes, want[k].ground_passes);
  }
}

// Version 4: the patches set aside. The near copy is stored (to the stored precision), not in
// the mesh's patches; the tile is the one its whole set builds, byte for byte.
TEST(GoldenLayers, TracksV4) {
  const auto b = golden("tracks_v4.blob");
  auto t = enveloped_tracks(b, 4);
  ASSERT_TRUE(t);
  for (const auto& w : track_patches_v3())  // every field, to the stored precision
    EXPECT_TRUE(std::any_of(t->patches.begin(), t->patches.end(), [&](const tracks::TrackPatch& p) { return tracks::same_patch(p, tracks::quantise(w, kOx, kOy)); }));
  ASSERT_EQ(t->set_aside.size(), 1u);
  EXPECT_TRUE(tracks::same_patch(t->set_aside[0], tracks::quantise(near_copy(), kOx, kOy)));
  EXPECT_EQ(tracks::encode_track_tile(*t), b);
  auto again = tracks::build_track_tile(track_heights(), kCells, 1.0, kOx, kOy, tracks::all_patches(*t), 0.1);
  ASSERT_TRUE(again) << again.error().message;
  EXPECT_EQ(tracks::encode_track_tile(*again), b);
}

// Old tiles re-encode as they were read (verify's re-encoding check holds for them).
TEST(GoldenLayers, OldTracksTilesReencodeAsRead) {
  for (const char* name : {"tracks_v1.blob", "tracks_v2.blob", "tracks_v3.blob"}) {
    const auto b = golden(name);
    auto t = tracks::decode_track_tile(b);
    ASSERT_TRUE(t) << name;
    EXPECT_EQ(tracks::encode_track_tile(*t), b) << name;
  }
}

}  // namespace
}  // namespace furrow

// The tracks layer's tile (track_tile.h): built from patches, checked after rounding, encoded
// deterministically, read back bit for bit; every damaged byte refused; heights see the ruts.

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <iterator>
#include <random>
#include <set>
#include <tuple>

#include "furrow/mesh/mesh.h"
#include "furrow/terrain_db/envelope.h"
#include "furrow/tracks/mesh_check.h"
#include "furrow/tracks/track_tile.h"

namespace furrow::tracks {
namespace {

std::vector<float> tile_heights(std::uint32_t cells) {
  std::vector<float> h(std::size_t{cells + 1} * (cells + 1));
  for (std::uint32_t j = 0; j <= cells; ++j)
    for (std::uint32_t i = 0; i <= cells; ++i) h[j * (cells + 1) + i] = static_cast<float>(100 + std::sin(i * 0.2) + 0.5 * std::cos(j * 0.15));
  return h;
}

// A wheel's chain of quads along a gentle curve that leaves the tile across its east border.
std::vector<TrackPatch> trail(double x0, double y0, int n) {
  std::vector<TrackPatch> out;
  auto centre = [&](int k) { return Point2{x0 + 0.5 * k, y0 + 3 * std::sin(0.02 * k)}; };
  // Left and right ends at each step, from the heading there, shared by the quads on both sides
  // of it (as a wheel lays them).
  auto ends = [&](int k) {
    const Point2 a = centre(k - 1), b = centre(k + 1), c = centre(k);
    const double dx = b.x - a.x, dy = b.y - a.y, l = std::hypot(dx, dy), nx = -dy / l * 0.35, ny = dx / l * 0.35;
    return std::array<Point2, 2>{Point2{c.x + nx, c.y + ny}, Point2{c.x - nx, c.y - ny}};
  };
  for (int k = 0; k < n; ++k) {
    const auto e0 = ends(k), e1 = ends(k + 1);
    TrackPatch p;
    p.quad.corners = {e0[0], e0[1], e1[1], e1[0]};
    p.depth_m = 0.06;
    p.rim_height_m = 0.015;
    p.distance_along_m = 0.5 * k;
    p.taper_back = k == 0;
    p.taper_front = k == n - 1;
    out.push_back(p);
  }
  return out;
}

class TrackTileTest : public ::testing::Test {
 protected:
  void SetUp() override {
    heights_ = tile_heights(64);
    // Corners of consecutive quads are shared exactly: make them from the same points.
    auto r = build_track_tile(heights_, 64, 1.0, 1000, 2000, trail(1020, 2030, 120), 0.1);
    ASSERT_TRUE(r) << r.error().message;
    tile_ = std::move(*r);
    blob_ = encode_track_tile(tile_);
  }
  std::vector<float> heights_;
  TrackTile tile_;
  std::vector<std::uint8_t> blob_;
};

TEST_F(TrackTileTest, ReadsBackBitForBitAndChecks) {
  EXPECT_GT(tile_.patches.size(), 80u);  // the part of the trail in this tile
  EXPECT_GT(tile_.mesh.triangles.size(), 1000u);
  auto back = decode_track_tile(blob_);
  ASSERT_TRUE(back) << back.error().message;
  EXPECT_EQ(encode_track_tile(*back), blob_);
  EXPECT_EQ(blob_hash_hex(encode_track_tile(*back)), blob_hash_hex(blob_));
  EXPECT_TRUE(check_track_tile(blob_, heights_)) << check_track_tile(blob_, heights_).error().message;
  // The whole tile mesh is a height field with the tile's border, and CGAL agrees.
  const TriMesh full = full_tile_mesh(*back, heights_);
  const auto grid = grid_mesh(heights_, 65, 65, 1.0, 1.0, 1000, 2000);
  EXPECT_TRUE(check_height_field(full, border_edges(grid)).ok);
  const MeshReport cg = cgal_check(full, 64.0 * 64.0, 1);
  EXPECT_TRUE(cg.ok) << cg.message;
  // Building again from the stored patches gives the same bytes (deterministic).
  auto again = build_track_tile(heights_, 64, 1.0, 1000, 2000, back->patches, 0.1);
  ASSERT_TRUE(again);
  EXPECT_EQ(encode_track_tile(*again), blob_);
}

// The check before a write (and db verify's) looks at the stitched triangles and the cells beside
// the replaced ones only. A tile whose stitched part does not fit its cells is refused as the
// whole tile's check refuses it: a replaced triangle far from the ruts (a hole), one replaced
// triangle left out of the list (the grid's triangle under the stitched ones), a new vertex moved
// 3 m off (over untouched cells), one moved 0.6 m (inside the cells: triangles turn over). Built at
// 0.5 m, so no refined mesh is checked beside it.
TEST_F(TrackTileTest, AStitchedPartThatDoesNotFitItsCellsIsRefusedAsByTheWholeTilesCheck) {
  auto built = build_track_tile(heights_, 64, 1.0, 1000, 2000, trail(1020, 2030, 120), 0.5);
  ASSERT_TRUE(built) << built.error().message;
  ASSERT_EQ(built->refine_m, 0.0);
  const auto grid = grid_mesh(heights_, 65, 65, 1.0, 1.0, 1000, 2000);
  const std::vector<Segment2> border = border_edges(grid);
  auto whole_ok = [&](const TrackTile& t) { return check_height_field(full_tile_mesh(t, heights_), border).ok; };
  ASSERT_TRUE(check_track_tile(encode_track_tile(*built), heights_));
  ASSERT_TRUE(whole_ok(*built));
  std::size_t new_vertex = built->mesh.vertices.size();
  for (std::size_t v = 0; v < built->mesh.vertices.size() && new_vertex == built->mesh.vertices.size(); ++v) {
    const Vec3& p = built->mesh.vertices[v];
    if (p.x != std::round(p.x) && p.y != std::round(p.y) && p.x > 1040) new_vertex = v;
  }
  ASSERT_LT(new_vertex, built->mesh.vertices.size());
  auto refused = [&](const char* what, const auto& tamper) {
    TrackTile t = *built;
    tamper(t);
    EXPECT_FALSE(whole_ok(t)) << what;
    EXPECT_FALSE(check_track_tile(encode_track_tile(t), heights_)) << what;
  };
  ASSERT_GT(built->replaced.front(), 0u);
  refused("a replaced triangle far away", [](TrackTile& t) {
    std::vector<std::uint32_t> with{0u};
    with.insert(with.end(), t.replaced.begin(), t.replaced.end());
    t.replaced = std::move(with);
  });
  refused("a replaced triangle left out", [](TrackTile& t) { t.replaced.erase(t.replaced.begin() + 3); });
  refused("a new vertex 3 m off", [&](TrackTile& t) { t.mesh.vertices[new_vertex].y += 3.0; });
  refused("a new vertex 0.6 m off", [&](TrackTile& t) { t.mesh.vertices[new_vertex].y += 0.6; });
}

// encodes_as: the blob's version, layer header and raw payload are the tile's encoding, without
// compressing it again; a blob of the same payload compressed otherwise is the same tile, which
// check_track_tile still refuses (not the canonical bytes).
TEST_F(TrackTileTest, EncodesAsComparesTheEncodingNotTheCompressedBytes) {
  EXPECT_TRUE(encodes_as(tile_, blob_));
  TrackTile moved = tile_;
  moved.mesh.vertices.back().z += 1e-3;
  EXPECT_FALSE(encodes_as(moved, blob_));
  TrackTile shifted = tile_;
  shifted.origin_x += 1.0;  // the layer header
  EXPECT_FALSE(encodes_as(shifted, blob_));
  TrackTile older = tile_;
  older.version = 3;
  EXPECT_FALSE(encodes_as(older, blob_));
  // The same payload at zstd's level 1: another frame, the same tile.
  auto e = tdb::read_envelope(blob_, {tdb::Layer::kTracks, "tracks", tile_.version, std::size_t{1} << 30});
  ASSERT_TRUE(e);
  auto raw = tdb::unpack_payload(*e, "tracks");
  ASSERT_TRUE(raw);
  tdb::SealOptions fast;
  fast.zstd_level = 1;
  auto other = tdb::seal_envelope(tdb::Layer::kTracks, e->version, e->layer_header, *raw, fast);
  ASSERT_TRUE(other);
  ASSERT_FALSE(*other == blob_);
  EXPECT_TRUE(encodes_as(tile_, *other));
  // db verify still wants the canonical bytes (what this build writes of the tile).
  EXPECT_FALSE(check_track_tile(*other, heights_));
}

TEST_F(TrackTileTest, HeightsSeeTheRut) {
  double z = 0;
  // On the trail's centre line, well inside the tile: about 6 cm below the terrain.
  const double x = 1040, y = 2030 + 3 * std::sin(0.02 * 40);
  ASSERT_TRUE(track_height_at(tile_, heights_, x, y, z));
  double ground = 0;
  TrackTile bare;
  bare.origin_x = 1000, bare.origin_y = 2000, bare.spacing_m = 1, bare.cells = 64;
  ASSERT_TRUE(track_height_at(bare, heights_, x, y, ground));
  EXPECT_LT(z - ground, -0.04);
  EXPECT_GT(z - ground, -0.07);
  EXPECT_FALSE(track_height_at(tile_, heights_, 900, 2030, z));
}

TEST_F(TrackTileTest, EveryDamagedByteIsRefused) {
  for (std::size_t cut = 0; cut < blob_.size(); cut += std::max<std::size_t>(1, blob_.size() / 97)) {
    std::vector<std::uint8_t> b(blob_.begin(), blob_.begin() + static_cast<std::ptrdiff_t>(cut));
    EXPECT_FALSE(decode_track_tile(b)) << "prefix " << cut;
  }
  for (std::size_t at = 0; at < blob_.size(); at += std::max<std::size_t>(1, blob_.size() / 151)) {
    auto b = blob_;
    b[at] ^= 0x5A;
    EXPECT_FALSE(check_track_tile(b, heights_)) << "flipped byte " << at;
  }
  // A newer version is unsupported, not corrupt (with a valid header checksum).
  auto b = blob_;
  const std::uint16_t v = kTrackTileVersion + 1;
  std::memcpy(b.data() + 6, &v, 2);  // the envelope's layer version
  tdb::reseal_envelope(b);
  auto r = decode_track_tile(b);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, ErrorCode::kUnsupported) << r.error().message;
  // A resolution finer than 0.01 m (which would refine into billions of triangles) is refused.
  auto fine = blob_;
  const std::uint16_t tenth_mm = 50;
  std::memcpy(fine.data() + tdb::kEnvelopeHeaderBytes, &tenth_mm, 2);  // the layer header's resolution
  tdb::reseal_envelope(fine);
  auto f = decode_track_tile(fine);
  ASSERT_FALSE(f);
  EXPECT_EQ(f.error().code, ErrorCode::kCorrupt) << f.error().message;
}

TEST_F(TrackTileTest, RefusesHeightsOfTheWrongTile) {
  const auto other = tile_heights(32);
  EXPECT_FALSE(check_track_tile(blob_, other));
}

// A trail moved by (dx, dy), its tread phase by dphase and its rut deepened by ddepth.
std::vector<TrackPatch> moved(std::vector<TrackPatch> ps, double dx, double dy, double dphase, double ddepth) {
  for (TrackPatch& p : ps) {
    for (Point2& c : p.quad.corners) c = {c.x + dx, c.y + dy};
    p.distance_along_m += dphase;
    p.depth_m += ddepth;
  }
  return ps;
}

std::vector<TrackPatch> joined(std::vector<TrackPatch> a, const std::vector<TrackPatch>& b) {
  a.insert(a.end(), b.begin(), b.end());
  return a;
}

// Hosts that drive one route lay copies of each other's patches a millimetre apart. Of a copy
// and a slightly deeper one within the bounds (kCopyShift_m across every corner and the tread's
// phase, kCopyDepth_m in depth), the shallower is left out, whatever the order of the set; the
// tile stitched from both is the tile of the deeper trail alone, byte for byte; copies that
// cross the tile's border stay. A copy moved further, cut deeper or with another tread is a pass
// of its own and stays.
TEST(NearCopies, TheShallowerOfTwoCopiesIsLeftOutWhateverTheOrder) {
  const auto a = trail(1010, 2030, 60);
  const auto b = moved(a, 0.6e-3, -0.4e-3, 0.4e-3, 3e-4);  // deeper by 0.3 mm: a is the copy (also as stored, in mm)
  auto both = joined(a, b);
  std::mt19937 rng(11);
  std::set<std::tuple<double, double, double>> first;
  for (int round = 0; round < 3; ++round) {
    std::shuffle(both.begin(), both.end(), rng);
    const auto mask = near_copies(both);
    ASSERT_EQ(mask.size(), both.size());
    std::set<std::tuple<double, double, double>> copies;
    std::size_t n = 0;
    for (std::size_t k = 0; k < both.size(); ++k)
      if (mask[k]) {
        ++n;
        copies.insert({both[k].quad.corners[0].x, both[k].quad.corners[0].y, both[k].depth_m});
        EXPECT_DOUBLE_EQ(both[k].depth_m, 0.06) << "a deeper patch was left out";
      }
    EXPECT_EQ(n, a.size());
    if (round == 0) first = copies;
    EXPECT_EQ(copies, first) << "the patches left out depend on the order";
  }
  const auto h = tile_heights(64);
  auto tile = build_track_tile(h, 64, 1.0, 1000, 2000, both, 0.1);
  ASSERT_TRUE(tile) << tile.error().message;
  EXPECT_EQ(tile->patches_near_copies, a.size());
  EXPECT_EQ(tile->patches_dropped, 0u);
  // The copies are kept, set aside (the next merge decides on them too); the rest is the tile
  // of the deeper trail alone.
  ASSERT_EQ(tile->set_aside.size(), a.size());
  for (const TrackPatch& p : a)
    EXPECT_TRUE(std::any_of(tile->set_aside.begin(), tile->set_aside.end(), [&](const TrackPatch& s) { return same_patch(s, quantise(p, 1000, 2000)); }));
  tile->set_aside.clear();
  auto alone = build_track_tile(h, 64, 1.0, 1000, 2000, b, 0.1);
  ASSERT_TRUE(alone) << alone.error().message;
  EXPECT_EQ(encode_track_tile(*tile), encode_track_tile(*alone));

  // Across the east border (x = 1064) only the copies wholly inside are left out: the
  // neighbouring tile keeps those that cross it, so this one keeps them too.
  const auto long_a = trail(1020, 2030, 120);
  std::size_t inside = 0;
  for (const TrackPatch& p : long_a) {
    bool in = true;
    for (const Point2& c : p.quad.corners) in = in && c.x < 1064;
    if (in) ++inside;
  }
  ASSERT_LT(inside, long_a.size());
  auto across = build_track_tile(h, 64, 1.0, 1000, 2000, joined(long_a, moved(long_a, 0.6e-3, -0.4e-3, 0.4e-3, 3e-4)), 0.1);
  ASSERT_TRUE(across) << across.error().message;
  EXPECT_EQ(across->patches_near_copies, inside);

  // Not copies: moved 3 mm, 1 mm deeper, the tread's phase 5 mm on, another tread.
  auto grooved = moved(a, 0.5e-3, 0, 0, 1e-4);
  for (TrackPatch& p : grooved) p.groove_m = 0.01;
  for (const auto& other : {moved(a, 3e-3, 0, 0, 1e-4), moved(a, 0, 0, 0, 1e-3), moved(a, 0, 0, 5e-3, 1e-4), grooved}) {
    const auto mask = near_copies(joined(a, other));
    EXPECT_EQ(std::count(mask.begin(), mask.end(), std::uint8_t{1}), 0);
  }
}

// A chain of copies: b within the bounds of a, c within those of b and not of a (2.8 mm from it,
// 0.6 mm shallower). Whatever order three writers' tiles merge in ({a, b} then c, {a, c} then b,
// {b, c} then a), the tile is the one of all three (before the left-out patches were stored,
// {a, b} kept a alone, and c, no copy of a, came back in). The stored set holds every patch.
TEST(NearCopies, AChainOfCopiesMergesToOneTileWhateverTheOrder) {
  const auto a = trail(1010, 2030, 60);
  const auto b = moved(a, 1e-3, 1e-3, 0, -3e-4), c = moved(a, 2e-3, 2e-3, 0, -6e-4);
  const auto h = tile_heights(64);
  auto tile_of = [&](const std::vector<TrackPatch>& ps) {
    auto t = build_track_tile(h, 64, 1.0, 1000, 2000, ps, 0.1);
    EXPECT_TRUE(t) << t.error().message;
    return t ? encode_track_tile(*t) : std::vector<std::uint8_t>{};
  };
  const auto want = tile_of(joined(joined(a, b), c));
  auto reference = decode_track_tile(want);
  ASSERT_TRUE(reference);
  EXPECT_EQ(reference->patches.size(), a.size());
  EXPECT_EQ(reference->set_aside.size(), 2 * a.size());
  EXPECT_EQ(all_patches(*reference).size(), 3 * a.size());
  const std::vector<TrackPatch>* sets[] = {&a, &b, &c};
  for (int last = 0; last < 3; ++last) {
    const auto& x = *sets[(last + 1) % 3];
    const auto& y = *sets[(last + 2) % 3];
    auto m = merge_track_tiles(tile_of(joined(x, y)), tile_of(*sets[last]), h, 0.1);
    ASSERT_TRUE(m) << m.error().message;
    EXPECT_EQ(m->blob, want) << "the set written last: " << "abc"[last];
    auto back = merge_track_tiles(tile_of(*sets[last]), tile_of(joined(x, y)), h, 0.1);  // the other way round
    ASSERT_TRUE(back) << back.error().message;
    EXPECT_EQ(back->blob, want);
  }
}

std::vector<std::uint8_t> data_file(const std::string& name) {
  std::ifstream in(std::string(FURROW_TEST_DATA_DIR) + "/tracks/" + name, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

// The lap tile of the tests below (tests/data/tracks): its patch set and its terrain's heights.
struct LapTile {
  TrackTile set;
  std::vector<float> heights;
};
Result<LapTile> lap_tile() {
  auto height = tdb::decode_height_tile(data_file("lap_tile_0_3_2.height.blob"));
  if (!height) return std::move(height).error();
  auto set = decode_patch_set(data_file("lap_tile_0_3_2.patches.blob"));
  if (!set) return std::move(set).error();
  return LapTile{std::move(*set), tile_heights_m(*height)};
}

// The stitcher leaves the terrain triangles it does not cut as they were: on the lap tile below
// (its 2,221 patches wholly inside), at each merge level the tile builds try, every triangle from
// first_untouched on is the input's. A sliver flip once crossed the cut region's border into an
// untouched grid triangle (at the 1 mm merge): the tile's stored mesh then overlapped the grid
// triangle it still drew, "an edge with two triangles on one side", and the tile dropped patch
// after patch.
TEST(StitchTile, TrianglesLeftUncutAreTheInputs) {
  auto lap = lap_tile();
  ASSERT_TRUE(lap) << lap.error().message;
  const TrackTile* set = &lap->set;
  const std::vector<float>& heights = lap->heights;
  const std::uint32_t n = set->cells + 1;
  const double ox = set->origin_x, oy = set->origin_y, size = set->cells * set->spacing_m;
  const TriMesh grid = mesh::grid_mesh(heights, n, n, set->spacing_m, set->spacing_m, ox, oy);
  std::vector<TrackPatch> inside;
  for (const TrackPatch& p : set->patches)
    if (std::all_of(p.quad.corners.begin(), p.quad.corners.end(), [&](const Point2& c) { return c.x > ox && c.x < ox + size && c.y > oy && c.y < oy + size; }))
      inside.push_back(p);
  std::vector<PatchField> fields(inside.size());
  std::vector<Patch> cut(inside.size());
  for (std::size_t k = 0; k < inside.size(); ++k) {
    fields[k] = track_field(inside[k]);
    cut[k].polygon.assign(fields[k].quad.corners.begin(), fields[k].quad.corners.end());
    cut[k].field = &fields[k];
  }
  ASSERT_EQ(cut.size(), 2221u);
  for (const int steps : {0, 16, 64}) {  // build_track_tile's merge levels, in storage steps
    StitchOptions o;
    o.max_edge_m = kCoarseEdge_m;
    o.clip_to_mesh = true;
    o.output_grid_m = std::ldexp(1.0, -16);
    o.output_origin_x = ox;
    o.output_origin_y = oy;
    o.merge_distance_m = steps * o.output_grid_m;
    auto r = stitch(grid, cut, o);
    ASSERT_TRUE(r) << r.error().message;
    std::vector<std::uint8_t> is_cut(grid.triangles.size(), 0);
    for (std::uint32_t t : r->cut_triangles) is_cut[t] = 1;
    std::size_t k = r->first_untouched, changed = 0;
    for (std::size_t t = 0; t < grid.triangles.size(); ++t) {
      if (is_cut[t]) continue;
      ASSERT_LT(k, r->mesh.triangles.size());
      for (std::size_t c = 0; c < 3; ++c) {
        const Vec3 &a = grid.vertices[grid.triangles[t][c]], &b = r->mesh.vertices[r->mesh.triangles[k][c]];
        if (a.x != b.x || a.y != b.y) {
          ++changed;
          break;
        }
      }
      ++k;
    }
    EXPECT_EQ(k, r->mesh.triangles.size());
    EXPECT_EQ(changed, 0u) << "merge at " << steps << " steps";
  }
}

// A tile of a 6 km lap drive (`db synth --size 1025 --seed 5`, `drive --km 6 --soil sand
// --wheel-model ellipse`: 2,244 patches of four laps, tile 0/3/2) whose write failed at c059564
// and before (the flip into an untouched triangle, above): it stitches, dropping a few patches
// that other passes cover, and keeps every patch of its set.
TEST(DropLoop, TheLapTileStitchesAndCopiesOfDroppedPatchesComeBack) {
  auto lap = lap_tile();
  ASSERT_TRUE(lap) << lap.error().message;
  const TrackTile* set = &lap->set;
  const std::vector<float>& heights = lap->heights;
  ASSERT_EQ(set->patches.size(), 2244u);
  auto tile = build_track_tile(heights, set->cells, set->spacing_m, set->origin_x, set->origin_y, set->patches, 0.1);
  ASSERT_TRUE(tile) << tile.error().message;
  EXPECT_GT(tile->patches_dropped, 0u);
  EXPECT_LE(tile->patches_dropped, 16u);
  EXPECT_LT(tile->drop_excess_m, 0.01);  // covered by the other laps: no gap
  EXPECT_EQ(tile->set_aside.size(), tile->patches_dropped + tile->patches_near_copies);
  EXPECT_EQ(all_patches(*tile).size(), set->patches.size());
  EXPECT_TRUE(check_track_tile(encode_track_tile(*tile), heights));

  // A near copy of each patch dropped (a millimetre east, 0.3 mm shallower): left out while its
  // keeper is stitched, it comes back when the keeper is dropped (a copy of a dropped patch
  // left out too would leave the rut's gap for good: every later pass there would be a copy).
  ASSERT_EQ(tile->patches_near_copies, 0u);
  const std::vector<TrackPatch> dropped = tile->set_aside;
  std::vector<TrackPatch> copies;
  for (TrackPatch p : dropped) {
    for (Point2& c : p.quad.corners) c.x += 1e-3;
    p.depth_m -= 3e-4;
    copies.push_back(quantise(p, set->origin_x, set->origin_y));
  }
  auto with = build_track_tile(heights, set->cells, set->spacing_m, set->origin_x, set->origin_y, joined(set->patches, copies), 0.1);
  ASSERT_TRUE(with) << with.error().message;
  auto in = [](const std::vector<TrackPatch>& list, const TrackPatch& p) {
    return std::any_of(list.begin(), list.end(), [&](const TrackPatch& q) { return same_patch(p, q); });
  };
  std::size_t keepers_dropped = 0;
  for (std::size_t k = 0; k < copies.size(); ++k)
    if (!in(with->patches, dropped[k])) ++keepers_dropped;
  EXPECT_GT(keepers_dropped, 0u);  // the case is exercised
  EXPECT_EQ(with->set_aside.size(), with->patches_dropped + with->patches_near_copies);
  // The copies left out are those of keepers stitched; the others were stitched or dropped.
  EXPECT_EQ(with->patches_near_copies, copies.size() - keepers_dropped) << "a copy of a dropped patch was left out";
}

// The stitch works on the cells around the patches only (build_track_tile's part of the grid),
// and makes the tile the whole grid's stitch makes, byte for byte: a trail leaving across the
// tile's border, two crossing it, the lap tile that drops patches, a 0.02 m tile refined when
// read, and a patch that only its box brings to the tile.
TEST(StitchTile, ThePartOfTheGridAroundThePatchesStitchesAsTheWholeGrid) {
  auto same = [](const std::vector<float>& h, std::uint32_t cells, double ox, double oy, const std::vector<TrackPatch>& ps, double res) {
    std::vector<std::uint8_t> blob;
    auto part = build_track_tile(h, cells, 1.0, ox, oy, ps, res, false, &blob);
    auto whole = build_track_tile(h, cells, 1.0, ox, oy, ps, res, true);
    ASSERT_TRUE(part) << part.error().message;
    ASSERT_TRUE(whole) << whole.error().message;
    EXPECT_TRUE(blob == encode_track_tile(*part));  // the encoding the build checked
    EXPECT_GT(part->replaced.size(), 0u);
    EXPECT_EQ(part->replaced, whole->replaced);
    EXPECT_EQ(part->patches_dropped, whole->patches_dropped);
    EXPECT_TRUE(encode_track_tile(*part) == encode_track_tile(*whole));
  };
  const std::vector<float> h = tile_heights(64);
  same(h, 64, 1000, 2000, trail(1020, 2030, 120), 0.1);
  std::vector<TrackPatch> across = trail(1002, 2010, 120);
  for (TrackPatch p : trail(1002, 2010, 120)) {  // the same chain turned a quarter about (1032, 2032)
    for (Point2& c : p.quad.corners) c = {1032 - (c.y - 2032), 2032 + (c.x - 1032)};
    across.push_back(p);
  }
  same(h, 64, 1000, 2000, across, 0.1);
  same(h, 64, 1000, 2000, trail(1020, 2030, 120), 0.02);
  auto lap = lap_tile();
  ASSERT_TRUE(lap) << lap.error().message;
  ASSERT_EQ(lap->set.spacing_m, 1.0);
  same(lap->heights, lap->set.cells, lap->set.origin_x, lap->set.origin_y, lap->set.patches, 0.1);
  // A patch whose box reaches the tile while its quad lies beside the corner (the trail writer
  // gives it to every tile its box reaches): nothing to stitch, the tile keeps it and no mesh.
  TrackPatch beside;
  beside.quad.corners = {Point2{999.0, 1999.6}, Point2{999.6, 1999.0}, Point2{1000.1, 1999.1}, Point2{999.1, 2000.1}};
  beside.depth_m = 0.05;
  auto part = build_track_tile(h, 64, 1.0, 1000, 2000, {beside}, 0.1);
  auto whole = build_track_tile(h, 64, 1.0, 1000, 2000, {beside}, 0.1, true);
  ASSERT_TRUE(part) << part.error().message;
  ASSERT_TRUE(whole) << whole.error().message;
  EXPECT_TRUE(part->mesh.triangles.empty());
  EXPECT_EQ(all_patches(*part).size(), 1u);
  EXPECT_TRUE(encode_track_tile(*part) == encode_track_tile(*whole));
}

}  // namespace
}  // namespace furrow::tracks

namespace furrow::tracks {
namespace {

double terrain_at(const std::vector<float>& h, std::uint32_t cells, double ox, double oy, double x, double y) {
  const std::uint32_t n = cells + 1;
  const double fx = x - ox, fy = y - oy;
  const auto i = std::min<std::uint32_t>(static_cast<std::uint32_t>(fx), cells - 1), j = std::min<std::uint32_t>(static_cast<std::uint32_t>(fy), cells - 1);
  const double u = fx - i, v = fy - j;
  const double h00 = h[j * n + i], h10 = h[j * n + i + 1], h01 = h[(j + 1) * n + i], h11 = h[(j + 1) * n + i + 1];
  return u >= v ? h00 + u * (h10 - h00) + v * (h11 - h10) : h00 + v * (h01 - h00) + u * (h11 - h01);
}

// A 0.02 m tile with a tread, read at a renderer's middle level of detail (refined to 0.1 m): a
// valid height field with no patch edge over 0.1 m, far fewer triangles than the full refinement,
// its new vertices on terrain plus the patches' cut without the tread (0.1 m edges would alias
// its 5 cm lugs); tread_points finds the tread under the floor's vertices, with the depth the
// displacement prints there, and none off the ruts.
TEST(TrackTileRefine, MiddleLevelLeavesTheTreadToTheNormalMap) {
  const auto heights = tile_heights(64);
  std::vector<TrackPatch> patches = trail(1020, 2030, 120);
  for (auto& p : patches) p.groove_m = 0.012;
  auto tile = build_track_tile(heights, 64, 1.0, 1000, 2000, patches, 0.02);
  ASSERT_TRUE(tile) << tile.error().message;
  const TileMesh full = tile_mesh(*tile, heights);
  const TileMesh mid = tile_mesh(*tile, heights, true, 0.1);
  const TileMesh stored = tile_mesh(*tile, heights, true, kCoarseEdge_m);
  EXPECT_EQ(stored.mesh.triangles.size(), tile_mesh(*tile, heights, false).mesh.triangles.size());
  EXPECT_LT(mid.mesh.triangles.size() * 10, full.mesh.triangles.size());
  EXPECT_GT(mid.mesh.triangles.size(), stored.mesh.triangles.size());
  const TriMesh grid = grid_mesh(heights, 65, 65, 1.0, 1.0, 1000, 2000);
  const MeshReport rep = check_height_field(mid.mesh, border_edges(grid));
  ASSERT_TRUE(rep.ok) << rep.message;
  std::size_t long_edges = 0, edges = 0;
  for (std::size_t t = 0; t < mid.mesh.triangles.size(); ++t) {
    if (mid.label[t] != 2) continue;
    for (int k = 0; k < 3; ++k) {
      const Vec3 &a = mid.mesh.vertices[mid.mesh.triangles[t][static_cast<std::size_t>(k)]],
                 &b = mid.mesh.vertices[mid.mesh.triangles[t][static_cast<std::size_t>((k + 1) % 3)]];
      ++edges;
      long_edges += std::hypot(a.x - b.x, a.y - b.y) > 0.1 * (1 + 1e-9);
    }
  }
  EXPECT_LE(static_cast<double>(long_edges), 1e-3 * static_cast<double>(edges));
  std::vector<PatchField> plain, treaded;
  for (const auto& p : tile->patches) {
    treaded.push_back(track_field(p));
    plain.push_back(treaded.back());
    plain.back().tread = {};
  }
  auto cut = [](const std::vector<PatchField>& fields, Point2 q) {
    double d = 0;
    for (const auto& f : fields) d = deeper_wins(d, f.at(q));
    return d;
  };
  const std::size_t first_new = 65 * 65 + tile->mesh.vertices.size();
  std::size_t checked = 0, tread_differs = 0;
  for (std::size_t v = first_new; v < mid.mesh.vertices.size(); v += 13) {
    const Vec3& p = mid.mesh.vertices[v];
    const double without = cut(plain, {p.x, p.y});
    if (without == 0) continue;  // the seam
    EXPECT_NEAR(p.z, terrain_at(heights, 64, 1000, 2000, p.x, p.y) + without, 1e-5) << "vertex " << v;
    tread_differs += std::abs(cut(treaded, {p.x, p.y}) - without) > 1e-4;
    ++checked;
  }
  EXPECT_GT(checked, 100u);
  EXPECT_GT(tread_differs, checked / 10) << "(the tread would have moved these)";
  const std::vector<TreadPoint> tread = tread_points(*tile, mid.mesh);
  ASSERT_EQ(tread.size(), mid.mesh.vertices.size());
  std::size_t on_floor = 0;
  for (std::size_t v = 0; v < tread.size(); ++v) {
    const Vec3& p = mid.mesh.vertices[v];
    if (tread[v].depth_m > 0) {
      ++on_floor;
      EXPECT_LE(tread[v].depth_m, 0.012 + 1e-12);
      EXPECT_LT(cut(plain, {p.x, p.y}), 0) << "a tread only on a rut's floor";
      EXPECT_NEAR(std::hypot(tread[v].dir_x, tread[v].dir_y), 1.0, 1e-9);
    }
  }
  EXPECT_GT(on_floor, 1000u);
  EXPECT_LT(on_floor, tread.size() / 2);
  EXPECT_TRUE(tread_points(*build_track_tile(heights, 64, 1.0, 1000, 2000, trail(1020, 2030, 120), 0.02), mid.mesh).empty());
}

// A renderer's level of detail inside a tile: refinement graded by a field of edge lengths (here
// 1 % of the distance to a camera over the trail, as furrow fly asks for 4 px edges). The mesh is
// a valid height field (no crack where the grade changes: LEPP splits across every longest
// edge), each patch triangle is no longer than the field at its centroid wants, the tile's
// resolution is reached under the camera, the mesh is a fraction of the full refinement's, new
// vertices lie on terrain plus the cut without the tread (left to the normal map), and a
// constant field is the uniform refinement exactly.
TEST(TrackTileRefine, GradedByAFieldFineNearTheCameraValidAndConforming) {
  const auto heights = tile_heights(64);
  std::vector<TrackPatch> patches = trail(1020, 2030, 120);
  for (auto& p : patches) p.groove_m = 0.012;
  auto tile = build_track_tile(heights, 64, 1.0, 1000, 2000, patches, 0.02);
  ASSERT_TRUE(tile) << tile.error().message;
  const double cx = 1040, cy = 2030 + 3 * std::sin(0.02 * 40);  // over the trail's centre line
  const EdgeField field = [&](double x, double y) { return 0.01 * std::hypot(x - cx, y - cy); };
  const TileMesh graded = graded_tile_mesh(*tile, heights, field);
  const TileMesh again = graded_tile_mesh(*tile, heights, field);
  ASSERT_EQ(graded.mesh.triangles, again.mesh.triangles);
  const TileMesh full = tile_mesh(*tile, heights);
  const TileMesh stored = tile_mesh(*tile, heights, false);
  EXPECT_LT(graded.mesh.triangles.size() * 5, full.mesh.triangles.size());
  EXPECT_GT(graded.mesh.triangles.size(), stored.mesh.triangles.size());
  const TriMesh grid = grid_mesh(heights, 65, 65, 1.0, 1.0, 1000, 2000);
  const MeshReport rep = check_height_field(graded.mesh, border_edges(grid));
  ASSERT_TRUE(rep.ok) << rep.message;
  const MeshReport cg = cgal_check(graded.mesh, 64.0 * 64.0, 1);
  EXPECT_TRUE(cg.ok) << cg.message;
  std::size_t tris = 0, too_long = 0, near_camera = 0;
  double near_longest = 0;
  for (std::size_t t = 0; t < graded.mesh.triangles.size(); ++t) {
    if (graded.label[t] != 2) continue;
    const auto& c = graded.mesh.triangles[t];
    const Vec3 &a = graded.mesh.vertices[c[0]], &b = graded.mesh.vertices[c[1]], &d = graded.mesh.vertices[c[2]];
    const double longest = std::max({std::hypot(a.x - b.x, a.y - b.y), std::hypot(b.x - d.x, b.y - d.y), std::hypot(d.x - a.x, d.y - a.y)});
    const double mx = (a.x + b.x + d.x) / 3, my = (a.y + b.y + d.y) / 3;
    ++tris;
    too_long += longest > std::clamp(field(mx, my), 0.02, kCoarseEdge_m) * (1 + 1e-9);
    if (std::hypot(mx - cx, my - cy) < 1.5) ++near_camera, near_longest = std::max(near_longest, longest);
  }
  EXPECT_LE(static_cast<double>(too_long), 2e-3 * static_cast<double>(tris)) << "of " << tris;
  EXPECT_GT(near_camera, 1000u);
  EXPECT_LE(near_longest, 0.02 * 3);  // (but for an edge left long along a sliver)
  std::vector<PatchField> plain;
  for (const auto& p : tile->patches) plain.push_back(track_field(p)), plain.back().tread = {};
  const std::size_t first_new = 65 * 65 + tile->mesh.vertices.size();
  std::size_t checked = 0;
  for (std::size_t v = first_new; v < graded.mesh.vertices.size(); v += 13) {
    const Vec3& p = graded.mesh.vertices[v];
    double d = 0;
    for (const auto& f : plain) d = deeper_wins(d, f.at({p.x, p.y}));
    if (d == 0) continue;  // the seam
    EXPECT_NEAR(p.z, terrain_at(heights, 64, 1000, 2000, p.x, p.y) + d, 1e-5) << "vertex " << v;
    ++checked;
  }
  EXPECT_GT(checked, 100u);
  // A constant field is the uniform refinement; one at the stored edge is the stored mesh.
  const TileMesh constant = graded_tile_mesh(*tile, heights, [](double, double) { return 0.1; });
  const TileMesh uniform = tile_mesh(*tile, heights, true, 0.1);
  EXPECT_EQ(constant.mesh.triangles, uniform.mesh.triangles);
  ASSERT_EQ(constant.mesh.vertices.size(), uniform.mesh.vertices.size());
  for (std::size_t v = 0; v < constant.mesh.vertices.size(); ++v) {  // (0.1 m: the uniform mesh leaves the tread out too)
    EXPECT_EQ(constant.mesh.vertices[v].x, uniform.mesh.vertices[v].x);
    EXPECT_EQ(constant.mesh.vertices[v].y, uniform.mesh.vertices[v].y);
    EXPECT_EQ(constant.mesh.vertices[v].z, uniform.mesh.vertices[v].z);
  }
  EXPECT_EQ(graded_tile_mesh(*tile, heights, [](double, double) { return 1.0; }).mesh.triangles, stored.mesh.triangles);
  EXPECT_EQ(graded_tile_mesh(*tile, heights, [](double, double) { return std::nan(""); }).mesh.triangles, stored.mesh.triangles);
}

// Tiles finer than kCoarseEdge_m store the coarse stitch and refine it when read: the refined
// mesh is a valid height field (our check and CGAL's), its patch edges are at the resolution,
// its new vertices lie on terrain + displacement, it is the same every time, neighbouring tiles
// refine their shared border to the same points, and the blob does not grow with resolution.
TEST(TrackTileRefine, RefinedMeshIsValidAtItsResolutionOnTheSurfaceAndConforming) {
  const auto heights = tile_heights(64);
  // A trail, a second pass 3 cm to the side, and a crossing one; across the east border.
  std::vector<TrackPatch> patches = trail(1020, 2030, 120);
  for (auto p : trail(1020, 2030.03, 120)) p.depth_m = 0.08, patches.push_back(p);
  for (auto p : trail(1025, 2010, 60)) {
    for (auto& c : p.quad.corners) c = {1025 + (c.y - 2010) * 0.6 + (c.x - 1025) * 0.8, 2010 + (c.y - 2010) * 0.8 - (c.x - 1025) * 0.6};
    patches.push_back(p);
  }
  std::vector<std::size_t> blob_bytes;
  std::vector<std::size_t> refined_triangles;
  for (double res : {0.1, 0.05, 0.02}) {
    auto tile = build_track_tile(heights, 64, 1.0, 1000, 2000, patches, res);
    ASSERT_TRUE(tile) << res << ": " << tile.error().message;
    EXPECT_NEAR(tile->refine_m, res, 1e-9);
    const auto blob = encode_track_tile(*tile);
    blob_bytes.push_back(blob.size());
    EXPECT_TRUE(check_track_tile(blob, heights)) << res;  // checks the refined mesh too
    const TileMesh tm = tile_mesh(*tile, heights);
    const TileMesh again = tile_mesh(*tile, heights);
    ASSERT_EQ(tm.mesh.triangles, again.mesh.triangles);
    const TriMesh grid = grid_mesh(heights, 65, 65, 1.0, 1.0, 1000, 2000);
    const MeshReport rep = check_height_field(tm.mesh, border_edges(grid));
    ASSERT_TRUE(rep.ok) << res << ": " << rep.message;
    if (res == 0.05) {
      const MeshReport cg = cgal_check(tm.mesh, 64.0 * 64.0, 1);
      EXPECT_TRUE(cg.ok) << cg.message;
    }
    // Patch edges at the resolution.
    std::size_t edges = 0, long_edges = 0, patch_tris = 0;
    double longest = 0;
    for (std::size_t t = 0; t < tm.mesh.triangles.size(); ++t) {
      if (tm.label[t] != 2) continue;
      ++patch_tris;
      for (int k = 0; k < 3; ++k) {
        const Vec3 &a = tm.mesh.vertices[tm.mesh.triangles[t][static_cast<std::size_t>(k)]],
                   &b = tm.mesh.vertices[tm.mesh.triangles[t][static_cast<std::size_t>((k + 1) % 3)]];
        ++edges;
        const double l = std::hypot(a.x - b.x, a.y - b.y);
        if (l > res * (1 + 1e-9)) ++long_edges, longest = std::max(longest, l);
      }
    }
    // Except along slivers of the stored mesh thinner than a 32-bit float's step, where no split
    // point keeps the mesh float-safe: a few in ten thousand, reported, and short still.
    EXPECT_LE(static_cast<double>(long_edges), 1e-3 * static_cast<double>(edges)) << res << " (of " << edges << ")";
    EXPECT_LE(longest, 3 * res) << res;
    EXPECT_LE(long_edges, 2u * tm.edges_left_long) << res;  // each left edge counted once, from either side
    refined_triangles.push_back(patch_tris);
    // New vertices (beyond the coarse mesh's) lie on the surface: terrain plus the deepest cut.
    std::vector<PatchField> fields;
    for (const auto& p : tile->patches) fields.push_back(track_field(p));
    const std::size_t first_new = 65 * 65 + tile->mesh.vertices.size();
    std::size_t checked = 0;
    for (std::size_t v = first_new; v < tm.mesh.vertices.size(); v += 97) {
      const Vec3& p = tm.mesh.vertices[v];
      double d = 0;
      bool any = false, seam = true;
      for (const auto& f : fields) {
        const double x = f.at({p.x, p.y});
        if (x != 0) seam = false;
        d = !any ? x : ((d < 0 || x < 0) ? std::min(d, x) : std::max(d, x));
        any = true;
      }
      const double want = terrain_at(heights, 64, 1000, 2000, p.x, p.y) + d;
      if (!seam) {
        EXPECT_NEAR(p.z, want, 1e-5) << "vertex " << v;
        ++checked;
      }
    }
    EXPECT_GT(checked, 10u);
  }
  // The blob holds the coarse stitch: the same size whatever the resolution; the mesh read
  // from it grows as the resolution squared.
  EXPECT_EQ(blob_bytes[0], blob_bytes[2]);
  EXPECT_GT(static_cast<double>(refined_triangles[2]), 15.0 * static_cast<double>(refined_triangles[0]));
  // The tile to the east: the trail's part there, refined; both tiles put the same points on
  // their shared border (x = 1064).
  auto west = build_track_tile(heights, 64, 1.0, 1000, 2000, patches, 0.05);
  auto east = build_track_tile(tile_heights(64), 64, 1.0, 1064, 2000, patches, 0.05);
  ASSERT_TRUE(west && east);
  auto border_points = [](const TileMesh& tm) {
    std::vector<std::pair<double, double>> out;
    for (const auto& v : tm.mesh.vertices)
      if (v.x == 1064.0) out.emplace_back(v.y, 0);
    std::sort(out.begin(), out.end());
    return out;
  };
  const auto pw = border_points(tile_mesh(*west, heights)), pe = border_points(tile_mesh(*east, tile_heights(64)));
  EXPECT_GT(pw.size(), 65u + 10u);  // more than the grid's points: the ruts cross there
  EXPECT_EQ(pw, pe);
}

}  // namespace
}  // namespace furrow::tracks

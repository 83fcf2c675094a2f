// Worlds on a PostgreSQL server that many hosts share: the store behind TerrainDb, push and
// pull, the merge rules that make concurrent writers' order irrelevant, change notifications,
// and the faults (bad locations, a server restarted under a writer). Each test binary starts its
// own private server (pg_server.h); these tests fail when it cannot start.

#include <gtest/gtest.h>

#include <algorithm>
#include <random>
#include <set>
#include <atomic>
#include <thread>

#include "furrow/terrain_db/copy.h"
#include "furrow/terrain_db/database.h"
#include "furrow/terrain_db/grid_layers.h"
#include "furrow/terrain_db/pyramid.h"
#include "furrow/terrain_db/verify.h"
#include "furrow/streaming/layer_loaders.h"
#include "furrow/streaming/pager.h"
#include "furrow/tracks/track_tile.h"
#include "furrow/vehicles/drive.h"
#include "furrow/vehicles/trail.h"
#include "layers_support.h"
#include "pg_server.h"
#include "ramp_world.h"
#include "test_support.h"

namespace furrow {
namespace {

namespace fs = std::filesystem;
using test::PgServer;
using veh::Point;

#define REQUIRE_SERVER()                                                             \
  ASSERT_TRUE(PgServer::get().ok()) << "the private PostgreSQL server did not start: " \
                                    << PgServer::get().why()

// A world pushed to the server, by a name unique to the test.
std::string pushed_ramp(const test::TempDir& dir, const std::string& world, double slope = 0.02) {
  const fs::path file = test::make_ramp_world(dir / (world + ".furrow"), slope);
  const std::string url = PgServer::get().url(world);
  tdb::CopyOptions o;
  o.overwrite = true;
  auto r = tdb::copy_world(file, url, o);
  EXPECT_TRUE(r) << (r ? "" : r.error().message);
  return url;
}

// A pager that follows another host's commits on `url`: one worker, the track relief applied.
Result<std::unique_ptr<stream::Pager>> following_pager(const std::string& url, std::uint32_t max_queue = 4096) {
  stream::PagerConfig pc;
  pc.height_overlays.push_back(stream::make_relief_overlay());
  pc.workers = 1;
  pc.max_queue = max_queue;
  return stream::Pager::open(url, pc);
}

TEST(SharedWorld, PushVerifyPullGivesTheSameTiles) {
  REQUIRE_SERVER();
  test::TempDir dir;
  const fs::path file = test::make_ramp_world(dir / "a.furrow", 0.03);
  // Some tracks and relief, so that more than one layer travels.
  {
    auto db = tdb::TerrainDb::open(file, tdb::OpenMode::kReadWrite);
    ASSERT_TRUE(db);
    veh::TrailWriter trail(*db, {});
    std::array<Point, 2> back{Point{100, 200.5}, Point{100, 199.5}};
    for (int k = 1; k <= 20; ++k) {
      const std::array<Point, 2> front{Point{100 + 0.5 * k, 200.5}, Point{100 + 0.5 * k, 199.5}};
      ASSERT_TRUE(trail.lay(veh::wheel_patch(back, front, 0.05, 0.01, 0.2, 0.5 * k)));
      back = front;
    }
    ASSERT_TRUE(trail.flush_all());
  }
  const std::string url = PgServer::get().url("push_pull");
  tdb::CopyOptions o;
  o.overwrite = true;
  auto pushed = tdb::copy_world(file, url, o);
  ASSERT_TRUE(pushed) << pushed.error().message;
  EXPECT_GE(pushed->layers, 3u);  // height, tracks, relief

  tdb::VerifyOptions vo;
  vo.layers = &test::world_layers();
  auto v = tdb::verify_world(url, vo);
  ASSERT_TRUE(v) << v.error().message;
  EXPECT_TRUE(v->ok) << (v->errors.empty() ? "" : v->errors.front());
  EXPECT_EQ(v->tiles_checked, pushed->tiles);

  auto server = tdb::TerrainDb::open(url);
  ASSERT_TRUE(server) << server.error().message;
  EXPECT_TRUE(server->shared());
  EXPECT_TRUE(server->meta().complete);
  auto file_db = tdb::TerrainDb::open(file);
  ASSERT_TRUE(file_db);
  EXPECT_EQ(server->meta().width, file_db->meta().width);
  EXPECT_EQ(server->meta().spacing_x_m, file_db->meta().spacing_x_m);
  auto h1 = server->height_at(123.4, 321.0), h2 = file_db->height_at(123.4, 321.0);
  ASSERT_TRUE(h1 && h2);
  EXPECT_EQ(*h1, *h2);

  const fs::path back = dir / "back.furrow";
  auto pulled = tdb::copy_world(url, back);
  ASSERT_TRUE(pulled) << pulled.error().message;
  EXPECT_EQ(pulled->digest, pushed->digest);
  auto back_db = tdb::TerrainDb::open(back);
  ASSERT_TRUE(back_db);
  auto d = tdb::world_digest(*back_db), d0 = tdb::world_digest(*file_db);
  ASSERT_TRUE(d && d0);
  EXPECT_EQ(*d, *d0);

  // A second push over the same name is refused unless told to replace it.
  auto again = tdb::copy_world(file, url);
  ASSERT_FALSE(again);
  EXPECT_NE(again.error().message.find("already exists"), std::string::npos) << again.error().message;
}

TEST(SharedWorld, BadLocationsFailWithAClearError) {
  REQUIRE_SERVER();
  test::TempDir dir;
  pushed_ramp(dir, "bad_locations");
  const PgServer& s = PgServer::get();
  struct Case {
    std::string url, says;
  };
  const Case cases[] = {
      {s.url("no_such_world"), "has no world 'no_such_world'"},
      {s.url("bad_locations", "postgres"), "is not a furrow store"},
      {"postgresql:///furrow?host=" + s.dir().string() + "&user=nobody&world=x", "cannot connect"},
      {"postgresql:///furrow?host=" + (dir / "nowhere").string() + "&world=x", "cannot connect"},
      {"postgresql:///no_such_db?host=" + s.dir().string() + "&user=postgres&world=x", "cannot connect"},
      {s.url("bad name!"), "world name"},
      {"postgresql:///furrow?host=" + s.dir().string() + "&user=" + PgServer::kPasswordRole + "&password=wrong&world=bad_locations",
       "password authentication failed"},
  };
  for (const Case& c : cases) {
    auto db = tdb::TerrainDb::open(c.url);
    ASSERT_FALSE(db) << c.url;
    EXPECT_NE(db.error().message.find(c.says), std::string::npos) << c.url << ": " << db.error().message;
    EXPECT_EQ(db.error().message.find('\n'), std::string::npos) << db.error().message;
  }
  // The right password authenticates (the role may read nothing: then another error).
  auto right = tdb::TerrainDb::open("postgresql:///furrow?host=" + s.dir().string() + "&user=" + PgServer::kPasswordRole + "&password=" +
                                    PgServer::kPassword + "&world=bad_locations");
  if (!right) {
    EXPECT_EQ(right.error().message.find("password authentication failed"), std::string::npos) << right.error().message;
  }
  // Read-only opens refuse writes; nothing changes.
  auto ro = tdb::TerrainDb::open(s.url("bad_locations"));
  ASSERT_TRUE(ro);
  auto before = tdb::world_digest(*ro);
  tdb::TileWrite w;
  w.layer = tdb::Layer::kRelief;
  w.id = {0, 0, 0};
  w.blob = {1, 2, 3};
  EXPECT_FALSE(ro->write_tiles({&w, 1}));
  auto after = tdb::world_digest(*ro);
  ASSERT_TRUE(before && after);
  EXPECT_EQ(*before, *after);
}

// libpq's other two ways to name a server: keyword/value pairs (quoted values too) and the
// environment (PGHOST, PGDATABASE, PGUSER) under a keyword string or URL that names only the
// world. Each opens the world the URL opens; a password in one is never shown; a malformed or
// unknown keyword is one line naming it; a file whose name merely has an '=' stays a file.
TEST(SharedWorld, KeywordStringsAndTheEnvironmentNameAServerToo) {
  REQUIRE_SERVER();
  test::TempDir dir;
  const PgServer& s = PgServer::get();
  const std::string url = pushed_ramp(dir, "keywords");
  auto by_url = tdb::TerrainDb::open(url);
  ASSERT_TRUE(by_url) << by_url.error().message;
  auto want = tdb::world_digest(*by_url);
  ASSERT_TRUE(want);
  const std::string host = s.dir().string();
  for (const std::string& loc : {"host=" + host + " dbname=furrow user=postgres world=keywords",
                                 "  host = '" + host + "'\tdbname='furrow' user=postgres world = 'keywords' "}) {
    EXPECT_TRUE(tdb::is_server_location(loc)) << loc;
    auto db = tdb::TerrainDb::open(loc);
    ASSERT_TRUE(db) << loc << ": " << db.error().message;
    EXPECT_TRUE(db->shared());
    auto got = tdb::world_digest(*db);
    ASSERT_TRUE(got);
    EXPECT_EQ(*got, *want) << loc;
  }
  {
    // Everything but the world from the environment, as psql takes it.
    struct Env {
      const char* name;
      std::optional<std::string> old;
    };
    std::vector<Env> saved;
    for (const char* n : {"PGHOST", "PGDATABASE", "PGUSER"}) {
      const char* v = std::getenv(n);
      saved.push_back({n, v ? std::optional<std::string>(v) : std::nullopt});
    }
    ::setenv("PGHOST", host.c_str(), 1);
    ::setenv("PGDATABASE", "furrow", 1);
    ::setenv("PGUSER", "postgres", 1);
    for (const char* loc : {"world=keywords", "postgresql://?world=keywords", "postgresql:///?world=keywords"}) {
      auto db = tdb::TerrainDb::open(loc);
      ASSERT_TRUE(db) << loc << ": " << db.error().message;
      auto got = tdb::world_digest(*db);
      ASSERT_TRUE(got);
      EXPECT_EQ(*got, *want) << loc;
    }
    for (const Env& e : saved) {
      if (e.old) ::setenv(e.name, e.old->c_str(), 1);
      else ::unsetenv(e.name);
    }
  }
  // A wrong password: refused in one line that does not show it, quoted or not.
  for (const std::string& pw : {std::string("wrong"), std::string("'wrong one'")}) {
    const std::string loc = "host=" + host + " dbname=furrow user=" + PgServer::kPasswordRole + " password=" + pw + " world=keywords";
    auto db = tdb::TerrainDb::open(loc);
    ASSERT_FALSE(db) << loc;
    EXPECT_NE(db.error().message.find("password authentication failed"), std::string::npos) << db.error().message;
    EXPECT_EQ(db.error().message.find("wrong"), std::string::npos) << db.error().message;
    EXPECT_EQ(db.error().message.find('\n'), std::string::npos) << db.error().message;
  }
  struct Case {
    std::string loc, says;
  };
  const Case bad[] = {
      {"host=" + host + " dbnme=furrow world=keywords", "dbnme"},
      {"host=" + host + " dbname=furrow world=keywords password='unterminated", "cannot read the connection string"},
      {"host=" + host + " dbname=furrow world=bad name", "cannot read the connection string"},
      {"host=" + host + " dbname=furrow user=postgres world=no_such", "has no world 'no_such'"},
      {"host=" + host + " dbname=furrow user=postgres world=a/b", "world name"},
      // A misspelt first keyword: libpq's error, not a file named after the password.
      {"hots=" + host + " dbname=furrow password=unterminated world=keywords", "hots"},
      {"host='" + host + "'sslpassword=unterminated dbname=nodb world=keywords", "cannot connect"},
  };
  for (const Case& c : bad) {
    auto db = tdb::TerrainDb::open(c.loc);
    ASSERT_FALSE(db) << c.loc;
    EXPECT_NE(db.error().message.find(c.says), std::string::npos) << c.loc << ": " << db.error().message;
    EXPECT_EQ(db.error().message.find("unterminated"), std::string::npos) << db.error().message;  // a password stays unshown
    EXPECT_EQ(db.error().message.find('\n'), std::string::npos) << db.error().message;
  }
  // Names with an '=' that are not libpq's keywords are files.
  for (const std::string& f : {std::string("w=1.furrow"), std::string("./host=x.furrow"), (dir / "a b=c.furrow").string(), std::string("hots=x")})
    EXPECT_FALSE(tdb::is_server_location(f)) << f;
  const fs::path eq = test::make_ramp_world(dir / "slope=2.furrow", 0.02);
  auto file = tdb::TerrainDb::open(eq);
  ASSERT_TRUE(file) << file.error().message;
  EXPECT_FALSE(file->shared());
}

// A random patch on the ramp's tile (0, 0), some in one small area so that sets overlap.
tracks::TrackPatch random_patch(std::mt19937& rng, int k) {
  std::uniform_real_distribution<double> x(20, 230), y(20, 230), angle(0, 6.283185307179586), depth(0.01, 0.08);
  const double cx = k % 3 == 0 ? 100 + (k % 7) : x(rng), cy = k % 3 == 0 ? 100 + (k % 5) : y(rng), a = angle(rng);
  const double ux = std::cos(a), uy = std::sin(a);
  const std::array<Point, 2> back{Point{cx - 0.25 * ux - 0.4 * uy, cy - 0.25 * uy + 0.4 * ux},
                                  Point{cx - 0.25 * ux + 0.4 * uy, cy - 0.25 * uy - 0.4 * ux}};
  const std::array<Point, 2> front{Point{cx + 0.25 * ux - 0.4 * uy, cy + 0.25 * uy + 0.4 * ux},
                                   Point{cx + 0.25 * ux + 0.4 * uy, cy + 0.25 * uy - 0.4 * ux}};
  tracks::TrackPatch p = veh::wheel_patch(back, front, depth(rng), 0.01, 0.2, 0.5 * k);
  p.ground_passes = static_cast<std::uint32_t>(k % 4);
  return p;
}

// Merging is commutative, associative and idempotent: the same patch sets (24 patches in six
// overlapping sets) applied in three random orders, one set twice, through the same merge the trail writer installs, give one tile hash.
TEST(SharedWorld, TrackMergesGiveOneTileWhateverTheOrder) {
  test::TempDir dir;
  const fs::path file = test::make_ramp_world(dir / "m.furrow", 0.02);
  auto db = tdb::TerrainDb::open(file);
  ASSERT_TRUE(db);
  auto h = db->read_height({0, 0, 0});
  ASSERT_TRUE(h);
  const std::vector<float> heights = tracks::tile_heights_m(*h);
  std::mt19937 rng(7);
  std::vector<tracks::TrackPatch> all;
  for (int k = 0; k < 24; ++k) all.push_back(random_patch(rng, k));
  // Six hosts' sets, overlapping (each patch in one or two sets).
  std::vector<std::vector<std::uint8_t>> sets;
  for (int s = 0; s < 6; ++s) {
    std::vector<tracks::TrackPatch> mine;
    for (int k = 0; k < 24; ++k)
      if (k % 6 == s || ((k + 1) % 6 == s && k % 2 == 0)) mine.push_back(all[static_cast<std::size_t>(k)]);
    std::shuffle(mine.begin(), mine.end(), rng);
    auto t = tracks::build_track_tile(heights, 256, 1.0, 0, 0, mine, 0.25);
    ASSERT_TRUE(t) << t.error().message;
    sets.push_back(tracks::encode_track_tile(*t));
  }
  auto reference = tracks::build_track_tile(heights, 256, 1.0, 0, 0, all, 0.25);
  ASSERT_TRUE(reference);
  ASSERT_EQ(reference->patches_dropped, 0u);
  const std::string want = tracks::blob_hash_hex(tracks::encode_track_tile(*reference));
  for (int trial = 0; trial < 3; ++trial) {
    std::vector<std::size_t> order;
    for (std::size_t s = 0; s < sets.size(); ++s) order.push_back(s);
    order.push_back(static_cast<std::size_t>(trial) % sets.size());  // one set applied twice
    std::shuffle(order.begin(), order.end(), rng);
    std::vector<std::uint8_t> stored = sets[order[0]];
    for (std::size_t k = 1; k < order.size(); ++k) {
      auto m = tracks::merge_track_tiles(stored, sets[order[k]], heights, 0.25);
      ASSERT_TRUE(m) << m.error().message;
      stored = std::move(m->blob);
    }
    EXPECT_EQ(tracks::blob_hash_hex(stored), want) << "trial " << trial;
    // Idempotent: merging what is stored with itself, or with any set already in it, changes nothing.
    auto self = tracks::merge_track_tiles(stored, stored, heights, 0.25);
    ASSERT_TRUE(self);
    EXPECT_FALSE(self->merged);
    EXPECT_EQ(self->blob, stored);
  }
  // Relief: the deeper wins and the larger coverage, whatever the order.
  tdb::ReliefTile a{3, 1, {0, -5, -2}, {0, 10, 200}}, b{3, 1, {-4, -1, 0}, {90, 40, 0}};
  auto ab = tdb::merge_relief_tiles(tdb::encode_relief_tile(a), tdb::encode_relief_tile(b));
  auto ba = tdb::merge_relief_tiles(tdb::encode_relief_tile(b), tdb::encode_relief_tile(a));
  ASSERT_TRUE(ab && ba);
  EXPECT_EQ(*ab, *ba);
  auto r = tdb::decode_relief_tile(*ab);
  ASSERT_TRUE(r);
  EXPECT_EQ(r->depth_mm, (std::vector<std::int16_t>{-4, -5, -2}));
  EXPECT_EQ(r->coverage, (std::vector<std::uint8_t>{90, 40, 200}));
  auto again = tdb::merge_relief_tiles(*ab, tdb::encode_relief_tile(a));  // idempotent
  ASSERT_TRUE(again);
  EXPECT_EQ(tdb::decode_relief_tile(*again)->coverage, r->coverage);
}

// Lays patches through a trail writer on its own connection and writes them.
void lay_all(tdb::TerrainDb& db, const std::vector<tracks::TrackPatch>& patches, veh::TrailStats* stats = nullptr) {
  veh::TrailOptions o;
  o.resolution_m = 0.25;
  veh::TrailWriter trail(db, o);
  for (const auto& p : patches) ASSERT_TRUE(trail.lay(p));
  ASSERT_TRUE(trail.flush_all()) << trail.last_error();
  if (stats) *stats = trail.stats();
}

// Hosts that never saw each other's patches write the same tile at once, each through its own
// connection: the server keeps the union, and its tile is the one a single writer laying every
// patch into an SQLite file stores (one canonical encoding whatever the backend).
TEST(SharedWorld, ConcurrentWritersMergeAndMatchASingleFileWriter) {
  REQUIRE_SERVER();
  test::TempDir dir;
  const std::string url = pushed_ramp(dir, "concurrent");
  std::mt19937 rng(11);
  std::vector<tracks::TrackPatch> all;
  for (int k = 0; k < 40; ++k) all.push_back(random_patch(rng, k));
  constexpr int kHosts = 4;
  std::vector<std::thread> hosts;
  std::vector<veh::TrailStats> stats(kHosts);
  for (int hst = 0; hst < kHosts; ++hst)
    hosts.emplace_back([&, hst] {
      auto db = tdb::TerrainDb::open(url, tdb::OpenMode::kReadWrite);
      ASSERT_TRUE(db) << db.error().message;
      std::vector<tracks::TrackPatch> mine;
      for (int k = hst; k < 40; k += kHosts) mine.push_back(all[static_cast<std::size_t>(k)]);
      lay_all(*db, mine, &stats[static_cast<std::size_t>(hst)]);
    });
  for (auto& t : hosts) t.join();
  // The writers after the first merged under the tile's lock, or left the tile to the last of
  // them to leave (it took their published patches in).
  std::uint64_t merged = 0, left = 0;
  for (const auto& s : stats) merged += s.tiles_merged, left += s.tiles_left_to_others;
  EXPECT_GE(merged + left, 1u);

  auto server = tdb::TerrainDb::open(url);
  ASSERT_TRUE(server);
  auto blob = server->read_blob(tdb::Layer::kTracks, {0, 0, 0});
  ASSERT_TRUE(blob);
  auto tile = tracks::decode_track_tile(*blob);
  ASSERT_TRUE(tile);
  EXPECT_EQ(tile->patches.size(), all.size());
  auto published = server->count_tiles(tdb::Layer::kTrackPatches, std::nullopt);  // every published patch stitched
  ASSERT_TRUE(published);
  EXPECT_EQ(published->total(), 0u);

  const fs::path single = test::make_ramp_world(dir / "single.furrow", 0.02);
  auto file_db = tdb::TerrainDb::open(single, tdb::OpenMode::kReadWrite);
  ASSERT_TRUE(file_db);
  std::vector<tracks::TrackPatch> shuffled = all;
  std::shuffle(shuffled.begin(), shuffled.end(), rng);
  lay_all(*file_db, shuffled);
  auto want = file_db->read_blob(tdb::Layer::kTracks, {0, 0, 0});
  ASSERT_TRUE(want);
  EXPECT_EQ(tracks::blob_hash_hex(*blob), tracks::blob_hash_hex(*want));
  // Relief too: every level's depths are the same in both. Coverage merges by the larger (each
  // host's is of its own patches and the pyramid of its own view), so the server's is at most
  // the single writer's (the union's) and has every sample it covers.
  for (std::uint32_t level = 0; level < server->meta().levels; ++level) {
    auto a = server->read_blob(tdb::Layer::kRelief, {level, 0, 0}), b = file_db->read_blob(tdb::Layer::kRelief, {level, 0, 0});
    ASSERT_TRUE(a && b) << "level " << level;
    auto ra = tdb::decode_relief_tile(*a), rb = tdb::decode_relief_tile(*b);
    ASSERT_TRUE(ra && rb) << "level " << level;
    EXPECT_EQ(ra->depth_mm, rb->depth_mm) << "level " << level;
    ASSERT_EQ(ra->coverage.size(), rb->coverage.size());
    std::size_t above = 0, missing = 0;
    for (std::size_t k = 0; k < ra->coverage.size(); ++k) {
      above += ra->coverage[k] > rb->coverage[k];
      missing += rb->coverage[k] >= 4 && ra->coverage[k] == 0;
    }
    EXPECT_EQ(above, 0u) << "level " << level;
    EXPECT_EQ(missing, 0u) << "level " << level;
  }
  tdb::VerifyOptions vo;
  vo.layers = &test::world_layers();
  auto v = tdb::verify_world(url, vo);
  ASSERT_TRUE(v);
  EXPECT_TRUE(v->ok) << (v->errors.empty() ? "" : v->errors.front());
}

// A host learns which tiles another host wrote from the notifications its commits send.
TEST(SharedWorld, CommitsNotifyTheOtherHostsOfTheirTileKeys) {
  REQUIRE_SERVER();
  test::TempDir dir;
  const std::string url = pushed_ramp(dir, "notify");
  auto a = tdb::TerrainDb::open(url, tdb::OpenMode::kReadWrite);
  auto b = tdb::TerrainDb::open(url);
  ASSERT_TRUE(a && b);
  auto none = b->poll_changes();
  ASSERT_TRUE(none);
  EXPECT_TRUE(none->empty());
  std::mt19937 rng(3);
  lay_all(*a, {random_patch(rng, 1), random_patch(rng, 2)});
  std::vector<tdb::TileChange> seen;
  for (int k = 0; k < 100 && seen.empty(); ++k) {
    auto c = b->poll_changes();
    ASSERT_TRUE(c);
    seen = *c;
    if (seen.empty()) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  const tdb::TileChange tracks_tile{tdb::Layer::kTracks, {0, 0, 0}};
  EXPECT_NE(std::find(seen.begin(), seen.end(), tracks_tile), seen.end());
  EXPECT_TRUE(std::any_of(seen.begin(), seen.end(), [](const tdb::TileChange& c) { return c.layer == tdb::Layer::kRelief; }));
  // The writer does not hear itself.
  auto own = a->poll_changes();
  ASSERT_TRUE(own);
  EXPECT_TRUE(own->empty());
}

// A commit of more tiles than one notification can name (payloads are at most 8000 bytes: the
// keys are split over several): 1,024 height tiles of a world of 16-cell tiles in one
// transaction, and the other host hears of every one.
TEST(SharedWorld, ACommitOfMoreKeysThanOneNotificationHoldsIsHeardWhole) {
  REQUIRE_SERVER();
  test::TempDir dir;
  tdb::WorldMeta m;
  m.width = m.height = 513;
  m.tile_size = 16;
  m.spacing_x_m = m.spacing_y_m = m.crs_spacing_x = m.crs_spacing_y = 1.0;
  m.levels = tdb::count_levels(513, 513, 16);
  m.source = "small tiles";
  const fs::path file = dir / "small.furrow";
  std::vector<tdb::TileWrite> writes;
  {
    auto db = tdb::TerrainDb::create(file, m);
    ASSERT_TRUE(db) << db.error().message;
    const tdb::LevelGrid g = db->grid(0);
    for (std::uint32_t ty = 0; ty < g.tiles_y; ++ty)
      for (std::uint32_t tx = 0; tx < g.tiles_x; ++tx) {
        const std::uint32_t w = g.tile_width(tx), h = g.tile_height(ty);
        std::vector<std::int32_t> q(std::size_t{w} * h, 5000 + static_cast<std::int32_t>(tx + ty));
        auto write = tdb::make_height_write(db->meta(), {0, tx, ty}, q, w, h);
        ASSERT_TRUE(write);
        writes.push_back(std::move(*write));
      }
    ASSERT_EQ(writes.size(), 1024u);
    ASSERT_TRUE(db->write_tiles(writes));
    ASSERT_TRUE(tdb::build_pyramid(*db));
    ASSERT_TRUE(db->set_complete(true));
  }
  const std::string url = PgServer::get().url("keys");
  tdb::CopyOptions co;
  co.overwrite = true;
  ASSERT_TRUE(tdb::copy_world(file, url, co));
  auto a = tdb::TerrainDb::open(url, tdb::OpenMode::kReadWrite);
  auto b = tdb::TerrainDb::open(url);
  ASSERT_TRUE(a && b);
  ASSERT_TRUE(b->poll_changes());
  ASSERT_TRUE(a->write_tiles(writes));  // one transaction, 1,024 keys
  std::set<tdb::TileId> heard;
  for (int k = 0; k < 300 && heard.size() < writes.size(); ++k) {
    auto c = b->poll_changes();
    ASSERT_TRUE(c) << c.error().message;
    for (const tdb::TileChange& change : *c)
      if (change.layer == tdb::Layer::kHeight) heard.insert(change.id);
    if (heard.size() < writes.size()) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  EXPECT_EQ(heard.size(), writes.size());
}

// A renderer's pager takes in what another host commits: the relief tile under the new ruts
// reloads the height tile it lowers (swapped while the old one stayed visible), the heights there
// come out lower, the tile's generation counts the swap, and the tracks change is listed for the
// track meshes. Nothing else is read again.
TEST(SharedWorld, APagerTakesInAnotherHostsTiles) {
  REQUIRE_SERVER();
  test::TempDir dir;
  const std::string url = pushed_ramp(dir, "pager_follow");
  auto pager = following_pager(url);
  ASSERT_TRUE(pager) << pager.error().message;
  stream::Viewer v;
  v.x_m = 103, v.y_m = 102, v.z_m = 3, v.dir_x = 0, v.dir_z = -1;
  (**pager).update({&v, 1});
  (**pager).drain();
  const tdb::TileId id{0, 0, 0};
  ASSERT_NE((**pager).find(id), nullptr);
  EXPECT_EQ((**pager).find(id)->generation, 0u);
  std::vector<double> before;
  for (double y = 98; y <= 106; y += 0.5)
    for (double x = 98; x <= 108; x += 0.5) before.push_back((**pager).height_at(x, y)->height_m);
  const std::uint64_t loaded_before = (**pager).stats().tiles_loaded;
  {
    auto other = tdb::TerrainDb::open(url, tdb::OpenMode::kReadWrite);
    ASSERT_TRUE(other);
    std::mt19937 rng(5);
    std::vector<tracks::TrackPatch> ruts;
    for (int k = 0; k < 12; k += 3) ruts.push_back(random_patch(rng, k));  // all near (100..106, 100..104)
    lay_all(*other, ruts);
  }
  for (int k = 0; k < 200 && (**pager).stats().tiles_reloaded == 0; ++k) {
    (**pager).update({&v, 1});
    (**pager).drain();
    if ((**pager).stats().tiles_reloaded == 0) std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  (**pager).update({&v, 1});
  const auto& st = (**pager).stats();
  EXPECT_GE(st.changes_seen, 2u);  // tracks and relief at least
  EXPECT_GE(st.tiles_reloaded, 1u);
  EXPECT_EQ(st.tiles_loaded, loaded_before);  // swapped in place, no other tile read again
  ASSERT_NE((**pager).find(id), nullptr);
  EXPECT_GE((**pager).find(id)->generation, 1u);
  const auto reloaded = (**pager).take_reloaded();
  EXPECT_NE(std::find(reloaded.begin(), reloaded.end(), id), reloaded.end());
  const auto changes = (**pager).take_changes();
  const tdb::TileChange tracks_tile{tdb::Layer::kTracks, id};
  EXPECT_NE(std::find(changes.begin(), changes.end(), tracks_tile), changes.end());
  EXPECT_TRUE((**pager).take_changes().empty());
  double deepest = 0;
  std::size_t k = 0;
  for (double y = 98; y <= 106; y += 0.5)
    for (double x = 98; x <= 108; x += 0.5) {
      const double now = (**pager).height_at(x, y)->height_m;
      EXPECT_LE(now, before[k] + 1e-9) << x << "," << y;  // relief only lowers
      deepest = std::min(deepest, now - before[k++]);
    }
  EXPECT_LT(deepest, -0.005);  // the ruts show
}

// Reloads keep to the queue's bound: with room for one request, a tile another host changed is
// read again only when the queue has room, and is read again all the same.
TEST(SharedWorld, ReloadsKeepToTheQueuesBound) {
  REQUIRE_SERVER();
  test::TempDir dir;
  const std::string url = pushed_ramp(dir, "pager_follow_bound");
  auto pager = following_pager(url, 1);
  ASSERT_TRUE(pager) << pager.error().message;
  stream::Viewer v;
  v.x_m = 103, v.y_m = 102, v.z_m = 3, v.dir_x = 0, v.dir_z = -1;
  const tdb::TileId id{0, 0, 0};
  for (int k = 0; k < 200 && (**pager).find(id) == nullptr; ++k) {
    (**pager).update({&v, 1});
    (**pager).drain();
  }
  ASSERT_NE((**pager).find(id), nullptr);
  {
    auto other = tdb::TerrainDb::open(url, tdb::OpenMode::kReadWrite);
    ASSERT_TRUE(other);
    std::mt19937 rng(7);
    std::vector<tracks::TrackPatch> ruts;
    for (int k = 0; k < 12; k += 3) ruts.push_back(random_patch(rng, k));
    lay_all(*other, ruts);
  }
  // A second viewer sweeping the rest of the world keeps the one place in the queue wanted.
  for (int k = 0; k < 300 && (**pager).stats().tiles_reloaded == 0; ++k) {
    stream::Viewer views[2] = {v, v};
    views[1].x_m = 20 + (k * 37) % 480, views[1].y_m = 20 + (k * 53) % 480, views[1].z_m = 2;
    (**pager).update(views);
    EXPECT_LE((**pager).stats().queue_depth, 1u);
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  EXPECT_GE((**pager).stats().tiles_reloaded, 1u);
  EXPECT_GE((**pager).find(id)->generation, 1u);
}

// A host's own edit of a tile stands against a change another host committed meanwhile (the
// reload in flight is dropped), is written back, and afterwards the tile follows the other host
// again: its next commit shows. (The edit once left the reload pending for good: the tile then
// never followed again.)
TEST(SharedWorld, AnEditStandsAndTheTileFollowsAgainAfter) {
  REQUIRE_SERVER();
  test::TempDir dir;
  const std::string url = pushed_ramp(dir, "pager_edit");
  stream::PagerConfig pc;
  pc.workers = 1;
  pc.writeback_interval_s = 1e9;  // written by flush() only
  auto pager = stream::Pager::open(url, pc);
  ASSERT_TRUE(pager) << pager.error().message;
  stream::Viewer v;
  v.x_m = 100, v.y_m = 100, v.z_m = 3, v.dir_x = 0, v.dir_z = -1;
  (**pager).update({&v, 1});
  (**pager).drain();
  const tdb::TileId id{0, 0, 0};
  ASSERT_NE((**pager).find(id), nullptr);
  const tdb::HeightTile original = (**pager).find(id)->tile;
  auto other = tdb::TerrainDb::open(url, tdb::OpenMode::kReadWrite);
  ASSERT_TRUE(other);
  auto commit = [&](std::int32_t raise) {  // the other host raises the tile
    std::vector<std::int32_t> q = original.q;
    for (auto& x : q) x += raise;
    auto w = tdb::make_height_write(other->meta(), id, q, original.width, original.height);
    ASSERT_TRUE(w) << w.error().message;
    const std::vector<tdb::TileWrite> writes{*w};
    ASSERT_TRUE(other->write_tiles(writes));
  };
  auto sample = [&] { return (**pager).find(id)->tile.q[1000]; };
  commit(100);
  // The frame that hears it asks for the tile again; this host edits it at once.
  for (int k = 0; k < 400 && (**pager).stats().changes_seen == 0; ++k) {
    (**pager).update({&v, 1});
    if ((**pager).stats().changes_seen == 0) std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  ASSERT_GT((**pager).stats().changes_seen, 0u);
  tdb::HeightTile mine = (**pager).find(id)->tile;
  for (auto& x : mine.q) x += 7;
  mine.min_q += 7, mine.max_q += 7;
  ASSERT_TRUE((**pager).edit(id, mine));
  (**pager).drain();
  (**pager).update({&v, 1});
  EXPECT_EQ(sample(), original.q[1000] + 7);  // the edit stands
  ASSERT_TRUE((**pager).flush());
  // The other host commits again: the tile follows.
  commit(300);
  for (int k = 0; k < 400 && sample() != original.q[1000] + 300; ++k) {
    (**pager).update({&v, 1});
    (**pager).drain();
    if (sample() != original.q[1000] + 300) std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  EXPECT_EQ(sample(), original.q[1000] + 300);
}

// The server restarted under a writer: the next write reconnects (with backoff) and goes in;
// what was committed before is there, nothing twice.
TEST(SharedWorld, AWriterRidesOutAServerRestart) {
  REQUIRE_SERVER();
  test::TempDir dir;
  const std::string url = pushed_ramp(dir, "restart");
  auto db = tdb::TerrainDb::open(url, tdb::OpenMode::kReadWrite);
  ASSERT_TRUE(db);
  std::mt19937 rng(5);
  std::vector<tracks::TrackPatch> first, second;
  for (int k = 0; k < 6; ++k) first.push_back(random_patch(rng, k));
  for (int k = 6; k < 12; ++k) second.push_back(random_patch(rng, k));
  lay_all(*db, first);
  ASSERT_TRUE(PgServer::get().ctl("-m fast restart"));
  lay_all(*db, second);  // the trail writer reads the tile back first: the reconnect is there
  auto tile = tracks::decode_track_tile(*db->read_blob(tdb::Layer::kTracks, {0, 0, 0}));
  ASSERT_TRUE(tile);
  EXPECT_EQ(tile->patches.size(), first.size() + second.size());
  // A host present in a tile is present again after the reconnect (the restart ended its
  // session, and the presence with it).
  auto in = db->enter_tile({0, 1, 0});
  ASSERT_TRUE(in && *in);
  ASSERT_TRUE(PgServer::get().ctl("-m fast restart"));
  ASSERT_TRUE(db->meta_value("anything"));  // reconnects
  auto other = tdb::TerrainDb::open(url, tdb::OpenMode::kReadWrite);
  ASSERT_TRUE(other);
  other->set_presence_timeout(0);
  auto free = other->tile_unoccupied({0, 1, 0});
  ASSERT_TRUE(free);
  EXPECT_FALSE(*free);
  ASSERT_TRUE(db->leave_all_tiles());
}

// The offline queue's bound (TrailOptions::max_queued_patches): while the server is away a
// writer's heartbeats queue its new patches; past the bound a heartbeat fails with kIo and says
// so (a drive stops there), and still nothing is lost: once the server is back the writer
// publishes and stitches every patch, those published before it left and those it queued.
TEST(SharedWorld, PastTheQueuesBoundAHeartbeatFailsAndLosesNothing) {
  REQUIRE_SERVER();
  test::TempDir dir;
  const std::string url = pushed_ramp(dir, "bound");
  auto db = tdb::TerrainDb::open(url, tdb::OpenMode::kReadWrite);
  ASSERT_TRUE(db);
  db->set_retry_limit(0.2);  // as a driving host waits
  veh::TrailOptions o;
  o.resolution_m = 0.25;
  o.max_queued_patches = 8;
  veh::TrailWriter trail(*db, o);
  std::mt19937 rng(9);
  std::vector<tracks::TrackPatch> all;
  for (int k = 0; k < 14; ++k) all.push_back(random_patch(rng, k));
  for (int k = 0; k < 4; ++k) ASSERT_TRUE(trail.lay(all[static_cast<std::size_t>(k)]));
  ASSERT_TRUE(trail.commit_open()) << trail.last_error();
  ASSERT_TRUE(PgServer::get().ctl("-m fast stop"));
  for (int k = 4; k < 10; ++k) ASSERT_TRUE(trail.lay(all[static_cast<std::size_t>(k)]));
  EXPECT_TRUE(trail.commit_open());  // 6 queued: within the bound
  for (int k = 10; k < 14; ++k) ASSERT_TRUE(trail.lay(all[static_cast<std::size_t>(k)]));
  const Status over = trail.commit_open();  // 10 queued
  ASSERT_TRUE(PgServer::get().ctl("start"));
  ASSERT_FALSE(over);
  EXPECT_EQ(over.error().code, ErrorCode::kIo);
  EXPECT_NE(over.error().message.find("more than the bound of 8"), std::string::npos) << over.error().message;
  EXPECT_EQ(trail.stats().peak_queued_patches, 10u);
  db->set_retry_limit(30);
  ASSERT_TRUE(trail.commit_open()) << trail.last_error();
  ASSERT_TRUE(trail.flush_all()) << trail.last_error();
  auto tile = tracks::decode_track_tile(*db->read_blob(tdb::Layer::kTracks, {0, 0, 0}));
  ASSERT_TRUE(tile);
  EXPECT_EQ(tracks::all_patches(*tile).size(), all.size());
  auto pending = db->count_tiles(tdb::Layer::kTrackPatches);
  ASSERT_TRUE(pending);
  EXPECT_EQ(pending->total(), 0u);
}

// One host of a shared world: a truck along a line on snow, through a Drive with heartbeats.
struct Host {
  std::unique_ptr<tdb::TerrainDb> db;
  std::unique_ptr<stream::Pager> pager;
  std::unique_ptr<veh::Drive> drive;
  double rut_under_front_m = 0;  // the deepest surface offset the front wheels met in [from_x, to_x]
};

std::unique_ptr<Host> start_host(const std::string& url, Point from, Point to, double watch_x0 = 0, double watch_x1 = 0) {
  auto h = std::make_unique<Host>();
  auto db = tdb::TerrainDb::open(url, tdb::OpenMode::kReadWrite);
  EXPECT_TRUE(db) << (db ? "" : db.error().message);
  if (!db) return nullptr;
  h->db = std::make_unique<tdb::TerrainDb>(std::move(*db));
  auto pager = stream::Pager::open(url);
  EXPECT_TRUE(pager);
  if (!pager) return nullptr;
  h->pager = std::move(*pager);
  auto route = veh::Route::polyline({from, to});
  std::vector<veh::Vehicle> vs;
  vs.emplace_back(*veh::preset("truck"), std::move(*route), 2.0);
  veh::DriveConfig config;
  config.trail.resolution_m = 0.25;
  config.heartbeat_s = 0.5;
  auto drive = veh::Drive::create({h->db.get(), h->pager.get(), nullptr, *terra::find_soil("snow"), {}}, config, std::move(vs));
  EXPECT_TRUE(drive) << (drive ? "" : drive.error().message);
  if (!drive) return nullptr;
  h->drive = std::move(*drive);
  Host* raw = h.get();
  if (watch_x1 > watch_x0)
    h->drive->add_wheel_hook([raw, watch_x0, watch_x1](const veh::WheelContact& c) {
      // The truck's first axle: wheels 0 and 1 (left, right) meet the ground before its own ruts.
      if (c.wheel < 2 && c.position.x > watch_x0 && c.position.x < watch_x1)
        raw->rut_under_front_m = std::min(raw->rut_under_front_m, raw->drive->surface_offset(c.position.x, c.position.y));
    });
  return h;
}

void drive_to(Host& h, double metres, std::atomic<double>* progress = nullptr) {
  while (!h.drive->done(metres)) {
    auto st = h.drive->step(metres);
    ASSERT_TRUE(st) << st.error().message;
    if (progress) progress->store(h.drive->stats().driven_m);
  }
  ASSERT_TRUE(h.drive->finish());
}

// Hosts on crossing routes drive at once; a third follows the first's line later and rides in
// its ruts, taken in through the heartbeats. Afterwards every host's view (its tiles' hashes, the
// ruts under its wheels) is what a fresh pull holds, and nothing is left unstitched.
TEST(SharedWorld, HostsRideInEachOthersRutsAndConverge) {
  REQUIRE_SERVER();
  test::TempDir dir;
  const fs::path file = test::make_ramp_world(dir / "flat.furrow", 0.0);
  const std::string url = PgServer::get().url("converge");
  tdb::CopyOptions co;
  co.overwrite = true;
  ASSERT_TRUE(tdb::copy_world(file, url, co));
  auto a = start_host(url, {100, 300}, {420, 300});
  auto b = start_host(url, {260, 120}, {260, 460});
  auto c = start_host(url, {100, 300}, {420, 300}, 150, 240);
  ASSERT_TRUE(a && b && c);
  std::atomic<double> a_driven{0};
  std::thread ta([&] { drive_to(*a, 300, &a_driven); });
  std::thread tb([&] { drive_to(*b, 320); });
  // C sets off once A is 150 m down the line: it meets A's ruts from x = 100 on.
  while (a_driven.load() < 150) std::this_thread::sleep_for(std::chrono::milliseconds(5));
  std::thread tc([&] { drive_to(*c, 140); });
  ta.join();
  tb.join();
  tc.join();
  EXPECT_GT(c->drive->trail().stats().patches_from_others, 0u);
  EXPECT_LT(c->rut_under_front_m, -0.01) << "the follower's front wheels did not meet the leader's ruts";
  EXPECT_GT(c->drive->stats().heartbeats, 0u);
  // A shared world writes at once (under the lock), whatever TrailOptions::build_threads says.
  EXPECT_EQ(c->drive->trail().builder_threads(), 0u);
  EXPECT_EQ(c->drive->trail().stats().background_writes, 0u);

  // Convergence: a fresh pull, and each host's view through its own connection, tile by tile.
  const fs::path pulled = dir / "pulled.furrow";
  ASSERT_TRUE(tdb::copy_world(url, pulled));
  auto pdb = tdb::TerrainDb::open(pulled);
  ASSERT_TRUE(pdb);
  std::map<std::string, std::string> want;
  ASSERT_TRUE(pdb->for_each_tile(tdb::Layer::kTracks, std::nullopt, [&](const tdb::TileInfo& info) -> Status {
    want[info.id.to_string()] = tracks::blob_hash_hex(*pdb->read_blob(tdb::Layer::kTracks, info.id));
    return Status::Ok();
  }));
  EXPECT_GE(want.size(), 2u);
  auto pending = pdb->count_tiles(tdb::Layer::kTrackPatches);
  ASSERT_TRUE(pending);
  EXPECT_EQ(pending->total(), 0u);
  // Each host's own view, once it has taken in what the others committed after it finished:
  // the hashes of the tiles it wrote, and the ruts its wheels would meet, sampled every 0.1 m
  // across both routes, are those of a reader of the pulled file.
  auto pulled_db = tdb::TerrainDb::open(pulled);
  ASSERT_TRUE(pulled_db);
  veh::TrailOptions fresh_options;
  fresh_options.resolution_m = 0.25;
  veh::TrailWriter fresh(*pulled_db, fresh_options);
  std::vector<Point> probes;
  for (double t = 100; t <= 420; t += 0.1)
    for (double off : {-1.2, -0.9, -0.6, 0.6, 0.9, 1.2}) probes.push_back({t, 300 + off});
  for (double t = 120; t <= 460; t += 0.1)
    for (double off : {-1.2, -0.9, -0.6, 0.6, 0.9, 1.2}) probes.push_back({260 + off, t});
  std::vector<double> want_ruts;
  std::size_t in_ruts = 0;
  for (const Point& q : probes) {
    want_ruts.push_back(fresh.displacement_at(q.x, q.y));
    if (want_ruts.back() < -0.01) ++in_ruts;
  }
  EXPECT_GT(in_ruts, probes.size() / 10) << "the probes miss the ruts";
  for (Host* h : {a.get(), b.get(), c.get()}) {
    auto changes = h->db->poll_changes();
    ASSERT_TRUE(changes);
    ASSERT_TRUE(h->drive->trail().refresh(*changes));
    ASSERT_TRUE(h->drive->trail().reread_hashes());
    const auto& hashes = h->drive->trail().stats().hashes;
    EXPECT_FALSE(hashes.empty());
    for (const auto& [key, hash] : hashes) {
      ASSERT_TRUE(want.contains(key)) << key;
      EXPECT_EQ(hash, want.at(key)) << key;
    }
    std::size_t differ = 0;
    for (std::size_t k = 0; k < probes.size(); ++k)
      if (std::abs(h->drive->trail().displacement_at(probes[k].x, probes[k].y) - want_ruts[k]) > 1e-6) ++differ;
    EXPECT_EQ(differ, 0u) << "of " << probes.size() << " probes";
  }
  tdb::VerifyOptions vo;
  vo.layers = &test::world_layers();
  auto v = tdb::verify_world(url, vo);
  ASSERT_TRUE(v);
  EXPECT_TRUE(v->ok) << (v->errors.empty() ? "" : v->errors.front());
}

// The server goes away for 10 s in the middle of a drive of two hosts whose routes cross: each
// drives on, on what it has, its patches queued in memory; when the server is back they are
// committed and merged, none lost, none twice.
TEST(SharedWorld, HostsDriveOnWhileTheServerIsAway) {
  REQUIRE_SERVER();
  test::TempDir dir;
  const fs::path file = test::make_ramp_world(dir / "flat.furrow", 0.0);
  const std::string url = PgServer::get().url("away");
  tdb::CopyOptions co;
  co.overwrite = true;
  ASSERT_TRUE(tdb::copy_world(file, url, co));
  // The pager's own connections wait for the server at most 3 s each (in its workers).
  ::setenv("FURROW_PG_RETRY_S", "3", 1);
  std::vector<std::unique_ptr<Host>> hosts;
  hosts.push_back(start_host(url, {60, 300}, {250, 300}));
  hosts.push_back(start_host(url, {150, 270}, {150, 460}));  // crosses the first at (150, 300)
  for (const auto& h : hosts) ASSERT_TRUE(h);
  auto drive_to = [&](double t) {
    for (const auto& h : hosts)
      while (!h->drive->done(t)) ASSERT_TRUE(h->drive->step(t));
  };
  drive_to(40);
  ASSERT_TRUE(PgServer::get().ctl("-m fast stop"));
  const auto away = std::chrono::steady_clock::now();
  // On, while the server is down (the tiles under the wheels are resident in the pager).
  for (double goal = 45; goal <= 120; goal += 5) drive_to(goal);
  std::this_thread::sleep_until(away + std::chrono::seconds(10));
  ASSERT_TRUE(PgServer::get().ctl("start"));
  drive_to(160);
  std::uint64_t placements = 0;
  for (const auto& h : hosts) {
    ASSERT_TRUE(h->drive->finish()) << h->drive->trail().last_error();
    const auto& ts = h->drive->trail().stats();
    EXPECT_GT(h->drive->stats().offline_heartbeats, 0u);
    EXPECT_GT(ts.offline_commits, 0u);
    EXPECT_GT(ts.peak_queued_patches, 0u);
    EXPECT_LE(ts.peak_queued_patches, veh::TrailOptions{}.max_queued_patches);
    EXPECT_EQ(ts.write_failures, 0u) << ts.write_failures;
    placements += ts.patch_placements;
  }

  auto db = tdb::TerrainDb::open(url);
  ASSERT_TRUE(db);
  std::uint64_t stored = 0;
  ASSERT_TRUE(db->for_each_tile(tdb::Layer::kTracks, std::nullopt, [&](const tdb::TileInfo& info) -> Status {
    auto t = tracks::decode_track_tile(*db->read_blob(tdb::Layer::kTracks, info.id));
    EXPECT_TRUE(t);
    if (t) stored += t->patches.size() + t->set_aside.size();  // those left out or dropped are kept too
    return Status::Ok();
  }));
  EXPECT_EQ(stored, placements);
  auto pending = db->count_tiles(tdb::Layer::kTrackPatches);
  ASSERT_TRUE(pending);
  EXPECT_EQ(pending->total(), 0u);
  tdb::VerifyOptions vo;
  vo.layers = &test::world_layers();
  auto v = tdb::verify_world(url, vo);
  ASSERT_TRUE(v);
  EXPECT_TRUE(v->ok) << (v->errors.empty() ? "" : v->errors.front());
}

}  // namespace
}  // namespace furrow

namespace furrow {
namespace {

// Presence in a tile (TerrainDb::enter_tile ...): a host is alone where no other connection is
// present; of two leaving at once one at least hears that it was the last; two tiles whose
// 32-bit hashes collide are still two tiles; a file world is never shared.
TEST(SharedWorld, PresenceInATileSaysWhoIsLastToLeave) {
  REQUIRE_SERVER();
  test::TempDir dir;
  const std::string url = pushed_ramp(dir, "presence");
  auto a = tdb::TerrainDb::open(url, tdb::OpenMode::kReadWrite), b = tdb::TerrainDb::open(url, tdb::OpenMode::kReadWrite);
  ASSERT_TRUE(a && b);
  const tdb::TileId t{0, 0, 0};
  auto yes = [](const Result<bool>& r) { return r && *r; };
  auto no = [](const Result<bool>& r) { return r && !*r; };
  EXPECT_TRUE(yes(a->enter_tile(t)));
  EXPECT_TRUE(yes(b->enter_tile(t)));
  EXPECT_TRUE(no(a->tile_unoccupied(t)));  // b is there: a stays present
  EXPECT_TRUE(no(b->tile_unoccupied(t)));
  EXPECT_TRUE(no(a->leave_tile(t)));           // b is there still
  EXPECT_TRUE(yes(b->leave_tile(t)));
  EXPECT_TRUE(yes(a->tile_unoccupied(t)));
  // Tiles (44, 91) and (82, 457) share the 32-bit key the merging writes lock: not their presence.
  EXPECT_TRUE(yes(a->enter_tile({0, 44, 91})));
  EXPECT_TRUE(yes(b->enter_tile({0, 82, 457})));
  EXPECT_TRUE(yes(b->leave_tile({0, 82, 457})));
  EXPECT_TRUE(no(b->tile_unoccupied({0, 44, 91})));
  ASSERT_TRUE(a->leave_all_tiles());
  EXPECT_TRUE(yes(b->tile_unoccupied({0, 44, 91})));
  // Two hosts leaving at once, 100 times: never both told that the other is still there.
  for (int round = 0; round < 100; ++round) {
    ASSERT_TRUE(yes(a->enter_tile(t)));
    ASSERT_TRUE(yes(b->enter_tile(t)));
    std::atomic<int> ready{0};
    Result<bool> la = false, lb = false;
    std::thread other([&] {
      ++ready;
      while (ready < 2) std::this_thread::yield();
      lb = b->leave_tile(t);
    });
    ++ready;
    while (ready < 2) std::this_thread::yield();
    la = a->leave_tile(t);
    other.join();
    ASSERT_TRUE(la && lb);
    EXPECT_TRUE(*la || *lb) << "round " << round;
    EXPECT_TRUE(yes(a->tile_unoccupied(t))) << "round " << round;
  }
  const fs::path file = test::make_ramp_world(dir / "file.furrow", 0.02);
  auto f = tdb::TerrainDb::open(file, tdb::OpenMode::kReadWrite);
  ASSERT_TRUE(f);
  EXPECT_TRUE(no(f->enter_tile(t)));
  EXPECT_TRUE(yes(f->leave_tile(t)));
}

// A host leaves a tile to another still laying tracks there, which then stops without stitching
// it (killed: its connection, and its presence, gone): at its next heartbeat the first host
// finds the tile empty of hosts with patches still published, and stitches them all, its own
// and those the stopped host had committed.
TEST(SharedWorld, ATileLeftToAHostThatStopsIsTakenOver) {
  REQUIRE_SERVER();
  test::TempDir dir;
  const std::string url = pushed_ramp(dir, "take_over");
  auto a = tdb::TerrainDb::open(url, tdb::OpenMode::kReadWrite);
  auto bo = tdb::TerrainDb::open(url, tdb::OpenMode::kReadWrite);
  ASSERT_TRUE(a && bo);
  auto b = std::make_unique<tdb::TerrainDb>(std::move(*bo));
  veh::TrailOptions o;
  o.resolution_m = 0.25;
  veh::TrailWriter ta(*a, o);
  auto tb = std::make_unique<veh::TrailWriter>(*b, o);
  std::mt19937 rng(5);
  std::vector<tracks::TrackPatch> laid;
  for (int k = 0; k < 6; ++k) {
    laid.push_back(random_patch(rng, k));
    ASSERT_TRUE((k % 2 ? ta : *tb).lay(laid.back()));
  }
  ASSERT_TRUE(tb->commit_open()) << tb->last_error();  // b's patches committed (published)
  ASSERT_TRUE(ta.flush_all()) << ta.last_error();
  EXPECT_EQ(ta.stats().tiles_left_to_others, 1u);
  EXPECT_EQ(ta.stats().tiles_written, 0u);
  EXPECT_FALSE(a->read_blob(tdb::Layer::kTracks, {0, 0, 0}));  // nobody stitched yet
  ASSERT_TRUE(ta.commit_open());  // b is still there: a waits
  EXPECT_EQ(ta.stats().tiles_taken_over, 0u);
  tb.reset();
  b.reset();  // b stops: its session ends
  std::uint64_t taken = 0;
  for (int n = 0; n < 1000 && taken == 0; ++n) {  // the server drops b's session at once (a Unix socket)
    ASSERT_TRUE(ta.commit_open()) << ta.last_error();
    taken = ta.stats().tiles_taken_over;
    if (taken == 0) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  EXPECT_EQ(taken, 1u);
  auto blob = a->read_blob(tdb::Layer::kTracks, {0, 0, 0});
  ASSERT_TRUE(blob);
  auto tile = tracks::decode_track_tile(*blob);
  ASSERT_TRUE(tile);
  EXPECT_EQ(tracks::all_patches(*tile).size(), laid.size());
  EXPECT_FALSE(a->read_blob(tdb::Layer::kTrackPatches, {0, 0, 0}));  // nothing left published
  ASSERT_TRUE(ta.reread_hashes());
  EXPECT_EQ(ta.stats().hashes.count("0/0/0"), 1u);
}

// A host hung with its connection open (its session idle, nothing sent) holds its presence; past
// the presence timeout the others count it as gone and may stitch its tiles. A statement from it
// makes it present again; a timeout of 0 never counts it gone; a host leaving a tile where only a
// silent one is left is the last. A prober looks at the holders at first sight and then once a
// timeout after each look that found them live. Each check depends on the clock one way only: "present" with a long
// timeout or right after the holder spoke, "gone" after sleeping past a short one.
TEST(SharedWorld, AHostSilentPastThePresenceTimeoutCountsAsGone) {
  REQUIRE_SERVER();
  test::TempDir dir;
  const std::string url = pushed_ramp(dir, "silent");
  auto a = tdb::TerrainDb::open(url, tdb::OpenMode::kReadWrite);
  auto c = tdb::TerrainDb::open(url, tdb::OpenMode::kReadWrite);
  ASSERT_TRUE(a && c);
  // The second tile's key has its low half at or above 2^31 (x = 2048: bit 31).
  const tdb::TileId tiles[2] = {{0, 0, 0}, {0, 2048, 0}};
  for (const auto& t : tiles) {
    auto entered = c->enter_tile(t);
    ASSERT_TRUE(entered && *entered);
  }
  auto unoccupied = [&](const tdb::TileId& t) {
    auto r = a->tile_unoccupied(t);
    EXPECT_TRUE(r) << (r ? "" : r.error().message);
    return r && *r;
  };
  a->set_presence_timeout(60);
  for (const auto& t : tiles) EXPECT_FALSE(unoccupied(t)) << t.to_string();
  a->set_presence_timeout(1.0);
  for (const auto& t : tiles) EXPECT_FALSE(unoccupied(t)) << t.to_string();  // looked at first sight: c just spoke
  std::this_thread::sleep_for(std::chrono::milliseconds(1300));
  for (const auto& t : tiles) EXPECT_TRUE(unoccupied(t)) << t.to_string();  // c silent past the timeout: gone
  for (const auto& t : tiles) EXPECT_TRUE(unoccupied(t)) << t.to_string();  // and still (a stitcher asks twice)
  {
    // A prober that asks once (db settle, a drive's end) sees it gone at first sight.
    auto once = tdb::TerrainDb::open(url, tdb::OpenMode::kReadWrite);
    ASSERT_TRUE(once);
    once->set_presence_timeout(1.0);
    auto r = once->tile_unoccupied(tiles[0]);
    ASSERT_TRUE(r);
    EXPECT_TRUE(*r);
  }
  a->set_presence_timeout(0);
  for (const auto& t : tiles) EXPECT_FALSE(unoccupied(t)) << t.to_string();  // no timeout: present however long silent
  a->set_presence_timeout(1.0);
  ASSERT_TRUE(c->meta_value("anything"));  // c speaks
  EXPECT_FALSE(unoccupied(tiles[0]));      // the holders looked at: c spoke within the timeout
  // Leaving, a host that finds only a silent one there is the last; c still holds the tile.
  auto in = a->enter_tile(tiles[0]);
  ASSERT_TRUE(in && *in);
  std::this_thread::sleep_for(std::chrono::milliseconds(1300));
  auto last = a->leave_tile(tiles[0]);
  ASSERT_TRUE(last);
  EXPECT_TRUE(*last);
  a->set_presence_timeout(0);
  EXPECT_FALSE(unoccupied(tiles[0]));  // c's presence was there all along
  // A host with nothing to send, polling for changes as a heartbeat does, says it is there
  // every third of its timeout: never counted gone.
  c->set_presence_timeout(0.9);
  a->set_presence_timeout(1.0);
  ASSERT_TRUE(c->poll_changes());      // silent for over 0.3 s: it speaks
  EXPECT_FALSE(unoccupied(tiles[1]));  // looked at: present
  const std::uint64_t trips = c->round_trips();
  for (int k = 0; k < 16; ++k) {
    ASSERT_TRUE(c->poll_changes());
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  EXPECT_GE(c->round_trips() - trips, 3u);  // a keep-alive every 0.3 s or so
  // Probed right after one (the clock then matters one way only: gone needs a second of silence).
  for (std::uint64_t before = c->round_trips(), k = 0; c->round_trips() == before && k < 200; ++k) {
    ASSERT_TRUE(c->poll_changes());
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  EXPECT_FALSE(unoccupied(tiles[1]));  // looked at again (seen held 1.6 s): c spoke just now
  ASSERT_TRUE(c->leave_all_tiles());
  EXPECT_TRUE(unoccupied(tiles[0]));
}

// A host killed while alone in a tile, after its heartbeat published its patches there (every
// host that shared the tile had finished): nobody is left to stitch them. The next drive's end, or
// `furrow db settle`, stitches them (take_over_published): the tile as a single writer of the
// same patches makes it, nothing left published; a tile another host is in is left to that host.
TEST(SharedWorld, PatchesOfAHostThatDiedAloneInATileAreSettled) {
  REQUIRE_SERVER();
  test::TempDir dir;
  const std::string url = pushed_ramp(dir, "settle");
  veh::TrailOptions o;
  o.resolution_m = 0.25;
  std::mt19937 rng(8);
  std::vector<tracks::TrackPatch> laid;
  for (int k = 0; k < 5; ++k) laid.push_back(random_patch(rng, k));
  {
    auto bo = tdb::TerrainDb::open(url, tdb::OpenMode::kReadWrite);
    ASSERT_TRUE(bo);
    veh::TrailWriter b(*bo, o);
    for (const auto& p : laid) ASSERT_TRUE(b.lay(p));
    ASSERT_TRUE(b.commit_open()) << b.last_error();  // published at a heartbeat
    // b dies here: no flush, its session ends with the handle (the server drops its presence).
  }
  auto a = tdb::TerrainDb::open(url, tdb::OpenMode::kReadWrite);
  ASSERT_TRUE(a);
  ASSERT_TRUE(a->read_blob(tdb::Layer::kTrackPatches, {0, 0, 0}));
  EXPECT_FALSE(a->read_blob(tdb::Layer::kTracks, {0, 0, 0}));
  bool gone = false;  // the server drops b's session, and its presence, at once (a Unix socket)
  for (int n = 0; n < 500 && !gone; ++n) {
    auto free = a->tile_unoccupied({0, 0, 0});
    ASSERT_TRUE(free);
    gone = *free;
    if (!gone) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  ASSERT_TRUE(gone);
  // A copy pulled now holds the published patches too (settled below, as a file).
  const fs::path pulled = dir / "pulled.furrow";
  ASSERT_TRUE(tdb::copy_world(url, pulled, {}));
  // A host present in the tile (c, still driving there): the tile is left to it.
  auto co = tdb::TerrainDb::open(url, tdb::OpenMode::kReadWrite);
  ASSERT_TRUE(co);
  auto entered = co->enter_tile({0, 0, 0});
  ASSERT_TRUE(entered && *entered);
  {
    veh::TrailWriter early(*a, o);
    ASSERT_TRUE(early.take_over_published()) << early.last_error();
    EXPECT_EQ(early.stats().tiles_settled, 0u);
    EXPECT_FALSE(a->read_blob(tdb::Layer::kTracks, {0, 0, 0}));
  }
  ASSERT_TRUE(co->leave_all_tiles());
  veh::TrailWriter settler(*a, o);
  std::uint64_t settled = 0;
  for (int n = 0; n < 500 && settled == 0; ++n) {  // c's unlock is seen at once
    ASSERT_TRUE(settler.take_over_published()) << settler.last_error();
    settled = settler.stats().tiles_settled;
    if (settled == 0) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  EXPECT_EQ(settled, 1u);
  EXPECT_EQ(settler.stats().tiles_taken_over, 0u);
  auto blob = a->read_blob(tdb::Layer::kTracks, {0, 0, 0});
  ASSERT_TRUE(blob);
  EXPECT_FALSE(a->read_blob(tdb::Layer::kTrackPatches, {0, 0, 0}));  // nothing left published
  const fs::path single = test::make_ramp_world(dir / "single.furrow", 0.02);
  auto file_db = tdb::TerrainDb::open(single, tdb::OpenMode::kReadWrite);
  ASSERT_TRUE(file_db);
  {
    veh::TrailWriter w(*file_db, o);
    for (const auto& p : laid) ASSERT_TRUE(w.lay(p));
    ASSERT_TRUE(w.flush_all()) << w.last_error();
  }
  auto want = file_db->read_blob(tdb::Layer::kTracks, {0, 0, 0});
  ASSERT_TRUE(want);
  EXPECT_EQ(tracks::blob_hash_hex(*blob), tracks::blob_hash_hex(*want));
  EXPECT_EQ(settler.settled_hashes().at("0/0/0"), tracks::blob_hash_hex(*want));
  EXPECT_EQ(settler.stats().tiles_written, 0u);  // the settled tile is not counted as this writer's own
  EXPECT_TRUE(settler.stats().hashes.empty());
  // Settling again finds nothing to do.
  veh::TrailWriter again(*a, o);
  ASSERT_TRUE(again.take_over_published());
  EXPECT_EQ(again.stats().tiles_settled, 0u);
  // The file pulled while the patches were only published settles to the same tile.
  auto file = tdb::TerrainDb::open(pulled, tdb::OpenMode::kReadWrite);
  ASSERT_TRUE(file);
  veh::TrailWriter local(*file, o);
  ASSERT_TRUE(local.take_over_published()) << local.last_error();
  EXPECT_EQ(local.stats().tiles_settled, 1u);
  auto settled_file = file->read_blob(tdb::Layer::kTracks, {0, 0, 0});
  ASSERT_TRUE(settled_file);
  EXPECT_EQ(tracks::blob_hash_hex(*settled_file), tracks::blob_hash_hex(*want));
  EXPECT_FALSE(file->read_blob(tdb::Layer::kTrackPatches, {0, 0, 0}));
}

// A heartbeat's publish is one round trip while no other host publishes in its tiles: the store
// keeps the patch set it last stored, merges onto it, and the server checks under the tile's
// lock that the tile is still that. A tile another host wrote, heard of, goes the long way at
// once (lock and read, then write: 2 trips); one changed unheard of is refused by the check and
// goes the long way after (4 trips). No patch lost, none twice. A tile emptied by a stitch is known
// empty: its next publish is one trip too.
TEST(SharedWorld, AHeartbeatIsOneRoundTripWhileNoOtherHostPublishesInItsTiles) {
  REQUIRE_SERVER();
  test::TempDir dir;
  const std::string url = pushed_ramp(dir, "round_trips");
  auto a = tdb::TerrainDb::open(url, tdb::OpenMode::kReadWrite), b = tdb::TerrainDb::open(url, tdb::OpenMode::kReadWrite);
  ASSERT_TRUE(a && b);
  veh::TrailOptions o;
  o.resolution_m = 0.25;
  veh::TrailWriter ta(*a, o), tb(*b, o);
  std::mt19937 rng(11);
  int k = 0;
  std::vector<tracks::TrackPatch> laid;
  auto publish = [&](veh::TrailWriter& t, tdb::TerrainDb& db) -> std::uint64_t {
    for (int n = 0; n < 4; ++n) {
      laid.push_back(random_patch(rng, k++));
      EXPECT_TRUE(t.lay(laid.back()));
    }
    const std::uint64_t before = db.round_trips();
    EXPECT_TRUE(t.commit_open()) << t.last_error();
    return db.round_trips() - before;
  };
  EXPECT_EQ(publish(ta, *a), 2u);  // the tile's first publish: lock and read, then write
  EXPECT_EQ(publish(ta, *a), 1u);
  EXPECT_EQ(publish(ta, *a), 1u);
  // a waits until it has heard of another host's commit of the tile (at most 10 s).
  auto hear = [](tdb::TerrainDb& db) {
    for (int n = 0; n < 1000; ++n) {
      auto changes = db.poll_changes();
      EXPECT_TRUE(changes);
      if (changes && std::any_of(changes->begin(), changes->end(), [](const tdb::TileChange& c) {
            return c.layer == tdb::Layer::kTrackPatches && c.id == tdb::TileId{0, 0, 0};
          }))
        return true;
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    return false;
  };
  // b's first, onto a's set; a, having heard of it, goes the long way at once (2 trips).
  EXPECT_EQ(publish(tb, *b), 2u);
  ASSERT_TRUE(hear(*a));
  EXPECT_EQ(publish(ta, *a), 2u);
  EXPECT_EQ(publish(ta, *a), 1u);
  auto set = [&]() {
    auto blob = a->read_blob(tdb::Layer::kTrackPatches, {0, 0, 0});
    EXPECT_TRUE(blob);
    auto tile = blob ? tracks::decode_patch_set(*blob) : Result<tracks::TrackTile>(make_error(ErrorCode::kNotFound, "none"));
    EXPECT_TRUE(tile);
    return tile ? tile->patches : std::vector<tracks::TrackPatch>{};
  };
  auto each_once = [&](const std::vector<tracks::TrackPatch>& want) {
    const auto published = set();
    EXPECT_EQ(published.size(), want.size());
    for (const tracks::TrackPatch& p : want)
      EXPECT_EQ(std::count_if(published.begin(), published.end(),
                              [&](const tracks::TrackPatch& q) { return tracks::same_patch(tracks::quantise(p, 0, 0), q); }),
                1);
  };
  each_once(laid);
  // A stitch takes the published patches into the tracks tile and empties the set: known
  // empty, the next publish is one trip. b leaves first, while a still lays tracks there: b
  // leaves the tile to a (its patches are all published), and a, the last, stitches them all.
  ASSERT_TRUE(tb.flush_all()) << tb.last_error();
  EXPECT_EQ(tb.stats().tiles_left_to_others, 1u);
  EXPECT_EQ(tb.stats().tiles_written, 0u);
  ASSERT_TRUE(ta.flush_all()) << ta.last_error();
  EXPECT_EQ(ta.stats().tiles_left_to_others, 0u);
  EXPECT_FALSE(a->read_blob(tdb::Layer::kTrackPatches, {0, 0, 0}));
  laid.clear();
  EXPECT_EQ(publish(ta, *a), 1u);
  // A tile changed without a word reaching a (its notification lost or late; here a row
  // rewritten behind furrow's back to the union with three patches of another host): a's try
  // is refused by the server's check and it merges onto what is stored.
  {
    auto stored = b->read_blob(tdb::Layer::kTrackPatches, {0, 0, 0});
    ASSERT_TRUE(stored);
    auto others = tracks::decode_patch_set(*stored);
    ASSERT_TRUE(others);
    others->patches.clear();
    for (int n = 0; n < 3; ++n) {
      laid.push_back(random_patch(rng, k++));
      others->patches.push_back(tracks::quantise(laid.back(), others->origin_x, others->origin_y));
    }
    auto merged = tracks::merge_patch_sets(*stored, tracks::encode_patch_set(*others));
    ASSERT_TRUE(merged);
    static const char* hex = "0123456789abcdef";
    std::string sql = "UPDATE furrow_tiles SET blob = '\\x";
    for (std::uint8_t c : *merged) sql += hex[c >> 4], sql += hex[c & 15];
    sql += "'::bytea WHERE world = (SELECT id FROM furrow_worlds WHERE name = 'round_trips') AND layer = " +
           std::to_string(static_cast<int>(tdb::Layer::kTrackPatches)) + " AND level = 0 AND x = 0 AND y = 0;\n";
    const fs::path file = dir / "behind.sql";
    std::ofstream(file) << sql;
    ASSERT_TRUE(PgServer::get().run_sql(file));
  }
  EXPECT_EQ(publish(ta, *a), 4u);
  EXPECT_EQ(publish(ta, *a), 1u);
  each_once(laid);  // a's 12 since the stitch and the other's 3
}

}  // namespace
}  // namespace furrow

// Fuzz target: arbitrary bytes as a world file. The input is written to a temporary file, then
// opened (TerrainDb::open), read (metadata, tile counts and listing, tiles, heights) and
// verified (verify_world). None of it may crash, read out of bounds or hit undefined behaviour.
//
// Properties: a world that opens has metadata that validates; a world that verifies clean and
// complete reads every level-0 tile and answers height_at inside its extent.
//
// verify_world checks every tile of every level grid, and a file of a few kilobytes can claim
// a 131073^2 world of 16-interval tiles (89 million tile ids, a SQLite lookup each): worlds
// claiming more than kMaxVerifyTiles tiles are opened and read here but not verified, so that
// the fuzzer keeps its speed.

#include <sqlite3.h>
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <optional>
#include <string>
#include <system_error>
#include <vector>

#include "furrow/terrain_db/database.h"
#include "furrow/terrain_db/pyramid.h"
#include "furrow/terrain_db/verify.h"
#include "furrow/terrain_db/world.h"
#include "fuzz_support.h"

namespace {

namespace fs = std::filesystem;
namespace tdb = furrow::tdb;

constexpr const char* kTarget = "fuzz_database";
constexpr std::uint64_t kMaxVerifyTiles = 4096;
constexpr std::uint64_t kMaxTilesRead = 64;

void require(bool ok, const char* what) {
  if (!ok) furrow::fuzz::property_failed(kTarget, what);
}

void remove_world(const fs::path& path) {
  std::error_code ec;
  for (const char* suffix : {"", "-wal", "-shm", "-journal"}) fs::remove(path.string() + suffix, ec);
}

fs::path temp_world(const std::string& tag) {
  return fs::temp_directory_path() / ("furrow_fuzz_" + tag + "_" + std::to_string(getpid()) + ".furrow");
}

void exercise(const fs::path& path) {
  auto opened = tdb::TerrainDb::open(path);
  if (!opened) return;
  tdb::TerrainDb& db = *opened;
  const tdb::WorldMeta meta = db.meta();
  require(tdb::validate(meta).ok(), "open accepted metadata that does not validate");

  (void)db.count_tiles(tdb::Layer::kHeight);
  (void)db.count_tiles(tdb::Layer::kHeight, 0);
  (void)db.meta_value("source");
  std::uint64_t listed = 0;
  (void)db.for_each_tile(tdb::Layer::kHeight, std::nullopt, [&](const tdb::TileInfo& info) -> furrow::Status {
    if (++listed > kMaxTilesRead) return furrow::make_error(furrow::ErrorCode::kInvalidArgument, "enough");
    (void)db.tile_info(info.layer, info.id);
    (void)db.read_blob(info.layer, info.id);
    if (info.id.level < meta.levels) (void)db.read_height(info.id);
    return furrow::Status::Ok();
  });
  const double east_m = (meta.width - 1) * meta.spacing_x_m, north_m = (meta.height - 1) * meta.spacing_y_m;
  (void)db.height_at(0.0, 0.0);
  (void)db.height_at(0.5 * east_m, 0.5 * north_m);
  (void)db.height_at(east_m, north_m);
  (void)db.height_at(-1.0, 0.0);

  if (tdb::total_tiles(meta) > kMaxVerifyTiles) return;
  tdb::VerifyOptions options;
  options.threads = 1;
  const auto report = tdb::verify_world(path, options);
  if (!report || !report->ok || !report->complete) return;
  const tdb::LevelGrid g = db.grid(0);
  for (std::uint32_t y = 0; y < g.tiles_y; ++y)
    for (std::uint32_t x = 0; x < g.tiles_x; ++x)
      require(db.read_height({0, x, y}).ok(), "a verified world does not read one of its tiles");
  require(db.height_at(0.5 * east_m, 0.5 * north_m).ok(), "a verified world does not answer height_at");
}

std::vector<std::uint8_t> read_file(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

// A small complete world: level 0 from a formula crossing sea level, the pyramid built by the
// library, then (compact) rewritten with 512-byte pages in rollback-journal mode.
std::vector<std::uint8_t> make_world(std::uint32_t width, std::uint32_t height, bool compact, bool complete) {
  const fs::path path = temp_world("seed");
  remove_world(path);
  tdb::WorldMeta meta;
  meta.width = width;
  meta.height = height;
  meta.spacing_x_m = 2.0;
  meta.spacing_y_m = 3.0;
  meta.tile_size = 16;
  meta.levels = tdb::count_levels(width, height, meta.tile_size);
  meta.source = "fuzz seed";
  {
    auto created = tdb::TerrainDb::create(path, meta, tdb::CreateOptions{true, tdb::Durability::kNormal});
    require(created.ok(), "cannot create a seed world");
    tdb::TerrainDb& db = *created;
    const tdb::LevelGrid g = db.grid(0);
    std::vector<tdb::TileWrite> writes;
    for (std::uint32_t ty = 0; ty < g.tiles_y; ++ty) {
      for (std::uint32_t tx = 0; tx < g.tiles_x; ++tx) {
        const std::uint32_t w = g.tile_width(tx), h = g.tile_height(ty);
        std::vector<std::int32_t> q(std::size_t{w} * h);
        for (std::uint32_t j = 0; j < h; ++j) {
          for (std::uint32_t i = 0; i < w; ++i) {
            const auto gi = static_cast<std::int32_t>(g.tile_first(tx) + i), gj = static_cast<std::int32_t>(g.tile_first(ty) + j);
            q[std::size_t{j} * w + i] = 150 * gi - 90 * gj + (gi * gj) % 7 - 400;
          }
        }
        auto tw = tdb::make_height_write(meta, {0, tx, ty}, q, w, h);
        require(tw.ok(), "cannot encode a seed tile");
        writes.push_back(std::move(*tw));
      }
    }
    require(db.write_tiles(writes).ok(), "cannot write seed tiles");
    tdb::PipelineOptions po;
    po.threads = 1;
    require(tdb::build_pyramid(db, po).ok(), "cannot build a seed pyramid");
    require(db.set_complete(complete).ok(), "cannot mark a seed world");
  }
  if (compact) {
    sqlite3* raw = nullptr;
    const int rc = sqlite3_open_v2(path.c_str(), &raw, SQLITE_OPEN_READWRITE, nullptr);
    const bool ok = rc == SQLITE_OK &&
                    sqlite3_exec(raw, "PRAGMA journal_mode=DELETE; PRAGMA page_size=512; VACUUM;", nullptr, nullptr,
                                 nullptr) == SQLITE_OK;
    sqlite3_close_v2(raw);
    require(ok, "cannot compact a seed world");
  }
  auto bytes = read_file(path);
  {
    tdb::VerifyOptions one_thread;
    one_thread.threads = 1;
    auto check = tdb::verify_world(path, one_thread);
    require(check.ok() && check->ok, "a seed world does not verify");
  }
  remove_world(path);
  return bytes;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const fs::path path = temp_world("input");
  remove_world(path);
  {
    std::ofstream out(path, std::ios::binary | std::ios::trunc);
    out.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
    if (!out) return 0;
  }
  exercise(path);
  remove_world(path);
  return 0;
}

std::vector<std::vector<std::uint8_t>> furrow::fuzz::seeds() {
  std::vector<std::vector<std::uint8_t>> out;
  out.push_back(make_world(17, 17, true, true));   // one tile, one level
  out.push_back(make_world(33, 33, true, true));   // four tiles and a parent
  out.push_back(make_world(20, 37, true, false));  // edge tiles, three levels, incomplete
  out.push_back(make_world(33, 33, false, true));  // as written: WAL mode, 16 KiB pages

  // Truncations and byte flips of the compact two-level world.
  const std::vector<std::uint8_t> base = out[1];
  for (const std::size_t len : {std::size_t{0}, std::size_t{1}, std::size_t{99}, std::size_t{100}, std::size_t{511},
                                std::size_t{512}, std::size_t{1024}, base.size() / 2, base.size() - 512, base.size() - 1}) {
    if (len < base.size()) out.emplace_back(base.begin(), base.begin() + static_cast<std::ptrdiff_t>(len));
  }
  std::uint64_t s = 7;
  for (int k = 0; k < 96; ++k) {
    s = s * 6364136223846793005ULL + 1442695040888963407ULL;
    auto flipped = base;
    const std::size_t at = static_cast<std::size_t>(s >> 33) % flipped.size();
    flipped[at] = static_cast<std::uint8_t>(flipped[at] ^ (1u << ((s >> 29) & 7u)));
    out.push_back(std::move(flipped));
  }
  return out;
}

// Height tile decode throughput against the raw decode limit, measured in the same run.
//
// The limit is the least any reader of this format must do: read each blob from SQLite and
// zstd-decompress its payload (with its checksum, as furrow does). furrow's full decode adds the
// header checks, the byte-plane merge, the un-zigzag, the Lorenzo reconstruction and the min/max
// check. ratio_vs_limit = full decode throughput / limit throughput (1.0: reconstruction is free;
// the goal is 0.8 or better).
//
// The world: a synthetic FURROW_BENCH_SIZE^2 world (default 4097^2 samples at 2 m, 256 tiles of
// level 0) written once to a temporary file. Every benchmark checks its result after the loop.

#include <benchmark/benchmark.h>
#include <unistd.h>
#include <zstd.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "furrow/preprocess/synth.h"
#include "furrow/terrain_db/database.h"
#include "furrow/terrain_db/height_codec.h"
#include "furrow/terrain_db/pyramid.h"

namespace {

namespace fs = std::filesystem;
namespace tdb = furrow::tdb;
namespace pre = furrow::pre;

constexpr std::uint32_t kDefaultSize = 4097;
constexpr double kSpacingM = 2.0;
constexpr int kZstdLevel = 3;  // what make_height_write uses

std::uint32_t bench_size() {
  const char* env = std::getenv("FURROW_BENCH_SIZE");
  if (!env || !*env) return kDefaultSize;
  const unsigned long v = std::strtoul(env, nullptr, 10);
  if (v < 257 || v > tdb::kMaxWorldSamples) {
    std::fprintf(stderr, "furrow_bench: FURROW_BENCH_SIZE=%s is outside 257..%u, using %u\n", env, tdb::kMaxWorldSamples,
                 kDefaultSize);
    return kDefaultSize;
  }
  return static_cast<std::uint32_t>(v);
}

void remove_world(const fs::path& path) {
  std::error_code ec;
  for (const char* suffix : {"", "-wal", "-shm", "-journal"}) fs::remove(path.string() + suffix, ec);
}

fs::path temp_world(const char* tag) {
  return fs::temp_directory_path() / ("furrow_bench_" + std::string(tag) + "_" + std::to_string(getpid()) + ".furrow");
}

// Per-tile checks, cheap enough to sit in the timed loop: they depend on the decoded output, so
// the work cannot be dropped, and they are compared with values computed outside the loop.
std::int64_t limit_check(std::span<const std::uint8_t> plane) {
  return static_cast<std::int64_t>(plane.size()) + (plane.empty() ? 0 : plane[plane.size() / 2]);
}
std::int64_t full_check(std::span<const std::int32_t> q) {
  return std::int64_t{q.front()} + q[q.size() / 2] + q.back();
}

struct Tile {
  tdb::TileId id;
  std::uint32_t width = 0, height = 0;
  std::vector<std::uint8_t> blob;
  std::vector<std::int32_t> q;  // decoded by decode_height_tile (the allocating reference path)
  std::size_t plane_bytes = 0;  // the payload's decompressed size
  std::int64_t limit_check = 0, full_check = 0;
  std::size_t samples() const { return std::size_t{width} * height; }
};

// The world, made on first use and removed at exit.
class World {
 public:
  static World& get() {
    static World w;
    return w;
  }
  World(const World&) = delete;
  World& operator=(const World&) = delete;
  ~World() { remove_world(path); }

  const std::string& error() const { return error_; }
  fs::path path;
  pre::SynthParams params;
  tdb::WorldMeta meta;
  std::vector<Tile> tiles;
  std::size_t max_samples = 0, max_plane_bytes = 0;
  std::uint64_t samples = 0, blob_bytes = 0;
  std::string label;

 private:
  World() {
    error_ = load();
    if (!error_.empty()) std::fprintf(stderr, "furrow_bench: %s\n", error_.c_str());
  }
  // Synthesises the world and reads it back; returns an error message, empty on success.
  std::string load() {
    params.size = bench_size();
    params.spacing_m = kSpacingM;
    params.seed = 1;
    path = temp_world("decode");
    std::fprintf(stderr, "furrow_bench: synthesising a %u^2 world at %.0f m in %s\n", params.size, params.spacing_m,
                 path.c_str());
    pre::SynthOptions so;
    so.overwrite = true;
    auto made = pre::synth_world(path, params, so);
    if (!made) return "synth: " + made.error().message;
    auto db = tdb::TerrainDb::open(path);
    if (!db) return "open: " + db.error().message;
    meta = db->meta();
    const tdb::LevelGrid g = db->grid(0);
    for (std::uint32_t y = 0; y < g.tiles_y; ++y) {
      for (std::uint32_t x = 0; x < g.tiles_x; ++x) {
        Tile t;
        t.id = {0, x, y};
        auto blob = db->read_blob(tdb::Layer::kHeight, t.id);
        if (!blob) return "read " + t.id.to_string() + ": " + blob.error().message;
        t.blob = std::move(*blob);
        auto decoded = tdb::decode_height_tile(t.blob);
        if (!decoded) return "decode " + t.id.to_string() + ": " + decoded.error().message;
        t.width = decoded->width;
        t.height = decoded->height;
        t.q = std::move(decoded->q);
        t.full_check = full_check(t.q);
        // The limit's expected output, from zstd's one-shot API (not the loop under test).
        const std::uint8_t* payload = t.blob.data() + tdb::kHeightHeaderBytes;
        const std::size_t payload_bytes = t.blob.size() - tdb::kHeightHeaderBytes;
        const unsigned long long content = ZSTD_getFrameContentSize(payload, payload_bytes);
        if (content == ZSTD_CONTENTSIZE_ERROR || content == ZSTD_CONTENTSIZE_UNKNOWN)
          return "tile " + t.id.to_string() + ": no zstd content size";
        std::vector<std::uint8_t> plane(static_cast<std::size_t>(content));
        const std::size_t got = ZSTD_decompress(plane.data(), plane.size(), payload, payload_bytes);
        if (ZSTD_isError(got) || got != plane.size()) return "tile " + t.id.to_string() + ": zstd failed";
        t.plane_bytes = got;
        t.limit_check = limit_check(plane);
        max_samples = std::max(max_samples, t.samples());
        max_plane_bytes = std::max(max_plane_bytes, t.plane_bytes);
        samples += t.samples();
        blob_bytes += t.blob.size();
        tiles.push_back(std::move(t));
      }
    }
    label = std::to_string(params.size) + "^2 at " + std::to_string(static_cast<int>(params.spacing_m)) + " m, " +
            std::to_string(tiles.size()) + " tiles";
    return {};
  }
  std::string error_;
};

// Decodes one tile at a time, reusing every buffer: from SQLite or from memory, the limit
// (zstd alone) or furrow's full decode. Returns the tile's check, or nullopt on an error.
class Decoder {
 public:
  Decoder(const World& w, bool from_sqlite, bool full)
      : w_(w), full_(full), dctx_(ZSTD_createDCtx(), &ZSTD_freeDCtx), plane_(w.max_plane_bytes), out_(w.max_samples) {
    if (from_sqlite) {
      auto db = tdb::TerrainDb::open(w.path);
      if (db) db_.emplace(std::move(*db));
      else error_ = db.error().message;
    }
    blob_.reserve(w.max_plane_bytes + tdb::kHeightHeaderBytes + 1024);
  }
  const std::string& error() const { return error_; }

  std::optional<std::int64_t> decode(std::size_t index) {
    const Tile& t = w_.tiles[index];
    std::span<const std::uint8_t> blob = t.blob;
    if (db_) {
      if (!db_->read_blob_into(tdb::Layer::kHeight, t.id, blob_)) return std::nullopt;
      blob = blob_;
    }
    if (blob.size() < tdb::kHeightHeaderBytes) return std::nullopt;
    if (!full_) {
      const std::span<const std::uint8_t> payload = blob.subspan(tdb::kHeightHeaderBytes);
      const unsigned long long content = ZSTD_getFrameContentSize(payload.data(), payload.size());
      if (content == ZSTD_CONTENTSIZE_ERROR || content == ZSTD_CONTENTSIZE_UNKNOWN || content > plane_.size())
        return std::nullopt;
      const std::size_t got = ZSTD_decompressDCtx(dctx_.get(), plane_.data(), static_cast<std::size_t>(content),
                                                  payload.data(), payload.size());
      if (ZSTD_isError(got)) return std::nullopt;
      return limit_check(std::span<const std::uint8_t>(plane_).first(got));
    }
    const std::span<std::int32_t> out = std::span<std::int32_t>(out_).first(t.samples());
    if (!tdb::decode_height_tile_into(blob, out, scratch_)) return std::nullopt;
    return full_check(out);
  }
  std::int64_t expected(std::size_t index) const {
    return full_ ? w_.tiles[index].full_check : w_.tiles[index].limit_check;
  }

 private:
  const World& w_;
  bool full_;
  std::optional<tdb::TerrainDb> db_;
  std::unique_ptr<ZSTD_DCtx, decltype(&ZSTD_freeDCtx)> dctx_;
  std::vector<std::uint8_t> blob_, plane_, scratch_;
  std::vector<std::int32_t> out_;
  std::string error_;
};

// Full decode over limit, each timed with std::chrono on the same world in the same process:
// the median of 5 runs of whole passes over every tile, limit and full interleaved.
struct Ratios {
  double sqlite = 0, memory = 0;
  double limit_sqlite_ns = 0, full_sqlite_ns = 0, limit_memory_ns = 0, full_memory_ns = 0;  // per sample
  std::string error;
};

double median5(std::array<double, 5> v) {
  std::sort(v.begin(), v.end());
  return v[2];
}

const Ratios& ratios() {
  static const Ratios r = [] {
    Ratios out;
    const World& w = World::get();
    if (!w.error().empty()) {
      out.error = w.error();
      return out;
    }
    // Enough passes for each timing to cover at least 1024 tile decodes.
    const std::size_t passes = std::max<std::size_t>(1, (1024 + w.tiles.size() - 1) / w.tiles.size());
    auto time_passes = [&](Decoder& d) -> double {
      std::int64_t got = 0, want = 0;
      const auto t0 = std::chrono::steady_clock::now();
      for (std::size_t p = 0; p < passes; ++p) {
        for (std::size_t k = 0; k < w.tiles.size(); ++k) {
          const auto c = d.decode(k);
          got += c ? *c : -1;
          want += d.expected(k);
        }
      }
      const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      if (got != want) out.error = "a timed pass decoded the wrong samples";
      return s;
    };
    const double per_sample_ns = 1e9 / (static_cast<double>(w.samples) * static_cast<double>(passes));
    for (const bool sqlite : {true, false}) {
      Decoder limit(w, sqlite, false), full(w, sqlite, true);
      if (!limit.error().empty() || !full.error().empty()) {
        out.error = limit.error() + full.error();
        return out;
      }
      time_passes(limit);  // warm the page cache and the allocator
      time_passes(full);
      std::array<double, 5> tl{}, tf{};
      for (std::size_t k = 0; k < 5; ++k) {
        tl[k] = time_passes(limit);
        tf[k] = time_passes(full);
      }
      const double ml = median5(tl), mf = median5(tf);
      (sqlite ? out.sqlite : out.memory) = ml / mf;  // throughput against the limit: 1.0 is free reconstruction
      (sqlite ? out.limit_sqlite_ns : out.limit_memory_ns) = ml * per_sample_ns;
      (sqlite ? out.full_sqlite_ns : out.full_memory_ns) = mf * per_sample_ns;
    }
    return out;
  }();
  return r;
}

void set_throughput(benchmark::State& state, std::uint64_t samples) {
  state.SetItemsProcessed(static_cast<std::int64_t>(samples));
  state.SetBytesProcessed(static_cast<std::int64_t>(samples * sizeof(std::int32_t)));
}

void run_decode(benchmark::State& state, bool from_sqlite, bool full) {
  const World& w = World::get();
  if (!w.error().empty()) return state.SkipWithError(w.error().c_str());
  Decoder d(w, from_sqlite, full);
  if (!d.error().empty()) return state.SkipWithError(d.error().c_str());
  std::size_t k = 0;
  std::int64_t got = 0, want = 0;
  std::uint64_t samples = 0;
  for (auto _ : state) {
    const std::optional<std::int64_t> c = d.decode(k);
    if (!c) {
      state.SkipWithError(("decoding tile " + w.tiles[k].id.to_string() + " failed").c_str());
      break;
    }
    got += *c;
    want += d.expected(k);
    samples += w.tiles[k].samples();
    if (++k == w.tiles.size()) k = 0;
  }
  if (got != want) return state.SkipWithError("decoded samples do not match the reference decode");
  set_throughput(state, samples);
  state.SetLabel(w.label);
  state.counters["bytes_per_sample"] = static_cast<double>(w.blob_bytes) / static_cast<double>(w.samples);
  if (full) {
    const Ratios& r = ratios();
    if (!r.error.empty()) return state.SkipWithError(r.error.c_str());
    state.counters["ratio_vs_limit"] = from_sqlite ? r.sqlite : r.memory;
    state.counters["limit_ns_per_sample"] = from_sqlite ? r.limit_sqlite_ns : r.limit_memory_ns;
    state.counters["full_ns_per_sample"] = from_sqlite ? r.full_sqlite_ns : r.full_memory_ns;
  }
}

// SQLite read + zstd decompression of the payload: the decode limit.
void BM_DecodeLimit(benchmark::State& state) { run_decode(state, true, false); }
// SQLite read + furrow's full decode (read_blob_into + decode_height_tile_into).
void BM_DecodeFull(benchmark::State& state) { run_decode(state, true, true); }
// The same two from blobs already in memory.
void BM_DecodeInMemoryLimit(benchmark::State& state) { run_decode(state, false, false); }
void BM_DecodeInMemoryFull(benchmark::State& state) { run_decode(state, false, true); }

// encode_height_tile with the world's settings; the output must equal the stored blobs.
void BM_Encode(benchmark::State& state) {
  const World& w = World::get();
  if (!w.error().empty()) return state.SkipWithError(w.error().c_str());
  const tdb::EncodeOptions options{w.meta.predictor, kZstdLevel};
  std::size_t k = 0;
  std::uint64_t samples = 0, mismatches = 0;
  for (auto _ : state) {
    const Tile& t = w.tiles[k];
    auto blob = tdb::encode_height_tile(t.q, t.width, t.height, w.meta.quantum_m, options);
    if (!blob) {
      state.SkipWithError(blob.error().message.c_str());
      break;
    }
    if (*blob != t.blob) ++mismatches;
    samples += t.samples();
    if (++k == w.tiles.size()) k = 0;
  }
  if (mismatches > 0) return state.SkipWithError("encoded blobs differ from the stored ones");
  set_throughput(state, samples);
  state.SetLabel(w.label);
  // The encoder's output equals the stored blobs, so the world's figure is its quality figure.
  state.counters["bytes_per_sample"] = static_cast<double>(w.blob_bytes) / static_cast<double>(w.samples);
}

// One level-0 tile of the synthetic world, as synth_world makes it (SynthField::tile_into,
// quantised, encoded and classified), on one thread; the output must equal the stored blob.
void BM_Synth(benchmark::State& state) {
  const World& w = World::get();
  if (!w.error().empty()) return state.SkipWithError(w.error().c_str());
  const pre::SynthField field(w.params);
  const tdb::LevelGrid g = tdb::level_grid(w.meta, 0);
  const double inv_q = 1.0 / w.params.quantum_m;
  std::vector<double> heights;
  std::vector<std::int32_t> q;
  std::size_t k = 0;
  std::uint64_t samples = 0, mismatches = 0;
  for (auto _ : state) {
    const Tile& t = w.tiles[k];
    field.tile_into(g.tile_first(t.id.x), g.tile_first(t.id.y), t.width, t.height, heights);
    q.resize(heights.size());
    for (std::size_t s = 0; s < q.size(); ++s) q[s] = static_cast<std::int32_t>(std::nearbyint(heights[s] * inv_q));
    auto tw = tdb::make_height_write(w.meta, t.id, q, t.width, t.height);
    if (!tw) {
      state.SkipWithError(tw.error().message.c_str());
      break;
    }
    if (tw->blob != t.blob) ++mismatches;
    samples += t.samples();
    if (++k == w.tiles.size()) k = 0;
  }
  if (mismatches > 0) return state.SkipWithError("synthesised tiles differ from the stored world");
  set_throughput(state, samples);
  state.SetLabel("one thread");
  state.counters["tiles_per_s"] = benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}

// synth_world end to end (level 0, pyramid, SQLite writes) on all cores, for a world of
// state.range(0)^2 samples.
void BM_SynthWorld(benchmark::State& state) {
  pre::SynthParams p;
  p.size = static_cast<std::uint32_t>(state.range(0));
  p.spacing_m = kSpacingM;
  const fs::path path = temp_world("synth");
  pre::SynthOptions o;
  o.overwrite = true;
  std::uint64_t tiles = 0, samples = 0;
  for (auto _ : state) {
    auto r = pre::synth_world(path, p, o);
    if (!r) {
      state.SkipWithError(r.error().message.c_str());
      break;
    }
    tiles += r->tiles_written;
    samples += std::uint64_t{p.size} * p.size;
  }
  std::uint64_t file_bytes = 0;
  if (auto db = tdb::TerrainDb::open(path)) file_bytes = db->file_bytes();
  remove_world(path);
  if (state.iterations() > 0 && tiles == 0) return state.SkipWithError("synth wrote no tiles");
  set_throughput(state, samples);
  state.SetLabel(std::to_string(tdb::default_threads()) + " threads");
  state.counters["tiles_per_s"] = benchmark::Counter(static_cast<double>(tiles), benchmark::Counter::kIsRate);
  state.counters["file_bytes_per_sample"] =
      static_cast<double>(file_bytes) / (static_cast<double>(p.size) * static_cast<double>(p.size));
}

BENCHMARK(BM_DecodeLimit)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_DecodeFull)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_DecodeInMemoryLimit)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_DecodeInMemoryFull)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_Encode)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_Synth)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_SynthWorld)->Arg(1025)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();

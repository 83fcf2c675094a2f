#include "furrow/streaming/pager.h"

#include "furrow/streaming/layer_loaders.h"
#include "furrow/terrain_db/grid_layers.h"

#include <sys/mman.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <condition_variable>
#include <deque>
#include <mutex>
#include <optional>
#include <thread>
#include <unordered_map>
#include <unordered_set>
#include <utility>

#include "furrow/terrain_db/pipeline.h"
#include "furrow/terrain_db/pyramid.h"

namespace furrow::stream {
namespace {

using Clock = std::chrono::steady_clock;

double ms_since(Clock::time_point t0) { return std::chrono::duration<double, std::milli>(Clock::now() - t0).count(); }

// What a resident height tile holds: its buffer's capacity (an edge tile decoded into a recycled
// or ready full-sized buffer holds all of it).
std::uint64_t tile_bytes(const tdb::HeightTile& t) { return t.q.capacity() * sizeof(std::int32_t) + sizeof(ResidentTile); }

// A tile of any layer: the pager's one key space (heights are layer kHeight).
struct Key {
  tdb::Layer layer = tdb::Layer::kHeight;
  TileId id;
  bool operator==(const Key&) const = default;
};
struct KeyHash {
  std::size_t operator()(const Key& k) const noexcept {
    return std::hash<TileId>{}(k.id) ^ (static_cast<std::size_t>(k.layer) * 0x9E3779B97F4A7C15ull);
  }
};
Key hk(TileId id) { return {tdb::Layer::kHeight, id}; }
std::string key_name(const Key& k) { return std::string(tdb::to_string(k.layer)) + " tile " + k.id.to_string(); }

constexpr std::uint64_t kEmptyLayerTileBytes = 64;  // a layer tile resident with no content

}  // namespace

const char* to_string(TileState s) noexcept {
  switch (s) {
    case TileState::kUnloaded: return "unloaded";
    case TileState::kQueued: return "queued";
    case TileState::kLoading: return "loading";
    case TileState::kResident: return "resident";
    case TileState::kDirty: return "dirty";
    case TileState::kWriting: return "writing";
    case TileState::kFailed: return "failed";
  }
  return "unknown";
}

double level_error_m(const tdb::WorldMeta& meta, std::uint32_t level) {
  // Decimating by 2^level on terrain of slope up to ~1 misplaces the surface by at most about
  // half the coarse spacing; level 0 is the truth.
  const double spacing = std::max(meta.spacing_x_m, meta.spacing_y_m);
  return 0.5 * spacing * (std::ldexp(1.0, static_cast<int>(level)) - 1.0);
}

// The calling thread's CPU time [s].
double thread_cpu_s() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

// Fresh memory's pages in one call instead of a fault each (MADV_POPULATE_WRITE; best effort,
// kernels before 5.14 refuse it). Not enough on its own on virtual machines whose host backs a
// guest's zeroed pages lazily (this project's VMs): a populated page's first write still costs
// ~4.5 us in the host (the first memset of 64 MiB just populated runs at 0.9 GB/s, the second
// at 26-46 GB/s), and a 257^2 tile has 64 of them, more than its decode. So a buffer is made
// ready by populating its pages and then writing them (the vector's resize zero-fills them):
// done by idle workers (the ready buffers), it leaves the load path nothing but the decode.
void populate(void* data, std::size_t bytes) {
#ifdef MADV_POPULATE_WRITE
  const auto page = static_cast<std::uintptr_t>(sysconf(_SC_PAGESIZE));
  const auto begin = (reinterpret_cast<std::uintptr_t>(data) + page - 1) / page * page;
  const auto end = (reinterpret_cast<std::uintptr_t>(data) + bytes) / page * page;
  if (end > begin) (void)madvise(reinterpret_cast<void*>(begin), end - begin, MADV_POPULATE_WRITE);
#else
  (void)data, (void)bytes;
#endif
}

struct Pager::Impl {
  // --- owned by the main thread
  tdb::WorldMeta meta;
  std::filesystem::path path;
  PagerConfig config;
  struct Entry {
    TileState state = TileState::kUnloaded;
    std::unique_ptr<ResidentTile> resident;  // heights: stable address while resident
    std::shared_ptr<const LayerContent> content;  // other layers: the loader's tile (may be null: resident, empty)
    std::uint64_t bytes = 0;
    std::uint64_t last_use = 0;               // frame counter
    int pins = 0;
    std::uint64_t edit_generation = 0;        // bumped by edit()
    std::uint64_t queued_generation = 0;      // the newest generation handed to the writer
    std::uint64_t written_generation = 0;     // the newest generation on disk
    int writes_in_flight = 0;
    Clock::time_point requested{};
    std::uint64_t requested_frame = 0;       // the frame that first queued it
    bool wanted = false;
    // Another host changed it (follow_changes): read it again while the resident one stays.
    bool reload = false;        // wanted: asked for each frame until a worker takes it
    bool reload_queued = false; // in the queue since an earlier frame
    bool reload_taken = false;  // a worker is reading it
    bool reload_again = false;  // changed again while being read: once more after this one
    std::uint64_t generation = 0;
    // The read it waits for: bumped when a load is queued from unloaded, when a reload is asked
    // for and at an edit. A worker's answer carries its request's ticket; one with another is
    // stale (a reload that was in flight when the tile was evicted and asked for again, which
    // would otherwise be taken for the new load's answer and leave older data resident).
    std::uint64_t ticket = 0;
  };
  std::unordered_map<Key, Entry, KeyHash> entries;
  // Loaders of the other layers: read by the main thread only (requests and write jobs carry
  // the loader's address to the workers and the writer).
  std::unordered_map<tdb::Layer, std::unique_ptr<LayerLoader>> loaders;
  std::uint64_t frame = 0;
  PagerStats stats;
  std::vector<double> latencies_ms;
  Clock::time_point last_writeback = Clock::now();
  std::unordered_set<Key, KeyHash> reported_failures;
  // follow_changes on a shared world: the connection that hears other hosts' commits.
  std::optional<tdb::TerrainDb> changes_db;
  std::vector<Key> reloads;                 // entries with reload set
  std::vector<TileId> reloaded;             // height tiles swapped since take_reloaded()
  std::vector<tdb::TileChange> changes_log; // since take_changes()

  // --- shared with the workers, under mu
  std::mutex mu;
  std::condition_variable work_cv, done_cv;
  // A request carries its loader (nullptr for heights): workers never look into `loaders`, which
  // the main thread may grow.
  struct Request { Key key; double priority; const LayerLoader* loader = nullptr; std::uint64_t ticket = 0; };
  std::vector<Request> queue;  // sorted ascending by priority: workers take the back
  // A finished load: heights in `tile`; another layer's content in `content` (its failure in `tile`).
  struct Loaded {
    Key key;
    Result<tdb::HeightTile> tile;
    std::uint64_t blob_bytes;
    double busy_s;
    bool transient;
    std::vector<AppliedOverlay> overlays = {};  // a height tile's, as its overlays changed it
    std::shared_ptr<const LayerContent> content = {};
    double cpu_s = 0;  // of busy_s, on the CPU (the rest: preempted or waiting for the disk)
    std::uint64_t ticket = 0;  // its request's (Entry::ticket)
    bool after_idle = false;   // the worker found no work when it came for this one
  };
  std::deque<Loaded> loaded;
  unsigned loading = 0;
  double warm_cpu_s = 0;         // idle workers' CPU time making ready buffers (under mu)
  std::uint64_t cold_loads = 0;  // height loads that found no ready buffer (under mu)
  bool stopping = false;

  // --- the writer thread, under mu
  struct WriteJob {
    Key key;
    std::uint64_t generation;
    tdb::HeightTile tile;
    std::shared_ptr<const LayerContent> content = {};
    const LayerLoader* loader = nullptr;  // as Request::loader
  };
  std::vector<WriteJob> write_jobs;
  struct Written { std::vector<std::pair<Key, std::uint64_t>> tiles; Status status; };
  std::deque<Written> written;
  bool writer_busy = false;
  std::uint64_t write_backs = 0;  // the writer's batches so far, whether they committed or failed
  std::condition_variable write_cv;

  std::vector<std::thread> workers;
  std::thread writer;

  ~Impl() {
    {
      std::lock_guard lock(mu);
      stopping = true;
    }
    work_cv.notify_all();
    write_cv.notify_all();
    for (auto& t : workers) t.join();
    if (writer.joinable()) writer.join();
  }

  // -- worker threads: read, decode; never touch `entries`.
  // Sample buffers of evicted tiles, reused by the workers: no allocation (and no page
  // faults on fresh memory) per loaded tile once the cache is warm. Under mu.
  std::vector<std::vector<std::int32_t>> free_buffers;
  // Kept ready by idle workers (ready_buffers()): a burst of loads (a new region coming into
  // view) decodes into warm memory.

  // Decodes a blob into a recycled buffer, with the database's grid and quantum checks.
  Result<tdb::HeightTile> decode(TileId id, std::span<const std::uint8_t> blob, std::vector<std::uint8_t>& scratch) {
    auto hdr = tdb::read_height_header(blob);
    if (!hdr) return make_error(ErrorCode::kCorrupt, "tile " + id.to_string() + ": " + hdr.error().message);
    const tdb::LevelGrid g = grid(id.level);
    if (hdr->width != g.tile_width(id.x) || hdr->height != g.tile_height(id.y) || hdr->quantum_m != meta.quantum_m)
      return make_error(ErrorCode::kCorrupt, "tile " + id.to_string() + " does not match the world's grid or quantum");
    tdb::HeightTile t;
    const std::size_t samples = std::size_t{hdr->width} * hdr->height;
    {
      std::lock_guard lock(mu);
      if (!free_buffers.empty()) {
        t.q = std::move(free_buffers.back());
        free_buffers.pop_back();
      }
      if (t.q.capacity() < samples) ++cold_loads;  // fresh pages on the load path
    }
    if (t.q.capacity() < samples) {
      t.q.clear();           // nothing of the old contents to copy
      t.q.reserve(samples);  // allocated, not yet touched
      populate(t.q.data(), samples * sizeof(std::int32_t));
    }
    t.q.resize(samples);  // a ready buffer is full-sized already: no fill here
    auto decoded = tdb::decode_height_tile_into(blob, t.q, scratch);
    if (!decoded) return make_error(ErrorCode::kCorrupt, "tile " + id.to_string() + ": " + decoded.error().message);
    t.width = hdr->width;
    t.height = hdr->height;
    t.quantum_m = hdr->quantum_m;
    t.min_q = hdr->min_q;
    t.max_q = hdr->max_q;
    return t;
  }

  // Applies every height overlay (PagerConfig::height_overlays) to a decoded tile, in order; what
  // they applied goes to `out`. Each overlay's tile is read into `blob`. An overlay may change
  // the samples, not the tile's shape or quantum (refused as kCorrupt, naming it); the bounds
  // (min_q, max_q) are computed again here, once, after all of them.
  Status apply_overlays(tdb::TerrainDb& db, TileId id, tdb::HeightTile& t, std::vector<std::uint8_t>& blob, std::vector<AppliedOverlay>& out) {
    const std::uint32_t width = t.width, height = t.height;
    const std::size_t samples = t.q.size();
    const double quantum = t.quantum_m;
    for (const auto& overlay : config.height_overlays) {
      const Status read = db.read_blob_into(overlay->layer(), id, blob);
      if (!read && read.error().code != ErrorCode::kNotFound) return read;
      const bool present = static_cast<bool>(read);
      auto applied = overlay->apply(id, present ? std::span<const std::uint8_t>(blob) : std::span<const std::uint8_t>{}, present, t, meta);
      if (!applied) return std::move(applied).error();
      if (t.width != width || t.height != height || t.q.size() != samples || t.quantum_m != quantum)
        return make_error(ErrorCode::kCorrupt, std::string("height overlay '") + overlay->name() + "' changed the shape of tile " + id.to_string());
      if (*applied) out.push_back({overlay->layer(), std::move(*applied)});
    }
    if (!out.empty() && !t.q.empty()) {
      const auto [lo, hi] = std::minmax_element(t.q.begin(), t.q.end());
      t.min_q = *lo;
      t.max_q = *hi;
    }
    return Status::Ok();
  }
  bool is_overlay(tdb::Layer layer) const {
    return std::any_of(config.height_overlays.begin(), config.height_overlays.end(), [&](const auto& o) { return o->layer() == layer; });
  }
  static std::uint64_t overlay_bytes(const std::vector<AppliedOverlay>& overlays) {
    std::uint64_t b = 0;
    for (const AppliedOverlay& o : overlays) b += o.content ? o.content->bytes() : 0;
    return b;
  }

  // How many buffers idle workers keep ready: the config's most (64 by default), 32 MB, a
  // sixteenth of the budget (16 MB, 63 tiles of 257^2 at the default 256 MiB).
  std::size_t ready_buffers() const {
    return std::min<std::size_t>({std::size_t{config.max_ready_buffers}, (32u << 20) / full_tile_bytes(), config.budget_bytes / 16 / full_tile_bytes()});
  }
  std::size_t full_tile_bytes() const { return std::size_t{meta.tile_size + 1} * (meta.tile_size + 1) * sizeof(std::int32_t); }

  // What open() makes for the start's burst (PagerConfig::ready_buffers_on_open): as many buffers
  // as the budget holds, at most 64 MiB. Those beyond ready_buffers() are spare: loads take them
  // first, and they count against the budget (evict_for gives them back before it evicts a tile),
  // so the tiles and the buffers together never hold more than the budget and the usual ready set.
  static constexpr std::size_t kOpenBufferBytes = std::size_t{64} << 20;
  std::size_t open_buffers() const {
    const std::uint64_t room = config.budget_bytes > stats.resident_bytes ? config.budget_bytes - stats.resident_bytes : 0;
    return std::min<std::uint64_t>(room, kOpenBufferBytes) / full_tile_bytes();
  }
  std::uint64_t spare_buffer_bytes() const {  // under mu; spares come only from open(): full-sized
    const std::size_t ready = ready_buffers();
    return free_buffers.size() > ready ? std::uint64_t{free_buffers.size() - ready} * full_tile_bytes() : 0;
  }

  // One full tile's buffer with its pages populated and written (populate, then the zero fill),
  // its CPU time counted in warm_cpu_s.
  std::vector<std::int32_t> warm_buffer() {
    const double warm0 = thread_cpu_s();
    const std::size_t full = std::size_t{meta.tile_size + 1} * (meta.tile_size + 1);
    std::vector<std::int32_t> b;
    b.reserve(full);
    populate(b.data(), full * sizeof(std::int32_t));
    b.resize(full);
    const double warm_s = thread_cpu_s() - warm0;
    std::lock_guard lock(mu);
    warm_cpu_s += warm_s;
    return b;
  }

  // An evicted tile's buffer, kept for the next load within the same bound as the ready ones.
  void recycle(std::vector<std::int32_t>&& q) {
    std::lock_guard lock(mu);
    if (free_buffers.size() < ready_buffers()) free_buffers.push_back(std::move(q));
  }

  // A worker's loads share read batches (TerrainDb::begin_read_batch: no locking per statement),
  // each ended before the worker waits for work, after this many loads, and before a load that
  // follows a write-back of this pager's (a tile written, evicted and asked for again must be
  // read as written, not from the snapshot before).
  static constexpr unsigned kLoadsPerReadBatch = 32;

  void worker_loop() {
    auto db = tdb::TerrainDb::open(path, tdb::OpenMode::kReadOnly);
    std::vector<std::uint8_t> blob, scratch;
    bool batch = false;                // a read batch is open on db
    unsigned batch_loads = 0;          // loads in it
    std::uint64_t batch_write_backs = 0;  // write_backs when it began
    double end_busy_s = 0, end_cpu_s = 0;  // ending it, counted in the next load's time
    for (;;) {
      Request req;
      bool after_idle = false;
      std::uint64_t write_backs_now = 0;
      {
        std::unique_lock lock(mu);
        after_idle = queue.empty();
        // About to wait: the read batch ends first. A snapshot is never held while nothing loads
        // (the WAL could not be checkpointed past it, and the next loads would miss what other
        // handles, a drive's trail writer say, committed meanwhile).
        if (batch && (after_idle || stopping)) {
          lock.unlock();
          const auto e0 = Clock::now();
          const double c0 = thread_cpu_s();
          db->end_read_batch();
          batch = false;
          end_busy_s += std::chrono::duration<double>(Clock::now() - e0).count();
          end_cpu_s += thread_cpu_s() - c0;
          lock.lock();
        }
        // Idle: a few tile buffers allocated with their pages faulted in ahead of need, so that a
        // load decodes into memory that is there (a fresh tile's 64 page faults cost more than
        // its decode on this project's VMs).
        while (!stopping && queue.empty() && free_buffers.size() < ready_buffers()) {
          lock.unlock();
          std::vector<std::int32_t> b = warm_buffer();
          lock.lock();
          if (free_buffers.size() < ready_buffers()) free_buffers.push_back(std::move(b));  // another worker may have filled it
        }
        work_cv.wait(lock, [&] { return stopping || !queue.empty(); });
        if (stopping) return;
        req = queue.back();
        queue.pop_back();
        ++loading;
        write_backs_now = write_backs;
      }
      const auto t0 = Clock::now();
      const double cpu0 = thread_cpu_s();
      if (batch && (batch_loads >= kLoadsPerReadBatch || batch_write_backs != write_backs_now)) {
        db->end_read_batch();
        batch = false;
      }
      if (!batch && db && db->begin_read_batch()) {  // without one, each read is its own transaction
        batch = true;
        batch_loads = 0;
        batch_write_backs = write_backs_now;
      }
      if (batch) ++batch_loads;
      Loaded out{req.key, make_error(ErrorCode::kIo, ""), 0, 0, false};
      out.ticket = req.ticket;
      out.after_idle = after_idle;
      const TileId id = req.key.id;
      if (!db) db = tdb::TerrainDb::open(path, tdb::OpenMode::kReadOnly);  // retry a failed open (no batch was open)
      if (!db) {
        out.tile = db.error();
        out.transient = true;  // the connection failed, not the tile: ask again later
      } else if (req.loader) {
        load_layer(*db, *req.loader, req.key, blob, out);
      } else if (auto s = db->read_blob_into(tdb::Layer::kHeight, id, blob); !s) {
        out.tile = std::move(s).error();
      } else {
        out.blob_bytes = blob.size();
        out.tile = decode(id, blob, scratch);
        if (out.tile && !config.height_overlays.empty()) {
          if (auto st = apply_overlays(*db, id, *out.tile, blob, out.overlays); !st) {
            out.transient = st.error().code != ErrorCode::kCorrupt;  // a read that failed, not a damaged tile: ask again
            recycle(std::move(out.tile->q));
            out.tile = std::move(st).error();
            out.overlays.clear();
          }
        }
      }
      out.busy_s = std::chrono::duration<double>(Clock::now() - t0).count() + end_busy_s;
      out.cpu_s = thread_cpu_s() - cpu0 + end_cpu_s;
      end_busy_s = end_cpu_s = 0;
      {
        std::lock_guard lock(mu);
        --loading;
        loaded.push_back(std::move(out));
      }
      done_cv.notify_all();
    }
  }

  // A tile of another layer through its loader: absent tiles decode as the layer's default.
  void load_layer(tdb::TerrainDb& db, const LayerLoader& loader, const Key& key, std::vector<std::uint8_t>& blob, Loaded& out) {
    const Status read = db.read_blob_into(key.layer, key.id, blob);
    if (!read && read.error().code != ErrorCode::kNotFound) {
      out.tile = read.error();
      out.transient = true;
      return;
    }
    const bool present = static_cast<bool>(read);
    out.blob_bytes = present ? blob.size() : 0;
    auto content = loader.decode(key.id, present ? std::span<const std::uint8_t>(blob) : std::span<const std::uint8_t>{}, present, meta);
    if (!content) {
      out.transient = content.error().code != ErrorCode::kCorrupt;
      out.tile = std::move(content).error();
      return;
    }
    out.content = std::move(*content);
    out.tile = tdb::HeightTile{};
  }

  // -- the writer thread: encodes and writes dirty tiles in one transaction per batch.
  void writer_loop() {
    std::optional<tdb::TerrainDb> db;
    for (;;) {
      std::vector<WriteJob> jobs;
      {
        std::unique_lock lock(mu);
        write_cv.wait(lock, [&] { return stopping || !write_jobs.empty(); });
        if (write_jobs.empty() && stopping) return;
        jobs.swap(write_jobs);
        writer_busy = true;
      }
      Written result;
      if (!db) {
        auto opened = tdb::TerrainDb::open(path, tdb::OpenMode::kReadWrite);
        if (opened) db.emplace(std::move(*opened));
        else result.status = std::move(opened).error();
      }
      std::vector<tdb::TileWrite> writes;
      if (db) {
        // A tile that cannot be encoded is reported and left dirty; the rest are written.
        std::vector<WriteJob> encoded;
        for (auto& j : jobs) {
          auto tw = j.key.layer == tdb::Layer::kHeight ? tdb::make_height_write(meta, j.key.id, j.tile.q, j.tile.width, j.tile.height)
                                                       : j.loader->encode(j.key.id, *j.content, meta);
          if (!tw) {
            Written failed;
            failed.status = make_error(tw.error().code, key_name(j.key) + ": " + tw.error().message);
            failed.tiles.emplace_back(j.key, j.generation);
            std::lock_guard lock(mu);
            written.push_back(std::move(failed));
            continue;
          }
          writes.push_back(std::move(*tw));
          encoded.push_back(std::move(j));
        }
        jobs.swap(encoded);
        result.status = db->write_tiles(writes);
      }
      for (auto& j : jobs) result.tiles.emplace_back(j.key, j.generation);
      {
        std::lock_guard lock(mu);
        ++write_backs;  // before the main thread hears of it: no load after it reads an older snapshot
        written.push_back(std::move(result));
        writer_busy = false;
      }
      done_cv.notify_all();
    }
  }

  // -- main thread

  tdb::LevelGrid grid(std::uint32_t level) const { return tdb::level_grid(meta, level); }

  // The tile of `level` holding local point (x, y).
  TileId tile_at(std::uint32_t level, double x_m, double y_m) const { return tdb::tile_at(meta, level, x_m, y_m).id; }

  // Tile extent in local metres: x0, y0, x1, y1.
  std::array<double, 4> extent(TileId id) const {
    const tdb::LevelGrid g = grid(id.level);
    const double f = std::ldexp(1.0, static_cast<int>(id.level));
    const double sx = meta.spacing_x_m * f, sy = meta.spacing_y_m * f;
    return {g.tile_first(id.x) * sx, g.tile_first(id.y) * sy, (g.tile_first(id.x) + g.tile_width(id.x) - 1) * sx,
            (g.tile_first(id.y) + g.tile_height(id.y) - 1) * sy};
  }

  static bool is_resident(const Entry& e) {
    return e.state == TileState::kResident || e.state == TileState::kDirty || e.state == TileState::kWriting;
  }

  // The height range of the finest resident ancestor (or the tile itself), for distances.
  std::pair<double, double> z_range(TileId id) const {
    for (TileId t = id; t.level < meta.levels; t = t.parent()) {
      auto it = entries.find(hk(t));
      if (it != entries.end() && it->second.resident) return {it->second.resident->tile.min_m(), it->second.resident->tile.max_m()};
    }
    return {meta.sea_level_m, meta.sea_level_m};
  }

  void want(std::unordered_map<TileId, double>& wanted, TileId id, double priority) {
    auto [it, inserted] = wanted.emplace(id, priority);
    if (!inserted) it->second = std::max(it->second, priority);
  }

  // Refines the quadtree for one viewer position; priorities are the tiles' screen-space errors.
  void traverse(const Viewer& v, double px, double py, double pz, double weight, std::unordered_map<TileId, double>& wanted) {
    const double k = v.screen_height_px / (2.0 * std::tan(v.fov_y_rad / 2.0));
    const double dir_len = std::sqrt(v.dir_x * v.dir_x + v.dir_y * v.dir_y + v.dir_z * v.dir_z);
    // A tile's priority is the screen-space error that loading it removes: the error of the
    // level above, seen from the tile's own distance. A parent is never farther than its child
    // and has the larger error, so it always outranks it (coarse first: no holes), and nearer
    // tiles outrank farther ones of the same level.
    std::vector<TileId> stack;
    const tdb::LevelGrid top = grid(meta.levels - 1);
    for (std::uint32_t y = 0; y < top.tiles_y; ++y)
      for (std::uint32_t x = 0; x < top.tiles_x; ++x) stack.push_back({meta.levels - 1, x, y});
    while (!stack.empty()) {
      const TileId id = stack.back();
      stack.pop_back();
      const auto e = extent(id);
      const auto [zmin, zmax] = z_range(id);
      const double dx = std::max({e[0] - px, 0.0, px - e[2]});
      const double dy = std::max({e[1] - py, 0.0, py - e[3]});
      const double dz = std::max({zmin - pz, 0.0, pz - zmax});
      const double d = std::max(1.0, std::sqrt(dx * dx + dy * dy + dz * dz));
      const double err_px = level_error_m(meta, id.level) * k / d;
      // Tiles behind the viewer matter less (it may turn, so they are demoted, not dropped).
      double facing = 1.0;
      if (dir_len > 0 && d > 1.0) {
        const double cx = 0.5 * (e[0] + e[2]) - px, cy = 0.5 * (e[1] + e[3]) - py, cz = 0.5 * (zmin + zmax) - pz;
        const double cl = std::sqrt(cx * cx + cy * cy + cz * cz);
        const double cosang = cl > 0 ? (cx * v.dir_x + cy * v.dir_y + cz * v.dir_z) / (cl * dir_len) : 1.0;
        const double radius = 0.5 * std::hypot(e[2] - e[0], e[3] - e[1]);
        if (cl > radius && cosang < std::cos(std::min(3.14159, v.fov_y_rad))) facing = 0.3;
      }
      want(wanted, id, weight * facing * level_error_m(meta, id.level + 1) * k / d);
      if (id.level > 0 && err_px > config.pixel_error) {
        const tdb::LevelGrid fine = grid(id.level - 1);
        for (TileId c : id.children())
          if (fine.contains(c)) stack.push_back(c);
      }
    }
  }

  void want_vehicle(const VehicleRequest& r, std::unordered_map<TileId, double>& wanted) {
    const double horizon = config.prefetch_horizon_s;
    for (int step = 0; step <= 4; ++step) {
      const double t = horizon * step / 4.0;
      const double x = r.x_m + r.vx_mps * t, y = r.y_m + r.vy_mps * t;
      const double priority = 1e6 / (1.0 + step);  // what the wheels touch now comes first
      for (double ox : {-r.footprint_radius_m, r.footprint_radius_m})
        for (double oy : {-r.footprint_radius_m, r.footprint_radius_m})
          for (TileId id = tile_at(0, x + ox, y + oy); id.level < meta.levels; id = id.parent())
            want(wanted, id, priority + id.level);
    }
  }

  void evict_for(std::uint64_t incoming) {
    std::vector<std::vector<std::int32_t>> given_back;  // freed outside the lock
    {
      // Spare buffers from open() first: the budget holds them and the tiles together.
      std::lock_guard lock(mu);
      while (spare_buffer_bytes() > 0 && stats.resident_bytes + incoming + spare_buffer_bytes() > config.budget_bytes) {
        given_back.push_back(std::move(free_buffers.back()));
        free_buffers.pop_back();
      }
    }
    if (stats.resident_bytes + incoming <= config.budget_bytes) return;
    // Every layer's tiles compete for the one budget: unwanted first, then least recently used.
    std::vector<std::tuple<std::uint64_t, std::uint8_t, TileId>> candidates;  // (rank, layer, id)
    for (auto& [key, e] : entries)
      if (e.state == TileState::kResident && e.pins == 0 && e.bytes > 0)
        candidates.emplace_back((e.wanted ? (1ull << 62) : 0) + e.last_use, static_cast<std::uint8_t>(key.layer), key.id);
    std::sort(candidates.begin(), candidates.end());
    for (const auto& [rank, layer, id] : candidates) {
      if (stats.resident_bytes + incoming <= config.budget_bytes) break;
      Entry& e = entries[Key{static_cast<tdb::Layer>(layer), id}];
      stats.resident_bytes -= e.bytes;
      if (e.resident) recycle(std::move(e.resident->tile.q));
      e.resident.reset();
      e.content.reset();
      e.bytes = 0;
      e.state = TileState::kUnloaded;
      e.reload = e.reload_queued = e.reload_taken = e.reload_again = false;
      ++stats.tiles_evicted;
    }
  }

  // A reload asked for: a new read, with its own ticket.
  void ask_reload(Entry& e, const Key& key) {
    e.reload = true;
    ++e.ticket;
    reloads.push_back(key);
  }

  // Another host's commits: mark what is resident for reading again.
  void follow_changes() {
    auto got = changes_db->poll_changes();
    if (!got) return;  // the server away: its notifications come with the reconnect's next poll
    // Kept for take_changes() up to a bound (a caller that never asks loses the oldest).
    constexpr std::size_t kKeep = 1 << 16;
    if (changes_log.size() + got->size() > kKeep) changes_log.erase(changes_log.begin(), changes_log.begin() + static_cast<std::ptrdiff_t>(std::min(changes_log.size(), got->size() + kKeep / 2)));
    if (reloaded.size() > kKeep) reloaded.erase(reloaded.begin(), reloaded.begin() + kKeep / 2);
    for (const tdb::TileChange& c : *got) {
      ++stats.changes_seen;
      changes_log.push_back(c);
      Key key{c.layer, c.id};
      if (is_overlay(c.layer)) key.layer = tdb::Layer::kHeight;  // it changes that height tile
      if (key.layer != tdb::Layer::kHeight && !loaders.count(key.layer)) continue;
      auto it = entries.find(key);
      if (it == entries.end()) continue;
      Entry& e = it->second;
      switch (e.state) {
        case TileState::kQueued:
        case TileState::kLoading: e.reload_again = true; break;  // its read may have come before the commit
        case TileState::kResident:
          // Asked for already: a worker may have read it before this commit, so once more after.
          if (e.reload_taken || e.reload_queued) e.reload_again = true;
          else if (!e.reload) ask_reload(e, key);
          break;
        default: break;  // unloaded or failed: the next load reads it; dirty or writing: its own edit stands
      }
    }
  }

  // A loaded height tile as it will be resident (nullptr for other layers), and what it costs.
  static std::unique_ptr<ResidentTile> make_resident(Loaded& l, std::uint64_t& bytes) {
    bytes = l.content ? l.content->bytes() : kEmptyLayerTileBytes;
    if (l.key.layer != tdb::Layer::kHeight) return nullptr;
    auto resident = std::make_unique<ResidentTile>();
    resident->id = l.key.id;
    resident->tile = std::move(*l.tile);
    resident->overlays = std::move(l.overlays);
    resident->state = TileState::kResident;
    bytes = tile_bytes(resident->tile) + overlay_bytes(resident->overlays);
    return resident;
  }

  // A reload's answer for a resident tile: swapped in place (the old one was visible meanwhile).
  void swap_reloaded(Entry& e, Loaded&& l) {
    const bool height = l.key.layer == tdb::Layer::kHeight;
    e.reload = e.reload_queued = e.reload_taken = false;
    if (!l.tile) {
      if (!l.transient && reported_failures.insert(l.key).second) stats.failures.push_back(key_name(l.key) + " (another host's version): " + l.tile.error().message);
      if (l.transient || e.reload_again) e.reload_again = false, ask_reload(e, l.key);  // ask again
      return;
    }
    std::uint64_t bytes = 0;
    std::unique_ptr<ResidentTile> resident = make_resident(l, bytes);
    stats.resident_bytes -= e.bytes;
    ++e.pins;  // not the one evicted to make room for itself
    evict_for(bytes);
    --e.pins;
    if (height) {
      if (e.resident) recycle(std::move(e.resident->tile.q));
      e.resident = std::move(resident);
    } else {
      e.content = std::move(l.content);
    }
    ++e.generation;
    if (height) e.resident->generation = e.generation, reloaded.push_back(l.key.id);
    e.bytes = bytes;
    stats.resident_bytes += bytes;
    stats.peak_resident_bytes = std::max(stats.peak_resident_bytes, stats.resident_bytes);
    ++stats.tiles_reloaded;
    if (e.reload_again) e.reload_again = false, ask_reload(e, l.key);
  }

  // A finished load of any layer: stale, transient, failed, or resident (within the budget).
  void swap_in(Loaded&& l) {
    const bool height = l.key.layer == tdb::Layer::kHeight;
    Entry& e = entries[l.key];
    stats.bytes_read += l.blob_bytes;
    stats.worker_busy_s += l.busy_s;
    stats.worker_cpu_s += l.cpu_s;
    const std::uint64_t decoded = height && l.tile ? l.tile->q.size() * sizeof(std::int32_t) : 0;
    stats.bytes_decoded += decoded;
    if (l.after_idle) {
      ++stats.loads_after_idle;
      stats.after_idle_busy_s += l.busy_s;
      stats.after_idle_bytes_decoded += decoded;
    }
    if (!l.overlays.empty()) ++stats.overlay_tiles_applied;
    if (l.ticket != e.ticket) {  // the answer to a request that is not the one the tile waits for
      ++stats.stale_loads;
      if (height && l.tile) recycle(std::move(l.tile->q));
      return;
    }
    // A reload's answer (taken by a worker, or answered before this frame could see it taken).
    if (e.state == TileState::kResident && (e.reload_taken || (e.reload && e.reload_queued))) return swap_reloaded(e, std::move(l));
    if (e.state != TileState::kLoading && e.state != TileState::kQueued) {  // a stale answer
      ++stats.stale_loads;
      if (height && l.tile) recycle(std::move(l.tile->q));
      return;
    }
    if (!l.tile && l.transient) {
      e.state = TileState::kUnloaded;
      e.reload_again = false;  // the next load reads what is there then
      return;
    }
    if (!l.tile) {
      e.reload_again = false;
      e.state = TileState::kFailed;
      ++stats.tiles_failed;
      if (reported_failures.insert(l.key).second) stats.failures.push_back(key_name(l.key) + ": " + l.tile.error().message);
      return;
    }
    std::uint64_t bytes = 0;
    std::unique_ptr<ResidentTile> resident = make_resident(l, bytes);
    evict_for(bytes);
    if (stats.resident_bytes + bytes > config.budget_bytes && e.pins == 0) {
      e.state = TileState::kUnloaded;  // no room without evicting something more wanted: drop it
      return;
    }
    if (height) e.resident = std::move(resident), e.resident->generation = e.generation;
    else e.content = std::move(l.content);
    e.bytes = bytes;
    e.state = TileState::kResident;
    e.last_use = frame;
    stats.resident_bytes += bytes;
    stats.peak_resident_bytes = std::max(stats.peak_resident_bytes, stats.resident_bytes);
    ++stats.tiles_loaded;
    if (!height) ++stats.layer_tiles_loaded;
    latencies_ms.push_back(std::chrono::duration<double, std::milli>(Clock::now() - e.requested).count());
    if (e.reload_again) e.reload_again = false, ask_reload(e, l.key);  // changed while it was read
  }

  void finish_writes(Written&& w) {
    if (!w.status && reported_failures.insert(Key{tdb::Layer::kHeight, TileId{~0u, 0, 0}}).second)
      stats.failures.push_back("write-back: " + w.status.error().message);
    for (const auto& [key, generation] : w.tiles) {
      Entry& e = entries[key];
      --e.writes_in_flight;
      if (w.status && generation > e.written_generation) {
        e.written_generation = generation;
        ++stats.tiles_written;
      }
      // Clean once the newest edit is on disk; writing while a write of it is in flight;
      // dirty otherwise (an edit came after, or the write failed).
      if (e.written_generation == e.edit_generation) e.state = TileState::kResident;
      else if (e.writes_in_flight > 0 && e.queued_generation == e.edit_generation) e.state = TileState::kWriting;
      else e.state = TileState::kDirty;
      if (e.resident) e.resident->state = e.state;
    }
  }

  void start_writeback() {
    std::vector<WriteJob> jobs;
    for (auto& [key, e] : entries) {
      if (e.state != TileState::kDirty || (!e.resident && !e.content)) continue;
      if (e.resident) jobs.push_back({key, e.edit_generation, e.resident->tile});
      else jobs.push_back({key, e.edit_generation, {}, e.content, loaders.at(key.layer).get()});  // immutable: shared, not copied
      e.queued_generation = e.edit_generation;
      ++e.writes_in_flight;
      e.state = TileState::kWriting;
      if (e.resident) e.resident->state = TileState::kWriting;
    }
    last_writeback = Clock::now();
    if (jobs.empty()) return;
    {
      std::lock_guard lock(mu);
      for (auto& j : jobs) write_jobs.push_back(std::move(j));
    }
    write_cv.notify_one();
  }

  void collect(double budget_ms, Clock::time_point t0) {
    for (;;) {
      std::deque<Loaded> got;
      std::deque<Written> wrote;
      {
        std::lock_guard lock(mu);
        wrote.swap(written);
        // Swap in a few at a time so the frame budget is checked between them.
        for (int k = 0; k < 4 && !loaded.empty(); ++k) {
          got.push_back(std::move(loaded.front()));
          loaded.pop_front();
        }
      }
      for (auto& w : wrote) finish_writes(std::move(w));
      if (got.empty()) break;
      for (auto& l : got) swap_in(std::move(l));
      if (ms_since(t0) > budget_ms) break;
    }
  }

  void update(std::span<const Viewer> viewers, std::span<const VehicleRequest> vehicles,
              std::span<const RegionRequest> regions, std::span<const LayerRequest> layer_requests) {
    const auto t0 = Clock::now();
    ++frame;
    collect(config.swap_budget_ms, t0);
    if (changes_db) follow_changes();

    // What is wanted now, and along each viewer's motion.
    std::unordered_map<TileId, double> wanted, vehicle_wanted;
    for (const Viewer& v : viewers) {
      traverse(v, v.x_m, v.y_m, v.z_m, 1.0, wanted);
      const double h = config.prefetch_horizon_s;
      if (v.vx_mps != 0 || v.vy_mps != 0 || v.vz_mps != 0)
        traverse(v, v.x_m + v.vx_mps * h, v.y_m + v.vy_mps * h, v.z_m + v.vz_mps * h, 0.5, wanted);
    }
    for (const VehicleRequest& r : vehicles) want_vehicle(r, vehicle_wanted);
    for (const auto& [id, p] : vehicle_wanted) want(wanted, id, p);
    for (const RegionRequest& r : regions) {
      if (r.level >= meta.levels) continue;
      const TileId a = tile_at(r.level, std::min(r.x0_m, r.x1_m), std::min(r.y0_m, r.y1_m));
      const TileId b = tile_at(r.level, std::max(r.x0_m, r.x1_m), std::max(r.y0_m, r.y1_m));
      for (std::uint32_t y = a.y; y <= b.y; ++y)
        for (std::uint32_t x = a.x; x <= b.x; ++x)
          for (TileId id{r.level, x, y}; id.level < meta.levels; id = id.parent()) want(wanted, id, r.priority + id.level);
    }
    // Every layer's wants, in one ranking: heights, what each loader follows, what is asked for.
    std::unordered_map<Key, double, KeyHash> all;
    auto want_key = [&all](const Key& k, double p) {
      auto [it, inserted] = all.emplace(k, p);
      if (!inserted) it->second = std::max(it->second, p);
    };
    for (const auto& [id, p] : wanted) want_key(hk(id), p);
    for (const auto& [layer, loader] : loaders) {
      if (loader->follow() == LayerLoader::Follow::kHeights)
        for (const auto& [id, p] : wanted) want_key({layer, id}, p);
      if (loader->follow() == LayerLoader::Follow::kVehicles)
        for (const auto& [id, p] : vehicle_wanted)
          if (id.level == 0) want_key({layer, id}, p);
    }
    for (const LayerRequest& r : layer_requests)
      if (loaders.count(r.layer) && r.id.level < meta.levels && grid(r.id.level).contains(r.id)) want_key({r.layer, r.id}, r.priority);

    // Keep the wanted set inside the budget (most wanted first), so loads never thrash.
    std::vector<std::pair<double, Key>> order;
    order.reserve(all.size());
    for (const auto& [key, p] : all) order.emplace_back(p, key);
    // Ties (a followed layer's tile and its height tile) go to heights first, then by key.
    std::sort(order.begin(), order.end(), [](const auto& a, const auto& b) {
      if (a.first != b.first) return a.first > b.first;
      if (a.second.layer != b.second.layer) return a.second.layer < b.second.layer;
      return a.second.id < b.second.id;
    });
    std::uint64_t full_tile = (std::uint64_t{meta.tile_size} + 1) * (meta.tile_size + 1) * 4 + sizeof(ResidentTile);
    for (const auto& overlay : config.height_overlays) full_tile += overlay->expected_bytes(meta);
    stats.pinned_bytes = 0;
    for (auto& [key, e] : entries) {
      e.wanted = false;
      if (e.pins > 0) stats.pinned_bytes += e.bytes;
    }
    std::uint64_t planned = stats.pinned_bytes;
    std::vector<Request> requests;
    for (const auto& [p, key] : order) {
      // A resident tile costs what it holds (its overlays' contents too); another, the estimate.
      const auto held = entries.find(key);
      const std::uint64_t cost = held != entries.end() && is_resident(held->second) ? held->second.bytes
                                 : key.layer == tdb::Layer::kHeight                  ? full_tile
                                                                                     : loaders.at(key.layer)->expected_bytes(meta);
      if (planned + cost > config.budget_bytes * 9 / 10) break;
      planned += cost;
      Entry& e = entries[key];
      e.wanted = true;
      if (is_resident(e)) {
        e.last_use = frame;
        continue;
      }
      if (e.state == TileState::kFailed || e.state == TileState::kLoading) continue;
      // Only what fits in the queue is queued; the rest stays unloaded and is asked for again
      // next frame (a tile marked queued must be in the queue, or it would look taken).
      if (requests.size() >= config.max_queue) continue;
      if (e.state == TileState::kUnloaded) {
        e.requested = Clock::now();
        e.requested_frame = frame;
        ++stats.misses;
        e.state = TileState::kQueued;
        ++e.ticket;
      }
      requests.push_back({key, p, key.layer == tdb::Layer::kHeight ? nullptr : loaders.at(key.layer).get(), e.ticket});
    }
    // Tiles another host changed, read again after the vehicles' tiles (which must be there) and
    // before the viewers' (what is shown of them is stale, but shown).
    std::unordered_set<Key, KeyHash> once;
    std::erase_if(reloads, [&](const Key& key) {
      const Entry& e = entries[key];
      return !e.reload || e.state != TileState::kResident || !once.insert(key).second;
    });
    // Within the queue's bound too: a reload that does not fit waits (still wanted) for a frame
    // with room.
    for (const Key& key : reloads) {
      if (requests.size() >= config.max_queue) break;
      requests.push_back({key, 5e5, key.layer == tdb::Layer::kHeight ? nullptr : loaders.at(key.layer).get(), entries[key].ticket});
    }
    // Replace the queue: requests no longer wanted are cancelled, the rest reprioritised. A
    // request that a worker took since the last frame (queued here, absent from the queue)
    // is loading and is not asked for again.
    std::vector<Request> old;
    {
      std::lock_guard lock(mu);
      std::unordered_set<Key, KeyHash> still_queued;
      for (const auto& r : queue) still_queued.insert(r.key);
      std::erase_if(requests, [&](const Request& r) {
        Entry& e = entries[r.key];
        if (e.state == TileState::kQueued && !still_queued.count(r.key) && e.requested_frame < frame) {
          e.state = TileState::kLoading;
          return true;
        }
        if (e.reload && e.reload_queued && !still_queued.count(r.key)) {  // a worker took the reload
          e.reload = false;
          e.reload_taken = true;
          return true;
        }
        if (e.reload) e.reload_queued = true;
        return false;
      });
      std::sort(requests.begin(), requests.end(), [](const Request& a, const Request& b) { return a.priority < b.priority; });
      old.swap(queue);
      queue = requests;
      for (auto& [key, e] : entries)
        if (e.state == TileState::kQueued && e.requested_frame < frame && !still_queued.count(key)) e.state = TileState::kLoading;
    }
    std::unordered_set<Key, KeyHash> requested;
    for (const auto& r : requests) requested.insert(r.key);
    for (const auto& r : old) {
      if (requested.count(r.key)) continue;
      Entry& e = entries[r.key];
      if (e.state == TileState::kQueued) {
        e.state = TileState::kUnloaded;
        ++stats.requests_cancelled;
      }
    }
    if (!requests.empty()) work_cv.notify_all();

    // Write back when due; a dirty tile that must be evicted is written first.
    const bool due = std::chrono::duration<double>(Clock::now() - last_writeback).count() >= config.writeback_interval_s;
    bool over = stats.resident_bytes > config.budget_bytes * 9 / 10;
    if (due || over) start_writeback();

    // Pinned set over budget: say so.
    stats.pinned_over_budget = stats.pinned_bytes > config.budget_bytes;
    {
      std::lock_guard lock(mu);
      stats.queue_depth = static_cast<std::uint32_t>(queue.size());
      stats.loading = loading;
    }
    stats.last_update_ms = ms_since(t0);
    stats.max_update_ms = std::max(stats.max_update_ms, stats.last_update_ms);
  }

  void mark_taken_as_loading() {
    std::unordered_set<Key, KeyHash> still;
    {
      std::lock_guard lock(mu);
      for (const auto& r : queue) still.insert(r.key);
    }
    for (auto& [key, e] : entries)
      if (e.state == TileState::kQueued && !still.count(key)) e.state = TileState::kLoading;
  }


  void drain() {
    for (;;) {
      {
        std::unique_lock lock(mu);
        done_cv.wait(lock, [&] { return (queue.empty() && loading == 0 && !writer_busy && write_jobs.empty()) || !loaded.empty() || !written.empty(); });
      }
      mark_taken_as_loading();
      collect(1e9, Clock::now());
      std::lock_guard lock(mu);
      if (queue.empty() && loading == 0 && loaded.empty() && !writer_busy && write_jobs.empty() && written.empty()) break;
    }
  }

  // The load latencies' percentiles, computed again only when loads were added (stats() is
  // asked every frame by long flights).
  std::size_t latencies_computed = 0;
  void compute_latency_stats() {
    if (latencies_ms.empty() || latencies_ms.size() == latencies_computed) return;
    latencies_computed = latencies_ms.size();
    auto pct = [&](double p) {
      std::vector<double> v = latencies_ms;
      const auto k = static_cast<std::size_t>(p * static_cast<double>(v.size() - 1));
      std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(k), v.end());
      return v[k];
    };
    stats.load_latency_ms_p50 = pct(0.5);
    stats.load_latency_ms_p99 = pct(0.99);
  }
};

Pager::Pager(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Pager::~Pager() {
  if (impl_) (void)flush();
}

Result<std::unique_ptr<Pager>> Pager::open(const std::filesystem::path& db_path, const PagerConfig& config) {
  if (config.budget_bytes == 0) return make_error(ErrorCode::kInvalidArgument, "pager budget must be positive");
  for (std::size_t k = 0; k < config.height_overlays.size(); ++k) {
    const auto& o = config.height_overlays[k];
    if (!o) return make_error(ErrorCode::kInvalidArgument, "a height overlay is null");
    if (o->layer() == tdb::Layer::kHeight) return make_error(ErrorCode::kInvalidArgument, "a height overlay must be a layer other than heights");
    for (std::size_t m = 0; m < k; ++m)
      if (config.height_overlays[m] && config.height_overlays[m]->layer() == o->layer())
        return make_error(ErrorCode::kInvalidArgument, std::string("height overlay '") + o->name() + "' is given twice");
  }
  auto db = tdb::TerrainDb::open(db_path, tdb::OpenMode::kReadOnly);
  if (!db) return std::move(db).error();
  auto impl = std::make_unique<Impl>();
  impl->meta = db->meta();
  impl->path = db_path;
  impl->config = config;
  // The coarsest level is loaded now and pinned: every height query has an answer from the
  // first frame on, however far the viewer is from what has streamed in.
  const tdb::LevelGrid top = impl->grid(impl->meta.levels - 1);
  for (std::uint32_t y = 0; y < top.tiles_y; ++y)
    for (std::uint32_t x = 0; x < top.tiles_x; ++x) {
      const TileId id{impl->meta.levels - 1, x, y};
      auto tile = db->read_height(id);
      if (!tile) return std::move(tile).error();
      std::vector<AppliedOverlay> overlays;
      if (!config.height_overlays.empty()) {
        std::vector<std::uint8_t> blob;
        if (auto st = impl->apply_overlays(*db, id, *tile, blob, overlays); !st) return std::move(st).error();
        if (!overlays.empty()) ++impl->stats.overlay_tiles_applied;
      }
      auto& e = impl->entries[hk(id)];
      e.resident = std::make_unique<ResidentTile>();
      e.resident->id = id;
      e.resident->tile = std::move(*tile);
      e.resident->overlays = std::move(overlays);
      e.bytes = tile_bytes(e.resident->tile) + Impl::overlay_bytes(e.resident->overlays);
      e.state = TileState::kResident;
      e.pins = 1;
      impl->stats.resident_bytes += e.bytes;
    }
  impl->stats.peak_resident_bytes = impl->stats.resident_bytes;
  if (config.follow_changes && db->shared()) {
    impl->changes_db.emplace(std::move(*db));
    // Polled from the frame thread: with the server away a poll fails at once (one connection
    // attempt, then none for half a second) rather than wait for it; the notifications missed
    // meanwhile are the tiles the next loads read anyway.
    impl->changes_db->set_retry_limit(0);
  }
  if (config.ready_buffers_on_open)
    for (std::size_t k = std::max(impl->ready_buffers(), impl->open_buffers()); k > 0; --k) {
      auto buffer = impl->warm_buffer();
      impl->free_buffers.push_back(std::move(buffer));  // no worker runs yet
    }
  // One core is the frame thread's: with a worker on every core the scheduler preempts it while
  // tiles decode (measured on 2 cores: frames of 3 ms at 1000 m/s, against 0.15 ms with one
  // worker, and the one worker pages in faster).
  const unsigned n = config.workers == 0 ? std::max(1u, tdb::default_threads() - 1) : config.workers;
  for (unsigned k = 0; k < n; ++k) impl->workers.emplace_back([p = impl.get()] { p->worker_loop(); });
  impl->writer = std::thread([p = impl.get()] { p->writer_loop(); });
  return std::unique_ptr<Pager>(new Pager(std::move(impl)));
}

const tdb::WorldMeta& Pager::meta() const { return impl_->meta; }

void Pager::update(std::span<const Viewer> viewers, std::span<const VehicleRequest> vehicles,
                   std::span<const RegionRequest> regions, std::span<const LayerRequest> layers) {
  impl_->update(viewers, vehicles, regions, layers);
}

Status Pager::add_layer(std::unique_ptr<LayerLoader> loader) {
  if (!loader) return make_error(ErrorCode::kInvalidArgument, "no loader");
  const tdb::Layer layer = loader->layer();
  if (layer == tdb::Layer::kHeight) return make_error(ErrorCode::kInvalidArgument, "heights are the pager's own layer");
  if (impl_->loaders.count(layer))
    return make_error(ErrorCode::kInvalidArgument, std::string("the ") + loader->name() + " layer is paged already");
  // A height overlay's tiles are read with the height tiles they change, and another host's
  // commit of one reloads the height tile: paged on its own too, its resident copy would go stale.
  if (impl_->is_overlay(layer))
    return make_error(ErrorCode::kInvalidArgument, std::string("the ") + loader->name() + " layer is a height overlay of this pager");
  // Only the main thread reads the map; workers and the writer get the loader's address with
  // each request and job (a unique_ptr's target does not move when the map grows).
  impl_->loaders.emplace(layer, std::move(loader));
  return Status::Ok();
}

bool Pager::pages(tdb::Layer layer) const { return layer == tdb::Layer::kHeight || impl_->loaders.count(layer) > 0; }

const LayerContent* Pager::find(tdb::Layer layer, TileId id) {
  auto it = impl_->entries.find(Key{layer, id});
  if (it == impl_->entries.end() || !Impl::is_resident(it->second)) return nullptr;
  it->second.last_use = impl_->frame;
  return it->second.content.get();
}

TileState Pager::state(tdb::Layer layer, TileId id) const {
  auto it = impl_->entries.find(Key{layer, id});
  return it == impl_->entries.end() ? TileState::kUnloaded : it->second.state;
}

Status Pager::edit(tdb::Layer layer, TileId id, std::shared_ptr<const LayerContent> content) {
  if (layer == tdb::Layer::kHeight) return make_error(ErrorCode::kInvalidArgument, "height tiles are edited with edit(id, tile)");
  if (!impl_->loaders.count(layer)) return make_error(ErrorCode::kInvalidArgument, std::string(tdb::to_string(layer)) + " is not paged");
  if (!content) return make_error(ErrorCode::kInvalidArgument, "an edit needs the tile's content");
  auto it = impl_->entries.find(Key{layer, id});
  if (it == impl_->entries.end() || !Impl::is_resident(it->second))
    return make_error(ErrorCode::kInvalidArgument, key_name(Key{layer, id}) + " is not resident");
  auto& e = it->second;
  impl_->stats.resident_bytes -= e.bytes;
  e.bytes = content->bytes();
  // An edit that grows the tile makes room within the budget as a load does (not by evicting
  // the tile itself).
  ++e.pins;
  impl_->evict_for(e.bytes);
  --e.pins;
  impl_->stats.resident_bytes += e.bytes;
  impl_->stats.peak_resident_bytes = std::max(impl_->stats.peak_resident_bytes, impl_->stats.resident_bytes);
  e.content = std::move(content);
  ++e.edit_generation;
  e.state = TileState::kDirty;
  // Its own edit stands: a reload in flight is dropped when it answers (stale), none is asked.
  e.reload = e.reload_queued = e.reload_taken = e.reload_again = false;
  ++e.ticket;
  return Status::Ok();
}

const ResidentTile* Pager::find(TileId id) {
  auto it = impl_->entries.find(hk(id));
  if (it == impl_->entries.end() || !it->second.resident) return nullptr;
  it->second.last_use = impl_->frame;
  return it->second.resident.get();
}

TileState Pager::state(TileId id) const {
  auto it = impl_->entries.find(hk(id));
  return it == impl_->entries.end() ? TileState::kUnloaded : it->second.state;
}

std::vector<TileId> Pager::resident_tiles() const {
  std::vector<TileId> out;
  for (const auto& [key, e] : impl_->entries)
    if (e.resident) out.push_back(key.id);
  std::sort(out.begin(), out.end());
  return out;
}

void Pager::pin(TileId id) { ++impl_->entries[hk(id)].pins; }

void Pager::unpin(TileId id) {
  auto it = impl_->entries.find(hk(id));
  const bool pinned = it != impl_->entries.end() && it->second.pins > 0;
  assert(pinned && "unpin without pin");
  if (pinned) --it->second.pins;
}

Result<HeightSample> Pager::height_at(double x_m, double y_m, std::uint32_t want_level) {
  const tdb::WorldMeta& m = impl_->meta;
  const double u0 = x_m / m.spacing_x_m, v0 = y_m / m.spacing_y_m;
  if (!std::isfinite(u0) || !std::isfinite(v0) || u0 < 0 || v0 < 0 || u0 > m.width - 1 || v0 > m.height - 1)
    return make_error(ErrorCode::kInvalidArgument, "point (" + std::to_string(x_m) + ", " + std::to_string(y_m) + ") m is outside the world");
  for (std::uint32_t level = std::min(want_level, m.levels - 1); level < m.levels; ++level) {
    const TileId id = impl_->tile_at(level, x_m, y_m);
    const ResidentTile* r = find(id);
    if (!r) continue;
    const tdb::LevelGrid g = impl_->grid(level);
    const double f = std::ldexp(1.0, static_cast<int>(level));
    // Level samples; the last level sample may lie short of the world's edge: clamp onto it.
    const double u = std::min(u0 / f, static_cast<double>(g.width - 1)), v = std::min(v0 / f, static_cast<double>(g.height - 1));
    const tdb::HeightTile& t = r->tile;
    const double lu = std::clamp(u - g.tile_first(id.x), 0.0, static_cast<double>(t.width - 1));
    const double lv = std::clamp(v - g.tile_first(id.y), 0.0, static_cast<double>(t.height - 1));
    const auto i = std::min(static_cast<std::uint32_t>(lu), t.width >= 2 ? t.width - 2 : 0u);
    const auto j = std::min(static_cast<std::uint32_t>(lv), t.height >= 2 ? t.height - 2 : 0u);
    const double fu = t.width >= 2 ? lu - i : 0, fv = t.height >= 2 ? lv - j : 0;
    const std::uint32_t i1 = std::min(i + 1, t.width - 1), j1 = std::min(j + 1, t.height - 1);
    const double h00 = t.height_m(i, j), h10 = t.height_m(i1, j), h01 = t.height_m(i, j1), h11 = t.height_m(i1, j1);
    const double h = tdb::cell_height(h00, h10, h01, h11, fu, fv);
    HeightSample s{h, level, level > want_level};
    if (s.fallback) ++impl_->stats.ancestor_fallbacks;
    else ++impl_->stats.hits;
    return s;
  }
  return make_error(ErrorCode::kNotFound, "no resident tile covers the point");
}

Status Pager::edit(TileId id, const tdb::HeightTile& tile) {
  if (!impl_->config.height_overlays.empty())
    return make_error(ErrorCode::kInvalidArgument, std::string("a pager with height overlays (") + impl_->config.height_overlays.front()->name() +
                                                       ") cannot edit heights (its samples are not the stored ones)");
  auto it = impl_->entries.find(hk(id));
  if (it == impl_->entries.end() || !it->second.resident)
    return make_error(ErrorCode::kInvalidArgument, "tile " + id.to_string() + " is not resident");
  auto& e = it->second;
  if (tile.width != e.resident->tile.width || tile.height != e.resident->tile.height ||
      tile.q.size() != std::size_t{tile.width} * tile.height)
    return make_error(ErrorCode::kInvalidArgument, "edited tile " + id.to_string() + " changes size or does not hold its samples");
  if (tile.quantum_m != impl_->meta.quantum_m)
    return make_error(ErrorCode::kInvalidArgument, "edited tile " + id.to_string() + " has another quantum than the world");
  e.resident->tile = tile;
  const auto [mn, mx] = std::minmax_element(tile.q.begin(), tile.q.end());
  e.resident->tile.min_q = *mn;
  e.resident->tile.max_q = *mx;
  ++e.edit_generation;
  e.state = TileState::kDirty;
  // Its own edit stands: a reload in flight is dropped when it answers (stale), none is asked.
  e.reload = e.reload_queued = e.reload_taken = e.reload_again = false;
  ++e.ticket;
  e.resident->state = TileState::kDirty;
  return Status::Ok();
}

Status Pager::flush() {
  impl_->start_writeback();
  impl_->drain();
  for (const auto& [key, e] : impl_->entries)
    if (e.state == TileState::kDirty) return make_error(ErrorCode::kIo, key_name(key) + " could not be written back");
  return Status::Ok();
}

void Pager::drain() { impl_->drain(); }

std::vector<TileId> Pager::take_reloaded() { return std::exchange(impl_->reloaded, {}); }

std::vector<tdb::TileChange> Pager::take_changes() { return std::exchange(impl_->changes_log, {}); }

const PagerStats& Pager::stats() const {
  impl_->compute_latency_stats();
  {
    std::lock_guard lock(impl_->mu);
    impl_->stats.buffer_warm_cpu_s = impl_->warm_cpu_s;
    impl_->stats.loads_without_ready_buffer = impl_->cold_loads;
    impl_->stats.free_buffer_bytes = 0;
    for (const auto& b : impl_->free_buffers) impl_->stats.free_buffer_bytes += b.capacity() * sizeof(std::int32_t);
  }
  return impl_->stats;
}

}  // namespace furrow::stream

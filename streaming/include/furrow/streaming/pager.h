#pragma once
// The quadtree tile pager: keeps the tiles that viewers and vehicles need resident, under one
// byte budget across every layer, loading and decoding on worker threads. Height tiles are its
// own; any other layer (soil, relief, dust, ocean...) is paged through a LayerLoader that the
// layer's module provides (cesium-native's TilesetContentLoader): the same states, priorities,
// LRU eviction and batched write-back of edited tiles, in the same transactions as heights.
//
// Threading contract (ARCHITECTURE.md): workers read, decode and encode tiles and never touch
// the caller's state; everything in this class's public interface is called from one thread,
// the main (frame) thread. The main thread only swaps finished tiles in, under a per-frame
// budget, so a burst of arrivals does not stall a frame.
//
// Tile state machine (TileState):
//   unloaded -> queued -> loading -> resident <-> dirty -> writing -> resident
//                 |          |          \-> (evicted) unloaded
//                 \----------\-> failed (corrupt or unreadable: reported once, never retried)
// A queued request that is no longer wanted is cancelled (back to unloaded) when viewers turn.
// Every layer's tiles go through the same states (dirty and writing after edit(layer, ...)).

#include <chrono>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "furrow/terrain_db/database.h"
#include "furrow/terrain_db/height_codec.h"
#include "furrow/terrain_db/result.h"
#include "furrow/terrain_db/tile_id.h"

namespace furrow::stream {

using tdb::TileId;

enum class TileState : std::uint8_t { kUnloaded, kQueued, kLoading, kResident, kDirty, kWriting, kFailed };
const char* to_string(TileState state) noexcept;

class HeightOverlay;

struct PagerConfig {
  std::uint64_t budget_bytes = 256ull << 20;   // resident tiles, decoded [bytes]
  unsigned workers = 0;                        // load/decode threads; 0: one per core but one (the frame thread's)
  double swap_budget_ms = 2.0;                 // main-thread time per frame for swapping tiles in [ms]
  double writeback_interval_s = 5.0;           // dirty tiles are written at least this often [s]
  double prefetch_horizon_s = 2.0;             // how far ahead along a viewer's motion to prefetch [s]
  double pixel_error = 2.0;                    // screen-space error a viewer tolerates [px]
  std::uint32_t max_queue = 4096;              // requests kept queued at once
  // Layers that change the heights they lie on as they load, for renderers (HeightOverlay: the
  // tracks' relief, make_relief_overlay() in layer_loaders.h, shows a trail from far away). A
  // height tile's worker job reads each overlay's tile of the same id and applies it before the
  // tile is visible, so a height tile is never seen without them. Such a pager refuses edit():
  // its samples are not the stored heights. Vehicles, which see tracks through the tracks layer,
  // leave it empty.
  std::vector<std::shared_ptr<const HeightOverlay>> height_overlays;
  // On a world that hosts share (a PostgreSQL world): take in the tiles other hosts commit. Each
  // update() polls the server's notifications; a resident tile of a paged layer that another
  // host changed is read again on a worker while the old one stays visible, then swapped in
  // (ResidentTile::generation counts the swaps; take_reloaded() lists them for clipmaps). With
  // height_overlays a changed overlay tile reloads the height tile it changes. Tiles with edits of
  // their own not yet written keep them. No effect on a file.
  bool follow_changes = true;
  // open() makes tile buffers for the start's burst before it returns, so that the first loads
  // decode into warm memory too: as many as the budget holds, at most 64 MiB (254 tiles of 257^2).
  // Beyond the ready set that idle workers keep (up to 63, 16 MB at 256 MiB) they count against
  // the budget until loads take them, and are given back before a tile is evicted. Costs open
  // about 0.3 ms a buffer on this project's VMs (38 ms at 32 MiB, 75 ms from 64 MiB up); for
  // long jobs (furrow fly).
  bool ready_buffers_on_open = false;
  // The most tile buffers idle workers keep populated and written for the next loads (a burst
  // into fresh pages costs more than the decode on this project's VMs), besides the limits of
  // 32 MB and a sixteenth of the budget. A flight crossing tiles every frame wants them all; a
  // drive, crossing a tile every few seconds, a few (furrow drive: 4), and the memory back.
  std::uint32_t max_ready_buffers = 64;
};

// A camera: position and velocity in local metres (x east, y north, z up).
struct Viewer {
  double x_m = 0, y_m = 0, z_m = 0;
  double vx_mps = 0, vy_mps = 0, vz_mps = 0;
  double dir_x = 1, dir_y = 0, dir_z = 0;  // view direction (need not be unit)
  double fov_y_rad = 1.0;
  double screen_height_px = 720;
};

// A vehicle needs the finest level under its footprint, now and along its motion.
struct VehicleRequest {
  double x_m = 0, y_m = 0;
  double vx_mps = 0, vy_mps = 0;
  double footprint_radius_m = 5;
};

// A rectangle of one pyramid level that must be resident (the clipmap's level windows).
struct RegionRequest {
  std::uint32_t level = 0;
  double x0_m = 0, y0_m = 0, x1_m = 0, y1_m = 0;
  double priority = 1e5;  // viewers' tiles rank by screen-space error [px], vehicles' at 1e6
};

// A tile of a layer other than heights, in memory, as its loader decoded it. Immutable once
// handed to the pager (an edit replaces it), so the writer can encode it while the main thread
// reads it.
struct LayerContent {
  virtual ~LayerContent() = default;
  virtual std::uint64_t bytes() const = 0;  // memory it holds, for the budget
};

// What a height overlay applied to a resident tile (PagerConfig::height_overlays).
struct AppliedOverlay {
  tdb::Layer layer = tdb::Layer::kRelief;
  std::shared_ptr<const LayerContent> content;
};

// A resident tile: decoded samples. Pointers stay valid until the next update(), drain() or
// flush() call (each may swap tiles in and evict others).
struct ResidentTile {
  TileId id;
  tdb::HeightTile tile;
  TileState state = TileState::kResident;
  // 0 as first loaded; +1 each time another host's commit was taken in (PagerConfig::follow_changes).
  std::uint64_t generation = 0;
  // The height overlays that changed the samples, in PagerConfig::height_overlays' order (those
  // the world stores no tile of here are not listed). Renderers shade with them (find_relief).
  std::vector<AppliedOverlay> overlays = {};
  const LayerContent* overlay(tdb::Layer layer) const {
    for (const AppliedOverlay& o : overlays)
      if (o.layer == layer) return o.content.get();
    return nullptr;
  }
};

// Loads, and writes back, one layer's tiles. decode and encode run on the pager's worker and
// writer threads: they must touch nothing but their arguments (and the loader's own constants).
class LayerLoader {
 public:
  virtual ~LayerLoader() = default;
  virtual tdb::Layer layer() const = 0;
  virtual const char* name() const = 0;
  // Which tiles are wanted without a LayerRequest for each: every tile that heights are wanted
  // for (kHeights, the same ids), or the level-0 tiles under the vehicles (kVehicles).
  enum class Follow { kRequested, kHeights, kVehicles };
  virtual Follow follow() const { return Follow::kRequested; }
  // What a full tile of this layer costs resident, before one is loaded (for planning) [bytes].
  virtual std::uint64_t expected_bytes(const tdb::WorldMeta& meta) const = 0;
  // The tile from its blob. present is false (and blob empty) when the world stores no such
  // tile: return the layer's default there, or nullptr for "nothing here" (the tile is then
  // resident and empty: find() gives nullptr, state() kResident). A kCorrupt error fails the
  // tile; others are transient (asked again).
  virtual Result<std::shared_ptr<const LayerContent>> decode(TileId id, std::span<const std::uint8_t> blob, bool present,
                                                             const tdb::WorldMeta& meta) const = 0;
  // The row to write for an edited tile.
  virtual Result<tdb::TileWrite> encode(TileId id, const LayerContent& content, const tdb::WorldMeta& meta) const = 0;
};

// A layer that changes the heights it lies on as they load (PagerConfig::height_overlays). apply
// runs on the pager's worker threads (and in open() for the coarsest level): it must touch
// nothing but its arguments (and the overlay's own constants).
class HeightOverlay {
 public:
  virtual ~HeightOverlay() = default;
  virtual tdb::Layer layer() const = 0;
  virtual const char* name() const = 0;  // never null
  // What it adds to a height tile resident, before one is loaded (for planning; a loaded tile
  // counts what it holds) [bytes].
  virtual std::uint64_t expected_bytes(const tdb::WorldMeta& meta) const = 0;
  // Changes the samples of `heights` by the layer's tile of the same id, from its blob (present
  // false, blob empty: the world stores none there), and returns what the resident tile keeps of
  // it (nullptr: nothing, the heights untouched). Not the tile's shape or quantum (refused); the
  // pager computes min_q and max_q again after the overlays. A kCorrupt error fails the height
  // tile (the picture would otherwise be silently wrong); others are transient (asked again).
  virtual Result<std::shared_ptr<const LayerContent>> apply(TileId id, std::span<const std::uint8_t> blob, bool present,
                                                           tdb::HeightTile& heights, const tdb::WorldMeta& meta) const = 0;
};

// One tile of a layer wanted now (in addition to what loaders follow).
struct LayerRequest {
  tdb::Layer layer = tdb::Layer::kSoil;
  TileId id;
  double priority = 1e6;  // as RegionRequest::priority
};

struct PagerStats {
  std::uint64_t hits = 0;                   // height queries answered by the finest wanted level
  std::uint64_t misses = 0;                 // tiles requested that were not resident
  std::uint64_t ancestor_fallbacks = 0;     // queries answered by a coarser resident ancestor
  std::uint64_t tiles_loaded = 0;           // every layer
  std::uint64_t layer_tiles_loaded = 0;     // of layers other than heights
  std::uint64_t tiles_evicted = 0;
  std::uint64_t tiles_written = 0;
  std::uint64_t tiles_failed = 0;
  std::uint64_t requests_cancelled = 0;
  std::uint64_t stale_loads = 0;            // loads that finished after the tile stopped being wanted
  std::uint64_t bytes_read = 0;             // blob bytes read from the database
  std::uint64_t bytes_decoded = 0;          // decoded sample bytes
  std::uint64_t overlay_tiles_applied = 0;  // loaded height tiles a height overlay changed
  std::uint64_t changes_seen = 0;           // tiles other hosts committed (PagerConfig::follow_changes)
  std::uint64_t tiles_reloaded = 0;         // resident tiles read again for them
  std::uint64_t resident_bytes = 0;
  std::uint64_t peak_resident_bytes = 0;
  std::uint64_t pinned_bytes = 0;
  bool pinned_over_budget = false;          // the pinned set alone exceeds the budget
  std::uint32_t queue_depth = 0;
  std::uint32_t loading = 0;
  double load_latency_ms_p50 = 0;           // request to resident
  double load_latency_ms_p99 = 0;
  double worker_busy_s = 0;                 // time workers spent reading and decoding
  double worker_cpu_s = 0;                  // of it, on the CPU (the rest: preempted, or the disk)
  // Loads a worker began after it had found no work (the first of each burst, one for each idle
  // worker), apart: they run with the worker's caches cold, those that follow them in a burst
  // warm. Counted as worker_busy_s is: every answered load (stale, failed and reloads too).
  std::uint64_t loads_after_idle = 0;
  double after_idle_busy_s = 0;             // of worker_busy_s
  std::uint64_t after_idle_bytes_decoded = 0;  // of bytes_decoded
  double buffer_warm_cpu_s = 0;             // idle workers' CPU time making tile buffers ready (outside the loads)
  std::uint64_t loads_without_ready_buffer = 0;  // height loads that had to fault in fresh memory themselves
  std::uint64_t free_buffer_bytes = 0;      // tile buffers kept for loads (ready and spare), outside resident_bytes
  double last_update_ms = 0;                // main-thread time of the last update()
  double max_update_ms = 0;
  std::vector<std::string> failures;        // one line per failed tile, reported once
};

// One height query's answer.
struct HeightSample {
  double height_m = 0;
  std::uint32_t level = 0;   // the level that answered
  bool fallback = false;     // a coarser level than wanted answered
};

class Pager {
 public:
  static Result<std::unique_ptr<Pager>> open(const std::filesystem::path& db, const PagerConfig& config = {});
  ~Pager();
  Pager(const Pager&) = delete;
  Pager& operator=(const Pager&) = delete;

  const tdb::WorldMeta& meta() const;

  // Called once per frame: computes what is wanted from the viewers and vehicles, queues and
  // cancels requests, swaps finished tiles in (under swap_budget_ms), evicts least recently
  // used tiles over budget, and starts write-back of dirty tiles when due.
  void update(std::span<const Viewer> viewers, std::span<const VehicleRequest> vehicles = {},
              std::span<const RegionRequest> regions = {}, std::span<const LayerRequest> layers = {});

  // Pages another layer through its loader from now on. Fails for heights (the pager's own), for
  // a layer already added, and for one of PagerConfig::height_overlays.
  Status add_layer(std::unique_ptr<LayerLoader> loader);
  bool pages(tdb::Layer layer) const;
  // A layer's tile if resident with content, else nullptr (absent and not-yet-loaded alike: see
  // state()). Touches it for the LRU. Valid until the next update(), drain() or flush().
  const LayerContent* find(tdb::Layer layer, TileId id);
  TileState state(tdb::Layer layer, TileId id) const;
  // Replaces a resident layer tile and marks it dirty: written back (loader's encode) in the
  // same batched transactions as height edits, before eviction and every writeback_interval_s.
  Status edit(tdb::Layer layer, TileId id, std::shared_ptr<const LayerContent> content);

  // The tile if resident (or dirty/writing), else nullptr. Touches it for the LRU.
  const ResidentTile* find(TileId id);
  TileState state(TileId id) const;
  // Every tile with samples in memory now.
  std::vector<TileId> resident_tiles() const;

  // Pinned tiles are never evicted. Pins nest.
  void pin(TileId id);
  void unpin(TileId id);

  // Surface height from the finest resident level at or above `want_level`.
  Result<HeightSample> height_at(double x_m, double y_m, std::uint32_t want_level = 0);

  // Replaces a resident tile's samples and marks it dirty: it is written back in a batched
  // transaction before it can be evicted, and at least every writeback_interval_s.
  Status edit(TileId id, const tdb::HeightTile& tile);
  // Writes every dirty tile now and waits (for shutdown and tests).
  Status flush();

  // Waits until nothing is queued or loading (for tests and benchmarks), then swaps in everything.
  void drain();
  // Height tiles swapped for another host's version since the last call (a clipmap fills their
  // samples again: lod::Clipmap::invalidate), and every change other hosts committed, of any
  // layer, paged or not (a renderer reads its track meshes again for the tracks layer's).
  std::vector<TileId> take_reloaded();
  std::vector<tdb::TileChange> take_changes();

  const PagerStats& stats() const;

 private:
  struct Impl;
  explicit Pager(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

// Geometric error of a level [m]: the largest height error of level `level` against level 0
// is bounded by its sample spacing times a slope factor; the pager uses this to choose levels.
double level_error_m(const tdb::WorldMeta& meta, std::uint32_t level);

}  // namespace furrow::stream

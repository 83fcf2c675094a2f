#pragma once
// Laying tracks: each wheel step lays a patch quad (its depth and rims from terramechanics) into
// the level-0 tiles it overlaps; a tile's patches are kept in memory while vehicles are near it,
// then stitched into the tile (furrow::tracks), checked, and written to the world's tracks layer
// in one transaction, together with the relief layer's tiles of every pyramid level the ruts
// lower (so that renderers show the trail from far away). A tile driven over again is read back first (its stored patches are the
// source of truth) and compared, byte for byte, with what was written. Memory is bounded by the
// open tiles, not by the distance driven.

#include <cstdint>
#include <deque>
#include <functional>
#include <future>
#include <initializer_list>
#include <map>
#include <memory>
#include <optional>
#include <set>
#include <span>
#include <string>
#include <unordered_map>
#include <vector>

#include "furrow/terrain_db/database.h"
#include "furrow/terrain_db/grid_layers.h"
#include "furrow/tracks/track_tile.h"
#include "furrow/vehicles/vehicle.h"

namespace furrow::veh {

// This process's resident bytes (/proc/self/statm), 0 where that cannot be read.
std::uint64_t resident_bytes();

struct TrailOptions {
  double resolution_m = 0.1;         // the patch meshes' longest edge
  std::size_t max_open_tiles = 12;   // tiles with patches in memory at most
  double keep_distance_m = 0;        // 0: one tile's width; tiles farther from every vehicle are written
  // On a shared world whose server is away: the most patches held in memory for it (laid, not
  // yet committed) before the drive gives up. Each costs about sizeof(TrackPatch) +
  // sizeof(PatchField) + its bucket entries, under 2 kB: 100,000 patches, under 200 MB, are
  // about 8 km of a 6-wheeled truck's ruts.
  std::size_t max_queued_patches = 100'000;
  // Stitching a tile allocates and frees tens of megabytes in pieces. Freed memory the process
  // holds (resident beyond the heap's live blocks, over what it held when the writer was made)
  // is kept for the next tile's build up to this much; when it holds more after a write, all of
  // it is handed back (malloc_trim). Handing it all back after every write (0) keeps a drive
  // 40 MB smaller between writes and 6-8 % lower at its peak, and makes it 1.4 times slower:
  // each build faults its pages in again (on this project's VMs ~4.5 us a page).
  std::size_t kept_free_bytes = std::size_t{128} << 20;
  // At the end of a drive on a shared world: the most tiles of other hosts' published patches
  // that nobody is left to stitch (take_over_published) this writer stitches; the rest are left
  // to the next drive's end or `furrow db settle`. 0: none.
  std::size_t settle_tiles_at_end = 4;
  // A local world's tiles that the vehicles leave are stitched, checked and encoded on threads
  // of their own while the drive goes on (at most this many writes at once; 0: on the drive's
  // thread, the drive waiting), and committed (their relief with them) in the order they were
  // left: at the commit_after_settles-th settle after, or sooner when anything needs them (a
  // wheel coming back to one, more writes than threads, a heartbeat, the end), waiting for a build
  // not done yet. The commits fall on the same steps however fast the machine is, and every tile,
  // relief and hash is what the drive writes at once. A shared world (or a file with published
  // patches) always writes at once: its writes publish, leave and merge with other hosts' under
  // the lock. Two by default: on this project's 2-core machine a 100 km drive took 30-32 s at once
  // and 21 s with two builders, for 6-25 MB more memory (two stitches at once; RSS minus the
  // pager's cache 71-90 MB against 64-72). A fixed number, not the machine's cores: when the
  // commits fall depends on it (more writes waiting than builders commit the oldest), and a
  // drive commits on the same steps on every machine, its memory as measured here.
  std::size_t build_threads = 2;
  // At the Drive's defaults (a settle every 20 steps of 0.05 s) 100 settles are 100 s of driving
  // (a tile stays open, uncommitted, for as long while vehicles are near it): the longest a tile
  // left goes uncommitted. Driving flat out that is about half a second, longer than a build
  // takes (20 settles: the drive waited for most builds).
  std::uint64_t commit_after_settles = 100;
};

struct TrailStats {
  std::uint64_t patches = 0;           // patches laid (one per wheel step)
  std::uint64_t patches_dropped = 0;   // in tiles that cannot hold tracks (partial edge tiles)
  std::uint64_t tiles_written = 0;     // tile writes (a tile written twice counts twice)
  std::uint64_t tiles_revisited = 0;   // tiles read back from the layer to add to them
  std::uint64_t revisit_mismatches = 0;// read back differently from what was written (must be 0 unless other hosts write)
  std::uint64_t tiles_merged = 0;      // written as the union with patches another writer had stored
  std::uint64_t write_failures = 0;    // tiles whose stitched mesh failed its check (kept as they were)
  std::uint64_t relief_writes = 0;     // relief tiles written (all levels)
  double relief_s = 0;                 // computing them (rasterising the ruts, the pyramid, encoding)
  // Where a tile write's time goes (what a vehicle step that writes waits for): building the
  // tracks tiles (stitching, the exact and the CGAL checks, encoding), the transactions, and the
  // longest write (its tiles' build, their relief and the one transaction).
  double build_s = 0;
  double commit_s = 0;
  double write_s_max = 0;
  // Tile writes built beside the drive (TrailOptions::build_threads), and how long the drive's
  // thread waited for them to be built (the rest of build_s ran beside the drive).
  std::uint64_t background_writes = 0;
  double build_wait_s = 0;
  // What the open tiles hold at most: patches (each with its field and bucket entries, about
  // 0.7 kB), and the decoded size a tracks tile has once built (mesh, labels, patches), the unit
  // a pager would keep resident for the same tile.
  std::uint64_t peak_open_patches = 0;
  std::uint64_t peak_open_bytes = 0;
  std::uint64_t peak_built_tile_bytes = 0;
  // The patches the tiles as this writer last wrote them leave out of their meshes (kept in
  // their set_aside; a tile written again counts once, as built last):
  std::uint64_t patches_degenerate = 0;// dropped when stitched: within a millimetre of an older pass, rounding turned them over
  std::uint64_t patches_near_copies = 0;   // left out when stitched: deeper ruts make the surface they would (tracks::near_copies)
  double drop_excess_m = 0;           // the most a dropped patch held (TrackTile::drop_excess_m): 0 when another pass covered each
  std::uint64_t peak_open_tiles = 0;
  std::uint64_t patch_placements = 0;  // patches laid into tiles (a patch over a border counts in each)
  std::uint64_t tiles_refreshed = 0;   // open tiles re-read because another host wrote them
  std::uint64_t patches_from_others = 0;  // patches other hosts laid, taken into open tiles
  std::uint64_t patches_published = 0;    // patches published at heartbeats (track_patches layer)
  std::uint64_t offline_commits = 0;      // commits deferred because the server was away
  std::uint64_t tiles_left_to_others = 0; // tiles left while other hosts laid tracks there: published, not stitched (the last to leave stitches)
  std::uint64_t tiles_taken_over = 0;     // tiles left to hosts that stopped before stitching them, stitched by this one
  // take_over_published: tiles of published patches nobody was left to stitch, stitched by this
  // writer; those whose stitch or read failed (left published); the time it took. Not part of
  // the figures above (tile counts, hashes, bytes, patches taken in, build and commit times):
  // they are the drive's own tiles.
  std::uint64_t tiles_settled = 0;
  std::uint64_t settle_failures = 0;
  double settle_s = 0;
  std::uint64_t peak_queued_patches = 0;  // the most patches held for a server that was away
  std::uint64_t heap_trims = 0;           // writes after which freed memory was handed back (kept_free_bytes)
  std::uint64_t peak_free_heap_bytes = 0; // the most freed memory the process held after a write (as kept_free_bytes counts it)
  std::map<std::string, std::string> hashes;     // tile "level/x/y" -> hash of its blob as written last
  std::map<std::string, std::uint64_t> bytes;    // tile -> blob bytes
  std::uint64_t track_bytes() const;
};

// What the tracks are at a point: the displacement they make there, and the patch whose rut is
// deepest there (its ground state is what the next pass continues from).
struct TrackProbe {
  double displacement_m = 0;                 // as displacement_at
  const tracks::TrackPatch* deepest = nullptr;  // valid until the next call on the writer
  double deepest_displacement_m = 0;
};

class TrailWriter {
 public:
  // on_commit is called after each committed transaction with the tiles it wrote.
  TrailWriter(tdb::TerrainDb& db, TrailOptions options, std::function<void(const std::vector<std::string>&)> on_commit = {});
  // Commits a write still building (finish_writes); on_commit must still be callable then.
  ~TrailWriter();
  TrailWriter(const TrailWriter&) = delete;
  TrailWriter& operator=(const TrailWriter&) = delete;

  // Adds one patch (world metres) to every level-0 tile it overlaps.
  Status lay(const tracks::TrackPatch& patch);
  // Writes the tiles farther than keep_distance from every position (and the least recently
  // used while more than max_open_tiles are open).
  Status settle(std::span<const Point> positions);
  Status flush_all();
  // Waits for the writes building beside the drive (TrailOptions::build_threads), if any, and
  // commits them in order. Every other call that reads or writes the stored tracks does so first.
  Status finish_writes();
  // How many builder threads stitch beside the drive: TrailOptions::build_threads on a local
  // world, 0 where every write is made at once (build_threads 0, a shared world, a file with
  // published patches).
  std::size_t builder_threads() const { return builds_in_background() ? options_.build_threads : 0; }
  // The failed commit of a write built beside the drive, which every later write returns (Ok
  // while none failed). A probe (displacement_at) that commits such a write first cannot
  // return it; the drive's step does.
  Status write_status() const { return write_error_ ? Status(*write_error_) : Status::Ok(); }
  // A heartbeat on a shared world: publishes the patches laid since the last one into the
  // track_patches layer (one transaction, no stitching) and keeps the tiles open, so that the
  // other hosts see the ruts while this one still drives there. The tracks tiles are stitched
  // as the vehicles leave them (settle), which takes the published patches into them.
  Status commit_open();
  // commit_open's publish alone (no take-over of tiles left to others).
  Status publish_open();
  // Every level-0 tile of the world with published patches (the track_patches layer) that no
  // host is present in and this writer has not open: stitched, as if this host had been the
  // last to leave it (tiles_settled). Such patches are left by a host that died while it was in
  // the tile after every other host there had finished, or by one that never entered it. A
  // shared world's drive calls it at its end (flush_all); `furrow db settle` alone. A tile
  // another host is in is left to that host.
  // At most max_tiles of them tried (from a random place in the list; tiles others are in are
  // passed over, not counted). A tile that fails (unreadable, or its stitch fails
  // its check) is counted in settle_failures, its reason in last_settle_error(), and the others are
  // still settled; only a failure to list them or a server that is away is returned.
  Status take_over_published(std::size_t max_tiles = SIZE_MAX);
  // The tiles take_over_published stitched, "level/x/y" -> the hash of the tracks tile stored;
  // why the last tile it could not settle failed (empty: none did).
  const std::map<std::string, std::string>& settled_hashes() const { return settled_hashes_; }
  std::string last_settle_error() const { return last_settle_error_; }
  // Other hosts wrote these tiles (TerrainDb::poll_changes): the open ones take the patches they
  // do not hold yet, so that the wheels ride in the other vehicles' ruts; the others are read
  // afresh when next needed.
  Status refresh(std::span<const tdb::TileChange> changes);
  // Reads the stored hash of every tile in stats().hashes again (a shared world's tiles as this
  // host sees them now, other hosts' merges included).
  Status reread_hashes();
  // The displacement the tracks make at (x, y): the deepest cut of the patches there, else the
  // highest rim, 0 off the tracks. Opens the tile (reads its stored patches) if it has tracks.
  double displacement_at(double x, double y);
  TrackProbe probe(double x, double y);
  const TrailStats& stats() const { return stats_; }
  std::string last_error() const { return last_error_; }

 private:
  struct OpenTile {
    tdb::TileId id;
    std::vector<tracks::TrackPatch> patches;
    std::vector<tracks::PatchField> fields;            // one per patch, for displacement_at
    // 2 m cells over the tile -> patches, only the cells patches touch (a tile of a 75 m DEM
    // is 19 km across: a dense grid of cells would be 90 million).
    std::unordered_map<std::uint64_t, std::vector<std::uint32_t>> buckets;
    double origin_x = 0, origin_y = 0;
    std::uint32_t buckets_per_side = 0;
    std::uint64_t last_touch = 0;
    bool dirty = false;
    std::vector<tracks::TrackPatch> unpublished;  // laid since the last heartbeat (commit_open)
    bool stale = false;  // opened while the server was away: what it stores is taken in later
    bool present = false;  // marked present in the tile on the server (TerrainDb::enter_tile)
    bool entered = false;  // enter_tile asked (once per opening)
  };
  Status write_now(std::vector<tdb::TileId> ids);
  // One tile of a write: what its build needs, taken from the open tile on the drive's thread,
  // and what the build gives (on the background thread or at once).
  struct TileBuild {
    tdb::TileId id;
    std::vector<float> heights;
    double min_m = 0, max_m = 0, origin_x = 0, origin_y = 0;
    std::vector<tracks::TrackPatch> patches;         // the tile's, to stitch
    std::vector<tracks::TrackPatch> relief_patches;  // for its relief (relief_patches)
    std::vector<tracks::TrackPatch> accounted;       // on a shared world: its patches as published
    std::vector<std::uint8_t> unpublished;           // on a shared world: those not published yet, encoded
    // The build's result:
    std::optional<Error> failed;
    bool fatal = false;  // failed by running out of memory or an exception: the drive stops (commit returns it)
    std::vector<std::uint8_t> blob;
    std::uint32_t near_copies = 0, dropped = 0;
    double excess_m = 0, build_s = 0;
    std::uint64_t built_bytes = 0;
  };
  // The dirty tiles of ids, ready to build (their open tiles are not dirty any more).
  Status prepare(std::span<const tdb::TileId> ids, std::vector<TileBuild>& builds);
  // What every tile's build takes from the world and the options (copied to the builders).
  struct BuildParams {
    std::uint32_t cells = 0;
    double spacing_m = 0, resolution_m = 0;
  };
  BuildParams build_params() const { return {db_.grid(0).tile_size, db_.meta().spacing_x_m, options_.resolution_m}; }
  // Stitches, checks and encodes one tile; touches nothing but its argument.
  static void build(TileBuild& b, const BuildParams& params);
  // The built tiles, their published sets and their relief in one transaction.
  Status commit(std::vector<TileBuild>& builds);
  bool builds_in_background() const { return options_.build_threads > 0 && !reads_published_ && !db_.shared(); }
  struct PendingWrite {
    std::future<std::vector<TileBuild>> built;
    std::set<tdb::TileId> ids;
    std::uint64_t due_settle = 0;  // committed at this settle at the latest
  };
  std::uint64_t settles_ = 0;
  std::deque<PendingWrite> pending_;   // writes building beside the drive (or queued for it), oldest first
  struct Builders;                     // the threads that build them (TrailOptions::build_threads), made at the first
  std::unique_ptr<Builders> builders_;
  std::optional<Error> write_error_;   // a background write's commit failed: every later write returns it
  Status finish_front();               // waits for the oldest pending write and commits it
  bool pending_has(tdb::TileId id) const;
  Status finish_due_writes();          // commits the pending writes, oldest first, due at this settle
  void note_open_peak();               // TrailStats' peaks of what the open tiles hold
  std::uint64_t held_free_bytes() const;  // as TrailOptions::kept_free_bytes counts it
  std::uint64_t open_bytes() const;
  // A commit failed because the server is away (a shared world): the patches stay queued; fails
  // only when the queue outgrows max_queued_patches.
  Status defer(const Error& why);
  // Takes the stored patches of a tile (from the given layers: its tracks tile, its published
  // set) that the open tile lacks; they count as other hosts'.
  Status take_stored(OpenTile& t, std::initializer_list<tdb::Layer> layers);
  // On a shared world, before the tiles `ids` are written as this host leaves them: publishes
  // their patches, says it leaves each, and leaves those that other hosts still lay tracks in
  // to them (not dirty any more); `stitching` gets those it stitches while present there.
  Status leave_to_others(std::span<const tdb::TileId> ids, std::vector<tdb::TileId>& stitching);
  // Tiles this host left to others that nobody is in any more while patches are still published
  // there (the host they were left to stopped first): stitched by this host. At heartbeats and
  // at the end.
  Status take_over_left(bool at_end);
  // The same for any set of tiles: those stitched leave the set and count in `stitched`; with
  // `failed`, a tile that cannot be read or stitched counts there and is left (else its error is
  // returned).
  Status take_over(std::set<tdb::TileId>& tiles, std::uint64_t& stitched, bool at_end, std::uint64_t* failed = nullptr);
  Status open_tile(tdb::TileId id);
  void index_patch(OpenTile& t, std::size_t k);
  std::optional<tdb::TileId> tile_at(double x, double y) const;
  Status write(std::vector<tdb::TileId> ids);
  // The relief tiles (every level) the patches of a tile lower, merged into `relief` (read from
  // the world the first time a tile is met): level 0 from the tile's patches
  // (tracks::rasterise_ruts), each level above from the one below (tracks::reduce_relief) where
  // a sample below changed; depths only deepen and coverages only rise, as the merge has them.
  // The relief this transaction writes: tiles of every level, and whether each changed.
  struct ReliefEdit {
    tdb::ReliefTile tile;
    bool changed = false;
  };
  Status add_relief(tdb::TileId tile_id, const std::vector<tracks::TrackPatch>& patches, std::map<tdb::TileId, ReliefEdit>& relief);
  // The patches whose ruts lower the tile's relief samples: its own and the open tiles' beside it
  // that reach its edge samples' footprints, as stored (quantised, canonical order, once each).
  std::vector<tracks::TrackPatch> relief_patches(const OpenTile& tile) const;

  tdb::TerrainDb& db_;
  TrailOptions options_;
  std::function<void(const std::vector<std::string>&)> on_commit_;
  std::uint64_t baseline_beyond_live_ = 0;  // resident memory beyond the live heap when made
  // What each tile as last written leaves out (the sums and the most are in stats_).
  struct LeftOut {
    std::uint32_t near_copies = 0, dropped = 0;
    double excess_m = 0;
  };
  void count_left_out(const std::string& tile, LeftOut l);
  std::map<std::string, LeftOut> left_out_;
  std::map<tdb::TileId, OpenTile> open_;
  std::set<tdb::TileId> absent_;  // tiles known to hold no tracks (probe asks the world once)
  std::set<tdb::TileId> left_to_others_;  // tiles left to others to stitch, until stitched or taken over (take_over_left)
  std::set<std::string> left_keys_;       // every tile it left to others (their hashes: reread_hashes)
  std::set<tdb::TileId> tried_;           // every tile this writer wrote or tried to (not settled again)
  std::map<std::string, std::string> settled_hashes_;
  std::string last_settle_error_;
  std::uint64_t take_over_attempts_ = 0;  // tiles take_over opened to stitch (take_over_published's bound)
  // Whether tiles take in and clear the published patches (track_patches): a shared world, or a
  // file that holds some (pulled from a server where hosts had published them).
  bool reads_published_ = false;
  std::uint64_t clock_ = 0;
  TrailStats stats_;
  std::string last_error_;
};

// The patch a wheel lays between two steps: from its previous ends (left, right of the rut,
// rims included) to its current ones, with the rut depth and rims from terramechanics.
tracks::TrackPatch wheel_patch(const std::array<Point, 2>& back, const std::array<Point, 2>& front, double depth_m,
                               double rim_height_m, double rim_fraction, double distance_m);

}  // namespace furrow::veh

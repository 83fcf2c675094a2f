#include "furrow/vehicles/trail.h"

#include "furrow/tracks/relief.h"

#include <malloc.h>
#include <unistd.h>

#include <algorithm>
#include <random>
#include <system_error>
#include <chrono>
#include <future>
#include <deque>
#include <thread>
#include <mutex>
#include <condition_variable>
#include <memory>
#include <cmath>
#include <cstdio>

namespace furrow::veh {

std::uint64_t TrailStats::track_bytes() const {
  std::uint64_t s = 0;
  for (const auto& [k, b] : bytes) s += b;
  return s;
}

std::uint64_t resident_bytes() {
  std::FILE* f = std::fopen("/proc/self/statm", "r");
  if (!f) return 0;
  unsigned long long pages = 0, resident = 0;
  const bool read = std::fscanf(f, "%llu %llu", &pages, &resident) == 2;
  std::fclose(f);
  return read ? resident * static_cast<std::uint64_t>(sysconf(_SC_PAGESIZE)) : 0;
}

namespace {

// Keeps the longest of the writes it times (TrailStats::write_s_max): from its making to its end,
// whatever the write ends in (a failed commit is waited for too).
struct LongestWrite {
  double& max_s;
  std::chrono::steady_clock::time_point t0 = std::chrono::steady_clock::now();
  ~LongestWrite() { max_s = std::max(max_s, std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count()); }
};

// Resident memory that is not in the heap's live blocks (every arena, mmapped blocks included).
// mallinfo2's free counts (fordblks) are no measure of it: malloc_trim hands the pages of free
// blocks back but leaves the blocks on the free lists.
std::uint64_t resident_beyond_live() {
  const struct mallinfo2 mi = mallinfo2();
  const std::uint64_t live = mi.uordblks + mi.hblkhd, rss = resident_bytes();
  return rss > live ? rss - live : 0;
}

}  // namespace

TrailWriter::TrailWriter(tdb::TerrainDb& db, TrailOptions o, std::function<void(const std::vector<std::string>&)> on_commit)
    : db_(db), options_(o), on_commit_(std::move(on_commit)), baseline_beyond_live_(resident_beyond_live()) {
  if (db_.shared()) {
    reads_published_ = true;
  } else {
    auto published = db_.count_tiles(tdb::Layer::kTrackPatches, 0);
    reads_published_ = published && published->total() > 0;
  }
}

tracks::TrackPatch wheel_patch(const std::array<Point, 2>& back, const std::array<Point, 2>& front, double depth_m, double rim_height_m,
                               double rim_fraction, double distance_m) {
  tracks::TrackPatch p;
  p.quad.corners = {tracks::Point2{back[0].x, back[0].y}, tracks::Point2{back[1].x, back[1].y}, tracks::Point2{front[1].x, front[1].y},
                    tracks::Point2{front[0].x, front[0].y}};
  p.depth_m = depth_m;
  p.rim_height_m = rim_height_m;
  p.rim_fraction = rim_fraction;
  p.distance_along_m = distance_m;
  p.taper_back = p.taper_front = false;  // a chain: the rut runs on from quad to quad
  return p;
}

std::optional<tdb::TileId> TrailWriter::tile_at(double x, double y) const {
  const tdb::TileAtPoint p = tdb::tile_at(db_.meta(), 0, x, y);
  if (!p.inside) return std::nullopt;
  return p.id;
}

void TrailWriter::index_patch(OpenTile& t, std::size_t k) {
  t.fields.push_back(tracks::track_field(t.patches[k]));
  double x0 = 1e300, y0 = 1e300, x1 = -1e300, y1 = -1e300;
  for (const auto& c : t.patches[k].quad.corners) x0 = std::min(x0, c.x), y0 = std::min(y0, c.y), x1 = std::max(x1, c.x), y1 = std::max(y1, c.y);
  const double cell = 2.0;
  const auto n = static_cast<std::int64_t>(t.buckets_per_side);
  const auto bx0 = std::max<std::int64_t>(0, static_cast<std::int64_t>(std::floor((x0 - t.origin_x) / cell)));
  const auto by0 = std::max<std::int64_t>(0, static_cast<std::int64_t>(std::floor((y0 - t.origin_y) / cell)));
  const auto bx1 = std::min<std::int64_t>(n - 1, static_cast<std::int64_t>(std::floor((x1 - t.origin_x) / cell)));
  const auto by1 = std::min<std::int64_t>(n - 1, static_cast<std::int64_t>(std::floor((y1 - t.origin_y) / cell)));
  for (std::int64_t by = by0; by <= by1; ++by)
    for (std::int64_t bx = bx0; bx <= bx1; ++bx) t.buckets[static_cast<std::uint64_t>(by * n + bx)].push_back(static_cast<std::uint32_t>(k));
}

double TrailWriter::displacement_at(double x, double y) { return probe(x, y).displacement_m; }

TrackProbe TrailWriter::probe(double x, double y) {
  TrackProbe out;
  const auto id = tile_at(x, y);
  if (!id) return out;
  auto it = open_.find(*id);
  if (it == open_.end()) {
    if (pending_has(*id) && !finish_writes()) return out;  // the commit's failure: the next lay or settle reports it
    if (absent_.count(*id)) return out;
    auto info = db_.tile_info(tdb::Layer::kTracks, *id);
    if (!info && info.error().code == ErrorCode::kNotFound && reads_published_) info = db_.tile_info(tdb::Layer::kTrackPatches, *id);
    if (!info) {
      // No tracks there (or unreadable: the lay that follows reports it).
      if (info.error().code == ErrorCode::kNotFound) absent_.insert(*id);
      return out;
    }
    if (!open_tile(*id)) return out;
    it = open_.find(*id);
  }
  const OpenTile& t = it->second;
  const double cell = 2.0;
  const auto bx = static_cast<std::int64_t>(std::floor((x - t.origin_x) / cell)), by = static_cast<std::int64_t>(std::floor((y - t.origin_y) / cell));
  const auto n = static_cast<std::int64_t>(t.buckets_per_side);
  if (bx < 0 || by < 0 || bx >= n || by >= n) return out;
  double d = 0;
  bool any = false;
  const auto bucket = t.buckets.find(static_cast<std::uint64_t>(by * n + bx));
  if (bucket == t.buckets.end()) return out;
  for (std::uint32_t k : bucket->second) {
    double u = 0, v = 0;
    if (!tracks::quad_uv(t.patches[k].quad, {x, y}, u, v)) continue;
    const double f = t.fields[k].at_uv(u, v);
    if (f < 0 && (!out.deepest || f < out.deepest_displacement_m)) {
      out.deepest = &t.patches[k];
      out.deepest_displacement_m = f;
    }
    d = !any ? f : tracks::deeper_wins(d, f);
    any = true;
  }
  out.displacement_m = d;
  return out;
}

Status TrailWriter::open_tile(tdb::TileId id) {
  if (pending_has(id)) FURROW_TRY(finish_writes());  // a wheel back on a tile being written: read it as written
  OpenTile t;
  t.id = id;
  {
    const tdb::LevelGrid g = db_.grid(0);
    const double tile_m = g.tile_size * db_.meta().spacing_x_m;
    t.origin_x = id.x * tile_m;
    t.origin_y = id.y * tile_m;
    t.buckets_per_side = static_cast<std::uint32_t>(std::ceil(tile_m / 2.0));
  }
  auto blob = db_.read_blob(tdb::Layer::kTracks, id);
  if (blob) {
    auto tile = tracks::decode_track_tile(*blob);
    if (!tile) return std::move(tile).error();
    t.patches = tracks::all_patches(*tile);  // those set aside too: the next build decides on the whole set
    for (std::size_t k = 0; k < t.patches.size(); ++k) index_patch(t, k);
    ++stats_.tiles_revisited;
    const std::string key = id.to_string();
    auto it = stats_.hashes.find(key);
    if (it != stats_.hashes.end() && it->second != tracks::blob_hash_hex(*blob)) {
      // On a shared world another host may have written it since (its patches merged in).
      if (db_.shared()) ++stats_.tiles_refreshed;
      else ++stats_.revisit_mismatches;
    }
  } else if (blob.error().code != ErrorCode::kNotFound) {
    return std::move(blob).error();
  }
  // The tracks tile was read above; on a shared world (or a file pulled from one) the published patches too.
  if (reads_published_) FURROW_TRY(take_stored(t, {tdb::Layer::kTrackPatches}));
  open_.emplace(id, std::move(t));
  stats_.peak_open_tiles = std::max<std::uint64_t>(stats_.peak_open_tiles, open_.size());
  return Status::Ok();
}

Status TrailWriter::lay(const tracks::TrackPatch& patch) {
  FURROW_TRY(write_status());
  const auto& meta = db_.meta();
  const tdb::LevelGrid g = db_.grid(0);
  const double tile_m = g.tile_size * meta.spacing_x_m;
  double x0 = 1e300, y0 = 1e300, x1 = -1e300, y1 = -1e300;
  for (const auto& c : patch.quad.corners) x0 = std::min(x0, c.x), y0 = std::min(y0, c.y), x1 = std::max(x1, c.x), y1 = std::max(y1, c.y);
  ++stats_.patches;
  ++clock_;
  bool placed = false;
  for (auto ty = static_cast<std::int64_t>(std::floor(y0 / tile_m)); ty <= static_cast<std::int64_t>(std::floor(y1 / tile_m)); ++ty)
    for (auto tx = static_cast<std::int64_t>(std::floor(x0 / tile_m)); tx <= static_cast<std::int64_t>(std::floor(x1 / tile_m)); ++tx) {
      if (tx < 0 || ty < 0 || tx >= g.tiles_x || ty >= g.tiles_y) continue;
      const tdb::TileId id{0, static_cast<std::uint32_t>(tx), static_cast<std::uint32_t>(ty)};
      // Only full tiles hold tracks (the world's last row and column may be partial).
      if (g.tile_width(id.x) != g.tile_size + 1 || g.tile_height(id.y) != g.tile_size + 1) continue;
      if (!open_.count(id))
        if (auto st = open_tile(id); !st) {
          if (st.error().code != ErrorCode::kIo || !db_.shared()) return st;
          // The server is away: the tile opens empty and takes in what is stored when it is back.
          OpenTile fresh;
          fresh.id = id;
          fresh.origin_x = id.x * tile_m;
          fresh.origin_y = id.y * tile_m;
          fresh.buckets_per_side = static_cast<std::uint32_t>(std::ceil(tile_m / 2.0));
          fresh.stale = true;
          open_.emplace(id, std::move(fresh));
        }
      absent_.erase(id);
      ++stats_.patch_placements;
      OpenTile& t = open_.at(id);
      t.patches.push_back(patch);
      index_patch(t, t.patches.size() - 1);
      if (db_.shared()) {
        t.unpublished.push_back(patch);
        // Present in the tile while laying tracks there (not when only reading others' ruts):
        // of the hosts laying in one tile only the last to leave stitches it. Where the server
        // is away, not present: this host stitches the tile itself when it leaves.
        if (!t.entered && !t.stale) {
          t.entered = true;  // asked once per opening (where the server is away, not at every patch)
          auto in = db_.enter_tile(id);
          t.present = in && *in;
        }
      }
      t.dirty = true;
      t.last_touch = clock_;
      placed = true;
    }
  if (!placed) ++stats_.patches_dropped;
  return Status::Ok();
}

Status TrailWriter::defer(const Error& why) {
  ++stats_.offline_commits;
  // What only this process holds: the patches not published yet (those published at a heartbeat
  // are on the server already, in the track_patches layer).
  std::size_t queued = 0;
  for (const auto& [id, t] : open_) queued += t.unpublished.size();
  stats_.peak_queued_patches = std::max<std::uint64_t>(stats_.peak_queued_patches, queued);
  last_error_ = why.message;
  if (queued > options_.max_queued_patches)
    return make_error(ErrorCode::kIo, why.message + "; " + std::to_string(queued) + " patches are queued for it, more than the bound of " +
                                          std::to_string(options_.max_queued_patches));
  return Status::Ok();
}

Status TrailWriter::write(std::vector<tdb::TileId> ids) {
  std::vector<tdb::TileId> dirty;
  for (const auto& id : ids)
    if (open_.at(id).dirty) dirty.push_back(id);
  Status st = write_now(ids);
  if (st || st.error().code != ErrorCode::kIo || !db_.shared()) return st;
  // The server is away: the tiles stay open with their patches and are written later.
  for (const auto& id : dirty) open_.at(id).dirty = true;
  return defer(st.error());
}

// What the open tiles hold in memory: their patches, fields and buckets [bytes].
std::uint64_t TrailWriter::open_bytes() const {
  std::uint64_t b = 0;
  for (const auto& [id, t] : open_) {
    b += sizeof(OpenTile) + t.patches.capacity() * sizeof(tracks::TrackPatch) + t.unpublished.capacity() * sizeof(tracks::TrackPatch);
    for (const auto& f : t.fields)
      b += sizeof(f) + (f.section.offset_m.capacity() + f.section.displacement_m.capacity() + f.tread.depth_m.capacity()) * sizeof(double);
    for (const auto& [cell, list] : t.buckets) b += sizeof(cell) + sizeof(list) + 2 * sizeof(void*) + list.capacity() * sizeof(std::uint32_t);
  }
  return b;
}

Status TrailWriter::write_now(std::vector<tdb::TileId> ids) {
  FURROW_TRY(finish_writes());  // in the order the tiles were left
  const LongestWrite longest{stats_.write_s_max};
  note_open_peak();
  // On a shared world a tile that other hosts still lay tracks in is left to them: this host's
  // patches are published first (committed before it says it leaves), and the last host to leave
  // takes them in and stitches the tile once, instead of every host stitching the whole tile and
  // stitching it again under the lock when another wrote it meanwhile.
  // The tiles this host stitches while present there: unmarked once written, or on any failure.
  std::vector<tdb::TileId> stitching;
  struct Unmark {
    TrailWriter& w;
    std::vector<tdb::TileId>& ids;
    ~Unmark() {
      for (const tdb::TileId& id : ids)
        if (auto it = w.open_.find(id); it != w.open_.end() && it->second.present) {
          it->second.present = false;
          (void)w.db_.leave_tile(id);
          // Hosts that left the tile to this one while it stitched published patches its stitch
          // did not hold: looked at again once it is not there (take_over_left).
          w.left_to_others_.insert(id);
        }
    }
  } unmark{*this, stitching};
  if (db_.shared()) FURROW_TRY(leave_to_others(ids, stitching));
  std::vector<TileBuild> builds;
  FURROW_TRY(prepare(ids, builds));
  for (TileBuild& b : builds) build(b, build_params());
  return commit(builds);
}

void TrailWriter::note_open_peak() {
  std::uint64_t patches = 0;
  for (const auto& [id, t] : open_) patches += t.patches.size();
  stats_.peak_open_patches = std::max(stats_.peak_open_patches, patches);
  stats_.peak_open_bytes = std::max(stats_.peak_open_bytes, open_bytes());
}

Status TrailWriter::prepare(std::span<const tdb::TileId> ids, std::vector<TileBuild>& builds) {
  const auto& meta = db_.meta();
  const tdb::LevelGrid g = db_.grid(0);
  for (const tdb::TileId& id : ids) {
    OpenTile& t = open_.at(id);
    if (!t.dirty) continue;
    // What every host published there (those that left the tile to this one included), read
    // now, whatever the notifications said.
    if (reads_published_) FURROW_TRY(take_stored(t, {tdb::Layer::kTrackPatches}));
    tried_.insert(id);
    auto h = db_.read_height(id);
    if (!h) return std::move(h).error();
    TileBuild b;
    b.id = id;
    b.heights = tracks::tile_heights_m(*h);
    b.min_m = h->min_m();
    b.max_m = h->max_m();
    b.origin_x = g.tile_first(id.x) * meta.spacing_x_m;
    b.origin_y = g.tile_first(id.y) * meta.spacing_y_m;
    b.patches = t.patches;
    if (reads_published_) {
      // Every patch this writer laid or took in: the tile accounts for all of them (stitched,
      // left out as near copies of deeper ones, or dropped as degenerate).
      for (const tracks::TrackPatch& p : t.patches) b.accounted.push_back(tracks::quantise(p, t.origin_x, t.origin_y));  // as published
      if (!t.unpublished.empty()) {
        tracks::TrackTile set;
        set.origin_x = t.origin_x, set.origin_y = t.origin_y;
        set.spacing_m = meta.spacing_x_m;
        set.cells = g.tile_size;
        for (const auto& p : t.unpublished) set.patches.push_back(tracks::quantise(p, t.origin_x, t.origin_y));
        b.unpublished = tracks::encode_patch_set(set);
      }
    }
    t.dirty = false;
    builds.push_back(std::move(b));
  }
  // Now, with the tiles beside open as they are (and all of these taken in): the relief is the
  // same whenever it is written.
  for (TileBuild& b : builds) b.relief_patches = relief_patches(open_.at(b.id));
  return Status::Ok();
}

void TrailWriter::build(TileBuild& b, const BuildParams& params) {
  const auto t0 = std::chrono::steady_clock::now();
  try {
    auto tile = tracks::build_track_tile(b.heights, params.cells, params.spacing_m, b.origin_x, b.origin_y, b.patches, params.resolution_m, false,
                                         &b.blob);
    if (!tile) {
      b.failed = std::move(tile).error();
    } else {
      b.near_copies = tile->patches_near_copies;
      b.dropped = tile->patches_dropped;
      b.excess_m = tile->drop_excess_m;
      b.built_bytes = sizeof(*tile) + tile->patches.capacity() * sizeof(tracks::TrackPatch) + tile->mesh.vertices.capacity() * sizeof(mesh::Vec3) +
                      tile->mesh.triangles.capacity() * sizeof(tile->mesh.triangles[0]) + tile->is_patch.capacity() +
                      tile->replaced.capacity() * sizeof(std::uint32_t);
    }
  } catch (const std::bad_alloc&) {
    // Nothing throws across the thread. Not a tile that fails its check (which keeps what it had
    // while the drive goes on): its commit stops the drive, as the exception did on the drive's
    // thread, keeping every tile committed before.
    b.failed = Error{ErrorCode::kIo, "out of memory stitching it"};
    b.fatal = true;
  } catch (const std::exception& e) {
    b.failed = Error{ErrorCode::kIo, std::string("stitching it failed: ") + e.what()};
    b.fatal = true;
  }
  b.build_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();  // a failed build took its time too
}

Status TrailWriter::commit(std::vector<TileBuild>& builds) {
  using Clock = std::chrono::steady_clock;
  std::vector<tdb::TileWrite> writes;
  std::vector<std::string> names;
  std::vector<const TileBuild*> built;
  for (const TileBuild& b : builds)  // nothing of the transaction is written: the tiles keep what they had
    if (b.fatal) return make_error(b.failed->code, "tile " + b.id.to_string() + ": " + b.failed->message);
  for (TileBuild& b : builds) {
    const tdb::TileId id = b.id;
    stats_.build_s += b.build_s;
    if (b.failed) {
      // The tile keeps what it had; the failure is counted and reported, the drive goes on.
      ++stats_.write_failures;
      last_error_ = "tile " + id.to_string() + ": " + b.failed->message;
      continue;
    }
    count_left_out(id.to_string(), {b.near_copies, b.dropped, b.excess_m});
    stats_.peak_built_tile_bytes = std::max(stats_.peak_built_tile_bytes, b.built_bytes);
    tdb::TileWrite w;
    w.layer = tdb::Layer::kTracks;
    w.id = id;
    w.kind = tdb::TileKind::kTerrain;
    w.min_m = b.min_m;
    w.max_m = b.max_m;
    w.blob = b.blob;
    // Another writer (a host sharing the server) may have stored patches this one never read:
    // the tile written is the union of both sets, stitched under the tile's lock.
    // Set by the tracks tile's merge, read by the published patches' (which the store runs after
    // it, in the same transaction: layers in key order): false when the union did not stitch.
    auto stitched = std::make_shared<bool>(true);
    w.merge = [this, id, heights = std::move(b.heights), blob = std::move(b.blob), resolution = options_.resolution_m, stitched](
                  std::span<const std::uint8_t> stored) -> Result<std::vector<std::uint8_t>> {
      auto m = tracks::merge_track_tiles(stored, blob, heights, resolution);
      *stitched = static_cast<bool>(m);
      if (!m) {
        // Their tile stays as it is; this writer's patches of the tile stay published (below),
        // for a later write to stitch, and the failure is counted.
        ++stats_.write_failures;
        last_error_ = "tile " + id.to_string() + ": " + m.error().message;
        return std::vector<std::uint8_t>(stored.begin(), stored.end());
      }
      if (m->merged) {
        ++stats_.tiles_merged;
        count_left_out(id.to_string(), {m->patches_near_copies, m->patches_dropped, m->drop_excess_m});
        stats_.hashes[id.to_string()] = tracks::blob_hash_hex(m->blob);
        stats_.bytes[id.to_string()] = m->blob.size();
      }
      return std::move(m->blob);
    };
    stats_.hashes[id.to_string()] = tracks::blob_hash_hex(w.blob);
    stats_.bytes[id.to_string()] = w.blob.size();
    names.push_back(id.to_string());
    built.push_back(&b);
    writes.push_back(std::move(w));
    if (reads_published_) {
      // The published patches the tile now holds leave the track_patches layer (others' stay).
      tdb::TileWrite pw;
      pw.layer = tdb::Layer::kTrackPatches;
      pw.id = id;
      // Kept by the store, so that the next heartbeat's publish is one round trip. Its merge reads
      // `stitched`, which the tracks tile's merge sets: fine, as this write always travels with
      // that tile (not small), so the store never merges it onto a kept set, only keeps its result.
      pw.small_merge = true;
      // The published patches the tracks tile now accounts for leave the layer, unless the merge
      // above kept the stored tile: then they stay, and the patches not published yet join
      // them, not lost, for a later write to stitch.
      pw.merge = [accounted = std::move(b.accounted), stitched, unpublished = std::move(b.unpublished)](
                     std::span<const std::uint8_t> stored) -> Result<std::vector<std::uint8_t>> {
        if (*stitched) return tracks::remove_stitched(stored, accounted);
        if (unpublished.empty()) return std::vector<std::uint8_t>(stored.begin(), stored.end());
        return tracks::merge_patch_sets(stored, unpublished);
      };
      writes.push_back(std::move(pw));
    }
    if (auto it = open_.find(id); it != open_.end()) it->second.unpublished.clear();  // in this write's published set now
  }
  if (!writes.empty()) {
    // The relief of every level, in the same transaction: it never disagrees with the tracks.
    const auto relief_t0 = Clock::now();
    std::map<tdb::TileId, ReliefEdit> relief;
    for (const TileBuild* b : built) FURROW_TRY(add_relief(b->id, b->relief_patches, relief));
    for (auto& [rid, r] : relief) {
      if (!r.changed) continue;  // read for the pyramid only
      tdb::TileWrite w;
      w.layer = tdb::Layer::kRelief;
      w.id = rid;
      w.blob = tdb::encode_relief_tile(r.tile);
      w.merge = [blob = w.blob](std::span<const std::uint8_t> stored) { return tdb::merge_relief_tiles(stored, blob); };
      writes.push_back(std::move(w));
      ++stats_.relief_writes;
    }
    const auto commit_t0 = Clock::now();
    stats_.relief_s += std::chrono::duration<double>(commit_t0 - relief_t0).count();
    const Status committed = db_.write_tiles(writes);
    stats_.commit_s += std::chrono::duration<double>(Clock::now() - commit_t0).count();  // a failed one too: it was waited for
    if (!committed) return committed;
    stats_.tiles_written += names.size();
    if (on_commit_) on_commit_(names);
  }
  // Freed memory the process holds beyond TrailOptions::kept_free_bytes goes back to the
  // system, all of it (malloc_trim); what is kept is reused by the next tile's build instead of
  // being faulted in again.
  const std::uint64_t held = held_free_bytes();
  stats_.peak_free_heap_bytes = std::max(stats_.peak_free_heap_bytes, held);
  if (held > options_.kept_free_bytes) {
    malloc_trim(0);
    ++stats_.heap_trims;
  }
  return Status::Ok();
}

Status TrailWriter::finish_front() {
  using Clock = std::chrono::steady_clock;
  const LongestWrite longest{stats_.write_s_max};
  const auto t0 = Clock::now();
  std::vector<TileBuild> builds = pending_.front().built.get();
  stats_.build_wait_s += std::chrono::duration<double>(Clock::now() - t0).count();
  pending_.pop_front();
  stats_.background_writes += builds.size();
  Status committed = commit(builds);
  if (!committed) write_error_ = committed.error();  // every later write says so, as a write at once would have failed the drive
  return committed;
}

Status TrailWriter::finish_writes() {
  FURROW_TRY(write_status());
  while (!pending_.empty()) FURROW_TRY(finish_front());
  return Status::Ok();
}

Status TrailWriter::finish_due_writes() {
  FURROW_TRY(write_status());
  while (!pending_.empty() && pending_.front().due_settle <= settles_) FURROW_TRY(finish_front());
  return Status::Ok();
}

bool TrailWriter::pending_has(tdb::TileId id) const {
  return std::any_of(pending_.begin(), pending_.end(), [&](const PendingWrite& w) { return w.ids.count(id) > 0; });
}

// Threads that build the writes queued for them, in order; the drive's thread commits them.
struct TrailWriter::Builders {
  explicit Builders(std::size_t threads) {
    for (std::size_t k = 0; k < threads; ++k) {
      try {
        threads_.emplace_back([this] { loop(); });
      } catch (const std::system_error&) {
        break;  // no more threads to be had: those made do the work (none: run() builds at once)
      }
    }
  }
  ~Builders() {
    {
      std::lock_guard lock(mu_);
      stop_ = true;
      jobs_.clear();  // only writes nobody will commit are left (a commit failed): not built
    }
    cv_.notify_all();
    for (std::thread& t : threads_) t.join();
  }
  void run(std::packaged_task<std::vector<TileBuild>()> job) {
    if (threads_.empty()) {
      job();
      return;
    }
    {
      std::lock_guard lock(mu_);
      jobs_.push_back(std::move(job));
    }
    cv_.notify_one();
  }

 private:
  void loop() {
    for (;;) {
      std::packaged_task<std::vector<TileBuild>()> job;
      {
        std::unique_lock lock(mu_);
        cv_.wait(lock, [&] { return stop_ || !jobs_.empty(); });
        if (jobs_.empty()) return;
        job = std::move(jobs_.front());
        jobs_.pop_front();
      }
      job();
    }
  }
  std::mutex mu_;
  std::condition_variable cv_;
  std::deque<std::packaged_task<std::vector<TileBuild>()>> jobs_;
  bool stop_ = false;
  std::vector<std::thread> threads_;
};

TrailWriter::~TrailWriter() {
  while (!write_error_ && !pending_.empty() && finish_front()) {}  // what a write at once would have committed already
  pending_.clear();  // after a failed commit the rest is not committed (their builds end with the builders)
  builders_.reset();
}

void TrailWriter::count_left_out(const std::string& tile, LeftOut l) {
  left_out_[tile] = l;
  stats_.patches_near_copies = stats_.patches_degenerate = 0;
  stats_.drop_excess_m = 0;
  for (const auto& [key, t] : left_out_) {
    stats_.patches_near_copies += t.near_copies;
    stats_.patches_degenerate += t.dropped;
    stats_.drop_excess_m = std::max(stats_.drop_excess_m, t.excess_m);
  }
}

std::vector<tracks::TrackPatch> TrailWriter::relief_patches(const OpenTile& t) const {
  const auto& meta = db_.meta();
  const tdb::LevelGrid g0 = db_.grid(0);
  // The samples on the tile's edges have footprints reaching half a spacing into the tiles
  // beside: the patches there of the open tiles beside count too (the floors' union; a closed
  // neighbour's were counted when it was written, if this tile was open then).
  std::vector<tracks::TrackPatch> patches = t.patches;
  const double tile_m = g0.tile_size * meta.spacing_x_m, hx = meta.spacing_x_m / 2, hy = meta.spacing_y_m / 2;
  patches.reserve(patches.size() * 5 / 4);
  const double tx0 = t.id.x * tile_m, ty0 = t.id.y * tile_m, tx1 = tx0 + tile_m, ty1 = ty0 + tile_m;
  for (const auto& [nid, n] : open_) {
    if (nid == t.id || std::max(nid.x, t.id.x) - std::min(nid.x, t.id.x) > 1 || std::max(nid.y, t.id.y) - std::min(nid.y, t.id.y) > 1) continue;
    for (const tracks::TrackPatch& p : n.patches) {
      bool near = false;
      for (const auto& c : p.quad.corners) near = near || (c.x > tx0 - hx && c.x < tx1 + hx && c.y > ty0 - hy && c.y < ty1 + hy);
      if (near) patches.push_back(p);
    }
  }
  // As stored (quantised, in the tiles' canonical order): the relief of a set of patches is the
  // same whoever laid them and in whatever order (a host that took the others' patches in, as
  // published, and one that laid them all).
  for (tracks::TrackPatch& p : patches) p = tracks::quantise(p, t.origin_x, t.origin_y);
  std::sort(patches.begin(), patches.end(), tracks::patch_less);
  patches.erase(std::unique(patches.begin(), patches.end(), [](const auto& a, const auto& b) { return !tracks::patch_less(a, b) && !tracks::patch_less(b, a); }),
                patches.end());
  return patches;
}

Status TrailWriter::add_relief(tdb::TileId tile_id, const std::vector<tracks::TrackPatch>& patches, std::map<tdb::TileId, ReliefEdit>& relief) {
  const auto& meta = db_.meta();
  std::vector<tdb::LevelGrid> grids;
  for (std::uint32_t level = 0; level < meta.levels; ++level) grids.push_back(db_.grid(level));
  Status failed = Status::Ok();
  // The relief tile (level, tx, ty), from this transaction's edits or the database (a fresh one
  // where none is stored); null once a read failed.
  auto tile = [&](std::uint32_t level, std::uint32_t tx, std::uint32_t ty) -> ReliefEdit* {
    const tdb::TileId id{level, tx, ty};
    auto it = relief.find(id);
    if (it != relief.end()) return &it->second;
    const tdb::LevelGrid& g = grids[level];
    const std::uint32_t w = g.tile_width(tx), h = g.tile_height(ty);
    ReliefEdit e;
    e.tile = tdb::ReliefTile{w, h, std::vector<std::int16_t>(std::size_t{w} * h, 0), std::vector<std::uint8_t>(std::size_t{w} * h, 0)};
    auto blob = db_.read_blob(tdb::Layer::kRelief, id);
    if (blob) {
      auto old = tdb::decode_relief_tile(*blob);
      if (!old) {
        failed = make_error(old.error().code, "relief tile " + id.to_string() + ": " + old.error().message);
        return nullptr;
      }
      if (old->width == w && old->height == h) e.tile = std::move(*old);
    } else if (blob.error().code != ErrorCode::kNotFound) {
      failed = std::move(blob).error();
      return nullptr;
    }
    return &relief.emplace(id, std::move(e)).first->second;
  };
  // The stored value of level sample (I, J) (0 outside the world).
  auto get = [&](std::uint32_t level, std::int64_t I, std::int64_t J) -> tracks::ReliefValue {
    const tdb::LevelGrid& g = grids[level];
    if (I < 0 || J < 0 || I >= g.width || J >= g.height || !failed) return {};
    const auto tx = static_cast<std::uint32_t>(std::min<std::int64_t>(I / g.tile_size, g.tiles_x - 1));
    const auto ty = static_cast<std::uint32_t>(std::min<std::int64_t>(J / g.tile_size, g.tiles_y - 1));
    const ReliefEdit* e = tile(level, tx, ty);
    if (!e) return {};
    const std::size_t k = static_cast<std::size_t>(J - std::int64_t{ty} * g.tile_size) * e->tile.width + static_cast<std::size_t>(I - std::int64_t{tx} * g.tile_size);
    return {e->tile.depth_mm[k], e->tile.coverage[k]};
  };
  // Writes (I, J) into every tile that holds it (a sample on a tile edge belongs to the tiles on
  // both sides), keeping the deeper depth and the larger coverage of what is stored, as the
  // merge does (this tile's patches are not every patch near its edge; another host may have
  // seen more; a v1 or v2 trail stays all covered). Whether anything changed.
  auto set = [&](std::uint32_t level, std::int64_t I, std::int64_t J, tracks::ReliefValue v) {
    const tdb::LevelGrid& g = grids[level];
    bool changed = false;
    for (std::int64_t tx : {I / g.tile_size, I / g.tile_size - 1})
      for (std::int64_t ty : {J / g.tile_size, J / g.tile_size - 1}) {
        if (tx < 0 || ty < 0 || tx >= g.tiles_x || ty >= g.tiles_y) continue;
        const std::int64_t i = I - tx * g.tile_size, j = J - ty * g.tile_size;
        if (i < 0 || j < 0 || i >= g.tile_width(static_cast<std::uint32_t>(tx)) || j >= g.tile_height(static_cast<std::uint32_t>(ty))) continue;
        ReliefEdit* e = tile(level, static_cast<std::uint32_t>(tx), static_cast<std::uint32_t>(ty));
        if (!e) return false;
        const std::size_t k = static_cast<std::size_t>(j) * e->tile.width + static_cast<std::size_t>(i);
        if (tdb::deepen_relief(e->tile, k, v.depth_mm, v.coverage)) e->changed = changed = true;
      }
    return changed;
  };
  const tdb::LevelGrid& g0 = grids[0];
  const std::int64_t i0 = std::int64_t{tile_id.x} * g0.tile_size, j0 = std::int64_t{tile_id.y} * g0.tile_size;
  std::vector<std::pair<std::int64_t, std::int64_t>> dirty;  // (J, I) samples changed at the level below
  for (const tracks::ReliefSample& s : tracks::rasterise_ruts(patches, meta.spacing_x_m, meta.spacing_y_m, g0.width, g0.height)) {
    if (s.i < i0 || s.j < j0 || s.i > i0 + g0.tile_size || s.j > j0 + g0.tile_size) continue;  // the tile's own samples
    if (set(0, s.i, s.j, s.value)) dirty.emplace_back(s.j, s.i);
  }
  // The pyramid above, only where a finer sample changed: coarse sample I rests on finer samples
  // 2I - 1 .. 2I + 1.
  for (std::uint32_t level = 1; level < meta.levels && !dirty.empty() && failed; ++level) {
    std::vector<std::pair<std::int64_t, std::int64_t>> up;
    for (const auto& [J, I] : dirty)
      for (std::int64_t cj = J / 2; cj <= (J + 1) / 2; ++cj)
        for (std::int64_t ci = I / 2; ci <= (I + 1) / 2; ++ci) up.emplace_back(cj, ci);
    std::sort(up.begin(), up.end());
    up.erase(std::unique(up.begin(), up.end()), up.end());
    dirty.clear();
    for (const auto& [J, I] : up) {
      const auto v = tracks::reduce_relief([&](std::int64_t i, std::int64_t j) { return get(level - 1, i, j); }, I, J);
      if (set(level, I, J, v)) dirty.emplace_back(J, I);
    }
  }
  return failed;
}

Status TrailWriter::settle(std::span<const Point> positions) {
  const auto& meta = db_.meta();
  const tdb::LevelGrid g = db_.grid(0);
  const double tile_m = g.tile_size * meta.spacing_x_m;
  const double keep = options_.keep_distance_m > 0 ? options_.keep_distance_m : tile_m;
  std::vector<tdb::TileId> leaving;
  for (const auto& [id, t] : open_) {
    const double cx = (id.x + 0.5) * tile_m, cy = (id.y + 0.5) * tile_m;
    bool near = false;
    for (const Point& p : positions) near = near || (std::abs(p.x - cx) < tile_m / 2 + keep && std::abs(p.y - cy) < tile_m / 2 + keep);
    if (!near) leaving.push_back(id);
  }
  // Over the cap: the least recently touched go too.
  if (open_.size() - leaving.size() > options_.max_open_tiles) {
    std::vector<std::pair<std::uint64_t, tdb::TileId>> lru;
    for (const auto& [id, t] : open_)
      if (std::find(leaving.begin(), leaving.end(), id) == leaving.end()) lru.emplace_back(t.last_touch, id);
    std::sort(lru.begin(), lru.end());
    for (std::size_t k = 0; k + options_.max_open_tiles < lru.size(); ++k) leaving.push_back(lru[k].second);
  }
  ++settles_;
  if (leaving.empty()) return finish_due_writes();
  std::sort(leaving.begin(), leaving.end());
  if (builds_in_background()) {
    const LongestWrite longest{stats_.write_s_max};  // the oldest write waited for, these tiles' preparation
    // These tiles are stitched on a builder thread while the drive goes on, and committed after
    // the writes before them: at the settle they are due, or when something needs them first.
    // With one write building on each thread and one queued, the oldest is committed first.
    note_open_peak();
    FURROW_TRY(finish_due_writes());
    while (pending_.size() > options_.build_threads) FURROW_TRY(finish_front());  // one building on each thread, one queued
    std::vector<TileBuild> builds;
    FURROW_TRY(prepare(leaving, builds));
    for (const auto& id : leaving) open_.erase(id);
    if (builds.empty()) return Status::Ok();
    PendingWrite w;
    for (const TileBuild& b : builds) w.ids.insert(b.id);
    w.due_settle = settles_ + std::max<std::uint64_t>(options_.commit_after_settles, 1);
    std::packaged_task<std::vector<TileBuild>()> job([builds = std::move(builds), params = build_params()]() mutable {
      for (TileBuild& b : builds) build(b, params);
      return std::move(builds);
    });
    w.built = job.get_future();
    if (!builders_) builders_ = std::make_unique<Builders>(options_.build_threads);
    builders_->run(std::move(job));
    pending_.push_back(std::move(w));
    return Status::Ok();
  }
  if (auto st = write(leaving); !st) return st;
  for (const auto& id : leaving)
    if (!open_.at(id).dirty) open_.erase(id);  // dirty: the server is away, written later
  return Status::Ok();
}

Status TrailWriter::commit_open() {
  FURROW_TRY(finish_writes());
  // A tile this host lays tracks in without being present (its try met another host's momentary
  // probe): tried again, so that others leave it to this host rather than stitch it under it.
  for (auto& [id, t] : open_)
    if (t.dirty && t.entered && !t.present && !t.stale) {
      auto in = db_.enter_tile(id);
      t.present = in && *in;
    }
  FURROW_TRY(publish_open());
  return left_to_others_.empty() ? Status::Ok() : take_over_left(false);
}

Status TrailWriter::publish_open() {
  FURROW_TRY(finish_writes());
  const tdb::LevelGrid g = db_.grid(0);
  std::vector<tdb::TileWrite> writes;
  std::vector<std::string> names;
  std::uint64_t n = 0;
  for (auto& [id, t] : open_) {
    if (t.unpublished.empty()) continue;
    tracks::TrackTile set;
    set.origin_x = t.origin_x, set.origin_y = t.origin_y;
    set.spacing_m = db_.meta().spacing_x_m;
    set.cells = g.tile_size;
    for (const auto& p : t.unpublished) set.patches.push_back(tracks::quantise(p, t.origin_x, t.origin_y));
    tdb::TileWrite w;
    w.layer = tdb::Layer::kTrackPatches;
    w.id = id;
    w.blob = tracks::encode_patch_set(set);
    w.merge = [blob = w.blob](std::span<const std::uint8_t> stored) { return tracks::merge_patch_sets(stored, blob); };
    w.small_merge = true;  // while no other host publishes in the tile: one round trip a heartbeat
    writes.push_back(std::move(w));
    n += t.unpublished.size();
  }
  if (writes.empty()) return Status::Ok();
  if (auto st = db_.write_tiles(writes); !st) {
    if (st.error().code == ErrorCode::kIo) return defer(st.error());  // queued; published at a later heartbeat
    return st;
  }
  for (auto& [id, t] : open_) t.unpublished.clear();
  stats_.patches_published += n;
  // Tiles opened while the server was away take in what it stores.
  for (auto& [id, t] : open_)
    if (t.stale) {
      FURROW_TRY(take_stored(t, {tdb::Layer::kTracks, tdb::Layer::kTrackPatches}));
      t.stale = false;
    }
  return Status::Ok();
}

Status TrailWriter::leave_to_others(std::span<const tdb::TileId> ids, std::vector<tdb::TileId>& stitching) {
  // Alone in a tile (the usual case): this host stitches it, in one transaction as before, and
  // stays present until it has (so that hosts that left it to this one do not take it over).
  std::vector<tdb::TileId> shared_with_others;
  for (const tdb::TileId& id : ids) {
    OpenTile& t = open_.at(id);
    if (!t.dirty || !t.present) continue;  // never present (the server was away): it stitches
    auto alone = db_.tile_unoccupied(id);  // this host's own presence does not count
    if (alone && !*alone) shared_with_others.push_back(id);
    else if (alone) stitching.push_back(id);
    else {
      // The server is away: this host stitches the tile. Left, so that the store forgets it
      // (else a reconnect would take the presence again under a tile this host has closed);
      // where the unlock cannot reach the server, the lost session took the presence with it.
      t.present = false;
      (void)db_.leave_tile(id);
    }
  }
  if (shared_with_others.empty()) return Status::Ok();
  // Others are there: this host's patches are published (committed before it says it leaves),
  // then it leaves; the last to leave (one of those leaving at once, at least) stitches. Where
  // the one it leaves the tile to stops first, this host takes the tile over (take_over_left).
  // Only the publish (no take-over of other tiles here: it would write, and may close, tiles of
  // the write this is part of). Deferred where the server is away: then nothing is left to others.
  FURROW_TRY(publish_open());
  for (const tdb::TileId& id : shared_with_others) {
    OpenTile& t = open_.at(id);
    t.present = false;
    auto last = db_.leave_tile(id);
    if (last && !*last && t.unpublished.empty()) {
      t.dirty = false;
      ++stats_.tiles_left_to_others;
      left_to_others_.insert(id);
      left_keys_.insert(id.to_string());  // its hash once another host stitched it (reread_hashes)
    } else if (last && *last) {
      // The last: present again while it stitches (where another host holds the tile's lock
      // this moment, not: then a host that left it may stitch it too, which merges).
      auto in = db_.enter_tile(id);
      t.present = in && *in;
      if (t.present) stitching.push_back(id);
    }
  }
  return Status::Ok();
}

Status TrailWriter::take_over_left(bool at_end) { return take_over(left_to_others_, stats_.tiles_taken_over, at_end); }

Status TrailWriter::take_over(std::set<tdb::TileId>& tiles, std::uint64_t& stitched, bool at_end, std::uint64_t* failed) {
  // With `failed`: a tile that cannot be read or stitched is counted and left (the server away
  // is still returned: every other tile would fail the same).
  auto counted = [&](const Error& e, const tdb::TileId& id) {
    if (!failed || e.code == ErrorCode::kIo) return false;
    ++*failed;
    last_error_ = "tile " + id.to_string() + ": " + e.message;
    return true;
  };
  auto skip = [&](const Error& e, std::set<tdb::TileId>::iterator& it) {
    if (!counted(e, *it)) return false;
    it = tiles.erase(it);
    return true;
  };
  for (auto it = tiles.begin(); it != tiles.end();) {
    const tdb::TileId id = *it;
    if (auto o = open_.find(id); o != open_.end() && o->second.dirty) {  // laying there again: it leaves it once more
      it = tiles.erase(it);
      continue;
    }
    auto empty = db_.tile_unoccupied(id);
    if (!empty) {
      if (skip(empty.error(), it)) continue;
      return empty.error().code == ErrorCode::kIo && !at_end ? Status::Ok() : Status(std::move(empty).error());  // away: later
    }
    if (!*empty) {  // the hosts it was left to are still there
      ++it;
      continue;
    }
    auto info = db_.tile_info(tdb::Layer::kTrackPatches, id);
    if (!info) {
      if (info.error().code == ErrorCode::kIo && !at_end) return Status::Ok();  // the server is away: later
      if (info.error().code != ErrorCode::kNotFound) {
        if (skip(info.error(), it)) continue;
        return std::move(info).error();
      }
      it = tiles.erase(it);  // stitched: nothing published is left there
      continue;
    }
    // Published patches and nobody there: the host it was left to stopped before it stitched
    // them (killed, or its connection lost). This host stitches the tile.
    ++take_over_attempts_;
    const bool was_open = open_.count(id) > 0;
    if (!was_open)
      if (auto st = open_tile(id); !st) {
        if (skip(st.error(), it)) continue;
        return st.error().code == ErrorCode::kIo && !at_end ? Status::Ok() : st;  // away: later
      }
    it = tiles.erase(it);
    OpenTile& t = open_.at(id);
    t.dirty = true;
    // Present while it stitches, as a host that is last to leave is: another host looking for
    // tiles to take over leaves this one to it (and where a host entered meanwhile, this one
    // leaves the tile to that host). Where the try fails, not present: it stitches anyway.
    t.entered = true;
    if (db_.shared() && !t.present) {
      auto in = db_.enter_tile(id);
      t.present = in && *in;
    }
    // Mid-drive, where the server is away, it stays open and dirty and is written later; at
    // the end nothing is deferred.
    const std::uint64_t written = stats_.tiles_written, failures = stats_.write_failures;
    if (Status st = at_end ? write_now({id}) : write({id}); !st) {
      if (!counted(st.error(), id)) return st;
      if (auto o = open_.find(id); o != open_.end() && !was_open) {
        if (o->second.present) (void)db_.leave_tile(id);  // not left present in a tile it gave up
        open_.erase(o);
      }
      continue;
    }
    if (!open_.at(id).dirty) {
      // Stitched only where the tile was written and its stitch (or the merge with what another
      // host stored meanwhile) passed its check: else its patches stay published.
      if (stats_.tiles_written > written && stats_.write_failures == failures) {
        ++stitched;
      } else if (failed && stats_.write_failures > failures) ++*failed;
      open_.erase(id);
    }
  }
  return Status::Ok();
}

Status TrailWriter::take_stored(OpenTile& t, std::initializer_list<tdb::Layer> layers) {
  std::vector<tracks::TrackPatch> stored;
  for (tdb::Layer layer : layers) {
    auto blob = db_.read_blob(layer, t.id);
    if (!blob) {
      if (blob.error().code == ErrorCode::kNotFound) continue;
      return std::move(blob).error();
    }
    auto tile = layer == tdb::Layer::kTracks ? tracks::decode_track_tile(*blob) : tracks::decode_patch_set(*blob);
    if (!tile) return make_error(tile.error().code, std::string(to_string(layer)) + " tile " + t.id.to_string() + ": " + tile.error().message);
    const std::vector<tracks::TrackPatch> set = tracks::all_patches(*tile);
    stored.insert(stored.end(), set.begin(), set.end());
  }
  // What the tile holds already, as stored (quantised): stored patches are the same as read.
  std::vector<tracks::TrackPatch> known;
  known.reserve(t.patches.size());
  for (const tracks::TrackPatch& q : t.patches) known.push_back(tracks::quantise(q, t.origin_x, t.origin_y));
  std::sort(known.begin(), known.end(), tracks::patch_less);
  // The stored patches the tile lacks, each once (a patch may be in both layers): sorted, not
  // inserted one by one into `known` (a tile of 8 hosts' ruts takes in 17,000).
  std::sort(stored.begin(), stored.end(), tracks::patch_less);
  for (std::size_t k = 0; k < stored.size(); ++k) {
    tracks::TrackPatch& p = stored[k];
    if (k > 0 && !tracks::patch_less(stored[k - 1], p)) continue;  // the same as the one before
    if (std::binary_search(known.begin(), known.end(), p, tracks::patch_less)) continue;
    t.patches.push_back(p);
    index_patch(t, t.patches.size() - 1);
    ++stats_.patches_from_others;
  }
  return Status::Ok();
}

Status TrailWriter::refresh(std::span<const tdb::TileChange> changes) {
  FURROW_TRY(finish_writes());
  for (const tdb::TileChange& c : changes) {
    if (c.layer != tdb::Layer::kTracks && c.layer != tdb::Layer::kTrackPatches) continue;
    absent_.erase(c.id);
    auto it = open_.find(c.id);
    if (it == open_.end()) continue;
    ++stats_.tiles_refreshed;
    FURROW_TRY(take_stored(it->second, {c.layer}));
  }
  return Status::Ok();
}

Status TrailWriter::reread_hashes() {
  FURROW_TRY(finish_writes());
  for (const std::string& key : left_keys_) stats_.hashes.try_emplace(key);
  for (auto it = stats_.hashes.begin(); it != stats_.hashes.end();) {
    auto& [key, hash] = *it;
    auto id = tdb::parse_tile_id(key);
    if (!id) {
      ++it;
      continue;
    }
    auto blob = db_.read_blob(tdb::Layer::kTracks, *id);
    if (!blob) {
      if (blob.error().code != ErrorCode::kNotFound) return std::move(blob).error();
      // A tile left to other hosts that none has stitched yet: no hash to report (yet).
      it = hash.empty() ? stats_.hashes.erase(it) : std::next(it);
      continue;
    }
    hash = tracks::blob_hash_hex(*blob);
    stats_.bytes[key] = blob->size();
    ++it;
  }
  return Status::Ok();
}

std::uint64_t TrailWriter::held_free_bytes() const {
  const std::uint64_t beyond = resident_beyond_live();
  return beyond > baseline_beyond_live_ ? beyond - baseline_beyond_live_ : 0;
}

Status TrailWriter::flush_all() {
  // Whatever happens, this host is present in no tile after it (a presence an error left
  // behind would make other hosts leave tiles to it).
  struct LeaveAll {
    tdb::TerrainDb& db;
    ~LeaveAll() {
      if (db.shared()) (void)db.leave_all_tiles();
    }
  } leave_all{db_};
  std::vector<tdb::TileId> all;
  for (const auto& [id, t] : open_) all.push_back(id);
  // The end: nothing is deferred (a server that stays away past the retry limit fails the drive).
  if (auto st = write_now(all); !st) return st;
  open_.clear();
  // Tiles left to hosts that stopped before stitching them: this host's last chance to.
  if (!left_to_others_.empty()) FURROW_TRY(take_over_left(true));
  open_.clear();
  // And a few other tiles whose patches nobody is left to stitch (a host killed while alone
  // there): best effort, the drive's own tracks are committed (a failure is counted and said).
  if (db_.shared() && options_.settle_tiles_at_end > 0)
    if (Status st = take_over_published(options_.settle_tiles_at_end); !st) ++stats_.settle_failures;  // said in last_settle_error
  return Status::Ok();
}

Status TrailWriter::take_over_published(std::size_t max_tiles) {
  FURROW_TRY(finish_writes());
  const auto t0 = std::chrono::steady_clock::now();
  std::vector<tdb::TileId> published;
  FURROW_TRY(db_.for_each_tile(tdb::Layer::kTrackPatches, 0, [&](const tdb::TileInfo& info) {
    // Those left to others are take_over_left's; an open one this writer stitches as it leaves;
    // one it wrote or tried to is not tried again (a stitch that failed fails again).
    if (!left_to_others_.count(info.id) && !open_.count(info.id) && !tried_.count(info.id)) published.push_back(info.id);
    return Status::Ok();
  }));
  if (published.empty()) return Status::Ok();
  // From a place of its own in the list, so that hosts ending at once, or a tile that fails at
  // every try, do not all spend their few tries on the same tiles; at most max_tiles tried
  // (tiles others are in are passed over, not counted).
  if (max_tiles < published.size())
    std::rotate(published.begin(), published.begin() + static_cast<std::ptrdiff_t>(std::random_device{}() % published.size()), published.end());
  // The drive's own figures stay the drive's: what settling changes is put back, but its counts.
  const TrailStats drive = stats_;
  const std::map<std::string, LeftOut> left_out = left_out_;
  const std::set<std::string> left_keys = left_keys_;
  const std::string last_error = last_error_;
  last_error_.clear();
  reads_published_ = true;
  std::uint64_t settled = 0, failed = 0;
  Status st = Status::Ok();
  const std::uint64_t attempts0 = take_over_attempts_;
  for (const tdb::TileId& id : published) {
    if (take_over_attempts_ - attempts0 >= max_tiles) break;
    std::set<tdb::TileId> one{id};
    const std::uint64_t before = settled;
    st = take_over(one, settled, true, &failed);
    if (settled > before)  // stitched: the hash of the tile as stored
      if (auto h = stats_.hashes.find(id.to_string()); h != stats_.hashes.end()) settled_hashes_[h->first] = h->second;
    if (!st) break;  // the server is away: every other tile would fail the same
  }
  const std::uint64_t peak_free = stats_.peak_free_heap_bytes, trims = stats_.heap_trims;
  stats_ = drive;
  left_out_ = left_out;
  left_keys_ = left_keys;  // a tile handed to a host that entered meanwhile is not this drive's
  if (!last_error_.empty()) last_settle_error_ = last_error_;
  if (!st) last_settle_error_ = st.error().message;
  last_error_ = last_error;
  stats_.peak_free_heap_bytes = peak_free, stats_.heap_trims = trims;  // the process's memory
  stats_.tiles_settled += settled;
  stats_.settle_failures += failed;
  stats_.settle_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return st;
}

}  // namespace furrow::veh

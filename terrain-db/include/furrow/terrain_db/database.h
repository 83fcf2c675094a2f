#pragma once
// TerrainDb: one world, in one SQLite file (WAL mode) or in a PostgreSQL database that many
// hosts share. Every call that takes a world's path also takes a server's URL:
//   postgresql://[USER@]HOST[:PORT]/DB?world=NAME    (libpq's URI: its keywords go in the query,
//   postgresql:///DB?host=/run/socket-dir&world=NAME  unset ones come from PGHOST, PGUSER, ...)
//   host=/run/socket-dir dbname=DB world=NAME         (libpq's keyword/value form; "world=NAME"
//                                                      alone takes everything else from PG*)
// One server database holds any number of worlds, each by name (world= defaults to "default").
//
// Thread safety: a TerrainDb is used by one thread at a time. Open one per thread; opening is
// cheap. Any number of readers (threads or processes) run beside one writer; a reader sees
// whole transactions only. Writes are transactions: a process killed at any moment leaves a
// database that opens and verifies, holding every transaction committed before the kill.

#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "furrow/terrain_db/height_codec.h"
#include "furrow/terrain_db/result.h"
#include "furrow/terrain_db/tile_id.h"
#include "furrow/terrain_db/world.h"

namespace furrow::tdb {

enum class OpenMode { kReadOnly, kReadWrite };

enum class Durability {
  kNormal,  // WAL, synchronous=NORMAL: survives a process kill; a power cut may lose the last commits
  kFull,    // synchronous=FULL: each commit is on disk before it returns
};

struct CreateOptions {
  bool overwrite = false;  // replace an existing file (otherwise creating over one fails)
  Durability durability = Durability::kNormal;
};

// One tile's row in the index, without its blob.
struct TileInfo {
  Layer layer = Layer::kHeight;
  TileId id;
  TileKind kind = TileKind::kTerrain;
  double min_m = 0.0;
  double max_m = 0.0;
  std::uint64_t blob_bytes = 0;
};

// What a merging write stores when the tile is already there: merge(stored), computed under the
// tile's lock inside the write's transaction, so that writers that did not see each other's
// tiles (hosts sharing a server) combine them instead of overwriting.
using TileMerge = std::function<Result<std::vector<std::uint8_t>>(std::span<const std::uint8_t> stored)>;

struct TileWrite {
  Layer layer = Layer::kHeight;
  TileId id;
  TileKind kind = TileKind::kTerrain;
  double min_m = 0.0;
  double max_m = 0.0;
  std::vector<std::uint8_t> blob;  // an empty blob (or merge result) removes the tile
  TileMerge merge;  // empty: blob replaces what is stored
  // A small tile (a patch set): a server store keeps what the write leaves stored, and a later
  // call whose every merging write is such a tile, unchanged by other hosts since, is merged onto
  // what was kept and sent in one round trip, the server checking under the tile's lock that the
  // tile is still that (one round trip a heartbeat, not two; a tile another host changed costs
  // the lock-and-read trip after all). Its merge may then run twice and must give what the
  // stored blob it is handed makes, nothing else.
  bool small_merge = false;
};

// A tile another host changed (TerrainDb::poll_changes): equal when the keys are.
struct TileChange {
  Layer layer = Layer::kHeight;
  TileId id;
  double committed_unix_s = 0;  // when the other host committed it (its clock), 0 when unknown
  bool operator==(const TileChange& o) const { return layer == o.layer && id == o.id; }
};

// Whether a location names a server world (postgresql://, postgres://, or keyword/value pairs
// whose every keyword is libpq's or world) rather than a file; write "./host=x" for such a file.
bool is_server_location(std::string_view location);

namespace detail {
class Store;
}

struct TileCounts {
  std::uint64_t terrain = 0;
  std::uint64_t ocean = 0;
  std::uint64_t coast = 0;
  std::uint64_t total() const { return terrain + ocean + coast; }
};

class TerrainDb {
 public:
  // Creates a new world file with its schema and metadata, in one transaction.
  static Result<TerrainDb> create(const std::filesystem::path& path, const WorldMeta& meta,
                                  const CreateOptions& options = {});
  // Opens an existing world. Refuses files that are not furrow worlds and format versions
  // this build does not read.
  static Result<TerrainDb> open(const std::filesystem::path& path, OpenMode mode = OpenMode::kReadOnly,
                                Durability durability = Durability::kNormal);

  TerrainDb(TerrainDb&&) noexcept;
  TerrainDb& operator=(TerrainDb&&) noexcept;
  ~TerrainDb();

  const WorldMeta& meta() const;
  // The file's path, or the server URL as given (what another open of the same world takes).
  const std::filesystem::path& path() const;
  // path() without a password, for messages.
  std::string location() const;
  // Whether the world lives on a server that other hosts write to.
  bool shared() const;
  LevelGrid grid(std::uint32_t level) const { return level_grid(meta(), level); }

  // The raw blob of a tile; kNotFound when the tile is absent.
  Result<std::vector<std::uint8_t>> read_blob(Layer layer, TileId id);
  // The blob into caller memory (resized); kNotFound when absent.
  Status read_blob_into(Layer layer, TileId id, std::vector<std::uint8_t>& out);
  // Reads from here to end_read_batch() share one read transaction: they see one snapshot of the
  // world (what other handles commit meanwhile is seen after the batch), and on a file skip the
  // locking that SQLite does for each statement outside a transaction (two fcntl calls and an
  // fstat: a pager worker pages in 5-35 % faster on this project's VMs). A write or metadata
  // change on this handle ends the batch first. The WAL cannot be checkpointed past an open
  // batch, and nothing newer is read in it: keep batches short (a pager ends its workers' before
  // they wait, every 32 loads and at every write-back of its own). Begins are not counted: a
  // begin in a batch is the same batch, and one end ends it; an end without a batch does
  // nothing. No effect on a server.
  Status begin_read_batch();
  void end_read_batch();
  Result<TileInfo> tile_info(Layer layer, TileId id);
  // Decoded height tile; checks that its size matches the level grid.
  Result<HeightTile> read_height(TileId id);
  // Decodes a height blob already read (by read_blob) with the same checks as read_height.
  Result<HeightTile> decode_height(TileId id, std::span<const std::uint8_t> blob) const;

  // Writes tiles in one transaction (all or nothing); replaces tiles that exist, or merges with
  // them (TileWrite::merge). On a server the commit notifies the other hosts of the tiles' keys.
  Status write_tiles(std::span<const TileWrite> tiles);
  // The tiles other hosts wrote since the last call (a server world; a file world has none).
  // Waits for nothing: it reads the notifications that have arrived.
  Result<std::vector<TileChange>> poll_changes();
  // Round trips to the server so far (statements, and pipelines of them, each one); 0 for a file.
  std::uint64_t round_trips() const;
  // A writer's presence in a level-0 tile, so that of the hosts laying tracks in one tile only
  // the last to leave stitches it (the others publish their patches and move on). enter_tile
  // marks this connection present where it can at once (a shared advisory lock of its session:
  // a host that dies or loses its connection is present no more) and says whether it did.
  // leave_tile unmarks it and says whether no other host was present
  // then: of hosts that leave at once, one at least hears true. tile_unoccupied: whether no
  // other host is present (this connection's presence does not count). leave_all_tiles unmarks
  // every tile. Tiles of level 0 under 2^20 a side (worlds of ids under 2^23) only; elsewhere
  // nobody is ever present. A file
  // world has one writer: never present, always alone.
  Result<bool> enter_tile(TileId id);
  Result<bool> leave_tile(TileId id);
  Result<bool> tile_unoccupied(TileId id);
  Status leave_all_tiles();
  // A host present in a tile whose connection has sent nothing for this long (idle, outside a
  // transaction, for seconds: hung, or stopped in a debugger, with its connection still open)
  // counts as absent for leave_tile and tile_unoccupied, so that its tiles are stitched by the
  // others (a merge: the hung host's own write, if it ever comes, merges with theirs). Default
  // FURROW_PRESENCE_TIMEOUT_S or 60 s; 0: a present host counts however long it is silent.
  // A driving host sends a heartbeat every second of simulated time; one driving at real time
  // with --heartbeat 0 may be silent in a tile for minutes: set it longer there. No effect on a
  // file.
  void set_presence_timeout(double seconds);
  // How long a call waits for a lost server to come back (reconnecting with backoff) before it
  // fails with kIo; default FURROW_PG_RETRY_S or 30 s. A drive that keeps going while the server
  // is away sets it short. No effect on a file.
  void set_retry_limit(double seconds);
  // Marks the world complete (all levels written) or not.
  Status set_complete(bool complete);
  // A metadata value by key. Of WorldMeta's own keys only "default_soil" and "source" change after
  // creation (this handle's meta() follows at once; other handles and hosts, and a pager opened
  // before, read the new value when they open the world again); the others (sizes, spacings, the CRS, the encoding, the
  // format version, "complete": set_complete) are refused with kInvalidArgument, so a world is
  // never left with metadata that does not open. Other keys are the caller's, stored as given.
  Status set_meta_value(const std::string& key, const std::string& value);
  Result<std::optional<std::string>> meta_value(const std::string& key);

  Result<TileCounts> count_tiles(Layer layer, std::optional<std::uint32_t> level = std::nullopt);
  // Calls visit for every tile of a layer (and level, when given), in key order.
  // Stops early and returns the error if visit returns one.
  Status for_each_tile(Layer layer, std::optional<std::uint32_t> level,
                       const std::function<Status(const TileInfo&)>& visit);

  // Every layer id that has tiles, with its tile count and blob bytes, in id order (ids this
  // build has no name for included: verify and info report them).
  struct LayerSummary {
    std::uint8_t layer = 0;
    std::uint64_t tiles = 0;
    std::uint64_t blob_bytes = 0;
  };
  Result<std::vector<LayerSummary>> layers();

  // The store's own structural check (SQLite: PRAGMA quick_check; a server: the world's rows).
  Status check_structure();
  // Bytes of the database file plus its WAL; on a server, the bytes of the world's rows.
  std::uint64_t file_bytes() const;

  // Surface height at local position (x_m, y_m) from level 0, interpolated on the mesh's
  // triangles (each cell split along its south-west to north-east diagonal).
  Result<double> height_at(double x_m, double y_m);

 private:
  struct Impl;
  static Result<TerrainDb> wrap(std::unique_ptr<detail::Store> store, const std::filesystem::path& location);
  explicit TerrainDb(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

// Kind from a tile's height range against sea level.
TileKind classify(double min_m, double max_m, double sea_level_m);

}  // namespace furrow::tdb

#pragma once
// The storage behind a TerrainDb: one world's metadata rows and tile rows, in an SQLite file
// (sqlite_store.cpp) or in a PostgreSQL database that many hosts share (pg_store.cpp). Internal
// to terrain-db; TerrainDb is the interface.

#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <variant>
#include <vector>

#include "furrow/terrain_db/database.h"

namespace furrow::tdb::detail {

// Metadata as typed key/value rows.
using MetaValue = std::variant<std::int64_t, double, std::string>;
using MetaRows = std::map<std::string, MetaValue>;

// The standard rows of a world's metadata (what create writes).
MetaRows to_rows(const WorldMeta& m);
// The metadata from its rows; kCorrupt when a row is missing or malformed.
Result<WorldMeta> from_rows(const MetaRows& rows);

class Store {
 public:
  virtual ~Store() = default;

  virtual Result<MetaRows> meta_rows() = 0;
  virtual Status put_meta(const std::string& key, const MetaValue& value) = 0;
  virtual Result<std::optional<std::string>> meta_value(const std::string& key) = 0;

  virtual Status read_blob_into(Layer layer, TileId id, std::vector<std::uint8_t>& out) = 0;
  // Reads in one transaction until end_read_batch (TerrainDb::begin_read_batch); a server's
  // reads are single statements there already.
  virtual Status begin_read_batch() { return Status::Ok(); }
  virtual void end_read_batch() {}
  virtual Result<TileInfo> tile_info(Layer layer, TileId id) = 0;
  // One transaction; a write with a merge and a stored tile is merged under the tile's lock.
  virtual Status write_tiles(std::span<const TileWrite> tiles) = 0;
  virtual Result<TileCounts> count_tiles(Layer layer, std::optional<std::uint32_t> level) = 0;
  virtual Status for_each_tile(Layer layer, std::optional<std::uint32_t> level,
                               const std::function<Status(const TileInfo&)>& visit) = 0;
  virtual Result<std::vector<TerrainDb::LayerSummary>> layers() = 0;
  virtual Status check_structure() = 0;
  virtual std::uint64_t stored_bytes() = 0;
  // Keys of tiles other hosts changed since the last call (a server store); empty for a file.
  virtual Result<std::vector<TileChange>> poll_changes() { return std::vector<TileChange>{}; }
  virtual void set_retry_limit(double /*seconds*/) {}
  virtual std::uint64_t round_trips() const { return 0; }
  // A writer's presence in a tile (TerrainDb::enter_tile, leave_tile); a file has one writer.
  virtual Result<bool> enter_tile(TileId /*id*/) { return false; }
  virtual Result<bool> leave_tile(TileId /*id*/) { return true; }
  virtual Result<bool> tile_unoccupied(TileId /*id*/) { return true; }
  virtual Status leave_all_tiles() { return Status::Ok(); }
  virtual void set_presence_timeout(double /*seconds*/) {}
};

// A server location as it may be shown: without its password.
std::string without_password(std::string location);

// Whether a location is libpq's URI (postgresql:// or postgres://).
bool is_server_url(std::string_view location);

// Whether a location is libpq's keyword/value form ("host=/run/pg dbname=furrow world=NAME"):
// every keyword is libpq's or world (a file named "host=x" is written "./host=x").
bool is_keyword_location(std::string_view location);

// A tile key's text in change notifications: "layer/level/x/y".
std::string change_key(Layer layer, TileId id);
std::optional<TileChange> parse_change_key(std::string_view key);

Result<std::unique_ptr<Store>> create_sqlite(const std::filesystem::path& path, const WorldMeta& meta,
                                             const CreateOptions& options);
Result<std::unique_ptr<Store>> open_sqlite(const std::filesystem::path& path, OpenMode mode, Durability durability);
Result<std::unique_ptr<Store>> create_pg(const std::string& url, const WorldMeta& meta, const CreateOptions& options);
Result<std::unique_ptr<Store>> open_pg(const std::string& url, OpenMode mode);

}  // namespace furrow::tdb::detail

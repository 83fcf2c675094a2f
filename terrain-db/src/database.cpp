#include "furrow/terrain_db/database.h"

#include <sqlite3.h>

#include <cmath>
#include <map>
#include <system_error>

#include "furrow/terrain_db/format.h"

namespace furrow::tdb {
namespace {

namespace fs = std::filesystem;

struct StmtDeleter {
  void operator()(sqlite3_stmt* s) const noexcept { sqlite3_finalize(s); }
};
using Stmt = std::unique_ptr<sqlite3_stmt, StmtDeleter>;

struct DbDeleter {
  void operator()(sqlite3* db) const noexcept { sqlite3_close_v2(db); }
};
using DbHandle = std::unique_ptr<sqlite3, DbDeleter>;

ErrorCode code_of(int rc) {
  switch (rc & 0xff) {
    case SQLITE_CORRUPT:
    case SQLITE_NOTADB:
    case SQLITE_FORMAT: return ErrorCode::kCorrupt;
    case SQLITE_BUSY:
    case SQLITE_LOCKED: return ErrorCode::kBusy;
    case SQLITE_CANTOPEN: return ErrorCode::kNotFound;
    default: return ErrorCode::kIo;
  }
}

Error sqlite_error(sqlite3* db, int rc, const std::string& context) {
  std::string msg = context + ": ";
  const int primary = rc & 0xff;
  if (primary == SQLITE_FULL) msg += "disk full";
  else if (primary == SQLITE_CORRUPT || primary == SQLITE_NOTADB) msg += "database file is corrupt or truncated";
  else if (primary == SQLITE_BUSY) msg += "the database is locked by another writer";
  else if (primary == SQLITE_READONLY) msg += "the database is read-only";
  else msg += db ? sqlite3_errmsg(db) : sqlite3_errstr(rc);
  if (primary == SQLITE_IOERR || primary == SQLITE_FULL) {
    // The OS error behind an I/O failure (EFBIG from a file size limit, ENOSPC, EACCES...).
    const int err = db ? sqlite3_system_errno(db) : 0;
    if (err != 0) msg += " (" + std::error_code(err, std::generic_category()).message() + ")";
  }
  return make_error(code_of(rc), msg);
}

Status exec(sqlite3* db, const char* sql, const std::string& context) {
  const int rc = sqlite3_exec(db, sql, nullptr, nullptr, nullptr);
  if (rc != SQLITE_OK) return sqlite_error(db, rc, context);
  return Status::Ok();
}

Result<Stmt> prepare(sqlite3* db, const char* sql) {
  sqlite3_stmt* s = nullptr;
  const int rc = sqlite3_prepare_v3(db, sql, -1, SQLITE_PREPARE_PERSISTENT, &s, nullptr);
  if (rc != SQLITE_OK) return sqlite_error(db, rc, "preparing a statement");
  return Stmt(s);
}

Result<std::int64_t> pragma_int(sqlite3* db, const char* sql) {
  auto st = prepare(db, sql);
  if (!st) return std::move(st).error();
  const int rc = sqlite3_step(st->get());
  if (rc != SQLITE_ROW) return sqlite_error(db, rc, "reading the file header");
  return sqlite3_column_int64(st->get(), 0);
}

constexpr const char* kSchema = R"sql(
CREATE TABLE meta(key TEXT PRIMARY KEY NOT NULL, value NOT NULL) WITHOUT ROWID;
CREATE TABLE tiles(
  layer INTEGER NOT NULL, level INTEGER NOT NULL, x INTEGER NOT NULL, y INTEGER NOT NULL,
  kind INTEGER NOT NULL, min_m REAL NOT NULL, max_m REAL NOT NULL, blob BLOB NOT NULL,
  PRIMARY KEY(layer, level, x, y));
)sql";

// Metadata as typed key/value rows.
using MetaValue = std::variant<std::int64_t, double, std::string>;

std::map<std::string, MetaValue> to_rows(const WorldMeta& m) {
  return {
      {"format_version", std::int64_t{format::kVersion}},
      {"width", std::int64_t{m.width}},
      {"height", std::int64_t{m.height}},
      {"spacing_x_m", m.spacing_x_m},
      {"spacing_y_m", m.spacing_y_m},
      {"origin_x", m.origin_x},
      {"origin_y", m.origin_y},
      {"crs_spacing_x", m.crs_spacing_x},
      {"crs_spacing_y", m.crs_spacing_y},
      {"crs_wkt", m.crs_wkt},
      {"tile_size", std::int64_t{m.tile_size}},
      {"levels", std::int64_t{m.levels}},
      {"height_encoding", std::string("quantized-int32-zstd")},
      {"quantum_m", m.quantum_m},
      {"predictor", std::int64_t{static_cast<std::uint8_t>(m.predictor)}},
      {"sea_level_m", m.sea_level_m},
      {"default_soil", m.default_soil},
      {"source", m.source},
      {"complete", std::int64_t{m.complete ? 1 : 0}},
  };
}

}  // namespace

TileKind classify(double min_m, double max_m, double sea_level_m) {
  if (min_m > sea_level_m) return TileKind::kTerrain;
  if (max_m <= sea_level_m) return TileKind::kOcean;
  return TileKind::kCoast;
}

struct TerrainDb::Impl {
  DbHandle db;
  fs::path path;
  WorldMeta meta;
  Stmt read_blob, tile_info, upsert, set_meta;
  // height_at's one-tile cache.
  std::optional<TileId> cached_id;
  HeightTile cached;

  Status prepare_all() {
    auto a = prepare(db.get(), "SELECT blob FROM tiles WHERE layer=?1 AND level=?2 AND x=?3 AND y=?4");
    if (!a) return std::move(a).error();
    read_blob = std::move(*a);
    auto b = prepare(db.get(),
                     "SELECT kind, min_m, max_m, length(blob) FROM tiles WHERE layer=?1 AND level=?2 AND x=?3 AND y=?4");
    if (!b) return std::move(b).error();
    tile_info = std::move(*b);
    auto c = prepare(db.get(),
                     "INSERT OR REPLACE INTO tiles(layer, level, x, y, kind, min_m, max_m, blob) "
                     "VALUES(?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8)");
    if (!c) return std::move(c).error();
    upsert = std::move(*c);
    auto d = prepare(db.get(), "INSERT OR REPLACE INTO meta(key, value) VALUES(?1, ?2)");
    if (!d) return std::move(d).error();
    set_meta = std::move(*d);
    return Status::Ok();
  }

  // Steps a keyed single-row query: Ok with the row ready, kNotFound, or SQLite's error. The
  // caller resets the statement when it has read the row.
  Status step_tile_row(sqlite3_stmt* s, Layer layer, TileId id) {
    sqlite3_reset(s);
    bind_key(s, layer, id);
    const int rc = sqlite3_step(s);
    if (rc == SQLITE_ROW) return Status::Ok();
    Error e = rc == SQLITE_DONE ? make_error(ErrorCode::kNotFound, std::string(to_string(layer)) + " tile " + id.to_string() +
                                                                       " is not in the database")
                                : sqlite_error(db.get(), rc, "reading tile " + id.to_string());
    sqlite3_reset(s);
    return e;
  }

  void bind_key(sqlite3_stmt* s, Layer layer, TileId id) {
    sqlite3_bind_int(s, 1, static_cast<int>(layer));
    sqlite3_bind_int64(s, 2, id.level);
    sqlite3_bind_int64(s, 3, id.x);
    sqlite3_bind_int64(s, 4, id.y);
  }

  Status put_meta(const std::string& key, const MetaValue& value) {
    sqlite3_stmt* s = set_meta.get();
    sqlite3_reset(s);
    sqlite3_bind_text(s, 1, key.c_str(), static_cast<int>(key.size()), SQLITE_TRANSIENT);
    if (auto* i = std::get_if<std::int64_t>(&value)) sqlite3_bind_int64(s, 2, *i);
    else if (auto* d = std::get_if<double>(&value)) sqlite3_bind_double(s, 2, *d);
    else {
      const auto& str = std::get<std::string>(value);
      sqlite3_bind_text(s, 2, str.c_str(), static_cast<int>(str.size()), SQLITE_TRANSIENT);
    }
    const int rc = sqlite3_step(s);
    sqlite3_reset(s);
    if (rc != SQLITE_DONE) return sqlite_error(db.get(), rc, "writing metadata '" + key + "'");
    return Status::Ok();
  }

  Status load_meta() {
    auto st = prepare(db.get(), "SELECT key, value FROM meta");
    if (!st) return std::move(st).error();
    std::map<std::string, MetaValue> rows;
    int rc;
    while ((rc = sqlite3_step(st->get())) == SQLITE_ROW) {
      const unsigned char* k = sqlite3_column_text(st->get(), 0);
      if (!k || sqlite3_column_type(st->get(), 0) != SQLITE_TEXT)
        return make_error(ErrorCode::kCorrupt, "metadata holds a row without a key");
      std::string key(reinterpret_cast<const char*>(k));
      switch (sqlite3_column_type(st->get(), 1)) {
        case SQLITE_INTEGER: rows[key] = std::int64_t{sqlite3_column_int64(st->get(), 1)}; break;
        case SQLITE_FLOAT: rows[key] = sqlite3_column_double(st->get(), 1); break;
        default: {
          const unsigned char* t = sqlite3_column_text(st->get(), 1);
          rows[key] = std::string(t ? reinterpret_cast<const char*>(t) : "");
        }
      }
    }
    if (rc != SQLITE_DONE) return sqlite_error(db.get(), rc, "reading metadata");

    std::string missing;
    auto get_int = [&](const char* key, auto& out) {
      auto it = rows.find(key);
      if (it == rows.end() || !std::holds_alternative<std::int64_t>(it->second)) { missing = key; return; }
      const std::int64_t v = std::get<std::int64_t>(it->second);
      if (v < 0 || v > 0xffffffffLL) { missing = key; return; }
      out = static_cast<std::remove_reference_t<decltype(out)>>(v);
    };
    auto get_double = [&](const char* key, double& out) {
      auto it = rows.find(key);
      if (it == rows.end()) { missing = key; return; }
      if (auto* d = std::get_if<double>(&it->second)) out = *d;
      else if (auto* i = std::get_if<std::int64_t>(&it->second)) out = static_cast<double>(*i);
      else missing = key;
    };
    auto get_string = [&](const char* key, std::string& out) {
      auto it = rows.find(key);
      if (it == rows.end() || !std::holds_alternative<std::string>(it->second)) { missing = key; return; }
      out = std::get<std::string>(it->second);
    };
    WorldMeta m;
    std::uint32_t predictor = 0, complete = 0;
    get_int("format_version", m.format_version);
    get_int("width", m.width);
    get_int("height", m.height);
    get_double("spacing_x_m", m.spacing_x_m);
    get_double("spacing_y_m", m.spacing_y_m);
    get_double("origin_x", m.origin_x);
    get_double("origin_y", m.origin_y);
    get_double("crs_spacing_x", m.crs_spacing_x);
    get_double("crs_spacing_y", m.crs_spacing_y);
    get_string("crs_wkt", m.crs_wkt);
    get_int("tile_size", m.tile_size);
    get_int("levels", m.levels);
    get_double("quantum_m", m.quantum_m);
    get_int("predictor", predictor);
    get_double("sea_level_m", m.sea_level_m);
    get_string("default_soil", m.default_soil);
    get_string("source", m.source);
    get_int("complete", complete);
    if (!missing.empty()) return make_error(ErrorCode::kCorrupt, "metadata key '" + missing + "' is missing or malformed");
    m.predictor = static_cast<Predictor>(predictor);
    m.complete = complete != 0;
    if (auto s = validate(m); !s) return make_error(ErrorCode::kCorrupt, "metadata: " + s.error().message);
    meta = std::move(m);
    return Status::Ok();
  }

  Status configure(Durability durability) {
    sqlite3_busy_timeout(db.get(), 10000);
    sqlite3_extended_result_codes(db.get(), 1);
    return exec(db.get(), durability == Durability::kFull ? "PRAGMA synchronous=FULL" : "PRAGMA synchronous=NORMAL",
                "setting durability");
  }
};

TerrainDb::TerrainDb(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
TerrainDb::TerrainDb(TerrainDb&&) noexcept = default;
TerrainDb& TerrainDb::operator=(TerrainDb&&) noexcept = default;
TerrainDb::~TerrainDb() = default;

const WorldMeta& TerrainDb::meta() const { return impl_->meta; }
const fs::path& TerrainDb::path() const { return impl_->path; }

Result<TerrainDb> TerrainDb::create(const fs::path& path, const WorldMeta& meta_in, const CreateOptions& options) {
  WorldMeta meta = meta_in;
  meta.format_version = format::kVersion;
  FURROW_TRY(validate(meta));
  std::error_code ec;
  if (fs::exists(path, ec)) {
    if (!options.overwrite)
      return make_error(ErrorCode::kInvalidArgument, path.string() + " already exists (pass --force to replace it)");
    for (const char* suffix : {"", "-wal", "-shm", "-journal"}) fs::remove(path.string() + suffix, ec);
  }
  sqlite3* raw = nullptr;
  const int rc = sqlite3_open_v2(path.c_str(), &raw, SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE | SQLITE_OPEN_NOMUTEX, nullptr);
  DbHandle db(raw);
  if (rc != SQLITE_OK) return sqlite_error(db.get(), rc, "creating " + path.string());

  auto impl = std::make_unique<Impl>();
  impl->db = std::move(db);
  impl->path = path;
  impl->meta = meta;
  FURROW_TRY(impl->configure(options.durability));
  sqlite3* d = impl->db.get();
  FURROW_TRY(exec(d, "PRAGMA journal_mode=WAL", "enabling WAL on " + path.string()));
  const std::string ids = "PRAGMA application_id=" + std::to_string(format::kApplicationId) +
                          "; PRAGMA user_version=" + std::to_string(format::kVersion);
  FURROW_TRY(exec(d, "BEGIN IMMEDIATE", "creating " + path.string()));
  auto body = [&]() -> Status {
    FURROW_TRY(exec(d, ids.c_str(), "writing the file header"));
    FURROW_TRY(exec(d, kSchema, "creating the schema"));
    FURROW_TRY(impl->prepare_all());
    for (const auto& [key, value] : to_rows(meta)) FURROW_TRY(impl->put_meta(key, value));
    return exec(d, "COMMIT", "creating " + path.string());
  };
  if (auto s = body(); !s) {
    sqlite3_exec(d, "ROLLBACK", nullptr, nullptr, nullptr);
    return std::move(s).error();
  }
  return TerrainDb(std::move(impl));
}

Result<TerrainDb> TerrainDb::open(const fs::path& path, OpenMode mode, Durability durability) {
  std::error_code ec;
  if (!fs::exists(path, ec)) return make_error(ErrorCode::kNotFound, path.string() + ": no such file");
  if (!fs::is_regular_file(path, ec)) return make_error(ErrorCode::kInvalidArgument, path.string() + ": not a regular file");
  const int flags = (mode == OpenMode::kReadOnly ? SQLITE_OPEN_READONLY : SQLITE_OPEN_READWRITE) | SQLITE_OPEN_NOMUTEX;
  sqlite3* raw = nullptr;
  const int rc = sqlite3_open_v2(path.c_str(), &raw, flags, nullptr);
  DbHandle db(raw);
  if (rc != SQLITE_OK) return sqlite_error(db.get(), rc, "opening " + path.string());

  auto impl = std::make_unique<Impl>();
  impl->db = std::move(db);
  impl->path = path;
  sqlite3* d = impl->db.get();
  sqlite3_busy_timeout(d, 10000);
  // The header first: any other statement on a file that is not a database fails less clearly.
  auto app = pragma_int(d, "PRAGMA application_id");
  if (!app) {
    Error e = std::move(app).error();
    if (e.code == ErrorCode::kCorrupt) e.message = path.string() + " is not a furrow world (not a readable SQLite database)";
    return e;
  }
  if (*app != format::kApplicationId) return make_error(ErrorCode::kInvalidArgument, path.string() + " is not a furrow world");
  FURROW_TRY(impl->configure(durability));
  auto version = pragma_int(d, "PRAGMA user_version");
  if (!version) return std::move(version).error();
  if (*version > format::kVersion || *version < format::kOldestReadable)
    return make_error(ErrorCode::kUnsupported, path.string() + " has format version " + std::to_string(*version) +
                                                   "; this build reads versions " + std::to_string(format::kOldestReadable) +
                                                   " to " + std::to_string(format::kVersion));
  if (auto s = impl->load_meta(); !s) {
    Error e = std::move(s).error();
    e.message = path.string() + ": " + e.message;
    return e;
  }
  if (impl->meta.format_version != static_cast<std::uint32_t>(*version))
    return make_error(ErrorCode::kCorrupt, path.string() + ": metadata format version disagrees with the file header");
  FURROW_TRY(impl->prepare_all());
  return TerrainDb(std::move(impl));
}

Status TerrainDb::read_blob_into(Layer layer, TileId id, std::vector<std::uint8_t>& out) {
  sqlite3_stmt* s = impl_->read_blob.get();
  FURROW_TRY(impl_->step_tile_row(s, layer, id));
  const auto* p = static_cast<const std::uint8_t*>(sqlite3_column_blob(s, 0));
  const int n = sqlite3_column_bytes(s, 0);
  out.assign(p, p + n);
  sqlite3_reset(s);
  return Status::Ok();
}

Result<std::vector<std::uint8_t>> TerrainDb::read_blob(Layer layer, TileId id) {
  std::vector<std::uint8_t> out;
  FURROW_TRY(read_blob_into(layer, id, out));
  return out;
}

Result<TileInfo> TerrainDb::tile_info(Layer layer, TileId id) {
  sqlite3_stmt* s = impl_->tile_info.get();
  FURROW_TRY(impl_->step_tile_row(s, layer, id));
  TileInfo info;
  info.layer = layer;
  info.id = id;
  const int kind = sqlite3_column_int(s, 0);
  info.min_m = sqlite3_column_double(s, 1);
  info.max_m = sqlite3_column_double(s, 2);
  info.blob_bytes = static_cast<std::uint64_t>(sqlite3_column_int64(s, 3));
  sqlite3_reset(s);
  if (kind < 0 || kind > static_cast<int>(TileKind::kCoast))
    return make_error(ErrorCode::kCorrupt, "tile " + id.to_string() + " has unknown kind " + std::to_string(kind));
  info.kind = static_cast<TileKind>(kind);
  return info;
}

Result<HeightTile> TerrainDb::read_height(TileId id) {
  if (id.level >= meta().levels || !grid(id.level).contains(id))
    return make_error(ErrorCode::kInvalidArgument, "tile " + id.to_string() + " is outside the world");
  std::vector<std::uint8_t> blob;
  FURROW_TRY(read_blob_into(Layer::kHeight, id, blob));
  return decode_height(id, blob);
}

Result<HeightTile> TerrainDb::decode_height(TileId id, std::span<const std::uint8_t> blob) const {
  if (id.level >= meta().levels || !grid(id.level).contains(id))
    return make_error(ErrorCode::kInvalidArgument, "tile " + id.to_string() + " is outside the world");
  const LevelGrid g = grid(id.level);
  auto tile = decode_height_tile(blob);
  if (!tile) {
    Error e = std::move(tile).error();
    e.message = "tile " + id.to_string() + ": " + e.message;
    return e;
  }
  if (tile->width != g.tile_width(id.x) || tile->height != g.tile_height(id.y))
    return make_error(ErrorCode::kCorrupt, "tile " + id.to_string() + " is " + std::to_string(tile->width) + "x" +
                                               std::to_string(tile->height) + " samples, the grid says " +
                                               std::to_string(g.tile_width(id.x)) + "x" + std::to_string(g.tile_height(id.y)));
  if (tile->quantum_m != meta().quantum_m)
    return make_error(ErrorCode::kCorrupt, "tile " + id.to_string() + " quantum differs from the world's");
  return tile;
}

Status TerrainDb::write_tiles(std::span<const TileWrite> tiles) {
  sqlite3* d = impl_->db.get();
  FURROW_TRY(exec(d, "BEGIN IMMEDIATE", "starting a write transaction"));
  sqlite3_stmt* s = impl_->upsert.get();
  for (const TileWrite& t : tiles) {
    sqlite3_reset(s);
    impl_->bind_key(s, t.layer, t.id);
    sqlite3_bind_int(s, 5, static_cast<int>(t.kind));
    sqlite3_bind_double(s, 6, t.min_m);
    sqlite3_bind_double(s, 7, t.max_m);
    sqlite3_bind_blob(s, 8, t.blob.data(), static_cast<int>(t.blob.size()), SQLITE_STATIC);
    const int rc = sqlite3_step(s);
    sqlite3_reset(s);
    sqlite3_clear_bindings(s);
    if (rc != SQLITE_DONE) {
      Error e = sqlite_error(d, rc, "writing tile " + t.id.to_string());
      sqlite3_exec(d, "ROLLBACK", nullptr, nullptr, nullptr);
      return e;
    }
    if (impl_->cached_id == t.id && t.layer == Layer::kHeight) impl_->cached_id.reset();
  }
  if (auto st = exec(d, "COMMIT", "committing tiles"); !st) {
    sqlite3_exec(d, "ROLLBACK", nullptr, nullptr, nullptr);
    return st;
  }
  return Status::Ok();
}

Status TerrainDb::set_meta_value(const std::string& key, const std::string& value) {
  return impl_->put_meta(key, value);
}

Result<std::optional<std::string>> TerrainDb::meta_value(const std::string& key) {
  auto st = prepare(impl_->db.get(), "SELECT value FROM meta WHERE key=?1");
  if (!st) return std::move(st).error();
  sqlite3_bind_text(st->get(), 1, key.c_str(), static_cast<int>(key.size()), SQLITE_TRANSIENT);
  const int rc = sqlite3_step(st->get());
  if (rc == SQLITE_DONE) return std::optional<std::string>{};
  if (rc != SQLITE_ROW) return sqlite_error(impl_->db.get(), rc, "reading metadata");
  const unsigned char* t = sqlite3_column_text(st->get(), 0);
  return std::optional<std::string>(std::string(t ? reinterpret_cast<const char*>(t) : ""));
}

Status TerrainDb::set_complete(bool complete) {
  FURROW_TRY(impl_->put_meta("complete", std::int64_t{complete ? 1 : 0}));
  impl_->meta.complete = complete;
  return Status::Ok();
}

Result<TileCounts> TerrainDb::count_tiles(Layer layer, std::optional<std::uint32_t> level) {
  auto st = prepare(impl_->db.get(), level ? "SELECT kind, count(*) FROM tiles WHERE layer=?1 AND level=?2 GROUP BY kind"
                                           : "SELECT kind, count(*) FROM tiles WHERE layer=?1 GROUP BY kind");
  if (!st) return std::move(st).error();
  sqlite3_bind_int(st->get(), 1, static_cast<int>(layer));
  if (level) sqlite3_bind_int64(st->get(), 2, *level);
  TileCounts counts;
  int rc;
  while ((rc = sqlite3_step(st->get())) == SQLITE_ROW) {
    const auto n = static_cast<std::uint64_t>(sqlite3_column_int64(st->get(), 1));
    switch (sqlite3_column_int(st->get(), 0)) {
      case 0: counts.terrain += n; break;
      case 1: counts.ocean += n; break;
      case 2: counts.coast += n; break;
      default: return make_error(ErrorCode::kCorrupt, "tile index holds an unknown tile kind");
    }
  }
  if (rc != SQLITE_DONE) return sqlite_error(impl_->db.get(), rc, "counting tiles");
  return counts;
}

Result<std::vector<TerrainDb::LayerSummary>> TerrainDb::layers() {
  auto st = prepare(impl_->db.get(), "SELECT layer, count(*), sum(length(blob)) FROM tiles GROUP BY layer ORDER BY layer");
  if (!st) return std::move(st).error();
  std::vector<LayerSummary> out;
  int rc;
  while ((rc = sqlite3_step(st->get())) == SQLITE_ROW) {
    const std::int64_t id = sqlite3_column_int64(st->get(), 0);
    if (id < 0 || id > 255) return make_error(ErrorCode::kCorrupt, "tile index holds an invalid layer id " + std::to_string(id));
    out.push_back({static_cast<std::uint8_t>(id), static_cast<std::uint64_t>(sqlite3_column_int64(st->get(), 1)),
                   static_cast<std::uint64_t>(sqlite3_column_int64(st->get(), 2))});
  }
  if (rc != SQLITE_DONE) return sqlite_error(impl_->db.get(), rc, "listing layers");
  return out;
}

Status TerrainDb::for_each_tile(Layer layer, std::optional<std::uint32_t> level,
                                const std::function<Status(const TileInfo&)>& visit) {
  auto st = prepare(impl_->db.get(),
                    level ? "SELECT level, x, y, kind, min_m, max_m, length(blob) FROM tiles WHERE layer=?1 AND level=?2 "
                            "ORDER BY layer, level, x, y"
                          : "SELECT level, x, y, kind, min_m, max_m, length(blob) FROM tiles WHERE layer=?1 "
                            "ORDER BY layer, level, x, y");
  if (!st) return std::move(st).error();
  sqlite3_bind_int(st->get(), 1, static_cast<int>(layer));
  if (level) sqlite3_bind_int64(st->get(), 2, *level);
  int rc;
  while ((rc = sqlite3_step(st->get())) == SQLITE_ROW) {
    sqlite3_stmt* s = st->get();
    const std::int64_t lv = sqlite3_column_int64(s, 0), x = sqlite3_column_int64(s, 1), y = sqlite3_column_int64(s, 2);
    const int kind = sqlite3_column_int(s, 3);
    if (lv < 0 || x < 0 || y < 0 || lv > 64 || x > 0xffffffffLL || y > 0xffffffffLL || kind < 0 || kind > 2)
      return make_error(ErrorCode::kCorrupt, "tile index holds an invalid key or kind");
    TileInfo info;
    info.layer = layer;
    info.id = TileId{static_cast<std::uint32_t>(lv), static_cast<std::uint32_t>(x), static_cast<std::uint32_t>(y)};
    info.kind = static_cast<TileKind>(kind);
    info.min_m = sqlite3_column_double(s, 4);
    info.max_m = sqlite3_column_double(s, 5);
    info.blob_bytes = static_cast<std::uint64_t>(sqlite3_column_int64(s, 6));
    FURROW_TRY(visit(info));
  }
  if (rc != SQLITE_DONE) return sqlite_error(impl_->db.get(), rc, "listing tiles");
  return Status::Ok();
}

Status TerrainDb::check_structure() {
  auto st = prepare(impl_->db.get(), "PRAGMA quick_check");
  if (!st) return std::move(st).error();
  std::string problems;
  int rc;
  while ((rc = sqlite3_step(st->get())) == SQLITE_ROW) {
    const unsigned char* t = sqlite3_column_text(st->get(), 0);
    const std::string line = t ? reinterpret_cast<const char*>(t) : "";
    if (line != "ok") problems += (problems.empty() ? "" : "; ") + line;
  }
  if (rc != SQLITE_DONE) return sqlite_error(impl_->db.get(), rc, "checking the file structure");
  if (!problems.empty()) return make_error(ErrorCode::kCorrupt, "SQLite structure check: " + problems);
  return Status::Ok();
}

std::uint64_t TerrainDb::file_bytes() const {
  std::error_code ec;
  std::uint64_t total = 0;
  for (const char* suffix : {"", "-wal"}) {
    const auto n = fs::file_size(impl_->path.string() + suffix, ec);
    if (!ec) total += n;
  }
  return total;
}

Result<double> TerrainDb::height_at(double x_m, double y_m) {
  const WorldMeta& m = meta();
  const double u = x_m / m.spacing_x_m, v = y_m / m.spacing_y_m;
  if (!std::isfinite(u) || !std::isfinite(v) || u < 0 || v < 0 || u > m.width - 1 || v > m.height - 1)
    return make_error(ErrorCode::kInvalidArgument,
                      "point (" + std::to_string(x_m) + ", " + std::to_string(y_m) + ") m is outside the world (0..." +
                          std::to_string((m.width - 1) * m.spacing_x_m) + ", 0..." +
                          std::to_string((m.height - 1) * m.spacing_y_m) + ")");
  const LevelGrid g = grid(0);
  // The cell's lower-left sample, kept inside the last cell on the east and north edges.
  const auto i = std::min(static_cast<std::uint32_t>(u), m.width - 2);
  const auto j = std::min(static_cast<std::uint32_t>(v), m.height - 2);
  const TileId id{0, std::min(i / m.tile_size, g.tiles_x - 1), std::min(j / m.tile_size, g.tiles_y - 1)};
  if (impl_->cached_id != id) {
    auto tile = read_height(id);
    if (!tile) return std::move(tile).error();
    impl_->cached = std::move(*tile);
    impl_->cached_id = id;
  }
  const HeightTile& t = impl_->cached;
  const std::uint32_t li = i - g.tile_first(id.x), lj = j - g.tile_first(id.y);
  const double fu = u - i, fv = v - j;
  const double h00 = t.height_m(li, lj), h10 = t.height_m(li + 1, lj);
  const double h01 = t.height_m(li, lj + 1), h11 = t.height_m(li + 1, lj + 1);
  return cell_height(h00, h10, h01, h11, fu, fv);
}

}  // namespace furrow::tdb

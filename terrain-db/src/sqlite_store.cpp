// The SQLite store: one world in one file (WAL mode), the embedded default.
#include <sqlite3.h>

#include <cmath>
#include <system_error>
#include <utility>

#include "furrow/terrain_db/format.h"
#include "store.h"

namespace furrow::tdb::detail {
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

constexpr const char* kSqliteSchema = R"sql(
CREATE TABLE meta(key TEXT PRIMARY KEY NOT NULL, value NOT NULL) WITHOUT ROWID;
CREATE TABLE tiles(
  layer INTEGER NOT NULL, level INTEGER NOT NULL, x INTEGER NOT NULL, y INTEGER NOT NULL,
  kind INTEGER NOT NULL, min_m REAL NOT NULL, max_m REAL NOT NULL, blob BLOB NOT NULL,
  PRIMARY KEY(layer, level, x, y));
)sql";

class SqliteStore final : public Store {
 public:
  DbHandle db;
  fs::path path;
  Stmt read_blob, tile_info_stmt, upsert, remove, set_meta, begin_batch, end_batch;
  bool in_batch = false;  // begin_read_batch's transaction is open

  Status prepare_all() {
    const std::pair<Stmt*, const char*> statements[] = {
        {&read_blob, "SELECT blob FROM tiles WHERE layer=?1 AND level=?2 AND x=?3 AND y=?4"},
        {&tile_info_stmt, "SELECT kind, min_m, max_m, length(blob) FROM tiles WHERE layer=?1 AND level=?2 AND x=?3 AND y=?4"},
        {&upsert,
         "INSERT OR REPLACE INTO tiles(layer, level, x, y, kind, min_m, max_m, blob) "
         "VALUES(?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8)"},
        {&remove, "DELETE FROM tiles WHERE layer=?1 AND level=?2 AND x=?3 AND y=?4"},
        {&set_meta, "INSERT OR REPLACE INTO meta(key, value) VALUES(?1, ?2)"},
        {&begin_batch, "BEGIN"},
        {&end_batch, "COMMIT"},
    };
    for (const auto& [stmt, sql] : statements) {
      auto prepared = prepare(db.get(), sql);
      if (!prepared) return std::move(prepared).error();
      *stmt = std::move(*prepared);
    }
    return Status::Ok();
  }

  // A deferred transaction: SQLite takes its snapshot at the first read in it. A transaction
  // left open outside a batch (a COMMIT and then its ROLLBACK failed) is rolled back first, or
  // every read after would stay in its snapshot.
  Status begin_read_batch() override {
    if (in_batch && sqlite3_get_autocommit(db.get()) == 0) return Status::Ok();
    in_batch = false;
    if (sqlite3_get_autocommit(db.get()) == 0) {
      sqlite3_exec(db.get(), "ROLLBACK", nullptr, nullptr, nullptr);
      if (sqlite3_get_autocommit(db.get()) == 0) return make_error(ErrorCode::kIo, "a transaction on the world is stuck open");
    }
    sqlite3_stmt* s = begin_batch.get();
    const int rc = sqlite3_step(s);
    sqlite3_reset(s);
    if (rc != SQLITE_DONE) return sqlite_error(db.get(), rc, "starting a read batch");
    in_batch = true;
    return Status::Ok();
  }

  // Ends a read batch; nothing was written in it, so a COMMIT that fails (it cannot, short of a
  // lost file) is rolled back. SQLite rolls a transaction back itself on some errors (a full
  // disk, no memory): then there is nothing left to end.
  void end_read_batch() override {
    if (!in_batch) return;
    in_batch = false;
    if (sqlite3_get_autocommit(db.get()) != 0) return;
    sqlite3_stmt* s = end_batch.get();
    const int rc = sqlite3_step(s);
    sqlite3_reset(s);
    if (rc != SQLITE_DONE) sqlite3_exec(db.get(), "ROLLBACK", nullptr, nullptr, nullptr);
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

  static void bind_key(sqlite3_stmt* s, Layer layer, TileId id) {
    sqlite3_bind_int(s, 1, static_cast<int>(layer));
    sqlite3_bind_int64(s, 2, id.level);
    sqlite3_bind_int64(s, 3, id.x);
    sqlite3_bind_int64(s, 4, id.y);
  }

  Status configure(Durability durability) {
    sqlite3_busy_timeout(db.get(), 10000);
    sqlite3_extended_result_codes(db.get(), 1);
    return exec(db.get(), durability == Durability::kFull ? "PRAGMA synchronous=FULL" : "PRAGMA synchronous=NORMAL",
                "setting durability");
  }

  Status put_meta(const std::string& key, const MetaValue& value) override {
    end_read_batch();  // a write in a read transaction would fail on a snapshot grown stale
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

  Result<MetaRows> meta_rows() override {
    auto st = prepare(db.get(), "SELECT key, value FROM meta");
    if (!st) return std::move(st).error();
    MetaRows rows;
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
    return rows;
  }

  Result<std::optional<std::string>> meta_value(const std::string& key) override {
    auto st = prepare(db.get(), "SELECT value FROM meta WHERE key=?1");
    if (!st) return std::move(st).error();
    sqlite3_bind_text(st->get(), 1, key.c_str(), static_cast<int>(key.size()), SQLITE_TRANSIENT);
    const int rc = sqlite3_step(st->get());
    if (rc == SQLITE_DONE) return std::optional<std::string>{};
    if (rc != SQLITE_ROW) return sqlite_error(db.get(), rc, "reading metadata");
    const unsigned char* t = sqlite3_column_text(st->get(), 0);
    return std::optional<std::string>(std::string(t ? reinterpret_cast<const char*>(t) : ""));
  }

  Status read_blob_into(Layer layer, TileId id, std::vector<std::uint8_t>& out) override {
    sqlite3_stmt* s = read_blob.get();
    FURROW_TRY(step_tile_row(s, layer, id));
    const auto* p = static_cast<const std::uint8_t*>(sqlite3_column_blob(s, 0));
    const int n = sqlite3_column_bytes(s, 0);
    out.assign(p, p + n);
    sqlite3_reset(s);
    return Status::Ok();
  }

  Result<TileInfo> tile_info(Layer layer, TileId id) override {
    sqlite3_stmt* s = tile_info_stmt.get();
    FURROW_TRY(step_tile_row(s, layer, id));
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

  Status write_tiles(std::span<const TileWrite> tiles) override {
    sqlite3* d = db.get();
    end_read_batch();
    FURROW_TRY(exec(d, "BEGIN IMMEDIATE", "starting a write transaction"));
    auto body = [&]() -> Status {
      sqlite3_stmt* s = upsert.get();
      std::vector<std::uint8_t> stored, merged;
      for (const TileWrite& t : tiles) {
        const std::vector<std::uint8_t>* blob = &t.blob;
        if (t.merge) {
          // BEGIN IMMEDIATE holds the file's write lock: no other writer changes the tile
          // between this read and the write below.
          Status r = read_blob_into(t.layer, t.id, stored);
          if (r) {
            auto m = t.merge(stored);
            if (!m) return std::move(m).error();
            merged = std::move(*m);
            blob = &merged;
          } else if (r.error().code != ErrorCode::kNotFound) {
            return r;
          }
        }
        if (blob->empty()) {
          sqlite3_stmt* del = remove.get();
          sqlite3_reset(del);
          bind_key(del, t.layer, t.id);
          const int rc = sqlite3_step(del);
          sqlite3_reset(del);
          if (rc != SQLITE_DONE) return sqlite_error(d, rc, "removing tile " + t.id.to_string());
          continue;
        }
        sqlite3_reset(s);
        bind_key(s, t.layer, t.id);
        sqlite3_bind_int(s, 5, static_cast<int>(t.kind));
        sqlite3_bind_double(s, 6, t.min_m);
        sqlite3_bind_double(s, 7, t.max_m);
        sqlite3_bind_blob(s, 8, blob->data(), static_cast<int>(blob->size()), SQLITE_STATIC);
        const int rc = sqlite3_step(s);
        sqlite3_reset(s);
        sqlite3_clear_bindings(s);
        if (rc != SQLITE_DONE) return sqlite_error(d, rc, "writing tile " + t.id.to_string());
      }
      return exec(d, "COMMIT", "committing tiles");
    };
    if (auto st = body(); !st) {
      sqlite3_exec(d, "ROLLBACK", nullptr, nullptr, nullptr);
      return st;
    }
    return Status::Ok();
  }

  Result<TileCounts> count_tiles(Layer layer, std::optional<std::uint32_t> level) override {
    auto st = prepare(db.get(), level ? "SELECT kind, count(*) FROM tiles WHERE layer=?1 AND level=?2 GROUP BY kind"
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
    if (rc != SQLITE_DONE) return sqlite_error(db.get(), rc, "counting tiles");
    return counts;
  }

  Result<std::vector<TerrainDb::LayerSummary>> layers() override {
    auto st = prepare(db.get(), "SELECT layer, count(*), sum(length(blob)) FROM tiles GROUP BY layer ORDER BY layer");
    if (!st) return std::move(st).error();
    std::vector<TerrainDb::LayerSummary> out;
    int rc;
    while ((rc = sqlite3_step(st->get())) == SQLITE_ROW) {
      const std::int64_t id = sqlite3_column_int64(st->get(), 0);
      if (id < 0 || id > 255) return make_error(ErrorCode::kCorrupt, "tile index holds an invalid layer id " + std::to_string(id));
      out.push_back({static_cast<std::uint8_t>(id), static_cast<std::uint64_t>(sqlite3_column_int64(st->get(), 1)),
                     static_cast<std::uint64_t>(sqlite3_column_int64(st->get(), 2))});
    }
    if (rc != SQLITE_DONE) return sqlite_error(db.get(), rc, "listing layers");
    return out;
  }

  Status for_each_tile(Layer layer, std::optional<std::uint32_t> level,
                       const std::function<Status(const TileInfo&)>& visit) override {
    auto st = prepare(db.get(),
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
    if (rc != SQLITE_DONE) return sqlite_error(db.get(), rc, "listing tiles");
    return Status::Ok();
  }

  Status check_structure() override {
    auto st = prepare(db.get(), "PRAGMA quick_check");
    if (!st) return std::move(st).error();
    std::string problems;
    int rc;
    while ((rc = sqlite3_step(st->get())) == SQLITE_ROW) {
      const unsigned char* t = sqlite3_column_text(st->get(), 0);
      const std::string line = t ? reinterpret_cast<const char*>(t) : "";
      if (line != "ok") problems += (problems.empty() ? "" : "; ") + line;
    }
    if (rc != SQLITE_DONE) return sqlite_error(db.get(), rc, "checking the file structure");
    if (!problems.empty()) return make_error(ErrorCode::kCorrupt, "SQLite structure check: " + problems);
    return Status::Ok();
  }

  std::uint64_t stored_bytes() override {
    std::error_code ec;
    std::uint64_t total = 0;
    for (const char* suffix : {"", "-wal"}) {
      const auto n = fs::file_size(path.string() + suffix, ec);
      if (!ec) total += n;
    }
    return total;
  }
};

}  // namespace

Result<std::unique_ptr<Store>> create_sqlite(const fs::path& path, const WorldMeta& meta, const CreateOptions& options) {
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

  auto store = std::make_unique<SqliteStore>();
  store->db = std::move(db);
  store->path = path;
  FURROW_TRY(store->configure(options.durability));
  sqlite3* d = store->db.get();
  // format::kNewWorldPageSize, set before the first table: each page of a tile's blob is one more
  // page-cache lookup and read. A 16385^2 world's file is 1.4 % larger; its pager pages in 14-41 %
  // faster (README, streaming). The WAL holds up to 1000 pages between checkpoints, now 16 MB.
  const std::string page_size = "PRAGMA page_size=" + std::to_string(format::kNewWorldPageSize);
  FURROW_TRY(exec(d, page_size.c_str(), "setting the page size of " + path.string()));
  FURROW_TRY(exec(d, "PRAGMA journal_mode=WAL", "enabling WAL on " + path.string()));
  const std::string ids = "PRAGMA application_id=" + std::to_string(format::kApplicationId) +
                          "; PRAGMA user_version=" + std::to_string(format::kVersion);
  FURROW_TRY(exec(d, "BEGIN IMMEDIATE", "creating " + path.string()));
  auto body = [&]() -> Status {
    FURROW_TRY(exec(d, ids.c_str(), "writing the file header"));
    FURROW_TRY(exec(d, kSqliteSchema, "creating the schema"));
    FURROW_TRY(store->prepare_all());
    for (const auto& [key, value] : to_rows(meta)) FURROW_TRY(store->put_meta(key, value));
    return exec(d, "COMMIT", "creating " + path.string());
  };
  if (auto s = body(); !s) {
    sqlite3_exec(d, "ROLLBACK", nullptr, nullptr, nullptr);
    return std::move(s).error();
  }
  return std::unique_ptr<Store>(std::move(store));
}

Result<std::unique_ptr<Store>> open_sqlite(const fs::path& path, OpenMode mode, Durability durability) {
  std::error_code ec;
  if (!fs::exists(path, ec)) return make_error(ErrorCode::kNotFound, path.string() + ": no such file");
  if (!fs::is_regular_file(path, ec)) return make_error(ErrorCode::kInvalidArgument, path.string() + ": not a regular file");
  // Readers open read-write where the file allows it (SQLite falls back to read-only where it does
  // not) and refuse writes with query_only: the last connection to close then checkpoints and
  // removes the -wal and -shm files, which a read-only connection cannot (db info, verify, fly and
  // height left both behind).
  const int flags = SQLITE_OPEN_READWRITE | SQLITE_OPEN_NOMUTEX;
  sqlite3* raw = nullptr;
  const int rc = sqlite3_open_v2(path.c_str(), &raw, flags, nullptr);
  DbHandle db(raw);
  if (rc != SQLITE_OK) return sqlite_error(db.get(), rc, "opening " + path.string());

  auto store = std::make_unique<SqliteStore>();
  store->db = std::move(db);
  store->path = path;
  sqlite3* d = store->db.get();
  sqlite3_busy_timeout(d, 10000);
  // The header first: any other statement on a file that is not a database fails less clearly.
  auto app = pragma_int(d, "PRAGMA application_id");
  if (!app) {
    Error e = std::move(app).error();
    if (e.code == ErrorCode::kCorrupt) e.message = path.string() + " is not a furrow world (not a readable SQLite database)";
    return e;
  }
  if (*app != format::kApplicationId) return make_error(ErrorCode::kInvalidArgument, path.string() + " is not a furrow world");
  FURROW_TRY(store->configure(durability));
  if (mode == OpenMode::kReadOnly) FURROW_TRY(exec(d, "PRAGMA query_only=1", "opening " + path.string() + " read-only"));
  auto version = pragma_int(d, "PRAGMA user_version");
  if (!version) return std::move(version).error();
  if (*version > format::kVersion || *version < format::kOldestReadable)
    return make_error(ErrorCode::kUnsupported, path.string() + " has format version " + std::to_string(*version) +
                                                   "; this build reads versions " + std::to_string(format::kOldestReadable) +
                                                   " to " + std::to_string(format::kVersion));
  // The metadata's own version must agree with the header's (checked again by TerrainDb).
  auto rows = store->meta_rows();
  if (!rows) return std::move(rows).error();
  auto fv = rows->find("format_version");
  if (fv != rows->end() && std::holds_alternative<std::int64_t>(fv->second) && std::get<std::int64_t>(fv->second) != *version)
    return make_error(ErrorCode::kCorrupt, path.string() + ": metadata format version disagrees with the file header");
  FURROW_TRY(store->prepare_all());
  return std::unique_ptr<Store>(std::move(store));
}

}  // namespace furrow::tdb::detail

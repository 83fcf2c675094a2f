// The PostgreSQL store: worlds that many hosts share, each a set of rows in one server database.
//
//   furrow_worlds(id, name, format_version)        one row per world
//   furrow_meta(world, key, type, value)           the world's metadata (type i, d or s)
//   furrow_tiles(world, layer, level, x, y, kind, min_m, max_m, blob)
//
// A write is one transaction sent in two pipelined batches (libpq pipeline mode): the locks and
// reads the merging writes need, then every upsert, the notifications and the commit, whatever
// the number of tiles. A merging write takes a transaction-scoped advisory lock on its tile's key
// (in key order, so that two hosts never deadlock) before it reads the stored blob. A heartbeat's
// publish (small patch sets, TileWrite::small_merge) is one batch while no other host wrote its
// tiles: merged onto the set this store last stored there, the server checking that set's md5
// under the lock. The commit notifies channel furrow_<world id> with
// the written tiles' keys (payloads under 8000 bytes: keys, never data). A lost connection is
// re-established with backoff and the transaction sent again: merges are idempotent.
#include <libpq-fe.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <map>
#include <optional>
#include <set>
#include <thread>

#include "furrow/terrain_db/fnv.h"
#include "furrow/terrain_db/format.h"
#include "store.h"

namespace furrow::tdb::detail {
namespace {

struct ConnDeleter {
  void operator()(PGconn* c) const noexcept { PQfinish(c); }
};
using Conn = std::unique_ptr<PGconn, ConnDeleter>;
struct ResDeleter {
  void operator()(PGresult* r) const noexcept { PQclear(r); }
};
using Res = std::unique_ptr<PGresult, ResDeleter>;

constexpr const char* kPgSchema = R"sql(
SELECT pg_advisory_xact_lock(727377);
CREATE TABLE IF NOT EXISTS furrow_worlds(
  id serial PRIMARY KEY, name text UNIQUE NOT NULL, format_version integer NOT NULL);
CREATE TABLE IF NOT EXISTS furrow_meta(
  world integer NOT NULL REFERENCES furrow_worlds(id) ON DELETE CASCADE,
  key text NOT NULL, type "char" NOT NULL, value text NOT NULL, PRIMARY KEY(world, key));
CREATE TABLE IF NOT EXISTS furrow_tiles(
  world integer NOT NULL REFERENCES furrow_worlds(id) ON DELETE CASCADE,
  layer smallint NOT NULL, level smallint NOT NULL, x bigint NOT NULL, y bigint NOT NULL,
  kind smallint NOT NULL, min_m double precision NOT NULL, max_m double precision NOT NULL,
  blob bytea NOT NULL, PRIMARY KEY(world, layer, level, x, y));
ALTER TABLE furrow_tiles ALTER COLUMN blob SET STORAGE EXTERNAL;
)sql";

std::string first_line(const char* s) {
  std::string m = s ? s : "";
  while (!m.empty() && (m.back() == '\n' || m.back() == ' ')) m.pop_back();
  if (auto nl = m.find('\n'); nl != std::string::npos) m.resize(nl);
  if (m.starts_with("ERROR:  ")) m.erase(0, 8);
  return m;
}

// A location split into libpq's connection string (without world=) and the world's name.
struct Location {
  std::string conninfo, world, shown;
};

int hex_digit(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  return -1;
}

// One "keyword = value" of libpq's keyword/value form: [begin, end) is the whole pair in the
// string, [value_begin, end) its value as written (quoted or not), value what it means.
struct KeywordPair {
  std::string key, value;
  std::size_t begin = 0, value_begin = 0, end = 0;
};

// The pairs of a keyword/value string as libpq reads them (values unquoted up to white space,
// or in single quotes; a backslash escapes the next character), or nullopt when malformed.
std::optional<std::vector<KeywordPair>> keyword_pairs(std::string_view s) {
  auto space = [](char c) { return c == ' ' || c == '\t' || c == '\n' || c == '\r' || c == '\f' || c == '\v'; };
  std::vector<KeywordPair> out;
  std::size_t i = 0;
  for (;;) {
    while (i < s.size() && space(s[i])) ++i;
    if (i == s.size()) return out;
    KeywordPair kp;
    kp.begin = i;
    while (i < s.size() && !space(s[i]) && s[i] != '=') kp.key += s[i++];
    while (i < s.size() && space(s[i])) ++i;
    if (kp.key.empty() || i == s.size() || s[i] != '=') return std::nullopt;
    ++i;
    while (i < s.size() && space(s[i])) ++i;
    kp.value_begin = i;
    if (i < s.size() && s[i] == '\'') {
      for (++i;; ++i) {
        if (i == s.size()) return std::nullopt;  // unterminated quote
        if (s[i] == '\\' && i + 1 < s.size()) kp.value += s[++i];
        else if (s[i] == '\'') break;
        else kp.value += s[i];
      }
      ++i;
    } else {
      for (; i < s.size() && !space(s[i]); ++i) {
        if (s[i] == '\\' && i + 1 < s.size()) ++i;
        kp.value += s[i];
      }
    }
    kp.end = i;
    out.push_back(std::move(kp));
  }
}

// libpq's connection keywords (host, dbname, user, sslmode, ...), as this libpq knows them.
const std::vector<std::string>& libpq_keywords() {
  static const std::vector<std::string> keys = [] {
    std::vector<std::string> k;
    if (PQconninfoOption* opts = PQconndefaults()) {
      for (PQconninfoOption* o = opts; o->keyword; ++o) k.emplace_back(o->keyword);
      PQconninfoFree(opts);
    }
    if (k.empty())  // no defaults to be had (a service file that does not parse): the common ones
      k = {"host", "hostaddr", "port", "dbname", "user", "password", "passfile", "service", "options", "sslmode", "connect_timeout",
           "application_name", "target_session_attrs"};
    return k;
  }();
  return keys;
}

std::string valid_world_name(const std::string& world, const std::string& shown) {
  const bool ok = !world.empty() && world.size() <= 63 && std::all_of(world.begin(), world.end(), [](char c) {
    return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_' || c == '-' || c == '.';
  });
  return ok ? std::string() : "world name '" + world + "' in " + shown + ": use 1 to 63 letters, digits, '_', '-' or '.'";
}

// The keyword/value form: world= taken out, the rest given to libpq as written (unset keywords
// come from PGHOST, PGDATABASE, PGUSER, PGPASSWORD, ... and the service file, as for psql).
Result<Location> parse_keyword_location(const std::string& s) {
  Location loc;
  loc.world = "default";
  loc.shown = without_password(s);
  auto pairs = keyword_pairs(s);
  if (!pairs) return make_error(ErrorCode::kInvalidArgument, "cannot read the connection string '" + loc.shown + "'");
  bool timeout = false, name = false;
  std::string rest;
  std::size_t from = 0;
  for (const KeywordPair& kp : *pairs) {
    if (kp.key == "world") {
      loc.world = kp.value;
      rest += s.substr(from, kp.begin - from);
      from = kp.end;
    }
    timeout = timeout || kp.key == "connect_timeout";
    name = name || kp.key == "application_name";
  }
  rest += s.substr(from);
  if (auto why = valid_world_name(loc.world, loc.shown); !why.empty()) return make_error(ErrorCode::kInvalidArgument, why);
  // libpq's own reading: an unknown keyword or a bad value is named in one line.
  char* err = nullptr;
  if (PQconninfoOption* opts = PQconninfoParse(rest.c_str(), &err)) {
    PQconninfoFree(opts);
  } else {
    const std::string why = first_line(err ? err : "out of memory");
    PQfreemem(err);
    return make_error(ErrorCode::kInvalidArgument, "cannot read the connection string '" + loc.shown + "': " + why);
  }
  // An unreachable host must fail in seconds, not after the system's TCP timeout.
  loc.conninfo = rest;
  if (!timeout) loc.conninfo += " connect_timeout=10";
  if (!name) loc.conninfo += " application_name=furrow";
  return loc;
}

Result<Location> parse_location(const std::string& url) {
  if (!is_server_url(url)) return parse_keyword_location(url);
  Location loc;
  loc.world = "default";
  const auto q = url.find('?');
  std::string base = url.substr(0, q), query = q == std::string::npos ? "" : url.substr(q + 1);
  std::vector<std::string> kept;
  bool timeout = false;
  for (std::size_t p = 0; p <= query.size() && !query.empty();) {
    const auto e = std::min(query.find('&', p), query.size());
    const std::string kv = query.substr(p, e - p);
    if (kv.starts_with("world=")) {
      std::string w;
      for (std::size_t i = 6; i < kv.size(); ++i) {
        if (kv[i] == '%' && i + 2 < kv.size() && hex_digit(kv[i + 1]) >= 0 && hex_digit(kv[i + 2]) >= 0) {
          w += static_cast<char>(hex_digit(kv[i + 1]) * 16 + hex_digit(kv[i + 2]));
          i += 2;
        } else {
          w += kv[i];
        }
      }
      loc.world = w;
    } else if (!kv.empty()) {
      if (kv.starts_with("connect_timeout=")) timeout = true;
      kept.push_back(kv);
    }
    p = e + 1;
  }
  if (auto why = valid_world_name(loc.world, without_password(url)); !why.empty()) return make_error(ErrorCode::kInvalidArgument, why);
  // An unreachable host must fail in seconds, not after the system's TCP timeout.
  if (!timeout) kept.push_back("connect_timeout=10");
  kept.push_back("application_name=furrow");
  loc.conninfo = base;
  for (std::size_t i = 0; i < kept.size(); ++i) loc.conninfo += (i == 0 ? "?" : "&") + kept[i];
  loc.shown = without_password(url);
  return loc;
}

// One statement's parameters: text values, or binary (a blob).
struct Params {
  std::vector<std::string> text;
  std::vector<const char*> values;
  std::vector<int> lengths, formats;
  std::span<const std::uint8_t> blob;
  int blob_at = -1;

  Params& add(std::string v) {
    text.push_back(std::move(v));
    return *this;
  }
  Params& add(std::int64_t v) { return add(std::to_string(v)); }
  Params& add_blob(std::span<const std::uint8_t> b) {
    blob_at = static_cast<int>(text.size());
    blob = b;
    text.emplace_back();
    return *this;
  }
  void finish() {
    values.clear(), lengths.clear(), formats.clear();
    for (std::size_t i = 0; i < text.size(); ++i) {
      const bool bin = static_cast<int>(i) == blob_at;
      values.push_back(bin ? reinterpret_cast<const char*>(blob.data()) : text[i].c_str());
      lengths.push_back(bin ? static_cast<int>(blob.size()) : 0);
      formats.push_back(bin ? 1 : 0);
    }
  }
};

struct Query {
  const char* statement = nullptr;  // a prepared statement's name
  Params params;
  bool binary_result = false;
};

// An advisory lock key as PostgreSQL's integer takes it (the same 32 bits, signed).
std::string as_int4_text(std::uint32_t v) { return std::to_string(static_cast<std::int32_t>(v)); }

// The advisory lock's second key for a tile (collisions only serialise more).
std::uint32_t lock_key(Layer layer, TileId id) {
  Fnv1a64 f;
  f.add_value(static_cast<std::uint8_t>(layer)), f.add_value(id.level), f.add_value(id.x), f.add_value(id.y);
  return static_cast<std::uint32_t>(f.h ^ (f.h >> 32));
}

class PgStore final : public Store {
 public:
  Location loc;
  Conn conn;
  int world_id = 0;
  bool read_only = false;
  std::vector<TileChange> pending;  // notifications read while waiting for results
  double retry_limit_s = default_retry_limit();
  double presence_timeout_s = default_presence_timeout();
  std::chrono::steady_clock::time_point last_spoke = std::chrono::steady_clock::now();
  // The presence keys this session holds (enter_tile), taken again after a reconnect (a new
  // session holds none); and when each tile another host held was first seen held (the
  // holders are looked at only once the timeout has passed since: pg_locks is not free).
  std::set<std::int64_t> present_in;
  std::map<std::int64_t, std::chrono::steady_clock::time_point> first_seen_held;
  std::chrono::steady_clock::time_point next_attempt{};
  std::uint64_t round_trips_ = 0;
  // What this host last stored of its small merging tiles (TileWrite::small_merge), by change
  // key, with the server's md5 of it; dropped when another host's commit names the tile.
  struct Known {
    std::vector<std::uint8_t> blob;
    std::string md5;  // empty: the tile is not stored (a patch set emptied by a stitch)
  };
  std::map<std::string, Known> known;
  std::size_t known_bytes = 0;
  static constexpr std::size_t kKnownTileBytes = 1u << 20, kKnownBytes = 32u << 20;

  std::uint64_t round_trips() const override { return round_trips_; }
  // Every statement or pipeline sent: counted, and when (the presence keep-alive's clock).
  void count_round_trip() {
    ++round_trips_;
    last_spoke = std::chrono::steady_clock::now();
  }

  // Memory an entry holds: its blob, and the key, the md5 and the map's node.
  static std::size_t known_cost(const std::string& key, const Known& k) { return k.blob.size() + key.size() + k.md5.size() + 96; }
  void forget(const std::string& key) {
    if (auto it = known.find(key); it != known.end()) {
      known_bytes -= known_cost(key, it->second);
      known.erase(it);
    }
  }
  void remember(const std::string& key, std::span<const std::uint8_t> blob, std::string md5) {
    forget(key);
    if (blob.size() > kKnownTileBytes || blob.empty() != md5.empty()) return;
    Known k{std::vector<std::uint8_t>(blob.begin(), blob.end()), std::move(md5)};
    const std::size_t cost = known_cost(key, k);
    if (known_bytes + cost > kKnownBytes) known.clear(), known_bytes = 0;  // rare: start again
    known_bytes += cost;
    known[key] = std::move(k);
  }

  static double default_retry_limit() {
    const char* e = std::getenv("FURROW_PG_RETRY_S");
    return e ? std::max(0.0, std::atof(e)) : 30.0;
  }
  void set_retry_limit(double seconds) override { retry_limit_s = std::max(0.0, seconds); }
  static constexpr double kMaxPresenceTimeout = 86400.0 * 365;
  static double default_presence_timeout() {
    const char* e = std::getenv("FURROW_PRESENCE_TIMEOUT_S");
    if (!e || !*e) return 60.0;
    char* end = nullptr;
    const double v = std::strtod(e, &end);
    if (end == e || *end != '\0' || !std::isfinite(v) || v < 0) return 60.0;  // not a number of seconds: the default
    return std::min(v, kMaxPresenceTimeout);
  }
  void set_presence_timeout(double seconds) override {
    presence_timeout_s = std::isfinite(seconds) ? std::clamp(seconds, 0.0, kMaxPresenceTimeout) : 60.0;
  }

  Error conn_error(const std::string& context) const {
    return make_error(ErrorCode::kIo, context + " on " + loc.shown + ": " + first_line(PQerrorMessage(conn.get())));
  }

  bool connection_lost() const { return !conn || PQstatus(conn.get()) == CONNECTION_BAD; }

  Status connect() {
    conn.reset(PQconnectdb(loc.conninfo.c_str()));
    if (!conn) return make_error(ErrorCode::kIo, "cannot connect to " + loc.shown + ": out of memory");
    // The server's notices (CREATE TABLE IF NOT EXISTS ... skipping) are not the user's business.
    PQsetNoticeProcessor(conn.get(), [](void*, const char*) {}, nullptr);
    if (PQstatus(conn.get()) != CONNECTION_OK) {
      const std::string m = first_line(PQerrorMessage(conn.get()));
      const bool auth = m.find("authentication") != std::string::npos || m.find("password") != std::string::npos ||
                        m.find("role") != std::string::npos;
      return make_error(auth ? ErrorCode::kInvalidArgument : ErrorCode::kIo, "cannot connect to " + loc.shown + ": " + m);
    }
    return Status::Ok();
  }

  // A statement's result, or its error (kIo when the connection is gone: with_retry's cue).
  Result<Res> checked(Res r, const std::string& context) const {
    const auto st = PQresultStatus(r.get());
    if (st != PGRES_COMMAND_OK && st != PGRES_TUPLES_OK)
      return make_error(connection_lost() ? ErrorCode::kIo : ErrorCode::kCorrupt,
                        context + " on " + loc.shown + ": " + first_line(PQresultErrorMessage(r.get())));
    return r;
  }

  Result<Res> exec(const std::string& sql, const std::string& context) {
    count_round_trip();
    Res r(PQexec(conn.get(), sql.c_str()));
    return checked(std::move(r), context);
  }

  Result<Res> exec_params(const char* sql, Params p, const std::string& context, bool binary = false) {
    p.finish();
    count_round_trip();
    Res r(PQexecParams(conn.get(), sql, static_cast<int>(p.values.size()), nullptr, p.values.data(), p.lengths.data(),
                       p.formats.data(), binary ? 1 : 0));
    return checked(std::move(r), context);
  }

  Status prepare_all() {
    const std::pair<const char*, const char*> stmts[] = {
        {"read_blob", "SELECT blob FROM furrow_tiles WHERE world=$1 AND layer=$2 AND level=$3 AND x=$4 AND y=$5"},
        {"tile_info",
         "SELECT kind, min_m, max_m, octet_length(blob) FROM furrow_tiles WHERE world=$1 AND layer=$2 AND level=$3 AND x=$4 "
         "AND y=$5"},
        {"upsert",
         "INSERT INTO furrow_tiles(world, layer, level, x, y, kind, min_m, max_m, blob) VALUES($1,$2,$3,$4,$5,$6,$7,$8,$9) "
         "ON CONFLICT (world, layer, level, x, y) DO UPDATE SET kind=EXCLUDED.kind, min_m=EXCLUDED.min_m, "
         "max_m=EXCLUDED.max_m, blob=EXCLUDED.blob"},
        {"upsert_md5",
         "INSERT INTO furrow_tiles(world, layer, level, x, y, kind, min_m, max_m, blob) VALUES($1,$2,$3,$4,$5,$6,$7,$8,$9) "
         "ON CONFLICT (world, layer, level, x, y) DO UPDATE SET kind=EXCLUDED.kind, min_m=EXCLUDED.min_m, "
         "max_m=EXCLUDED.max_m, blob=EXCLUDED.blob RETURNING md5(blob)"},
        // Fails (division by zero, SQLSTATE 22012) unless the stored blob's md5 is $6: an
        // optimistic write's check, under the tile's lock, that the tile is what it merged onto.
        {"expect",
         "SELECT 1 / (SELECT count(*)::integer FROM furrow_tiles WHERE world=$1 AND layer=$2 AND level=$3 AND x=$4 AND y=$5 "
         "AND md5(blob)=$6)"},
        {"expect_absent",
         "SELECT 1 / (1 - (SELECT count(*)::integer FROM furrow_tiles WHERE world=$1 AND layer=$2 AND level=$3 AND x=$4 "
         "AND y=$5))"},
        {"remove", "DELETE FROM furrow_tiles WHERE world=$1 AND layer=$2 AND level=$3 AND x=$4 AND y=$5"},
        {"lock", "SELECT pg_advisory_xact_lock($1::integer, $2::integer)"},
        {"notify", "SELECT pg_notify($1, $2)"},
        {"begin", "BEGIN ISOLATION LEVEL READ COMMITTED"},  // each statement sees what committed before it
        {"commit", "COMMIT"},
    };
    for (const auto& [name, sql] : stmts) {
      count_round_trip();
      Res r(PQprepare(conn.get(), name, sql, 0, nullptr));
      if (PQresultStatus(r.get()) != PGRES_COMMAND_OK)
        return make_error(ErrorCode::kIo, std::string("preparing a statement on ") + loc.shown + ": " +
                                              first_line(PQresultErrorMessage(r.get())));
    }
    if (read_only) FURROW_TRY(exec("SET default_transaction_read_only = on", "opening read-only"));
    // A host whose machine or network died holds its tiles' presence until the server drops its
    // connection: within about 20 s over TCP, not the system's two hours of keepalive or the 15
    // minutes of retransmission while notifications to it go unacknowledged (tcp_user_timeout,
    // PostgreSQL 12 and later). No effect on a Unix socket, where a dead process closes it at once.
    FURROW_TRY(exec(PQserverVersion(conn.get()) >= 120000
                        ? "SET tcp_keepalives_idle = 10; SET tcp_keepalives_interval = 5; SET tcp_keepalives_count = 2; SET tcp_user_timeout = 20000"
                        : "SET tcp_keepalives_idle = 10; SET tcp_keepalives_interval = 5; SET tcp_keepalives_count = 2",
                    "setting keepalives"));
    FURROW_TRY(exec("LISTEN " + channel(), "listening for other hosts' tiles"));
    return Status::Ok();
  }

  std::string channel() const { return "furrow_" + std::to_string(world_id); }

  // Connects again after a lost connection: backoff from 0.1 s doubling to 2 s, for at most
  // the retry limit (FURROW_PG_RETRY_S, default 30 s; TerrainDb::set_retry_limit). The statements
  // and LISTEN are set up again. After a failed attempt, calls fail at once for half a second
  // (a host driving on while the server is away does not wait at every call).
  Status reconnect() {
    known.clear();  // notifications sent while the connection was down are lost
    if (std::chrono::steady_clock::now() < next_attempt) {
      if (retry_limit_s < 0.5) return make_error(ErrorCode::kIo, "the server of " + loc.shown + " is unreachable (retrying every 0.5 s)");
      std::this_thread::sleep_until(next_attempt);
    }
    const auto now = std::chrono::steady_clock::now();
    const auto until = now + std::chrono::duration<double>(retry_limit_s);
    double wait_s = 0.1;
    Error last = make_error(ErrorCode::kIo, "the connection to " + loc.shown + " was lost");
    for (;;) {
      if (auto s = connect(); s) {
        if (auto p = prepare_all(); !p) {
          last = std::move(p).error();
        } else if (auto r = retake_presence(); !r) {
          last = std::move(r).error();  // lost again: tried again as a failed attempt
        } else {
          return Status::Ok();
        }
      } else {
        last = std::move(s).error();
      }
      if (std::chrono::steady_clock::now() + std::chrono::duration<double>(wait_s) > until) break;
      std::this_thread::sleep_for(std::chrono::duration<double>(wait_s));
      wait_s = std::min(2.0, wait_s * 2);
    }
    next_attempt = std::chrono::steady_clock::now() + std::chrono::milliseconds(500);
    char waited[48];
    std::snprintf(waited, sizeof waited, " (gave up after %.1f s of retries)", retry_limit_s);
    last.message += waited;
    return last;
  }

  // Runs fn on a live connection; when it fails because the connection was lost, reconnects and
  // runs it again (every write is idempotent: merges, upserts).
  template <class F>
  auto with_retry(F&& fn) -> decltype(fn()) {
    for (int attempt = 0;; ++attempt) {
      if (connection_lost())
        if (auto s = reconnect(); !s) return std::move(s).error();
      auto r = fn();
      if (r || !connection_lost() || attempt >= 3) return r;
    }
  }

  void collect_notifications() {
    PQconsumeInput(conn.get());
    const int self = PQbackendPID(conn.get());
    while (PGnotify* n = PQnotifies(conn.get())) {
      if (n->be_pid != self) {
        // "@<commit time, unix ms> key key ..."
        std::string_view payload(n->extra ? n->extra : "");
        double when = 0;
        for (std::size_t p = 0; p < payload.size();) {
          const auto e = std::min(payload.find(' ', p), payload.size());
          const std::string_view token = payload.substr(p, e - p);
          if (token.starts_with('@')) {
            when = std::strtod(std::string(token.substr(1)).c_str(), nullptr) / 1000.0;
          } else if (auto c = parse_change_key(token)) {
            c->committed_unix_s = when;
            pending.push_back(*c);
            forget(std::string(token));  // what this host last stored there is not the tile now
          }
          p = e + 1;
        }
      }
      PQfreemem(n);
    }
  }

  // Sends the queries in one pipeline and reads every result: one round trip. The first error
  // fails the whole batch (the server aborts the rest of the pipeline).
  // `sqlstate`, when given, gets the failed statement's SQLSTATE.
  Result<std::vector<Res>> pipeline(std::vector<Query>& queries, const std::string& context, std::string* sqlstate = nullptr) {
    PGconn* c = conn.get();
    count_round_trip();
    if (PQenterPipelineMode(c) != 1) return conn_error(context);
    bool sent = true;
    for (Query& q : queries) {
      q.params.finish();
      if (!PQsendQueryPrepared(c, q.statement, static_cast<int>(q.params.values.size()), q.params.values.data(),
                               q.params.lengths.data(), q.params.formats.data(), q.binary_result ? 1 : 0)) {
        sent = false;
        break;
      }
    }
    if (!sent || !PQpipelineSync(c)) {
      Error e = conn_error(context);
      PQexitPipelineMode(c);
      return e;
    }
    std::vector<Res> out;
    std::string failure;
    for (;;) {
      Res r(PQgetResult(c));
      if (!r) {
        if (connection_lost()) {
          failure = first_line(PQerrorMessage(c));
          break;
        }
        continue;  // the end of one query's results
      }
      const auto st = PQresultStatus(r.get());
      if (st == PGRES_PIPELINE_SYNC) break;
      if (st == PGRES_PIPELINE_ABORTED) continue;
      if (st != PGRES_COMMAND_OK && st != PGRES_TUPLES_OK) {
        if (failure.empty()) {
          failure = first_line(PQresultErrorMessage(r.get()));
          if (sqlstate) {
            const char* code = PQresultErrorField(r.get(), PG_DIAG_SQLSTATE);
            *sqlstate = code ? code : "";
          }
        }
        continue;
      }
      out.push_back(std::move(r));
    }
    PQexitPipelineMode(c);
    if (!failure.empty() || out.size() != queries.size())
      return make_error(connection_lost() ? ErrorCode::kIo : ErrorCode::kCorrupt,
                        context + " on " + loc.shown + ": " + (failure.empty() ? "the server answered too few results" : failure));
    return out;
  }

  Params key_params(Layer layer, TileId id) const {
    Params p;
    p.add(std::int64_t{world_id}).add(std::int64_t{static_cast<std::uint8_t>(layer)}).add(std::int64_t{id.level});
    p.add(std::int64_t{id.x}).add(std::int64_t{id.y});
    return p;
  }

  Result<MetaRows> meta_rows() override {
    return with_retry([&]() -> Result<MetaRows> {
      auto r = exec_params("SELECT key, type, value FROM furrow_meta WHERE world=$1", Params().add(std::int64_t{world_id}),
                           "reading metadata");
      if (!r) return std::move(r).error();
      MetaRows rows;
      for (int i = 0; i < PQntuples(r->get()); ++i) {
        const std::string key = PQgetvalue(r->get(), i, 0), value = PQgetvalue(r->get(), i, 2);
        const char type = PQgetvalue(r->get(), i, 1)[0];
        char* end = nullptr;
        if (type == 'i') rows[key] = std::int64_t{std::strtoll(value.c_str(), &end, 10)};
        else if (type == 'd') rows[key] = std::strtod(value.c_str(), &end);
        else rows[key] = value;
        if (end && *end != '\0') return make_error(ErrorCode::kCorrupt, "metadata '" + key + "' is malformed");
      }
      return rows;
    });
  }

  static Params meta_params(int world, const std::string& key, const MetaValue& value) {
    Params p;
    p.add(std::int64_t{world}).add(key);
    if (auto* i = std::get_if<std::int64_t>(&value)) p.add("i").add(std::to_string(*i));
    else if (auto* d = std::get_if<double>(&value)) {
      char buf[32];
      std::snprintf(buf, sizeof buf, "%.17g", *d);
      p.add("d").add(buf);
    } else {
      p.add("s").add(std::get<std::string>(value));
    }
    return p;
  }
  static constexpr const char* kPutMeta =
      "INSERT INTO furrow_meta(world, key, type, value) VALUES($1, $2, $3, $4) "
      "ON CONFLICT (world, key) DO UPDATE SET type=EXCLUDED.type, value=EXCLUDED.value";

  Status put_meta(const std::string& key, const MetaValue& value) override {
    return with_retry([&]() -> Status {
      auto r = exec_params(kPutMeta, meta_params(world_id, key, value), "writing metadata '" + key + "'");
      return r ? Status::Ok() : Status(std::move(r).error());
    });
  }

  Result<std::optional<std::string>> meta_value(const std::string& key) override {
    return with_retry([&]() -> Result<std::optional<std::string>> {
      auto r = exec_params("SELECT value FROM furrow_meta WHERE world=$1 AND key=$2", Params().add(std::int64_t{world_id}).add(key),
                           "reading metadata");
      if (!r) return std::move(r).error();
      if (PQntuples(r->get()) == 0) return std::optional<std::string>{};
      return std::optional<std::string>(PQgetvalue(r->get(), 0, 0));
    });
  }

  Error not_found(Layer layer, TileId id) const {
    return make_error(ErrorCode::kNotFound, std::string(to_string(layer)) + " tile " + id.to_string() + " is not in the database");
  }

  Result<Res> run_prepared(const char* name, Params p, const std::string& context, bool binary) {
    p.finish();
    count_round_trip();
    Res r(PQexecPrepared(conn.get(), name, static_cast<int>(p.values.size()), p.values.data(), p.lengths.data(),
                         p.formats.data(), binary ? 1 : 0));
    return checked(std::move(r), context);
  }

  Status read_blob_into(Layer layer, TileId id, std::vector<std::uint8_t>& out) override {
    return with_retry([&]() -> Status {
      auto r = run_prepared("read_blob", key_params(layer, id), "reading tile " + id.to_string(), true);
      if (!r) return std::move(r).error();
      if (PQntuples(r->get()) == 0) return not_found(layer, id);
      const auto* p = reinterpret_cast<const std::uint8_t*>(PQgetvalue(r->get(), 0, 0));
      out.assign(p, p + PQgetlength(r->get(), 0, 0));
      return Status::Ok();
    });
  }

  // A writer's presence in a level-0 tile: a session-level shared advisory lock on a bigint key,
  // the world and the tile packed exactly (world << 40 | x << 20 | y; no hash: two tiles sharing
  // a key would each count the other's hosts as present). That key space is apart from the
  // (integer, integer) keys the merging writes lock in their transactions, and world ids start
  // at 1, above the schema's lock. Tiles past 2^20 a side, or worlds past id 2^23, have no key:
  // a host there is never present and stitches what it leaves itself.
  std::optional<std::int64_t> presence_key(TileId id) const {
    if (id.level != 0 || id.x >= (1u << 20) || id.y >= (1u << 20) || world_id <= 0 || world_id >= (1 << 23)) return std::nullopt;
    return static_cast<std::int64_t>((std::uint64_t(world_id) << 40) | (std::uint64_t(id.x) << 20) | id.y);
  }
  Result<bool> presence_query(TileId id, const char* sql, const char* doing, std::optional<std::int64_t> timeout_ms = std::nullopt) {
    const auto key = presence_key(id);
    if (!key) return false;
    return with_retry([&]() -> Result<bool> {
      Params params;
      params.add(*key);
      if (timeout_ms) params.add(*timeout_ms);
      auto r = exec_params(sql, params, std::string(doing) + " tile " + id.to_string());
      if (!r) return std::move(r).error();
      return PQntuples(r->get()) == 1 && PQgetvalue(r->get(), 0, 0)[0] == 't';
    });
  }
  // Never waits: a tile whose exclusive lock is held (for a moment, by a host leaving it) is not
  // entered, and the host stitches it itself when it leaves.
  // Present already (advisory locks count: a second lock would need a second unlock): true at
  // once, also where a reconnect inside the call took it again.
  Result<bool> enter_tile(TileId id) override {
    const auto key = presence_key(id);
    if (!key) return false;
    return with_retry([&]() -> Result<bool> {
      if (present_in.count(*key)) return true;
      auto r = exec_params("SELECT pg_try_advisory_lock_shared($1::bigint)", Params().add(*key), "entering tile " + id.to_string());
      if (!r) return std::move(r).error();
      const bool in = PQntuples(r->get()) == 1 && PQgetvalue(r->get(), 0, 0)[0] == 't';
      if (in) present_in.insert(*key);
      return in;
    });
  }
  // The presence this session held before its connection was lost (a new session holds none),
  // taken again where it can be at once (a key it cannot take, a definite false, is dropped: a
  // host that could not enter stitches the tile itself); a connection lost again keeps them all
  // for the next attempt. No retry here: called from reconnect.
  Status retake_presence() {
    for (auto it = present_in.begin(); it != present_in.end();) {
      auto r = exec_params("SELECT pg_try_advisory_lock_shared($1::bigint)", Params().add(*it), "re-entering the tiles this host was in");
      if (!r) return std::move(r).error();
      it = PQntuples(r->get()) == 1 && PQgetvalue(r->get(), 0, 0)[0] == 't' ? std::next(it) : present_in.erase(it);
    }
    return Status::Ok();
  }
  // A host present somewhere that has sent nothing for a third of its presence timeout (of the
  // default where it has none: others may have one) says it is there: a heartbeat with nothing
  // to publish, a vehicle halted.
  Status keep_present() {
    if (present_in.empty()) return Status::Ok();
    const double every_s = (presence_timeout_s > 0 ? presence_timeout_s : 60.0) / 3;
    if (std::chrono::steady_clock::now() - last_spoke < std::chrono::duration<double>(every_s)) return Status::Ok();
    return with_retry([&]() -> Status {
      auto r = exec("SELECT 1", "saying this host is present");
      if (!r) return std::move(r).error();
      return Status::Ok();
    });
  }
  // Unlocks this session's presence (nothing where a reconnect lost it: the server's warning is
  // not shown; forgotten first, so that a reconnect during the unlock does not take it again),
  // then whether any other host is present.
  Result<bool> leave_tile(TileId id) override {
    if (const auto key = presence_key(id)) present_in.erase(*key);
    if (auto r = presence_query(id, "SELECT pg_advisory_unlock_shared($1::bigint)", "leaving"); !r) return std::move(r).error();
    return tile_unoccupied(id);
  }
  // The exclusive lock, taken for a moment, is free of every session but this one (PostgreSQL
  // never counts a session's own locks against it): no other host is present. Where it is held,
  // the holders (holders_gone; pg_locks is not free) are looked at the first time this session
  // finds the tile held (a one-time prober, db settle, must see a hung host gone) and then a
  // timeout after each look that found them live.
  Result<bool> tile_unoccupied(TileId id) override {
    const auto key = presence_key(id);
    if (!key) return true;
    const auto now = std::chrono::steady_clock::now();
    auto seen = first_seen_held.find(*key);
    const bool look = presence_timeout_s > 0 &&
                      (seen == first_seen_held.end() || now - seen->second >= std::chrono::duration<double>(presence_timeout_s));
    Result<bool> free = look ? holders_gone(id) : presence_query(id, "SELECT CASE WHEN pg_try_advisory_lock($1::bigint) THEN pg_advisory_unlock($1::bigint) ELSE false END",
                                                                 "asking who is in");
    if (!free) return free;
    if (*free) {
      // Free at the plain try: forgotten. Free because the holders are silent: remembered, so
      // that the next look (this host entering to stitch, then leaving) says the same.
      if (!look) first_seen_held.erase(*key);
    } else if (look) {  // a live holder: looked at again a timeout on
      if (first_seen_held.size() > 65536) first_seen_held.clear();  // bounded: it only delays a verdict
      first_seen_held[*key] = now;
    }
    return free;
  }
  // The exclusive try, and where it fails whether every other holder is silent past the timeout
  // (pg_locks: a bigint advisory key is classid, its high half, objid, its low half, objsubid 1;
  // only sessions inside a statement or transaction, or that spoke within the timeout, count, and
  // one whose state this role may not see).
  Result<bool> holders_gone(TileId id) {
    return presence_query(
        id,
        "SELECT CASE WHEN pg_try_advisory_lock($1::bigint) THEN pg_advisory_unlock($1::bigint) ELSE NOT EXISTS ("
        "SELECT 1 FROM pg_locks l LEFT JOIN pg_stat_activity a ON a.pid = l.pid "
        "WHERE l.locktype = 'advisory' AND l.granted AND l.pid <> pg_backend_pid() "
        "AND l.database = (SELECT oid FROM pg_database WHERE datname = current_database()) "
        "AND l.classid = ($1::bigint >> 32)::oid AND l.objid = ($1::bigint & 4294967295)::oid AND l.objsubid = 1 "
        "AND (coalesce(a.state, '') <> 'idle' OR coalesce(a.state_change, now()) > now() - $2::bigint * interval '1 millisecond')) END",
        "asking who is in", static_cast<std::int64_t>(std::llround(presence_timeout_s * 1000)));
  }
  // Presence is the only session-level advisory lock furrow takes.
  Status leave_all_tiles() override {
    present_in.clear();  // first: a reconnect during it does not take them again
    return with_retry([&]() -> Status {
      auto r = exec("SELECT pg_advisory_unlock_all()", "leaving every tile");
      if (!r) return std::move(r).error();
      return Status::Ok();
    });
  }

  Result<TileInfo> tile_info(Layer layer, TileId id) override {
    return with_retry([&]() -> Result<TileInfo> {
      auto r = run_prepared("tile_info", key_params(layer, id), "reading tile " + id.to_string(), false);
      if (!r) return std::move(r).error();
      if (PQntuples(r->get()) == 0) return not_found(layer, id);
      TileInfo info;
      info.layer = layer;
      info.id = id;
      const int kind = std::atoi(PQgetvalue(r->get(), 0, 0));
      info.min_m = std::strtod(PQgetvalue(r->get(), 0, 1), nullptr);
      info.max_m = std::strtod(PQgetvalue(r->get(), 0, 2), nullptr);
      info.blob_bytes = std::strtoull(PQgetvalue(r->get(), 0, 3), nullptr, 10);
      if (kind < 0 || kind > static_cast<int>(TileKind::kCoast))
        return make_error(ErrorCode::kCorrupt, "tile " + id.to_string() + " has unknown kind " + std::to_string(kind));
      info.kind = static_cast<TileKind>(kind);
      return info;
    });
  }

  // Appends the upserts (or removals), the notifications and COMMIT to `queries` (BEGIN and
  // whatever else the transaction holds before them), sends them in one pipeline and keeps the
  // small merging tiles as stored. `blobs[i]` is what tile i stores. `sqlstate`: as pipeline's.
  Status upsert_and_commit(std::span<const TileWrite> tiles, const std::vector<std::size_t>& order,
                           const std::vector<std::span<const std::uint8_t>>& blobs, std::vector<Query> queries,
                           std::string* sqlstate = nullptr) {
    const auto now_ms = std::chrono::duration_cast<std::chrono::milliseconds>(std::chrono::system_clock::now().time_since_epoch()).count();
    const std::string stamp = "@" + std::to_string(now_ms);
    std::vector<std::string> payloads(1, stamp);
    std::vector<std::pair<std::size_t, std::size_t>> md5_at;  // (tile, its upsert's result)
    for (std::size_t i : order) {
      const TileWrite& t = tiles[i];
      const std::span<const std::uint8_t> blob = blobs[i];
      if (blob.empty()) {
        if (t.small_merge) md5_at.emplace_back(i, std::numeric_limits<std::size_t>::max());  // known: not stored
        queries.push_back({"remove", key_params(t.layer, t.id), false});
      } else {
        Params p = key_params(t.layer, t.id);
        p.add(std::int64_t{static_cast<int>(t.kind)});
        char buf[32];
        std::snprintf(buf, sizeof buf, "%.17g", t.min_m);
        p.add(buf);
        std::snprintf(buf, sizeof buf, "%.17g", t.max_m);
        p.add(buf);
        p.add_blob(blob);
        const bool keep = t.small_merge && blob.size() <= kKnownTileBytes;
        if (keep) md5_at.emplace_back(i, queries.size());
        queries.push_back({keep ? "upsert_md5" : "upsert", std::move(p), false});
      }
      const std::string k = change_key(t.layer, t.id);
      if (payloads.back().size() + k.size() + 1 > 7900) payloads.push_back(stamp);
      payloads.back() += " " + k;
    }
    for (const std::string& pl : payloads)
      if (pl.size() > stamp.size()) queries.push_back({"notify", Params().add(channel()).add(pl), false});
    queries.push_back({"commit", {}, false});
    for (std::size_t i : order) forget(change_key(tiles[i].layer, tiles[i].id));
    auto r = pipeline(queries, "writing " + std::to_string(tiles.size()) + " tiles", sqlstate);
    if (!r) return std::move(r).error();
    for (const auto& [i, at] : md5_at) {
      if (at == std::numeric_limits<std::size_t>::max()) {
        remember(change_key(tiles[i].layer, tiles[i].id), {}, "");
        continue;
      }
      PGresult* res = (*r)[at].get();
      if (PQntuples(res) == 1) remember(change_key(tiles[i].layer, tiles[i].id), blobs[i], PQgetvalue(res, 0, 0));
    }
    return Status::Ok();
  }

  Status write_once(std::span<const TileWrite> tiles) {
    if (read_only) return make_error(ErrorCode::kInvalidArgument, loc.shown + " is open read-only");
    // Key order: advisory locks taken in one order by every host cannot deadlock.
    std::vector<std::size_t> order(tiles.size());
    for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
    auto key = [&](std::size_t i) { return std::tuple(static_cast<int>(tiles[i].layer), tiles[i].id.level, tiles[i].id.x, tiles[i].id.y); };
    std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return key(a) < key(b); });
    std::vector<std::size_t> merging;
    for (std::size_t i : order)
      if (tiles[i].merge) merging.push_back(i);
    auto lock_query = [&](std::size_t i) {
      Params lk;
      lk.add(std::int64_t{world_id}).add(as_int4_text(lock_key(tiles[i].layer, tiles[i].id)));
      return Query{"lock", std::move(lk), false};
    };
    auto abort = [&](Error e) -> Status {
      if (!connection_lost()) static_cast<void>(exec("ROLLBACK", "rolling back"));
      return e;
    };
    std::vector<std::vector<std::uint8_t>> merged(tiles.size());
    std::vector<std::span<const std::uint8_t>> blobs(tiles.size());
    for (std::size_t i = 0; i < tiles.size(); ++i) blobs[i] = tiles[i].blob;

    // One round trip when every merging write is small and this host stored its tile last:
    // merged onto that, the server checking under the lock that the tile is still the same.
    // The notifications that have arrived first (no round trip: what the socket holds): a tile
    // another host wrote goes the long way at once, not after a refused try.
    collect_notifications();
    const bool on_known = !merging.empty() && std::all_of(merging.begin(), merging.end(), [&](std::size_t i) {
      return tiles[i].small_merge && known.contains(change_key(tiles[i].layer, tiles[i].id));
    });
    if (on_known) {
      std::vector<Query> head;
      head.push_back({"begin", {}, false});
      bool merged_all = true;
      for (std::size_t i : merging) {
        const Known& k = known.at(change_key(tiles[i].layer, tiles[i].id));
        head.push_back(lock_query(i));
        Params ex = key_params(tiles[i].layer, tiles[i].id);
        if (k.md5.empty()) {
          head.push_back({"expect_absent", std::move(ex), false});  // nothing to merge onto
          continue;
        }
        auto m = tiles[i].merge(k.blob);
        if (!m) {
          merged_all = false;  // the long way reports it against the stored tile
          break;
        }
        merged[i] = std::move(*m);
        blobs[i] = merged[i];
        ex.add(k.md5);
        head.push_back({"expect", std::move(ex), false});
      }
      if (merged_all) {
        std::string sqlstate;
        Status st = upsert_and_commit(tiles, order, blobs, std::move(head), &sqlstate);
        if (st || sqlstate != "22012") return st ? st : abort(std::move(st).error());
        static_cast<void>(abort(Error{}));  // another host changed a tile: the long way
        collect_notifications();  // its word may have come meanwhile: forgotten now, not at the next write
      }
      for (std::size_t i : merging) blobs[i] = tiles[i].blob;
    }

    // Batch 1: BEGIN, then each merging write's lock and read.
    std::vector<Query> first;
    first.push_back({"begin", {}, false});
    for (std::size_t i : merging) {
      first.push_back(lock_query(i));
      first.push_back({"read_blob", key_params(tiles[i].layer, tiles[i].id), true});
    }
    auto r1 = pipeline(first, "starting a write transaction");
    if (!r1) return abort(std::move(r1).error());
    for (std::size_t k = 0; k < merging.size(); ++k) {
      PGresult* rr = (*r1)[2 + 2 * k].get();
      if (PQntuples(rr) == 0) continue;
      const auto* p = reinterpret_cast<const std::uint8_t*>(PQgetvalue(rr, 0, 0));
      const std::size_t i = merging[k];
      auto m = tiles[i].merge(std::span<const std::uint8_t>(p, static_cast<std::size_t>(PQgetlength(rr, 0, 0))));
      if (!m) return abort(std::move(m).error());
      merged[i] = std::move(*m);
      blobs[i] = merged[i];
    }
    // Batch 2: the upserts, the notifications, COMMIT.
    Status st = upsert_and_commit(tiles, order, blobs, {});
    return st ? st : abort(std::move(st).error());
  }

  Status write_tiles(std::span<const TileWrite> tiles) override {
    if (tiles.empty()) return Status::Ok();
    return with_retry([&]() { return write_once(tiles); });
  }

  Result<TileCounts> count_tiles(Layer layer, std::optional<std::uint32_t> level) override {
    return with_retry([&]() -> Result<TileCounts> {
      Params p;
      p.add(std::int64_t{world_id}).add(std::int64_t{static_cast<std::uint8_t>(layer)});
      if (level) p.add(std::int64_t{*level});
      auto r = exec_params(level ? "SELECT kind, count(*) FROM furrow_tiles WHERE world=$1 AND layer=$2 AND level=$3 GROUP BY kind"
                                 : "SELECT kind, count(*) FROM furrow_tiles WHERE world=$1 AND layer=$2 GROUP BY kind",
                           std::move(p), "counting tiles");
      if (!r) return std::move(r).error();
      TileCounts counts;
      for (int i = 0; i < PQntuples(r->get()); ++i) {
        const std::uint64_t n = std::strtoull(PQgetvalue(r->get(), i, 1), nullptr, 10);
        switch (std::atoi(PQgetvalue(r->get(), i, 0))) {
          case 0: counts.terrain += n; break;
          case 1: counts.ocean += n; break;
          case 2: counts.coast += n; break;
          default: return make_error(ErrorCode::kCorrupt, "tile index holds an unknown tile kind");
        }
      }
      return counts;
    });
  }

  Result<std::vector<TerrainDb::LayerSummary>> layers() override {
    return with_retry([&]() -> Result<std::vector<TerrainDb::LayerSummary>> {
      auto r = exec_params("SELECT layer, count(*), sum(octet_length(blob)) FROM furrow_tiles WHERE world=$1 GROUP BY layer "
                           "ORDER BY layer",
                           Params().add(std::int64_t{world_id}), "listing layers");
      if (!r) return std::move(r).error();
      std::vector<TerrainDb::LayerSummary> out;
      for (int i = 0; i < PQntuples(r->get()); ++i) {
        const long id = std::atol(PQgetvalue(r->get(), i, 0));
        if (id < 0 || id > 255) return make_error(ErrorCode::kCorrupt, "tile index holds an invalid layer id " + std::to_string(id));
        out.push_back({static_cast<std::uint8_t>(id), std::strtoull(PQgetvalue(r->get(), i, 1), nullptr, 10),
                       std::strtoull(PQgetvalue(r->get(), i, 2), nullptr, 10)});
      }
      return out;
    });
  }

  Status for_each_tile(Layer layer, std::optional<std::uint32_t> level,
                       const std::function<Status(const TileInfo&)>& visit) override {
    // Pages of the index in key order (keyset pagination): visit may query the store itself.
    std::int64_t after_level = -1, after_x = -1, after_y = -1;
    constexpr int kPage = 4096;
    for (;;) {
      auto page = with_retry([&]() -> Result<Res> {
        Params p;
        p.add(std::int64_t{world_id}).add(std::int64_t{static_cast<std::uint8_t>(layer)});
        p.add(after_level).add(after_x).add(after_y).add(std::int64_t{level ? static_cast<std::int64_t>(*level) : -1});
        return exec_params(
            "SELECT level, x, y, kind, min_m, max_m, octet_length(blob) FROM furrow_tiles WHERE world=$1 AND layer=$2 "
            "AND (level, x, y) > ($3::integer, $4::bigint, $5::bigint) AND ($6::integer < 0 OR level = $6::integer) "
            "ORDER BY level, x, y LIMIT 4096",
            std::move(p), "listing tiles");
      });
      if (!page) return std::move(page).error();
      PGresult* r = page->get();
      const int n = PQntuples(r);
      for (int i = 0; i < n; ++i) {
        const long long lv = std::atoll(PQgetvalue(r, i, 0)), x = std::atoll(PQgetvalue(r, i, 1)), y = std::atoll(PQgetvalue(r, i, 2));
        const int kind = std::atoi(PQgetvalue(r, i, 3));
        if (lv < 0 || x < 0 || y < 0 || lv > 64 || x > 0xffffffffLL || y > 0xffffffffLL || kind < 0 || kind > 2)
          return make_error(ErrorCode::kCorrupt, "tile index holds an invalid key or kind");
        TileInfo info;
        info.layer = layer;
        info.id = TileId{static_cast<std::uint32_t>(lv), static_cast<std::uint32_t>(x), static_cast<std::uint32_t>(y)};
        info.kind = static_cast<TileKind>(kind);
        info.min_m = std::strtod(PQgetvalue(r, i, 4), nullptr);
        info.max_m = std::strtod(PQgetvalue(r, i, 5), nullptr);
        info.blob_bytes = std::strtoull(PQgetvalue(r, i, 6), nullptr, 10);
        after_level = lv, after_x = x, after_y = y;
        FURROW_TRY(visit(info));
      }
      if (n < kPage) return Status::Ok();
    }
  }

  Status check_structure() override {
    return with_retry([&]() -> Status {
      auto r = exec_params(
          "SELECT count(*) FILTER (WHERE kind NOT IN (0, 1, 2) OR octet_length(blob) = 0 OR level < 0 OR x < 0 OR y < 0 "
          "OR min_m <> min_m OR max_m <> max_m) FROM furrow_tiles WHERE world=$1",
          Params().add(std::int64_t{world_id}), "checking the world's rows");
      if (!r) return std::move(r).error();
      const long bad = std::atol(PQgetvalue(r->get(), 0, 0));
      if (bad > 0) return make_error(ErrorCode::kCorrupt, std::to_string(bad) + " tile rows hold an invalid kind, key or range");
      return Status::Ok();
    });
  }

  std::uint64_t stored_bytes() override {
    auto r = with_retry([&]() {
      return exec_params("SELECT coalesce(sum(pg_column_size(t.*)), 0) FROM furrow_tiles t WHERE world=$1",
                         Params().add(std::int64_t{world_id}), "measuring the world");
    });
    return r ? std::strtoull(PQgetvalue(r->get(), 0, 0), nullptr, 10) : 0;
  }

  Result<std::vector<TileChange>> poll_changes() override {
    if (connection_lost())
      if (auto s = reconnect(); !s) return std::move(s).error();
    if (auto k = keep_present(); !k) return std::move(k).error();
    collect_notifications();
    std::vector<TileChange> out;
    out.swap(pending);
    // One change per tile, the earliest commit's time.
    std::sort(out.begin(), out.end(), [](const TileChange& a, const TileChange& b) {
      return std::tuple(static_cast<int>(a.layer), a.id.level, a.id.x, a.id.y, a.committed_unix_s) <
             std::tuple(static_cast<int>(b.layer), b.id.level, b.id.x, b.id.y, b.committed_unix_s);
    });
    out.erase(std::unique(out.begin(), out.end()), out.end());
    return out;
  }
};

Result<std::unique_ptr<PgStore>> connect_store(const std::string& url) {
  auto loc = parse_location(url);
  if (!loc) return std::move(loc).error();
  auto store = std::make_unique<PgStore>();
  store->loc = std::move(*loc);
  FURROW_TRY(store->connect());
  return store;
}

// The names of the worlds a server holds, for messages.
std::string world_names(PgStore& s) {
  auto r = s.exec("SELECT name FROM furrow_worlds ORDER BY name", "listing worlds");
  if (!r) return "?";
  std::string names;
  for (int i = 0; i < PQntuples(r->get()); ++i) names += (i ? ", " : "") + std::string(PQgetvalue(r->get(), i, 0));
  return names.empty() ? "none" : names;
}

}  // namespace

Result<std::unique_ptr<Store>> create_pg(const std::string& url, const WorldMeta& meta, const CreateOptions& options) {
  auto s = connect_store(url);
  if (!s) return std::move(s).error();
  PgStore& st = **s;
  FURROW_TRY(st.exec("BEGIN", "creating a world"));
  auto body = [&]() -> Status {
    FURROW_TRY(st.exec(kPgSchema, "creating furrow's tables"));
    auto existing = st.exec_params("SELECT id FROM furrow_worlds WHERE name=$1", Params().add(st.loc.world), "looking up the world");
    if (!existing) return std::move(existing).error();
    if (PQntuples(existing->get()) > 0) {
      if (!options.overwrite)
        return make_error(ErrorCode::kInvalidArgument, st.loc.shown + " already exists (pass --force to replace it)");
      FURROW_TRY(st.exec_params("DELETE FROM furrow_worlds WHERE name=$1", Params().add(st.loc.world), "replacing the world"));
    }
    auto id = st.exec_params("INSERT INTO furrow_worlds(name, format_version) VALUES($1, $2) RETURNING id",
                             Params().add(st.loc.world).add(std::int64_t{format::kVersion}), "creating the world");
    if (!id) return std::move(id).error();
    st.world_id = std::atoi(PQgetvalue(id->get(), 0, 0));
    for (const auto& [key, value] : to_rows(meta))
      FURROW_TRY(st.exec_params(PgStore::kPutMeta, PgStore::meta_params(st.world_id, key, value), "writing metadata"));
    FURROW_TRY(st.exec("COMMIT", "creating the world"));
    return Status::Ok();
  };
  if (auto b = body(); !b) {
    static_cast<void>(st.exec("ROLLBACK", "rolling back"));
    return std::move(b).error();
  }
  FURROW_TRY(st.prepare_all());
  return std::unique_ptr<Store>(std::move(*s));
}

Result<std::unique_ptr<Store>> open_pg(const std::string& url, OpenMode mode) {
  auto s = connect_store(url);
  if (!s) return std::move(s).error();
  PgStore& st = **s;
  auto has = st.exec("SELECT to_regclass('furrow_worlds') IS NOT NULL AND to_regclass('furrow_tiles') IS NOT NULL",
                     "looking for furrow's tables");
  if (!has) return std::move(has).error();
  if (std::strcmp(PQgetvalue(has->get(), 0, 0), "t") != 0)
    return make_error(ErrorCode::kInvalidArgument,
                      st.loc.shown + " is not a furrow store (the database has no furrow tables; furrow db push creates them)");
  auto w = st.exec_params("SELECT id, format_version FROM furrow_worlds WHERE name=$1", Params().add(st.loc.world),
                          "looking up the world");
  if (!w) return std::move(w).error();
  if (PQntuples(w->get()) == 0)
    return make_error(ErrorCode::kNotFound, st.loc.shown + ": the server has no world '" + st.loc.world +
                                                "' (it has: " + world_names(st) + ")");
  st.world_id = std::atoi(PQgetvalue(w->get(), 0, 0));
  const long version = std::atol(PQgetvalue(w->get(), 0, 1));
  if (version > static_cast<long>(format::kVersion) || version < static_cast<long>(format::kOldestReadable))
    return make_error(ErrorCode::kUnsupported, st.loc.shown + " has format version " + std::to_string(version) +
                                                   "; this build reads versions " + std::to_string(format::kOldestReadable) +
                                                   " to " + std::to_string(format::kVersion));
  st.read_only = mode == OpenMode::kReadOnly;
  FURROW_TRY(st.prepare_all());
  return std::unique_ptr<Store>(std::move(*s));
}

std::string without_password(std::string s) {
  if (!is_server_url(s)) {
    // Keyword/value form: the values of password and sslpassword, quoted or not, become "...".
    if (auto pairs = keyword_pairs(s)) {
      for (auto it = pairs->rbegin(); it != pairs->rend(); ++it)
        if (it->key == "password" || it->key == "sslpassword") s.replace(it->value_begin, it->end - it->value_begin, "...");
      return s;
    }
    // A string that does not parse (shown in the error that says so): everything after the
    // first "password" (sslpassword too) goes.
    if (auto p = s.find("password"); p != std::string::npos) s = s.substr(0, p) + "password...";
    return s;
  }
  // postgresql://user:secret@host -> postgresql://user@host; password=... in the query too.
  const auto scheme = s.find("://");
  const auto at = s.find('@', scheme + 3);
  const auto slash = s.find('/', scheme + 3);
  if (at != std::string::npos && (slash == std::string::npos || at < slash)) {
    const auto colon = s.find(':', scheme + 3);
    if (colon != std::string::npos && colon < at) s.erase(colon, at - colon);
  }
  for (auto p = s.find("password="); p != std::string::npos; p = s.find("password=", p + 1)) {
    const auto e = s.find('&', p);
    s.replace(p + 9, (e == std::string::npos ? s.size() : e) - (p + 9), "...");
  }
  return s;
}

bool is_server_url(std::string_view s) { return s.starts_with("postgresql://") || s.starts_with("postgres://"); }

bool is_keyword_location(std::string_view location) {
  // A server when the first keyword is libpq's or world (a malformed rest is then the connection
  // string's error, not a file that does not exist), or when the whole string reads as pairs and
  // any of them is (a misspelt first keyword is then libpq's one-line error, not a file named
  // after the password).
  const auto& known = libpq_keywords();
  auto is_known = [&](const std::string& key) { return key == "world" || std::find(known.begin(), known.end(), key) != known.end(); };
  if (auto pairs = keyword_pairs(location); pairs && !pairs->empty())
    return std::any_of(pairs->begin(), pairs->end(), [&](const KeywordPair& kp) { return is_known(kp.key); });
  const std::size_t i = location.find_first_not_of(" \t\n\r\f\v");
  if (i == std::string_view::npos) return false;
  const std::size_t e = location.find_first_of("= \t\n\r\f\v", i);
  if (e == std::string_view::npos) return false;
  const std::size_t eq = location.find_first_not_of(" \t\n\r\f\v", e);
  return eq != std::string_view::npos && location[eq] == '=' && is_known(std::string(location.substr(i, e - i)));
}

}  // namespace furrow::tdb::detail

#include "furrow/terrain_db/database.h"

#include <charconv>
#include <cmath>

#include "furrow/terrain_db/format.h"
#include "store.h"

namespace furrow::tdb {
namespace fs = std::filesystem;

namespace detail {

MetaRows to_rows(const WorldMeta& m) {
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

Result<WorldMeta> from_rows(const MetaRows& rows) {
  std::string problem;  // the first key that is missing or not what it must be, said as such
  auto shown = [](const MetaValue& v) {
    if (auto* i = std::get_if<std::int64_t>(&v)) return std::to_string(*i);
    if (auto* d = std::get_if<double>(&v)) return number(*d);
    std::string t = std::get<std::string>(v);
    if (t.size() > 40) t = t.substr(0, 40) + "...";
    return "'" + t + "' (text)";
  };
  auto find = [&](const char* key) -> const MetaValue* {
    if (!problem.empty()) return nullptr;
    auto it = rows.find(key);
    if (it == rows.end()) problem = std::string("metadata key '") + key + "' is missing";
    return it == rows.end() ? nullptr : &it->second;
  };
  auto malformed = [&](const char* key, const MetaValue& v, const char* wanted) {
    problem = std::string("metadata key '") + key + "' is " + shown(v) + ", not " + wanted;
  };
  auto get_int = [&](const char* key, auto& out) {
    const MetaValue* v = find(key);
    if (!v) return;
    const std::int64_t* i = std::get_if<std::int64_t>(v);
    if (!i || *i < 0 || *i > 0xffffffffLL) return malformed(key, *v, "an integer in [0, 4294967295]");
    out = static_cast<std::remove_reference_t<decltype(out)>>(*i);
  };
  auto get_double = [&](const char* key, double& out) {
    const MetaValue* v = find(key);
    if (!v) return;
    if (auto* d = std::get_if<double>(v)) out = *d;
    else if (auto* i = std::get_if<std::int64_t>(v)) out = static_cast<double>(*i);
    else malformed(key, *v, "a number");
  };
  auto get_string = [&](const char* key, std::string& out) {
    const MetaValue* v = find(key);
    if (!v) return;
    if (auto* t = std::get_if<std::string>(v)) out = *t;
    else malformed(key, *v, "text");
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
  if (!problem.empty()) return make_error(ErrorCode::kCorrupt, problem);
  m.predictor = static_cast<Predictor>(predictor);
  m.complete = complete != 0;
  if (auto s = validate(m); !s) return make_error(ErrorCode::kCorrupt, "metadata: " + s.error().message);
  return m;
}

std::string change_key(Layer layer, TileId id) {
  return std::to_string(static_cast<unsigned>(layer)) + "/" + id.to_string();
}

std::optional<TileChange> parse_change_key(std::string_view key) {
  std::uint32_t v[4] = {};
  const char* p = key.data();
  const char* end = key.data() + key.size();
  for (int k = 0; k < 4; ++k) {
    auto [next, ec] = std::from_chars(p, end, v[k]);
    if (ec != std::errc{}) return std::nullopt;
    p = next;
    if (k < 3) {
      if (p == end || *p != '/') return std::nullopt;
      ++p;
    }
  }
  if (p != end || v[0] > 255) return std::nullopt;
  return TileChange{static_cast<Layer>(v[0]), TileId{v[1], v[2], v[3]}, 0};
}

}  // namespace detail

bool is_server_location(std::string_view location) {
  return detail::is_server_url(location) || detail::is_keyword_location(location);
}

TileKind classify(double min_m, double max_m, double sea_level_m) {
  if (min_m > sea_level_m) return TileKind::kTerrain;
  if (max_m <= sea_level_m) return TileKind::kOcean;
  return TileKind::kCoast;
}

struct TerrainDb::Impl {
  std::unique_ptr<detail::Store> store;
  fs::path path;
  WorldMeta meta;
  bool shared = false;
  // height_at's one-tile cache.
  std::optional<TileId> cached_id;
  HeightTile cached;
};

TerrainDb::TerrainDb(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
TerrainDb::TerrainDb(TerrainDb&&) noexcept = default;
TerrainDb& TerrainDb::operator=(TerrainDb&&) noexcept = default;
TerrainDb::~TerrainDb() = default;

const WorldMeta& TerrainDb::meta() const { return impl_->meta; }
const fs::path& TerrainDb::path() const { return impl_->path; }
bool TerrainDb::shared() const { return impl_->shared; }

std::string TerrainDb::location() const {
  return impl_->shared ? detail::without_password(impl_->path.string()) : impl_->path.string();
}

Result<TerrainDb> TerrainDb::wrap(std::unique_ptr<detail::Store> store, const fs::path& location) {
  auto rows = store->meta_rows();
  if (!rows) return std::move(rows).error();
  auto meta = detail::from_rows(*rows);
  if (!meta) {
    Error e = std::move(meta).error();
    e.message = location.string() + ": " + e.message;
    return e;
  }
  auto impl = std::make_unique<Impl>();
  impl->store = std::move(store);
  impl->path = location;
  impl->meta = std::move(*meta);
  impl->shared = is_server_location(location.string());
  return TerrainDb(std::move(impl));
}

Result<TerrainDb> TerrainDb::create(const fs::path& path, const WorldMeta& meta_in, const CreateOptions& options) {
  WorldMeta meta = meta_in;
  meta.format_version = format::kVersion;
  FURROW_TRY(validate(meta));
  const std::string loc = path.string();
  auto store = is_server_location(loc) ? detail::create_pg(loc, meta, options) : detail::create_sqlite(path, meta, options);
  if (!store) return std::move(store).error();
  return wrap(std::move(*store), path);
}

Result<TerrainDb> TerrainDb::open(const fs::path& path, OpenMode mode, Durability durability) {
  const std::string loc = path.string();
  auto store = is_server_location(loc) ? detail::open_pg(loc, mode) : detail::open_sqlite(path, mode, durability);
  if (!store) return std::move(store).error();
  return wrap(std::move(*store), path);
}

Status TerrainDb::read_blob_into(Layer layer, TileId id, std::vector<std::uint8_t>& out) {
  return impl_->store->read_blob_into(layer, id, out);
}

Status TerrainDb::begin_read_batch() { return impl_->store->begin_read_batch(); }
void TerrainDb::end_read_batch() { impl_->store->end_read_batch(); }

Result<std::vector<std::uint8_t>> TerrainDb::read_blob(Layer layer, TileId id) {
  std::vector<std::uint8_t> out;
  FURROW_TRY(read_blob_into(layer, id, out));
  return out;
}

Result<TileInfo> TerrainDb::tile_info(Layer layer, TileId id) { return impl_->store->tile_info(layer, id); }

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
  for (const TileWrite& t : tiles)
    if (impl_->cached_id == t.id && t.layer == Layer::kHeight) impl_->cached_id.reset();
  return impl_->store->write_tiles(tiles);
}

Result<std::vector<TileChange>> TerrainDb::poll_changes() {
  auto changes = impl_->store->poll_changes();
  if (changes)
    for (const TileChange& c : *changes)
      if (impl_->cached_id == c.id && c.layer == Layer::kHeight) impl_->cached_id.reset();
  return changes;
}

void TerrainDb::set_retry_limit(double seconds) { impl_->store->set_retry_limit(seconds); }
std::uint64_t TerrainDb::round_trips() const { return impl_->store->round_trips(); }
Result<bool> TerrainDb::enter_tile(TileId id) { return impl_->store->enter_tile(id); }
Result<bool> TerrainDb::leave_tile(TileId id) { return impl_->store->leave_tile(id); }
Result<bool> TerrainDb::tile_unoccupied(TileId id) { return impl_->store->tile_unoccupied(id); }
void TerrainDb::set_presence_timeout(double seconds) { impl_->store->set_presence_timeout(seconds); }
Status TerrainDb::leave_all_tiles() { return impl_->store->leave_all_tiles(); }

Status TerrainDb::set_meta_value(const std::string& key, const std::string& value) {
  std::string* field = key == "default_soil" ? &impl_->meta.default_soil : key == "source" ? &impl_->meta.source : nullptr;
  if (field == nullptr && detail::to_rows(impl_->meta).count(key) != 0)
    return make_error(ErrorCode::kInvalidArgument, "metadata key '" + key + "' is fixed when the world is created");
  FURROW_TRY(impl_->store->put_meta(key, value));
  if (field != nullptr) *field = value;
  return Status::Ok();
}

Result<std::optional<std::string>> TerrainDb::meta_value(const std::string& key) { return impl_->store->meta_value(key); }

Status TerrainDb::set_complete(bool complete) {
  FURROW_TRY(impl_->store->put_meta("complete", std::int64_t{complete ? 1 : 0}));
  impl_->meta.complete = complete;
  return Status::Ok();
}

Result<TileCounts> TerrainDb::count_tiles(Layer layer, std::optional<std::uint32_t> level) {
  return impl_->store->count_tiles(layer, level);
}

Result<std::vector<TerrainDb::LayerSummary>> TerrainDb::layers() { return impl_->store->layers(); }

Status TerrainDb::for_each_tile(Layer layer, std::optional<std::uint32_t> level,
                                const std::function<Status(const TileInfo&)>& visit) {
  return impl_->store->for_each_tile(layer, level, visit);
}

Status TerrainDb::check_structure() { return impl_->store->check_structure(); }

std::uint64_t TerrainDb::file_bytes() const { return impl_->store->stored_bytes(); }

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

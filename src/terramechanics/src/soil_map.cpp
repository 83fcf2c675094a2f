#include "furrow/terramechanics/soil_map.h"

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>

namespace furrow::terra {
namespace {

std::string_view trim(std::string_view s) {
  while (!s.empty() && std::isspace(static_cast<unsigned char>(s.front()))) s.remove_prefix(1);
  while (!s.empty() && std::isspace(static_cast<unsigned char>(s.back()))) s.remove_suffix(1);
  return s;
}

std::vector<std::string_view> split(std::string_view s, char sep) {
  std::vector<std::string_view> out;
  for (std::size_t at = 0;;) {
    const std::size_t k = s.find(sep, at);
    out.push_back(s.substr(at, k == std::string_view::npos ? std::string_view::npos : k - at));
    if (k == std::string_view::npos) return out;
    at = k + 1;
  }
}

}  // namespace

std::optional<SoilParams> find_soil(std::string_view name) {
  if (auto s = seed_soil(name)) return s;
  if (auto s = wong_soil(name)) return s;
  // "SOIL@DEPTH": the soil as a layer DEPTH metres deep over a firm base.
  const auto at = name.rfind('@');
  if (at == std::string_view::npos || at == 0) return std::nullopt;
  auto base = find_soil(name.substr(0, at));
  if (!base || name.substr(0, at).find('@') != std::string_view::npos) return std::nullopt;
  const std::string_view digits = name.substr(at + 1);
  double depth = 0;
  const auto r = std::from_chars(digits.data(), digits.data() + digits.size(), depth);
  if (r.ec != std::errc{} || r.ptr != digits.data() + digits.size() || !(depth > 0) || !(depth <= 100)) return std::nullopt;
  base->name = std::string(name);
  base->layer_depth_m = depth;
  return base;
}

Result<SoilParams> parse_soil(std::string_view name) {
  if (auto s = find_soil(name)) return *s;
  std::string quoted = "'";  // appended: GCC 12 warns falsely (restrict) on "'" + std::string(...)
  quoted.append(name).append("'");
  const auto at = name.rfind('@');
  if (at != std::string_view::npos && at > 0 && name.substr(0, at).find('@') == std::string_view::npos && find_soil(name.substr(0, at)))
    return make_error(ErrorCode::kInvalidArgument, "soil " + quoted + ": the layer's depth after '@' must be a number of metres in (0, 100]");
  return make_error(ErrorCode::kInvalidArgument, "unknown soil " + quoted + " (grass, mud, sand, snow, a row of Wong's table, or one of them as SOIL@DEPTH)");
}

bool SoilRule::Condition::holds(double height_m, double s) const {
  const double v = slope ? s : height_m;
  if (greater) return or_equal ? v >= value : v > value;
  return or_equal ? v <= value : v < value;
}

Result<SoilRule> SoilRule::parse(std::string_view text) {
  SoilRule rule;
  auto bad = [](std::string_view clause, const std::string& why) -> Error {
    std::string m = "soil rule clause '";  // appended piecewise: g++ 12 warns falsely (-Wrestrict) on chained +
    m.append(clause).append("': ").append(why);
    return make_error(ErrorCode::kInvalidArgument, m);
  };
  if (trim(text).empty()) return make_error(ErrorCode::kInvalidArgument, "soil rule is empty");
  for (std::string_view raw : split(text, ',')) {
    const std::string_view clause = trim(raw);
    if (clause.empty()) return bad(raw, "empty clause");
    Clause c;
    const std::size_t colon = clause.find(':');
    c.soil = std::string(trim(clause.substr(0, colon)));
    if (auto known = parse_soil(c.soil); !known) return bad(clause, known.error().message);
    if (colon != std::string_view::npos) {
      for (std::string_view rc : split(clause.substr(colon + 1), '&')) {
        std::string_view cond = trim(rc);
        Condition k;
        if (cond.rfind("height", 0) == 0) cond.remove_prefix(6);
        else if (cond.rfind("slope", 0) == 0) k.slope = true, cond.remove_prefix(5);
        else return bad(clause, "a condition is height<V, height>V, slope<V or slope>V");
        cond = trim(cond);
        if (cond.empty() || (cond[0] != '<' && cond[0] != '>')) return bad(clause, "expected < or > after the variable");
        k.greater = cond[0] == '>';
        cond.remove_prefix(1);
        if (!cond.empty() && cond[0] == '=') k.or_equal = true, cond.remove_prefix(1);
        cond = trim(cond);
        const auto [end, ec] = std::from_chars(cond.data(), cond.data() + cond.size(), k.value);
        if (ec != std::errc() || end != cond.data() + cond.size() || !std::isfinite(k.value)) {
          if (cond.empty()) return bad(clause, "a number must follow the comparison");
          std::string why(1, '\'');
          why.append(cond).append("' is not a finite number");
          return bad(clause, why);
        }
        c.conditions.push_back(k);
      }
    }
    rule.clauses.push_back(std::move(c));
  }
  return rule;
}

const std::string* SoilRule::soil_for(double height_m, double slope) const {
  for (const Clause& c : clauses)
    if (std::all_of(c.conditions.begin(), c.conditions.end(), [&](const Condition& k) { return k.holds(height_m, slope); })) return &c.soil;
  return nullptr;
}

tdb::SoilTile soil_tile_from_rule(const SoilRule& rule, const tdb::HeightTile& h, double spacing_x, double spacing_y,
                                  const std::string& default_soil) {
  tdb::SoilTile t;
  t.cells_x = h.width - 1;
  t.cells_y = h.height - 1;
  std::map<std::string, std::uint8_t> index;
  auto id_of = [&](const std::string& name) {
    auto [it, fresh] = index.emplace(name, static_cast<std::uint8_t>(t.palette.size()));
    if (fresh) t.palette.push_back(name);
    return it->second;
  };
  t.ids.resize(std::size_t{t.cells_x} * t.cells_y);
  for (std::uint32_t j = 0; j < t.cells_y; ++j)
    for (std::uint32_t i = 0; i < t.cells_x; ++i) {
      const double z00 = h.height_m(i, j), z10 = h.height_m(i + 1, j), z01 = h.height_m(i, j + 1), z11 = h.height_m(i + 1, j + 1);
      // The cell's two triangles (split south-west to north-east); the steeper one's slope: the
      // lower one's gradient is ((z10 - z00) / sx, (z11 - z10) / sy), the upper's
      // ((z11 - z01) / sx, (z01 - z00) / sy).
      const double s1 = std::hypot((z10 - z00) / spacing_x, (z11 - z10) / spacing_y),
                   s2 = std::hypot((z11 - z01) / spacing_x, (z01 - z00) / spacing_y);
      const std::string* soil = rule.soil_for(0.25 * (z00 + z10 + z01 + z11), std::max(s1, s2));
      t.ids[std::size_t{j} * t.cells_x + i] = id_of(soil ? *soil : default_soil);
    }
  if (t.palette.size() == 1) t.ids.clear();
  return t;
}

tdb::SoilTile uniform_soil_tile(std::uint32_t cx, std::uint32_t cy, const std::string& soil) {
  tdb::SoilTile t;
  t.cells_x = cx;
  t.cells_y = cy;
  t.palette = {soil};
  return t;
}

namespace {

void count_cells(const tdb::SoilTile& t, std::map<std::string, std::uint64_t>& cells) {
  if (t.ids.empty()) {
    if (!t.palette.empty()) cells[t.palette.front()] += std::uint64_t{t.cells_x} * t.cells_y;
    return;
  }
  std::vector<std::uint64_t> per_id(t.palette.size());
  for (std::uint8_t id : t.ids) ++per_id[id];
  for (std::size_t k = 0; k < per_id.size(); ++k)
    if (per_id[k] != 0) cells[t.palette[k]] += per_id[k];
}

}  // namespace

Result<SoilWriteReport> write_soil_from_rule(tdb::TerrainDb& db, const SoilRule& rule,
                                             const std::function<void(std::uint64_t, std::uint64_t)>& progress) {
  const tdb::WorldMeta meta = db.meta();
  if (!find_soil(meta.default_soil))
    return make_error(ErrorCode::kInvalidArgument, "the world's default soil '" + meta.default_soil + "' is unknown");
  const tdb::LevelGrid g = db.grid(0);
  // Every height tile is read once before anything is written: rows are transactions (progress,
  // bounded memory), and a damaged tile found halfway left the rows before it rewritten and the
  // rest not, a soil map of two rules.
  for (std::uint32_t ty = 0; ty < g.tiles_y; ++ty) {
    for (std::uint32_t tx = 0; tx < g.tiles_x; ++tx)
      if (auto h = db.read_height({0, tx, ty}); !h) return make_error(h.error().code, h.error().message + ": no soil written");
    if (progress) progress(ty + 1, 2 * std::uint64_t{g.tiles_y});
  }
  SoilWriteReport report;
  for (std::uint32_t ty = 0; ty < g.tiles_y; ++ty) {
    std::vector<tdb::TileWrite> writes;
    for (std::uint32_t tx = 0; tx < g.tiles_x; ++tx) {
      const tdb::TileId id{0, tx, ty};
      auto h = db.read_height(id);
      if (!h) return std::move(h).error();
      if (h->width < 2 || h->height < 2) continue;  // a one-sample edge tile: no cells
      const tdb::SoilTile t = soil_tile_from_rule(rule, *h, meta.spacing_x_m, meta.spacing_y_m, meta.default_soil);
      auto blob = tdb::encode_soil_tile(t);
      if (!blob) return std::move(blob).error();
      count_cells(t, report.cells_by_soil);
      writes.push_back({tdb::Layer::kSoil, id, tdb::TileKind::kTerrain, 0, 0, std::move(*blob), {}});
    }
    if (auto st = db.write_tiles(writes); !st) return std::move(st).error();
    report.tiles_written += writes.size();
    if (progress) progress(g.tiles_y + ty + 1, 2 * std::uint64_t{g.tiles_y});
  }
  return report;
}

Result<SoilWriteReport> write_uniform_soil(tdb::TerrainDb& db, tdb::TileId id, const std::string& soil) {
  if (!find_soil(soil)) return make_error(ErrorCode::kInvalidArgument, "unknown soil '" + soil + "'");
  const tdb::LevelGrid g = db.grid(0);
  if (id.level != 0 || !g.contains(id)) return make_error(ErrorCode::kInvalidArgument, "tile " + id.to_string() + " is not a level-0 tile of this world");
  const std::uint32_t cx = g.tile_width(id.x) - 1, cy = g.tile_height(id.y) - 1;
  if (cx == 0 || cy == 0) return make_error(ErrorCode::kInvalidArgument, "tile " + id.to_string() + " has no cells");
  const tdb::SoilTile t = uniform_soil_tile(cx, cy, soil);
  auto blob = tdb::encode_soil_tile(t);
  if (!blob) return std::move(blob).error();
  const tdb::TileWrite w{tdb::Layer::kSoil, id, tdb::TileKind::kTerrain, 0, 0, std::move(*blob), {}};
  if (auto st = db.write_tiles({&w, 1}); !st) return std::move(st).error();
  SoilWriteReport report;
  report.tiles_written = 1;
  count_cells(t, report.cells_by_soil);
  return report;
}

Result<SoilMap> SoilMap::open(tdb::TerrainDb& db, std::size_t cached_tiles) {
  SoilMap m;
  m.db_ = &db;
  m.meta_ = db.meta();
  m.capacity_ = std::max<std::size_t>(1, cached_tiles);
  m.default_name_ = db.meta().default_soil;
  if (auto s = m.resolve(m.default_name_); !s)
    return make_error(ErrorCode::kInvalidArgument, "the world's default soil '" + m.default_name_ + "' is unknown");
  return m;
}

Result<SoilMap> SoilMap::over(const tdb::WorldMeta& meta, SoilTileSource source) {
  SoilMap m;
  m.meta_ = meta;
  m.source_ = std::move(source);
  m.default_name_ = meta.default_soil;
  if (auto s = m.resolve(m.default_name_); !s)
    return make_error(ErrorCode::kInvalidArgument, "the world's default soil '" + m.default_name_ + "' is unknown");
  return m;
}

Result<const SoilParams*> SoilMap::resolve(const std::string& name) {
  auto it = soils_.find(name);
  if (it == soils_.end()) {
    auto s = find_soil(name);
    if (!s) return make_error(ErrorCode::kInvalidArgument, "unknown soil '" + name + "'");
    it = soils_.emplace(name, *s).first;
  }
  return &it->second;
}

Result<SoilMap::Cached*> SoilMap::tile(tdb::TileId id) {
  if (source_) {
    // The source keeps the tiles; only the palette is resolved here (and again for each tile).
    auto t = source_(id);
    if (!t) return std::move(t).error();
    // The palette is resolved on every call (a few map lookups): a tile edited and reloaded
    // may sit at the address an older one had.
    from_source_.id = id;
    from_source_.view = *t;
    from_source_.palette.clear();
    if (*t) {
      for (const auto& name : (*t)->palette) {
        auto s = resolve(name);
        if (!s) {
          from_source_.view = nullptr;
          return make_error(ErrorCode::kInvalidArgument, "soil tile " + id.to_string() + ": " + s.error().message);
        }
        from_source_.palette.push_back(*s);
      }
    }
    return &from_source_;
  }
  for (auto it = lru_.begin(); it != lru_.end(); ++it)
    if (it->id == id) {
      lru_.splice(lru_.begin(), lru_, it);
      return &lru_.front();
    }
  Cached c;
  c.id = id;
  auto blob = db_->read_blob(tdb::Layer::kSoil, id);
  if (blob) {
    auto t = tdb::decode_soil_tile(*blob);
    if (!t) return make_error(t.error().code, "soil tile " + id.to_string() + ": " + t.error().message);
    const tdb::LevelGrid g = tdb::level_grid(meta_, 0);
    if (t->cells_x != g.tile_width(id.x) - 1 || t->cells_y != g.tile_height(id.y) - 1)
      return make_error(ErrorCode::kCorrupt, "soil tile " + id.to_string() + " does not match its height tile's cells");
    for (const auto& name : t->palette) {
      auto s = resolve(name);
      if (!s) return make_error(ErrorCode::kInvalidArgument, "soil tile " + id.to_string() + ": " + s.error().message);
      c.palette.push_back(*s);
    }
    c.tile = std::move(*t);
  } else if (blob.error().code != ErrorCode::kNotFound) {
    return std::move(blob).error();
  }
  lru_.push_front(std::move(c));
  if (lru_.size() > capacity_) lru_.pop_back();
  return &lru_.front();
}

Result<const SoilParams*> SoilMap::at(double x, double y) {
  const tdb::TileAtPoint at = tdb::tile_at(meta_, 0, x, y);
  if (!(at.i >= 0 && at.j >= 0 && at.i < std::int64_t{meta_.width} - 1 && at.j < std::int64_t{meta_.height} - 1)) return &default_soil();
  const auto i = static_cast<std::uint32_t>(at.i), j = static_cast<std::uint32_t>(at.j);
  const tdb::TileId id = at.id;
  auto c = tile(id);
  if (!c) return std::move(c).error();
  const tdb::SoilTile* t = (*c)->get();
  if (!t) return &default_soil();
  const std::uint32_t ci2 = i % meta_.tile_size, cj2 = j % meta_.tile_size;
  // A tile from a source was not necessarily decoded here (an edit in the pager): check it.
  if (ci2 >= t->cells_x || cj2 >= t->cells_y || (!t->ids.empty() && t->ids.size() != std::size_t{t->cells_x} * t->cells_y))
    return make_error(ErrorCode::kCorrupt, "soil tile " + id.to_string() + " does not match its height tile's cells");
  const std::uint8_t k = t->id_at(ci2, cj2);
  if (k >= (*c)->palette.size()) return make_error(ErrorCode::kCorrupt, "soil tile " + id.to_string() + " has an id beyond its palette");
  return (*c)->palette[k];
}

}  // namespace furrow::terra

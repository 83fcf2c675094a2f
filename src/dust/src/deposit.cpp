#include "furrow/dust/deposit.h"

#include <algorithm>
#include <cmath>
#include <cstring>

#include "furrow/terrain_db/database.h"

namespace furrow::dust {
namespace {

constexpr int kFillSamples = 8;  // per side of a cell, for its fill level

Error corrupt_deposit(const std::string& m) { return make_error(ErrorCode::kCorrupt, "dust tile: " + m); }

}  // namespace

namespace {

class DustLoader final : public stream::LayerLoader {
 public:
  tdb::Layer layer() const override { return tdb::Layer::kDust; }
  const char* name() const override { return "dust"; }
  Follow follow() const override { return Follow::kVehicles; }
  std::uint64_t expected_bytes(const tdb::WorldMeta& meta) const override {
    return std::uint64_t{meta.tile_size} * meta.tile_size * 4 + sizeof(DustContent);
  }
  Result<std::shared_ptr<const stream::LayerContent>> decode(tdb::TileId id, std::span<const std::uint8_t> blob, bool present,
                                                             const tdb::WorldMeta& meta) const override {
    const tdb::LevelGrid g = tdb::level_grid(meta, 0);
    if (id.level != 0 || !g.contains(id)) return corrupt_deposit("tile " + id.to_string() + " is not a level-0 tile of the world");
    auto c = std::make_shared<DustContent>();
    if (!present) {
      c->tile.cells_x = g.tile_width(id.x) - 1;
      c->tile.cells_y = g.tile_height(id.y) - 1;
      c->tile.grams_m2.assign(std::size_t{c->tile.cells_x} * c->tile.cells_y, 0.0f);
      return std::shared_ptr<const stream::LayerContent>(std::move(c));
    }
    auto t = decode_dust_tile(blob);
    if (!t) return make_error(ErrorCode::kCorrupt, "dust tile " + id.to_string() + ": " + t.error().message);
    if (t->cells_x != g.tile_width(id.x) - 1 || t->cells_y != g.tile_height(id.y) - 1)
      return corrupt_deposit(id.to_string() + " does not match its height tile's cells");
    c->tile = std::move(*t);
    return std::shared_ptr<const stream::LayerContent>(std::move(c));
  }
  Result<tdb::TileWrite> encode(tdb::TileId id, const stream::LayerContent& content, const tdb::WorldMeta&) const override {
    auto blob = encode_dust_tile(static_cast<const DustContent&>(content).tile);
    if (!blob) return std::move(blob).error();
    tdb::TileWrite w;
    w.layer = tdb::Layer::kDust;
    w.id = id;
    w.blob = std::move(*blob);
    return w;
  }
};

// The level-0 tile and cell of a point, or false outside the world.
struct CellAt {
  tdb::TileId id;
  std::uint32_t i = 0, j = 0, cells_x = 0;
};
bool cell_at(const tdb::WorldMeta& meta, double x, double y, CellAt& out) {
  const tdb::LevelGrid g = tdb::level_grid(meta, 0);
  const tdb::TileAtPoint at = tdb::tile_at(meta, 0, x, y);
  if (!at.inside) return false;
  out.id = at.id;
  out.cells_x = g.tile_width(out.id.x) - 1;
  const std::uint32_t cells_y = g.tile_height(out.id.y) - 1;
  if (out.cells_x == 0 || cells_y == 0) return false;
  out.i = static_cast<std::uint32_t>(std::min<std::int64_t>(out.cells_x - 1, at.i - std::int64_t{g.tile_first(out.id.x)}));
  out.j = static_cast<std::uint32_t>(std::min<std::int64_t>(cells_y - 1, at.j - std::int64_t{g.tile_first(out.id.y)}));
  return true;
}

// The fill level of a cell from the tracks' displacement sampled over it.
double cell_fill(const tdb::WorldMeta& meta, const CellAt& c, double thickness, const std::function<double(double, double)>& displacement) {
  if (!(thickness > 0)) return 0;
  if (!displacement) return thickness;
  const double x0 = c.id.x * meta.tile_size * meta.spacing_x_m + c.i * meta.spacing_x_m;
  const double y0 = c.id.y * meta.tile_size * meta.spacing_y_m + c.j * meta.spacing_y_m;
  double d[kFillSamples * kFillSamples];
  for (int b = 0; b < kFillSamples; ++b)
    for (int a = 0; a < kFillSamples; ++a)
      d[b * kFillSamples + a] = displacement(x0 + (a + 0.5) / kFillSamples * meta.spacing_x_m, y0 + (b + 0.5) / kFillSamples * meta.spacing_y_m);
  return fill_level_m(d, thickness);
}

}  // namespace

std::unique_ptr<stream::LayerLoader> make_dust_loader() { return std::make_unique<DustLoader>(); }

double fill_level_m(std::span<const double> displacement, double h) {
  if (displacement.empty() || !(h > 0)) return displacement.empty() ? h : std::numeric_limits<double>::lowest();
  std::vector<double> d(displacement.begin(), displacement.end());
  std::sort(d.begin(), d.end());
  const double n = static_cast<double>(d.size());
  double sum = 0;
  // With the m lowest points under the level: m L - sum = h n.
  for (std::size_t m = 1; m <= d.size(); ++m) {
    sum += d[m - 1];
    const double level = (h * n + sum) / static_cast<double>(m);
    if (m == d.size() || level <= d[m]) return level;
  }
  return d.back() + h;
}

DepositLayer::DepositLayer(stream::Pager& pager, std::function<double(double, double)> displacement)
    : pager_(pager), displacement_(std::move(displacement)), meta_(pager.meta()) {}

void DepositLayer::add(double x, double y, double grams, double density) {
  if (!(grams > 0)) return;
  grams_added_ += grams;
  CellAt c;
  if (!cell_at(meta_, x, y, c)) {
    grams_dropped_ += grams;
    return;
  }
  Pending& p = pending_[c.id];
  if (p.cells.empty()) p.density_kg_m3 = density;
  p.cells[std::uint64_t{c.j} * c.cells_x + c.i] += grams;
}

// Merges the mass held from the applies so far into the resident tile, each apply's in order, as
// those applies would have had the tile been here.
Status DepositLayer::merge_held(tdb::TileId id, const DustContent& resident, Pending& p) {
  const double area = meta_.spacing_x_m * meta_.spacing_y_m;
  auto next = std::make_shared<DustContent>();
  next->tile = resident.tile;
  const bool clean = std::all_of(next->tile.grams_m2.begin(), next->tile.grams_m2.end(), [](float v) { return v == 0; });
  if (clean && dust_density_ok(p.density_kg_m3)) next->tile.density_kg_m3 = p.density_kg_m3;
  auto merge = [&](const Cells& cells) {
    for (const auto& [cell, grams] : cells) {
      if (cell >= next->tile.grams_m2.size()) continue;
      next->tile.grams_m2[cell] = static_cast<float>(static_cast<double>(next->tile.grams_m2[cell]) + grams / area);
      grams_applied_ += grams;
    }
  };
  for (const Cells& cells : p.held) merge(cells);
  FURROW_TRY(pager_.edit(tdb::Layer::kDust, id, std::move(next)));
  ++tiles_edited_;
  p.held.clear();
  return Status::Ok();
}

Status DepositLayer::apply() {
  for (auto it = pending_.begin(); it != pending_.end();) {
    const tdb::TileId id = it->first;
    const stream::TileState s = pager_.state(tdb::Layer::kDust, id);
    if (s == stream::TileState::kFailed)
      return make_error(ErrorCode::kCorrupt, "dust tile " + id.to_string() + " is damaged (furrow db verify names it)");
    Pending& p = it->second;
    const auto* resident = static_cast<const DustContent*>(pager_.find(tdb::Layer::kDust, id));
    // This apply's mass, merged on its own: now, or once the tile is here.
    if (!p.cells.empty()) p.held.push_back(std::move(p.cells));
    p.cells.clear();
    if (!resident) {
      if (p.held.size() > kMaxHeld) {
        for (const auto& [cell, grams] : p.held[0]) p.held[1][cell] += grams;
        p.held.erase(p.held.begin());
      }
      ++it;
      continue;
    }
    FURROW_TRY(merge_held(id, *resident, p));
    it = pending_.erase(it);
  }
  return Status::Ok();
}

void DepositLayer::requests(std::vector<stream::LayerRequest>& out) const {
  for (const auto& [id, p] : pending_) out.push_back({tdb::Layer::kDust, id, 1e5});
}

double DepositLayer::cell_thickness_m(tdb::TileId id, std::uint32_t i, std::uint32_t j) {
  double h = 0;
  const auto* resident = static_cast<const DustContent*>(pager_.find(tdb::Layer::kDust, id));
  auto p = pending_.find(id);
  if (resident && p != pending_.end() && !p->second.held.empty()) {
    // The tile arrived since mass was held for it: merged now, so that what a wheel sees is what
    // it would see had the tile been resident at every apply (a failure is apply's to report).
    if (merge_held(id, *resident, p->second)) resident = static_cast<const DustContent*>(pager_.find(tdb::Layer::kDust, id));
  }
  double density = 1400;
  std::uint32_t cells_x = tdb::level_grid(meta_, 0).tile_width(id.x) - 1;
  if (resident && i < resident->tile.cells_x && j < resident->tile.cells_y) {
    h = resident->tile.thickness_m(i, j);
    density = resident->tile.density_kg_m3;
  }
  if (p != pending_.end()) {
    const std::uint64_t key = std::uint64_t{j} * cells_x + i;
    const double rho = resident ? density : p->second.density_kg_m3;
    auto add = [&](const Cells& cells) {
      if (auto c = cells.find(key); c != cells.end()) h += c->second / (meta_.spacing_x_m * meta_.spacing_y_m) * 1e-3 / rho;
    };
    for (const Cells& held : p->second.held) add(held);  // not resident: every apply's held mass
    add(p->second.cells);
  }
  return h;
}

double DepositLayer::raise_m(double x, double y, double tracks_m) {
  CellAt c;
  if (!cell_at(meta_, x, y, c)) return 0;
  const double h = cell_thickness_m(c.id, c.i, c.j);
  if (!(h > 0)) return 0;
  Fill& f = fills_[{c.id, std::uint64_t{c.j} * c.cells_x + c.i}];
  if (f.thickness_m != h) {
    f.thickness_m = h;
    f.level_m = cell_fill(meta_, c, h, displacement_);
  }
  if (fills_.size() > 200000) fills_.clear();  // a cache, bounded
  return std::max(0.0, f.level_m - tracks_m);
}

Result<double> StoredDeposit::raise_m(double x, double y, double tracks_m, const std::function<double(double, double)>& displacement) {
  CellAt c;
  if (!cell_at(db_.meta(), x, y, c)) return 0.0;
  auto it = cache_.find(c.id);
  if (it == cache_.end()) {
    auto blob = db_.read_blob(tdb::Layer::kDust, c.id);
    std::optional<DustTile> tile;
    if (blob) {
      auto t = decode_dust_tile(*blob);
      if (!t) return make_error(ErrorCode::kCorrupt, "dust tile " + c.id.to_string() + ": " + t.error().message);
      tile = std::move(*t);
    } else if (blob.error().code != ErrorCode::kNotFound) {
      return blob.error();
    }
    it = cache_.emplace(c.id, std::move(tile)).first;
  }
  if (!it->second || c.i >= it->second->cells_x || c.j >= it->second->cells_y) return 0.0;
  const double h = it->second->thickness_m(c.i, c.j);
  if (!(h > 0)) return 0.0;
  // The stored deposit does not change under a reader: a cell's level is found once (an export
  // asks for it at every sample the cell touches).
  const auto key = std::make_pair(c.id, std::uint64_t{c.j} * c.cells_x + c.i);
  auto level = levels_.find(key);
  if (level == levels_.end()) level = levels_.emplace(key, cell_fill(db_.meta(), c, h, displacement)).first;
  return std::max(0.0, level->second - tracks_m);
}

Result<std::vector<tdb::TileId>> StoredDeposit::tiles() {
  std::vector<tdb::TileId> ids;
  auto st = db_.for_each_tile(tdb::Layer::kDust, 0u, [&](const tdb::TileInfo& t) {
    ids.push_back(t.id);
    return Status::Ok();
  });
  if (!st) return st.error();
  return ids;
}

}  // namespace furrow::dust

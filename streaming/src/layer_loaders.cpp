#include "furrow/streaming/layer_loaders.h"

#include <cmath>

namespace furrow::stream {
namespace {

Error corrupt(TileId id, const char* layer, const std::string& m) {
  return make_error(ErrorCode::kCorrupt, std::string(layer) + " tile " + id.to_string() + ": " + m);
}

class SoilLoader final : public LayerLoader {
 public:
  tdb::Layer layer() const override { return tdb::Layer::kSoil; }
  const char* name() const override { return "soil"; }
  Follow follow() const override { return Follow::kVehicles; }
  std::uint64_t expected_bytes(const tdb::WorldMeta& meta) const override {
    return std::uint64_t{meta.tile_size} * meta.tile_size + sizeof(SoilContent);
  }
  Result<std::shared_ptr<const LayerContent>> decode(TileId id, std::span<const std::uint8_t> blob, bool present,
                                                     const tdb::WorldMeta& meta) const override {
    const tdb::LevelGrid g = tdb::level_grid(meta, 0);
    if (id.level != 0 || !g.contains(id)) return corrupt(id, "soil", "soil tiles belong to level 0 of the world");
    auto c = std::make_shared<SoilContent>();
    if (!present) {
      c->tile.cells_x = g.tile_width(id.x) - 1;
      c->tile.cells_y = g.tile_height(id.y) - 1;
      c->tile.palette = {meta.default_soil};
      return std::shared_ptr<const LayerContent>(std::move(c));
    }
    auto t = tdb::decode_soil_tile(blob);
    if (!t) return corrupt(id, "soil", t.error().message);
    if (t->cells_x != g.tile_width(id.x) - 1 || t->cells_y != g.tile_height(id.y) - 1)
      return corrupt(id, "soil", "does not match its height tile's cells");
    c->tile = std::move(*t);
    return std::shared_ptr<const LayerContent>(std::move(c));
  }
  Result<tdb::TileWrite> encode(TileId id, const LayerContent& content, const tdb::WorldMeta&) const override {
    auto blob = tdb::encode_soil_tile(static_cast<const SoilContent&>(content).tile);
    if (!blob) return std::move(blob).error();
    tdb::TileWrite w;
    w.layer = tdb::Layer::kSoil;
    w.id = id;
    w.blob = std::move(*blob);
    return w;
  }
};

class ReliefLoader final : public LayerLoader {
 public:
  tdb::Layer layer() const override { return tdb::Layer::kRelief; }
  const char* name() const override { return "relief"; }
  Follow follow() const override { return Follow::kHeights; }
  std::uint64_t expected_bytes(const tdb::WorldMeta&) const override { return kEmptyBytes; }  // most tiles have none
  Result<std::shared_ptr<const LayerContent>> decode(TileId id, std::span<const std::uint8_t> blob, bool present,
                                                     const tdb::WorldMeta& meta) const override {
    if (!present) return std::shared_ptr<const LayerContent>{};
    auto t = tdb::decode_relief_tile(blob);
    if (!t) return corrupt(id, "relief", t.error().message);
    if (id.level < meta.levels) {
      const tdb::LevelGrid g = tdb::level_grid(meta, id.level);
      if (!g.contains(id) || t->width != g.tile_width(id.x) || t->height != g.tile_height(id.y))
        return corrupt(id, "relief", "does not match its height tile");
    }
    auto c = std::make_shared<ReliefContent>();
    c->tile = std::move(*t);
    return std::shared_ptr<const LayerContent>(std::move(c));
  }
  Result<tdb::TileWrite> encode(TileId id, const LayerContent& content, const tdb::WorldMeta&) const override {
    tdb::TileWrite w;
    w.layer = tdb::Layer::kRelief;
    w.id = id;
    w.blob = tdb::encode_relief_tile(static_cast<const ReliefContent&>(content).tile);
    return w;
  }

 private:
  static constexpr std::uint64_t kEmptyBytes = 64;
};

class ReliefOverlay final : public HeightOverlay {
 public:
  tdb::Layer layer() const override { return tdb::Layer::kRelief; }
  const char* name() const override { return "relief"; }
  std::uint64_t expected_bytes(const tdb::WorldMeta& meta) const override { return loader_.expected_bytes(meta); }  // most tiles have none
  Result<std::shared_ptr<const LayerContent>> apply(TileId id, std::span<const std::uint8_t> blob, bool present, tdb::HeightTile& t,
                                                   const tdb::WorldMeta& meta) const override {
    auto decoded = loader_.decode(id, blob, present, meta);
    if (!decoded || !*decoded) return decoded;
    const tdb::ReliefTile& r = static_cast<const ReliefContent&>(**decoded).tile;
    if (r.width != t.width || r.height != t.height || r.depth_mm.size() != t.q.size())
      return corrupt(id, "relief", "does not match its height tile");
    const double per_mm = 0.001 / t.quantum_m;
    for (std::size_t k = 0; k < t.q.size(); ++k)
      if (r.depth_mm[k] != 0) t.q[k] += static_cast<std::int32_t>(std::lround(r.depth_mm[k] * per_mm));
    return decoded;  // the pager computes the bounds again
  }

 private:
  ReliefLoader loader_;
};

}  // namespace

std::uint64_t SoilContent::bytes() const {
  std::uint64_t b = sizeof(*this) + tile.ids.capacity();
  for (const auto& n : tile.palette) b += n.capacity() + sizeof(n);
  return b;
}
std::uint64_t ReliefContent::bytes() const { return sizeof(*this) + tile.depth_mm.capacity() * sizeof(std::int16_t) + tile.coverage.capacity(); }

std::unique_ptr<LayerLoader> make_soil_loader() { return std::make_unique<SoilLoader>(); }
std::unique_ptr<LayerLoader> make_relief_loader() { return std::make_unique<ReliefLoader>(); }
std::shared_ptr<const HeightOverlay> make_relief_overlay() { return std::make_shared<ReliefOverlay>(); }

const tdb::SoilTile* find_soil(Pager& pager, TileId id) {
  const auto* c = dynamic_cast<const SoilContent*>(pager.find(tdb::Layer::kSoil, id));
  return c ? &c->tile : nullptr;
}
const tdb::ReliefTile* find_relief(Pager& pager, TileId id) {
  const auto* c = dynamic_cast<const ReliefContent*>(pager.find(tdb::Layer::kRelief, id));
  return c ? &c->tile : nullptr;
}
const tdb::ReliefTile* find_relief(const ResidentTile& tile) {
  const auto* c = dynamic_cast<const ReliefContent*>(tile.overlay(tdb::Layer::kRelief));
  return c ? &c->tile : nullptr;
}

}  // namespace furrow::stream

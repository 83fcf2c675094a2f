// The ocean layer's pager loader (ocean_tile.h); the codec is in ocean_tile.cpp, alone, so the
// fuzz build can instrument it.
#include "furrow/ocean/ocean_tile.h"

namespace furrow::ocean {

namespace {
class OceanLoader final : public stream::LayerLoader {
 public:
  tdb::Layer layer() const override { return tdb::Layer::kOcean; }
  const char* name() const override { return "ocean"; }
  std::uint64_t expected_bytes(const tdb::WorldMeta&) const override { return sizeof(OceanContent); }
  Result<std::shared_ptr<const stream::LayerContent>> decode(tdb::TileId id, std::span<const std::uint8_t> blob, bool present,
                                                             const tdb::WorldMeta&) const override {
    if (!present) return std::shared_ptr<const stream::LayerContent>{};
    auto t = decode_ocean_tile(blob);
    if (!t) return make_error(ErrorCode::kCorrupt, "ocean tile " + id.to_string() + ": " + t.error().message);
    auto c = std::make_shared<OceanContent>();
    c->tile = *t;
    return std::shared_ptr<const stream::LayerContent>(std::move(c));
  }
  Result<tdb::TileWrite> encode(tdb::TileId id, const stream::LayerContent& content, const tdb::WorldMeta&) const override {
    auto blob = encode_ocean_tile(static_cast<const OceanContent&>(content).tile);
    if (!blob) return std::move(blob).error();
    tdb::TileWrite w;
    w.layer = tdb::Layer::kOcean;
    w.id = id;
    w.blob = std::move(*blob);
    return w;
  }
};
}  // namespace

std::unique_ptr<stream::LayerLoader> make_ocean_loader() { return std::make_unique<OceanLoader>(); }

}  // namespace furrow::ocean

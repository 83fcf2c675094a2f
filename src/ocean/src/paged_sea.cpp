#include "furrow/ocean/paged_sea.h"

#include <algorithm>
#include <vector>

#include "furrow/ocean/ocean_tile.h"

namespace furrow::ocean {

double mean_depth_m(const tdb::HeightTile& heights, double sea_level) {
  double sum = 0;
  std::uint64_t wet = 0;
  for (std::uint32_t j = 0; j < heights.height; ++j)
    for (std::uint32_t i = 0; i < heights.width; ++i) {
      const double d = sea_level - heights.height_m(i, j);
      if (d > 0) sum += d, ++wet;
    }
  return wet ? std::max(0.5, sum / static_cast<double>(wet)) : 0.5;
}

PagedSea::PagedSea(stream::Pager& pager, std::uint64_t seed, int components)
    : pager_(pager), meta_(pager.meta()), grid_(tdb::level_grid(meta_, 0)), tile_w_(meta_.tile_size * meta_.spacing_x_m),
      tile_h_(meta_.tile_size * meta_.spacing_y_m), sea_(tile_w_, tile_h_, seed, components) {}

bool PagedSea::inside(double x, double y) const {
  return x >= 0 && y >= 0 && x <= (meta_.width - 1) * meta_.spacing_x_m && y <= (meta_.height - 1) * meta_.spacing_y_m;
}

Status PagedSea::around(double x, double y, int radius) {
  const auto t = sea_.tile_of(x, y);
  if (t == centre_ && radius <= radius_) return Status::Ok();
  if (!pager_.pages(tdb::Layer::kOcean)) FURROW_TRY(pager_.add_layer(make_ocean_loader()));
  centre_ = t;
  radius_ = radius;
  std::vector<stream::LayerRequest> layers;
  std::vector<tdb::TileId> ids;
  for (std::int64_t dy = -radius; dy <= radius; ++dy)
    for (std::int64_t dx = -radius; dx <= radius; ++dx) {
      const std::int64_t tx = t[0] + dx, ty = t[1] + dy;
      if (tx < 0 || ty < 0 || tx >= grid_.tiles_x || ty >= grid_.tiles_y || sea_.has_tile(tx, ty)) continue;
      const tdb::TileId id{0, static_cast<std::uint32_t>(tx), static_cast<std::uint32_t>(ty)};
      ids.push_back(id);
      layers.push_back({tdb::Layer::kOcean, id, 1e6});
    }
  if (ids.empty()) return Status::Ok();
  const double r = radius;
  stream::RegionRequest region{0, (static_cast<double>(t[0]) - r) * tile_w_, (static_cast<double>(t[1]) - r) * tile_h_,
                               (static_cast<double>(t[0]) + r + 1) * tile_w_, (static_cast<double>(t[1]) + r + 1) * tile_h_, 1e6};
  pager_.update({}, {}, {&region, 1}, layers);
  pager_.drain();
  pager_.update({}, {}, {&region, 1}, layers);  // swaps in what drain finished
  for (const auto& id : ids) {
    if (pager_.state(tdb::Layer::kOcean, id) == stream::TileState::kFailed || pager_.state(id) == stream::TileState::kFailed)
      return make_error(ErrorCode::kCorrupt, "tile " + id.to_string() + " cannot be read: " +
                                                 (pager_.stats().failures.empty() ? std::string("see db verify") : pager_.stats().failures.back()));
    const stream::ResidentTile* heights = pager_.find(id);
    if (!heights) continue;  // not in yet: asked again when the centre moves on
    const auto* content = static_cast<const OceanContent*>(pager_.find(tdb::Layer::kOcean, id));
    if (!content && pager_.state(tdb::Layer::kOcean, id) != stream::TileState::kResident) continue;
    FURROW_TRY(sea_.set_tile(id.x, id.y, content ? &content->tile : nullptr, mean_depth_m(heights->tile, meta_.sea_level_m)));
  }
  return Status::Ok();
}

Result<double> PagedSea::depth(double x, double y) {
  auto h = pager_.height_at(x, y, 0);
  if (!h || h->fallback) {
    // Not resident at level 0 (never loaded, or evicted since): ask for its tile and wait.
    const auto t = sea_.tile_of(x, y);
    stream::RegionRequest region{0, static_cast<double>(t[0]) * tile_w_, static_cast<double>(t[1]) * tile_h_,
                                 (static_cast<double>(t[0]) + 1) * tile_w_, (static_cast<double>(t[1]) + 1) * tile_h_, 1e6};
    pager_.update({}, {}, {&region, 1});
    pager_.drain();
    pager_.update({}, {}, {&region, 1});
    FURROW_TRY(around(x, y, std::max(radius_, 0)));
    h = pager_.height_at(x, y, 0);
    if (!h) return h.error();
    if (h->fallback) return make_error(ErrorCode::kCorrupt, "the heights under " + std::to_string(x) + "," + std::to_string(y) + " cannot be read at level 0");
  }
  return meta_.sea_level_m - h->height_m;
}

}  // namespace furrow::ocean

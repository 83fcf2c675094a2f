#include "furrow/ships/voyage.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>

#include "furrow/ocean/sea_map.h"

namespace furrow::ships {
namespace {

Error invalid(const std::string& m) { return make_error(ErrorCode::kInvalidArgument, m); }
std::string metres(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.2f", v);
  return b;
}

// The ocean and height tiles of level 0 around a point, loaded, read into the sea map.
class WorldSea {
 public:
  WorldSea(stream::Pager& pager, std::uint64_t seed, int components)
      : pager_(pager), meta_(pager.meta()), grid_(tdb::level_grid(meta_, 0)),
        tile_w_(meta_.tile_size * meta_.spacing_x_m), tile_h_(meta_.tile_size * meta_.spacing_y_m), sea_(tile_w_, tile_h_, seed, components) {}

  const ocean::SeaMap& sea() const { return sea_; }
  bool inside(double x, double y) const {
    return x >= 0 && y >= 0 && x <= (meta_.width - 1) * meta_.spacing_x_m && y <= (meta_.height - 1) * meta_.spacing_y_m;
  }
  // Loads the 3 x 3 tiles around (x, y) when the ship enters a tile it has not been around.
  Status around(double x, double y) {
    const auto t = sea_.tile_of(x, y);
    if (t == centre_) return Status::Ok();
    centre_ = t;
    std::vector<stream::LayerRequest> layers;
    std::vector<tdb::TileId> ids;
    for (std::int64_t dy = -1; dy <= 1; ++dy)
      for (std::int64_t dx = -1; dx <= 1; ++dx) {
        const std::int64_t tx = t[0] + dx, ty = t[1] + dy;
        if (tx < 0 || ty < 0 || tx >= grid_.tiles_x || ty >= grid_.tiles_y) continue;
        const tdb::TileId id{0, static_cast<std::uint32_t>(tx), static_cast<std::uint32_t>(ty)};
        ids.push_back(id);
        layers.push_back({tdb::Layer::kOcean, id, 1e6});
      }
    stream::RegionRequest region{0, (static_cast<double>(t[0]) - 1) * tile_w_, (static_cast<double>(t[1]) - 1) * tile_h_,
                                 (static_cast<double>(t[0]) + 2) * tile_w_, (static_cast<double>(t[1]) + 2) * tile_h_, 1e6};
    pager_.update({}, {}, {&region, 1}, layers);
    pager_.drain();
    pager_.update({}, {}, {&region, 1}, layers);  // swaps in what drain finished
    for (const auto& id : ids) {
      if (sea_.has_tile(id.x, id.y)) continue;
      if (pager_.state(tdb::Layer::kOcean, id) == stream::TileState::kFailed || pager_.state(id) == stream::TileState::kFailed)
        return make_error(ErrorCode::kCorrupt, "tile " + id.to_string() + " cannot be read: " +
                                                   (pager_.stats().failures.empty() ? std::string("see db verify") : pager_.stats().failures.back()));
      const stream::ResidentTile* heights = pager_.find(id);
      if (!heights) continue;  // not in yet: asked again when the ship moves on
      // The tile's mean depth over its wet samples (at least half a metre).
      double sum = 0;
      std::uint64_t wet = 0;
      for (std::uint32_t j = 0; j < heights->tile.height; ++j)
        for (std::uint32_t i = 0; i < heights->tile.width; ++i) {
          const double d = meta_.sea_level_m - heights->tile.height_m(i, j);
          if (d > 0) sum += d, ++wet;
        }
      const double depth = wet ? std::max(0.5, sum / static_cast<double>(wet)) : 0.5;
      const auto* content = static_cast<const ocean::OceanContent*>(pager_.find(tdb::Layer::kOcean, id));
      if (pager_.state(tdb::Layer::kOcean, id) != stream::TileState::kResident && !content) continue;
      FURROW_TRY(sea_.set_tile(id.x, id.y, content ? &content->tile : nullptr, depth));
    }
    return Status::Ok();
  }
  // Water depth at a point (sea level minus the surface), loading its tile if it must.
  Result<double> depth(double x, double y) {
    auto h = pager_.height_at(x, y, 0);
    if (!h || h->fallback) {
      FURROW_TRY(around(x, y));
      centre_ = {-1000000, -1000000};  // the next move asks again
      h = pager_.height_at(x, y, 0);
      if (!h) return h.error();
    }
    return meta_.sea_level_m - h->height_m;
  }

 private:
  stream::Pager& pager_;
  tdb::WorldMeta meta_;
  tdb::LevelGrid grid_;
  double tile_w_, tile_h_;
  ocean::SeaMap sea_;
  std::array<std::int64_t, 2> centre_{-1000000, -1000000};
};

}  // namespace

const char* to_string(VoyageResult::End e) noexcept {
  switch (e) {
    case VoyageResult::End::kTime: return "time";
    case VoyageResult::End::kGrounded: return "grounded";
    case VoyageResult::End::kWorldEdge: return "world_edge";
    case VoyageResult::End::kCapsized: return "capsized";
  }
  return "?";
}

Result<VoyageResult> sail(stream::Pager& pager, const Hull& hull, const Hydrostatics& eq, const LoadCase& load, const VoyageConfig& c,
                          const std::function<void(const ShipState&)>& on_step) {
  if (!(c.dt_s >= 0.001 && c.dt_s <= 0.1)) return invalid("the physics step must be in [0.001, 0.1] s");
  if (!(c.duration_s > 0 && c.duration_s <= 86400)) return invalid("the duration must be in (0, 86400] s");
  if (!(c.speed_mps >= 0 && c.speed_mps <= 30)) return invalid("the speed must be in [0, 30] m/s");
  if (!(std::isfinite(c.course_deg) && std::abs(c.course_deg) <= 360)) return invalid("the course must be in [-360, 360] degrees");
  if (!pager.pages(tdb::Layer::kOcean)) FURROW_TRY(pager.add_layer(ocean::make_ocean_loader()));
  WorldSea world(pager, c.seed, c.components);
  if (!std::isfinite(c.x_m) || !std::isfinite(c.y_m) || !world.inside(c.x_m, c.y_m))
    return invalid("the start " + metres(c.x_m) + "," + metres(c.y_m) + " lies outside the world");
  const std::uint64_t loaded_before = pager.stats().layer_tiles_loaded;
  FURROW_TRY(world.around(c.x_m, c.y_m));
  auto start_depth = world.depth(c.x_m, c.y_m);
  if (!start_depth) return start_depth.error();
  if (*start_depth <= 0) return invalid("the start lies on land (" + metres(-*start_depth) + " m above the sea)");
  if (*start_depth < eq.draft_m)
    return invalid("the water at the start is " + metres(*start_depth) + " m deep, shallower than the draft " + metres(eq.draft_m) + " m");

  VoyageResult r;
  const auto t0 = world.sea().tile_of(c.x_m, c.y_m);
  if (const auto* s = world.sea().tile(t0[0], t0[1])) r.start_sea = *s;
  r.start_depth_m = *start_depth;
  r.min_depth_m = *start_depth;

  MotionConfig mc;
  mc.dt_s = c.dt_s;
  mc.speed_mps = c.speed_mps;
  mc.course_deg = 90 - c.course_deg;  // compass to counter-clockwise from +x
  mc.x_m = c.x_m;
  mc.y_m = c.y_m;
  mc.panel_m = c.panel_m;
  ShipMotion ship(hull, eq, load, &world.sea(), mc);
  // The keel's points that must stay in water: bow, G and stern, along the hull's axis.
  const double bow = hull.x_max - eq.lcg_m, stern = hull.x_min - eq.lcg_m;
  const auto steps = static_cast<std::uint64_t>(std::llround(c.duration_s / c.dt_s));
  std::vector<double> heave, roll, pitch;
  for (std::uint64_t k = 0; k < steps; ++k) {
    const ShipState& s = ship.state();
    const double yaw = s.yaw_deg * std::numbers::pi / 180;
    const double nx = s.position[0] + s.velocity[0] * c.dt_s, ny = s.position[1] + s.velocity[1] * c.dt_s;
    bool stop = false;
    double least = r.min_depth_m;
    for (double along : {bow, 0.0, stern}) {
      const double px = nx + along * std::cos(yaw), py = ny + along * std::sin(yaw);
      if (!world.inside(px, py)) {
        r.end = VoyageResult::End::kWorldEdge;
        stop = true;
        break;
      }
      auto d = world.depth(px, py);
      if (!d) return d.error();
      least = std::min(least, *d);
      if (*d < eq.draft_m) {
        r.end = VoyageResult::End::kGrounded;
        stop = true;
        break;
      }
    }
    if (stop) break;
    r.min_depth_m = least;  // of where it sails, not of the look-ahead that stopped it
    FURROW_TRY(world.around(nx, ny));
    const double x0 = s.position[0], y0 = s.position[1];
    ship.step();
    r.distance_m += std::hypot(ship.state().position[0] - x0, ship.state().position[1] - y0);
    heave.push_back(ship.state().heave_m), roll.push_back(ship.state().roll_deg), pitch.push_back(ship.state().pitch_deg);
    if (on_step) on_step(ship.state());
    if (ship.state().capsized) {
      r.end = VoyageResult::End::kCapsized;
      break;
    }
  }
  auto stddev = [](const std::vector<double>& v) {
    if (v.empty()) return 0.0;
    double sum = 0, sum2 = 0;
    for (double x : v) sum += x, sum2 += x * x;
    const double n = static_cast<double>(v.size()), mean = sum / n;
    return std::sqrt(std::max(0.0, sum2 / n - mean * mean));
  };
  r.heave_std_m = stddev(heave), r.roll_std_deg = stddev(roll), r.pitch_std_deg = stddev(pitch);
  r.final_state = ship.state();
  r.final_position_m = {ship.state().position[0], ship.state().position[1]};
  r.ocean_tiles_loaded = pager.stats().layer_tiles_loaded - loaded_before;
  r.sea_tiles = world.sea().tiles();
  return r;
}

}  // namespace furrow::ships

#include "furrow/ships/voyage.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>

#include "furrow/ocean/paged_sea.h"
#include "common.h"

namespace furrow::ships {
namespace {

std::string metres(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.2f", v);
  return b;
}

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
  ocean::PagedSea world(pager, c.seed, c.components);
  if (!std::isfinite(c.x_m) || !std::isfinite(c.y_m) || !world.inside(c.x_m, c.y_m))
    return invalid("the start " + metres(c.x_m) + "," + metres(c.y_m) + " lies outside the world");
  const std::uint64_t loaded_before = pager.stats().layer_tiles_loaded;
  FURROW_TRY(world.around(c.x_m, c.y_m, 1));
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
  mc.wave_grid_m = c.wave_grid_m;
  ShipMotion ship(hull, eq, load, &world.sea(), mc);
  // The keel's points that must stay in water: bow, G and stern, along the hull's axis.
  const double bow = hull.x_max - eq.lcg_m, stern = hull.x_min - eq.lcg_m;
  const auto steps = static_cast<std::uint64_t>(std::llround(c.duration_s / c.dt_s));
  struct Moments {  // running mean and variance (Welford): memory does not grow with the voyage
    double n = 0, mean = 0, m2 = 0;
    void add(double v) {
      n += 1;
      const double d = v - mean;
      mean += d / n;
      m2 += d * (v - mean);
    }
    double stddev() const { return n > 0 ? std::sqrt(std::max(0.0, m2 / n)) : 0.0; }
  } heave, roll, pitch;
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
    FURROW_TRY(world.around(nx, ny, 1));
    const double x0 = s.position[0], y0 = s.position[1];
    ship.step();
    r.distance_m += std::hypot(ship.state().position[0] - x0, ship.state().position[1] - y0);
    const ShipState& now = ship.state();
    if (!std::isfinite(now.position[0] + now.position[1] + now.position[2] + now.roll_deg + now.pitch_deg)) {
      r.end = VoyageResult::End::kCapsized;  // the motion diverged: the ship is lost
      break;
    }
    heave.add(now.heave_m), roll.add(now.roll_deg), pitch.add(now.pitch_deg);
    if (on_step) on_step(now);
    if (now.capsized) {
      r.end = VoyageResult::End::kCapsized;
      break;
    }
  }
  r.heave_std_m = heave.stddev(), r.roll_std_deg = roll.stddev(), r.pitch_std_deg = pitch.stddev();
  r.final_state = ship.state();
  r.final_position_m = {ship.state().position[0], ship.state().position[1]};
  r.ocean_tiles_loaded = pager.stats().layer_tiles_loaded - loaded_before;
  r.sea_tiles = world.sea().tiles();
  return r;
}

}  // namespace furrow::ships

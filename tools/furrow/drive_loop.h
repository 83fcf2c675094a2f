#pragma once
// The default loop `furrow drive --route loop` drives and `furrow fly --path trail` flies beside:
// a circle about the world's centre of 0.3 of its extent (less for each further vehicle), moved
// and shrunk until it keeps to land (0.5 m above the sea at 72 points); where no such circle
// exists, the first, with the number of its points in water.

#include <algorithm>
#include <cmath>
#include <functional>
#include <numbers>

namespace furrow::cli {

struct DriveLoop {
  double centre_x_m = 0, centre_y_m = 0, radius_m = 0;
  int water_points = 0;
};

inline DriveLoop default_loop(double ex, double ey, unsigned vehicle, const std::function<bool(double, double)>& land) {
  const double r0 = std::min(ex, ey) * (0.3 - 0.04 * vehicle);
  auto wet = [&](double cx, double cy, double r) {
    int n = 0;
    for (int i = 0; i < 72; ++i) n += !land(cx + r * std::cos(2 * std::numbers::pi * i / 72), cy + r * std::sin(2 * std::numbers::pi * i / 72));
    return n;
  };
  DriveLoop loop{ex / 2, ey / 2, r0, 0};
  loop.water_points = wet(loop.centre_x_m, loop.centre_y_m, r0);
  for (double scale : {1.0, 0.8, 0.6, 0.45, 0.3}) {
    for (double fy : {0.5, 0.35, 0.65, 0.25, 0.75})
      for (double fx : {0.5, 0.35, 0.65, 0.25, 0.75}) {
        const double cx = ex * fx, cy = ey * fy, rr = r0 * scale;
        if (loop.water_points == 0 || cx - rr < 0 || cy - rr < 0 || cx + rr > ex || cy + rr > ey) continue;
        if (wet(cx, cy, rr) == 0) loop = {cx, cy, rr, 0};
      }
    if (loop.water_points == 0) break;
  }
  return loop;
}

}  // namespace furrow::cli

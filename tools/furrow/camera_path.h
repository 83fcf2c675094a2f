#pragma once
// Camera paths for flythroughs: orbit, straight, low pass, high pass, trail, ruts (beside them at
// walking height), pass (low over them, looking along them), sea (around ships). A path gives the
// horizontal position and heading at a distance flown; the height above ground is the path's.

#include <algorithm>
#include <cmath>
#include <numbers>
#include <optional>
#include <string>
#include <utility>

namespace furrow::cli {

struct PathPoint {
  double x_m, y_m;      // local metres
  double dx, dy;        // unit heading
  double agl_m;         // height above ground [m]
  double pitch_rad;     // view pitch (negative looks down)
};

class CameraPath {
 public:
  static std::optional<CameraPath> make(const std::string& name, double extent_x_m, double extent_y_m) {
    if (name != "orbit" && name != "straight" && name != "low" && name != "high" && name != "trail" && name != "ruts" && name != "pass" && name != "sea")
      return std::nullopt;
    return CameraPath(name, extent_x_m, extent_y_m);
  }
  const std::string& name() const { return name_; }
  // The point the `sea` path circles (default: the world's centre).
  void set_focus(double x_m, double y_m) { fx_ = x_m, fy_ = y_m; }
  // The loop the `trail` path flies beside (default: about the centre, 0.3 of the extent).
  void set_loop(double cx_m, double cy_m, double r_m) { lx_ = cx_m, ly_ = cy_m, lr_ = r_m; }
  double loop_x() const { return lx_; }
  double loop_y() const { return ly_; }
  double loop_r() const { return lr_; }

  PathPoint at(double s_m) const {
    const double cx = ex_ / 2, cy = ey_ / 2;
    if (name_ == "orbit") {
      const double r = 0.35 * std::min(ex_, ey_);
      const double a = s_m / r;
      return {cx + r * std::cos(a), cy + r * std::sin(a), -std::sin(a), std::cos(a), 400.0, -0.35};
    }
    if (name_ == "sea") {
      // Low over the water, circling the focus 180 m out and looking at it (the ships there).
      const double r = 180.0, a = s_m / r;
      return {fx_ + r * std::cos(a), fy_ + r * std::sin(a), -std::cos(a), -std::sin(a), 24.0, -0.1};
    }
    if (name_ == "ruts") return beside(s_m, 5.0, 0.05, 2.5, -0.2);   // walking height, looking along the ruts ahead
    if (name_ == "trail") return beside(s_m, 30.0, 0.12, 40.0, -0.16);  // the trail runs across the view into the distance
    if (name_ == "pass") return beside(s_m, 4.0, 0.08, 20.0, -0.35);    // low over the ruts, looking along them ahead
    // Straight lines cross the world from its inland corner (synthetic worlds put the sea
    // toward the south-west) to the coast, and bounce back, so any length fits.
    const double x0 = 0.8 * ex_, y0 = 0.75 * ey_, x1 = 0.1 * ex_, y1 = 0.15 * ey_;
    const double len = std::hypot(x1 - x0, y1 - y0);
    double t = std::fmod(s_m, 2 * len);
    double dir = 1;
    if (t > len) { t = 2 * len - t; dir = -1; }
    const double ux = (x1 - x0) / len, uy = (y1 - y0) / len;
    const double agl = name_ == "low" ? 15.0 : name_ == "high" ? 3000.0 : 250.0;
    const double pitch = name_ == "low" ? -0.08 : name_ == "high" ? -0.9 : -0.3;
    return {x0 + ux * t, y0 + uy * t, ux * dir, uy * dir, agl, pitch};
  }

 private:
  // Beside the drive's loop, `out` metres outside it (inside where outside would leave the world),
  // looking ahead along it, turned `look` radians toward it (inward from outside, outward from
  // inside).
  PathPoint beside(double s_m, double out, double look, double agl_m, double pitch_rad) const {
    const double r = lr_, a = s_m / r;
    // The loop's tangent (counter-clockwise) turned toward the centre (inward > 0) or away from it.
    auto heading = [&](double inward) {
      return std::pair{-std::sin(a) * std::cos(inward) - std::cos(a) * std::sin(inward), std::cos(a) * std::cos(inward) - std::sin(a) * std::sin(inward)};
    };
    const double x = lx_ + (r + out) * std::cos(a), y = ly_ + (r + out) * std::sin(a);
    if (x >= 0 && y >= 0 && x <= ex_ && y <= ey_) {
      const auto [hx, hy] = heading(look);
      return {x, y, hx, hy, agl_m, pitch_rad};
    }
    const auto [hx, hy] = heading(-look);
    return {lx_ + (r - out) * std::cos(a), ly_ + (r - out) * std::sin(a), hx, hy, agl_m, pitch_rad};
  }
  CameraPath(std::string name, double ex, double ey)
      : name_(std::move(name)), ex_(ex), ey_(ey), fx_(ex / 2), fy_(ey / 2), lx_(ex / 2), ly_(ey / 2), lr_(0.3 * std::min(ex, ey)) {}
  std::string name_;
  double ex_, ey_, fx_, fy_, lx_, ly_, lr_;
};

}  // namespace furrow::cli

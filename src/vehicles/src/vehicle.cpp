#include "furrow/vehicles/vehicle.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <numbers>
#include <random>
#include <sstream>

namespace furrow::veh {
namespace {

constexpr double kG = 9.81;  // [m/s^2]

bool finite(Point p) { return std::isfinite(p.x) && std::isfinite(p.y); }

}  // namespace

Result<VehicleSpec> preset(const std::string& name) {
  VehicleSpec v;
  v.name = name;
  auto axle = [&](double x, double half_track, double r, double w, double tread, double tyre_pa = 0) {
    v.wheels.push_back({x, half_track, r, w, tread, tyre_pa});
    v.wheels.push_back({x, -half_track, r, w, tread, tyre_pa});
  };
  if (name == "car") {
    v.mass_kg = 1500;
    v.cg_height_m = 0.25;
    v.wheel_torque_nm = 700;  // all-wheel drive, first gear
    v.ground_clearance_m = 0.15;
    v.wading_depth_m = 0.3;
    axle(1.35, 0.78, 0.33, 0.21, 0.008, 250e3);  // 2.2 bar and the carcass's 0.3
    axle(-1.35, 0.78, 0.33, 0.21, 0.008, 250e3);
  } else if (name == "truck") {
    v.mass_kg = 12000;
    v.cg_height_m = 0.8;
    v.wheel_torque_nm = 6000;  // 6 x 6, low range
    v.ground_clearance_m = 0.35;
    v.wading_depth_m = 0.8;
    axle(2.5, 1.0, 0.5, 0.35, 0.015, 500e3);  // 4.5 bar and the carcass's 0.5
    axle(-1.5, 1.0, 0.5, 0.35, 0.015, 500e3);
    axle(-2.8, 1.0, 0.5, 0.35, 0.015, 500e3);
  } else if (name == "rover") {  // six wheels, rocker-bogie spacing
    v.mass_kg = 900;
    v.cg_height_m = 0.3;
    v.wheel_torque_nm = 400;
    v.ground_clearance_m = 0.35;
    v.wading_depth_m = 0.25;
    axle(0.9, 0.8, 0.25, 0.2, 0.01);  // grousers
    axle(0.0, 0.8, 0.25, 0.2, 0.01);
    axle(-0.9, 0.8, 0.25, 0.2, 0.01);
  } else if (name == "wheel") {  // one rigid wheel: the comparison with Project Chrono's SCM terrain
    v.mass_kg = 500;
    v.cg_height_m = 0;
    v.wheel_torque_nm = 2000;  // the rig's drive
    v.ground_clearance_m = 0.45;
    v.wading_depth_m = 0.4;
    v.wheels.push_back({0, 0, 0.5, 0.4, 0, 0});  // smooth and rigid, as SCM's
  } else {
    return make_error(ErrorCode::kInvalidArgument, "unknown vehicle '" + name + "' (car, truck, rover, wheel)");
  }
  return v;
}

Result<Route> Route::polyline(std::vector<Point> points, bool loop) {
  if (points.size() < 2) return make_error(ErrorCode::kInvalidArgument, "a route needs at least two points");
  for (const Point& p : points)
    if (!finite(p)) return make_error(ErrorCode::kInvalidArgument, "route points must be finite");
  Route r;
  r.points_ = std::move(points);
  r.loop_ = loop;
  if (loop) r.points_.push_back(r.points_.front());
  r.cumulative_.push_back(0);
  for (std::size_t k = 1; k < r.points_.size(); ++k)
    r.cumulative_.push_back(r.cumulative_.back() + std::hypot(r.points_[k].x - r.points_[k - 1].x, r.points_[k].y - r.points_[k - 1].y));
  if (!(r.length_m() > 0)) return make_error(ErrorCode::kInvalidArgument, "a route must have a length");
  return r;
}

Result<Route> Route::random_walk(Point start, double length_m, std::uint64_t seed, double ex, double ey,
                                 const std::function<bool(double, double)>& is_land) {
  if (!(length_m > 0) || !std::isfinite(length_m)) return make_error(ErrorCode::kInvalidArgument, "random walk length must be positive");
  constexpr double kStep_m = 5.0, kMargin_m = 10.0;
  auto ok = [&](Point p) { return p.x >= kMargin_m && p.y >= kMargin_m && p.x <= ex - kMargin_m && p.y <= ey - kMargin_m && is_land(p.x, p.y); };
  if (!ok(start)) return make_error(ErrorCode::kInvalidArgument, "random walk must start on land inside the world");
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> turn(0.0, 0.12);
  std::vector<Point> pts{start};
  double heading = std::uniform_real_distribution<double>(0, 2 * std::numbers::pi)(rng);
  for (double walked = 0; walked < length_m; walked += kStep_m) {
    const Point p = pts.back();
    bool moved = false;
    const double wish = heading + turn(rng);
    // Prefer the wished direction; if it leaves land, try turning further each way.
    for (int attempt = 0; attempt < 24 && !moved; ++attempt) {
      const double side = attempt % 2 ? 1.0 : -1.0;
      const double h = wish + side * ((attempt + 1) / 2) * (std::numbers::pi / 12);
      const Point q{p.x + kStep_m * std::cos(h), p.y + kStep_m * std::sin(h)};
      if (ok(q)) {
        pts.push_back(q);
        heading = h;
        moved = true;
      }
    }
    if (!moved) return make_error(ErrorCode::kInvalidArgument, "random walk is trapped: no land around the point");
  }
  return polyline(std::move(pts), false);
}

Result<Route> Route::from_file(const std::filesystem::path& path) {
  if (auto st = check_input_file(path.string(), true); !st) return make_error(st.error().code, "route " + st.error().message);
  std::ifstream in(path);
  if (!in) return make_error(ErrorCode::kIo, path.string() + ": cannot read the route");
  std::vector<Point> pts;
  bool loop = false;
  std::string line;
  for (int n = 1; std::getline(in, line); ++n) {
    const auto hash = line.find('#');
    if (hash != std::string::npos) line.resize(hash);
    std::istringstream ss(line);
    std::string first;
    if (!(ss >> first)) continue;
    if (first == "loop") {
      loop = true;
      continue;
    }
    Point p;
    std::istringstream xs(first);
    if (!(xs >> p.x) || !(ss >> p.y))
      return make_error(ErrorCode::kInvalidArgument, path.string() + ":" + std::to_string(n) + ": expected 'x y' in metres");
    pts.push_back(p);
  }
  return polyline(std::move(pts), loop);
}

void Route::at(double s, Point& position, Point& heading) const {
  const double L = length_m();
  s = loop_ ? std::fmod(std::fmod(s, L) + L, L) : std::clamp(s, 0.0, L);
  auto it = std::upper_bound(cumulative_.begin(), cumulative_.end(), s);
  std::size_t k = std::clamp<std::size_t>(static_cast<std::size_t>(it - cumulative_.begin()), 1, points_.size() - 1);
  while (k + 1 < points_.size() && cumulative_[k] - cumulative_[k - 1] <= 0) ++k;  // skip repeated points
  const Point a = points_[k - 1], b = points_[k];
  const double seg = std::max(cumulative_[k] - cumulative_[k - 1], 1e-12);
  const double t = std::clamp((s - cumulative_[k - 1]) / seg, 0.0, 1.0);
  position = {a.x + t * (b.x - a.x), a.y + t * (b.y - a.y)};
  heading = {(b.x - a.x) / seg, (b.y - a.y) / seg};
}

const char* to_string(StuckCause cause) noexcept {
  switch (cause) {
    case StuckCause::kNone: return "none";
    case StuckCause::kTraction: return "traction";
    case StuckCause::kSinkage: return "sinkage";
    case StuckCause::kHighCentred: return "high-centred";
    case StuckCause::kWater: return "water";
  }
  return "unknown";
}

Vehicle::Vehicle(VehicleSpec spec, Route route, double speed_mps)
    : spec_(std::move(spec)), route_(std::move(route)), speed_mps_(speed_mps) {
  state_.wheels.resize(spec_.wheels.size());
  state_.speed_mps = speed_mps_;  // vehicles enter the drive at their speed
  // Where it starts: the route's first point, its wheels around it (their ground comes with the first step).
  Point heading;
  route_.at(0, state_.position, heading);
  state_.yaw_rad = std::atan2(heading.y, heading.x);
  const double c = std::cos(state_.yaw_rad), s = std::sin(state_.yaw_rad);
  for (std::size_t k = 0; k < spec_.wheels.size(); ++k) {
    const WheelSpec& w = spec_.wheels[k];
    state_.wheels[k].position = {state_.position.x + c * w.x_m - s * w.y_m, state_.position.y + s * w.x_m + c * w.y_m};
  }
}

const terra::RigidWheelTable& Vehicle::table(const terra::SoilParams& soil, std::size_t wheel, bool bulldozing) {
  const WheelSpec& w = spec_.wheels[wheel];
  const auto key = std::make_tuple(soil.name, w.radius_m, w.width_m, w.tyre_pressure_pa, bulldozing);
  auto it = tables_.find(key);
  if (it == tables_.end()) {
    const double nominal = spec_.mass_kg * kG / static_cast<double>(std::max<std::size_t>(spec_.wheels.size(), 1));
    terra::RigidWheelQuery q;
    q.radius_m = w.radius_m;
    q.width_m = w.width_m;
    q.tyre_pressure_pa = w.tyre_pressure_pa;
    q.bulldozing = bulldozing;
    auto t = terra::RigidWheelTable::build(soil, q, nominal);
    // A soil whose forces cannot be tabulated (not one of furrow's): an empty table carries
    // nothing, and the vehicle stops there (sinkage) rather than reading past it.
    it = tables_.emplace(key, t ? std::move(*t) : terra::RigidWheelTable{}).first;
  }
  return it->second;
}

Status Vehicle::traction(double dt_s, const Ground& ground) {
  VehicleState& st = state_;
  const std::size_t n = spec_.wheels.size();
  constexpr double kControlTime_s = 0.5;  // the speed controller closes the gap in about this
  constexpr double kStallSpeed_mps = 0.05, kStallTime_s = 1.0;
  const double grade_n = spec_.mass_kg * kG * std::sin(st.pitch_rad);  // uphill pull of gravity
  const double need_n = grade_n + spec_.mass_kg * (speed_mps_ - st.speed_mps) / kControlTime_s;
  std::vector<const terra::RigidWheelTable*> tables(n, nullptr);
  for (std::size_t k = 0; k < n; ++k)
    if (st.wheels[k].load_n > 0 && st.wheels[k].soil) tables[k] = &table(*st.wheels[k].soil, k, ground.bulldozing);
  auto total = [&](double slip, double& max_torque) {
    double dp = 0;
    max_torque = 0;
    for (std::size_t k = 0; k < n; ++k) {
      if (!tables[k]) continue;
      const terra::RigidWheelForces f = tables[k]->at(st.wheels[k].load_n, slip);
      dp += f.drawbar_pull_n;
      max_torque = std::max(max_torque, f.torque_nm);
    }
    return dp;
  };
  // Torque grows with slip: the most slip within the drivetrain's torque.
  double t = 0, lo = 0, hi = terra::RigidWheelTable::kMaxSlip;
  (void)total(hi, t);
  double limit = hi;
  if (t > spec_.wheel_torque_nm) {
    for (int it = 0; it < 30; ++it) {
      const double mid = 0.5 * (lo + hi);
      (void)total(mid, t);
      (t > spec_.wheel_torque_nm ? hi : lo) = mid;
    }
    limit = lo;
  }
  // The least slip that pulls what the controller asks for, else all the torque allows.
  double slip = limit;
  if (total(limit, t) > need_n) {
    lo = 0, hi = limit;
    if (total(0, t) >= need_n) {
      slip = 0;
    } else {
      for (int it = 0; it < 30; ++it) {
        const double mid = 0.5 * (lo + hi);
        (total(mid, t) < need_n ? lo : hi) = mid;
      }
      slip = hi;
    }
  }
  double pull = 0;
  bool carried = true;
  for (std::size_t k = 0; k < n; ++k) {
    WheelState& ws = st.wheels[k];
    ws.slip = tables[k] ? slip : 0;
    if (!tables[k]) continue;
    const terra::RigidWheelForces f = tables[k]->at(ws.load_n, slip);
    ws.sinkage_m = f.sinkage_m;
    ws.contact_length_m = f.contact_length_m;
    ws.thrust_n = f.thrust_n;
    ws.motion_resistance_n = f.motion_resistance_n;
    ws.drawbar_pull_n = f.drawbar_pull_n;
    ws.torque_nm = f.torque_nm;
    ws.on_base = f.on_base;
    carried = carried && f.carried;
    pull += f.drawbar_pull_n;
  }
  const double accel = (pull - grade_n) / spec_.mass_kg;
  st.speed_mps = std::clamp(st.speed_mps + accel * dt_s, 0.0, speed_mps_);
  if (!carried) {
    st.stuck = StuckCause::kSinkage;
  } else if (st.speed_mps < kStallSpeed_mps && accel <= 0) {
    stalled_s_ += dt_s;
    if (stalled_s_ >= kStallTime_s) st.stuck = StuckCause::kTraction;
  } else {
    stalled_s_ = 0;
  }
  return Status::Ok();
}

Status Vehicle::step(double dt_s, const Ground& ground) {
  if (!ground.pager) return make_error(ErrorCode::kInvalidArgument, "vehicle step needs a pager");
  if (!(dt_s > 0)) return make_error(ErrorCode::kInvalidArgument, "time step must be positive");
  VehicleState& st = state_;
  st.time_s += dt_s;
  if (stuck()) {  // at rest where the ground stopped it
    st.speed_mps = 0;
    for (auto& ws : st.wheels) ws.speed_mps = 0;
    return Status::Ok();
  }
  const bool arc = ground.wheel_model == WheelModel::kArc;
  if (!arc) st.speed_mps = speed_mps_;
  const double before_m = st.distance_m;
  st.distance_m += st.speed_mps * dt_s;
  if (!route_.loop()) st.distance_m = std::min(st.distance_m, route_.length_m());
  Point heading;
  route_.at(st.distance_m, st.position, heading);
  st.yaw_rad = std::atan2(heading.y, heading.x);
  const double c = std::cos(st.yaw_rad), s = std::sin(st.yaw_rad);
  const std::size_t n = spec_.wheels.size();
  double mean_x = 0, mean_y = 0;
  for (const auto& w : spec_.wheels) {
    mean_x += w.x_m / static_cast<double>(n);
    mean_y += w.y_m / static_cast<double>(n);
  }
  double sxx = 0, syy = 0;
  for (const auto& w : spec_.wheels) {
    sxx += (w.x_m - mean_x) * (w.x_m - mean_x);
    syy += (w.y_m - mean_y) * (w.y_m - mean_y);
  }
  // Ground under each wheel.
  for (std::size_t k = 0; k < n; ++k) {
    const WheelSpec& w = spec_.wheels[k];
    WheelState& ws = st.wheels[k];
    ws.position = {st.position.x + c * w.x_m - s * w.y_m, st.position.y + s * w.x_m + c * w.y_m};
    double height = 0;
    if (ground.height_m) {
      auto h = ground.height_m(ws.position.x, ws.position.y);
      if (!h) return std::move(h).error();
      height = *h;
    } else {
      auto h = ground.pager->height_at(ws.position.x, ws.position.y, 0);
      if (!h) return std::move(h).error();
      height = h->height_m;
    }
    const double offset = ground.surface_offset ? ground.surface_offset(ws.position.x, ws.position.y) : 0.0;
    ws.ground_m = height + offset;
    ws.rut_m = std::max(0.0, -offset);
    ws.speed_mps = st.speed_mps;
    ws.soil = &ground.soil;
    if (ground.soil_map) {
      auto soil = ground.soil_map->at(ws.position.x, ws.position.y);
      if (!soil) return std::move(soil).error();
      ws.soil = *soil;
    }
  }
  // Water deeper than the vehicle wades: it stops short of it, where it was.
  for (const WheelState& ws : st.wheels)
    if (ground.sea_level_m - ws.ground_m > spec_.wading_depth_m) {
      st.distance_m = before_m;
      route_.at(st.distance_m, st.position, heading);
      st.yaw_rad = std::atan2(heading.y, heading.x);
      const double cb = std::cos(st.yaw_rad), sb = std::sin(st.yaw_rad);
      for (std::size_t k = 0; k < n; ++k) {
        const WheelSpec& w = spec_.wheels[k];
        st.wheels[k].position = {st.position.x + cb * w.x_m - sb * w.y_m, st.position.y + sb * w.x_m + cb * w.y_m};
        st.wheels[k].speed_mps = 0;
      }
      st.speed_mps = 0;
      st.stuck = StuckCause::kWater;
      return Status::Ok();
    }
  // Loads from force and moment balance on the slope (least-norm over the wheels), sinkage from
  // terramechanics, and the body's plane through the wheel centres; twice, since the loads
  // depend on the attitude.
  for (int iteration = 0; iteration < 2; ++iteration) {
    const double weight = spec_.mass_kg * kG * std::cos(st.pitch_rad) * std::cos(st.roll_rad);
    const double a = sxx > 0 ? -spec_.mass_kg * kG * spec_.cg_height_m * std::sin(st.pitch_rad) / sxx : 0;
    const double b = syy > 0 ? -spec_.mass_kg * kG * spec_.cg_height_m * std::sin(st.roll_rad) / syy : 0;
    for (std::size_t k = 0; k < n; ++k) {
      const WheelSpec& w = spec_.wheels[k];
      WheelState& ws = st.wheels[k];
      // Uphill wheels carry less: nose up (pitch > 0) moves load to the rear, and the left side
      // up (roll > 0, right-handed about the forward axis) moves it to the right.
      ws.load_n = std::max(0.0, weight / static_cast<double>(n) + a * (w.x_m - mean_x) + b * (w.y_m - mean_y));
      ws.sinkage_m = 0;
      if (ws.load_n > 0 && arc) {
        // At the slip of the last step (traction below solves this step's).
        const terra::RigidWheelForces f = table(*ws.soil, k, ground.bulldozing).at(ws.load_n, ws.slip);
        ws.sinkage_m = f.sinkage_m;
        ws.contact_length_m = f.contact_length_m;
      } else if (ws.load_n > 0) {
        auto contact = terra::rigid_wheel_contact(*ws.soil, {ws.load_n, w.width_m, w.radius_m, st.speed_mps});
        if (!contact) {  // sinks past its radius: it rests there
          ws.sinkage_m = std::min(w.radius_m, ws.soil->layer_depth_m);
          st.stuck = StuckCause::kSinkage;
        } else {
          ws.sinkage_m = std::min(contact->sinkage_m, ws.soil->layer_depth_m);
          ws.contact_length_m = contact->half_length_m;
        }
      }
    }
    // Least-squares plane z = z0 + gx x + gy y through the wheel centres (body frame).
    double sz = 0, sxz = 0, syz = 0;
    for (std::size_t k = 0; k < n; ++k) {
      const WheelSpec& w = spec_.wheels[k];
      const double zc = st.wheels[k].ground_m - st.wheels[k].sinkage_m + w.radius_m;
      sz += zc;
      sxz += (w.x_m - mean_x) * zc;
      syz += (w.y_m - mean_y) * zc;
    }
    const double z0 = sz / static_cast<double>(n);
    const double gx = sxx > 0 ? sxz / sxx : 0, gy = syy > 0 ? syz / syy : 0;
    st.pitch_rad = std::atan(gx);  // front up is positive
    st.roll_rad = std::atan(gy);   // left side up is positive (right-handed about x forward)
    st.z_m = z0 - gx * mean_x - gy * mean_y + spec_.cg_height_m;
  }
  if (arc && !stuck()) FURROW_TRY(traction(dt_s, ground));
  // Below an old rut the layer is thinner: no wheel sinks past the firm base.
  for (WheelState& ws : st.wheels)
    if (ws.soil && ws.rut_m + ws.sinkage_m > ws.soil->layer_depth_m) {
      ws.sinkage_m = std::max(0.0, ws.soil->layer_depth_m - ws.rut_m);
      ws.on_base = true;
    }
  // Ruts deeper than the ground clearance (the wheel's sinkage below the rut it rides in, and
  // that rut below the ground between the wheels): the belly rests on the ground and carries the rest.
  double deepest = 0;
  for (const WheelState& ws : st.wheels) deepest = std::max(deepest, ws.rut_m + ws.sinkage_m);
  if (!stuck() && deepest > spec_.ground_clearance_m) st.stuck = StuckCause::kHighCentred;
  if (stuck()) st.speed_mps = 0;
  return Status::Ok();
}

stream::VehicleRequest Vehicle::request() const {
  stream::VehicleRequest r;
  r.x_m = state_.position.x;
  r.y_m = state_.position.y;
  r.vx_mps = state_.speed_mps * std::cos(state_.yaw_rad);
  r.vy_mps = state_.speed_mps * std::sin(state_.yaw_rad);
  double reach = 0;
  for (const auto& w : spec_.wheels) reach = std::max(reach, std::hypot(w.x_m, w.y_m) + w.radius_m);
  r.footprint_radius_m = reach;
  return r;
}

}  // namespace furrow::veh

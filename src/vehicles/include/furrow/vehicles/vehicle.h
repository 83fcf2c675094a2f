#pragma once
// Vehicles and routes: a vehicle spec (mass, wheels), presets, routes (polyline, loop, random
// walk that stays on land, from a file), and a fixed-step simulation in which wheel contacts
// sample the surface (through the pager), the body settles on its wheels' contacts and sinkage,
// and pitches and rolls with the ground. The wheels' loads, sinkage and speeds are what laying
// tracks needs (issue 6).

#include <cstdint>
#include <filesystem>
#include <functional>
#include <limits>
#include <map>
#include <tuple>
#include <string>
#include <vector>

#include "furrow/streaming/pager.h"
#include "furrow/terramechanics/sinkage.h"
#include "furrow/terramechanics/soil_map.h"
#include "furrow/terramechanics/wheel.h"
#include "furrow/terrain_db/result.h"

namespace furrow::veh {

struct WheelSpec {
  double x_m = 0, y_m = 0;  // position in the body frame: x forward, y left [m]
  double radius_m = 0.35;
  double width_m = 0.2;
  double tread_m = 0;  // tread groove depth [m] (0: smooth)
  // A pneumatic tyre's inflation plus carcass pressure [Pa] (terra::RigidWheelQuery::tyre_pressure_pa):
  // it flattens on ground that pushes back harder. 0: a rigid wheel.
  double tyre_pressure_pa = 0;
};

struct VehicleSpec {
  std::string name;
  double mass_kg = 1500;
  double cg_height_m = 0.5;  // above the wheel centres [m]
  std::vector<WheelSpec> wheels;
  double wheel_torque_nm = 1000;    // the most torque the drivetrain gives each wheel (all driven) [N m]
  double ground_clearance_m = 0.2;  // the belly's height above the ground under the wheels [m]
  double wading_depth_m = 0.3;      // the deepest water it drives through [m]
};

// Presets: "car" (tyres at 220 kPa, carcass 30 kPa), "truck" (6 x 6, 450 + 50 kPa), "rover" (six
// rigid wheels, rocker-bogie spacing), "wheel" (one rigid wheel of 0.5 m radius and 0.4 m width
// carrying 500 kg: Chrono SCM's test case). Unknown name: an error.
Result<VehicleSpec> preset(const std::string& name);

struct Point {
  double x = 0, y = 0;  // local metres
};

// A route the vehicle follows at its speed: the point and heading at distance s along it.
class Route {
 public:
  static Result<Route> polyline(std::vector<Point> points, bool loop = false);
  // A random walk of `length_m` from `start`, turning smoothly, that keeps to land (where
  // is_land says so) and inside the world's extent. Deterministic for a seed.
  static Result<Route> random_walk(Point start, double length_m, std::uint64_t seed, double extent_x_m, double extent_y_m,
                                   const std::function<bool(double, double)>& is_land);
  // A text file of "x y" lines [m] (# comments); "loop" on a line of its own closes it.
  static Result<Route> from_file(const std::filesystem::path& path);

  double length_m() const { return cumulative_.empty() ? 0 : cumulative_.back(); }
  bool loop() const { return loop_; }
  // Position and unit heading at distance s (wraps on a loop, clamps otherwise).
  void at(double s_m, Point& position, Point& heading) const;

 private:
  std::vector<Point> points_;
  std::vector<double> cumulative_;
  bool loop_ = false;
};

struct WheelState {
  Point position;            // contact point [m]
  double ground_m = 0;       // surface height under the wheel [m]
  double load_n = 0;         // vertical load [N]
  double sinkage_m = 0;      // from terramechanics
  double speed_mps = 0;
  const terra::SoilParams* soil = nullptr;  // the soil under the wheel at this step
  double rut_m = 0;          // depth of the ruts already there under the wheel (ground_m includes them)
  // The rigid wheel's traction (WheelModel::kArc): slip i = 1 - v / (omega r), the soil's forces.
  double slip = 0;
  double contact_length_m = 0;
  double thrust_n = 0, motion_resistance_n = 0, drawbar_pull_n = 0, torque_nm = 0;
  bool on_base = false;      // sunk through its soil layer onto the firm base
};

// Why a vehicle came to rest before its goal.
enum class StuckCause {
  kNone,
  kTraction,    // the soil's thrust at the drivetrain's torque cannot overcome the resistance
  kSinkage,     // a wheel sank to its axle and the soil still does not carry it
  kHighCentred, // the ruts are deeper than the ground clearance: the belly carries the rest
  kWater,       // water deeper than the wading depth ahead
};
const char* to_string(StuckCause cause) noexcept;

struct VehicleState {
  double distance_m = 0;     // along the route
  Point position;            // body centre
  double z_m = 0;            // body centre height [m]
  double yaw_rad = 0;    // heading, counter-clockwise from east
  double pitch_rad = 0;  // front up is positive
  double roll_rad = 0;   // left side up is positive
  std::vector<WheelState> wheels;
  double time_s = 0;
  double speed_mps = 0;      // along the route (the target speed unless the ground holds it back)
  StuckCause stuck = StuckCause::kNone;
};

// Surface height and soil under a point; the pager answers heights (ancestors where the fine
// tile is not resident yet), the soil comes from the world's soil map, or is one soil everywhere.
// How a wheel meets the soil (MODEL.md 1.2).
enum class WheelModel {
  kArc,      // the rigid wheel's stresses over its contact arc (terra::rigid_wheel_forces): sinkage
             // with slip, thrust, resistance and torque; a torque-limited speed controller
  kEllipse,  // the seed's mean pressure over a contact ellipse (terra::rigid_wheel_contact), at the set speed
};

struct Ground {
  stream::Pager* pager = nullptr;
  terra::SoilParams soil;               // everywhere, unless soil_map is set
  terra::SoilMap* soil_map = nullptr;   // the world's soil map (per cell)
  // What tracks already laid add to the terrain under a point (negative in a rut): wheels then
  // ride lower in ruts and tilt over rims. Empty: the bare terrain.
  std::function<double(double, double)> surface_offset;
  WheelModel wheel_model = WheelModel::kArc;
  bool bulldozing = false;  // with kArc: Bekker's bulldozing resistance too (terra::RigidWheelQuery::bulldozing)
  double sea_level_m = -std::numeric_limits<double>::infinity();  // water above the ground below it
  // The terrain's height under a wheel at the finest level. Empty: the pager's answer as it
  // stands (a coarser level while the finest is still loading). veh::Drive sets one that waits
  // for the finest, so that a drive's surface does not depend on the disk's timing.
  std::function<Result<double>(double, double)> height_m = nullptr;
};

// Fixed-step simulation: step() advances exactly dt_s of simulated time, so results do not
// depend on how often the caller steps.
class Vehicle {
 public:
  Vehicle(VehicleSpec spec, Route route, double speed_mps);
  const VehicleSpec& spec() const { return spec_; }
  const VehicleState& state() const { return state_; }
  bool finished() const { return stuck() || (!route_.loop() && state_.distance_m >= route_.length_m()); }
  bool stuck() const { return state_.stuck != StuckCause::kNone; }
  // Advances dt_s. A vehicle the ground stops (StuckCause) comes to rest there and stays; only
  // bad input is an error.
  Status step(double dt_s, const Ground& ground);
  // What the pager needs for this vehicle now.
  stream::VehicleRequest request() const;

 private:
  // The traction model: the wheels' forces at a common slip, the slip the speed controller asks
  // for within the torque limit, the speed that follows; sets the wheels' traction fields.
  Status traction(double dt_s, const Ground& ground);
  const terra::RigidWheelTable& table(const terra::SoilParams& soil, std::size_t wheel, bool bulldozing);

  VehicleSpec spec_;
  Route route_;
  double speed_mps_;
  VehicleState state_;
  double stalled_s_ = 0;  // time spent below walking pace with no force to accelerate
  std::map<std::tuple<std::string, double, double, double, bool>, terra::RigidWheelTable> tables_;  // (soil, radius, width, tyre, bulldozing)
};

}  // namespace furrow::veh

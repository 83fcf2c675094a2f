#pragma once
// A drive: vehicles following their routes over a world at a fixed step, through the pager, on
// the world's soil map (or one soil), laying their ruts into the tracks layer through the trail
// writer. Each wheel step runs terramechanics in one place (MODEL.md 1): the rigid wheel's
// contact and sinkage (Bekker, or the seed's Krotkov law), the two-layer multi-pass ground
// continued from the ground state the stored ruts left (terra::apply_pass), the rims and the
// debris refill (seed eq. 3-15), and a patch whose cross-section is the contact's Froehlich
// profile (tracks::make_cross_section, stored as its parameters in the tracks layer v3).
//
// Hooks: after every step, each wheel hook is called for each wheel of each vehicle with its
// contact (position, load, sinkage, slip, speed, soil, the rut it left): an emitter such as dust
// plugs in here without touching the drive.
//
// Determinism: the pager is asked for the finest tiles under every wheel before the vehicles
// step, and waited for, so the same world, routes and configuration give the same tracks bit for
// bit, whatever the machine's timing.
//
// Threading: one thread drives (the pager's workers load tiles beside it).

#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "furrow/streaming/pager.h"
#include "furrow/terramechanics/soil_map.h"
#include "furrow/terrain_db/database.h"
#include "furrow/vehicles/trail.h"
#include "furrow/vehicles/vehicle.h"

namespace furrow::veh {

enum class DepthModel {
  kBekker,   // the rigid wheel's sinkage, solved with its contact (Bekker's pressure-sinkage)
  kKrotkov,  // the seed's force-displacement power law, where the soil has one
};

struct DriveConfig {
  double dt_s = 0.01;                 // simulation step [s]
  double patch_spacing_m = 0.5;       // a wheel lays one patch per this much travel [m]
  TrailOptions trail;                 // resolution of the patch meshes, open tiles
  DepthModel depth_model = DepthModel::kBekker;
  // The rigid wheel over its contact arc, with slip and traction (the default), or the seed's
  // contact ellipse at the set speed.
  WheelModel wheel_model = WheelModel::kArc;
  bool bulldozing = false;            // with kArc: Bekker's bulldozing resistance ahead of each wheel too
  double tread_m = -1;                // tread groove depth [m]; < 0: each tire's own
  // The finest tread feature (a lug's groove, about 1.7 cm wide) is aliased by coarser meshes:
  // tread is printed only at resolutions of this or finer [m].
  double tread_resolution_m = 0.02;
  std::uint32_t settle_every_steps = 20;  // how often tiles far from every vehicle are written
  std::uint32_t max_wait_rounds = 50;     // pager drains per step while a wheel's tile is not resident
  // On a world other hosts share: every heartbeat (simulated seconds) the open tiles with new
  // patches are committed (one transaction) and the tiles other hosts committed are taken in,
  // so that each host's wheels ride in the others' ruts. 0: no heartbeat (tiles are written as
  // the vehicles leave them, as on a file).
  double heartbeat_s = 0;
  // On a shared world: how long a call waits for a server that went away before the drive goes
  // on without it, its patches queued (TrailOptions::max_queued_patches) [s]. The final flush
  // waits up to 30 s.
  double server_wait_s = 0.2;
};

// One wheel at one step, as hooks see it.
struct WheelContact {
  std::size_t vehicle = 0, wheel = 0;
  double time_s = 0;              // simulation time after the step [s]
  Point position;                 // contact point [m]
  double ground_m = 0;            // surface under the wheel, tracks included [m]
  double load_n = 0;              // vertical load [N]; 0 when airborne
  double sinkage_m = 0;           // the wheel's sinkage [m]
  double slip = 0;                // longitudinal slip i = 1 - v / (omega r) [-] (0 with the ellipse model)
  double speed_mps = 0;           // wheel centre speed [m/s]
  double width_m = 0;             // tire width [m]
  const terra::SoilParams* soil = nullptr;  // valid while the drive lives
  bool laid_patch = false;        // this step closed a patch of this wheel's track
  double rut_depth_m = 0;         // the depth of the patch laid (when laid_patch) [m]
  double contact_pressure_pa = 0; // mean ground pressure of the pass (when laid_patch) [Pa]
};
using WheelHook = std::function<void(const WheelContact&)>;

struct DriveStats {
  std::uint64_t steps = 0;
  std::uint64_t wheel_steps = 0;
  double driven_m = 0;                                 // all vehicles together
  std::map<std::string, std::uint64_t> wheel_steps_by_soil;  // rut-laying wheel passes per soil name
  double slip_sum = 0;                                 // over the wheel steps of wheels carrying load
  std::uint64_t slip_samples = 0;
  std::uint64_t heartbeats = 0;
  std::uint64_t changes_seen = 0;                      // tiles other hosts committed, as notified
  std::uint64_t offline_heartbeats = 0;                // heartbeats that found the server away
  // Per tracks tile another host committed: the wall time from its commit to this host taking it
  // in [s] (both clocks this machine's, or synchronised ones).
  std::vector<double> change_latency_s;
};

// What a drive needs of the world, owned by the caller and outliving the drive: the world opened
// read-write (the trail writer writes through it) and a pager over it. The soil: one soil
// everywhere (`soil`), a soil map of the caller's, or neither: the world's soil map, paged
// through the pager's soil layer (added to it if it does not page soil yet) with the heights.
struct DriveWorld {
  tdb::TerrainDb* db = nullptr;
  stream::Pager* pager = nullptr;
  terra::SoilMap* soil_map = nullptr;
  std::optional<terra::SoilParams> soil;
  std::function<void(const std::vector<std::string>&)> on_commit;  // tiles of each committed transaction
};

class Drive {
 public:
  // Fails on a world without square cells, bad configuration, or an unknown default soil.
  static Result<std::unique_ptr<Drive>> create(DriveWorld world, DriveConfig config, std::vector<Vehicle> vehicles);
  // Commits a tile write still building beside the drive (TrailOptions::build_threads), then goes.
  ~Drive();
  Drive(const Drive&) = delete;  // its trail writer calls back into it: it stays where it was made
  Drive& operator=(const Drive&) = delete;

  void add_wheel_hook(WheelHook hook) { hooks_.push_back(std::move(hook)); }
  // Called (on the drive's thread, inside step(), surface_offset() or finish()) after each
  // committed transaction of the trail writer, with its tiles: a layer that keeps its own edits
  // (the dust deposit) writes them then, so that they reach the disk with the tracks beside them.
  // Not called from the destructor, which commits a write still building (the world's on_commit is).
  void add_commit_hook(std::function<void(const std::vector<std::string>&)> hook) { commit_hooks_.push_back(std::move(hook)); }
  // Another layer's tiles the pager is asked for with the vehicles' (where dust falls).
  void add_layer_requests(std::function<void(std::vector<stream::LayerRequest>&)> source) { request_sources_.push_back(std::move(source)); }
  // A layer the wheels stand on (paged by the pager, level 0): its tiles under every wheel are
  // made resident before the vehicles step, like heights and soil, so the surface never depends
  // on timing.
  void add_wheel_layer(tdb::Layer layer) { wheel_layers_.push_back(layer); }
  // What another layer adds to the surface above the tracks at (x, y) where the tracks displace it
  // by tracks_m (settled dust): the wheels ride on it.
  void add_surface(std::function<double(double x, double y, double tracks_m)> layer) { surfaces_.push_back(std::move(layer)); }

  // One fixed step of every vehicle that has not reached goal_m along its route (or the end of
  // it): tiles under the wheels made resident, vehicles stepped on the tracked surface, patches
  // laid, hooks called, far tiles written every settle_every_steps steps.
  Status step(double goal_m);
  // Every vehicle finished its route or drove goal_m.
  bool done(double goal_m) const;
  // Writes every open tile (the end of a drive).
  Status finish();

  const std::vector<Vehicle>& vehicles() const { return vehicles_; }
  const DriveConfig& config() const { return config_; }
  stream::Pager& pager() { return *world_.pager; }
  tdb::TerrainDb& db() { return *world_.db; }
  // The surface's offset from the terrain at (x, y) as the wheels see it: tracks and the layers
  // added above them.
  double surface_offset(double x, double y) const { return ground_.surface_offset(x, y); }
  const DriveStats& stats() const { return stats_; }
  const TrailWriter& trail() const { return *trail_; }
  TrailWriter& trail() { return *trail_; }

 private:
  struct WheelTrack {
    bool started = false;
    std::array<Point, 2> ends{};
    double since_m = 0, along_m = 0;
    Point last{};
  };
  Drive(DriveWorld world, DriveConfig config, std::vector<Vehicle> vehicles);
  Status wait_for_tiles();
  Status heartbeat();
  double next_heartbeat_s_ = 0;
  // Terramechanics of one wheel pass and the patch it closes; fills the contact's rut fields.
  Status lay(std::size_t vehicle, std::size_t wheel, const terra::SoilParams& soil, WheelContact& contact);

  DriveWorld world_;
  DriveConfig config_;
  std::vector<Vehicle> vehicles_;
  std::unique_ptr<TrailWriter> trail_;
  std::optional<terra::SoilMap> paged_soil_;  // the world's soil map through the pager
  Ground ground_;  // the surface the vehicles step on: pager heights, soils, the tracks laid
  std::vector<std::vector<WheelTrack>> tracks_;
  // Per vehicle and wheel: how many wheels run in its track when it is the rearmost of them (it
  // lays the rut, one pass each), 0 for a wheel ahead of another in the same track.
  std::vector<std::vector<int>> passes_;
  std::vector<WheelHook> hooks_;
  std::vector<std::function<void(const std::vector<std::string>&)>> commit_hooks_;
  std::vector<std::function<void(std::vector<stream::LayerRequest>&)>> request_sources_;
  std::vector<tdb::Layer> wheel_layers_;
  std::vector<std::function<double(double, double, double)>> surfaces_;
  std::vector<stream::LayerRequest> layer_requests() const;
  // One pager round for a tile a wheel needs now: the vehicles' own requests (so nothing under
  // the other wheels stops being wanted) and the extra ones, then a drain.
  void pump_pager(const std::vector<stream::VehicleRequest>& extra_vehicles, const std::vector<stream::LayerRequest>& extra_layers);
  DriveStats stats_;
};

}  // namespace furrow::veh

#pragma once
// Airborne dust as Lagrangian parcels (MODEL.md 1.5.2) and the octrees that hold its
// concentration (1.5.3).
//
// A parcel is a mass of one size class. It relaxes from the wheel's throw to the air's motion
// over its response time tau = v_t / g (integrated exactly over a step), falls at its terminal
// speed v_t, drifts with the wind and takes a random-walk step of sqrt(2 K dt) per axis
// (horizontal and vertical diffusivities K). The ground reflects it and takes, at each contact,
// the share P = min(1, v_d sqrt(pi dt / K_v)) of its mass (a partially absorbing wall for the
// deposition speed v_d = v_t + a dry deposition speed): coarse grains land at once, fine dust
// stays aloft and drifts away. The random-walk steps are uniform with the Gaussian's variance
// (their sum over the many steps of a parcel's life is Gaussian; a third of the cost).
// Randomness: one xoshiro256+ generator seeded once (through splitmix64) and drawn in a fixed
// order, so the same emissions give the same plume on every machine and standard library.
//
// Mass: emitted = airborne + settled + escaped, where a parcel escapes when it leaves the world,
// rises above the ceiling, outlives the lifetime, or has dispersed: the parcel stands for a puff
// whose spread grows as sigma^2 = sigma0^2 + 2 K t, and once the puff's peak concentration is
// below the background (0.05 mg/m^3 by default: rural PM10) it is no longer this vehicle's plume.
// Every gram is counted once, in doubles, and every escape by its reason.
//
// Octrees: one DustOcTree per region (a square block, region_size_m on a side, origin at its
// centre and at the ground where it was made), made when a parcel first enters it and dropped
// when its last parcel leaves. Each tree update rebuilds the tree from the parcels (each spread
// over its 8 nearest voxels by trilinear weights, cloud-in-cell): every voxel
// that holds parcels (the mass in the voxel over its volume, and its extinction sum_k Q_k C_k),
// no others, so the trees' memory follows the plume, not the route.
//
// Threading: one thread owns a plume (OctoMap's updateNode is not thread-safe); the queries are
// const and may run in parallel with each other, not with an update.

#include <array>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "furrow/dust/emission.h"
#include "furrow/dust/octree.h"
#include "furrow/terrain_db/random.h"
#include "furrow/terrain_db/result.h"

namespace furrow::dust {

struct Vec3d {
  double x = 0, y = 0, z = 0;
};

struct PlumeConfig {
  double dt_s = 0.2;                  // transport step [s]
  double resolution_m = 1.0;          // voxel edge [m]
  double tree_interval_s = 1.0;       // how often the octrees are brought up to date [s]
  double wind_x_mps = 0, wind_y_mps = 0;
  double diffusivity_h_m2_s = 1.0;    // horizontal turbulent diffusivity K_h [m^2/s]
  double diffusivity_v_m2_s = 0.3;    // vertical K_v [m^2/s]
  double dry_deposition_mps = 0.002;  // added to the terminal speed at the ground [m/s]
  double lifetime_s = 180;            // parcels older than this escape [s]
  double background_mg_m3 = 0.05;     // a puff whose peak falls below this has dispersed [mg/m^3]
  double initial_spread_m = 1.0;      // sigma0 of a released puff [m]
  double ceiling_m = 300;             // above the ground, parcels escape [m]
  double region_size_m = 2048;        // a region tree's side [m]
  double extent_x_m = 0, extent_y_m = 0;  // the world: parcels leaving [0, extent] escape (0: unbounded)
  double occupied_visibility_m = 1000;    // voxels thicker than this visibility count as occupied
  std::uint64_t seed = 1;
};

// One wheel's emission over a step, as a drive hook hands it over.
struct Release {
  Vec3d contact;                 // contact point [m]
  double heading_x = 1, heading_y = 0;  // direction of travel (unit)
  double speed_mps = 0;
  double width_m = 0.3;          // the tire's width: the cloud starts this wide
  double wake_height_m = 1.5;    // the vehicle's wake mixes fine dust up to this height [m]
  std::array<double, kClasses> grams{};  // mass in each bin
  const terra::SoilDust* soil = nullptr; // settling speeds and deposit (valid for the call)
};

struct ClassBalance {
  double emitted_g = 0, airborne_g = 0, settled_g = 0, escaped_g = 0;
};
struct MassBalance {
  std::array<ClassBalance, kClasses> by_class{};
  ClassBalance total() const;
  // Escaped, all classes, by reason [g].
  double left_world_g = 0, above_ceiling_g = 0, outlived_g = 0, dispersed_g = 0;
};

struct LineOfSight {
  double length_m = 0;
  double optical_depth = 0;   // integral of sigma ds
  double transmittance = 1;   // exp(-tau)
  // Koschmieder with the ray's mean extinction: 3.912 L / tau; infinite when the ray is clear.
  double visibility_m = 0;
};

struct PlumeStats {
  std::uint64_t parcels = 0, parcels_peak = 0;
  std::uint64_t voxels = 0, voxels_peak = 0;   // leaves of all trees
  std::uint64_t tree_bytes = 0, tree_bytes_peak = 0;
  std::uint64_t regions = 0, regions_peak = 0;
  std::uint64_t voxel_updates = 0;             // set or deleted, all updates together
  std::uint64_t ground_contacts = 0;
  double tree_seconds = 0;                     // wall time spent updating trees
  double transport_seconds = 0;                // wall time spent moving parcels
};

// A region's tree and frame, for snapshots and rendering.
struct Region {
  std::int64_t bx = 0, by = 0;   // block index
  Vec3d origin;                  // the tree's origin in world metres
  std::unique_ptr<DustOcTree> tree;
  std::uint64_t parcels = 0;     // in it at the last update
  std::uint64_t voxels = 0;      // leaves set at the last update
};

struct SnapshotFile {
  std::filesystem::path bt, ot;
  double time_s = 0;
  Vec3d origin;
  double resolution_m = 0;
};

// A tree as queries see it: its voxels, frame and the block it covers.
struct TreeView {
  const DustOcTree* tree = nullptr;
  Vec3d origin;
  double block_m = 0;
};
// The tree whose block holds (x, y), or nullptr.
const TreeView* view_at(std::span<const TreeView> views, double x, double y);
// A voxel's dust at a point (0 where the tree has no voxel); nullptr node outside every block.
const DustNode* voxel_at(std::span<const TreeView> views, const Vec3d& p, bool* inside = nullptr);
// Optical depth along a segment: each tree's block is clipped and its voxels walked exactly
// (Amanatides-Woo), sigma times the length inside each voxel.
LineOfSight line_of_sight(std::span<const TreeView> views, const Vec3d& a, const Vec3d& b);

class Plume {
 public:
  // ground(x, y): the surface height there [m] (terrain, tracks, deposit). on_deposit(x, y, grams,
  // soil): mass that settled there (not called for spray that leaves no deposit).
  using Ground = std::function<double(double, double)>;
  using Deposit = std::function<void(double, double, double, const terra::SoilDust&)>;
  static Result<std::unique_ptr<Plume>> create(PlumeConfig config, Ground ground, Deposit on_deposit = {});

  // Adds one wheel's dust released at time_s (before the next advance).
  Status release(const Release& r, double time_s);
  // Moves every parcel up to time_s in steps of dt_s and updates the trees every tree_interval_s.
  Status advance_to(double time_s);
  // Brings the trees up to date now.
  void update_trees();

  const MassBalance& balance() const { return balance_; }
  const PlumeStats& stats() const { return stats_; }
  double time_s() const { return time_s_; }
  const PlumeConfig& config() const { return config_; }
  std::span<const Region> regions() const { return regions_; }
  std::vector<TreeView> views() const;

  // Queries on the trees as of the last update. Concentration: 0 where there is no dust, an
  // error outside the trees' key range (cannot happen within a region).
  double concentration_mg_m3(const Vec3d& p) const;
  LineOfSight line_of_sight(const Vec3d& a, const Vec3d& b) const;
  // A fan of rays from one origin (a LiDAR scan): each direction (need not be unit) to `range_m`.
  std::vector<LineOfSight> scan(const Vec3d& origin, std::span<const Vec3d> directions, double range_m) const;

  // Writes every region's tree as DIR/dust-<time>-<bx>_<by>.bt and .ot.
  Result<std::vector<SnapshotFile>> snapshot(const std::filesystem::path& dir) const;

 private:
  struct Parcel {
    double x, y, z;
    double vx, vy, vz;     // velocity [m/s]
    double grams;
    double settling_mps;   // terminal speed
    double deposition_mps; // at the ground
    double age_s;
    double ground_z;       // ground under the parcel when last asked
    double ground_x, ground_y;
    std::uint32_t soil;    // index into soils_
    std::uint8_t klass;
  };
  Plume(PlumeConfig config, Ground ground, Deposit on_deposit);
  void transport(double dt);
  enum class Escape { kWorld, kCeiling, kLifetime, kDispersed };
  void escape(Parcel& p, Escape why);
  std::size_t region_index(std::int64_t bx, std::int64_t by, double x, double y);
  const Region* region_at(double x, double y) const;
  std::uint32_t soil_index(const terra::SoilDust& soil);

  PlumeConfig config_;
  Ground ground_;
  Deposit on_deposit_;
  std::vector<Parcel> parcels_;
  std::vector<terra::SoilDust> soils_;
  std::vector<Region> regions_;
  MassBalance balance_;
  PlumeStats stats_;
  Xoshiro256Plus random_;
  struct Share {
    std::uint64_t region_key;
    double grams, extinction_g;
  };
  std::vector<Share> shares_;  // update_trees' scratch, kept to reuse its memory
  double time_s_ = 0, next_tree_s_ = 0;
  bool trees_stale_ = false;
};

}  // namespace furrow::dust

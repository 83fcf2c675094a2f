#pragma once
// Dust from a drive: plugs into veh::Drive's per-wheel hooks (it does not touch the drive's
// physics). Each wheel on a soil with dust parameters, at or above the soil's threshold speed,
// releases the AP-42 mass of its step (the vehicle's rate per km times the distance, spread over
// the wheels by load); the plume carries it; what settles goes into the dust layer through the
// pager (DepositLayer), and the wheels ride on the deposit.
//
// Airborne dust is not kept across runs: it settles or disperses within minutes of simulated
// time, a new run starts in clean air, and only the deposit (the dust layer) persists. Snapshots
// (.bt/.ot per region) record the plume at chosen times.

#include <array>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "furrow/dust/deposit.h"
#include "furrow/dust/plume.h"
#include "furrow/vehicles/drive.h"

namespace furrow::dust {

struct DriveDustOptions {
  PlumeConfig plume;
  std::filesystem::path out_dir;  // snapshots; empty: none
  double snapshot_every_s = 0;    // 0: only at the end (when out_dir is set)
  double wake_height_m = 1.5;     // the vehicles' wakes mix fine dust up to this [m]
  // Each wheel's mass is gathered over this much time into one parcel per bin [s] (the plume's
  // cost follows the parcels; a wheel at 15 m/s lays a parcel every 3 m).
  double release_interval_s = 0.2;
};

struct DriveDustReport {
  MassBalance balance;             // grams
  std::array<double, kClasses> emitted_g{};
  double ap42_pm2_5_g = 0, ap42_pm10_g = 0, ap42_pm30_g = 0;  // cumulative classes emitted, as AP-42 counts them
  bool ap42_clamped = false;       // silt or weight outside AP-42's range (clamped)
  double deposit_added_g = 0, deposit_applied_g = 0, deposit_dropped_g = 0;
  std::uint64_t deposit_tile_edits = 0;
  std::string dusty_soil;          // the soil driven on most (wheel steps)
  double dusty_soil_silt_percent = 0;
  PlumeStats plume;
  std::vector<SnapshotFile> snapshots;
};

class DriveDust {
 public:
  // Adds the dust layer to the drive's pager (if it does not page it yet), the hooks, the
  // surface and the layer requests. Fails when a soil the drive starts on has no dust parameters.
  static Result<std::unique_ptr<DriveDust>> attach(veh::Drive& drive, DriveDustOptions options);
  ~DriveDust();

  // After each Drive::step: releases the step's dust, advances the plume to the drive's time,
  // merges deposits, writes a snapshot when due. Fails on a soil without dust parameters.
  Status after_step();
  // At the end: trees up to date, the last snapshot, deposits merged (waits for their tiles).
  Status finish();

  const Plume& plume() const { return *plume_; }
  DepositLayer& deposit() { return *deposit_; }
  DriveDustReport report() const;

 private:
  DriveDust(veh::Drive& drive, DriveDustOptions options);
  Status snapshot();

  veh::Drive& drive_;
  DriveDustOptions options_;
  std::unique_ptr<Plume> plume_;
  std::unique_ptr<DepositLayer> deposit_;
  std::unique_ptr<tdb::TerrainDb> heights_;  // its own read-only connection: the plume's ground
  struct GroundCache;
  std::unique_ptr<GroundCache> ground_;
  std::vector<Release> pending_;  // released this step
  struct Gathered {
    Release release;
    double since_s = 0;
  };
  std::map<std::pair<std::size_t, std::size_t>, Gathered> gathered_;  // (vehicle, wheel)
  double time_s_ = 0, next_snapshot_s_ = 0, next_apply_s_ = 0;
  bool tracks_committed_ = false;  // the trail writer committed since the deposit was last written
  std::string error_;
  std::map<std::string, std::uint64_t> steps_by_soil_;
  std::map<std::string, double> silt_by_soil_;
  std::array<double, 3> ap42_g_{};
  bool ap42_clamped_ = false;
  std::vector<SnapshotFile> snapshots_;
};

}  // namespace furrow::dust

// furrow_bench_dust: the plume's octree updates against OctoMap's own insertPointCloud of the
// same points (the ratio), and line-of-sight rays per second per core through a plume. The
// plume: a wheel's 60 s of dust (15 m/s, a 3 m/s wind) on flat ground, as a drive makes it.

#include <benchmark/benchmark.h>

#include <cmath>
#include <numbers>
#include <octomap/OcTree.h>

#include "furrow/dust/plume.h"

namespace {

using namespace furrow::dust;

const furrow::terra::SoilDust& sand() {
  static const furrow::terra::SoilDust s{.silt_percent = 4, .threshold_mps = 2};
  return s;
}

// The plume and its parcels' voxel centres (what insertPointCloud gets as end points).
Plume& plume() {
  static std::unique_ptr<Plume> p = [] {
    PlumeConfig c;
    c.wind_x_mps = 3;
    auto made = Plume::create(c, [](double, double) { return 0.0; });
    double t = 0;
    for (int k = 0; k < 300; ++k, t += 0.2) {
      Release r;
      r.contact = {100 + 3.0 * k, 500, 0};
      r.speed_mps = 15;
      r.grams = {0.1, 1.0, 3.0, 0};  // a 6-wheel truck's 0.2 s on sand, about
      r.soil = &sand();
      (void)(*made)->release(r, t);
      (void)(*made)->advance_to(t + 0.2);
    }
    (*made)->update_trees();
    return std::move(*made);
  }();
  return *p;
}

// furrow: rebuild every region's tree from the parcels (what each tree interval does).
void BM_PlumeTreeUpdate(benchmark::State& state) {
  Plume& p = plume();
  const double before = p.stats().tree_seconds;
  std::uint64_t voxels = 0;
  for (auto _ : state) {
    // A transport step marks the trees stale (dt 1 ms: the parcels barely move).
    (void)p.advance_to(p.time_s() + 0.001);
    p.update_trees();
    voxels += p.stats().voxels;
  }
  state.counters["voxels"] = static_cast<double>(p.stats().voxels);
  state.counters["parcels"] = static_cast<double>(p.stats().parcels);
  // Items: voxels written (each parcel's mass goes to its 8 nearest voxels), to compare with
  // OctoMap's points inserted.
  state.SetItemsProcessed(static_cast<std::int64_t>(voxels));
  (void)before;
}
BENCHMARK(BM_PlumeTreeUpdate)->Unit(benchmark::kMillisecond);

// OctoMap: the same voxels inserted as a point cloud from a sensor 1.5 m above the road at the
// plume's centre (ray casting marks the free space on the way: what a LiDAR map would do).
void BM_OctomapInsertPointCloud(benchmark::State& state) {
  Plume& p = plume();
  octomap::Pointcloud cloud;
  double cx = 0, cy = 0, n = 0;
  for (const Region& r : p.regions())
    for (auto it = r.tree->begin_leafs(); it != r.tree->end_leafs(); ++it) {
      const auto c = it.getCoordinate();
      cloud.push_back(static_cast<float>(static_cast<double>(c.x()) + r.origin.x), static_cast<float>(static_cast<double>(c.y()) + r.origin.y),
                      static_cast<float>(static_cast<double>(c.z()) + r.origin.z));
      cx += static_cast<double>(c.x()) + r.origin.x, cy += static_cast<double>(c.y()) + r.origin.y, ++n;
    }
  const octomap::point3d sensor(static_cast<float>(cx / n), static_cast<float>(cy / n), 1.5f);
  for (auto _ : state) {
    octomap::OcTree tree(p.config().resolution_m);
    tree.insertPointCloud(cloud, sensor, -1, true, true);
    benchmark::DoNotOptimize(tree.size());
  }
  state.counters["points"] = static_cast<double>(cloud.size());
  state.SetItemsProcessed(static_cast<std::int64_t>(cloud.size()) * state.iterations());
}
BENCHMARK(BM_OctomapInsertPointCloud)->Unit(benchmark::kMillisecond);

// Line of sight: a fan of 360 horizontal rays of 200 m from a point in the plume, 1 m up.
void BM_LineOfSightFan(benchmark::State& state) {
  Plume& p = plume();
  std::vector<Vec3d> dirs;
  for (int k = 0; k < 360; ++k) dirs.push_back({std::cos(k * std::numbers::pi / 180), std::sin(k * std::numbers::pi / 180), 0});
  const Vec3d origin{900, 500, 1.0};
  double tau = 0;
  for (auto _ : state) {
    for (const LineOfSight& l : p.scan(origin, dirs, 200)) tau += l.optical_depth;
    benchmark::DoNotOptimize(tau);
  }
  state.counters["rays_per_s"] = benchmark::Counter(static_cast<double>(dirs.size()) * static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
  state.counters["mean_optical_depth"] = tau / (static_cast<double>(dirs.size()) * static_cast<double>(state.iterations()));
}
BENCHMARK(BM_LineOfSightFan)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();

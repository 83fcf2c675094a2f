#pragma once
// Airborne dust in an OctoMap octree (MODEL.md 1.5.3): a node type that carries, beside
// OctoMap's occupancy log-odds, the voxel's mass concentration [mg/m^3] and extinction
// coefficient [1/m], and snapshot files of it.
//
// Occupancy is what the dust does to a ray crossing one voxel: p = 1 - exp(-sigma res), so
// octovis and OctoMap's tools show the plume; a voxel counts as occupied where the dust would
// bring visibility below DustOcTree::occupied_visibility_m (default 1 km). The tree is written
// with lazy updates and the inner nodes refreshed once per update (update_inner); it is never
// pruned by occupancy alone (two voxels are equal only with equal concentration).
//
// Frames: a tree's keys are 16 bits per axis, so every tree holds one region with its own origin
// in the world's local metres; a point's tree coordinates are (world - origin).
//
// Files (one region each):
//   .ot  OctoMap's general format with the node data (log-odds, concentration, extinction) and
//        the tree type "DustOcTree"; the header carries a comment line
//        "# furrow-dust v1 origin X Y Z time T block B" with the region's origin [m], the
//        simulation time [s] and the side of the square block around the origin it covers [m].
//   .bt  OctoMap's binary occupancy (an OcTree), readable by octovis, bt2vrml and the rest; it
//        carries the same comment line.
// Readers check every byte's structure before OctoMap sees it (OctoMap trusts its input and
// prints to stderr): a truncated, corrupt or foreign file is one error.

#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>

#include <octomap/OccupancyOcTreeBase.h>
#include <octomap/OcTreeNode.h>

#include "furrow/terrain_db/result.h"

namespace furrow::dust {

class DustOcTree;

class DustNode : public octomap::OcTreeNode {
 public:
  friend class DustOcTree;
  DustNode() = default;
  DustNode(const DustNode& rhs) = default;
  bool operator==(const DustNode& rhs) const {
    return rhs.value == value && rhs.concentration_ == concentration_ && rhs.extinction_ == extinction_;
  }
  void copyData(const DustNode& from) {
    OcTreeNode::copyData(from);
    concentration_ = from.concentration_;
    extinction_ = from.extinction_;
  }
  float concentration_mg_m3() const { return concentration_; }
  float extinction_per_m() const { return extinction_; }
  void set_dust(float concentration_mg_m3, float extinction_per_m) {
    concentration_ = concentration_mg_m3;
    extinction_ = extinction_per_m;
  }
  std::istream& readData(std::istream& s);
  std::ostream& writeData(std::ostream& s) const;

 private:
  float concentration_ = 0;
  float extinction_ = 0;
};

class DustOcTree : public octomap::OccupancyOcTreeBase<DustNode> {
 public:
  explicit DustOcTree(double resolution_m);
  DustOcTree* create() const override { return new DustOcTree(resolution); }
  std::string getTreeType() const override { return "DustOcTree"; }
  bool isNodeCollapsible(const DustNode* node) const override;

  // Sets a voxel (lazily: call update_inner when a batch is done); nullptr outside the tree.
  DustNode* set_voxel(const octomap::OcTreeKey& key, float concentration_mg_m3, float extinction_per_m);
  // Inner nodes take their children's largest occupancy, concentration and extinction.
  void update_inner();
  // The log-odds a voxel of this extinction gets, and the occupancy threshold in use.
  float log_odds_for(float extinction_per_m) const;
  double occupied_visibility_m() const { return occupied_visibility_m_; }
  void set_occupied_visibility_m(double v);

 private:
  void update_inner_recurs(DustNode* node, unsigned depth);
  double occupied_visibility_m_ = 1000;
};

// A snapshot's frame and time, as its header comment says.
struct SnapshotFrame {
  double origin_x = 0, origin_y = 0, origin_z = 0;  // the tree's origin in the world's local metres
  double time_s = 0;                                // simulation time
  double block_m = 0;                               // the square region the tree covers, centred on the origin [m]
};

// Writes the tree (a copy: OctoMap's writers change the tree) as .ot and its occupancy as .bt,
// each through a .partial file renamed into place.
Status write_ot(const std::filesystem::path& path, const DustOcTree& tree, const SnapshotFrame& frame);
Status write_bt(const std::filesystem::path& path, const DustOcTree& tree, const SnapshotFrame& frame);

struct Snapshot {
  std::unique_ptr<DustOcTree> tree;
  SnapshotFrame frame;
};
// Reads a .ot written by write_ot: kCorrupt for a damaged or truncated file, kUnsupported for a
// foreign one (another tree type, a .bt, no furrow header), kNotFound for a missing file.
Result<Snapshot> read_ot(const std::filesystem::path& path);
// Checks a .bt's header and structure (the tests read it with OctoMap's OcTree afterwards).
Result<SnapshotFrame> check_bt(const std::filesystem::path& path);

}  // namespace furrow::dust

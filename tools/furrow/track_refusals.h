#pragma once
// fly's track tiles that were not drawn as wanted: over the triangle budget (tried again with
// edges twice as long, up to kMaxScale times the wanted, then as stored, then not at all), or
// unreadable (not again while in range). A budget refusal holds until the resident meshes have
// shrunk (tiles dropped, or meshed again with fewer triangles) by at least what its last refused
// mesh was over the budget: then the tile tries the wanted mesh again. A shrink too small to let
// the refused mesh in retries nothing, so a camera whose tiles are meshed again a little smaller
// each step does not read the refused tiles again and again.

#include <cstdint>
#include <map>

namespace furrow::cli {

class TrackRefusals {
 public:
  static constexpr double kMaxScale = 8;  // over the budget with edges 8 times the wanted: next as stored

  // What to read a tile at: skip it, or the scale of the wanted edges (1 if never refused; above
  // kMaxScale: as stored).
  struct Next {
    bool skip = false;
    double scale = 1;
  };
  Next next(std::uint64_t key) const {
    const auto it = refused_.find(key);
    if (it == refused_.end()) return {};
    if (it->second.scale <= 0) return {true, 0};
    return {false, it->second.scale};
  }
  // The tile's mesh at this scale was `excess` triangles over the budget. graded: it was a graded
  // mesh (not the stored one, nor a tile stored final, which is the same mesh at every scale).
  void over_budget(std::uint64_t key, bool graded, double scale, std::uint64_t excess) {
    refused_[key] = {graded ? 2 * scale : kAsStored, excess, 0};
  }
  void unreadable(std::uint64_t key) { refused_[key] = {kUnreadable, 0, 0}; }
  // The resident meshes shrank by this many triangles: a budget refusal whose last refused mesh
  // would now fit is tried again from the wanted mesh.
  void budget_freed(std::uint64_t triangles) {
    for (auto it = refused_.begin(); it != refused_.end();) {
      Refusal& f = it->second;
      if (f.scale != kUnreadable && (f.freed += triangles) >= f.excess)
        it = refused_.erase(it);
      else
        ++it;
    }
  }
  // Out of range, or changed by another host: as if never refused.
  void forget(std::uint64_t key) { refused_.erase(key); }
  std::size_t size() const { return refused_.size(); }

 private:
  static constexpr double kAsStored = 0, kUnreadable = -1;
  struct Refusal {
    double scale = 1;           // the scale to try next (> 0), or kAsStored / kUnreadable
    std::uint64_t excess = 0;   // triangles the last refused mesh was over the budget
    std::uint64_t freed = 0;    // triangles the resident meshes shrank by since
  };
  std::map<std::uint64_t, Refusal> refused_;
};

}  // namespace furrow::cli

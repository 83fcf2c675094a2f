#pragma once
// Geometry clipmaps (Losasso and Hoppe, "Geometry clipmaps: terrain rendering using nested
// regular grids", SIGGRAPH 2004; Asirvatham and Hoppe, GPU Gems 2, ch. 2): L nested levels of
// n x n samples centred on the viewer, level l at 2^l times the finest spacing, filled from the
// matching pyramid level through the pager. CPU data only: no GL here.
//
// Storage is toroidal: level sample (gi, gj) lives at texel (gi mod n, gj mod n), so a move
// only fills the new L-shaped strips. Coarse levels are filled first under a per-frame sample
// budget; when the budget or the pager falls behind, finer levels are cropped (not drawn, and
// refilled later) rather than the frame stalled.
//
// Coordinates: "level samples" of level l are pyramid samples at spacing 2^l * spacing_0.
// Vertices of the meshes are given in half-units of their level (2 gi, 2 gj), so that the
// midpoints on a coarse level's inner seam coincide with the finer level's boundary vertices;
// both heights come from the same expression (height_half), which makes the seam exact.

#include <cstdint>
#include <optional>
#include <span>
#include <utility>
#include <vector>

#include "furrow/streaming/pager.h"
#include "furrow/terrain_db/world.h"

namespace furrow::lod {

struct ClipmapConfig {
  std::uint32_t levels = 11;                 // L
  std::uint32_t n = 255;                     // samples per side, 2^k - 1
  std::uint64_t fill_budget_samples = 4 * 255 * 255;  // samples filled per frame
  std::uint32_t transition_width = 0;        // blend region width [level samples]; 0: n / 10
  double active_height_factor = 0.25;        // a level is off when the viewer is higher than this times its extent
};

struct IRect {
  std::int64_t x0 = 0, y0 = 0, x1 = 0, y1 = 0;  // inclusive sample ranges
  std::int64_t width() const { return x1 - x0 + 1; }
  std::int64_t height() const { return y1 - y0 + 1; }
  bool empty() const { return x1 < x0 || y1 < y0; }
};

struct ClipLevel {
  std::int64_t origin_i = 0, origin_j = 0;  // level-sample coordinates of the window's first sample
  bool valid = false;                        // every window sample filled
  bool active = false;                       // drawn this frame
  std::vector<float> heights;                // n x n, toroidal [m]
  std::vector<float> relief;                 // n x n, toroidal: the track relief in the heights [m, <= 0] (0 without)
  std::vector<std::uint8_t> coverage;        // n x n, toroidal: the share of each sample's footprint that is rut [255: all]
  std::vector<IRect> dirty;                  // filled since the last take_dirty (level samples)
};

struct ClipmapStats {
  std::uint64_t samples_filled = 0;
  std::uint32_t levels_moved = 0;
  std::uint32_t finest_active = 0;  // the finest level drawn
  std::uint32_t cropped = 0;        // levels that wanted to be drawn but are not (budget or pager behind)
  double update_ms = 0;
};

// Regions of the world each level needs, for the pager: (pyramid level, x0, y0, x1, y1 [m]).
struct NeededRegion {
  std::uint32_t pyramid_level = 0;
  double x0_m = 0, y0_m = 0, x1_m = 0, y1_m = 0;
  double priority = 0;
};

class Clipmap {
 public:
  Clipmap(const tdb::WorldMeta& meta, const ClipmapConfig& config = {});

  std::uint32_t levels() const { return config_.levels; }
  std::uint32_t n() const { return config_.n; }
  std::uint32_t half() const { return (config_.n - 1) / 2; }
  std::uint32_t transition_width() const { return tw_; }
  double spacing_m(std::uint32_t level) const;  // x spacing of the level [m]
  const tdb::WorldMeta& meta() const { return meta_; }
  const ClipLevel& level(std::uint32_t l) const { return levels_[l]; }

  // The window each level wants for a viewer at (x, y) [m] with height above ground agl [m].
  IRect desired_window(std::uint32_t level, double x_m, double y_m) const;
  bool wants_active(std::uint32_t level, double agl_m) const;

  // Moves the levels to the viewer, filling from resident pager tiles, coarse first.
  ClipmapStats update(double x_m, double y_m, double agl_m, stream::Pager& pager);

  // What the levels need from the pager around (x, y), coarse first.
  std::vector<NeededRegion> needed_regions(double x_m, double y_m, double agl_m) const;

  // A level's sample by level-sample coordinates; must lie in the window (tests).
  float sample(std::uint32_t level, std::int64_t gi, std::int64_t gj) const;
  // Height at half-units (2 gi, 2 gj) of a level: samples at even coordinates, the mean of two
  // samples on an edge midpoint, of the south-west and north-east samples at a cell centre
  // (the cells' diagonal). The shader computes the same.
  float height_half(std::uint32_t level, std::int64_t hx, std::int64_t hy) const;
  // Blend weight toward the coarser level at half-units of a level: 0 inside, 1 on the window border.
  float blend_alpha(std::uint32_t level, std::int64_t hx, std::int64_t hy) const;
  // The surface height drawn at a vertex: the level's height blended toward its parent's.
  float vertex_height(std::uint32_t level, std::int64_t hx, std::int64_t hy) const;
  // The range of the heights drawn at a level's vertices over a rect of its cells (window-relative
  // samples, x1 and y1 the exclusive corner, as LevelMesh::Block::cells): its own samples and,
  // where it has a filled parent, the parent's under the rect (a vertex near the border blends
  // toward them), widened by a millionth for the blend's rounding. {-inf, inf} where the level is
  // not filled or a height is not finite.
  std::pair<float, float> height_range(std::uint32_t level, const IRect& cells) const;

  std::vector<IRect> take_dirty(std::uint32_t level);

  // The samples a height tile feeds, filled again in the next updates (within their budget, as
  // the pager has them): after the pager swapped in another host's version of it
  // (stream::Pager::take_reloaded). What lies outside a level's window is filled as it moves in.
  void invalidate(const tdb::TileId& id);
  std::size_t pending_refills() const;

  // Fills a level completely from the pager, ignoring the budget (full rebuild, tests).
  bool rebuild(std::uint32_t level, std::int64_t origin_i, std::int64_t origin_j, stream::Pager& pager);

 private:
  bool fill(std::uint32_t level, const IRect& rect, stream::Pager& pager);
  bool resident(std::uint32_t level, const IRect& rect, stream::Pager& pager) const;
  std::uint32_t pyramid_level(std::uint32_t level) const;

  tdb::WorldMeta meta_;
  ClipmapConfig config_;
  std::uint32_t tw_;
  std::vector<ClipLevel> levels_;
  std::vector<std::vector<IRect>> refill_;  // per level: samples to fill again (invalidate)
  std::uint64_t refill(std::uint64_t budget, stream::Pager& pager);
};

// --- camera-relative positions --------------------------------------------------------------
// Worlds are over 100 km wide: float world coordinates would jitter by centimetres. Vertex
// positions are integers (finest-level half-units, exact) minus the camera's integer part, then
// scaled; only the camera's fraction is a float. The shader does the same with ints.
struct CameraOrigin {
  std::int64_t hx = 0, hy = 0;  // the camera's position, floored, in finest half-units
  double fx_m = 0, fy_m = 0;    // the remainder [m]
};
CameraOrigin camera_origin(const tdb::WorldMeta& meta, double x_m, double y_m);
// A vertex at finest half-units (hx, hy), relative to the camera [m], in float as on the GPU.
std::pair<float, float> relative_xy(const tdb::WorldMeta& meta, const CameraOrigin& cam, std::int64_t hx, std::int64_t hy);

// --- ring meshes ---------------------------------------------------------------------------
// A level's mesh in half-units relative to the window origin: vertices (2i, 2j) of its grid,
// plus the midpoints of the edges along the hole where the finer level sits, so that every
// edge on the seam is shared with exactly one finer triangle edge. Triangles are
// counter-clockwise seen from above; cells split along their south-west to north-east diagonal.
//
// Triangles are grouped in kBlocks x kBlocks blocks of cells (Asirvatham and Hoppe's blocks),
// so a renderer can skip the blocks outside the view frustum.
struct LevelMesh {
  static constexpr std::uint32_t kBlocks = 8;
  std::vector<std::int32_t> vertices;  // pairs (hx, hy), half-units from the window origin
  std::vector<std::uint32_t> indices;  // triangles, block by block
  struct Block {
    std::uint32_t first = 0, count = 0;  // index range
    IRect cells;                         // cell rect, window-relative samples (x1, y1 exclusive corners)
  };
  std::vector<Block> blocks;
};

// hole: the finer window in this level's samples relative to this origin (inclusive corner
// samples), or none for the finest drawn level.
LevelMesh build_level_mesh(std::uint32_t n, const std::optional<IRect>& hole);

// The hole a finer level leaves in its parent, in the parent's window-relative samples.
IRect hole_of(const ClipLevel& fine, const ClipLevel& coarse, std::uint32_t n);

}  // namespace furrow::lod

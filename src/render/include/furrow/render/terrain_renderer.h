#pragma once
// Draws a clipmap: one draw per active level, heights read from each level's toroidal storage
// buffer in the vertex shader, blended toward the coarser level near the level's border,
// lit and shaded by height, slope and soil. Positions are camera-relative (integers on the
// GPU), so nothing jitters far from the origin.

#include <array>
#include <cmath>
#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <vector>

#include "furrow/lod/clipmap.h"
#include "furrow/render/image.h"
#include "furrow/terrain_db/result.h"

namespace furrow::render {

struct Camera {
  double x_m = 0, y_m = 0, z_m = 0;   // local metres
  double yaw_rad = 0;                 // heading, counter-clockwise from east
  double pitch_rad = -0.3;            // negative looks down
  double fov_y_rad = 1.0;
  std::uint32_t width = 1280, height = 720;
  // The focal length in pixels: how many pixels a metre covers a metre away.
  double focal_px() const { return height / (2.0 * std::tan(fov_y_rad / 2)); }
};

struct FrameStats {
  std::uint64_t triangles = 0;
  std::uint32_t draws = 0;
  double render_ms = 0;  // CPU side of submission plus glFinish
  double upload_ms = 0;
  // From the driver's pipeline statistics (0 where it has none; TerrainRenderer::render only):
  // vertex shader runs (a vertex shaded again because the post-transform cache lost it counts
  // again) and fragment shader runs (drivers count differently: llvmpipe counts every pixel of
  // each 4 x 4 block a triangle touches, covered or not).
  std::uint64_t vertex_invocations = 0, fragment_invocations = 0;
};

// A track tile's stitched surface for the renderer (ruts, rims and tread as geometry): vertices
// relative to an origin near the tile (so 32-bit floats keep millimetres), 13 floats each: x, y,
// z, the normal, the offset from the untracked terrain [m] (shading: ruts darker, rims lighter),
// and the tread under it (render::TreadVertex: across, along, depth, width, direction x, y), which
// the shader draws as a normal map where tread_normals says the mesh is coarser than the tread.
// Only the cells of the tile where the tracks changed the surface are meshed (mask); in those the
// clipmap gives way to the mesh as its fade rises (set_track_fade), and draws the rest itself.
struct TrackTileMesh {
  std::uint64_t key = 0;
  double origin_x_m = 0, origin_y_m = 0, origin_z_m = 0;
  double x0_m = 0, y0_m = 0, x1_m = 0, y1_m = 0;  // the tile's rectangle, local metres
  // The rectangle in cells of cell_x_m x cell_y_m from (x0_m, y0_m), at most kCells a side, their
  // edges on the height grid's lines; bit cx of mask[cy]: the mesh draws cell (cx, cy) (its
  // triangles cover it exactly, with skirts along the edges it shares with cells it does not).
  static constexpr std::uint32_t kCells = 32;
  double cell_x_m = 0, cell_y_m = 0;
  std::array<std::uint32_t, kCells> mask{};
  std::uint64_t surface_triangles = 0;  // of the tile's whole surface, for comparison
  std::vector<float> vertices;
  std::vector<std::uint32_t> indices;
  static constexpr std::size_t kStride = 13;
  bool tread_normals = false;
  // The triangles grouped by where they lie (kBlocks x kBlocks squares of the rectangle, skirts
  // with their edge's triangle): index ranges and boxes (relative to the origin), so that the
  // renderer draws only the blocks in view. Empty: one block of everything.
  static constexpr std::uint32_t kBlocks = 8;
  struct Block {
    std::uint32_t first = 0, count = 0;  // index range
    float lo[3] = {0, 0, 0}, hi[3] = {0, 0, 0};
  };
  std::vector<Block> blocks;
};

struct TrackDrawStats {
  std::uint32_t tiles_resident = 0, tiles_drawn = 0;  // uploaded; drawn in the last frame (fade > 0)
  std::uint64_t triangles_drawn = 0;                  // in the last frame (the blocks in view)
  std::uint64_t bytes = 0;                            // of the uploaded meshes
};

class TerrainRenderer {
 public:
  // At most this many track tiles are drawn in a frame (the nearest with a fade).
  static constexpr std::size_t kMaxTrackTiles = 16;
  // The sky: the frame's clear colour (and the fog's), RGB in [0, 1].
  static constexpr std::array<float, 3> kSky = {0.62f, 0.74f, 0.88f};
  // Needs a current GlContext. Fails if the shaders do not compile (with the GL log).
  static Result<std::unique_ptr<TerrainRenderer>> create(const lod::Clipmap& clipmap, std::uint32_t width,
                                                         std::uint32_t height);
  ~TerrainRenderer();

  // The world's highest terrain [m], for the height colour ramp.
  void set_max_height(double max_m);
  // Track tiles as meshes (drawn by render() in place of the clipmap inside their rectangles):
  // upload (replacing the key's), drop, and the fade of each, 0 (the clipmap) to 1 (the mesh).
  void set_track_tile(const TrackTileMesh& tile);
  void drop_track_tile(std::uint64_t key);
  void set_track_fade(std::uint64_t key, float fade);
  // The tread pattern the track meshes' normal maps draw: across x along heights of unit depth
  // (-1 in a groove, 0 on a lug), row-major by along, repeating every period_m along the travel
  // (tracks::Tread). Until set, no tread is drawn.
  void set_tread_pattern(std::uint32_t across, std::uint32_t along, std::span<const float> heights, double period_m);
  TrackDrawStats track_stats() const;

  // Whether a sea surface is drawn (render_sea) over this world: the terrain then shows the sea
  // floor where it lies, instead of a flat sea at sea level.
  void set_sea_surface(bool drawn);

  // Draws the clipmap only over this rectangle (local metres x0, y0, x1, y1), or everywhere
  // (nullopt): the brute-force comparison at equal area.
  void set_region(const std::optional<std::array<double, 4>>& region);

  // Uploads what changed in the clipmap since the last call (it takes the clipmap's dirty rects:
  // one renderer a clipmap).
  void upload(lod::Clipmap& clipmap);
  // Draws the clipmap as last uploaded: call upload after each Clipmap::update and before this
  // (the blocks are culled by the clipmap's heights, which must be those on the GPU).
  FrameStats render(const lod::Clipmap& clipmap, const Camera& camera);
  Image read_pixels() const;

  // Runs the terrain vertex shader for every vertex of level `level` and returns the
  // camera-relative positions it computed (x, y, z triples), through transform feedback:
  // the GPU side of the CPU reference test.
  std::vector<float> capture_level_positions(const lod::Clipmap& clipmap, const Camera& camera, std::uint32_t level,
                                             std::vector<std::int32_t>* half_units = nullptr);

  // Draws airborne dust over the frame just rendered (no clear): points x, y, z relative to the
  // camera [m] and w, the voxel's extinction [1/m], each a voxel of voxel_m on a side, hidden
  // by the terrain in front of it, blended by its opacity 1 - exp(-w voxel_m).
  FrameStats render_dust(std::span<const float> points_xyzw, double voxel_m, const Camera& camera);

  // Draws the sea over the frame just rendered (no clear): vertices x, y, z relative to the
  // camera [m], the normal and a foam weight (7 floats, ocean::SurfaceMesh), triangles. The
  // terrain's depth hides it behind the shore; Fresnel, sun glint, foam, translucent looking down.
  FrameStats render_sea(std::span<const float> vertices, std::span<const std::uint32_t> indices, const Camera& camera);
  // Draws meshes (ships) over the frame just rendered: vertices x, y, z relative to the camera
  // and the normal (6 floats), triangles, one colour, lit by the terrain's sun. Draw them before
  // the sea, whose surface then hides what lies under the water.
  FrameStats render_objects(std::span<const float> vertices, std::span<const std::uint32_t> indices, const Camera& camera,
                            const std::array<float, 3>& colour);

  // Draws a full-resolution mesh (brute force): positions relative to the camera, triangles.
  FrameStats render_mesh(const std::vector<float>& positions, const std::vector<std::uint32_t>& indices,
                         const Camera& camera);

 private:
  struct Impl;
  explicit TerrainRenderer(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

// The source of a shader: the copy baked in at build time, or the file of the same name in
// $FURROW_SHADER_DIR when that is set (for development).
std::string shader_source(const std::string& name);

}  // namespace furrow::render

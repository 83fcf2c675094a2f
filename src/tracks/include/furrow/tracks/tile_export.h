#pragma once
// A level-0 tile's surface with its stitched tracks, as `furrow db mesh` writes it and a renderer
// uploads it: one mesh, in the tile's local frame (positions relative to its south-west corner),
// float-safe (check_track_tile proves that frame's 32-bit floats are a height field, which db
// verify runs on every tracks tile), and placed in world or CRS coordinates only when written.

#include <cstdint>
#include <string>
#include <vector>

#include "furrow/terrain_db/database.h"
#include "furrow/terrain_db/result.h"
#include "furrow/tracks/mesh_io.h"
#include "furrow/tracks/stitch.h"
#include "furrow/tracks/track_tile.h"

namespace furrow::tracks {

struct TileSurface {
  tdb::TileId id;
  TriMesh mesh;                       // local frame [m]
  std::vector<std::uint8_t> label;    // per triangle: 0 the grid's, 1 terrain the tracks cut, 2 under the patches
  // Per vertex, the tread under it (tread_points; empty when no patch has one): the pattern that
  // prints there is Tread::chevron, depth_m deep.
  std::vector<TreadPoint> tread;
  std::uint32_t width = 0, height = 0;  // the tile's samples (fewer at the world's east and north edges)
  double spacing_x_m = 1, spacing_y_m = 1;
  double corner_x_m = 0, corner_y_m = 0;  // the south-west corner in the world's frame (metres from sample 0, 0)
  // The corner in the world's CRS, when that CRS counts in metres (imported DEMs; geographic
  // ones are resampled to UTM); else the world frame's corner. crs: which of the two it is.
  double placed_x = 0, placed_y = 0;
  bool crs = false;
  bool has_tracks = false;
  // The patch edges of this mesh, for a tile stored coarser than its resolution: the resolution,
  // or what the mesh was refined to, or kCoarseEdge_m as stored (0: a tile stored final, or none).
  double resolution_m = 0;
  double tile_resolution_m = 0;  // the tile's own (TrackTile::refine_m): what refining can reach
  // Refined by an EdgeField (resolution_m then says kCoarseEdge_m, the longest; the tread is in
  // `tread`, for a normal map, at every edge length).
  bool graded = false;
  std::uint32_t edges_left_long = 0;  // see TileMesh
  std::uint64_t stitched_triangles() const;
};

// Reads the tile's heights and tracks and builds its surface (the tracks refined to their
// resolution; refine false: the stored mesh as it is, stitched at kCoarseEdge_m for fine
// resolutions: a renderer's far level of detail). Fails on a tile that is not level 0 of the
// world, or on bad stored tiles.
// refine_edge_m: refined only to that edge where it is coarser than the tile's resolution
// (tile_mesh), the tread then left to a normal map.
Result<TileSurface> read_tile_surface(tdb::TerrainDb& db, tdb::TileId id, bool refine = true, double refine_edge_m = 0);
// The same with the patches refined graded by place (tile_mesh with an EdgeField, in the world
// frame's metres: graded_tile_mesh): a renderer's level of detail inside the tile.
Result<TileSurface> read_graded_tile_surface(tdb::TerrainDb& db, tdb::TileId id, const EdgeField& edge_at);

// The triangles the tracks cut (label != 0) with their vertices.
TriMesh tracks_part(const TileSurface& surface);

struct SurfaceWrite {
  MeshPrecision precision = MeshPrecision::kLocalFloat;
  std::uint64_t vertices = 0, triangles = 0;
  double origin_x = 0, origin_y = 0;  // what the file's positions are relative to
};

// The mesh (or its tracks part) with its positions exactly as a file of that precision holds
// them, placed at the surface's CRS (or world) corner or not: the whole surface must be a height
// field with the tile's border, the tracks part must have every triangle counter-clockwise.
Status check_as_held(const TileSurface& surface, MeshPrecision precision, bool placed, bool tracks_only);

// Writes the surface (or its tracks part only) to `path`, in the tile's frame or placed at its
// CRS (or world) corner (write_mesh says how each format holds that), after checking the mesh
// exactly as the file holds it (check_as_held). Never writes a mesh that fails (kCorrupt).
Result<SurfaceWrite> write_tile_surface(const TileSurface& surface, const std::string& path, bool placed, bool tracks_only);

}  // namespace furrow::tracks

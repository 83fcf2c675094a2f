#pragma once
// A track tile's stitched surface made ready for the renderer (TrackTileMesh): what `furrow fly`
// draws near the camera in place of the clipmap.

#include <cstdint>
#include <functional>
#include <span>

#include "furrow/mesh/mesh.h"
#include "furrow/render/terrain_renderer.h"

namespace furrow::render {

// Where a tile's surface lies: its south-west corner in the local frame, the height grid's
// spacing and the tile's samples (its rectangle is (width - 1) x (height - 1) grid cells).
struct TrackTileFrame {
  double corner_x_m = 0, corner_y_m = 0;
  double spacing_x_m = 1, spacing_y_m = 1;
  std::uint32_t width = 2, height = 2;
};

// The tread under a surface vertex, for the normal map the renderer draws it with where the mesh
// is coarser than the tread (tracks::TreadPoint, in the floats the shader takes): across the rut
// floor (0 at its left edge, 1 at its right seen along the travel), the distance along the
// travel [m] (wrapped by the caller to a whole number of pattern periods, so that a float keeps
// its precision), the pattern's depth there [m] (0: none), the floor's width [m] and the travel's
// direction (unit).
struct TreadVertex {
  float across = 0, along_m = 0, depth_m = 0, width_m = 1, dir_x = 1, dir_y = 0;
};

// From a tile's surface mesh (positions relative to the tile's south-west corner, as
// tracks::TileSurface holds them, z in metres; it must cover the tile's rectangle, as a stitched
// surface does): the part of it in the cells where the tracks changed the surface, as the
// renderer draws it. A triangle is the terrain's own when its corners are grid samples of one grid
// cell at the untracked height (terrain_z, the grid surface at a point of the tile's frame); every
// other triangle marks the cells it overlaps, widened by one grid spacing (the clipmap's
// interpolation reaches that far). The mesh keeps every triangle of a marked cell, so it covers
// the marked cells exactly and the clipmap draws the rest. Per vertex: the area-weighted normal
// and the offset from the untracked terrain; a skirt hangs skirt_m below every border edge of
// the part kept (the tile's border and the marked cells' edges against unmarked ones), so that
// where it meets a coarser clipmap level no crack opens. The origin is the corner at the tile's
// lowest height. A surface the tracks did not change gives an empty mesh and mask. tread: per
// surface vertex (or empty: no tread), carried into the vertices (their tread attributes).
TrackTileMesh make_track_tile_mesh(std::uint64_t key, const mesh::TriMesh& surface, const TrackTileFrame& frame,
                                   const std::function<double(double, double)>& terrain_z, double skirt_m = 0.5,
                                   std::span<const TreadVertex> tread = {});

}  // namespace furrow::render

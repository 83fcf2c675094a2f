#pragma once
// A track tile's stitched surface made ready for the renderer (TrackTileMesh): what `furrow fly`
// draws near the camera in place of the clipmap.

#include <cstdint>
#include <functional>

#include "furrow/mesh/mesh.h"
#include "furrow/render/terrain_renderer.h"

namespace furrow::render {

// From a tile's surface mesh (positions relative to the tile's south-west corner, as
// tracks::TileSurface holds them, z in metres): vertex normals (area-weighted), each vertex's
// offset from the untracked terrain (terrain_z at a point of the tile's frame: its grid
// surface), and a skirt hanging skirt_m below every border edge (edges of one triangle), so that
// where the tile meets a coarser clipmap level no crack opens. The origin is the corner at the
// tile's lowest height; the rectangle is the corner plus (width_m, height_m).
TrackTileMesh make_track_tile_mesh(std::uint64_t key, const mesh::TriMesh& surface, double corner_x_m, double corner_y_m, double width_m,
                                   double height_m, const std::function<double(double, double)>& terrain_z, double skirt_m = 0.5);

}  // namespace furrow::render

#include "furrow/tracks/tile_export.h"

#include <cmath>
#include <functional>

#include "furrow/tracks/mesh_check.h"
#include "furrow/tracks/track_tile.h"

namespace furrow::tracks {

std::uint64_t TileSurface::stitched_triangles() const {
  std::uint64_t n = 0;
  for (std::uint8_t l : label) n += l != 0;
  return n;
}

namespace {

// How read_tile_surface refines: to one edge (refine, refine_edge_m) or graded by a field.
struct Refinement {
  bool refine = true;
  double edge_m = 0;
  const EdgeField* field = nullptr;
};

Result<TileSurface> read_surface(tdb::TerrainDb& db, tdb::TileId id, const Refinement& how) {
  const tdb::LevelGrid g = db.grid(0);
  if (id.level != 0 || !g.contains(id))
    return make_error(ErrorCode::kInvalidArgument, "tile " + id.to_string() + " is not a level-0 tile of this world");
  const tdb::WorldMeta& m = db.meta();
  TileSurface s;
  s.id = id;
  s.width = g.tile_width(id.x);
  s.height = g.tile_height(id.y);
  s.spacing_x_m = m.spacing_x_m;
  s.spacing_y_m = m.spacing_y_m;
  s.corner_x_m = g.tile_first(id.x) * m.spacing_x_m;
  s.corner_y_m = g.tile_first(id.y) * m.spacing_y_m;
  const bool metres = !m.crs_wkt.empty() && std::abs(m.crs_spacing_x - m.spacing_x_m) <= 1e-9 * m.spacing_x_m &&
                      std::abs(m.crs_spacing_y - m.spacing_y_m) <= 1e-9 * m.spacing_y_m;
  s.crs = metres;
  s.placed_x = metres ? m.origin_x + g.tile_first(id.x) * m.crs_spacing_x : s.corner_x_m;
  s.placed_y = metres ? m.origin_y + g.tile_first(id.y) * m.crs_spacing_y : s.corner_y_m;
  auto h = db.read_height(id);
  if (!h) return std::move(h).error();
  const std::vector<float> heights = tile_heights_m(*h);
  auto blob = db.read_blob(tdb::Layer::kTracks, id);
  if (!blob) {
    if (blob.error().code != ErrorCode::kNotFound) return std::move(blob).error();
    s.mesh = grid_mesh(heights, h->width, h->height, m.spacing_x_m, m.spacing_y_m);  // local already
    s.label.assign(s.mesh.triangles.size(), 0);
    return s;
  }
  auto tile = decode_track_tile(*blob);
  if (!tile) return make_error(tile.error().code, "tracks tile " + id.to_string() + ": " + tile.error().message);
  if (tile->cells + 1 != h->width || h->width != h->height)
    return make_error(ErrorCode::kCorrupt, "tracks tile " + id.to_string() + " does not match its height tile (db verify names such tiles)");
  // Refined to the tile's resolution (or not, or graded), float-safe.
  TileMesh tm = how.field ? graded_tile_mesh(*tile, heights, *how.field) : tile_mesh(*tile, heights, how.refine, how.edge_m);
  s.graded = how.field != nullptr && tile->refine_m > 0;
  s.resolution_m = tile->refine_m > 0 ? (how.refine && !how.field ? std::min(std::max(tile->refine_m, how.edge_m), kCoarseEdge_m) : kCoarseEdge_m) : 0;
  // Where the mesh is too coarse for the tread (or graded, the tread left out at every edge),
  // where it lies under each vertex (world positions, as the patches are), for a renderer's
  // normal map.
  if (s.resolution_m > kTreadEdge_m || s.graded) s.tread = tread_points(*tile, tm.mesh);
  // Into the tile's frame, as check_track_tile rounds it.
  for (Vec3& v : tm.mesh.vertices) v.x -= tile->origin_x, v.y -= tile->origin_y;
  s.mesh = std::move(tm.mesh);
  s.label = std::move(tm.label);
  s.has_tracks = true;
  s.tile_resolution_m = tile->refine_m;
  s.edges_left_long = tm.edges_left_long;
  return s;
}

}  // namespace

Result<TileSurface> read_tile_surface(tdb::TerrainDb& db, tdb::TileId id, bool refine, double refine_edge_m) {
  return read_surface(db, id, {refine, refine_edge_m, nullptr});
}

Result<TileSurface> read_graded_tile_surface(tdb::TerrainDb& db, tdb::TileId id, const EdgeField& edge_at) {
  return read_surface(db, id, {true, 0, &edge_at});
}

TriMesh tracks_part(const TileSurface& s) {
  TriMesh out;
  std::vector<std::uint32_t> remap(s.mesh.vertices.size(), ~0u);
  for (std::size_t t = 0; t < s.mesh.triangles.size(); ++t) {
    if (s.label[t] == 0) continue;
    std::array<std::uint32_t, 3> tri{};
    for (std::size_t k = 0; k < 3; ++k) {
      std::uint32_t& v = remap[s.mesh.triangles[t][k]];
      if (v == ~0u) v = static_cast<std::uint32_t>(out.vertices.size()), out.vertices.push_back(s.mesh.vertices[s.mesh.triangles[t][k]]);
      tri[k] = v;
    }
    out.triangles.push_back(tri);
  }
  return out;
}

MeshPlacement placement(const TileSurface& s, bool placed) { return placed ? MeshPlacement{s.placed_x, s.placed_y} : MeshPlacement{}; }

Status check_as_held(const TileSurface& s, MeshPrecision precision, bool placed, bool tracks_only) {
  const MeshPlacement at = placement(s, placed);
  // The positions exactly as the file holds them.
  std::function<Point2(double, double)> held;
  switch (precision) {
    case MeshPrecision::kLocalFloat:
    case MeshPrecision::kLocalFloatNodes:
      held = [](double x, double y) { return Point2{float_rounded(x), float_rounded(y)}; };
      break;
    case MeshPrecision::kWorldDouble:
      held = [&](double x, double y) { return Point2{at.origin_x + x, at.origin_y + y}; };
      break;
    case MeshPrecision::kWorldFloat:
      held = [&](double x, double y) { return Point2{float_rounded(at.origin_x + x), float_rounded(at.origin_y + y)}; };
      break;
  }
  TriMesh as_held = tracks_only ? tracks_part(s) : s.mesh;
  for (Vec3& v : as_held.vertices) {
    const Point2 p = held(v.x, v.y);
    v = {p.x, p.y, precision == MeshPrecision::kWorldDouble ? v.z : float_rounded(v.z)};
  }
  static constexpr const char* kHeld[] = {"32-bit floats in the tile's frame", "doubles in world coordinates",
                                          "32-bit floats in the tile's frame", "32-bit floats in world coordinates"};
  const std::string what = "tile " + s.id.to_string() + ": the mesh as " + kHeld[static_cast<int>(precision)];
  if (tracks_only) {
    for (std::size_t t = 0; t < as_held.triangles.size(); ++t) {
      const auto& c = as_held.triangles[t];
      const Vec3 &a = as_held.vertices[c[0]], &b = as_held.vertices[c[1]], &d = as_held.vertices[c[2]];
      if (orient2d(a.x, a.y, b.x, b.y, d.x, d.y) <= 0)
        return make_error(ErrorCode::kCorrupt, what + " has triangle " + std::to_string(t) + " turned over" +
                                                   (precision == MeshPrecision::kWorldFloat ? " (STL holds 32-bit floats only: write .obj, .ply or .gltf)" : ""));
    }
    return Status::Ok();
  }
  std::vector<Segment2> border = mesh::grid_border(s.width, s.height, s.spacing_x_m, s.spacing_y_m);
  for (Segment2& e : border) e = {held(e.a.x, e.a.y), held(e.b.x, e.b.y)};
  if (const MeshReport rep = check_height_field(as_held, border); !rep.ok)
    return make_error(ErrorCode::kCorrupt, what + " fails the check: " + rep.message +
                                               (precision == MeshPrecision::kWorldFloat ? " (STL holds 32-bit floats only: write .obj, .ply or .gltf)" : ""));
  return Status::Ok();
}

Result<SurfaceWrite> write_tile_surface(const TileSurface& s, const std::string& path, bool placed, bool tracks_only) {
  if (exporter_for(path).empty())
    return make_error(ErrorCode::kInvalidArgument, path + ": unknown mesh format (.obj, .ply, .gltf, .glb, .stl)");
  if (tracks_only && !s.has_tracks)
    return make_error(ErrorCode::kNotFound, "tile " + s.id.to_string() + " has no tracks (drive over it first: furrow drive)");
  const MeshPlacement at = placement(s, placed);
  SurfaceWrite w;
  w.precision = precision_for(path, at);
  w.origin_x = at.origin_x, w.origin_y = at.origin_y;
  if (auto st = check_as_held(s, w.precision, placed, tracks_only); !st) return std::move(st).error();
  const TriMesh mesh = tracks_only ? tracks_part(s) : s.mesh;
  if (auto st = write_mesh(mesh, path, at); !st) return std::move(st).error();
  w.vertices = mesh.vertices.size();
  w.triangles = mesh.triangles.size();
  return w;
}

}  // namespace furrow::tracks

#pragma once
// Triangle meshes in and out through assimp: OBJ, PLY (ASCII or binary), glTF 2 (.gltf, .glb),
// STL. assimp stores positions as 32-bit floats, so a mesh far from its origin loses precision in
// its formats; meshes are written local, with a placement for world coordinates (see write_mesh).

#include <cstdint>
#include <span>
#include <string>

#include "furrow/terrain_db/result.h"
#include "furrow/mesh/mesh.h"

namespace furrow::mesh {

// The assimp exporter id for a path's extension ("obj", "ply", "plyb" for .plyb... see the .cpp);
// empty for an extension it does not write.
std::string exporter_for(const std::string& path);

// Where a mesh written in a local frame lies: its origin in world (CRS) coordinates.
struct MeshPlacement {
  double origin_x = 0, origin_y = 0;
  bool placed() const { return origin_x != 0 || origin_y != 0; }
};

// How each format holds what write_mesh writes.
enum class MeshPrecision {
  kLocalFloat,       // 32-bit floats in the mesh's own frame (no placement)
  kWorldDouble,      // OBJ, PLY placed: world coordinates as 64-bit floats (decimal in OBJ)
  kLocalFloatNodes,  // glTF placed: the local mesh in 32-bit floats under nodes that translate it
  kWorldFloat,       // STL placed: world coordinates as 32-bit floats (STL holds nothing else)
};
MeshPrecision precision_for(const std::string& path, const MeshPlacement& at);
// "local-float32", "world-float64", "local-float32+node-translation", "world-float32".
const char* to_string(MeshPrecision precision) noexcept;

// Writes one mesh (with per-vertex normals, facing up), z up. Fails on an unknown extension or an
// I/O error. With a placement: OBJ and PLY hold world coordinates as doubles (written by furrow:
// Debian's assimp holds floats only), glTF keeps the mesh local and puts the origin in its
// nodes' translations (split in two floats, hi + lo, so that the sum holds the origin to
// micrometres at 10^7 m), STL holds world floats. glTF's own frame is y up: its root node turns
// the z-up mesh so (a rotation of -90 degrees about x), so Blender and engines show it flat.
// Every format is written whole beside PATH first (PATH.partial, or a folder .NAME.partial for
// what assimp writes, with its companions: a glTF's .bin, an OBJ's .mtl) and renamed over PATH
// when whole: a failed write leaves the file that was there.
Status write_mesh(const TriMesh& mesh, const std::string& path, const MeshPlacement& at = {});

// Reads every mesh in the file as triangles, welding vertices at the same position (assimp keeps
// one copy per face corner when normals or texture coordinates differ). Fails on a missing or
// unreadable file, a file without triangles, or non-finite positions. Positions are the meshes'
// own, as 32-bit floats: node transforms are not applied (a placed glTF reads back local and z
// up, as written; another tool's glTF comes back in its own frame, y up), and world doubles in
// furrow's placed OBJ and PLY read back rounded to floats.
Result<TriMesh> read_mesh(const std::string& path);

}  // namespace furrow::mesh

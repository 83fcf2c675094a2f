#pragma once
// Triangle meshes in and out through assimp: OBJ, PLY (ASCII or binary), glTF 2 (.gltf, .glb),
// STL. assimp stores positions as 32-bit floats, so a mesh far from its origin loses precision in
// any of these formats; write meshes in local coordinates where that matters.

#include <cstdint>
#include <span>
#include <string>

#include "furrow/terrain_db/result.h"
#include "furrow/tracks/stitch.h"

namespace furrow::tracks {

// The assimp exporter id for a path's extension ("obj", "ply", "plyb" for .plyb... see the .cpp);
// empty for an extension it does not write.
std::string exporter_for(const std::string& path);

// Writes one mesh (with per-vertex normals, facing up). Fails on an unknown extension or an I/O error.
Status write_mesh(const TriMesh& mesh, const std::string& path);

// Reads every mesh in the file as triangles, welding vertices at the same position (assimp keeps
// one copy per face corner when normals or texture coordinates differ). Fails on a missing or
// unreadable file, a file without triangles, or non-finite positions.
Result<TriMesh> read_mesh(const std::string& path);

}  // namespace furrow::tracks

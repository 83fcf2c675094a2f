#pragma once
// Meshes in and out (furrow/mesh/mesh_io.h), as the tracks module names them.

#include "furrow/mesh/mesh_io.h"

namespace furrow::tracks {

using mesh::exporter_for;
using mesh::MeshPlacement;
using mesh::MeshPrecision;
using mesh::precision_for;
using mesh::read_mesh;
using mesh::to_string;
using mesh::write_mesh;

}  // namespace furrow::tracks

#pragma once
// The mesh checks (furrow/mesh/mesh.h: check_height_field, cgal_check), as the tracks module names them.

#include "furrow/mesh/mesh.h"
#include "furrow/tracks/stitch.h"

namespace furrow::tracks {

using mesh::border_edges;
using mesh::cgal_check;
using mesh::check_height_field;
using mesh::MeshReport;
using mesh::Segment2;

}  // namespace furrow::tracks

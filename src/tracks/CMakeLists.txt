# tracks: patch quads and their fine meshes (rut, rims, tread), the stitcher that cuts them into
# the terrain mesh, and its checks. CGAL stays in cgal_check.cpp (and is private to this module).
find_package(CGAL REQUIRED)
find_package(assimp REQUIRED)
furrow_module(tracks SOURCES src/patch.cpp src/orient.cpp src/stitch.cpp src/stitch_arrangement.cpp src/stitch_triangulate.cpp src/output_repair.cpp src/classify.cpp src/mesh_check.cpp src/cgal_check.cpp src/mesh_io.cpp src/tile_export.cpp src/single_quad.cpp src/track_tile.cpp src/track_codec.cpp src/refine.cpp
  PUBLIC furrow::terramechanics)
target_link_libraries(furrow_tracks PRIVATE CGAL::CGAL assimp::assimp zstd::libzstd_shared ZLIB::ZLIB)

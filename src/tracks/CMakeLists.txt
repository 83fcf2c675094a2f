# tracks: patch quads and their fine meshes (rut, rims, tread), the stitcher that cuts them into
# the terrain mesh (the meshes, their checks and I/O are the mesh module's).
furrow_module(tracks SOURCES src/patch.cpp src/stitch.cpp src/stitch_arrangement.cpp src/stitch_triangulate.cpp src/output_repair.cpp src/classify.cpp src/tile_export.cpp src/single_quad.cpp src/track_tile.cpp src/cover.cpp src/track_codec.cpp src/refine.cpp src/relief.cpp
  PUBLIC furrow::terramechanics furrow::mesh)
target_link_libraries(furrow_tracks PRIVATE zstd::libzstd_shared ZLIB::ZLIB)

# tracks: patch quads and their fine meshes (rut, rims, tread), the stitcher that cuts them into
# the terrain mesh, and its checks.
furrow_module(tracks SOURCES src/patch.cpp src/orient.cpp src/stitch.cpp src/mesh_check.cpp PUBLIC furrow::terramechanics)

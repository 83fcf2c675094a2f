# tracks: patch quads and their fine meshes (rut, rims, tread). The stitcher and its CGAL check
# come here too (issue 5).
furrow_module(tracks SOURCES src/patch.cpp PUBLIC furrow::terramechanics)

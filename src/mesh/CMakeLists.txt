# mesh: triangle meshes over the xy-plane (furrow/mesh/mesh.h), exact orientation, the height-field
# check and CGAL's (cgal_check.cpp: CGAL stays in that one translation unit, private), and mesh I/O
# through assimp (furrow/mesh/mesh_io.h).
find_package(CGAL REQUIRED)
find_package(assimp REQUIRED)
furrow_module(mesh SOURCES src/orient.cpp src/grid_mesh.cpp src/mesh_check.cpp src/cgal_check.cpp src/mesh_io.cpp
  PUBLIC furrow::terrain_db)
target_link_libraries(furrow_mesh PRIVATE CGAL::CGAL assimp::assimp)
# Out of the unity batches: CGAL's headers then reach no other file, and an edit elsewhere in the
# module does not compile CGAL again.
set_source_files_properties(src/cgal_check.cpp PROPERTIES SKIP_UNITY_BUILD_INCLUSION ON)

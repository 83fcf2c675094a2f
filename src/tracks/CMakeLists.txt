# tracks: patch quads and their fine meshes (rut, rims, tread). The stitcher and its CGAL check
# come here too (issue 5).
add_library(furrow_tracks src/patch.cpp)
add_library(furrow::tracks ALIAS furrow_tracks)
set_target_properties(furrow_tracks PROPERTIES EXPORT_NAME tracks)
target_include_directories(furrow_tracks PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(furrow_tracks PUBLIC furrow::terramechanics)
furrow_target_warnings(furrow_tracks)
install(TARGETS furrow_tracks EXPORT furrowTargets ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(DIRECTORY include/furrow DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})

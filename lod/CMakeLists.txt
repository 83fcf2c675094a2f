# lod: geometry clipmaps fed from pager tiles (CPU data, no GL).
add_library(furrow_lod src/clipmap.cpp)
add_library(furrow::lod ALIAS furrow_lod)
set_target_properties(furrow_lod PROPERTIES EXPORT_NAME lod)
target_include_directories(furrow_lod PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(furrow_lod PUBLIC furrow::streaming)
furrow_target_warnings(furrow_lod)
install(TARGETS furrow_lod EXPORT furrowTargets ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(DIRECTORY include/furrow DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})

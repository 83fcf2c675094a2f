# streaming: the quadtree tile pager (cache under a byte budget, priorities, workers, write-back).
add_library(furrow_streaming src/pager.cpp)
add_library(furrow::streaming ALIAS furrow_streaming)
set_target_properties(furrow_streaming PROPERTIES EXPORT_NAME streaming)
target_include_directories(furrow_streaming PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(furrow_streaming PUBLIC furrow::terrain_db Threads::Threads)
furrow_target_warnings(furrow_streaming)
install(TARGETS furrow_streaming EXPORT furrowTargets ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(DIRECTORY include/furrow DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})

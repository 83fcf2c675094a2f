# vehicles: specs, presets, routes and the fixed-step simulation on the paged surface.
add_library(furrow_vehicles src/vehicle.cpp)
add_library(furrow::vehicles ALIAS furrow_vehicles)
set_target_properties(furrow_vehicles PROPERTIES EXPORT_NAME vehicles)
target_include_directories(furrow_vehicles PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(furrow_vehicles PUBLIC furrow::terramechanics furrow::streaming)
furrow_target_warnings(furrow_vehicles)
install(TARGETS furrow_vehicles EXPORT furrowTargets ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(DIRECTORY include/furrow DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})

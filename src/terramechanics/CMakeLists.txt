# terramechanics: soils (Bekker-Wong), sinkage, multi-pass, rut profile, rims. No dependencies
# beyond terrain-db's Result.
add_library(furrow_terramechanics src/soil.cpp src/sinkage.cpp)
add_library(furrow::terramechanics ALIAS furrow_terramechanics)
set_target_properties(furrow_terramechanics PROPERTIES EXPORT_NAME terramechanics)
target_include_directories(furrow_terramechanics PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(furrow_terramechanics PUBLIC furrow::terrain_db)
furrow_target_warnings(furrow_terramechanics)
install(TARGETS furrow_terramechanics EXPORT furrowTargets ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(DIRECTORY include/furrow DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})

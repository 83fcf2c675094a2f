find_package(GDAL CONFIG REQUIRED)
find_package(CLI11 CONFIG REQUIRED)
find_package(nlohmann_json 3 CONFIG REQUIRED)

# preprocess: synthetic worlds and the GDAL adapters (the only module that sees GDAL).
add_library(furrow_preprocess
  preprocess/src/synth.cpp
  preprocess/src/gdal_support.cpp
  preprocess/src/import.cpp
  preprocess/src/export.cpp
  preprocess/src/relief_png.cpp
  preprocess/src/soil_raster.cpp
  preprocess/src/sample_raster.cpp)
add_library(furrow::preprocess ALIAS furrow_preprocess)
set_target_properties(furrow_preprocess PROPERTIES EXPORT_NAME preprocess)
target_include_directories(furrow_preprocess PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/preprocess/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(furrow_preprocess PUBLIC furrow::terrain_db PRIVATE GDAL::GDAL)
furrow_target_warnings(furrow_preprocess)

# The furrow program.
add_executable(furrow furrow/main.cpp furrow/commands_db.cpp furrow/commands_demo.cpp furrow/commands_fly.cpp furrow/commands_stitch.cpp furrow/commands_drive.cpp furrow/commands_layers.cpp furrow/commands_wheel.cpp furrow/commands_dust.cpp furrow/commands_ship.cpp furrow/commands_sea.cpp furrow/flythrough.cpp)
target_link_libraries(furrow PRIVATE furrow::ships furrow::dust furrow::vehicles furrow::tracks furrow::preprocess furrow::render furrow::lod furrow::streaming furrow::terrain_db CLI11::CLI11 nlohmann_json::nlohmann_json)
furrow_target_warnings(furrow)

install(TARGETS furrow_preprocess EXPORT furrowTargets ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(DIRECTORY preprocess/include/furrow DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(TARGETS furrow RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

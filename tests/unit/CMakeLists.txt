add_executable(furrow_tests
  test_height_codec.cpp
  test_database.cpp
  test_preprocess.cpp
  test_cli.cpp
  test_pager.cpp
  test_clipmap.cpp
  test_terramechanics.cpp
  test_patch.cpp
  test_vehicles.cpp
  test_stitch.cpp
  test_track_tile.cpp
  test_layer_golden.cpp
  test_drive.cpp
  test_layer_registry.cpp)
find_package(GDAL CONFIG REQUIRED)
find_package(nlohmann_json 3 CONFIG REQUIRED)
target_link_libraries(furrow_tests PRIVATE furrow::terrain_db furrow::streaming furrow::lod furrow::terramechanics furrow::tracks furrow::vehicles furrow::preprocess GTest::gtest_main
  SQLite::SQLite3 ZLIB::ZLIB GDAL::GDAL nlohmann_json::nlohmann_json)
target_compile_definitions(furrow_tests PRIVATE
  FURROW_TEST_DATA_DIR="${PROJECT_SOURCE_DIR}/tests/data"
  FURROW_BINARY="$<TARGET_FILE:furrow>")
add_dependencies(furrow_tests furrow)
furrow_target_warnings(furrow_tests)
gtest_discover_tests(furrow_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 300)

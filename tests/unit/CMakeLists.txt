# Unit tests: one binary per module, linking only that module and what it depends on, so a
# module's tests build and run without waiting for the furrow program (test_cli alone needs it).
find_package(GDAL CONFIG REQUIRED)
find_package(nlohmann_json 3 CONFIG REQUIRED)

# furrow_unit_tests(<module> SOURCES <src>... LIBS <targets>...)
function(furrow_unit_tests module)
  cmake_parse_arguments(T "" "" "SOURCES;LIBS" ${ARGN})
  set(target furrow_tests_${module})
  add_executable(${target} ${T_SOURCES})
  target_link_libraries(${target} PRIVATE ${T_LIBS} GTest::gtest_main)
  target_compile_definitions(${target} PRIVATE FURROW_TEST_DATA_DIR="${PROJECT_SOURCE_DIR}/tests/data")
  furrow_target_warnings(${target})
  gtest_discover_tests(${target} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 300 LABELS ${module})
endfunction()

furrow_unit_tests(terrain_db SOURCES test_height_codec.cpp test_database.cpp
  LIBS furrow::terrain_db SQLite::SQLite3 ZLIB::ZLIB)
furrow_unit_tests(preprocess SOURCES test_preprocess.cpp
  LIBS furrow::preprocess GDAL::GDAL)
furrow_unit_tests(streaming SOURCES test_pager.cpp
  LIBS furrow::streaming furrow::preprocess)
furrow_unit_tests(lod SOURCES test_clipmap.cpp
  LIBS furrow::lod furrow::preprocess)
# The mesh module alone: no physics, no tracks (assimp's files, the checks, exact orientation).
furrow_unit_tests(mesh SOURCES test_mesh.cpp
  LIBS furrow::mesh nlohmann_json::nlohmann_json)
furrow_unit_tests(terramechanics SOURCES test_terramechanics.cpp test_wheel.cpp test_soil_map.cpp
  LIBS furrow::terramechanics)
# The tracks module, and the layer registry and golden blobs of every layer (tracks registers its
# layer beside terrain-db's own).
furrow_unit_tests(tracks SOURCES test_patch.cpp test_stitch.cpp test_track_tile.cpp test_relief.cpp test_layer_golden.cpp test_layer_registry.cpp
  LIBS furrow::tracks)
furrow_unit_tests(vehicles SOURCES test_vehicles.cpp test_drive.cpp
  LIBS furrow::vehicles)
# Worlds on a PostgreSQL server (each test process starts a private one: pg_server.h).
furrow_unit_tests(shared_world SOURCES test_shared_world.cpp
  LIBS furrow::vehicles furrow::streaming)
furrow_unit_tests(ocean SOURCES test_ocean.cpp
  LIBS furrow::ocean)
furrow_unit_tests(ships SOURCES test_ships.cpp
  LIBS furrow::ships furrow::ocean furrow::streaming)
furrow_unit_tests(dust SOURCES test_dust.cpp
  LIBS furrow::dust furrow::tracks)
# The furrow program end to end.
furrow_unit_tests(cli SOURCES test_cli.cpp
  LIBS furrow::dust furrow::ocean furrow::tracks furrow::preprocess furrow::render SQLite::SQLite3 GDAL::GDAL nlohmann_json::nlohmann_json)
target_compile_definitions(furrow_tests_cli PRIVATE FURROW_TESTS_KNOW_DUST FURROW_BINARY="$<TARGET_FILE:furrow>" FURROW_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  # Khronos' glTF-Validator, where scripts/furrow-setup test fetched it (FURROW_GLTF_VALIDATOR overrides)
  FURROW_GLTF_VALIDATOR_DIR="${PROJECT_SOURCE_DIR}/build/tools/gltf-validator/package")
add_dependencies(furrow_tests_cli furrow)
target_include_directories(furrow_tests_cli PRIVATE ${PROJECT_SOURCE_DIR}/tools/furrow)  # its header-only parts (camera paths)

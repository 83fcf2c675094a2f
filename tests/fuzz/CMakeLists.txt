# Fuzz targets for the decoders (STYLE.md: a fuzz target for every decoder).
#   fuzz_height_codec  arbitrary bytes into read_height_header / decode_height_tile
#   fuzz_soil          arbitrary bytes into decode_soil_tile
#   fuzz_relief        arbitrary bytes into decode_relief_tile
#   fuzz_tracks        arbitrary bytes into decode_track_tile (the tracks codec alone)
#   fuzz_database      arbitrary bytes as a world file into TerrainDb::open and verify_world
#   fuzz_dust          arbitrary bytes into decode_dust_tile (the dust layer's codec alone)
#   fuzz_ocean         arbitrary bytes into decode_ocean_tile (the ocean layer's codec alone)
#   fuzz_track_patches arbitrary bytes into decode_patch_set (the track_patches layer's codec)
#
# Each entry point is always built into <name>_regress as well: a plain executable (any compiler,
# no libFuzzer, regress_main.cpp) that CTest runs over inputs generated from the public API, and
# that runs crash reproducers or a corpus given on its command line. With FURROW_FUZZ=ON (clang,
# the fuzz preset) the libFuzzer targets are built too, against an instrumented copy of
# terrain-db so that coverage reaches the decoders, and CTest also runs the generated seeds once
# through them (ASan + UBSan, no mutation):
#   cmake --preset fuzz && cmake --build build/fuzz --target fuzz_height_codec fuzz_database -j2
#   build/fuzz/tests/fuzz/fuzz_height_codec_regress --write-seeds build/fuzz/corpus/height_codec
#   build/fuzz/tests/fuzz/fuzz_height_codec build/fuzz/corpus/height_codec -max_total_time=30

set(furrow_fuzz_targets fuzz_height_codec fuzz_soil fuzz_relief fuzz_tracks fuzz_track_patches fuzz_database fuzz_dust fuzz_ocean)
set(fuzz_height_codec_libs ZLIB::ZLIB)        # the CRC fix-up
set(fuzz_database_libs SQLite::SQLite3)       # compacting the seed worlds
set(fuzz_tracks_regress_libs furrow::tracks)  # the regression runner links the module as built
set(fuzz_track_patches_regress_libs furrow::tracks)
set(fuzz_dust_regress_libs furrow::dust)
set(fuzz_ocean_regress_libs furrow::ocean)

foreach(name IN LISTS furrow_fuzz_targets)
  add_executable(${name}_regress ${name}.cpp regress_main.cpp)
  target_link_libraries(${name}_regress PRIVATE furrow::terrain_db ${${name}_libs} ${${name}_regress_libs})
  target_compile_definitions(${name}_regress PRIVATE FURROW_TEST_DATA_DIR="${PROJECT_SOURCE_DIR}/tests/data")
  furrow_target_warnings(${name}_regress)
  add_test(NAME ${name}_regress COMMAND ${name}_regress)
  set_tests_properties(${name}_regress PROPERTIES TIMEOUT 60)
  # The corpus libFuzzer found (merged to a minimal set that keeps its coverage), in every build.
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${name})
    add_test(NAME ${name}_corpus COMMAND ${name}_regress ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${name})
    set_tests_properties(${name}_corpus PROPERTIES TIMEOUT 120)
  endif()
endforeach()

if(FURROW_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "FURROW_FUZZ=ON needs clang for libFuzzer (cmake --preset fuzz), not ${CMAKE_CXX_COMPILER_ID}")
  endif()
  # A list; append e.g. -fno-sanitize=pointer-overflow to fuzz past a known report.
  set(FURROW_FUZZ_SANITIZERS "-fsanitize=address,undefined;-fno-sanitize-recover=undefined;-fno-omit-frame-pointer"
      CACHE STRING "Sanitizer flags of the libFuzzer targets and their copy of terrain-db")
  set(furrow_fuzz_sanitizers ${FURROW_FUZZ_SANITIZERS})

  # terrain-db again, from the library's own source list, with coverage and sanitizers.
  get_target_property(tdb_sources furrow_terrain_db SOURCES)
  get_target_property(tdb_dir furrow_terrain_db SOURCE_DIR)
  get_target_property(tdb_libs furrow_terrain_db LINK_LIBRARIES)
  set(tdb_fuzz_sources "")
  foreach(src IN LISTS tdb_sources)
    if(NOT IS_ABSOLUTE "${src}")
      set(src "${tdb_dir}/${src}")
    endif()
    list(APPEND tdb_fuzz_sources "${src}")
  endforeach()
  add_library(furrow_terrain_db_fuzz STATIC ${tdb_fuzz_sources})
  target_include_directories(furrow_terrain_db_fuzz PUBLIC "${tdb_dir}/include")
  target_link_libraries(furrow_terrain_db_fuzz PUBLIC ${tdb_libs})
  target_compile_features(furrow_terrain_db_fuzz PUBLIC cxx_std_20)
  target_compile_options(furrow_terrain_db_fuzz PRIVATE -fsanitize=fuzzer-no-link ${furrow_fuzz_sanitizers})

  # The tracks codec alone (track_codec.cpp and what it calls), instrumented the same way: the
  # stitcher, CGAL and assimp stay out of the fuzz target.
  add_library(furrow_tracks_codec_fuzz STATIC
    ${PROJECT_SOURCE_DIR}/src/tracks/src/track_codec.cpp
    ${PROJECT_SOURCE_DIR}/src/tracks/src/patch.cpp
    ${PROJECT_SOURCE_DIR}/src/terramechanics/src/sinkage.cpp
    ${PROJECT_SOURCE_DIR}/src/terramechanics/src/soil.cpp)
  target_include_directories(furrow_tracks_codec_fuzz PUBLIC ${PROJECT_SOURCE_DIR}/src/tracks/include ${PROJECT_SOURCE_DIR}/src/terramechanics/include
                             ${PROJECT_SOURCE_DIR}/src/mesh/include)
  target_link_libraries(furrow_tracks_codec_fuzz PUBLIC furrow_terrain_db_fuzz)
  target_compile_options(furrow_tracks_codec_fuzz PRIVATE -fsanitize=fuzzer-no-link ${furrow_fuzz_sanitizers})
  set(fuzz_tracks_fuzz_libs furrow_tracks_codec_fuzz)
  set(fuzz_track_patches_fuzz_libs furrow_tracks_codec_fuzz)

  # The dust layer's codec alone (dust_tile.cpp depends on terrain-db only).
  add_library(furrow_dust_codec_fuzz STATIC ${PROJECT_SOURCE_DIR}/src/dust/src/dust_tile.cpp)
  target_include_directories(furrow_dust_codec_fuzz PUBLIC ${PROJECT_SOURCE_DIR}/src/dust/include)
  target_link_libraries(furrow_dust_codec_fuzz PUBLIC furrow_terrain_db_fuzz)
  target_compile_options(furrow_dust_codec_fuzz PRIVATE -fsanitize=fuzzer-no-link ${furrow_fuzz_sanitizers})
  set(fuzz_dust_fuzz_libs furrow_dust_codec_fuzz)

  # The ocean layer's codec alone (ocean_tile.cpp; its header names the pager's types only).
  add_library(furrow_ocean_codec_fuzz STATIC ${PROJECT_SOURCE_DIR}/src/ocean/src/ocean_tile.cpp ${PROJECT_SOURCE_DIR}/src/ocean/src/waves.cpp)
  target_include_directories(furrow_ocean_codec_fuzz PUBLIC ${PROJECT_SOURCE_DIR}/src/ocean/include ${PROJECT_SOURCE_DIR}/streaming/include)
  target_link_libraries(furrow_ocean_codec_fuzz PUBLIC furrow_terrain_db_fuzz)
  target_compile_options(furrow_ocean_codec_fuzz PRIVATE -fsanitize=fuzzer-no-link ${furrow_fuzz_sanitizers})
  set(fuzz_ocean_fuzz_libs furrow_ocean_codec_fuzz)

  foreach(name IN LISTS furrow_fuzz_targets)
    add_executable(${name} ${name}.cpp)
    target_link_libraries(${name} PRIVATE ${${name}_fuzz_libs} furrow_terrain_db_fuzz ${${name}_libs})
    target_compile_definitions(${name} PRIVATE FURROW_TEST_DATA_DIR="${PROJECT_SOURCE_DIR}/tests/data")
    target_compile_options(${name} PRIVATE -fsanitize=fuzzer ${furrow_fuzz_sanitizers})
    target_link_options(${name} PRIVATE -fsanitize=fuzzer ${furrow_fuzz_sanitizers})
    furrow_target_warnings(${name})
    # CTest: the generated seeds once through the instrumented target (-runs=0: no mutation),
    # so that ASan and UBSan see every seed.
    set(seed_dir "${CMAKE_CURRENT_BINARY_DIR}/seeds/${name}")
    add_test(NAME ${name}_write_seeds COMMAND ${name}_regress --write-seeds "${seed_dir}")
    set_tests_properties(${name}_write_seeds PROPERTIES FIXTURES_SETUP ${name}_seeds)
    add_test(NAME ${name}_sanitized_seeds COMMAND ${name} -runs=0 "${seed_dir}")
    set_tests_properties(${name}_sanitized_seeds PROPERTIES FIXTURES_REQUIRED ${name}_seeds TIMEOUT 120)
  endforeach()
endif()

# terrain-db: the on-disk world (format, codecs, transactions, checksums, verification).
add_library(furrow_terrain_db
  src/database.cpp
  src/height_codec.cpp
  src/pipeline.cpp
  src/pyramid.cpp
  src/verify.cpp
  src/world.cpp)
add_library(furrow::terrain_db ALIAS furrow_terrain_db)
set_target_properties(furrow_terrain_db PROPERTIES EXPORT_NAME terrain_db OUTPUT_NAME furrow_terrain_db)
target_include_directories(furrow_terrain_db PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(furrow_terrain_db
  PUBLIC Threads::Threads
  PRIVATE SQLite::SQLite3 zstd::libzstd_shared ZLIB::ZLIB)
target_compile_features(furrow_terrain_db PUBLIC cxx_std_20)
furrow_target_warnings(furrow_terrain_db)

install(TARGETS furrow_terrain_db EXPORT furrowTargets
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(DIRECTORY include/furrow DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})

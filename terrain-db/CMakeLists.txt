# terrain-db: the on-disk world (format, codecs, transactions, checksums, verification).
furrow_module(terrain_db
  SOURCES src/database.cpp src/envelope.cpp src/grid_layers.cpp src/height_codec.cpp src/layer_registry.cpp src/pipeline.cpp src/pyramid.cpp src/verify.cpp src/world.cpp
  PUBLIC Threads::Threads
  PRIVATE SQLite::SQLite3 zstd::libzstd_shared ZLIB::ZLIB)

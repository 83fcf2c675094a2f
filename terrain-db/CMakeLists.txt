# terrain-db: the stored world (an SQLite file or a PostgreSQL server) (format, codecs, transactions, checksums, verification).
furrow_module(terrain_db
  SOURCES src/copy.cpp src/database.cpp src/sqlite_store.cpp src/pg_store.cpp src/envelope.cpp src/grid_layers.cpp src/height_codec.cpp src/layer_registry.cpp src/pipeline.cpp src/pyramid.cpp src/verify.cpp src/world.cpp
  PUBLIC Threads::Threads
  PRIVATE SQLite::SQLite3 PostgreSQL::PostgreSQL zstd::libzstd_shared ZLIB::ZLIB)

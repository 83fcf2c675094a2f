#pragma once
// Copying a world between stores: a file into a server (furrow db push), a server world into a
// file (furrow db pull), or any location into any other. Every layer's tiles (ids this build
// has no codec for included), byte for byte, and the metadata; then the copy is read back and
// its digest compared with the source's.

#include <cstdint>
#include <filesystem>
#include <functional>
#include <string>

#include "furrow/terrain_db/database.h"

namespace furrow::tdb {

struct CopyOptions {
  bool overwrite = false;          // replace a world that exists at the destination
  std::size_t batch_tiles = 256;   // tiles per transaction
  std::function<void(std::uint64_t done, std::uint64_t total)> progress;
};

struct CopyReport {
  std::uint64_t tiles = 0;
  std::uint64_t blob_bytes = 0;
  std::uint64_t layers = 0;
  std::string digest;              // of every tile's layer, key and blob, in key order (hex)
  double seconds = 0;
};

// A digest of a world's tiles: equal worlds (whatever the store) have equal digests.
Result<std::string> world_digest(TerrainDb& db);

// Copies `from` into a new world at `to`; fails (and says so) when the copy read back differs.
Result<CopyReport> copy_world(const std::filesystem::path& from, const std::filesystem::path& to,
                              const CopyOptions& options = {});

}  // namespace furrow::tdb

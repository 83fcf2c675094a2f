#pragma once
// Verification of a whole world: SQLite's structure check, every tile decoded with its
// checksums, its size against the level grid, its min/max and kind against its samples, and
// each coarse tile against the fine samples it decimates; then every tile of every other layer
// through its registered codec (layer_registry.h).

#include <cstdint>
#include <filesystem>
#include <functional>
#include <span>
#include <string>
#include <vector>

#include "furrow/terrain_db/height_codec.h"
#include "furrow/terrain_db/result.h"
#include "furrow/terrain_db/tile_id.h"

namespace furrow::tdb {

struct VerifyReport {
  bool ok = false;
  bool complete = false;           // the world says all its levels were written
  std::uint64_t tiles_checked = 0;
  std::uint64_t tiles_missing = 0; // absent from a complete world (each is also an error)
  std::vector<std::string> errors; // one line per problem, naming the tile
};

class LayerRegistry;

struct VerifyOptions {
  unsigned threads = 0;  // 0: one per hardware thread
  std::function<void(std::uint64_t, std::uint64_t)> progress;
  // The layers this caller knows (LayerRegistry::core() plus the modules' registrations); every
  // tile of every registered layer is decoded and checked by its codec. Tiles of a layer not
  // registered are an error naming the layer's id. nullptr: LayerRegistry::core().
  const LayerRegistry* layers = nullptr;
};

// Fails only when the file cannot be opened at all; problems inside are in the report.
Result<VerifyReport> verify_world(const std::filesystem::path& path, const VerifyOptions& options = {});

}  // namespace furrow::tdb

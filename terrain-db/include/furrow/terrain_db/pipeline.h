#pragma once
// A bounded parallel producer for tile builds (synth, import, pyramid): workers make tiles,
// the calling thread writes them in batched transactions. At most `window` finished tiles wait
// in memory, so peak memory does not depend on the size of the world.

#include <cstdint>
#include <functional>
#include <vector>

#include "furrow/terrain_db/database.h"
#include "furrow/terrain_db/result.h"

namespace furrow::tdb {

struct PipelineOptions {
  unsigned threads = 0;         // 0: one per hardware thread
  std::size_t batch_tiles = 64; // tiles per write transaction
  std::size_t window = 0;       // finished tiles allowed in memory; 0: 4 per thread
  // Called on the calling thread after each batch is committed: (items done, items total).
  std::function<void(std::uint64_t, std::uint64_t)> progress;
};

// produce(item, worker) makes the tiles of work item `item` (0 <= item < items) on worker
// thread `worker` (0 <= worker < threads). The first error stops the pipeline and is returned;
// tiles committed before it stay committed.
using TileProducer = std::function<Result<std::vector<TileWrite>>(std::uint64_t item, unsigned worker)>;

Status run_tile_pipeline(TerrainDb& db, std::uint64_t items, const TileProducer& produce,
                         const PipelineOptions& options = {});

unsigned default_threads();
// The threads a job runs on when asked for `asked`: 0 means default_threads(); more than
// kMaxThreads (1024) is that many (a thread per tile beyond it buys nothing, and the system's
// limit would otherwise abort the program).
inline constexpr unsigned kMaxThreads = 1024;
inline unsigned resolve_threads(unsigned asked) { return asked == 0 ? default_threads() : (asked > kMaxThreads ? kMaxThreads : asked); }

}  // namespace furrow::tdb

#include "furrow/terrain_db/verify.h"

#include <atomic>
#include <mutex>
#include <optional>
#include <system_error>
#include <thread>

#include "furrow/terrain_db/database.h"
#include "furrow/terrain_db/layer_registry.h"
#include "furrow/terrain_db/pipeline.h"
#include "furrow/terrain_db/pyramid.h"

namespace furrow::tdb {
namespace {

constexpr std::size_t kMaxErrors = 1000;

struct Item {
  TileId id;
};

// Checks one height tile; appends problems to `errors`. Returns false when the tile is absent.
bool check_tile(TerrainDb& db, TileId id, std::vector<std::string>& errors) {
  const WorldMeta& meta = db.meta();
  const std::string name = "height tile " + id.to_string();
  auto info = db.tile_info(Layer::kHeight, id);
  if (!info) {
    if (info.error().code == ErrorCode::kNotFound) return false;
    errors.push_back(name + ": " + info.error().message);
    return true;
  }
  auto tile = db.read_height(id);
  if (!tile) {
    errors.push_back(tile.error().message.starts_with("tile ") ? "height " + tile.error().message : name + ": " + tile.error().message);
    return true;
  }
  if (info->min_m != tile->min_m() || info->max_m != tile->max_m())
    errors.push_back(name + ": index min/max " + std::to_string(info->min_m) + "/" + std::to_string(info->max_m) +
                     " m disagree with its samples " + std::to_string(tile->min_m()) + "/" + std::to_string(tile->max_m()) + " m");
  if (id.level == 0) {
    const TileKind expect = classify(tile->min_m(), tile->max_m(), meta.sea_level_m);
    if (info->kind != expect)
      errors.push_back(name + ": kind " + to_string(info->kind) + " but its samples make it " + to_string(expect));
    return true;
  }
  // Pyramid: every sample equals the fine sample it decimates; the kind combines the children's.
  const LevelGrid fine = level_grid(meta, id.level - 1);
  const std::uint32_t T = meta.tile_size;
  std::array<std::optional<TileKind>, 4> kinds;
  const auto children = id.children();
  for (std::size_t c = 0; c < 4; ++c) {
    const TileId child = children[c];
    if (!fine.contains(child)) continue;
    auto ci = db.tile_info(Layer::kHeight, child);
    if (!ci) return true;  // reported when the child itself is checked
    kinds[c] = ci->kind;
    auto kid = db.read_height(child);
    if (!kid) return true;
    const std::uint32_t ox = (child.x - 2 * id.x) * T, oy = (child.y - 2 * id.y) * T;  // child origin, fine samples
    std::uint64_t mismatches = 0;
    for (std::uint32_t lj = 0; lj < kid->height; lj += 2) {
      for (std::uint32_t li = 0; li < kid->width; li += 2) {
        const std::uint32_t ci2 = (ox + li) / 2, cj2 = (oy + lj) / 2;
        if (ci2 >= tile->width || cj2 >= tile->height) continue;
        if (tile->q[std::size_t{cj2} * tile->width + ci2] != kid->q[std::size_t{lj} * kid->width + li]) ++mismatches;
      }
    }
    if (mismatches > 0)
      errors.push_back(name + ": " + std::to_string(mismatches) + " samples differ from child " + child.to_string());
  }
  const TileKind expect = combine_kinds(kinds);
  if (info->kind != expect)
    errors.push_back(name + ": kind " + to_string(info->kind) + " but its children make it " + to_string(expect));
  return true;
}

}  // namespace

Result<VerifyReport> verify_world(const std::filesystem::path& path, const VerifyOptions& options) {
  auto opened = TerrainDb::open(path, OpenMode::kReadOnly);
  if (!opened) return std::move(opened).error();
  TerrainDb& db = *opened;
  const WorldMeta meta = db.meta();
  VerifyReport report;
  report.complete = meta.complete;

  if (auto s = db.check_structure(); !s) {
    report.errors.push_back(s.error().message);
    return report;  // the file itself is damaged: tile checks would only repeat it
  }

  // Every layer's tiles: inside the world, at a level the layer has, and checked by the layer's
  // codec (height tiles are checked below, with the pyramid). Unknown layers are named by id.
  const LayerRegistry core = options.layers ? LayerRegistry{} : LayerRegistry::core();
  const LayerRegistry& registry = options.layers ? *options.layers : core;
  auto layers = db.layers();
  if (!layers) {
    report.errors.push_back(layers.error().message);
    return report;
  }
  for (const auto& summary : *layers) {
    const auto layer = static_cast<Layer>(summary.layer);
    const LayerCodec* codec = registry.find(layer);
    const std::string name = layer_name(registry, summary.layer);
    if (!codec) {
      report.errors.push_back(std::to_string(summary.tiles) + " tiles in " + name + ", which this build has no codec for");
      continue;
    }
    auto s = db.for_each_tile(layer, std::nullopt, [&](const TileInfo& info) -> Status {
      const std::string tile = name + " tile " + info.id.to_string();
      if (info.id.level >= meta.levels || !level_grid(meta, info.id.level).contains(info.id)) {
        report.errors.push_back(tile + " lies outside the world");
        return Status::Ok();
      }
      if (layer == Layer::kHeight) return Status::Ok();
      ++report.tiles_checked;
      if (!codec->every_level && info.id.level != 0) {
        report.errors.push_back(tile + ": " + name + " tiles belong to level 0");
        return Status::Ok();
      }
      auto blob = db.read_blob(layer, info.id);
      if (!blob) {
        report.errors.push_back(tile + ": " + blob.error().message);
        return Status::Ok();
      }
      const LayerCheckContext ctx{meta, info.id, [&db, id = info.id] { return db.read_height(id); }};
      const Status st = codec->check ? codec->check(*blob, ctx) : codec->decode(*blob);
      if (!st) report.errors.push_back(tile + ": " + st.error().message);
      return Status::Ok();
    });
    if (!s) report.errors.push_back(s.error().message);
  }

  std::vector<TileId> ids;
  for (std::uint32_t level = 0; level < meta.levels; ++level) {
    const LevelGrid g = level_grid(meta, level);
    for (std::uint32_t y = 0; y < g.tiles_y; ++y)
      for (std::uint32_t x = 0; x < g.tiles_x; ++x) ids.push_back({level, x, y});
  }

  const unsigned threads = resolve_threads(options.threads);
  std::atomic<std::size_t> next{0};
  std::atomic<std::uint64_t> checked{0}, missing{0}, suppressed{0};
  std::mutex mu;
  std::vector<std::string> errors;
  std::optional<Error> open_failure;
  auto worker = [&](unsigned index) {
    auto reader = TerrainDb::open(path, OpenMode::kReadOnly);
    if (!reader) {
      std::lock_guard lock(mu);
      open_failure = std::move(reader).error();
      return;
    }
    // Errors are kept up to a cap and counted beyond it: memory stays bounded on a world
    // that is damaged everywhere.
    std::vector<std::string> local, tile_errors;
    for (std::size_t k; (k = next.fetch_add(1)) < ids.size();) {
      tile_errors.clear();
      // A tile and its children from one snapshot: a writer's commit between the reads is not
      // a tile that "differs from its children" (and the reads make no locking syscalls).
      (void)reader->begin_read_batch();
      const bool present = check_tile(*reader, ids[k], tile_errors);
      reader->end_read_batch();
      if (present) {
        checked.fetch_add(1);
      } else {
        missing.fetch_add(1);
        if (meta.complete) tile_errors.push_back("height tile " + ids[k].to_string() + " is missing");
      }
      for (auto& e : tile_errors) {
        if (local.size() < kMaxErrors) local.push_back(std::move(e));
        else suppressed.fetch_add(1);
      }
      if (index == 0 && options.progress && (k & 63) == 0) options.progress(k, ids.size());
    }
    std::lock_guard lock(mu);
    errors.insert(errors.end(), local.begin(), local.end());
  };
  std::vector<std::thread> pool;
  for (unsigned t = 1; t < threads; ++t) {
    try {
      pool.emplace_back(worker, t);
    } catch (const std::system_error&) {  // the system gives no more threads: those it gave do the work
      break;
    }
  }
  worker(0);
  for (auto& t : pool) t.join();
  if (options.progress) options.progress(ids.size(), ids.size());
  if (open_failure) return std::move(*open_failure);

  std::sort(errors.begin(), errors.end());
  report.errors.insert(report.errors.end(), errors.begin(), errors.end());
  std::uint64_t more = suppressed.load();
  if (report.errors.size() > kMaxErrors) {
    more += report.errors.size() - kMaxErrors;
    report.errors.resize(kMaxErrors);
  }
  if (more > 0) report.errors.push_back("... and " + std::to_string(more) + " more");
  report.tiles_checked += checked;  // the height tiles, after the other layers' counted above
  report.tiles_missing = missing;
  report.ok = report.errors.empty();
  return report;
}

}  // namespace furrow::tdb

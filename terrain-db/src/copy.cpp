#include "furrow/terrain_db/copy.h"

#include <chrono>

#include "furrow/terrain_db/fnv.h"

namespace furrow::tdb {
namespace {

using Digest = Fnv1a64;

// Every tile of every layer, in (layer, level, x, y) order, with its blob.
Status walk(TerrainDb& db, const std::function<Status(const TileInfo&, const std::vector<std::uint8_t>&)>& visit) {
  auto layers = db.layers();
  if (!layers) return std::move(layers).error();
  std::vector<std::uint8_t> blob;
  for (const auto& l : *layers) {
    Status st = db.for_each_tile(static_cast<Layer>(l.layer), std::nullopt, [&](const TileInfo& info) -> Status {
      FURROW_TRY(db.read_blob_into(info.layer, info.id, blob));
      return visit(info, blob);
    });
    if (!st) return st;
  }
  return Status::Ok();
}

void add_tile(Digest& d, const TileInfo& info, const std::vector<std::uint8_t>& blob) {
  d.add_value(std::uint32_t{static_cast<std::uint8_t>(info.layer)});
  d.add_value(info.id.level), d.add_value(info.id.x), d.add_value(info.id.y);
  d.add_value(static_cast<std::uint32_t>(info.kind));
  const auto n = static_cast<std::uint64_t>(blob.size());
  d.add(&n, sizeof n);
  d.add(blob.data(), blob.size());
}

}  // namespace

Result<std::string> world_digest(TerrainDb& db) {
  Digest d;
  FURROW_TRY(walk(db, [&](const TileInfo& info, const std::vector<std::uint8_t>& blob) {
    add_tile(d, info, blob);
    return Status::Ok();
  }));
  return d.hex();
}

Result<CopyReport> copy_world(const std::filesystem::path& from, const std::filesystem::path& to, const CopyOptions& options) {
  const auto t0 = std::chrono::steady_clock::now();
  auto src = TerrainDb::open(from, OpenMode::kReadOnly);
  if (!src) return std::move(src).error();
  CopyReport rep;
  std::uint64_t total = 0;
  {
    auto layers = src->layers();
    if (!layers) return std::move(layers).error();
    for (const auto& l : *layers) total += l.tiles;
    rep.layers = layers->size();
  }
  // The destination is marked complete only once every tile is in: a copy cut short says so.
  WorldMeta meta = src->meta();
  const bool complete = meta.complete;
  meta.complete = false;
  CreateOptions co;
  co.overwrite = options.overwrite;
  auto dst = TerrainDb::create(to, meta, co);
  if (!dst) return std::move(dst).error();
  Digest d;
  std::vector<TileWrite> batch;
  auto flush = [&]() -> Status {
    if (batch.empty()) return Status::Ok();
    FURROW_TRY(dst->write_tiles(batch));
    batch.clear();
    if (options.progress) options.progress(rep.tiles, total);
    return Status::Ok();
  };
  Status walked = walk(*src, [&](const TileInfo& info, const std::vector<std::uint8_t>& blob) -> Status {
    add_tile(d, info, blob);
    TileWrite w;
    w.layer = info.layer;
    w.id = info.id;
    w.kind = info.kind;
    w.min_m = info.min_m;
    w.max_m = info.max_m;
    w.blob = blob;
    batch.push_back(std::move(w));
    ++rep.tiles;
    rep.blob_bytes += blob.size();
    return batch.size() >= options.batch_tiles ? flush() : Status::Ok();
  });
  if (!walked) return std::move(walked).error();
  FURROW_TRY(flush());
  rep.digest = d.hex();
  auto back = world_digest(*dst);
  if (!back) return std::move(back).error();
  if (*back != rep.digest)
    return make_error(ErrorCode::kCorrupt, "the copy at " + dst->location() + " reads back differently from " + src->location() +
                                               " (digest " + *back + ", source " + rep.digest + ")");
  if (complete) FURROW_TRY(dst->set_complete(true));
  rep.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return rep;
}

}  // namespace furrow::tdb

#include "furrow/terrain_db/pyramid.h"

#include <algorithm>
#include <array>
#include <optional>
#include <vector>

namespace furrow::tdb {

TileKind combine_kinds(std::span<const std::optional<TileKind>> children) {
  bool any_land = false, any_sea = false;
  for (const auto& k : children) {
    if (!k) continue;
    any_land |= *k != TileKind::kOcean;
    any_sea |= *k != TileKind::kTerrain;
  }
  if (any_land && any_sea) return TileKind::kCoast;
  return any_sea ? TileKind::kOcean : TileKind::kTerrain;
}

Result<TileWrite> make_height_write(const WorldMeta& meta, TileId id, std::span<const std::int32_t> q,
                                    std::uint32_t width, std::uint32_t height, std::optional<TileKind> kind_override) {
  auto blob = encode_height_tile(q, width, height, meta.quantum_m, EncodeOptions{meta.predictor, 3});
  if (!blob) return std::move(blob).error();
  const auto [mn, mx] = std::minmax_element(q.begin(), q.end());
  TileWrite w;
  w.layer = Layer::kHeight;
  w.id = id;
  w.min_m = *mn * meta.quantum_m;
  w.max_m = *mx * meta.quantum_m;
  w.kind = kind_override ? *kind_override : classify(w.min_m, w.max_m, meta.sea_level_m);
  w.blob = std::move(*blob);
  return w;
}

namespace {

// Decimates the (up to) four children of coarse tile `id` into its samples.
Result<TileWrite> build_coarse_tile(TerrainDb& reader, const WorldMeta& meta, TileId id) {
  const LevelGrid coarse = level_grid(meta, id.level);
  const LevelGrid fine = level_grid(meta, id.level - 1);
  const std::uint32_t T = meta.tile_size;
  const std::uint32_t w = coarse.tile_width(id.x), h = coarse.tile_height(id.y);

  std::array<std::optional<HeightTile>, 4> kids;
  std::array<std::optional<TileKind>, 4> kinds;
  const auto children = id.children();
  for (std::size_t c = 0; c < 4; ++c) {
    if (!fine.contains(children[c])) continue;
    auto tile = reader.read_height(children[c]);
    if (!tile) return std::move(tile).error();
    auto info = reader.tile_info(Layer::kHeight, children[c]);
    if (!info) return std::move(info).error();
    kids[c] = std::move(*tile);
    kinds[c] = info->kind;
  }
  std::vector<std::int32_t> q(std::size_t{w} * h);
  for (std::uint32_t cj = 0; cj < h; ++cj) {
    const std::uint32_t fj = 2 * (id.y * T + cj);          // fine row, level-wide
    const std::uint32_t ty = std::min(fj / T, 2 * id.y + 1);
    const std::uint32_t lj = fj - ty * T;
    for (std::uint32_t ci = 0; ci < w; ++ci) {
      const std::uint32_t fi = 2 * (id.x * T + ci);
      const std::uint32_t tx = std::min(fi / T, 2 * id.x + 1);
      const std::uint32_t li = fi - tx * T;
      const auto& kid = kids[(ty - 2 * id.y) * 2 + (tx - 2 * id.x)];
      if (!kid) return make_error(ErrorCode::kCorrupt, "tile " + id.to_string() + " needs a child that is missing");
      q[std::size_t{cj} * w + ci] = kid->q[std::size_t{lj} * kid->width + li];
    }
  }
  return make_height_write(meta, id, q, w, h, combine_kinds(kinds));
}

}  // namespace

Status build_pyramid(TerrainDb& db, const PipelineOptions& options) {
  const WorldMeta meta = db.meta();
  const unsigned threads = resolve_threads(options.threads);
  std::uint64_t total = 0;
  for (std::uint32_t level = 1; level < meta.levels; ++level) total += level_grid(meta, level).tile_count();
  std::uint64_t before = 0;
  for (std::uint32_t level = 1; level < meta.levels; ++level) {
    const LevelGrid g = level_grid(meta, level);
    // One reader per worker: a TerrainDb is used by one thread at a time. WAL readers see the
    // finer level committed by the previous pass.
    std::vector<std::optional<TerrainDb>> readers(threads);
    PipelineOptions opts = options;
    opts.threads = threads;
    if (options.progress)
      opts.progress = [&](std::uint64_t done, std::uint64_t) { options.progress(before + done, total); };
    FURROW_TRY(run_tile_pipeline(
        db, g.tile_count(),
        [&](std::uint64_t item, unsigned worker) -> Result<std::vector<TileWrite>> {
          if (!readers[worker]) {
            auto r = TerrainDb::open(db.path(), OpenMode::kReadOnly);
            if (!r) return std::move(r).error();
            readers[worker].emplace(std::move(*r));
          }
          const TileId id{level, static_cast<std::uint32_t>(item % g.tiles_x), static_cast<std::uint32_t>(item / g.tiles_x)};
          auto w = build_coarse_tile(*readers[worker], meta, id);
          if (!w) return std::move(w).error();
          std::vector<TileWrite> out;
          out.push_back(std::move(*w));
          return out;
        },
        opts));
    before += g.tile_count();
  }
  return Status::Ok();
}

}  // namespace furrow::tdb

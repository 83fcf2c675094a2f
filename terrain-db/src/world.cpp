#include "furrow/terrain_db/world.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <string>

namespace furrow {

const char* to_string(ErrorCode code) noexcept {
  switch (code) {
    case ErrorCode::kInvalidArgument: return "invalid argument";
    case ErrorCode::kNotFound: return "not found";
    case ErrorCode::kCorrupt: return "corrupt";
    case ErrorCode::kUnsupported: return "unsupported";
    case ErrorCode::kIo: return "I/O error";
    case ErrorCode::kBusy: return "busy";
  }
  return "unknown";
}

std::string number(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.6g", v);
  return buf;
}

Status check_input_file(const std::string& path, bool streams) {
  std::error_code ec;
  const auto st = std::filesystem::status(path, ec);
  if (ec || !std::filesystem::exists(st)) return make_error(ErrorCode::kNotFound, path + ": no such file");
  if (std::filesystem::is_directory(st)) return make_error(ErrorCode::kInvalidArgument, path + ": is a folder, not a file");
  if (!streams && !std::filesystem::is_regular_file(st)) return make_error(ErrorCode::kInvalidArgument, path + ": not a regular file");
  return Status::Ok();
}

namespace tdb {

std::string TileId::to_string() const {
  return std::to_string(level) + "/" + std::to_string(x) + "/" + std::to_string(y);
}

Result<TileId> parse_tile_id(const std::string& s) {
  TileId id;
  std::uint32_t* parts[] = {&id.level, &id.x, &id.y};
  const char* p = s.data();
  const char* end = s.data() + s.size();
  for (int k = 0; k < 3; ++k) {
    const auto r = std::from_chars(p, end, *parts[k]);
    if (r.ec != std::errc{} || (k < 2 && (r.ptr == end || *r.ptr != '/')) || (k == 2 && r.ptr != end))
      return make_error(ErrorCode::kInvalidArgument, "tile '" + s + "' is not LEVEL/X/Y");
    p = r.ptr + (k < 2 ? 1 : 0);
  }
  return id;
}

const char* to_string(Layer layer) noexcept {
  switch (layer) {
    case Layer::kHeight: return "height";
    case Layer::kTracks: return "tracks";
    case Layer::kSoil: return "soil";
    case Layer::kDust: return "dust";
    case Layer::kOcean: return "ocean";
    case Layer::kRelief: return "relief";
    case Layer::kTrackPatches: return "track_patches";
  }
  return "unknown";
}

const char* to_string(TileKind kind) noexcept {
  switch (kind) {
    case TileKind::kTerrain: return "terrain";
    case TileKind::kOcean: return "ocean";
    case TileKind::kCoast: return "coast";
  }
  return "unknown";
}

Status validate(const WorldMeta& m) {
  auto bad = [](const std::string& what) { return make_error(ErrorCode::kInvalidArgument, what); };
  if (m.width < kMinWorldSamples || m.height < kMinWorldSamples || m.width > kMaxWorldSamples ||
      m.height > kMaxWorldSamples)
    return bad("world size " + std::to_string(m.width) + "x" + std::to_string(m.height) + " samples is outside " +
               std::to_string(kMinWorldSamples) + ".." + std::to_string(kMaxWorldSamples) + " per side");
  // A micrometre (a laboratory scan, as fine as the height quantum may be) to 100 km: 1e-300 m
  // made a world of nothing.
  auto spacing_ok = [](double s) { return std::isfinite(s) && s >= 1e-6 && s <= 100000.0; };
  if (!spacing_ok(m.spacing_x_m) || !spacing_ok(m.spacing_y_m))
    return bad("spacing must be in [1e-6, 100000] m, got " + number(m.spacing_x_m) + " x " + number(m.spacing_y_m) + " m");
  if (!std::isfinite(m.crs_spacing_x) || !std::isfinite(m.crs_spacing_y) || m.crs_spacing_x <= 0 || m.crs_spacing_y <= 0)
    return bad("CRS spacing must be positive and finite");
  if (!std::isfinite(m.origin_x) || !std::isfinite(m.origin_y)) return bad("origin must be finite");
  if (m.tile_size < 16 || m.tile_size > kMaxTileSamples - 1 || (m.tile_size & (m.tile_size - 1)) != 0)
    return bad("tile size must be a power of two in 16.." + std::to_string(kMaxTileSamples - 1) + ", got " +
               std::to_string(m.tile_size));
  if (!std::isfinite(m.quantum_m) || m.quantum_m < 1e-6 || m.quantum_m > 100.0)
    return bad("height quantum must be in [1e-6, 100] m, got " + number(m.quantum_m));
  if (!std::isfinite(m.sea_level_m) || std::fabs(m.sea_level_m) > 1e6) return bad("sea level must be finite");
  if (m.levels != count_levels(m.width, m.height, m.tile_size))
    return bad("levels " + std::to_string(m.levels) + " does not match the size (expected " +
               std::to_string(count_levels(m.width, m.height, m.tile_size)) + ")");
  // Small tiles on a large world would mean tens of millions of tiles: refuse what no
  // reader could page or verify in bounded memory.
  const std::uint64_t tiles = total_tiles(m);
  if (tiles > kMaxTiles)
    return bad(std::to_string(tiles) + " tiles is more than " + std::to_string(kMaxTiles) + ": use larger tiles");
  if (static_cast<std::uint8_t>(m.predictor) > static_cast<std::uint8_t>(Predictor::kLorenzo)) return bad("unknown predictor");
  return Status::Ok();
}

std::uint32_t count_levels(std::uint32_t width, std::uint32_t height, std::uint32_t tile_size) {
  std::uint32_t levels = 1;
  while (width > tile_size + 1 || height > tile_size + 1) {
    width = (width - 1) / 2 + 1;
    height = (height - 1) / 2 + 1;
    ++levels;
  }
  return levels;
}

std::uint32_t LevelGrid::tile_width(std::uint32_t x) const {
  return std::min(tile_size + 1, width - tile_first(x));
}
std::uint32_t LevelGrid::tile_height(std::uint32_t y) const {
  return std::min(tile_size + 1, height - tile_first(y));
}

LevelGrid level_grid(const WorldMeta& meta, std::uint32_t level) {
  LevelGrid g;
  g.level = level;
  g.tile_size = meta.tile_size;
  g.width = meta.width;
  g.height = meta.height;
  for (std::uint32_t k = 0; k < level; ++k) {
    g.width = (g.width - 1) / 2 + 1;
    g.height = (g.height - 1) / 2 + 1;
  }
  auto tiles = [&](std::uint32_t samples) { return std::max<std::uint32_t>(1, (samples - 1 + g.tile_size - 1) / g.tile_size); };
  g.tiles_x = tiles(g.width);
  g.tiles_y = tiles(g.height);
  return g;
}

TileAtPoint tile_at(const WorldMeta& meta, std::uint32_t level, double x_m, double y_m) {
  const LevelGrid g = level_grid(meta, level);
  TileAtPoint p;
  p.id.level = level;
  const double f = std::ldexp(1.0, static_cast<int>(level));
  const double ci = std::floor(x_m / (meta.spacing_x_m * f)), cj = std::floor(y_m / (meta.spacing_y_m * f));
  if (!(std::isfinite(ci) && std::isfinite(cj))) return p;
  constexpr double kFar = 1e15;  // beyond any world, within an int64
  p.i = static_cast<std::int64_t>(std::clamp(ci, -kFar, kFar));
  p.j = static_cast<std::int64_t>(std::clamp(cj, -kFar, kFar));
  const auto ts = static_cast<std::int64_t>(g.tile_size);
  auto tile = [ts](std::int64_t c) { return c >= 0 ? c / ts : -((-c + ts - 1) / ts); };  // floor division
  const std::int64_t tx = tile(p.i), ty = tile(p.j);
  p.inside = tx >= 0 && ty >= 0 && tx < g.tiles_x && ty < g.tiles_y;
  p.id.x = static_cast<std::uint32_t>(std::clamp<std::int64_t>(tx, 0, std::int64_t{g.tiles_x} - 1));
  p.id.y = static_cast<std::uint32_t>(std::clamp<std::int64_t>(ty, 0, std::int64_t{g.tiles_y} - 1));
  return p;
}

std::uint64_t total_tiles(const WorldMeta& meta) {
  std::uint64_t tiles = 0;
  for (std::uint32_t l = 0; l < meta.levels; ++l) tiles += level_grid(meta, l).tile_count();
  return tiles;
}

}  // namespace tdb
}  // namespace furrow

#include "furrow/dust/dust_tile.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>

#include "furrow/terrain_db/envelope.h"
#include "furrow/terrain_db/world.h"

namespace furrow::dust {
namespace {

constexpr std::size_t kLayerHeaderBytes = 16;
constexpr std::uint32_t kMaxCells = 1u << 15;  // per side: far beyond any tile size furrow writes

Error corrupt(const std::string& m) { return make_error(ErrorCode::kCorrupt, "dust tile: " + m); }

}  // namespace

bool dust_density_ok(double d) noexcept { return d >= 10 && d <= 5000; }

double DustTile::total_grams(double cell_area_m2) const {
  double g = 0;
  for (float v : grams_m2) g += static_cast<double>(v);
  return g * cell_area_m2;
}

Result<std::vector<std::uint8_t>> encode_dust_tile(const DustTile& t) {
  if (t.cells_x == 0 || t.cells_y == 0 || t.cells_x > kMaxCells || t.cells_y > kMaxCells)
    return make_error(ErrorCode::kInvalidArgument, "dust tile: cells out of range");
  if (t.grams_m2.size() != std::size_t{t.cells_x} * t.cells_y) return make_error(ErrorCode::kInvalidArgument, "dust tile: wrong cell count");
  if (!dust_density_ok(t.density_kg_m3)) return make_error(ErrorCode::kInvalidArgument, "dust tile: density out of [10, 5000] kg/m^3");
  for (float v : t.grams_m2)
    if (!std::isfinite(v) || v < 0) return make_error(ErrorCode::kInvalidArgument, "dust tile: a cell's mass is negative or not finite");
  std::uint8_t header[kLayerHeaderBytes];
  tdb::le::put_u32(header, t.cells_x);
  tdb::le::put_u32(header + 4, t.cells_y);
  tdb::le::put_f64(header + 8, t.density_kg_m3);
  std::vector<std::uint8_t> raw(t.grams_m2.size() * 4);
  for (std::size_t k = 0; k < t.grams_m2.size(); ++k) {
    std::uint32_t bits;
    std::memcpy(&bits, &t.grams_m2[k], 4);
    tdb::le::put_u32(raw.data() + 4 * k, bits);
  }
  return tdb::seal_envelope(tdb::Layer::kDust, kDustTileVersion, {header, kLayerHeaderBytes}, raw);
}

Result<DustTile> decode_dust_tile(std::span<const std::uint8_t> blob) {
  if (!tdb::is_envelope(blob)) return corrupt("not a furrow layer blob");
  // The largest raw payload: the most cells a tile can claim.
  auto e = tdb::read_envelope(blob, {tdb::Layer::kDust, "dust tile", kDustTileVersion, std::size_t{kMaxCells} * kMaxCells * 4});
  if (!e) return e.error();
  if (e->layer_header.size() != kLayerHeaderBytes) return corrupt("layer header of the wrong size");
  DustTile t;
  t.cells_x = tdb::le::get_u32(e->layer_header.data());
  t.cells_y = tdb::le::get_u32(e->layer_header.data() + 4);
  t.density_kg_m3 = tdb::le::get_f64(e->layer_header.data() + 8);
  if (t.cells_x == 0 || t.cells_y == 0 || t.cells_x > kMaxCells || t.cells_y > kMaxCells) return corrupt("cells out of range");
  if (!dust_density_ok(t.density_kg_m3)) return corrupt("density out of [10, 5000] kg/m^3");
  if (e->raw_bytes != std::uint64_t{t.cells_x} * t.cells_y * 4) return corrupt("payload size does not match its cells");
  auto raw = tdb::unpack_payload(*e, "dust tile");
  if (!raw) return raw.error();
  t.grams_m2.resize(std::size_t{t.cells_x} * t.cells_y);
  for (std::size_t k = 0; k < t.grams_m2.size(); ++k) {
    const std::uint32_t bits = tdb::le::get_u32(raw->data() + 4 * k);
    std::memcpy(&t.grams_m2[k], &bits, 4);
    if (!std::isfinite(t.grams_m2[k]) || t.grams_m2[k] < 0) return corrupt("a cell's mass is negative or not finite");
  }
  return t;
}

Status register_dust_layer(tdb::LayerRegistry& registry) {
  tdb::LayerCodec c;
  c.id = tdb::Layer::kDust;
  c.name = "dust";
  c.newest_version = kDustTileVersion;
  c.decode = [](std::span<const std::uint8_t> blob) -> Status {
    auto t = decode_dust_tile(blob);
    if (!t) return std::move(t).error();
    return Status::Ok();
  };
  c.check = [](std::span<const std::uint8_t> blob, const tdb::LayerCheckContext& ctx) -> Status {
    if (ctx.id.level != 0) return corrupt("dust tiles belong to level 0");
    const tdb::LevelGrid g = tdb::level_grid(ctx.meta, 0);
    if (!g.contains(ctx.id)) return corrupt("outside the world's level-0 tiles");
    auto t = decode_dust_tile(blob);
    if (!t) return std::move(t).error();
    if (t->cells_x != g.tile_width(ctx.id.x) - 1 || t->cells_y != g.tile_height(ctx.id.y) - 1)
      return corrupt("does not match its height tile's cells");
    return Status::Ok();
  };
  c.describe = [](std::span<const std::uint8_t> blob) -> std::string {
    auto t = decode_dust_tile(blob);
    if (!t) return t.error().message;
    float most = 0;
    for (float v : t->grams_m2) most = std::max(most, v);
    char line[160];
    std::snprintf(line, sizeof line, "v%u, %u x %u cells, most %.4g g/m^2 (%.3g um at %.0f kg/m^3)", tdb::blob_version(blob), t->cells_x,
                  t->cells_y, static_cast<double>(most), static_cast<double>(most) * 1e-3 / t->density_kg_m3 * 1e6, t->density_kg_m3);
    return line;
  };
  return registry.add(std::move(c));
}


}  // namespace furrow::dust

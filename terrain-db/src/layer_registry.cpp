#include "furrow/terrain_db/layer_registry.h"

#include <algorithm>
#include <cstdio>
#include <cstring>

#include "furrow/terrain_db/envelope.h"
#include "furrow/terrain_db/format.h"
#include "furrow/terrain_db/grid_layers.h"
#include "errors.h"

namespace furrow::tdb {
namespace {

// "v<version>, <what>" (built by appending: GCC 12 warns falsely on a chain of + here).
std::string versioned(std::uint16_t version, const std::string& what) {
  std::string s = "v";
  s += std::to_string(version);
  s += ", ";
  s += what;
  return s;
}

// The tile's samples per side at its level, or an error when the id lies outside the world.
Result<std::pair<std::uint32_t, std::uint32_t>> tile_samples(const LayerCheckContext& c) {
  if (c.id.level >= c.meta.levels) return corrupt("outside the world");
  const LevelGrid g = level_grid(c.meta, c.id.level);
  if (!g.contains(c.id)) return corrupt("outside the world");
  return std::pair{g.tile_width(c.id.x), g.tile_height(c.id.y)};
}

// A codec's decode: whether the blob decodes.
template <auto Decode>
Status decodes(std::span<const std::uint8_t> blob) {
  auto t = Decode(blob);
  return t ? Status::Ok() : Status(std::move(t).error());
}

// A layer with one value per sample of the tile (height, relief): its size against the grid.
template <auto Decode>
Status matches_samples(std::span<const std::uint8_t> blob, const LayerCheckContext& ctx) {
  auto size = tile_samples(ctx);
  if (!size) return std::move(size).error();
  auto t = Decode(blob);
  if (!t) return std::move(t).error();
  if (t->width != size->first || t->height != size->second) return corrupt("does not match its level's grid of samples");
  return Status::Ok();
}

LayerCodec height_codec() {
  LayerCodec c;
  c.id = Layer::kHeight;
  c.name = "height";
  c.newest_version = kHeightCodecVersion;
  c.every_level = true;
  c.decode = decodes<decode_height_tile>;
  c.check = matches_samples<decode_height_tile>;
  c.describe = [](std::span<const std::uint8_t> blob) -> std::string {
    auto h = read_height_header(blob);
    if (!h) return h.error().message;
    return versioned(h->version, std::to_string(h->width) + " x " + std::to_string(h->height) + " samples");
  };
  return c;
}

LayerCodec soil_codec() {
  LayerCodec c;
  c.id = Layer::kSoil;
  c.name = "soil";
  c.newest_version = kSoilTileVersion;
  c.decode = decodes<decode_soil_tile>;
  // One id per cell of its height tile.
  c.check = [](std::span<const std::uint8_t> blob, const LayerCheckContext& ctx) -> Status {
    if (ctx.id.level != 0) return corrupt("soil tiles belong to level 0");
    auto size = tile_samples(ctx);
    if (!size) return std::move(size).error();
    auto t = decode_soil_tile(blob);
    if (!t) return std::move(t).error();
    if (t->cells_x != size->first - 1 || t->cells_y != size->second - 1) return corrupt("does not match its height tile's cells");
    return Status::Ok();
  };
  c.describe = [](std::span<const std::uint8_t> blob) -> std::string {
    auto t = decode_soil_tile(blob);
    if (!t) return t.error().message;
    std::string what = std::to_string(t->cells_x) + " x " + std::to_string(t->cells_y) + " cells:";
    for (const auto& n : t->palette) {
      what += ' ';
      what += n;
    }
    return versioned(blob_version(blob), what);
  };
  return c;
}

LayerCodec relief_codec() {
  LayerCodec c;
  c.id = Layer::kRelief;
  c.name = "relief";
  c.newest_version = kReliefTileVersion;
  c.every_level = true;
  c.decode = decodes<decode_relief_tile>;
  c.check = matches_samples<decode_relief_tile>;  // one depth per sample of its height tile
  c.describe = [](std::span<const std::uint8_t> blob) -> std::string {
    auto t = decode_relief_tile(blob);
    if (!t) return t.error().message;
    const int deepest = t->depth_mm.empty() ? 0 : *std::min_element(t->depth_mm.begin(), t->depth_mm.end());
    const auto rutted = std::count_if(t->depth_mm.begin(), t->depth_mm.end(), [](std::int16_t d) { return d < 0; });
    double covered = 0;  // samples' worth of rut
    for (std::uint8_t share : t->coverage) covered += share / 255.0;
    char what[96];
    std::snprintf(what, sizeof what, "deepest %d mm, %lld samples rutted, %.1f covered", deepest, static_cast<long long>(rutted), covered);
    return versioned(blob_version(blob), what);
  };
  return c;
}

}  // namespace

LayerRegistry LayerRegistry::core() {
  LayerRegistry r;
  for (LayerCodec c : {height_codec(), soil_codec(), relief_codec()}) (void)r.add(std::move(c));
  return r;
}

Status LayerRegistry::add(LayerCodec codec) {
  if (codec.name.empty() || !codec.decode) return make_error(ErrorCode::kInvalidArgument, "a layer codec needs a name and a decoder");
  if (find(codec.id)) return make_error(ErrorCode::kInvalidArgument, "layer " + std::to_string(static_cast<int>(codec.id)) + " is registered twice");
  if (find(codec.name)) return make_error(ErrorCode::kInvalidArgument, "layer name '" + codec.name + "' is registered twice");
  codecs_.push_back(std::move(codec));
  return Status::Ok();
}

const LayerCodec* LayerRegistry::find(Layer id) const noexcept {
  for (const auto& c : codecs_)
    if (c.id == id) return &c;
  return nullptr;
}

const LayerCodec* LayerRegistry::find(std::string_view name) const noexcept {
  for (const auto& c : codecs_)
    if (c.name == name) return &c;
  return nullptr;
}

std::string layer_name(const LayerRegistry& registry, std::uint8_t id) {
  if (const LayerCodec* c = registry.find(static_cast<Layer>(id))) return c->name;
  return "layer " + std::to_string(id) + " (unknown)";
}

std::uint16_t blob_version(std::span<const std::uint8_t> blob) noexcept {
  if (blob.size() < 8) return 0;
  const std::uint8_t* p = blob.data();
  if (is_envelope(blob)) return le::get_u16(p + 6);
  if (std::memcmp(p, format::kHeightMagic, 4) == 0) return p[4];
  if (std::memcmp(p, "FSOL", 4) == 0 || std::memcmp(p, "FREL", 4) == 0 || std::memcmp(p, "FTRK", 4) == 0) return le::get_u16(p + 4);
  return 0;
}

}  // namespace furrow::tdb

#include "furrow/terrain_db/grid_layers.h"

#include <zlib.h>
#include <zstd.h>

#include <algorithm>

#include "furrow/terrain_db/envelope.h"
#include "errors.h"
#include <cstring>

namespace furrow::tdb {
namespace {

constexpr std::size_t kHeader = 32;
constexpr std::uint32_t kMaxSide = 4097;  // samples (or cells) per side of one tile, as the height codec allows

using le::get_u16;
using le::get_u32;
using le::put_u32;

// Written now: the blob envelope (layer header: width u32, height u32).
std::vector<std::uint8_t> pack(Layer layer, std::uint16_t version, std::uint32_t w, std::uint32_t h, std::span<const std::uint8_t> raw) {
  std::uint8_t header[8];
  put_u32(header, w);
  put_u32(header + 4, h);
  auto blob = seal_envelope(layer, version, header, raw);
  return blob ? std::move(*blob) : std::vector<std::uint8_t>{};  // fails only on > 4 GiB, which no tile reaches
}

struct Unpacked {
  std::uint16_t version = 1;
  std::uint32_t width = 0, height = 0;
  std::vector<std::uint8_t> raw;
};

// Version 1 (still read): magic[4] version u16, 0 u16, width u32, height u32, raw bytes u32,
// compressed bytes u32, 0 u32, CRC-32 of the 28 bytes before it and the compressed payload.
// max_raw: the largest payload a tile of w x h can hold (checked before anything is allocated).
Result<Unpacked> unpack_v1(std::span<const std::uint8_t> blob, const char (&magic)[5], const std::string& name,
                           std::size_t (*max_raw)(std::uint32_t, std::uint32_t)) {
  if (blob.size() < kHeader) return corrupt(name + " tile is truncated (" + std::to_string(blob.size()) + " bytes)");
  const std::uint8_t* p = blob.data();
  if (std::memcmp(p, magic, 4) != 0) return corrupt("not a " + name + " tile (bad magic)");
  const std::uint16_t v = get_u16(p + 4);
  if (v != 1)
    return v == 0 ? corrupt(name + " tile has version 0")
                  : make_error(ErrorCode::kUnsupported, name + " tile format version " + std::to_string(v) + " in a version 1 header is not supported");
  const std::uint32_t zn = get_u32(p + 20);
  if (blob.size() != kHeader + std::size_t{zn}) return corrupt(name + " tile is truncated or has trailing bytes");
  uLong crc = ::crc32(0L, p, 28);
  crc = ::crc32(crc, p + kHeader, static_cast<uInt>(zn));
  if (static_cast<std::uint32_t>(crc) != get_u32(p + 28)) return corrupt(name + " tile checksum mismatch");
  Unpacked u;
  u.width = get_u32(p + 8);
  u.height = get_u32(p + 12);
  const std::uint32_t raw_n = get_u32(p + 16);
  if (u.width == 0 || u.height == 0 || u.width > kMaxSide || u.height > kMaxSide || raw_n > max_raw(u.width, u.height))
    return corrupt(name + " tile has an absurd size");
  u.raw.resize(raw_n);
  const std::size_t got = ZSTD_decompress(u.raw.data(), u.raw.size(), p + kHeader, zn);
  if (ZSTD_isError(got) || got != raw_n) return corrupt(name + " tile payload does not decompress");
  return u;
}

Result<Unpacked> unpack(std::span<const std::uint8_t> blob, Layer layer, const char (&magic)[5], std::uint16_t version, const char* what,
                        std::size_t (*max_raw)(std::uint32_t, std::uint32_t)) {
  const std::string name(what);
  if (!is_envelope(blob)) return unpack_v1(blob, magic, name, max_raw);
  auto e = read_envelope(blob, {layer, what, version, max_raw(kMaxSide, kMaxSide)});
  if (!e) return std::move(e).error();
  if (e->version < 2) return corrupt(name + " tile version " + std::to_string(e->version) + " in an envelope");
  if (e->layer_header.size() != 8) return corrupt(name + " tile has a layer header of " + std::to_string(e->layer_header.size()) + " bytes");
  Unpacked u;
  u.version = e->version;
  u.width = get_u32(e->layer_header.data());
  u.height = get_u32(e->layer_header.data() + 4);
  if (u.width == 0 || u.height == 0 || u.width > kMaxSide || u.height > kMaxSide || e->raw_bytes > max_raw(u.width, u.height))
    return corrupt(name + " tile has an absurd size");
  auto raw = unpack_payload(*e, what);
  if (!raw) return std::move(raw).error();
  u.raw = std::move(*raw);
  return u;
}

}  // namespace

Result<std::vector<std::uint8_t>> encode_soil_tile(const SoilTile& t) {
  auto bad = [](const std::string& m) -> Error { return make_error(ErrorCode::kInvalidArgument, "soil tile: " + m); };
  if (t.cells_x == 0 || t.cells_y == 0 || t.cells_x > kMaxSide || t.cells_y > kMaxSide) return bad("size must be 1..4097 cells a side");
  if (t.palette.empty() || t.palette.size() > kMaxSoilPalette) return bad("palette must hold 1..255 soils");
  if (!t.ids.empty() && t.ids.size() != std::size_t{t.cells_x} * t.cells_y) return bad("one id per cell");
  std::vector<std::uint8_t> raw;
  raw.push_back(static_cast<std::uint8_t>(t.palette.size()));
  for (const auto& n : t.palette) {
    if (n.empty() || n.size() > 64) return bad("soil names must be 1..64 bytes");
    raw.push_back(static_cast<std::uint8_t>(n.size()));
    raw.insert(raw.end(), n.begin(), n.end());
  }
  raw.push_back(t.ids.empty() ? 0 : 1);
  for (std::uint8_t id : t.ids) {
    if (id >= t.palette.size()) return bad("id " + std::to_string(id) + " beyond the palette");
  }
  raw.insert(raw.end(), t.ids.begin(), t.ids.end());
  return pack(Layer::kSoil, kSoilTileVersion, t.cells_x, t.cells_y, raw);
}

Result<SoilTile> decode_soil_tile(std::span<const std::uint8_t> blob) {
  auto u = unpack(blob, Layer::kSoil, "FSOL", kSoilTileVersion, "soil",
                  [](std::uint32_t w, std::uint32_t h) { return 2 + kMaxSoilPalette * 65 + std::size_t{w} * h; });
  if (!u) return std::move(u).error();
  SoilTile t;
  t.cells_x = u->width;
  t.cells_y = u->height;
  const auto& r = u->raw;
  std::size_t at = 0;
  if (r.empty() || r[0] == 0) return corrupt("soil tile has an empty palette");
  const std::size_t count = r[at++];
  for (std::size_t k = 0; k < count; ++k) {
    if (at >= r.size()) return corrupt("soil tile palette is truncated");
    const std::size_t len = r[at++];
    if (len == 0 || at + len > r.size()) return corrupt("soil tile palette is truncated");
    t.palette.emplace_back(reinterpret_cast<const char*>(r.data() + at), len);
    at += len;
  }
  if (at >= r.size()) return corrupt("soil tile is truncated");
  const bool has_ids = r[at++] != 0;
  const std::size_t n = std::size_t{t.cells_x} * t.cells_y;
  if (r.size() - at != (has_ids ? n : 0)) return corrupt("soil tile holds the wrong number of cells");
  if (has_ids) {
    t.ids.assign(r.begin() + static_cast<std::ptrdiff_t>(at), r.end());
    for (std::uint8_t id : t.ids)
      if (id >= t.palette.size()) return corrupt("soil tile has an id beyond its palette");
  }
  return t;
}

bool ReliefTile::empty() const {
  return std::all_of(depth_mm.begin(), depth_mm.end(), [](std::int16_t d) { return d == 0; });
}

std::vector<std::uint8_t> encode_relief_tile(const ReliefTile& t) {
  // v3 payload: the depths (i16 each), then the coverages (u8 each); zstd takes the runs of zeros.
  const std::size_t n = t.depth_mm.size();
  std::vector<std::uint8_t> raw(n * 3);
  for (std::size_t k = 0; k < n; ++k) {
    const auto v = static_cast<std::uint16_t>(t.depth_mm[k]);
    raw[2 * k] = std::uint8_t(v), raw[2 * k + 1] = std::uint8_t(v >> 8);
    raw[2 * n + k] = t.depth_mm[k] < 0 ? (t.coverage.size() == n ? t.coverage[k] : std::uint8_t{255}) : std::uint8_t{0};
  }
  return pack(Layer::kRelief, kReliefTileVersion, t.width, t.height, raw);
}

Result<ReliefTile> decode_relief_tile(std::span<const std::uint8_t> blob) {
  auto u = unpack(blob, Layer::kRelief, "FREL", kReliefTileVersion, "relief", [](std::uint32_t w, std::uint32_t h) { return std::size_t{w} * h * 3; });
  if (!u) return std::move(u).error();
  ReliefTile t;
  t.width = u->width;
  t.height = u->height;
  const std::size_t n = std::size_t{t.width} * t.height;
  const bool with_coverage = u->version >= 3;  // v1 and v2 hold depths only
  if (u->raw.size() != n * (with_coverage ? 3 : 2)) return corrupt("relief tile holds the wrong number of samples");
  t.depth_mm.resize(n);
  t.coverage.resize(n);
  for (std::size_t k = 0; k < n; ++k) {
    t.depth_mm[k] = static_cast<std::int16_t>(get_u16(u->raw.data() + 2 * k));
    if (t.depth_mm[k] > 0) return corrupt("relief tile raises the surface (relief is depressions only)");
    t.coverage[k] = with_coverage ? u->raw[2 * n + k] : (t.depth_mm[k] < 0 ? std::uint8_t{255} : std::uint8_t{0});
    if (t.coverage[k] != 0 && t.depth_mm[k] == 0) return corrupt("relief tile covers a sample without a rut");
  }
  return t;
}

Result<std::vector<std::uint8_t>> merge_relief_tiles(std::span<const std::uint8_t> stored, std::span<const std::uint8_t> incoming) {
  auto b = decode_relief_tile(incoming);
  if (!b) return make_error(b.error().code, "the relief tile written: " + b.error().message);
  auto a = decode_relief_tile(stored);
  if (!a || a->width != b->width || a->height != b->height) return std::vector<std::uint8_t>(incoming.begin(), incoming.end());
  bool changed = false;
  for (std::size_t k = 0; k < b->depth_mm.size(); ++k) changed |= deepen_relief(*b, k, a->depth_mm[k], a->coverage[k]);
  if (!changed) return std::vector<std::uint8_t>(incoming.begin(), incoming.end());
  return encode_relief_tile(*b);
}

}  // namespace furrow::tdb

#include "furrow/terrain_db/grid_layers.h"

#include <zlib.h>
#include <zstd.h>

#include <algorithm>
#include <cstring>

namespace furrow::tdb {
namespace {

constexpr std::size_t kHeader = 32;
constexpr std::uint32_t kMaxSide = 4097;  // samples (or cells) per side of one tile, as the height codec allows

void put_u16(std::uint8_t* p, std::uint16_t v) { p[0] = std::uint8_t(v), p[1] = std::uint8_t(v >> 8); }
void put_u32(std::uint8_t* p, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) p[i] = std::uint8_t(v >> (8 * i));
}
std::uint16_t get_u16(const std::uint8_t* p) { return std::uint16_t(p[0] | (p[1] << 8)); }
std::uint32_t get_u32(const std::uint8_t* p) {
  return std::uint32_t{p[0]} | (std::uint32_t{p[1]} << 8) | (std::uint32_t{p[2]} << 16) | (std::uint32_t{p[3]} << 24);
}

Error corrupt(const std::string& what) { return make_error(ErrorCode::kCorrupt, what); }

// Header: magic[4] version u16, 0 u16, width u32, height u32, raw bytes u32, compressed bytes
// u32, 0 u32, CRC-32 of the 28 bytes before it and the compressed payload.
std::vector<std::uint8_t> pack(const char (&magic)[5], std::uint16_t version, std::uint32_t w, std::uint32_t h,
                               std::span<const std::uint8_t> raw) {
  std::vector<std::uint8_t> blob(kHeader + ZSTD_compressBound(raw.size()));
  ZSTD_CCtx* cctx = ZSTD_createCCtx();
  ZSTD_CCtx_setParameter(cctx, ZSTD_c_compressionLevel, 9);
  ZSTD_CCtx_setParameter(cctx, ZSTD_c_checksumFlag, 1);
  const std::size_t zn = ZSTD_compress2(cctx, blob.data() + kHeader, blob.size() - kHeader, raw.data(), raw.size());
  ZSTD_freeCCtx(cctx);
  if (ZSTD_isError(zn)) return {};  // cannot happen with a bound-sized buffer
  blob.resize(kHeader + zn);
  std::uint8_t* p = blob.data();
  std::memcpy(p, magic, 4);
  put_u16(p + 4, version);
  put_u16(p + 6, 0);
  put_u32(p + 8, w);
  put_u32(p + 12, h);
  put_u32(p + 16, static_cast<std::uint32_t>(raw.size()));
  put_u32(p + 20, static_cast<std::uint32_t>(zn));
  put_u32(p + 24, 0);
  uLong crc = ::crc32(0L, p, 28);
  crc = ::crc32(crc, p + kHeader, static_cast<uInt>(zn));
  put_u32(p + 28, static_cast<std::uint32_t>(crc));
  return blob;
}

struct Unpacked {
  std::uint32_t width = 0, height = 0;
  std::vector<std::uint8_t> raw;
};

// max_raw: the largest payload a tile of w x h can hold (checked before anything is allocated).
Result<Unpacked> unpack(std::span<const std::uint8_t> blob, const char (&magic)[5], std::uint16_t version, const char* what,
                        std::size_t (*max_raw)(std::uint32_t, std::uint32_t)) {
  const std::string name(what);
  if (blob.size() < kHeader) return corrupt(name + " tile is truncated (" + std::to_string(blob.size()) + " bytes)");
  const std::uint8_t* p = blob.data();
  if (std::memcmp(p, magic, 4) != 0) return corrupt("not a " + name + " tile (bad magic)");
  const std::uint16_t v = get_u16(p + 4);
  if (v > version)
    return make_error(ErrorCode::kUnsupported, name + " tile format version " + std::to_string(v) + " is newer than this build reads (" +
                                                   std::to_string(version) + ")");
  if (v == 0) return corrupt(name + " tile has version 0");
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
  return pack("FSOL", kSoilTileVersion, t.cells_x, t.cells_y, raw);
}

Result<SoilTile> decode_soil_tile(std::span<const std::uint8_t> blob) {
  auto u = unpack(blob, "FSOL", kSoilTileVersion, "soil",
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
  std::vector<std::uint8_t> raw(t.depth_mm.size() * 2);
  for (std::size_t k = 0; k < t.depth_mm.size(); ++k) {
    const auto v = static_cast<std::uint16_t>(t.depth_mm[k]);
    raw[2 * k] = std::uint8_t(v), raw[2 * k + 1] = std::uint8_t(v >> 8);
  }
  return pack("FREL", kReliefTileVersion, t.width, t.height, raw);
}

Result<ReliefTile> decode_relief_tile(std::span<const std::uint8_t> blob) {
  auto u = unpack(blob, "FREL", kReliefTileVersion, "relief", [](std::uint32_t w, std::uint32_t h) { return std::size_t{w} * h * 2; });
  if (!u) return std::move(u).error();
  ReliefTile t;
  t.width = u->width;
  t.height = u->height;
  if (u->raw.size() != std::size_t{t.width} * t.height * 2) return corrupt("relief tile holds the wrong number of samples");
  t.depth_mm.resize(std::size_t{t.width} * t.height);
  for (std::size_t k = 0; k < t.depth_mm.size(); ++k) {
    t.depth_mm[k] = static_cast<std::int16_t>(get_u16(u->raw.data() + 2 * k));
    if (t.depth_mm[k] > 0) return corrupt("relief tile raises the surface (relief is depressions only)");
  }
  return t;
}

}  // namespace furrow::tdb

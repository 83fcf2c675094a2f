// The tracks layer's codec (track_tile.h's byte layout): encoding, decoding with every check,
// quantisation to what the blob stores. Apart from the build policy (track_tile.cpp: stitching,
// checking, dropping patches) so that it builds, and is fuzzed, on its own.

#include <zlib.h>
#include <zstd.h>

#include <algorithm>
#include <tuple>
#include <cmath>
#include <cstdio>
#include <cstring>

#include "furrow/terrain_db/envelope.h"
#include "furrow/terrain_db/fnv.h"
#include "furrow/tracks/patch.h"
#include "furrow/tracks/track_tile.h"
#include "track_format.h"

namespace furrow::tracks {
namespace {

constexpr char kMagic[4] = {'F', 'T', 'R', 'K'};
constexpr std::size_t kHeaderBytes = 48;       // v1 and v2
constexpr std::size_t kLayerHeaderBytes = 30;  // v3, inside the envelope
constexpr std::uint32_t kMaxPayload = 512u << 20;
using format::kGrid;
using format::kZ;
using format::q;
constexpr std::uint32_t kMaxCount = 50'000'000;

// --- bytes ------------------------------------------------------------------------------------

void put_u(std::vector<std::uint8_t>& o, std::uint64_t v) {
  while (v >= 0x80) {
    o.push_back(static_cast<std::uint8_t>(v | 0x80));
    v >>= 7;
  }
  o.push_back(static_cast<std::uint8_t>(v));
}
void put_s(std::vector<std::uint8_t>& o, std::int64_t v) { put_u(o, (static_cast<std::uint64_t>(v) << 1) ^ static_cast<std::uint64_t>(v >> 63)); }
template <typename T>
void put_raw(std::vector<std::uint8_t>& o, T v) {
  std::uint8_t b[sizeof(T)];
  std::memcpy(b, &v, sizeof(T));
  o.insert(o.end(), b, b + sizeof(T));
}

struct Reader {
  std::span<const std::uint8_t> in;
  std::size_t at = 0;
  bool bad = false;
  std::uint64_t u() {
    std::uint64_t v = 0;
    for (int shift = 0; shift < 64; shift += 7) {
      if (at >= in.size()) return bad = true, 0;
      const std::uint8_t b = in[at++];
      v |= static_cast<std::uint64_t>(b & 0x7F) << shift;
      if (!(b & 0x80)) return v;
    }
    return bad = true, 0;
  }
  std::int64_t s() {
    const std::uint64_t z = u();
    return static_cast<std::int64_t>(z >> 1) ^ -static_cast<std::int64_t>(z & 1);
  }
  std::uint8_t byte() {
    if (at >= in.size()) return bad = true, 0;
    return in[at++];
  }
};

// Cells, spacing and origin a world can have (spacing up to 100 km, origin within 10^12 m).
bool geometry_ok(const TrackTile& t) {
  return t.cells >= 1 && t.cells <= 4096 && t.spacing_m > 0 && t.spacing_m <= 1e5 && std::abs(t.origin_x) <= 1e12 &&
         std::abs(t.origin_y) <= 1e12;
}

}  // namespace

TrackPatch quantise(const TrackPatch& p, double, double) {
  TrackPatch r = p;
  for (Point2& c : r.quad.corners) c = {static_cast<double>(q(c.x, 1e-3)) * 1e-3, static_cast<double>(q(c.y, 1e-3)) * 1e-3};
  r.depth_m = static_cast<double>(q(std::max(0.0, p.depth_m), kZ)) * kZ;
  r.rim_height_m = static_cast<double>(q(std::max(0.0, p.rim_height_m), kZ)) * kZ;
  r.rim_fraction = static_cast<double>(std::clamp<std::int64_t>(q(p.rim_fraction, 1.0 / 255), 0, 255)) / 255;
  r.distance_along_m = static_cast<double>(q(std::max(0.0, p.distance_along_m), 1e-3)) * 1e-3;
  r.groove_m = static_cast<double>(q(std::max(0.0, p.groove_m), kZ)) * kZ;
  r.froehlich_nu = static_cast<double>(std::clamp<std::int64_t>(q(p.froehlich_nu, 0.1), 0, 255)) * 0.1;
  r.contact_aspect = static_cast<double>(std::clamp<std::int64_t>(q(p.contact_aspect, 1e-3), 0, 65535)) * 1e-3;
  r.ground_max_pressure_pa = static_cast<double>(q(std::max(0.0, p.ground_max_pressure_pa), 10)) * 10;
  r.ground_virgin_sinkage_m = static_cast<double>(q(std::max(0.0, p.ground_virgin_sinkage_m), kZ)) * kZ;
  r.ground_sinkage_m = static_cast<double>(q(std::max(0.0, p.ground_sinkage_m), kZ)) * kZ;
  // Within what the decoder accepts, so that every tile built can be read back.
  r.depth_m = std::min(r.depth_m, 100.0);
  r.rim_height_m = std::min(r.rim_height_m, 100.0);
  r.groove_m = std::min(r.groove_m, 100.0);
  r.ground_max_pressure_pa = std::min(r.ground_max_pressure_pa, 1e9);
  r.ground_virgin_sinkage_m = std::min(r.ground_virgin_sinkage_m, 100.0);
  r.ground_sinkage_m = std::min(r.ground_sinkage_m, 100.0);
  r.ground_passes = std::min(r.ground_passes, kMaxGroundPasses);
  return r;
}

namespace {

// A tile's raw payload as its blob stores it (before compression).
std::vector<std::uint8_t> payload_of(const TrackTile& t, tdb::Layer layer) {
  std::vector<std::uint8_t> pay;
  const std::uint32_t n = t.cells + 1;
  std::int64_t px = 0, py = 0;  // corners are deltas from the previous patch's, through both lists
  auto put_patch = [&](const TrackPatch& p) {
    for (const Point2& c : p.quad.corners) {
      const std::int64_t x = q(c.x, 1e-3), y = q(c.y, 1e-3);
      put_s(pay, x - px);
      put_s(pay, y - py);
      px = x, py = y;
    }
    put_u(pay, static_cast<std::uint64_t>(q(p.depth_m, kZ)));
    put_u(pay, static_cast<std::uint64_t>(q(p.rim_height_m, kZ)));
    pay.push_back(static_cast<std::uint8_t>(std::clamp<std::int64_t>(q(p.rim_fraction, 1.0 / 255), 0, 255)));
    put_u(pay, static_cast<std::uint64_t>(q(p.distance_along_m, 1e-3)));
    put_u(pay, static_cast<std::uint64_t>(q(p.groove_m, kZ)));
    pay.push_back(static_cast<std::uint8_t>((p.taper_back ? 1 : 0) | (p.taper_front ? 2 : 0)));
    if (t.version >= 3) {
      pay.push_back(static_cast<std::uint8_t>(std::clamp<std::int64_t>(q(p.froehlich_nu, 0.1), 0, 255)));
      put_u(pay, static_cast<std::uint64_t>(std::clamp<std::int64_t>(q(p.contact_aspect, 1e-3), 0, 65535)));
      put_u(pay, static_cast<std::uint64_t>(q(p.ground_max_pressure_pa, 10)));
      put_u(pay, static_cast<std::uint64_t>(q(p.ground_virgin_sinkage_m, kZ)));
      put_u(pay, static_cast<std::uint64_t>(q(p.ground_sinkage_m, kZ)));
      put_u(pay, std::min(p.ground_passes, kMaxGroundPasses));
    }
  };
  put_u(pay, t.patches.size());
  for (const TrackPatch& p : t.patches) put_patch(p);
  if (layer == tdb::Layer::kTracks && t.version >= 4) {
    put_u(pay, t.set_aside.size());
    for (const TrackPatch& p : t.set_aside) put_patch(p);
  }
  put_u(pay, t.replaced.size());
  std::uint32_t prev = 0;
  for (std::uint32_t r : t.replaced) put_u(pay, r - prev), prev = r;
  put_u(pay, t.mesh.vertices.size());
  std::int64_t lx = 0, ly = 0, lz = 0;
  for (const Vec3& v : t.mesh.vertices) {
    const std::int64_t x = q(v.x - t.origin_x, kGrid), y = q(v.y - t.origin_y, kGrid), z = q(v.z, kZ);
    // A vertex on the grid is stored as its grid index (exactly the grid's position).
    std::uint32_t i = 0, j = 0;
    if (grid_point(t, v.x, v.y, i, j)) {
      put_u(pay, (static_cast<std::uint64_t>(std::uint64_t{j} * n + i) << 1) | 1);
    } else {
      put_u(pay, 0);
      put_s(pay, x - lx);
      put_s(pay, y - ly);
      lx = x, ly = y;
    }
    put_s(pay, z - lz);
    lz = z;
  }
  put_u(pay, t.mesh.triangles.size());
  std::int64_t last = 0;
  for (std::size_t k = 0; k < t.mesh.triangles.size(); ++k) {
    const auto& tri = t.mesh.triangles[k];
    put_s(pay, static_cast<std::int64_t>(tri[0]) - last);
    put_s(pay, static_cast<std::int64_t>(tri[1]) - static_cast<std::int64_t>(tri[0]));
    put_s(pay, static_cast<std::int64_t>(tri[2]) - static_cast<std::int64_t>(tri[0]));
    pay.push_back(k < t.is_patch.size() ? t.is_patch[k] : 0);
    last = tri[0];
  }
  return pay;
}

// The refinement resolution as every version's header stores it: in 0.1 mm.
std::uint16_t stored_refine(const TrackTile& t) { return static_cast<std::uint16_t>(std::clamp<std::int64_t>(q(t.refine_m, 1e-4), 0, 65535)); }

// The envelope's layer header of a v3 or later tile.
std::array<std::uint8_t, kLayerHeaderBytes> layer_header_of(const TrackTile& t) {
  std::array<std::uint8_t, kLayerHeaderBytes> h{};
  tdb::le::put_u16(h.data(), stored_refine(t));
  tdb::le::put_u32(h.data() + 2, t.cells);
  tdb::le::put_f64(h.data() + 6, t.spacing_m);
  tdb::le::put_f64(h.data() + 14, t.origin_x);
  tdb::le::put_f64(h.data() + 22, t.origin_y);
  return h;
}

std::vector<std::uint8_t> encode_as(const TrackTile& t, tdb::Layer layer) {
  const std::vector<std::uint8_t> pay = payload_of(t, layer);
  if (t.version >= 3) {
    const auto h = layer_header_of(t);
    auto blob = tdb::seal_envelope(layer, layer == tdb::Layer::kTracks ? t.version : kPatchSetVersion, h, pay);
    return blob ? std::move(*blob) : std::vector<std::uint8_t>{};  // fails only beyond 4 GiB
  }
  // v1 and v2, re-encoded as read.
  std::vector<std::uint8_t> z(ZSTD_compressBound(pay.size()));
  ZSTD_CCtx* cctx = ZSTD_createCCtx();
  ZSTD_CCtx_setParameter(cctx, ZSTD_c_compressionLevel, 9);
  ZSTD_CCtx_setParameter(cctx, ZSTD_c_checksumFlag, 1);
  const std::size_t zn = ZSTD_compress2(cctx, z.data(), z.size(), pay.data(), pay.size());
  ZSTD_freeCCtx(cctx);
  z.resize(ZSTD_isError(zn) ? 0 : zn);
  std::vector<std::uint8_t> out;
  out.reserve(kHeaderBytes + z.size());
  for (char c : kMagic) out.push_back(static_cast<std::uint8_t>(c));
  put_raw<std::uint16_t>(out, t.version);
  put_raw<std::uint16_t>(out, stored_refine(t));
  put_raw<std::uint32_t>(out, t.cells);
  put_raw<double>(out, t.spacing_m);
  put_raw<double>(out, t.origin_x);
  put_raw<double>(out, t.origin_y);
  put_raw<std::uint32_t>(out, static_cast<std::uint32_t>(pay.size()));
  put_raw<std::uint32_t>(out, static_cast<std::uint32_t>(z.size()));
  put_raw<std::uint32_t>(out, static_cast<std::uint32_t>(crc32(0, out.data(), static_cast<uInt>(out.size()))));
  out.insert(out.end(), z.begin(), z.end());
  return out;
}

Result<TrackTile> decode_as(std::span<const std::uint8_t> blob, tdb::Layer layer);

}  // namespace

namespace {
auto patch_tuple(const TrackPatch& p) {
  const auto& c = p.quad.corners;
  return std::tuple(p.ground_passes, c[0].x, c[0].y, c[1].x, c[1].y, c[2].x, c[2].y, c[3].x, c[3].y, p.depth_m, p.rim_height_m,
                    p.rim_fraction, p.distance_along_m, p.groove_m, p.taper_back, p.taper_front, p.froehlich_nu,
                    p.contact_aspect, p.ground_max_pressure_pa, p.ground_virgin_sinkage_m, p.ground_sinkage_m);
}
}  // namespace

bool patch_less(const TrackPatch& a, const TrackPatch& b) { return patch_tuple(a) < patch_tuple(b); }
bool same_patch(const TrackPatch& a, const TrackPatch& b) { return patch_tuple(a) == patch_tuple(b); }

Result<std::vector<std::uint8_t>> merge_patch_sets(std::span<const std::uint8_t> stored, std::span<const std::uint8_t> incoming) {
  auto a = decode_patch_set(stored);
  if (!a) return make_error(a.error().code, "the stored track patches: " + a.error().message);
  auto b = decode_patch_set(incoming);
  if (!b) return make_error(b.error().code, "the track patches written: " + b.error().message);
  b->patches.insert(b->patches.end(), a->patches.begin(), a->patches.end());
  return encode_patch_set(*b);  // sorted, each once
}

Result<std::vector<std::uint8_t>> remove_stitched(std::span<const std::uint8_t> stored, std::vector<TrackPatch> stitched) {
  auto a = decode_patch_set(stored);
  if (!a) return make_error(a.error().code, "the stored track patches: " + a.error().message);
  std::sort(stitched.begin(), stitched.end(), patch_less);
  std::vector<TrackPatch> left;
  for (TrackPatch& p : a->patches)
    if (!std::binary_search(stitched.begin(), stitched.end(), p, patch_less)) left.push_back(std::move(p));
  if (left.empty()) return std::vector<std::uint8_t>{};
  a->patches = std::move(left);
  return encode_patch_set(*a);
}

std::vector<std::uint8_t> encode_track_tile(const TrackTile& t) { return encode_as(t, tdb::Layer::kTracks); }

bool encodes_as(const TrackTile& t, std::span<const std::uint8_t> blob) {
  if (t.version < 3 || !tdb::is_envelope(blob)) {
    const auto again = encode_track_tile(t);
    return std::equal(again.begin(), again.end(), blob.begin(), blob.end());
  }
  // What encode_track_tile's envelope holds, without compressing it again: its version, layer
  // header and raw payload (the compressed frame is zstd's function of these, and its checksum
  // was checked when the blob was read).
  auto e = tdb::read_envelope(blob, {tdb::Layer::kTracks, "tracks", kTrackTileVersion, kMaxPayload});
  if (!e || e->version != t.version) return false;
  const auto h = layer_header_of(t);
  if (!std::equal(h.begin(), h.end(), e->layer_header.begin(), e->layer_header.end())) return false;
  auto raw = tdb::unpack_payload(*e, "tracks");
  if (!raw) return false;
  const std::vector<std::uint8_t> pay = payload_of(t, tdb::Layer::kTracks);
  return *raw == pay;
}

std::vector<std::uint8_t> encode_patch_set(const TrackTile& t) {
  TrackTile set;
  set.origin_x = t.origin_x, set.origin_y = t.origin_y, set.spacing_m = t.spacing_m, set.cells = t.cells;
  set.patches = t.patches;
  std::sort(set.patches.begin(), set.patches.end(), patch_less);
  set.patches.erase(std::unique(set.patches.begin(), set.patches.end(), same_patch), set.patches.end());
  set.version = 3;  // the tracks v3 patch records
  return encode_as(set, tdb::Layer::kTrackPatches);
}

Result<TrackTile> decode_track_tile(std::span<const std::uint8_t> blob) { return decode_as(blob, tdb::Layer::kTracks); }

Result<TrackTile> decode_patch_set(std::span<const std::uint8_t> blob) {
  auto t = decode_as(blob, tdb::Layer::kTrackPatches);
  if (t && (!t->mesh.triangles.empty() || !t->replaced.empty() || t->refine_m != 0))
    return make_error(ErrorCode::kCorrupt, "track patches: a patch set that holds a mesh");
  return t;
}

namespace {
Result<TrackTile> decode_as(std::span<const std::uint8_t> blob, tdb::Layer layer) {
  const bool set = layer == tdb::Layer::kTrackPatches;
  auto corrupt = [set](const std::string& m) { return make_error(ErrorCode::kCorrupt, (set ? "track patches: " : "tracks tile: ") + m); };
  TrackTile t;
  std::uint16_t refine = 0;
  std::vector<std::uint8_t> pay;
  if (tdb::is_envelope(blob)) {
    auto e = set ? tdb::read_envelope(blob, {layer, "track patches", kPatchSetVersion, kMaxPayload})
                 : tdb::read_envelope(blob, {layer, "tracks", kTrackTileVersion, kMaxPayload});
    if (!e) return std::move(e).error();
    if (set && e->version != kPatchSetVersion) return corrupt("version " + std::to_string(e->version));
    if (!set && e->version < 3) return corrupt("version " + std::to_string(e->version) + " in an envelope");
    if (e->layer_header.size() != kLayerHeaderBytes) return corrupt("layer header of " + std::to_string(e->layer_header.size()) + " bytes");
    const std::uint8_t* h = e->layer_header.data();
    t.version = set ? std::uint16_t{3} : e->version;
    refine = tdb::le::get_u16(h);
    t.cells = tdb::le::get_u32(h + 2);
    t.spacing_m = tdb::le::get_f64(h + 6);
    t.origin_x = tdb::le::get_f64(h + 14);
    t.origin_y = tdb::le::get_f64(h + 22);
    if (!geometry_ok(t)) return corrupt("bad tile geometry");
    auto raw = tdb::unpack_payload(*e, "tracks");
    if (!raw) return std::move(raw).error();
    pay = std::move(*raw);
  } else if (set) {
    return corrupt("not a track patches blob");
  } else {
    // v1 and v2: the 48-byte header of their own.
    if (blob.size() < kHeaderBytes) return corrupt("truncated header");
    if (std::memcmp(blob.data(), kMagic, 4) != 0) return corrupt("not a tracks tile");
    auto raw = [&blob](std::size_t at, auto& v) { std::memcpy(&v, blob.data() + at, sizeof v); };
    std::uint16_t version = 0;
    raw(4, version);
    std::uint32_t crc = 0;
    raw(44, crc);
    if (crc != static_cast<std::uint32_t>(crc32(0, blob.data(), 44))) return corrupt("header checksum mismatch");
    if (version < 1 || version > 2)
      return make_error(ErrorCode::kUnsupported, "tracks tile format version " + std::to_string(version) + " in a version 1 header is not supported");
    raw(6, refine);
    if (version == 1 && refine != 0) return corrupt("a version 1 tile with a resolution field");
    t.version = version;
    std::uint32_t raw_size = 0, z_size = 0;
    raw(8, t.cells);
    raw(12, t.spacing_m);
    raw(20, t.origin_x);
    raw(28, t.origin_y);
    raw(36, raw_size);
    raw(40, z_size);
    if (!geometry_ok(t)) return corrupt("bad tile geometry");
    if (z_size != blob.size() - kHeaderBytes) return corrupt("payload size does not match the blob");
    if (raw_size > kMaxPayload) return corrupt("absurd payload size");
    pay.resize(raw_size);
    const std::size_t got = ZSTD_decompress(pay.data(), pay.size(), blob.data() + kHeaderBytes, z_size);
    if (ZSTD_isError(got) || got != raw_size) return corrupt("payload does not decompress (checksum or truncation)");
  }
  if (refine != 0 && refine < 100) return corrupt("a resolution finer than 0.01 m");
  t.refine_m = refine * 1e-4;
  Reader r{pay};
  const std::uint32_t n = t.cells + 1;
  // Deltas accumulate modulo 2^64 (no input overflows a signed sum), and every value is bounded
  // where it is decoded: a forged blob cannot hand its readers (or a re-encoding) coordinates
  // that do not fit the tile, the world or a double's exact integers.
  auto add = [](std::int64_t a, std::int64_t d) { return static_cast<std::int64_t>(static_cast<std::uint64_t>(a) + static_cast<std::uint64_t>(d)); };
  constexpr std::int64_t kMaxCornerMm = std::int64_t{1} << 40;          // 1.1e9 m: beyond any world
  constexpr std::uint64_t kMaxDepth = 1'000'000;                        // 100 m in 0.1 mm
  constexpr std::uint64_t kMaxDistanceMm = std::uint64_t{1} << 40;
  constexpr std::uint64_t kMaxPressure = 100'000'000;                   // 1 GPa in 10 Pa
  const double extent_m = t.cells * t.spacing_m + 1.0;                  // the tile, and a metre around it
  const auto max_local = static_cast<std::int64_t>(extent_m / kGrid);
  constexpr std::int64_t kMaxHeight = 1'000'000'000;                    // 100 km in 0.1 mm
  std::int64_t px = 0, py = 0;
  // One patch record (patches, then set_aside): what is wrong with it, or empty when it is sound.
  auto read_patch = [&](TrackPatch& p) -> std::string {
    for (Point2& c : p.quad.corners) {
      px = add(px, r.s());
      py = add(py, r.s());
      if (px > kMaxCornerMm || px < -kMaxCornerMm || py > kMaxCornerMm || py < -kMaxCornerMm)
        return "lies beyond any world";
      c = {static_cast<double>(px) * 1e-3, static_cast<double>(py) * 1e-3};
    }
    const std::uint64_t depth = r.u(), rim = r.u();
    p.rim_fraction = static_cast<double>(r.byte()) / 255;
    const std::uint64_t distance = r.u(), groove = r.u();
    if (depth > kMaxDepth || rim > kMaxDepth || groove > kMaxDepth || distance > kMaxDistanceMm)
      return "has an absurd depth, rim, groove or distance";
    p.depth_m = static_cast<double>(depth) * kZ;
    p.rim_height_m = static_cast<double>(rim) * kZ;
    p.distance_along_m = static_cast<double>(distance) * 1e-3;
    p.groove_m = static_cast<double>(groove) * kZ;
    const std::uint8_t flags = r.byte();
    p.taper_back = flags & 1;
    p.taper_front = flags & 2;
    if (t.version >= 3) {
      p.froehlich_nu = static_cast<double>(r.byte()) * 0.1;
      const std::uint64_t aspect = r.u(), pressure = r.u(), virgin = r.u(), sinkage = r.u(), passes = r.u();
      if (passes > kMaxGroundPasses || aspect > 65535 || pressure > kMaxPressure || virgin > kMaxDepth || sinkage > kMaxDepth)
        return "has an absurd ground state";
      p.contact_aspect = static_cast<double>(aspect) * 1e-3;
      p.ground_max_pressure_pa = static_cast<double>(pressure) * 10;
      p.ground_virgin_sinkage_m = static_cast<double>(virgin) * kZ;
      p.ground_sinkage_m = static_cast<double>(sinkage) * kZ;
      p.ground_passes = static_cast<std::uint32_t>(passes);
    }
    if (!is_convex_ccw(p.quad)) return "is not convex and counter-clockwise";
    return {};
  };
  auto read_list = [&](std::vector<TrackPatch>& list, const std::string& what) -> std::string {
    const std::uint64_t np = r.u();
    if (np > kMaxCount) return std::string("absurd ").append(what).append(" count");
    for (std::uint64_t i = 0; i < np && !r.bad; ++i) {
      TrackPatch p;
      if (std::string m = read_patch(p); !m.empty()) {
        std::string out = what;
        out.append(" ").append(std::to_string(i)).append(" ").append(m);
        return out;
      }
      list.push_back(p);
    }
    return {};
  };
  if (std::string m = read_list(t.patches, "patch"); !m.empty()) return corrupt(m);
  if (!set && t.version >= 4)
    if (std::string m = read_list(t.set_aside, "set-aside patch"); !m.empty()) return corrupt(m);
  const std::uint64_t nr = r.u();
  if (nr > std::uint64_t{2} * t.cells * t.cells) return corrupt("more replaced triangles than the tile has");
  std::uint64_t prev = 0;
  for (std::uint64_t i = 0; i < nr && !r.bad; ++i) {
    prev += r.u();
    if (prev >= std::uint64_t{2} * t.cells * t.cells || (i > 0 && prev <= t.replaced.back())) return corrupt("replaced triangles out of order or range");
    t.replaced.push_back(static_cast<std::uint32_t>(prev));
  }
  const std::uint64_t nv = r.u();
  if (nv > kMaxCount) return corrupt("absurd vertex count");
  std::int64_t lx = 0, ly = 0, lz = 0;
  for (std::uint64_t i = 0; i < nv && !r.bad; ++i) {
    const std::uint64_t tag = r.u();
    Vec3 v;
    if (tag & 1) {
      const std::uint64_t g = tag >> 1;
      if (g >= std::uint64_t{n} * n) return corrupt("grid vertex out of range");
      v.x = t.origin_x + static_cast<double>(g % n) * t.spacing_m;
      v.y = t.origin_y + static_cast<double>(g / n) * t.spacing_m;
    } else {
      lx = add(lx, r.s());
      ly = add(ly, r.s());
      if (lx < -max_local || lx > max_local || ly < -max_local || ly > max_local) return corrupt("a vertex lies outside its tile");
      v.x = t.origin_x + static_cast<double>(lx) * kGrid;
      v.y = t.origin_y + static_cast<double>(ly) * kGrid;
    }
    lz = add(lz, r.s());
    if (lz < -kMaxHeight || lz > kMaxHeight) return corrupt("a vertex height beyond 100 km");
    v.z = static_cast<double>(lz) * kZ;
    t.mesh.vertices.push_back(v);
  }
  const std::uint64_t nt = r.u();
  if (nt > kMaxCount) return corrupt("absurd triangle count");
  std::int64_t last = 0;
  for (std::uint64_t i = 0; i < nt && !r.bad; ++i) {
    const std::int64_t a = add(last, r.s()), b = add(a, r.s()), c = add(a, r.s());
    const std::uint8_t lab = r.byte();
    for (std::int64_t x : {a, b, c})
      if (x < 0 || static_cast<std::uint64_t>(x) >= nv) return corrupt("triangle refers to a missing vertex");
    t.mesh.triangles.push_back({static_cast<std::uint32_t>(a), static_cast<std::uint32_t>(b), static_cast<std::uint32_t>(c)});
    t.is_patch.push_back(lab ? 1 : 0);
    last = a;
  }
  if (r.bad) return corrupt("payload truncated");
  if (r.at != pay.size()) return corrupt("trailing bytes in the payload");
  return t;
}
}  // namespace

bool grid_point(const TrackTile& t, double x, double y, std::uint32_t& i, std::uint32_t& j) {
  const double fi = std::round((x - t.origin_x) / t.spacing_m), fj = std::round((y - t.origin_y) / t.spacing_m);
  if (!(fi >= 0 && fj >= 0 && fi <= t.cells && fj <= t.cells)) return false;
  if (t.origin_x + fi * t.spacing_m != x || t.origin_y + fj * t.spacing_m != y) return false;
  i = static_cast<std::uint32_t>(fi);
  j = static_cast<std::uint32_t>(fj);
  return true;
}

std::string blob_hash_hex(std::span<const std::uint8_t> blob) {
  tdb::Fnv1a64 f;
  f.add(blob.data(), blob.size());
  return f.hex();
}

}  // namespace furrow::tracks

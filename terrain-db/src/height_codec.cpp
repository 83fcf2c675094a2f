#include "furrow/terrain_db/height_codec.h"

#include <zlib.h>
#include <zstd.h>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif
#if defined(__x86_64__) && defined(__GNUC__)
#include <immintrin.h>
#define FURROW_HAVE_AVX2_PATH 1
#endif

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstring>
#include <limits>
#include <memory>
#include <string>

#include "furrow/terrain_db/envelope.h"
#include "furrow/terrain_db/format.h"
#include "errors.h"

namespace furrow::tdb {
namespace {

using le::get_f64;
using le::get_u16;
using le::get_u32;
using le::put_f64;
using le::put_u16;
using le::put_u32;
void put_i32(std::uint8_t* p, std::int32_t v) { put_u32(p, static_cast<std::uint32_t>(v)); }
std::int32_t get_i32(const std::uint8_t* p) { return static_cast<std::int32_t>(get_u32(p)); }

std::uint32_t crc32_of(const std::uint8_t* p, std::size_t n) {
  return static_cast<std::uint32_t>(::crc32(0L, p, static_cast<uInt>(n)));
}

// Residual arithmetic is modular (uint32) so that no input, however corrupt, overflows.
std::uint32_t zigzag(std::uint32_t r) { return (r << 1) ^ (0u - (r >> 31)); }
std::uint32_t unzigzag(std::uint32_t z) { return (z >> 1) ^ (0u - (z & 1u)); }

bool quantum_ok(double quantum_m) { return std::isfinite(quantum_m) && quantum_m >= 1e-6 && quantum_m <= 100.0; }

// Residuals of row j, unzigzagged, into `row`: B byte planes of n samples each. Vectorisable.
template <int B>
void load_residuals(const std::uint8_t* planes, std::size_t n, std::size_t first, std::size_t count, std::uint32_t* row) {
  for (std::size_t i = 0; i < count; ++i) {
    const std::size_t k = first + i;
    std::uint32_t z = 0;
    if constexpr (B > 0) z |= planes[k];
    if constexpr (B > 1) z |= std::uint32_t{planes[n + k]} << 8;
    if constexpr (B > 2) z |= std::uint32_t{planes[2 * n + k]} << 16;
    if constexpr (B > 3) z |= std::uint32_t{planes[3 * n + k]} << 24;
    row[i] = unzigzag(z);
  }
}

// Undoes the predictor in modular uint32 arithmetic (no input, however corrupt, overflows).
// Lorenzo: q[j] = q[j-1] + prefix(r[j]): one dependent add per sample, the rest vectorises.
// One Lorenzo row: row[i] = prefix(r)[i] + prev[i], in place over the residuals. The prefix
// sum is the decoder's only serial step; with SSE2 it runs four lanes at a time (a log-step
// scan in the register plus a carried total): one dependent add per four samples. (A version
// fused with the plane loads and min/max was slower: the separate passes vectorise wider.)
inline void lorenzo_row(std::uint32_t* row, const std::uint32_t* prev, std::size_t w) {
  std::size_t i = 0;
  std::uint32_t acc = 0;
#if defined(__SSE2__)
  __m128i carry = _mm_setzero_si128();
  for (; i + 4 <= w; i += 4) {
    __m128i x = _mm_loadu_si128(reinterpret_cast<const __m128i*>(row + i));
    x = _mm_add_epi32(x, _mm_slli_si128(x, 4));
    x = _mm_add_epi32(x, _mm_slli_si128(x, 8));
    x = _mm_add_epi32(x, carry);
    carry = _mm_shuffle_epi32(x, _MM_SHUFFLE(3, 3, 3, 3));
    const __m128i p = _mm_loadu_si128(reinterpret_cast<const __m128i*>(prev + i));
    _mm_storeu_si128(reinterpret_cast<__m128i*>(row + i), _mm_add_epi32(x, p));
  }
  acc = static_cast<std::uint32_t>(_mm_cvtsi128_si32(carry));
#endif
  for (; i < w; ++i) {
    acc += row[i];
    row[i] = acc + prev[i];
  }
}

// Returns the min and max sample.
template <int B>
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__) && !defined(__SANITIZE_THREAD__)
// AVX2 where the CPU has it (chosen at load time by an ifunc), the x86-64 baseline elsewhere.
// Not under ThreadSanitizer: its instrumented ifunc resolver runs before the runtime is up.
__attribute__((target_clones("avx2", "default")))
#endif
std::pair<std::int32_t, std::int32_t> reconstruct(const std::uint8_t* planes, const HeightTileHeader& hdr, std::uint32_t* o) {
  std::int32_t mn = std::numeric_limits<std::int32_t>::max(), mx = std::numeric_limits<std::int32_t>::min();
  const std::size_t w = hdr.width, h = hdr.height, n = w * h;
  const auto anchor = static_cast<std::uint32_t>(hdr.anchor_q);
  for (std::size_t j = 0; j < h; ++j) {
    std::uint32_t* row = o + j * w;
    load_residuals<B>(planes, n, j * w, w, row);
    switch (hdr.predictor) {
      case Predictor::kNone:
        for (std::size_t i = 0; i < w; ++i) row[i] += anchor;
        break;
      case Predictor::kRow: {
        std::uint32_t acc = j == 0 ? anchor : row[-static_cast<std::ptrdiff_t>(w)];
        for (std::size_t i = 0; i < w; ++i) row[i] = acc = acc + row[i];
        break;
      }
      case Predictor::kLorenzo: {
        if (j == 0) {
          std::uint32_t acc = anchor;
          for (std::size_t i = 0; i < w; ++i) row[i] = acc = acc + row[i];
        } else {
          lorenzo_row(row, row - w, w);
        }
        break;
      }
    }
    for (std::size_t i = 0; i < w; ++i) {
      mn = std::min(mn, static_cast<std::int32_t>(row[i]));
      mx = std::max(mx, static_cast<std::int32_t>(row[i]));
    }
  }
  return {mn, mx};
}

#if defined(FURROW_HAVE_AVX2_PATH)
// The Lorenzo predictor of 1- and 2-byte residuals (nearly every tile) in one AVX2 pass per row:
// the residuals' bytes widened and unzigzagged, the row's prefix sum eight lanes at a time (a
// log-step scan in each 128-bit lane, the low lane's total carried into the high one, then the
// row's running total), the row above added, min and max kept in registers. Same arithmetic,
// same answers as reconstruct<B> (modular uint32; min/max signed). Rows whose width leaves a
// remainder finish it scalar.
template <int B>
__attribute__((target("avx2"))) std::pair<std::int32_t, std::int32_t> reconstruct_lorenzo_avx2(const std::uint8_t* planes,
                                                                                                const HeightTileHeader& hdr, std::uint32_t* o) {
  static_assert(B == 1 || B == 2);
  const std::size_t w = hdr.width, h = hdr.height, n = w * h;
  std::int32_t mn = std::numeric_limits<std::int32_t>::max(), mx = std::numeric_limits<std::int32_t>::min();
  // The first row: the anchor and the row's own prefix.
  load_residuals<B>(planes, n, 0, w, o);
  std::uint32_t acc0 = static_cast<std::uint32_t>(hdr.anchor_q);
  for (std::size_t i = 0; i < w; ++i) {
    o[i] = acc0 = acc0 + o[i];
    mn = std::min(mn, static_cast<std::int32_t>(o[i]));
    mx = std::max(mx, static_cast<std::int32_t>(o[i]));
  }
  __m256i vmn = _mm256_set1_epi32(mn), vmx = _mm256_set1_epi32(mx);
  const __m256i one = _mm256_set1_epi32(1), last = _mm256_set1_epi32(7);
  for (std::size_t j = 1; j < h; ++j) {
    std::uint32_t* row = o + j * w;
    const std::uint32_t* prev = row - w;
    const std::uint8_t* p0 = planes + j * w;
    __m256i carry = _mm256_setzero_si256();
    std::size_t i = 0;
    for (; i + 8 <= w; i += 8) {
      __m256i z = _mm256_cvtepu8_epi32(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(p0 + i)));
      if constexpr (B == 2)
        z = _mm256_or_si256(z, _mm256_slli_epi32(_mm256_cvtepu8_epi32(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(p0 + n + i))), 8));
      // unzigzag: (z >> 1) ^ -(z & 1)
      __m256i x = _mm256_xor_si256(_mm256_srli_epi32(z, 1), _mm256_sub_epi32(_mm256_setzero_si256(), _mm256_and_si256(z, one)));
      x = _mm256_add_epi32(x, _mm256_slli_si256(x, 4));
      x = _mm256_add_epi32(x, _mm256_slli_si256(x, 8));
      const __m256i low_total = _mm256_shuffle_epi32(x, _MM_SHUFFLE(3, 3, 3, 3));
      x = _mm256_add_epi32(x, _mm256_permute2x128_si256(low_total, low_total, 0x08));  // high lane += low lane's total
      x = _mm256_add_epi32(x, carry);
      carry = _mm256_permutevar8x32_epi32(x, last);
      const __m256i q = _mm256_add_epi32(x, _mm256_loadu_si256(reinterpret_cast<const __m256i*>(prev + i)));
      _mm256_storeu_si256(reinterpret_cast<__m256i*>(row + i), q);
      vmn = _mm256_min_epi32(vmn, q);
      vmx = _mm256_max_epi32(vmx, q);
    }
    std::uint32_t acc = static_cast<std::uint32_t>(_mm256_cvtsi256_si32(carry));
    if (i < w) {
      load_residuals<B>(planes, n, j * w + i, w - i, row + i);
      for (; i < w; ++i) {
        acc += row[i];
        row[i] = acc + prev[i];
        mn = std::min(mn, static_cast<std::int32_t>(row[i]));
        mx = std::max(mx, static_cast<std::int32_t>(row[i]));
      }
    }
  }
  alignas(32) std::int32_t lo[8], hi[8];
  _mm256_store_si256(reinterpret_cast<__m256i*>(lo), vmn);
  _mm256_store_si256(reinterpret_cast<__m256i*>(hi), vmx);
  for (int k = 0; k < 8; ++k) mn = std::min(mn, lo[k]), mx = std::max(mx, hi[k]);
  return {mn, mx};
}

std::atomic<bool> vectorised_decode{true};

bool cpu_has_avx2() {
  static const bool yes = __builtin_cpu_supports("avx2");
  return yes && vectorised_decode.load(std::memory_order_relaxed);
}
#else
// No vectorised path on this target: the dispatch always takes the scalar one.
constexpr bool cpu_has_avx2() { return false; }
template <int B>
std::pair<std::int32_t, std::int32_t> reconstruct_lorenzo_avx2(const std::uint8_t* planes, const HeightTileHeader& hdr, std::uint32_t* o) {
  return reconstruct<B>(planes, hdr, o);
}
#endif

}  // namespace

Result<std::vector<std::int32_t>> quantize(std::span<const float> heights_m, double quantum_m) {
  if (!quantum_ok(quantum_m))
    return make_error(ErrorCode::kInvalidArgument, "quantum must be in [1e-6, 100] m, got " + std::to_string(quantum_m));
  std::vector<std::int32_t> q(heights_m.size());
  const double inv = 1.0 / quantum_m;
  constexpr double kLimit = 2147483000.0;
  for (std::size_t k = 0; k < heights_m.size(); ++k) {
    const double h = static_cast<double>(heights_m[k]);
    if (!std::isfinite(h))
      return make_error(ErrorCode::kInvalidArgument, std::string(std::isnan(h) ? "NaN" : "infinite") +
                                                         " height at sample " + std::to_string(k));
    const double v = std::nearbyint(h * inv);
    if (std::fabs(v) > kLimit)
      return make_error(ErrorCode::kInvalidArgument,
                        "height " + std::to_string(h) + " m at sample " + std::to_string(k) + " is out of range for quantum");
    q[k] = static_cast<std::int32_t>(v);
  }
  return q;
}

Result<std::vector<std::uint8_t>> encode_height_tile(std::span<const std::int32_t> q, std::uint32_t width,
                                                     std::uint32_t height, double quantum_m,
                                                     const EncodeOptions& options) {
  if (width < 1 || height < 1 || width > kMaxTileSamples || height > kMaxTileSamples)
    return make_error(ErrorCode::kInvalidArgument, "tile size " + std::to_string(width) + "x" + std::to_string(height) +
                                                       " outside 1.." + std::to_string(kMaxTileSamples));
  const std::size_t n = std::size_t{width} * height;
  if (q.size() != n) return make_error(ErrorCode::kInvalidArgument, "sample count does not match tile size");
  if (!quantum_ok(quantum_m)) return make_error(ErrorCode::kInvalidArgument, "bad quantum");

  const auto [mn, mx] = std::minmax_element(q.begin(), q.end());
  const std::uint32_t anchor = static_cast<std::uint32_t>(q[0]);

  // Residuals, zigzagged, and the widest one.
  std::vector<std::uint32_t> z(n);
  std::uint32_t zmax = 0;
  auto at = [&](std::size_t i, std::size_t j) { return static_cast<std::uint32_t>(q[j * width + i]); };
  for (std::size_t j = 0; j < height; ++j) {
    for (std::size_t i = 0; i < width; ++i) {
      std::uint32_t pred;
      switch (options.predictor) {
        case Predictor::kNone: pred = anchor; break;
        case Predictor::kRow: pred = i > 0 ? at(i - 1, j) : (j > 0 ? at(0, j - 1) : anchor); break;
        case Predictor::kLorenzo:
        default:
          if (i > 0 && j > 0) pred = at(i - 1, j) + at(i, j - 1) - at(i - 1, j - 1);
          else if (i > 0) pred = at(i - 1, j);
          else if (j > 0) pred = at(i, j - 1);
          else pred = anchor;
          break;
      }
      const std::uint32_t v = zigzag(at(i, j) - pred);
      z[j * width + i] = v;
      zmax = std::max(zmax, v);
    }
  }
  const std::uint8_t bytes = zmax == 0 ? 0 : zmax < (1u << 8) ? 1 : zmax < (1u << 16) ? 2 : zmax < (1u << 24) ? 3 : 4;

  // Byte planes, low bytes first: the high planes are mostly zero and compress to almost nothing.
  std::vector<std::uint8_t> planes(n * bytes);
  for (std::size_t b = 0; b < bytes; ++b)
    for (std::size_t k = 0; k < n; ++k) planes[b * n + k] = std::uint8_t(z[k] >> (8 * b));

  std::uint8_t h[kHeightLayerHeaderBytes];
  h[0] = static_cast<std::uint8_t>(options.predictor);
  h[1] = bytes;
  put_u16(h + 2, static_cast<std::uint16_t>(width));
  put_u16(h + 4, static_cast<std::uint16_t>(height));
  put_f64(h + 6, quantum_m);
  put_i32(h + 14, *mn);
  put_i32(h + 18, *mx);
  put_i32(h + 22, q[0]);
  return seal_envelope(Layer::kHeight, kHeightCodecVersion, h, planes, SealOptions{options.zstd_level});
}

namespace {

// The fields both versions share, checked the same way.
Result<HeightTileHeader> check_fields(HeightTileHeader hdr, std::uint8_t predictor) {
  if (predictor > static_cast<std::uint8_t>(Predictor::kLorenzo)) return corrupt("unknown predictor " + std::to_string(predictor));
  hdr.predictor = static_cast<Predictor>(predictor);
  if (hdr.residual_bytes > 4) return corrupt("residual width " + std::to_string(hdr.residual_bytes) + " > 4");
  if (hdr.width < 1 || hdr.height < 1 || hdr.width > kMaxTileSamples || hdr.height > kMaxTileSamples)
    return corrupt("tile size " + std::to_string(hdr.width) + "x" + std::to_string(hdr.height) + " out of range");
  if (!quantum_ok(hdr.quantum_m)) return corrupt("quantum out of range");
  if (hdr.min_q > hdr.max_q || hdr.anchor_q < hdr.min_q || hdr.anchor_q > hdr.max_q) return corrupt("min/max/anchor inconsistent");
  return hdr;
}

// Version 1: the codec's own 44-byte header.
Result<HeightTileHeader> read_header_v1(std::span<const std::uint8_t> blob) {
  if (blob.size() < kHeightHeaderBytesV1)
    return corrupt("blob of " + std::to_string(blob.size()) + " bytes is shorter than its header");
  const std::uint8_t* h = blob.data();
  if (crc32_of(h, 40) != get_u32(h + 40)) return corrupt("header checksum mismatch");
  if (h[4] != 1)
    return make_error(ErrorCode::kUnsupported, "height tile codec version " + std::to_string(h[4]) +
                                                   " in a version 1 header is not supported by this build");
  HeightTileHeader hdr;
  hdr.version = 1;
  hdr.residual_bytes = h[6];
  hdr.width = get_u16(h + 8);
  hdr.height = get_u16(h + 10);
  hdr.quantum_m = get_f64(h + 16);
  hdr.min_q = get_i32(h + 24);
  hdr.max_q = get_i32(h + 28);
  hdr.anchor_q = get_i32(h + 32);
  hdr.payload_bytes = get_u32(h + 36);
  hdr.payload_offset = kHeightHeaderBytesV1;
  auto checked = check_fields(hdr, h[5]);
  if (!checked) return checked;
  if (blob.size() != kHeightHeaderBytesV1 + std::size_t{hdr.payload_bytes})
    return corrupt("blob is " + std::to_string(blob.size()) + " bytes, header says " +
                   std::to_string(kHeightHeaderBytesV1 + std::size_t{hdr.payload_bytes}));
  return checked;
}

}  // namespace

Result<HeightTileHeader> read_height_header(std::span<const std::uint8_t> blob) {
  if (blob.size() >= 4 && std::memcmp(blob.data(), format::kHeightMagic, 4) == 0) return read_header_v1(blob);
  if (!is_envelope(blob)) return corrupt(blob.size() < 4 ? "blob of " + std::to_string(blob.size()) + " bytes is shorter than its header"
                                                        : "bad magic (not a height tile)");
  auto e = read_envelope(blob, {Layer::kHeight, "height", kHeightCodecVersion, std::size_t{kMaxTileSamples} * kMaxTileSamples * 4});
  if (!e) return std::move(e).error();
  if (e->version < 2) return corrupt("height tile version " + std::to_string(e->version) + " in an envelope");
  if (e->layer_header.size() != kHeightLayerHeaderBytes) return corrupt("height tile layer header of " + std::to_string(e->layer_header.size()) + " bytes");
  const std::uint8_t* h = e->layer_header.data();
  HeightTileHeader hdr;
  hdr.version = e->version;
  hdr.residual_bytes = h[1];
  hdr.width = get_u16(h + 2);
  hdr.height = get_u16(h + 4);
  hdr.quantum_m = get_f64(h + 6);
  hdr.min_q = get_i32(h + 14);
  hdr.max_q = get_i32(h + 18);
  hdr.anchor_q = get_i32(h + 22);
  hdr.payload_bytes = static_cast<std::uint32_t>(e->payload.size());
  hdr.payload_offset = static_cast<std::uint32_t>(kEnvelopeHeaderBytes + kHeightLayerHeaderBytes);
  auto checked = check_fields(hdr, h[0]);
  if (!checked) return checked;
  if (e->raw_bytes != std::uint64_t{hdr.width} * hdr.height * hdr.residual_bytes) return corrupt("payload size does not match the header");
  return checked;
}

Result<HeightTileHeader> decode_height_tile_into(std::span<const std::uint8_t> blob, std::span<std::int32_t> out,
                                                 std::vector<std::uint8_t>& scratch) {
  auto header = read_height_header(blob);
  if (!header) return std::move(header).error();
  const HeightTileHeader& hdr = *header;
  const std::size_t w = hdr.width, hgt = hdr.height, n = w * hgt;
  if (out.size() != n) return make_error(ErrorCode::kInvalidArgument, "output span does not match tile size");

  const std::size_t plane_bytes = n * hdr.residual_bytes;
  const std::uint8_t* payload = blob.data() + hdr.payload_offset;
  const unsigned long long content = ZSTD_getFrameContentSize(payload, hdr.payload_bytes);
  if (content == ZSTD_CONTENTSIZE_ERROR || content == ZSTD_CONTENTSIZE_UNKNOWN || content != plane_bytes)
    return corrupt("payload size does not match the header");
  scratch.resize(plane_bytes);
  if (plane_bytes > 0 || hdr.payload_bytes > 0) {
    // One decompression context per thread, reused: creating one per tile costs more than a decode.
    thread_local std::unique_ptr<ZSTD_DCtx, decltype(&ZSTD_freeDCtx)> dctx(ZSTD_createDCtx(), &ZSTD_freeDCtx);
    if (!dctx) return make_error(ErrorCode::kIo, "zstd: out of memory");
    const std::size_t got = ZSTD_decompressDCtx(dctx.get(), scratch.data(), scratch.size(), payload, hdr.payload_bytes);
    if (ZSTD_isError(got)) return corrupt(std::string("zstd: ") + ZSTD_getErrorName(got));
    if (got != plane_bytes) return corrupt("payload decompressed to the wrong size");
  }

  auto* o = reinterpret_cast<std::uint32_t*>(out.data());
  std::pair<std::int32_t, std::int32_t> range;
  const bool lorenzo_avx2 = hdr.predictor == Predictor::kLorenzo && hdr.width >= 8 && cpu_has_avx2();
  if (lorenzo_avx2 && hdr.residual_bytes == 1) range = reconstruct_lorenzo_avx2<1>(scratch.data(), hdr, o);
  else if (lorenzo_avx2 && hdr.residual_bytes == 2) range = reconstruct_lorenzo_avx2<2>(scratch.data(), hdr, o);
  else switch (hdr.residual_bytes) {
    case 0: range = reconstruct<0>(scratch.data(), hdr, o); break;
    case 1: range = reconstruct<1>(scratch.data(), hdr, o); break;
    case 2: range = reconstruct<2>(scratch.data(), hdr, o); break;
    case 3: range = reconstruct<3>(scratch.data(), hdr, o); break;
    default: range = reconstruct<4>(scratch.data(), hdr, o); break;
  }
  const auto [mn, mx] = range;
  if (mn != hdr.min_q || mx != hdr.max_q) return corrupt("decoded samples do not match the stored min/max");
  return header;
}

namespace detail {
void set_vectorised_decode(bool on) {
#if defined(FURROW_HAVE_AVX2_PATH)
  vectorised_decode.store(on, std::memory_order_relaxed);
#else
  (void)on;
#endif
}
}  // namespace detail

Result<HeightTile> decode_height_tile(std::span<const std::uint8_t> blob) {
  auto header = read_height_header(blob);
  if (!header) return std::move(header).error();
  // The payload must promise the right size before the samples are allocated, so a forged
  // header cannot make a small blob cost a large allocation.
  const unsigned long long content = ZSTD_getFrameContentSize(blob.data() + header->payload_offset, header->payload_bytes);
  if (content != std::uint64_t{header->width} * header->height * header->residual_bytes)
    return corrupt("payload size does not match the header");
  HeightTile tile;
  tile.width = header->width;
  tile.height = header->height;
  tile.quantum_m = header->quantum_m;
  tile.q.resize(std::size_t{tile.width} * tile.height);
  std::vector<std::uint8_t> scratch;
  auto decoded = decode_height_tile_into(blob, tile.q, scratch);
  if (!decoded) return std::move(decoded).error();
  tile.min_q = decoded->min_q;
  tile.max_q = decoded->max_q;
  return tile;
}

}  // namespace furrow::tdb

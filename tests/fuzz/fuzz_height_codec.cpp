// Fuzz target: arbitrary bytes into the height tile decoder (read_height_header,
// decode_height_tile, decode_height_tile_into).
//
// Properties, beyond "no crash, no out-of-bounds access, no undefined behaviour" (ASan, UBSan):
// a blob that decodes has a header that validates and agrees with the tile; its samples lie
// within the stored min/max; decode_height_tile_into gives the same samples and refuses a span
// of the wrong size; and the tile round-trips (re-encoded with its own predictor and decoded
// again, it gives the same samples).
//
// The header CRC would stop almost every mutation at the first check, so each input is also
// decoded with its payload length and CRC made consistent: that copy reaches the zstd frame,
// the residual planes and the reconstruction.

#include <zlib.h>

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "furrow/terrain_db/envelope.h"
#include "furrow/terrain_db/height_codec.h"
#include "fuzz_support.h"

namespace {

namespace tdb = furrow::tdb;

constexpr const char* kTarget = "fuzz_height_codec";
// Round trips above this many samples cost more than they find.
constexpr std::size_t kMaxRoundTripSamples = std::size_t{1} << 20;

constexpr furrow::fuzz::Require require{kTarget};

void put_u32(std::uint8_t* p, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) p[i] = static_cast<std::uint8_t>(v >> (8 * i));
}

// The envelope (v2) or the codec's own header (v1), made consistent with the blob's length.
void fix_header(std::vector<std::uint8_t>& blob) {
  if (tdb::is_envelope(blob)) return tdb::reseal_envelope(blob);
  if (blob.size() < tdb::kHeightHeaderBytesV1 || blob.size() - tdb::kHeightHeaderBytesV1 > 0xffffffffu) return;
  put_u32(blob.data() + 36, static_cast<std::uint32_t>(blob.size() - tdb::kHeightHeaderBytesV1));
  put_u32(blob.data() + 40, static_cast<std::uint32_t>(::crc32(0L, blob.data(), 40)));
}

void check_blob(std::span<const std::uint8_t> blob) {
  const auto header = tdb::read_height_header(blob);
  const auto tile = tdb::decode_height_tile(blob);
  tdb::detail::set_vectorised_decode(false);
  const bool scalar_ok = tdb::decode_height_tile(blob).ok();
  tdb::detail::set_vectorised_decode(true);
  require(scalar_ok == tile.ok(), "the scalar and the vectorised decode disagree on whether a blob decodes");
  if (!tile) return;
  require(header.ok(), "decoded a blob whose header does not validate");
  const std::size_t n = std::size_t{tile->width} * tile->height;
  require(tile->width == header->width && tile->height == header->height, "tile size differs from the header");
  require(tile->quantum_m == header->quantum_m, "tile quantum differs from the header");
  require(tile->q.size() == n && n > 0, "tile sample count differs from its size");
  const auto [mn, mx] = std::minmax_element(tile->q.begin(), tile->q.end());
  require(*mn == tile->min_q && *mx == tile->max_q && tile->min_q == header->min_q && tile->max_q == header->max_q,
          "samples disagree with the stored min/max");

  std::vector<std::int32_t> out(n);
  std::vector<std::uint8_t> scratch;
  const auto into = tdb::decode_height_tile_into(blob, out, scratch);
  require(into.ok() && out == tile->q, "decode_height_tile_into differs from decode_height_tile");
  // The scalar reconstruction answers the same as the vectorised one.
  tdb::detail::set_vectorised_decode(false);
  const auto scalar = tdb::decode_height_tile_into(blob, out, scratch);
  tdb::detail::set_vectorised_decode(true);
  require(scalar.ok() && out == tile->q, "the scalar decode differs from the vectorised one");
  require(!tdb::decode_height_tile_into(blob, std::span<std::int32_t>(out).first(n - 1), scratch).ok(),
          "decode_height_tile_into accepted a span of the wrong size");

  if (n > kMaxRoundTripSamples) return;
  const auto again = tdb::encode_height_tile(tile->q, tile->width, tile->height, tile->quantum_m,
                                             tdb::EncodeOptions{header->predictor, 1});
  require(again.ok(), "a decoded tile does not re-encode");
  const auto back = tdb::decode_height_tile(*again);
  require(back.ok() && back->q == tile->q, "a decoded tile does not round-trip");
}

// Small deterministic generator for the seed tiles.
std::uint64_t splitmix(std::uint64_t& s) {
  std::uint64_t z = (s += 0x9e3779b97f4a7c15ULL);
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}

std::vector<std::uint8_t> encode(const std::vector<std::int32_t>& q, std::uint32_t w, std::uint32_t h,
                                 tdb::Predictor predictor, double quantum_m = 0.01) {
  auto blob = tdb::encode_height_tile(q, w, h, quantum_m, tdb::EncodeOptions{predictor, 3});
  require(blob.ok(), "a seed tile does not encode");
  require(tdb::decode_height_tile(*blob).ok(), "a seed tile does not decode");
  return std::move(*blob);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::span<const std::uint8_t> input(data, size);
  check_blob(input);
  if (size >= tdb::kEnvelopeHeaderBytes) {
    std::vector<std::uint8_t> fixed(input.begin(), input.end());
    fix_header(fixed);
    check_blob(fixed);
  }
  return 0;
}

std::vector<std::vector<std::uint8_t>> furrow::fuzz::seeds() {
  std::vector<std::vector<std::uint8_t>> out;
  const tdb::Predictor predictors[] = {tdb::Predictor::kNone, tdb::Predictor::kRow, tdb::Predictor::kLorenzo};

  // A single sample; a constant tile (no residual planes at all).
  out.push_back(encode({-7}, 1, 1, tdb::Predictor::kLorenzo));
  out.push_back(encode(std::vector<std::int32_t>(17 * 17, 1234), 17, 17, tdb::Predictor::kLorenzo));
  // A smooth slope crossing zero, with each predictor (one or two residual bytes).
  std::vector<std::int32_t> slope(17 * 17);
  for (std::int32_t j = 0; j < 17; ++j)
    for (std::int32_t i = 0; i < 17; ++i) slope[static_cast<std::size_t>(j * 17 + i)] = 37 * i - 53 * j + (i * j) % 5;
  for (const auto p : predictors) out.push_back(encode(slope, 17, 17, p));
  // Noise over the whole int32 range (four residual bytes), in a non-square tile.
  std::uint64_t state = 42;
  std::vector<std::int32_t> noise(33 * 9);
  for (auto& v : noise) v = static_cast<std::int32_t>(static_cast<std::uint32_t>(splitmix(state)));
  out.push_back(encode(noise, 33, 9, tdb::Predictor::kLorenzo));
  out.push_back(encode(noise, 9, 33, tdb::Predictor::kRow, 1e-6));
  // A full 257 x 257 terrain-like tile (three residual bytes at a fine quantum).
  std::vector<std::int32_t> terrain(257 * 257);
  for (std::size_t k = 0; k < terrain.size(); ++k)
    terrain[k] = static_cast<std::int32_t>(((k % 257) * (k / 257)) % 70001) * 97 + static_cast<std::int32_t>(splitmix(state) % 9);
  out.push_back(encode(terrain, 257, 257, tdb::Predictor::kLorenzo));

  // Every truncated prefix of a small valid blob, a blob one byte too long, and each byte of it
  // flipped (the CRC fix-up in the entry point takes header flips past the checksum).
  const std::vector<std::uint8_t> base = out[3];
  furrow::fuzz::add_damaged(out, base);
  // Header fields pushed to their limits: a 4097 x 4097 tile claimed by a tiny blob.
  constexpr std::size_t kLh = tdb::kEnvelopeHeaderBytes;  // the layer header: width at +2, height at +4
  auto huge = base;
  huge[kLh + 2] = 0x01; huge[kLh + 3] = 0x10; huge[kLh + 4] = 0x01; huge[kLh + 5] = 0x10;
  fix_header(huge);
  out.push_back(huge);
  // A version 1 blob (its own 44-byte header), from the golden files.
  out.push_back(furrow::fuzz::golden_blob("height_v1.blob"));
  return out;
}

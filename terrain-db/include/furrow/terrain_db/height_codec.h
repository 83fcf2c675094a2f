#pragma once
// Height tile codec: lossless to a stated quantum, with a predictor and zstd.
//
// Version 2 (written now) is the blob envelope (envelope.h, layer kHeight) with this layer
// header (26 bytes, little-endian) and the payload below:
//   0  u8  predictor   1  u8 residual bytes per sample (0..4)   2 u16 width   4 u16 height
//   6  f64 quantum [m] 14 i32 min   18 i32 max   22 i32 anchor (all in quanta)
// Version 1 (still read) has its own 44-byte header:
//   0  char[4] magic "FRHT"
//   4  u8      codec version (1)
//   5  u8      predictor (Predictor)
//   6  u8      residual bytes per sample after zigzag (0..4; 0 means a constant tile)
//   7  u8      reserved, 0
//   8  u16     width  [samples]
//   10 u16     height [samples]
//   12 u32     reserved, 0
//   16 f64     quantum [m]
//   24 i32     min, in quanta
//   28 i32     max, in quanta
//   32 i32     anchor, in quanta (the first sample; the predictor starts from it)
//   36 u32     payload bytes
//   40 u32     CRC-32 of bytes [0, 40)
//   44 ...     payload: one zstd frame (with its XXH64 content checksum) of the residuals,
//              zigzag-coded and split into byte planes (low bytes first), row-major.
// The header CRC and the zstd frame checksum together cover every byte of the blob.
//
// Prediction: kLorenzo predicts q[i,j] from q[i-1,j] + q[i,j-1] - q[i-1,j-1] (the 2D Lorenzo
// predictor, Ibarria et al. 2003), kRow from the left neighbour, kNone stores values minus the
// anchor. Decoders validate every field and never read or write past their buffers.

#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "furrow/terrain_db/result.h"

namespace furrow::tdb {

enum class Predictor : std::uint8_t { kNone = 0, kRow = 1, kLorenzo = 2 };

inline constexpr std::uint16_t kHeightCodecVersion = 2;   // written
inline constexpr std::size_t kHeightLayerHeaderBytes = 26;
inline constexpr std::size_t kHeightHeaderBytes = 24 + kHeightLayerHeaderBytes;  // envelope + layer header: the payload's offset (v2)
inline constexpr std::size_t kHeightHeaderBytesV1 = 44;
inline constexpr std::uint32_t kMaxTileSamples = 4097;  // per side

// A decoded height tile: width x height samples, row-major, row 0 southmost.
struct HeightTile {
  std::uint32_t width = 0;
  std::uint32_t height = 0;
  double quantum_m = 0.01;
  std::vector<std::int32_t> q;  // heights in quanta
  std::int32_t min_q = 0;
  std::int32_t max_q = 0;

  double height_m(std::uint32_t i, std::uint32_t j) const { return q[std::size_t{j} * width + i] * quantum_m; }
  double min_m() const { return min_q * quantum_m; }
  double max_m() const { return max_q * quantum_m; }
};

struct EncodeOptions {
  Predictor predictor = Predictor::kLorenzo;
  int zstd_level = 3;
};

// Quantise metres to quanta. Fails on NaN, infinities and values outside the int32 range.
Result<std::vector<std::int32_t>> quantize(std::span<const float> heights_m, double quantum_m);

// Encode width x height quantised samples. Fails on a bad size or quantum.
Result<std::vector<std::uint8_t>> encode_height_tile(std::span<const std::int32_t> q, std::uint32_t width,
                                                     std::uint32_t height, double quantum_m,
                                                     const EncodeOptions& options = {});

// What the header says, validated (magic, version, sizes, CRC). Does not decompress.
struct HeightTileHeader {
  Predictor predictor = Predictor::kLorenzo;
  std::uint8_t residual_bytes = 0;
  std::uint32_t width = 0;
  std::uint32_t height = 0;
  double quantum_m = 0.0;
  std::int32_t min_q = 0;
  std::int32_t max_q = 0;
  std::int32_t anchor_q = 0;
  std::uint32_t payload_bytes = 0;
  std::uint32_t payload_offset = 0;  // where the zstd frame starts in the blob
  std::uint16_t version = 0;         // the codec version the blob was written with
};
Result<HeightTileHeader> read_height_header(std::span<const std::uint8_t> blob);

// Decode a blob. Checks the header CRC, the zstd checksum, sizes, and that the decoded samples
// match the stored min and max.
Result<HeightTile> decode_height_tile(std::span<const std::uint8_t> blob);

// Decode into caller memory (out.size() must be width * height from the header); returns the header.
// `scratch` is reused between calls to avoid allocation in hot loops.
Result<HeightTileHeader> decode_height_tile_into(std::span<const std::uint8_t> blob, std::span<std::int32_t> out,
                                                 std::vector<std::uint8_t>& scratch);

namespace detail {
// The decoder's vectorised reconstruction (AVX2, where the CPU has it) on or off, for the tests
// and the fuzzer that hold it to the scalar one. Process-wide; on by default.
void set_vectorised_decode(bool on);
}  // namespace detail

}  // namespace furrow::tdb

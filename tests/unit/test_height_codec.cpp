// Height tile codec: lossless round trips, and every kind of bad bytes refused without
// reading out of bounds (run under the sanitize preset for the bounds part).

#include <gtest/gtest.h>
#include <zlib.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <random>

#include "furrow/terrain_db/format.h"
#include "furrow/terrain_db/envelope.h"
#include "furrow/terrain_db/height_codec.h"

namespace furrow::tdb {
namespace {

std::vector<std::int32_t> smooth_terrain(std::uint32_t w, std::uint32_t h, std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> phase(0, 6.28);
  const double p1 = phase(rng), p2 = phase(rng);
  std::normal_distribution<double> noise(0, 2.0);
  std::vector<std::int32_t> q(std::size_t{w} * h);
  for (std::uint32_t j = 0; j < h; ++j)
    for (std::uint32_t i = 0; i < w; ++i)
      q[std::size_t{j} * w + i] =
          static_cast<std::int32_t>(10000 * std::sin(i * 0.02 + p1) + 8000 * std::cos(j * 0.03 + p2) + 30 * i + noise(rng));
  return q;
}

struct RoundTripCase {
  const char* name;
  std::uint32_t width, height;
  Predictor predictor;
  int kind;  // 0 smooth, 1 constant, 2 white noise, 3 full int32 range, 4 noise of 2-byte residuals, 5 of 1-byte
  int residual_bytes = 0;  // the residual planes the encoder must choose (0: any): the decoder's paths per width
};

class RoundTrip : public ::testing::TestWithParam<RoundTripCase> {};

TEST_P(RoundTrip, DecodesExactlyWhatWasEncoded) {
  const auto& c = GetParam();
  std::vector<std::int32_t> q;
  if (c.kind == 0) q = smooth_terrain(c.width, c.height, 11);
  else q.assign(std::size_t{c.width} * c.height, 12345);
  std::mt19937 rng(5);
  if (c.kind == 2) for (auto& v : q) v = static_cast<std::int32_t>(rng() % 200000) - 100000;
  if (c.kind == 3)
    for (std::size_t k = 0; k < q.size(); ++k)
      q[k] = (k % 2) ? std::numeric_limits<std::int32_t>::max() : std::numeric_limits<std::int32_t>::min();
  // Independent noise per sample: Lorenzo residuals of a few times its spread.
  if (c.kind == 4) for (auto& v : q) v = static_cast<std::int32_t>(rng() % 12000) - 6000;
  if (c.kind == 5) for (auto& v : q) v = static_cast<std::int32_t>(rng() % 30) - 15 - 2000000;
  auto blob = encode_height_tile(q, c.width, c.height, 0.01, {c.predictor, 3});
  ASSERT_TRUE(blob) << blob.error().message;
  if (c.residual_bytes > 0) {
    auto hdr = read_height_header(*blob);
    ASSERT_TRUE(hdr);
    ASSERT_EQ(hdr->residual_bytes, c.residual_bytes);
  }
  auto tile = decode_height_tile(*blob);
  ASSERT_TRUE(tile) << tile.error().message;
  EXPECT_EQ(tile->width, c.width);
  EXPECT_EQ(tile->height, c.height);
  EXPECT_EQ(tile->q, q);
  EXPECT_EQ(tile->min_q, *std::min_element(q.begin(), q.end()));
  EXPECT_EQ(tile->max_q, *std::max_element(q.begin(), q.end()));
  EXPECT_DOUBLE_EQ(tile->quantum_m, 0.01);
}

INSTANTIATE_TEST_SUITE_P(
    Codec, RoundTrip,
    ::testing::Values(RoundTripCase{"single_sample", 1, 1, Predictor::kLorenzo, 0},
                      RoundTripCase{"one_row", 257, 1, Predictor::kLorenzo, 0},
                      RoundTripCase{"one_column", 1, 257, Predictor::kLorenzo, 0},
                      RoundTripCase{"edge_tile", 45, 257, Predictor::kLorenzo, 0},
                      RoundTripCase{"full_lorenzo", 257, 257, Predictor::kLorenzo, 0},
                      RoundTripCase{"full_row", 257, 257, Predictor::kRow, 0},
                      RoundTripCase{"full_none", 257, 257, Predictor::kNone, 0},
                      RoundTripCase{"constant", 257, 257, Predictor::kLorenzo, 1},
                      RoundTripCase{"white_noise", 129, 129, Predictor::kLorenzo, 2},
                      RoundTripCase{"int32_extremes_lorenzo", 33, 33, Predictor::kLorenzo, 3},
                      RoundTripCase{"int32_extremes_row", 33, 33, Predictor::kRow, 3},
                      RoundTripCase{"large_tile", 1025, 1025, Predictor::kLorenzo, 0},
                      // Both residual widths the vectorised decoder takes, at widths around its 8 lanes.
                      RoundTripCase{"one_byte_257", 257, 257, Predictor::kLorenzo, 5, 1},
                      RoundTripCase{"two_byte_257", 257, 257, Predictor::kLorenzo, 4, 2},
                      RoundTripCase{"one_byte_width_7", 7, 40, Predictor::kLorenzo, 5, 1},
                      RoundTripCase{"one_byte_width_8", 8, 40, Predictor::kLorenzo, 5, 1},
                      RoundTripCase{"two_byte_width_9", 9, 40, Predictor::kLorenzo, 4, 2},
                      RoundTripCase{"two_byte_width_16", 16, 3, Predictor::kLorenzo, 4, 2},
                      RoundTripCase{"one_byte_width_23", 23, 2, Predictor::kLorenzo, 5, 1}),
    [](const auto& p) { return std::string(p.param.name); });

// The vectorised reconstruction (AVX2 where the CPU has it) and the scalar one agree sample for
// sample on every width around the vector's 8 lanes, both residual widths it takes, values that
// wrap the int32 range, and damaged blobs (the same answer or the same refusal).
TEST(Codec, VectorisedAndScalarDecodeAgree) {
  std::mt19937 rng(17);
  struct Restore {
    ~Restore() { detail::set_vectorised_decode(true); }
  } restore;
  auto both = [&](std::span<const std::uint8_t> blob, const std::string& what) {
    detail::set_vectorised_decode(true);
    auto a = decode_height_tile(blob);
    detail::set_vectorised_decode(false);
    auto b = decode_height_tile(blob);
    ASSERT_EQ(a.ok(), b.ok()) << what;
    if (a.ok()) {
      EXPECT_EQ(a->q, b->q) << what;
      EXPECT_EQ(a->min_q, b->min_q) << what;
      EXPECT_EQ(a->max_q, b->max_q) << what;
    }
  };
  for (std::uint32_t w : {1u, 7u, 8u, 9u, 15u, 16u, 17u, 31u, 33u, 45u, 257u})
    for (std::uint32_t h : {1u, 2u, 3u, 40u})
      for (int kind = 0; kind < 3; ++kind) {
        std::vector<std::int32_t> q(std::size_t{w} * h);
        std::int64_t walk = std::numeric_limits<std::int32_t>::max() - 500;
        for (auto& v : q) {
          if (kind == 0) v = static_cast<std::int32_t>(rng() % 40) - 20;                // 1-byte residuals
          if (kind == 1) v = static_cast<std::int32_t>(rng() % 20000) - 10000;          // 2-byte residuals
          if (kind == 2) v = static_cast<std::int32_t>(walk += static_cast<int>(rng() % 200) - 100);  // near the top of int32
        }
        auto blob = encode_height_tile(q, w, h, 0.01, {Predictor::kLorenzo, 3});
        ASSERT_TRUE(blob) << blob.error().message;
        const std::string what = std::to_string(w) + "x" + std::to_string(h) + " kind " + std::to_string(kind);
        both(*blob, what);
        detail::set_vectorised_decode(true);
        auto tile = decode_height_tile(*blob);
        ASSERT_TRUE(tile) << what;
        EXPECT_EQ(tile->q, q) << what;
        if (w == 45 && h == 40)  // damaged copies of one blob of each kind
          for (std::size_t k = 0; k < blob->size(); k += 7) {
            std::vector<std::uint8_t> bad = *blob;
            bad[k] ^= 0x5A;
            both(bad, what + " flipped at " + std::to_string(k));
          }
      }
}

TEST(Codec, LorenzoCompressesTerrainBetterThanRowDeltas) {
  const auto q = smooth_terrain(257, 257, 3);
  auto lorenzo = encode_height_tile(q, 257, 257, 0.01, {Predictor::kLorenzo, 3});
  auto row = encode_height_tile(q, 257, 257, 0.01, {Predictor::kRow, 3});
  auto none = encode_height_tile(q, 257, 257, 0.01, {Predictor::kNone, 3});
  ASSERT_TRUE(lorenzo && row && none);
  EXPECT_LE(lorenzo->size(), row->size());
  EXPECT_LT(row->size(), none->size());
  EXPECT_LT(lorenzo->size(), q.size() * 4 / 2);  // better than 2:1 against int32
}

TEST(Codec, QuantizeRejectsNonFiniteAndOutOfRange) {
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const float inf = std::numeric_limits<float>::infinity();
  for (float bad : {nan, inf, -inf, 3e38f}) {
    std::vector<float> h = {1.0f, bad, 2.0f};
    auto q = quantize(h, 0.01);
    ASSERT_FALSE(q);
    EXPECT_EQ(q.error().code, ErrorCode::kInvalidArgument);
    EXPECT_NE(q.error().message.find("sample 1"), std::string::npos) << q.error().message;
  }
  std::vector<float> ok = {1.234f, -5.0f};
  auto q = quantize(ok, 0.01);
  ASSERT_TRUE(q);
  EXPECT_EQ((*q)[0], 123);
  EXPECT_EQ((*q)[1], -500);
  EXPECT_FALSE(quantize(ok, 0.0));
  EXPECT_FALSE(quantize(ok, std::nan("")));
}

TEST(Codec, EncodeRejectsBadSizes) {
  std::vector<std::int32_t> q(16, 0);
  EXPECT_FALSE(encode_height_tile(q, 0, 16, 0.01));
  EXPECT_FALSE(encode_height_tile(q, 5, 5, 0.01));
  EXPECT_FALSE(encode_height_tile(q, 4, 4, -1.0));
  std::vector<std::int32_t> big(std::size_t{kMaxTileSamples + 1}, 0);
  EXPECT_FALSE(encode_height_tile(big, kMaxTileSamples + 1, 1, 0.01));
}

std::vector<std::uint8_t> sample_blob(std::uint32_t n = 65) {
  const auto q = smooth_terrain(n, n, 7);
  auto blob = encode_height_tile(q, n, n, 0.01);
  EXPECT_TRUE(blob);
  return *blob;
}

// Layer header offsets inside the envelope (envelope.h, height_codec.h).
constexpr std::size_t kLh = kEnvelopeHeaderBytes;
void reseal_header(std::vector<std::uint8_t>& blob) { reseal_envelope(blob); }

TEST(Codec, EveryTruncatedPrefixIsRefused) {
  const auto blob = sample_blob();
  for (std::size_t n = 0; n < blob.size(); ++n) {
    // A copy of exactly n bytes, so reading past it is a sanitizer error, not silent.
    std::vector<std::uint8_t> prefix(blob.begin(), blob.begin() + static_cast<std::ptrdiff_t>(n));
    auto tile = decode_height_tile(prefix);
    ASSERT_FALSE(tile) << "prefix of " << n << " bytes decoded";
    EXPECT_EQ(tile.error().code, ErrorCode::kCorrupt);
  }
}

TEST(Codec, EveryFlippedByteIsDetected) {
  const auto blob = sample_blob();
  for (std::size_t k = 0; k < blob.size(); ++k) {
    auto bad = blob;
    bad[k] ^= 0x5a;
    auto tile = decode_height_tile(bad);
    EXPECT_FALSE(tile) << "flipped byte " << k << " of " << blob.size() << " went unnoticed";
  }
}

TEST(Codec, AppendedBytesAreRefused) {
  auto blob = sample_blob();
  blob.push_back(0);
  EXPECT_FALSE(decode_height_tile(blob));
}

TEST(Codec, UnknownVersionIsUnsupportedNotCorrupt) {
  auto blob = sample_blob();
  blob[6] = kHeightCodecVersion + 1;
  reseal_header(blob);
  auto tile = decode_height_tile(blob);
  ASSERT_FALSE(tile);
  EXPECT_EQ(tile.error().code, ErrorCode::kUnsupported);
  EXPECT_NE(tile.error().message.find("version"), std::string::npos);
}

TEST(Codec, ForgedHeadersWithValidChecksumAreRefused) {
  // A header that passes its CRC but lies about the payload must still be caught.
  struct Forge { const char* what; std::size_t offset; std::uint8_t value; };
  for (const Forge f : {Forge{"width", kLh + 2, 64}, Forge{"height", kLh + 4, 64}, Forge{"residual bytes", kLh + 1, 4},
                        Forge{"residual bytes > 4", kLh + 1, 9}, Forge{"predictor", kLh, 7}, Forge{"predictor swap", kLh, 1},
                        Forge{"min", kLh + 14, 0}, Forge{"raw payload length", 16, 3}, Forge{"width 0", kLh + 2, 0},
                        Forge{"layer", 5, 2}, Forge{"flags", 8, 0}, Forge{"layer header length", 10, 20}}) {
    auto blob = sample_blob();
    blob[f.offset] = f.value;
    if (f.offset == kLh + 2 && f.value == 0) blob[kLh + 3] = 0;
    reseal_header(blob);
    EXPECT_FALSE(decode_height_tile(blob)) << f.what;
  }
}

TEST(Codec, DecodeIntoChecksTheSpan) {
  const auto blob = sample_blob(33);
  std::vector<std::int32_t> out(33 * 33 - 1);
  std::vector<std::uint8_t> scratch;
  EXPECT_FALSE(decode_height_tile_into(blob, out, scratch));
  out.resize(33 * 33);
  EXPECT_TRUE(decode_height_tile_into(blob, out, scratch));
}

}  // namespace
}  // namespace furrow::tdb

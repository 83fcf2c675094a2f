// Fuzz target: arbitrary bytes into the relief tile decoder (decode_relief_tile: the envelope,
// v2, and v1's own header). A tile that decodes holds one depth per sample, none above the
// surface, and round-trips. Inputs are also tried with their envelope resealed.

#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "furrow/terrain_db/envelope.h"
#include "furrow/terrain_db/grid_layers.h"
#include "fuzz_support.h"

namespace {

namespace tdb = furrow::tdb;
constexpr const char* kTarget = "fuzz_relief";

constexpr furrow::fuzz::Require require{kTarget};

void check(std::span<const std::uint8_t> blob) {
  auto t = tdb::decode_relief_tile(blob);
  if (!t) return;
  require(t->depth_mm.size() == std::size_t{t->width} * t->height, "depths do not match the samples");
  require(t->coverage.size() == t->depth_mm.size(), "coverage does not match the samples");
  for (std::size_t k = 0; k < t->depth_mm.size(); ++k) {
    require(t->depth_mm[k] <= 0, "relief above the surface");
    require(t->depth_mm[k] < 0 || t->coverage[k] == 0, "coverage without a rut");
  }
  auto back = tdb::decode_relief_tile(tdb::encode_relief_tile(*t));
  require(back.ok() && back->depth_mm == t->depth_mm && back->coverage == t->coverage && back->width == t->width && back->height == t->height,
          "a decoded tile does not round-trip");
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  furrow::fuzz::run_with_resealed_envelope({data, size}, check);
  return 0;
}

std::vector<std::vector<std::uint8_t>> furrow::fuzz::seeds() {
  std::vector<std::vector<std::uint8_t>> out;
  out.push_back(tdb::encode_relief_tile({1, 1, {0}, {}}));
  tdb::ReliefTile t{33, 17, {}, {}};
  for (std::uint32_t k = 0; k < 33 * 17; ++k) {
    t.depth_mm.push_back(static_cast<std::int16_t>(k % 5 == 0 ? -static_cast<int>(k % 300) : 0));
    t.coverage.push_back(static_cast<std::uint8_t>(k % 251));
  }
  out.push_back(tdb::encode_relief_tile(t));
  furrow::fuzz::add_damaged(out, out.back());
  for (const char* g : {"relief_v1.blob", "relief_v2.blob", "relief_v3.blob"}) out.push_back(golden_blob(g));
  return out;
}

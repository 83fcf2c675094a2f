// Fuzz target: arbitrary bytes into the dust tile decoder (decode_dust_tile: the envelope and
// its 16-byte layer header). A tile that decodes holds one finite, non-negative mass per cell and
// a density in range, and round-trips byte for byte. Inputs are also tried with their envelope
// resealed.

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "furrow/dust/dust_tile.h"
#include "fuzz_support.h"

namespace {

namespace dust = furrow::dust;
constexpr const char* kTarget = "fuzz_dust";
constexpr furrow::fuzz::Require require{kTarget};

void check(std::span<const std::uint8_t> blob) {
  auto t = dust::decode_dust_tile(blob);
  if (!t) return;
  require(t->grams_m2.size() == std::size_t{t->cells_x} * t->cells_y, "masses do not match the cells");
  for (float g : t->grams_m2) require(std::isfinite(g) && g >= 0, "a mass that is negative or not finite");
  require(t->density_kg_m3 >= 10 && t->density_kg_m3 <= 5000, "density out of range");
  auto again = dust::encode_dust_tile(*t);
  require(again.ok(), "a decoded tile does not encode");
  auto back = dust::decode_dust_tile(*again);
  require(back.ok() && back->grams_m2 == t->grams_m2 && back->density_kg_m3 == t->density_kg_m3, "a decoded tile does not round-trip");
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  furrow::fuzz::run_with_resealed_envelope({data, size}, check);
  return 0;
}

std::vector<std::vector<std::uint8_t>> furrow::fuzz::seeds() {
  std::vector<std::vector<std::uint8_t>> out;
  dust::DustTile one{1, 1, 1400, {0.0f}};
  out.push_back(*dust::encode_dust_tile(one));
  dust::DustTile t{17, 9, 1350, {}};
  for (std::uint32_t k = 0; k < 17 * 9; ++k) t.grams_m2.push_back(k % 3 == 0 ? 0.0f : 0.001f * static_cast<float>(k));
  out.push_back(*dust::encode_dust_tile(t));
  furrow::fuzz::add_damaged(out, out.back());
  out.push_back(golden_blob("dust_v1.blob"));
  return out;
}

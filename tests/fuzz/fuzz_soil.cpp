// Fuzz target: arbitrary bytes into the soil tile decoder (decode_soil_tile: the envelope, v2,
// and the 32-byte header of v1). Properties beyond "no crash, no out-of-bounds access, no UB": a
// tile that decodes has a palette of 1..255 names and one id per cell (or none) within it, and
// round-trips (re-encoded and decoded again, the same tile). Each input is also tried with its
// envelope's sizes and CRC made consistent, so that mutations reach the payload.

#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "furrow/terrain_db/envelope.h"
#include "furrow/terrain_db/grid_layers.h"
#include "fuzz_support.h"

namespace {

namespace tdb = furrow::tdb;
constexpr const char* kTarget = "fuzz_soil";

constexpr furrow::fuzz::Require require{kTarget};

void check(std::span<const std::uint8_t> blob) {
  auto t = tdb::decode_soil_tile(blob);
  if (!t) return;
  require(!t->palette.empty() && t->palette.size() <= tdb::kMaxSoilPalette, "palette size out of range");
  require(t->ids.empty() || t->ids.size() == std::size_t{t->cells_x} * t->cells_y, "ids do not match the cells");
  for (std::uint8_t id : t->ids) require(id < t->palette.size(), "an id beyond the palette");
  auto again = tdb::encode_soil_tile(*t);
  require(again.ok(), "a decoded tile does not encode");
  auto back = tdb::decode_soil_tile(*again);
  require(back.ok() && back->palette == t->palette && back->ids == t->ids && back->cells_x == t->cells_x && back->cells_y == t->cells_y,
          "a decoded tile does not round-trip");
}

std::vector<std::uint8_t> encode(const tdb::SoilTile& t) {
  auto b = tdb::encode_soil_tile(t);
  require(b.ok(), "a seed tile does not encode");
  return std::move(*b);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  furrow::fuzz::run_with_resealed_envelope({data, size}, check);
  return 0;
}

std::vector<std::vector<std::uint8_t>> furrow::fuzz::seeds() {
  std::vector<std::vector<std::uint8_t>> out;
  out.push_back(encode({1, 1, {"grass"}, {}}));
  out.push_back(encode({256, 256, {"sand"}, {}}));
  tdb::SoilTile mixed{40, 24, {"grass", "mud", "sand", "snow"}, {}};
  for (std::uint32_t k = 0; k < 40 * 24; ++k) mixed.ids.push_back(static_cast<std::uint8_t>((k * 7 + k / 40) % 4));
  out.push_back(encode(mixed));
  furrow::fuzz::add_damaged(out, out.back());
  for (const char* g : {"soil_v1.blob", "soil_v2.blob"}) out.push_back(golden_blob(g));
  return out;
}

// Fuzz target: arbitrary bytes into the ocean tile decoder (decode_ocean_tile: the envelope and
// its 64-byte payload). A tile that decodes holds a sea state the codec accepts and round-trips. Inputs are also tried with their envelope resealed.

#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "furrow/ocean/ocean_tile.h"
#include "fuzz_support.h"

namespace {

namespace ocean = furrow::ocean;
constexpr const char* kTarget = "fuzz_ocean";
constexpr furrow::fuzz::Require require{kTarget};

void check(std::span<const std::uint8_t> blob) {
  auto t = ocean::decode_ocean_tile(blob);
  if (!t) return;
  require(ocean::check_sea_state(t->sea).ok(), "a decoded sea state the codec refuses");
  auto again = ocean::encode_ocean_tile(*t);
  require(again.ok(), "a decoded tile does not encode");
  auto back = ocean::decode_ocean_tile(*again);
  require(back.ok() && back->sea.spectrum == t->sea.spectrum && back->sea.hs_m == t->sea.hs_m && back->sea.tp_s == t->sea.tp_s &&
              back->sea.gamma == t->sea.gamma && back->sea.direction_deg == t->sea.direction_deg && back->sea.spreading_s == t->sea.spreading_s &&
              back->current_x_mps == t->current_x_mps && back->current_y_mps == t->current_y_mps,
          "a decoded tile does not round-trip");
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  furrow::fuzz::run_with_resealed_envelope({data, size}, check);
  return 0;
}

std::vector<std::vector<std::uint8_t>> furrow::fuzz::seeds() {
  std::vector<std::vector<std::uint8_t>> out;
  for (const char* spec : {"jonswap:2.5:7:1.93", "pm:3:9", "ittc:1:5", "regular:8:1.5"}) {
    ocean::OceanTile t;
    t.sea = *ocean::parse_sea_state(spec);
    t.sea.direction_deg = 30;
    t.current_y_mps = 0.25;
    out.push_back(*ocean::encode_ocean_tile(t));
  }
  furrow::fuzz::add_damaged(out, out.front());
  out.push_back(golden_blob("ocean_v1.blob"));
  return out;
}

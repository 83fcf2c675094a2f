// Fuzz target: arbitrary bytes into the track_patches decoder (decode_patch_set: the envelope,
// the tracks v3 layer header and patch records, no mesh). A set that decodes has sane geometry,
// convex counter-clockwise patches and no mesh, and re-encodes to bytes that decode to the same
// set; merging it with itself gives it back. Inputs are also tried with their envelope resealed.

#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "furrow/terrain_db/envelope.h"
#include "furrow/tracks/patch.h"
#include "furrow/tracks/track_tile.h"
#include "fuzz_support.h"

namespace {

namespace tracks = furrow::tracks;
constexpr const char* kTarget = "fuzz_track_patches";

constexpr furrow::fuzz::Require require{kTarget};

void check(std::span<const std::uint8_t> blob) {
  auto t = tracks::decode_patch_set(blob);
  if (!t) return;
  require(t->cells >= 1 && t->cells <= 4096 && t->spacing_m > 0, "bad geometry decoded");
  require(t->mesh.triangles.empty() && t->replaced.empty(), "a patch set with a mesh decoded");
  for (const auto& p : t->patches) require(tracks::is_convex_ccw(p.quad), "a patch that is not convex");
  const auto again = tracks::encode_patch_set(*t);
  auto back = tracks::decode_patch_set(again);
  require(back.ok(), "a decoded set does not decode after re-encoding");
  require(tracks::encode_patch_set(*back) == again, "re-encoding is not stable");
  auto self = tracks::merge_patch_sets(again, again);
  require(self.ok() && *self == again, "merging a set with itself changes it");
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  furrow::fuzz::run_with_resealed_envelope({data, size}, check);
  return 0;
}

std::vector<std::vector<std::uint8_t>> furrow::fuzz::seeds() {
  std::vector<std::vector<std::uint8_t>> out;
  out.push_back(golden_blob("track_patches_v1.blob"));
  furrow::fuzz::add_damaged(out, out.back());
  return out;
}

// Fuzz target: arbitrary bytes into the tracks tile decoder (decode_track_tile: the envelope,
// v3 and v4, and the 48-byte header of v1 and v2). A tile that decodes has sane geometry, convex
// counter-clockwise patches, triangles that name existing vertices, replaced triangles in
// order within the tile, and re-encodes to bytes that decode to the same tile. Inputs are also
// tried with their envelope resealed.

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
constexpr const char* kTarget = "fuzz_tracks";

constexpr furrow::fuzz::Require require{kTarget};

void check(std::span<const std::uint8_t> blob) {
  auto t = tracks::decode_track_tile(blob);
  if (!t) return;
  require(t->cells >= 1 && t->cells <= 4096 && t->spacing_m > 0, "bad geometry decoded");
  require(t->refine_m == 0 || t->refine_m >= 0.01, "a resolution finer than 0.01 m decoded");
  for (const auto& list : {&t->patches, &t->set_aside})
    for (const auto& p : *list) require(tracks::is_convex_ccw(p.quad), "a patch that is not convex");
  require(t->version >= 4 || t->set_aside.empty(), "patches set aside in a tile older than v4");
  for (const auto& tri : t->mesh.triangles)
    for (std::uint32_t v : tri) require(v < t->mesh.vertices.size(), "a triangle names a missing vertex");
  for (std::size_t k = 1; k < t->replaced.size(); ++k) require(t->replaced[k - 1] < t->replaced[k], "replaced triangles out of order");
  const auto again = tracks::encode_track_tile(*t);
  auto back = tracks::decode_track_tile(again);
  require(back.ok(), "a decoded tile does not decode after re-encoding");
  require(tracks::encode_track_tile(*back) == again, "re-encoding is not stable");
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  furrow::fuzz::run_with_resealed_envelope({data, size}, check);
  return 0;
}

std::vector<std::vector<std::uint8_t>> furrow::fuzz::seeds() {
  std::vector<std::vector<std::uint8_t>> out;
  for (const char* g : {"tracks_v1.blob", "tracks_v2.blob", "tracks_v3.blob", "tracks_v4.blob"}) out.push_back(golden_blob(g));
  furrow::fuzz::add_damaged(out, out.back());
  return out;
}

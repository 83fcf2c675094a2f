#pragma once
// Synthetic worlds: fractal terrain with a sea, coastal plains, river valleys and ridged
// mountain ranges, generated tile by tile (peak memory independent of the world's size) and
// deterministic for a seed. Heights are a pure function of the sample's position, so any
// tile can be made alone and shared edges agree bit for bit.
//
// Noise: gradient noise (Perlin, "Improving Noise", SIGGRAPH 2002) summed as fractional
// Brownian motion; mountains are Musgrave's ridged multifractal (Ebert et al., "Texturing and
// Modeling", ch. 16); valleys are the zero set of a domain-warped noise field.

#include <cstdint>
#include <filesystem>
#include <functional>

#include "furrow/terrain_db/database.h"
#include "furrow/terrain_db/result.h"

namespace furrow::pre {

struct SynthParams {
  std::uint32_t size = 2049;     // samples per side
  double spacing_m = 2.0;        // sample spacing [m]
  std::uint64_t seed = 1;
  double sea_level_m = 0.0;      // [m]
  double quantum_m = 0.01;       // [m]
  std::uint32_t tile_size = 256; // intervals
};

// The height field itself [m] at local position (x_m, y_m), for a world of extent_m.
class SynthField {
 public:
  SynthField(const SynthParams& params);
  double height_m(double x_m, double y_m) const;

 private:
  SynthParams p_;
  double extent_m_;
  int detail_octaves_;
};

struct SynthOptions {
  bool overwrite = false;
  unsigned threads = 0;
  std::function<void(std::uint64_t, std::uint64_t)> progress;  // tiles done, total (all levels)
};

struct SynthReport {
  std::uint64_t tiles_written = 0;
  double seconds = 0.0;
};

Result<SynthReport> synth_world(const std::filesystem::path& out, const SynthParams& params,
                                const SynthOptions& options = {});

}  // namespace furrow::pre

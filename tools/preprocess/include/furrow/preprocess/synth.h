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
#include <vector>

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
//
// For speed the field is split by wavelength: everything longer than about 16 samples is
// evaluated on a global lattice every kLattice samples and interpolated bilinearly; the short
// octaves are evaluated at every sample. The lattice is global, so the result is still a pure
// function of the sample's position.
class SynthField {
 public:
  static constexpr std::uint32_t kLattice = 4;  // samples between lattice points

  explicit SynthField(const SynthParams& params);
  // Height [m] of level-0 sample (i, j).
  double sample_m(std::uint32_t i, std::uint32_t j) const;
  // Heights [m] of the w x h samples starting at (i0, j0), row-major, into `out`.
  void tile_into(std::uint32_t i0, std::uint32_t j0, std::uint32_t w, std::uint32_t h, std::vector<double>& out) const;

 private:
  double low_m(double x_m, double y_m) const;   // wavelengths longer than the split
  double high_m(double x_m, double y_m) const;  // wavelengths shorter than the split
  SynthParams p_;
  double extent_m_;
  int hill_octaves_low_, hill_octaves_high_;
  int rough_octaves_low_, rough_octaves_high_;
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

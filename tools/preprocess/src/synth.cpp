#include "furrow/preprocess/synth.h"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <numbers>

#include "furrow/terrain_db/pipeline.h"
#include "furrow/terrain_db/pyramid.h"
#include "staged_output.h"

namespace furrow::pre {
namespace {

std::uint32_t hash3(std::int64_t x, std::int64_t y, std::uint64_t seed) {
  std::uint64_t h = static_cast<std::uint64_t>(x) * 0x9E3779B97F4A7C15ULL ^ static_cast<std::uint64_t>(y) * 0xC2B2AE3D27D4EB4FULL ^ seed;
  h ^= h >> 33; h *= 0xff51afd7ed558ccdULL;
  h ^= h >> 33; h *= 0xc4ceb9fe1a85ec53ULL;
  h ^= h >> 33;
  return static_cast<std::uint32_t>(h);
}

struct Gradients {
  std::array<double, 256> gx{}, gy{};
  Gradients() {
    for (int k = 0; k < 256; ++k) {
      const double a = 2.0 * std::numbers::pi * k / 256.0;
      gx[static_cast<std::size_t>(k)] = std::cos(a);
      gy[static_cast<std::size_t>(k)] = std::sin(a);
    }
  }
};
const Gradients kGrad;

double fade(double t) { return t * t * t * (t * (t * 6 - 15) + 10); }

// Gradient noise in about [-0.7, 0.7].
double noise(double x, double y, std::uint64_t seed) {
  const double fx = std::floor(x), fy = std::floor(y);
  const auto ix = static_cast<std::int64_t>(fx), iy = static_cast<std::int64_t>(fy);
  const double dx = x - fx, dy = y - fy;
  auto dot = [&](std::int64_t cx, std::int64_t cy, double px, double py) {
    const std::size_t g = hash3(cx, cy, seed) & 255u;
    return kGrad.gx[g] * px + kGrad.gy[g] * py;
  };
  const double n00 = dot(ix, iy, dx, dy), n10 = dot(ix + 1, iy, dx - 1, dy);
  const double n01 = dot(ix, iy + 1, dx, dy - 1), n11 = dot(ix + 1, iy + 1, dx - 1, dy - 1);
  const double u = fade(dx), v = fade(dy);
  const double a = n00 + u * (n10 - n00), b = n01 + u * (n11 - n01);
  return a + v * (b - a);
}

// Octaves [first, first + count) of an fBm of `total` octaves, normalised as the whole sum, so
// that splitting the octaves between two calls adds up to the same field.
double fbm_part(double x, double y, int first, int count, int total, std::uint64_t seed, double gain = 0.5) {
  double norm = 0, amp = 1;
  for (int o = 0; o < total; ++o, amp *= gain) norm += amp;
  double sum = 0;
  amp = 1;
  for (int o = 0; o < first + count; ++o) {
    if (o >= first) sum += amp * noise(x, y, seed + static_cast<std::uint64_t>(o) * 7919);
    amp *= gain;
    // Rotate each octave (and double its frequency) so lattice artefacts do not line up.
    const double nx = 1.6 * x + 1.2 * y, ny = -1.2 * x + 1.6 * y;
    x = nx; y = ny;
  }
  return sum / norm;
}

double fbm(double x, double y, int octaves, std::uint64_t seed, double gain = 0.5) {
  return fbm_part(x, y, 0, octaves, octaves, seed, gain);
}

// Musgrave's ridged multifractal, in [0, ~1].
double ridged(double x, double y, int octaves, std::uint64_t seed) {
  double sum = 0, amp = 0.5, weight = 1, norm = 0;
  for (int o = 0; o < octaves; ++o) {
    double n = 1.0 - std::fabs(noise(x, y, seed + static_cast<std::uint64_t>(o) * 104729) * 1.4);
    n *= n;
    n *= weight;
    weight = std::clamp(n * 2.0, 0.0, 1.0);
    sum += n * amp;
    norm += amp;
    amp *= 0.5;
    const double nx = 1.6 * x + 1.2 * y, ny = -1.2 * x + 1.6 * y;
    x = nx; y = ny;
  }
  return sum / norm;
}

double smoothstep(double a, double b, double x) {
  const double t = std::clamp((x - a) / (b - a), 0.0, 1.0);
  return t * t * (3 - 2 * t);
}

}  // namespace

namespace {
// Octaves whose wavelength is at least this many samples go on the lattice.
constexpr double kSplitSamples = 16.0;
int octaves_down_to(double base_wavelength_m, double min_wavelength_m) {
  return std::clamp(static_cast<int>(std::floor(std::log2(base_wavelength_m / min_wavelength_m))) + 1, 0, 16);
}
}  // namespace

SynthField::SynthField(const SynthParams& params) : p_(params) {
  extent_m_ = (params.size - 1) * params.spacing_m;
  // Octaves run down to about four samples per wavelength.
  const int hills = std::max(1, octaves_down_to(1500.0, 4.0 * params.spacing_m));
  hill_octaves_low_ = std::min(hills, std::max(1, octaves_down_to(1500.0, kSplitSamples * params.spacing_m)));
  hill_octaves_high_ = hills - hill_octaves_low_;
  const int rough = std::max(1, octaves_down_to(80.0, 4.0 * params.spacing_m));
  rough_octaves_low_ = std::min(rough, octaves_down_to(80.0, kSplitSamples * params.spacing_m));
  rough_octaves_high_ = rough - rough_octaves_low_;
}

namespace {
// The shape of the land: continents, coasts, mountain ranges and valleys. Returns the weights
// the detail octaves need along with the large-scale height.
struct Shape { double base_m, land, range_mask; };
}  // namespace

double SynthField::low_m(double x_m, double y_m) const {
  const std::uint64_t s = p_.seed * 0x100000001B3ULL;
  // World-relative coordinates for the continents, so every world, small or large, has both
  // sea and land; the rest is in metres so that detail has a physical size.
  const double L = std::max(extent_m_, 1.0);
  const double u = x_m / L, v = y_m / L;

  // Continents: low-frequency fBm plus a tilt that puts the sea toward one corner.
  const double corner = 0.5 * (u + v) - 0.35;
  const double continent = fbm(u * 2.2 + 11.3, v * 2.2 - 4.1, 4, s + 1) * 0.9 + corner * 1.1;

  // Coastline shape: beaches and shelves near zero, land rises inland.
  const double land = smoothstep(-0.02, 0.35, continent);
  const double sea_floor = -std::min(1.0, -std::min(continent, 0.0) * 4.0) * 60.0;

  // Mountain ranges where a second low-frequency field is high, away from the coast.
  const double range_mask = smoothstep(0.05, 0.45, fbm(u * 1.7 - 3.3, v * 1.7 + 8.8, 3, s + 2)) * land;
  const double mountain_scale_m = std::min(6000.0, L / 2.5);
  const double mountains =
      range_mask > 0.0 ? range_mask * ridged(x_m / mountain_scale_m + 5.1, y_m / mountain_scale_m - 2.7, 7, s + 3) : 0.0;

  // River valleys: where a warped noise crosses zero, carved into land (not into the sea).
  const double valley_scale_m = std::min(3000.0, L / 3.0);
  const double wx = x_m / valley_scale_m + 0.8 * fbm(x_m / (2 * valley_scale_m), y_m / (2 * valley_scale_m), 2, s + 4);
  const double wy = y_m / valley_scale_m + 0.8 * fbm(x_m / (2 * valley_scale_m) + 3.7, y_m / (2 * valley_scale_m), 2, s + 5);
  const double river = std::fabs(noise(wx, wy, s + 6));
  const double valley = (1.0 - smoothstep(0.0, 0.12, river)) * land;

  // Rolling hills, rougher in the ranges, and metre-scale roughness that a vehicle feels:
  // here only their long octaves.
  const double hill_amp = 10.0 + 140.0 * range_mask + 30.0 * land;
  const double rough_amp = 0.3 + 1.5 * land + 6.0 * range_mask;
  const int hills_total = hill_octaves_low_ + hill_octaves_high_, rough_total = rough_octaves_low_ + rough_octaves_high_;
  const double hills = fbm_part(x_m / 1500.0 + 0.37, y_m / 1500.0 - 0.71, 0, hill_octaves_low_, hills_total, s + 7);
  const double rough = rough_octaves_low_ > 0
                           ? fbm_part(x_m / 80.0 + 3.1, y_m / 80.0 + 1.9, 0, rough_octaves_low_, rough_total, s + 8, 0.55)
                           : 0.0;

  return land * (4.0 + 90.0 * smoothstep(0.0, 1.0, continent))  // plains climbing inland
         + mountains * 1200.0                                    // ranges up to ~1200 m
         + hills * hill_amp + rough * rough_amp                  // long octaves of the detail
         - valley * (20.0 + 160.0 * range_mask)                  // valleys, deeper in the ranges
         + (1.0 - land) * sea_floor + p_.sea_level_m;
}

double SynthField::high_m(double x_m, double y_m) const {
  // The short octaves of hills and roughness, with fixed amplitudes: their large-scale
  // modulation is small next to their own variation.
  const std::uint64_t s = p_.seed * 0x100000001B3ULL;
  const int hills_total = hill_octaves_low_ + hill_octaves_high_, rough_total = rough_octaves_low_ + rough_octaves_high_;
  double h = 0;
  if (hill_octaves_high_ > 0)
    h += 40.0 * fbm_part(x_m / 1500.0 + 0.37, y_m / 1500.0 - 0.71, hill_octaves_low_, hill_octaves_high_, hills_total, s + 7);
  if (rough_octaves_high_ > 0)
    h += 1.8 * fbm_part(x_m / 80.0 + 3.1, y_m / 80.0 + 1.9, rough_octaves_low_, rough_octaves_high_, rough_total, s + 8, 0.55);
  return h;
}

double SynthField::sample_m(std::uint32_t i, std::uint32_t j) const {
  std::vector<double> out;
  tile_into(i, j, 1, 1, out);
  return out[0];
}

void SynthField::tile_into(std::uint32_t i0, std::uint32_t j0, std::uint32_t w, std::uint32_t h, std::vector<double>& out) const {
  const double sp = p_.spacing_m;
  // The lattice points around the tile, every kLattice samples from the world's origin.
  const std::uint32_t li0 = i0 / kLattice, lj0 = j0 / kLattice;
  const std::uint32_t li1 = (i0 + w - 1) / kLattice + 1, lj1 = (j0 + h - 1) / kLattice + 1;
  const std::uint32_t lw = li1 - li0 + 1, lh = lj1 - lj0 + 1;
  std::vector<double> lattice(std::size_t{lw} * lh);
  for (std::uint32_t b = 0; b < lh; ++b)
    for (std::uint32_t a = 0; a < lw; ++a)
      lattice[std::size_t{b} * lw + a] = low_m((li0 + a) * kLattice * sp, (lj0 + b) * kLattice * sp);
  out.resize(std::size_t{w} * h);
  constexpr double inv = 1.0 / kLattice;
  for (std::uint32_t j = 0; j < h; ++j) {
    const std::uint32_t gj = j0 + j;
    const std::uint32_t b = gj / kLattice - lj0;
    const double fy = (gj % kLattice) * inv;
    for (std::uint32_t i = 0; i < w; ++i) {
      const std::uint32_t gi = i0 + i;
      const std::uint32_t a = gi / kLattice - li0;
      const double fx = (gi % kLattice) * inv;
      const double* r0 = &lattice[std::size_t{b} * lw + a];
      const double* r1 = r0 + lw;
      const double low = (r0[0] * (1 - fx) + r0[1] * fx) * (1 - fy) + (r1[0] * (1 - fx) + r1[1] * fx) * fy;
      out[std::size_t{j} * w + i] = low + high_m(gi * sp, gj * sp);
    }
  }
}

Result<SynthReport> synth_world(const std::filesystem::path& out, const SynthParams& params, const SynthOptions& options) {
  const auto t0 = std::chrono::steady_clock::now();
  tdb::WorldMeta meta;
  meta.width = meta.height = params.size;
  meta.spacing_x_m = meta.spacing_y_m = params.spacing_m;
  meta.crs_spacing_x = meta.crs_spacing_y = params.spacing_m;
  meta.tile_size = params.tile_size;
  meta.quantum_m = params.quantum_m;
  meta.sea_level_m = params.sea_level_m;
  meta.source = "synth seed=" + std::to_string(params.seed);
  if (params.size < tdb::kMinWorldSamples || params.size > tdb::kMaxWorldSamples)
    return make_error(ErrorCode::kInvalidArgument, "--size " + std::to_string(params.size) + " is outside " +
                                                       std::to_string(tdb::kMinWorldSamples) + ".." +
                                                       std::to_string(tdb::kMaxWorldSamples));
  meta.levels = tdb::count_levels(meta.width, meta.height, meta.tile_size);
  FURROW_TRY(tdb::validate(meta));

  StagedOutput staged(out);
  FURROW_TRY(staged.prepare(options.overwrite));
  auto created = tdb::TerrainDb::create(staged.temp(), meta, tdb::CreateOptions{true, tdb::Durability::kNormal});
  if (!created) return std::move(created).error();
  tdb::TerrainDb& db = *created;

  const SynthField field(params);
  const tdb::LevelGrid g0 = db.grid(0);
  const std::uint64_t total = tdb::total_tiles(meta);

  tdb::PipelineOptions popts;
  popts.threads = options.threads;
  if (options.progress) popts.progress = [&](std::uint64_t done, std::uint64_t) { options.progress(done, total); };
  FURROW_TRY(tdb::run_tile_pipeline(
      db, g0.tile_count(),
      [&](std::uint64_t item, unsigned) -> Result<std::vector<tdb::TileWrite>> {
        const tdb::TileId id{0, static_cast<std::uint32_t>(item % g0.tiles_x), static_cast<std::uint32_t>(item / g0.tiles_x)};
        const std::uint32_t w = g0.tile_width(id.x), h = g0.tile_height(id.y);
        const std::uint32_t i0 = g0.tile_first(id.x), j0 = g0.tile_first(id.y);
        std::vector<double> heights;
        field.tile_into(i0, j0, w, h, heights);
        std::vector<std::int32_t> q(heights.size());
        const double inv_q = 1.0 / params.quantum_m;
        for (std::size_t k = 0; k < q.size(); ++k) q[k] = static_cast<std::int32_t>(std::nearbyint(heights[k] * inv_q));
        auto tw = tdb::make_height_write(meta, id, q, w, h);
        if (!tw) return std::move(tw).error();
        std::vector<tdb::TileWrite> v;
        v.push_back(std::move(*tw));
        return v;
      },
      popts));

  tdb::PipelineOptions pyr = popts;
  if (options.progress)
    pyr.progress = [&](std::uint64_t done, std::uint64_t) { options.progress(g0.tile_count() + done, total); };
  FURROW_TRY(tdb::build_pyramid(db, pyr));
  FURROW_TRY(db.set_complete(true));
  FURROW_TRY(staged.commit(std::move(db)));
  SynthReport report;
  report.tiles_written = total;
  report.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return report;
}

}  // namespace furrow::pre

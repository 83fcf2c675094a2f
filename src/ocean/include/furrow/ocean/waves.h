#pragma once
// Waves (MODEL.md 3.2): sea spectra, the dispersion relation at any depth, and a wave field of
// superposed components, regular or drawn from a spectrum, that every user of the sea surface
// evaluates the same way (rendering and ship forces alike).
//
// Spectra in terms of the significant wave height Hs and the peak period Tp, omega in rad/s:
//   Pierson-Moskowitz: S(w) = 5/16 Hs^2 wp^4 w^-5 exp(-5/4 (wp/w)^4)   (the ITTC / Bretschneider
//     two-parameter spectrum is the same curve written with Hs and Tp: `ittc` names it so)
//   JONSWAP (DNV-RP-C205 form): A_gamma S_PM(w) gamma^exp(-(w - wp)^2 / (2 sigma^2 wp^2)),
//     sigma 0.07 below the peak and 0.09 above, A_gamma = 1 - 0.287 ln(gamma)
// Irregular seas: N components over [0.2 wp, 5 wp] in equal bins, each at a frequency jittered
// within its bin (so the record does not repeat), amplitude sqrt(2 S(w) dw), a random phase, and
// a direction drawn from the cos^2s((theta - theta0) / 2) spreading (one direction per
// frequency). Deterministic for a seed (a portable generator: the same sea on every platform).

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "furrow/terrain_db/result.h"

namespace furrow::ocean {
namespace detail {
struct WaveArrays;
}

inline constexpr double kGravity = 9.81;

enum class Spectrum { kRegular, kPiersonMoskowitz, kJonswap, kIttc };
const char* to_string(Spectrum s) noexcept;

struct SeaState {
  Spectrum spectrum = Spectrum::kJonswap;
  double hs_m = 2.0;        // significant wave height (regular: twice the amplitude)
  double tp_s = 8.0;        // peak period (regular: the period)
  double gamma = 3.3;       // JONSWAP peak enhancement
  double direction_deg = 0; // where the waves travel toward, counter-clockwise from +x
  double spreading_s = 0;   // cos^2s spreading exponent; 0: long-crested (no spreading)
};

// The period and height of a sea a ship can meet: a period in [0.5, 100) s, a height in (0, 50) m,
// and no steeper than a deep-water wave breaks, H / L <= 1/7 with L = g T^2 / (2 pi) (a 2 m wave
// of 1e-9 s was taken). kInvalidArgument with one line naming the limit.
Status check_wave_shape(double tp_s, double hs_m);

// "regular:PERIOD:AMPLITUDE", "jonswap:HS:TP[:GAMMA]", "pm:HS:TP", "ittc:HS:TP": kInvalidArgument
// with one line for anything else, a period or height check_wave_shape refuses, gamma outside
// [1, 10].
Result<SeaState> parse_sea_state(const std::string& spec);

// Spectral density S(w) [m^2 s/rad] of a state (0 for the regular wave).
double spectral_density(const SeaState& state, double omega_rad_s) noexcept;

// The wavenumber of angular frequency omega in water of depth h [m] (infinite: deep water),
// omega^2 = g k tanh(k h), by Newton from the deep-water guess.
double wavenumber(double omega_rad_s, double depth_m) noexcept;

struct WaveComponent {
  double omega = 0, amplitude = 0, phase = 0, direction_rad = 0;
  double k = 0;              // wavenumber at the field's depth
  double ux = 1, uy = 0;     // the direction's (cos, sin)
  double kx = 0, ky = 0;     // k (ux, uy)
};

// What a ship feels and a renderer draws of the sea: the surface elevation and, below it, the
// incident wave's pressure head sum_j a_j e^{k_j min(z, 0)} cos(theta_j) (p = rho g (head - z)
// under the mean level). Every sea (one field, a world's blend of tiles) answers the same way.
class SeaSurface {
 public:
  virtual ~SeaSurface() = default;
  virtual double elevation(double x_m, double y_m, double t_s) const = 0;
  // The elevation and the pressure head at depth z [m, 0 at the mean level].
  virtual void sample(double x_m, double y_m, double z_m, double t_s, double& eta_m, double& head_m) const = 0;
  // For renderers, at (x, y): the elevation, its slope (for normals) and Gerstner's horizontal
  // displacement sum_j a_j u_j sin(theta_j) (the linear field's particle orbits at the surface).
  struct Point {
    double eta_m = 0, slope_x = 0, slope_y = 0, shift_x_m = 0, shift_y_m = 0;
  };
  virtual Point surface(double x_m, double y_m, double t_s) const = 0;
  // No crest is higher than this [m] (a point above it is dry without asking).
  virtual double crest_bound_m() const = 0;

  // The elevation and the pressure head on a horizontal grid at depth levels, all at once (what a
  // ship samples each step: evaluating the components once per grid node instead of once per
  // hull vertex, see ships::MotionConfig::wave_grid_m). Node (a, b), 0 <= a < nu, 0 <= b < nv,
  // lies at (x0, y0) + a h (ux, uy) + b h (-uy, ux), (ux, uy) a unit vector; level l at depth
  // z = -l dz. Writes eta[a + nu b] and head[(a + nu b) levels + l] (level 0 is the surface:
  // head = eta there). The default answers through sample(), node by node; a field answers
  // with sums over its components that cost a few multiplications per node and component.
  struct Grid {
    double x0_m = 0, y0_m = 0, ux = 1, uy = 0, spacing_m = 1;
    int nu = 0, nv = 0;
    double level_spacing_m = 1;
    int levels = 1;
    std::size_t nodes() const { return static_cast<std::size_t>(nu) * static_cast<std::size_t>(nv); }
    double node_x(int a, int b) const { return x0_m + spacing_m * (a * ux - b * uy); }
    double node_y(int a, int b) const { return y0_m + spacing_m * (a * uy + b * ux); }
  };
  virtual void sample_grid(const Grid& grid, double t_s, double* eta_m, double* head_m) const;
  // How many components a point's sums run over (the most of any field of the sea; 0: unknown),
  // so that a caller can tell whether a grid pays.
  virtual std::size_t components_per_point() const { return 0; }
};

class WaveField final : public SeaSurface {
 public:
  // Over water of depth h [m] (infinite: deep water): the wavenumbers follow it, so waves shorten
  // and slow toward a coast. Fails on an invalid state, a component count outside 1..10000, a
  // depth that is not positive.
  static Result<WaveField> make(const SeaState& state, std::uint64_t seed, int components = 200, double depth_m = 1e9);
  // The same components over another depth (the same seed and state give the same frequencies,
  // amplitudes, phases and directions: fields of neighbouring tiles differ only in k).
  WaveField at_depth(double depth_m) const;
  double elevation(double x_m, double y_m, double t_s) const override;
  void sample(double x_m, double y_m, double z_m, double t_s, double& eta_m, double& head_m) const override;
  Point surface(double x_m, double y_m, double t_s) const override;
  double crest_bound_m() const override { return crest_bound_m_; }
  void sample_grid(const Grid& grid, double t_s, double* eta_m, double* head_m) const override;
  std::size_t components_per_point() const override { return components_.size(); }
  const std::vector<WaveComponent>& components() const { return components_; }
  const SeaState& state() const { return state_; }
  double depth_m() const { return depth_m_; }
  // sum a^2 / 2: the field's variance.
  double variance() const;

 private:
  void set_depth(double depth_m);
  SeaState state_;
  double depth_m_ = 1e9, crest_bound_m_ = 0;  // sum of the amplitudes
  std::vector<WaveComponent> components_;
  std::shared_ptr<const detail::WaveArrays> arrays_;  // the components as arrays, for the sums
};

}  // namespace furrow::ocean

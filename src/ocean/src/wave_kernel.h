#pragma once
// The sums over a wave field's components that every evaluation of the sea comes down to, on
// arrays (structure of arrays) so that the compiler vectorises cos and exp (wave_kernel.cpp is
// built with -O3 -ffast-math: glibc's libmvec, two lanes on any x86-64). The inputs are a
// validated field's finite constants.

#include <cstddef>
#include <vector>

namespace furrow::ocean::detail {

struct WaveArrays {
  std::vector<double> kx, ky, k, amplitude, omega, phase, ux, uy;
  std::size_t size() const { return kx.size(); }
};

// eta = sum a cos(theta); head = sum a cos(theta) e^{k z} (z < 0) or eta (z >= 0),
// theta = kx x + ky y - omega t + phase.
void wave_sample(const WaveArrays& w, double x, double y, double z, double t, double& eta, double& head) noexcept;
double wave_elevation(const WaveArrays& w, double x, double y, double t) noexcept;
// eta, its slope and the horizontal (Gerstner) displacement sum a u sin(theta).
void wave_surface(const WaveArrays& w, double x, double y, double t, double& eta, double& dx, double& dy, double& hx, double& hy) noexcept;

}  // namespace furrow::ocean::detail

// Built with -O3 -ffast-math (src/ocean/CMakeLists.txt): see wave_kernel.h.
#include "wave_kernel.h"

#include <cmath>

namespace furrow::ocean::detail {

void wave_sample(const WaveArrays& w, double x, double y, double z, double t, double& eta, double& head) noexcept {
  const std::size_t n = w.size();
  const double* __restrict kx = w.kx.data();
  const double* __restrict ky = w.ky.data();
  const double* __restrict k = w.k.data();
  const double* __restrict a = w.amplitude.data();
  const double* __restrict om = w.omega.data();
  const double* __restrict ph = w.phase.data();
  double e = 0, h = 0;
  if (z >= 0) {
    for (std::size_t j = 0; j < n; ++j) e += a[j] * std::cos(kx[j] * x + ky[j] * y - om[j] * t + ph[j]);
    eta = e, head = e;
    return;
  }
  for (std::size_t j = 0; j < n; ++j) {
    const double v = a[j] * std::cos(kx[j] * x + ky[j] * y - om[j] * t + ph[j]);
    e += v;
    h += v * std::exp(k[j] * z);
  }
  eta = e, head = h;
}

double wave_elevation(const WaveArrays& w, double x, double y, double t) noexcept {
  double e = 0, h = 0;
  wave_sample(w, x, y, 0, t, e, h);
  return e;
}

void wave_surface(const WaveArrays& w, double x, double y, double t, double& eta, double& dx, double& dy, double& hx, double& hy) noexcept {
  const std::size_t n = w.size();
  const double* __restrict kx = w.kx.data();
  const double* __restrict ky = w.ky.data();
  const double* __restrict a = w.amplitude.data();
  const double* __restrict om = w.omega.data();
  const double* __restrict ph = w.phase.data();
  const double* __restrict ux = w.ux.data();
  const double* __restrict uy = w.uy.data();
  double e = 0, gx = 0, gy = 0, sx = 0, sy = 0;
  for (std::size_t j = 0; j < n; ++j) {
    const double theta = kx[j] * x + ky[j] * y - om[j] * t + ph[j];
    const double s = a[j] * std::sin(theta);
    e += a[j] * std::cos(theta);
    gx -= kx[j] * s;
    gy -= ky[j] * s;
    sx += ux[j] * s;
    sy += uy[j] * s;
  }
  eta = e, dx = gx, dy = gy, hx = sx, hy = sy;
}

}  // namespace furrow::ocean::detail

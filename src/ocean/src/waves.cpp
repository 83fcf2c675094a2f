#include "furrow/ocean/waves.h"

#include "furrow/terrain_db/random.h"
#include "wave_kernel.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <numbers>

namespace furrow::ocean {
namespace {

Error invalid(const std::string& m) { return make_error(ErrorCode::kInvalidArgument, m); }

double pm(double hs, double wp, double w) {
  if (!(w > 0)) return 0;
  const double r = wp / w;
  return 5.0 / 16 * hs * hs * std::pow(wp, 4) * std::pow(w, -5) * std::exp(-1.25 * r * r * r * r);
}

}  // namespace

const char* to_string(Spectrum s) noexcept {
  switch (s) {
    case Spectrum::kRegular: return "regular";
    case Spectrum::kPiersonMoskowitz: return "pm";
    case Spectrum::kJonswap: return "jonswap";
    case Spectrum::kIttc: return "ittc";
  }
  return "?";
}

Status check_wave_shape(double tp_s, double hs_m) {
  if (!(tp_s >= 0.5 && tp_s < 100)) return invalid("the period must be in [0.5, 100) s, got " + number(tp_s) + " s");
  if (!(hs_m > 0 && hs_m < 50)) return invalid("the wave height must be in (0, 50) m, got " + number(hs_m) + " m");
  const double length_m = kGravity * tp_s * tp_s / (2 * std::numbers::pi);
  if (hs_m > length_m / 7)
    return invalid("a wave " + number(hs_m) + " m high of period " + number(tp_s) + " s is steeper than waves break (height over length " +
                   number(hs_m / length_m) + ", at most 1/7)");
  return Status::Ok();
}

Result<SeaState> parse_sea_state(const std::string& spec) {
  std::vector<std::string> parts;
  std::size_t pos = 0;
  while (true) {
    const std::size_t c = spec.find(':', pos);
    parts.push_back(spec.substr(pos, c == std::string::npos ? std::string::npos : c - pos));
    if (c == std::string::npos) break;
    pos = c + 1;
  }
  std::vector<double> v;
  for (std::size_t k = 1; k < parts.size(); ++k) {
    char* end = nullptr;
    const double x = std::strtod(parts[k].c_str(), &end);
    if (parts[k].empty() || *end != '\0' || !std::isfinite(x)) return invalid("--waves: '" + parts[k].substr(0, 30) + "' is not a number");
    v.push_back(x);
  }
  SeaState s;
  const std::string& kind = parts[0];
  const char* usage = "--waves must be regular:PERIOD:AMPLITUDE, jonswap:HS:TP[:GAMMA], pm:HS:TP or ittc:HS:TP";
  if (kind == "regular" && v.size() == 2) {
    s.spectrum = Spectrum::kRegular;
    s.tp_s = v[0];
    s.hs_m = 2 * v[1];
  } else if (kind == "jonswap" && (v.size() == 2 || v.size() == 3)) {
    s.spectrum = Spectrum::kJonswap;
    s.hs_m = v[0], s.tp_s = v[1];
    s.gamma = v.size() == 3 ? v[2] : 3.3;
  } else if ((kind == "pm" || kind == "ittc") && v.size() == 2) {
    s.spectrum = kind == "pm" ? Spectrum::kPiersonMoskowitz : Spectrum::kIttc;
    s.hs_m = v[0], s.tp_s = v[1];
  } else {
    return invalid(usage);
  }
  if (auto st = check_wave_shape(s.tp_s, s.hs_m); !st)
    return invalid("--waves: " + st.error().message + (s.spectrum == Spectrum::kRegular ? " (a regular wave's height is twice its amplitude)" : ""));
  if (!(s.gamma >= 1 && s.gamma <= 10)) return invalid("--waves: JONSWAP's gamma must be in [1, 10]");
  return s;
}

double spectral_density(const SeaState& s, double w) noexcept {
  const double wp = 2 * std::numbers::pi / s.tp_s;
  switch (s.spectrum) {
    case Spectrum::kRegular: return 0;
    case Spectrum::kPiersonMoskowitz:
    case Spectrum::kIttc: return pm(s.hs_m, wp, w);
    case Spectrum::kJonswap: {
      const double sigma = w <= wp ? 0.07 : 0.09;
      const double r = (w - wp) / (sigma * wp);
      return (1 - 0.287 * std::log(s.gamma)) * pm(s.hs_m, wp, w) * std::pow(s.gamma, std::exp(-0.5 * r * r));
    }
  }
  return 0;
}

double wavenumber(double w, double h) noexcept {
  const double deep = w * w / kGravity;
  if (!(h > 0) || !std::isfinite(h) || deep * h > 20) return deep;  // tanh(kh) = 1 to 1e-17
  // Newton on f(k) = g k tanh(kh) - w^2, from the larger of the deep and shallow guesses.
  double k = std::max(deep, w / std::sqrt(kGravity * h));
  for (int it = 0; it < 50; ++it) {
    const double t = std::tanh(k * h);
    const double f = kGravity * k * t - w * w;
    const double df = kGravity * (t + k * h * (1 - t * t));
    const double step = f / df;
    k -= step;
    if (std::abs(step) < 1e-14 * k) break;
  }
  return k;
}

Result<WaveField> WaveField::make(const SeaState& s, std::uint64_t seed, int n, double depth) {
  if (!(s.tp_s > 0) || !(s.hs_m > 0)) return invalid("a sea state needs a positive period and height");
  if (n < 1 || n > 10000) return invalid("wave components must be 1..10000");
  if (!(depth > 0)) return invalid("the water's depth must be positive");
  WaveField f;
  f.state_ = s;
  const double theta0 = s.direction_deg * std::numbers::pi / 180;
  Xoshiro256Plus random(seed);
  if (s.spectrum == Spectrum::kRegular) {
    WaveComponent c;
    c.omega = 2 * std::numbers::pi / s.tp_s;
    c.amplitude = s.hs_m / 2;
    c.direction_rad = theta0;
    f.components_.push_back(c);
    f.set_depth(depth);
    return f;
  }
  const double wp = 2 * std::numbers::pi / s.tp_s, lo = 0.2 * wp, hi = 5 * wp, dw = (hi - lo) / n;
  // Directions from the cos^2s((theta - theta0) / 2) density by rejection (deterministic draws).
  auto direction = [&]() {
    if (!(s.spreading_s > 0)) return theta0;
    for (int tries = 0; tries < 1000; ++tries) {
      const double d = (random() * 2 - 1) * std::numbers::pi;
      if (random() <= std::pow(std::cos(d / 2), 2 * s.spreading_s)) return theta0 + d;
    }
    return theta0;
  };
  for (int k = 0; k < n; ++k) {
    const double w = lo + (k + random()) * dw;  // jittered within the bin
    WaveComponent c;
    c.omega = w;
    c.amplitude = std::sqrt(2 * spectral_density(s, w) * dw);
    c.phase = random() * 2 * std::numbers::pi;
    c.direction_rad = direction();
    f.components_.push_back(c);
  }
  f.set_depth(depth);
  return f;
}

void WaveField::set_depth(double depth) {
  depth_m_ = depth;
  crest_bound_m_ = 0;
  auto arrays = std::make_shared<detail::WaveArrays>();
  for (auto& c : components_) {
    crest_bound_m_ += std::abs(c.amplitude);
    c.k = wavenumber(c.omega, depth);
    c.ux = std::cos(c.direction_rad);
    c.uy = std::sin(c.direction_rad);
    c.kx = c.k * c.ux;
    c.ky = c.k * c.uy;
    arrays->kx.push_back(c.kx);
    arrays->ky.push_back(c.ky);
    arrays->k.push_back(c.k);
    arrays->amplitude.push_back(c.amplitude);
    arrays->omega.push_back(c.omega);
    arrays->phase.push_back(c.phase);
    arrays->ux.push_back(c.ux);
    arrays->uy.push_back(c.uy);
  }
  arrays_ = std::move(arrays);
}

WaveField WaveField::at_depth(double depth) const {
  WaveField f = *this;
  if (depth > 0) f.set_depth(depth);
  return f;
}

double WaveField::elevation(double x, double y, double t) const { return detail::wave_elevation(*arrays_, x, y, t); }

void WaveField::sample(double x, double y, double z, double t, double& eta, double& head) const { detail::wave_sample(*arrays_, x, y, z, t, eta, head); }

SeaSurface::Point WaveField::surface(double x, double y, double t) const {
  Point p;
  detail::wave_surface(*arrays_, x, y, t, p.eta_m, p.slope_x, p.slope_y, p.shift_x_m, p.shift_y_m);
  return p;
}

void SeaSurface::sample_grid(const Grid& g, double t, double* eta, double* head) const {
  for (int b = 0; b < g.nv; ++b)
    for (int a = 0; a < g.nu; ++a) {
      const std::size_t node = static_cast<std::size_t>(a) + static_cast<std::size_t>(g.nu) * static_cast<std::size_t>(b);
      const double x = g.node_x(a, b), y = g.node_y(a, b);
      for (int l = 0; l < g.levels; ++l) {
        double e = 0, h = 0;
        sample(x, y, -l * g.level_spacing_m, t, e, h);
        if (l == 0) eta[node] = e;
        head[node * static_cast<std::size_t>(g.levels) + static_cast<std::size_t>(l)] = h;
      }
    }
}

void WaveField::sample_grid(const Grid& g, double t, double* eta, double* head) const { detail::wave_grid(*arrays_, g, t, eta, head); }

double WaveField::variance() const {
  double v = 0;
  for (const auto& c : components_) v += c.amplitude * c.amplitude / 2;
  return v;
}

}  // namespace furrow::ocean

#include "furrow/tracks/patch.h"

#include <algorithm>
#include <cmath>
#include <string>

namespace furrow::tracks {
namespace {

double cross(Point2 o, Point2 a, Point2 b) { return (a.x - o.x) * (b.y - o.y) - (a.y - o.y) * (b.x - o.x); }

double smoothstep(double a, double b, double x) {
  const double t = std::clamp((x - a) / (b - a), 0.0, 1.0);
  return t * t * (3 - 2 * t);
}

}  // namespace

double signed_area(const PatchQuad& q) {
  double a = 0;
  for (std::size_t k = 0; k < 4; ++k) {
    const Point2 p = q.corners[k], n = q.corners[(k + 1) % 4];
    a += p.x * n.y - n.x * p.y;
  }
  return a / 2;
}

bool is_convex_ccw(const PatchQuad& q) {
  for (std::size_t k = 0; k < 4; ++k)
    if (!(cross(q.corners[k], q.corners[(k + 1) % 4], q.corners[(k + 2) % 4]) > 0)) return false;
  return true;
}

CrossSection make_cross_section(const terra::SoilParams& soil, const terra::Contact& contact, double b, double depth_m,
                                const terra::RimResult& rim, std::uint32_t n) {
  n = std::max<std::uint32_t>(n, 4);
  const double w = rim.rim_width_m;
  CrossSection s;
  const std::uint32_t rim_samples = std::max<std::uint32_t>(n, 2);
  // Left rim, outer edge to the rut's edge.
  for (std::uint32_t k = 0; k < rim_samples; ++k) {
    const double o = w * k / rim_samples;
    s.offset_m.push_back(o);
    s.displacement_m.push_back(rim_height_at(rim, w - o));
  }
  // The rut: the Froehlich profile, shifted so it is zero at the tire's edges and -depth at the centre.
  std::vector<double> y(n + 1);
  for (std::uint32_t k = 0; k <= n; ++k) y[k] = -b / 2 + b * k / n;
  const std::vector<double> p = terra::froehlich_profile(soil, contact, b, y);
  const double edge = p.front();
  for (std::uint32_t k = 0; k <= n; ++k) {
    s.offset_m.push_back(w + y[k] + b / 2);
    s.displacement_m.push_back(-depth_m * (p[k] - edge) / std::max(1.0 - edge, 1e-12));
  }
  // Right rim, the rut's edge to the outer edge.
  for (std::uint32_t k = 1; k <= rim_samples; ++k) {
    const double o = w * k / rim_samples;
    s.offset_m.push_back(w + b + o);
    s.displacement_m.push_back(rim_height_at(rim, o));
  }
  s.displacement_m.front() = 0;
  s.displacement_m.back() = 0;
  return s;
}

Tread Tread::chevron(double groove_m, std::uint32_t lugs) {
  Tread t;
  t.across = 16;
  t.along = 8 * lugs;
  t.depth_m.resize(std::size_t{t.across} * t.along);
  for (std::uint32_t j = 0; j < t.along; ++j)
    for (std::uint32_t i = 0; i < t.across; ++i) {
      const double u = (i + 0.5) / t.across, v = (j + 0.5) / t.along;
      // Lugs slanted toward the centre line: a groove where the chevron's phase is in its first third.
      const double phase = std::fmod(v * lugs + std::abs(u - 0.5), 1.0);
      t.depth_m[std::size_t{j} * t.across + i] = phase < 0.35 ? -groove_m : 0.0;
    }
  return t;
}

Result<PatchMesh> build_patch(const PatchQuad& q, const CrossSection& s, const Tread& tread, const PatchOptions& o) {
  if (!is_convex_ccw(q)) return make_error(ErrorCode::kInvalidArgument, "patch quad must be convex and counter-clockwise seen from above");
  if (s.offset_m.size() < 2 || s.offset_m.size() != s.displacement_m.size() || s.displacement_m.front() != 0 ||
      s.displacement_m.back() != 0 || !(s.width_m() > 0))
    return make_error(ErrorCode::kInvalidArgument, "cross-section must run from 0 to its width and be zero at both ends");
  const std::uint32_t rows = std::max<std::uint32_t>(o.samples_along, 2);
  const auto cols = static_cast<std::uint32_t>(s.offset_m.size());
  const Point2 bl = q.corners[0], br = q.corners[1], fr = q.corners[2], fl = q.corners[3];
  const double length_m = 0.5 * (std::hypot(fl.x - bl.x, fl.y - bl.y) + std::hypot(fr.x - br.x, fr.y - br.y));
  // The tire's span inside the section (where the tread prints): the rut between the rims.
  double rut_lo = s.width_m(), rut_hi = 0;
  for (std::uint32_t c = 0; c < cols; ++c)
    if (s.displacement_m[c] < 0) {
      rut_lo = std::min(rut_lo, s.offset_m[c]);
      rut_hi = std::max(rut_hi, s.offset_m[c]);
    }
  const double deepest = std::max(-*std::min_element(s.displacement_m.begin(), s.displacement_m.end()), 1e-9);
  PatchMesh m;
  m.xy.reserve(std::size_t{rows} * cols);
  for (std::uint32_t r = 0; r < rows; ++r) {
    const double v = static_cast<double>(r) / (rows - 1);
    double taper = 1;
    if (o.taper_back) taper *= smoothstep(0.0, 0.25, v);
    if (o.taper_front) taper *= smoothstep(0.0, 0.25, 1.0 - v);
    for (std::uint32_t c = 0; c < cols; ++c) {
      const double u = s.offset_m[c] / s.width_m();
      m.xy.push_back({(1 - v) * ((1 - u) * bl.x + u * br.x) + v * ((1 - u) * fl.x + u * fr.x),
                      (1 - v) * ((1 - u) * bl.y + u * br.y) + v * ((1 - u) * fl.y + u * fr.y)});
      double d = s.displacement_m[c];
      if (!tread.depth_m.empty() && d < 0 && rut_hi > rut_lo) {
        // The tread prints on the rut floor, in phase with the distance travelled.
        const double tu = (s.offset_m[c] - rut_lo) / (rut_hi - rut_lo);
        const double along = std::fmod(o.distance_along_m + v * length_m, tread.period_m) / tread.period_m;
        const auto ti = std::min<std::uint32_t>(static_cast<std::uint32_t>(tu * tread.across), tread.across - 1);
        const auto tj = std::min<std::uint32_t>(static_cast<std::uint32_t>(along * tread.along), tread.along - 1);
        d += tread.depth_m[std::size_t{tj} * tread.across + ti] * std::min(1.0, -d / deepest);  // fading toward the rut's walls
      }
      m.displacement_m.push_back(d * taper);
    }
  }
  auto at = [cols](std::uint32_t r, std::uint32_t c) { return r * cols + c; };
  for (std::uint32_t r = 0; r + 1 < rows; ++r)
    for (std::uint32_t c = 0; c + 1 < cols; ++c) {
      const std::uint32_t a = at(r, c), b = at(r, c + 1), cc = at(r + 1, c + 1), d = at(r + 1, c);
      m.triangles.insert(m.triangles.end(), {a, b, cc, a, cc, d});
    }
  for (std::uint32_t c = 0; c < cols; ++c) m.border.push_back(at(0, c));
  for (std::uint32_t r = 1; r < rows; ++r) m.border.push_back(at(r, cols - 1));
  for (std::uint32_t c = cols - 1; c-- > 0;) m.border.push_back(at(rows - 1, c));
  for (std::uint32_t r = rows - 1; r-- > 1;) m.border.push_back(at(r, 0));
  return m;
}

}  // namespace furrow::tracks

#include "furrow/tracks/patch.h"

#include <algorithm>
#include <cmath>
#include <numbers>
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

std::vector<Point2> clip_to_box(std::span<const Point2> polygon, double x0, double y0, double x1, double y1) {
  std::vector<Point2> p(polygon.begin(), polygon.end());
  auto clip = [&p](auto inside, auto cross) {
    std::vector<Point2> out;
    for (std::size_t i = 0; i < p.size(); ++i) {
      const Point2 a = p[i], b = p[(i + 1) % p.size()];
      const bool ia = inside(a), ib = inside(b);
      if (ia) out.push_back(a);
      if (ia != ib) out.push_back(cross(a, b));
    }
    p = std::move(out);
  };
  clip([&](Point2 a) { return a.x >= x0; }, [&](Point2 a, Point2 b) { return Point2{x0, a.y + (x0 - a.x) / (b.x - a.x) * (b.y - a.y)}; });
  clip([&](Point2 a) { return a.x <= x1; }, [&](Point2 a, Point2 b) { return Point2{x1, a.y + (x1 - a.x) / (b.x - a.x) * (b.y - a.y)}; });
  clip([&](Point2 a) { return a.y >= y0; }, [&](Point2 a, Point2 b) { return Point2{a.x + (y0 - a.y) / (b.y - a.y) * (b.x - a.x), y0}; });
  clip([&](Point2 a) { return a.y <= y1; }, [&](Point2 a, Point2 b) { return Point2{a.x + (y1 - a.y) / (b.y - a.y) * (b.x - a.x), y1}; });
  return p;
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

namespace {

// The section's displacement at offset o across it (linear between its samples).
double section_at(const CrossSection& s, double o) {
  const std::size_t cols = s.offset_m.size();
  const auto hi = static_cast<std::size_t>(std::upper_bound(s.offset_m.begin(), s.offset_m.end(), o) - s.offset_m.begin());
  const std::size_t k = std::clamp<std::size_t>(hi, 1, cols - 1);
  const double span = s.offset_m[k] - s.offset_m[k - 1];
  const double f = span > 0 ? std::clamp((o - s.offset_m[k - 1]) / span, 0.0, 1.0) : 0.0;
  return s.displacement_m[k - 1] + f * (s.displacement_m[k] - s.displacement_m[k - 1]);
}

// The rut's floor across the section: the offsets its samples below the surface span, and the
// deepest of them. False when none is.
bool rut_floor(const CrossSection& s, double& lo, double& hi, double& deepest) {
  lo = s.width_m(), hi = 0, deepest = 1e-9;
  for (std::size_t c = 0; c < s.offset_m.size(); ++c)
    if (s.displacement_m[c] < 0) {
      lo = std::min(lo, s.offset_m[c]);
      hi = std::max(hi, s.offset_m[c]);
      deepest = std::max(deepest, -s.displacement_m[c]);
    }
  return hi > lo;
}

double quad_length(const PatchQuad& q) {
  const Point2 bl = q.corners[0], br = q.corners[1], fr = q.corners[2], fl = q.corners[3];
  return 0.5 * (std::hypot(fl.x - bl.x, fl.y - bl.y) + std::hypot(fr.x - br.x, fr.y - br.y));
}

double taper_at(const PatchOptions& o, double v) {
  double taper = 1;
  if (o.taper_back) taper *= smoothstep(0.0, 0.25, v);
  if (o.taper_front) taper *= smoothstep(0.0, 0.25, 1.0 - v);
  return taper;
}

}  // namespace

double Tread::at(double u, double along_m) const {
  if (depth_m.empty() || !(period_m > 0) || across == 0 || along == 0) return 0;
  const double phase = std::fmod(along_m, period_m) / period_m;
  const double a = phase < 0 ? phase + 1 : phase;
  const auto ti = std::min<std::uint32_t>(static_cast<std::uint32_t>(std::clamp(u, 0.0, 1.0) * across), across - 1);
  const auto tj = std::min<std::uint32_t>(static_cast<std::uint32_t>(a * along), along - 1);
  return depth_m[std::size_t{tj} * across + ti];
}

double PatchField::at_uv(double u, double v) const {
  const CrossSection& s = section;
  if (s.offset_m.size() < 2 || !(u >= 0 && u <= 1 && v >= 0 && v <= 1)) return 0;
  const double o = u * s.width_m();
  double d = section_at(s, o);
  double rut_lo = 0, rut_hi = 0, deepest = 0;
  if (!tread.depth_m.empty() && d < 0 && rut_floor(s, rut_lo, rut_hi, deepest)) {
    // The tread prints on the rut floor, in phase with the distance travelled, fading toward the
    // rut's walls.
    const double tu = std::clamp((o - rut_lo) / (rut_hi - rut_lo), 0.0, 1.0);
    d += tread.at(tu, options.distance_along_m + v * quad_length(quad)) * std::min(1.0, -d / deepest);
  }
  return d * taper_at(options, v);
}

bool PatchField::tread_at(Point2 p, TreadPoint& out) const {
  double u = 0, v = 0;
  return quad_uv(quad, p, u, v) && tread_at_uv(u, v, out);
}

bool PatchField::tread_at_uv(double u, double v, TreadPoint& out) const {
  const CrossSection& s = section;
  double rut_lo = 0, rut_hi = 0, deepest = 0;
  if (s.offset_m.size() < 2 || !rut_floor(s, rut_lo, rut_hi, deepest)) return false;
  const double o = u * s.width_m();
  const double d = section_at(s, o);
  // The travel's direction: from the back edge's midpoint to the front edge's.
  const Point2 bl = quad.corners[0], br = quad.corners[1], fr = quad.corners[2], fl = quad.corners[3];
  const double dx = 0.5 * (fl.x + fr.x - bl.x - br.x), dy = 0.5 * (fl.y + fr.y - bl.y - br.y), len = std::hypot(dx, dy);
  if (!(len > 0)) return false;
  out.across = std::clamp((o - rut_lo) / (rut_hi - rut_lo), 0.0, 1.0);
  out.along_m = options.distance_along_m + v * quad_length(quad);
  out.width_m = (rut_hi - rut_lo) / s.width_m() * 0.5 * (std::hypot(br.x - bl.x, br.y - bl.y) + std::hypot(fr.x - fl.x, fr.y - fl.y));
  out.dir_x = dx / len, out.dir_y = dy / len;
  out.weight = tread.depth_m.empty() || !(d < 0) ? 0.0 : std::min(1.0, -d / deepest) * taper_at(options, v);
  double groove = 0;
  for (double h : tread.depth_m) groove = std::max(groove, -h);
  out.depth_m = out.weight * groove;
  return true;
}

bool quad_uv(const PatchQuad& q, Point2 p, double& u, double& v) {
  // p = bl + u e + v f + u v g (Quilez's inverse bilinear), solved for v, then u.
  const Point2 a = q.corners[0], b = q.corners[1], c = q.corners[2], d = q.corners[3];
  const Point2 e{b.x - a.x, b.y - a.y}, f{d.x - a.x, d.y - a.y}, g{a.x - b.x + c.x - d.x, a.y - b.y + c.y - d.y},
      h{p.x - a.x, p.y - a.y};
  auto cr = [](Point2 m, Point2 n) { return m.x * n.y - m.y * n.x; };
  const double k2 = cr(g, f), k1 = cr(e, f) + cr(h, g), k0 = cr(h, e);
  const double scale = std::max({std::abs(cr(e, f)), 1e-300});
  if (std::abs(k2) < 1e-12 * scale) {
    v = -k0 / k1;  // a parallelogram (or a trapezoid with parallel sides along u): linear in v
  } else {
    double w = k1 * k1 - 4 * k0 * k2;
    if (w < 0) w = 0;  // on the boundary, rounding
    w = std::sqrt(w);
    const double v1 = (-k1 - w) / (2 * k2), v2 = (-k1 + w) / (2 * k2);
    v = (v1 >= -1e-9 && v1 <= 1 + 1e-9) ? v1 : v2;
  }
  const double den_x = e.x + g.x * v, den_y = e.y + g.y * v;
  u = std::abs(den_x) > std::abs(den_y) ? (h.x - f.x * v) / den_x : (h.y - f.y * v) / den_y;
  const double eps = 1e-9;
  if (!(u >= -eps && u <= 1 + eps && v >= -eps && v <= 1 + eps)) return false;
  u = std::clamp(u, 0.0, 1.0);
  v = std::clamp(v, 0.0, 1.0);
  return true;
}

double PatchField::at(Point2 p) const {
  double u = 0, v = 0;
  return quad_uv(quad, p, u, v) ? at_uv(u, v) : 0.0;
}

PatchField plain_rut_field(const PatchQuad& quad, double depth_m, const PatchOptions& options) {
  PatchField f;
  f.quad = quad;
  f.options = options;
  constexpr int kRim = 6, kRut = 16;
  const double rim_h = 0.25 * depth_m;
  auto push = [&f](double o, double d) {
    f.section.offset_m.push_back(o);
    f.section.displacement_m.push_back(d);
  };
  for (int k = 0; k < kRim; ++k) push(0.2 * k / kRim, rim_h * std::sin(std::numbers::pi * k / kRim));
  for (int k = 0; k <= kRut; ++k) push(0.2 + 0.6 * k / kRut, -depth_m * std::sin(std::numbers::pi * k / kRut));
  for (int k = 1; k <= kRim; ++k) push(0.8 + 0.2 * k / kRim, rim_h * std::sin(std::numbers::pi * k / kRim));
  f.section.displacement_m.back() = 0;
  return f;
}

Result<PatchMesh> build_patch(const PatchQuad& q, const CrossSection& s, const Tread& tread, const PatchOptions& o) {
  if (!is_convex_ccw(q)) return make_error(ErrorCode::kInvalidArgument, "patch quad must be convex and counter-clockwise seen from above");
  if (s.offset_m.size() < 2 || s.offset_m.size() != s.displacement_m.size() || s.displacement_m.front() != 0 ||
      s.displacement_m.back() != 0 || !(s.width_m() > 0))
    return make_error(ErrorCode::kInvalidArgument, "cross-section must run from 0 to its width and be zero at both ends");
  const std::uint32_t rows = std::max<std::uint32_t>(o.samples_along, 2);
  const auto cols = static_cast<std::uint32_t>(s.offset_m.size());
  const PatchField field{q, s, tread, o};
  const Point2 bl = q.corners[0], br = q.corners[1], fr = q.corners[2], fl = q.corners[3];
  PatchMesh m;
  m.xy.reserve(std::size_t{rows} * cols);
  for (std::uint32_t r = 0; r < rows; ++r) {
    const double v = static_cast<double>(r) / (rows - 1);
    for (std::uint32_t c = 0; c < cols; ++c) {
      const double u = s.offset_m[c] / s.width_m();
      m.xy.push_back({(1 - v) * ((1 - u) * bl.x + u * br.x) + v * ((1 - u) * fl.x + u * fr.x),
                      (1 - v) * ((1 - u) * bl.y + u * br.y) + v * ((1 - u) * fl.y + u * fr.y)});
      m.displacement_m.push_back(field.at_uv(u, v));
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

#include "furrow/ships/hydrostatics.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <string>

#include "common.h"

namespace furrow::ships {
namespace {

using mesh::Vec3;

// The plane's in-plane axes: u along the hull's x (horizontal, forward), w = n x u.
void plane_axes(const Vec3& n, Vec3& u, Vec3& w) {
  u = unit(sub(Vec3{1, 0, 0}, mul(n, n.x)));
  w = cross(n, u);
}

// The submerged volume only (for the draft searches): tetrahedra with their apex on the plane.
double volume_below(const Hull& hull, const WaterPlane& p) {
  const Vec3 o = mul(p.normal, p.offset);
  double v6 = 0;
  const auto& vs = hull.mesh.vertices;
  for (const auto& t : hull.mesh.triangles) {
    const Vec3 a = sub(vs[t[0]], o), b = sub(vs[t[1]], o), c = sub(vs[t[2]], o);
    const double da = dot(a, p.normal), db = dot(b, p.normal), dc = dot(c, p.normal);
    if (da <= 0 && db <= 0 && dc <= 0) {
      v6 += dot(a, cross(b, c));
      continue;
    }
    if (da > 0 && db > 0 && dc > 0) continue;
    // Clip (Sutherland-Hodgman against one plane), then fan the polygon.
    Vec3 poly[4];
    int n = 0;
    const Vec3 pts[3] = {a, b, c};
    const double ds[3] = {da, db, dc};
    for (int k = 0; k < 3; ++k) {
      const int j = (k + 1) % 3;
      if (ds[k] <= 0) poly[n++] = pts[k];
      if ((ds[k] <= 0) != (ds[j] <= 0)) poly[n++] = add(pts[k], mul(sub(pts[j], pts[k]), ds[k] / (ds[k] - ds[j])));
    }
    for (int k = 1; k + 1 < n; ++k) v6 += dot(poly[0], cross(poly[k], poly[k + 1]));
  }
  return v6 / 6;
}

// The plane offset at which the hull displaces `volume` with this normal (volume grows with the
// offset): regula falsi (Illinois) bracketed by the hull's extent along the normal.
double offset_for(const Hull& hull, const Vec3& n, double volume) {
  double lo = INFINITY, hi = -INFINITY;
  for (const auto& v : hull.mesh.vertices) {
    const double d = dot(v, n);
    lo = std::min(lo, d), hi = std::max(hi, d);
  }
  double flo = -volume, fhi = hull.volume_m3 - volume;
  int side = 0;
  double c = lo;
  for (int k = 0; k < 100 && hi - lo > 1e-12 * (1 + std::abs(hi)); ++k) {
    c = (lo * fhi - hi * flo) / (fhi - flo);
    if (!(c > lo && c < hi)) c = 0.5 * (lo + hi);
    const double f = volume_below(hull, {n, c}) - volume;
    if (std::abs(f) <= 1e-13 * std::max(1.0, volume)) return c;
    if (f < 0) {
      lo = c, flo = f;
      if (side == -1) fhi /= 2;
      side = -1;
    } else {
      hi = c, fhi = f;
      if (side == 1) flo /= 2;
      side = 1;
    }
  }
  return c;
}

// The normal for a heel (to starboard, positive) and a trim parameter a (tan of the trim, by the
// stern positive).
Vec3 normal_for(double heel_rad, double a) { return unit({a, std::sin(heel_rad), std::cos(heel_rad)}); }

struct Floating {
  WaterPlane plane;
  Submerged s;
  double lever_long = 0;   // (B - G) along the horizontal longitudinal axis: 0 in equilibrium
  double gz = 0;           // (B - G) along the horizontal axis toward the low side
};

Floating float_at(const Hull& hull, double volume, const Vec3& g, double heel_rad, double a) {
  Floating f;
  f.plane.normal = normal_for(heel_rad, a);
  f.plane.offset = offset_for(hull, f.plane.normal, volume);
  f.s = submerged(hull, f.plane);
  Vec3 u, w;
  plane_axes(f.plane.normal, u, w);
  const Vec3 bg = sub(f.s.buoyancy, g);
  f.lever_long = dot(bg, u);
  f.gz = dot(bg, cross(u, f.plane.normal));
  return f;
}

// Free trim: the trim at which B is under G along the ship (secant, bracketed).
Floating free_trim(const Hull& hull, double volume, const Vec3& g, double heel_rad) {
  double a0 = 0, a1 = 0.01;
  Floating f0 = float_at(hull, volume, g, heel_rad, a0), f1 = float_at(hull, volume, g, heel_rad, a1);
  for (int k = 0; k < 40 && std::abs(f1.lever_long) > 1e-10 * (1 + hull.length_m); ++k) {
    const double denom = f1.lever_long - f0.lever_long;
    double a2 = std::abs(denom) > 1e-300 ? a1 - f1.lever_long * (a1 - a0) / denom : a1 + 0.01;
    a2 = std::clamp(a2, a1 - 0.2, a1 + 0.2);  // a step of at most ~11 degrees of trim
    a0 = a1, f0 = f1;
    a1 = a2;
    f1 = float_at(hull, volume, g, heel_rad, a1);
  }
  return f1;
}

}  // namespace

Submerged submerged(const Hull& hull, const WaterPlane& p) {
  Submerged s;
  const Vec3 n = p.normal, o = mul(n, p.offset);
  Vec3 u, w;
  plane_axes(n, u, w);
  double v6 = 0;
  Vec3 m1{0, 0, 0};  // sum of 6V times centroid (relative to o)
  double area2 = 0, sx = 0, sy = 0, ixx = 0, iyy = 0;  // Green's integrals in (u, w), times 2 / 6 / 12
  const auto& vs = hull.mesh.vertices;
  auto tet = [&](const Vec3& a, const Vec3& b, const Vec3& c) {
    const double d = dot(a, cross(b, c));
    v6 += d;
    m1 = add(m1, mul(add(add(a, b), c), d / 4));
  };
  auto segment = [&](const Vec3& p1, const Vec3& p2) {
    const double x1 = dot(p1, u), y1 = dot(p1, w), x2 = dot(p2, u), y2 = dot(p2, w);
    const double cr = x1 * y2 - x2 * y1;
    area2 += cr;
    sx += (x1 + x2) * cr;
    sy += (y1 + y2) * cr;
    ixx += (y1 * y1 + y1 * y2 + y2 * y2) * cr;
    iyy += (x1 * x1 + x1 * x2 + x2 * x2) * cr;
  };
  for (const auto& t : hull.mesh.triangles) {
    const Vec3 a = sub(vs[t[0]], o), b = sub(vs[t[1]], o), c = sub(vs[t[2]], o);
    const double ds[3] = {dot(a, n), dot(b, n), dot(c, n)};
    if (ds[0] <= 0 && ds[1] <= 0 && ds[2] <= 0) {
      tet(a, b, c);
      continue;
    }
    if (ds[0] > 0 && ds[1] > 0 && ds[2] > 0) continue;
    const Vec3 pts[3] = {a, b, c};
    Vec3 poly[4];
    int count = 0;
    Vec3 enter{}, leave{};
    for (int k = 0; k < 3; ++k) {
      const int j = (k + 1) % 3;
      if (ds[k] <= 0) poly[count++] = pts[k];
      if ((ds[k] <= 0) != (ds[j] <= 0)) {
        const Vec3 x = add(pts[k], mul(sub(pts[j], pts[k]), ds[k] / (ds[k] - ds[j])));
        poly[count++] = x;
        (ds[k] <= 0 ? leave : enter) = x;  // leaving the water going k -> j, or entering it
      }
    }
    for (int k = 1; k + 1 < count; ++k) tet(poly[0], poly[k], poly[k + 1]);
    // The waterline runs from where the face's boundary leaves the water to where it enters it;
    // the cap that closes the submerged volume runs the other way (its normal is +n).
    segment(enter, leave);
  }
  s.volume_m3 = v6 / 6;
  if (v6 > 0) s.buoyancy = add(o, mul(m1, 1 / v6));
  // The waterline's loops run clockwise seen from above with this orientation, or the other way
  // for the other: take the sign from the area.
  const double sign = area2 < 0 ? -1 : 1;
  s.waterplane_area_m2 = sign * area2 / 2;
  if (s.waterplane_area_m2 > 0) {
    const double cx = sign * sx / 6 / s.waterplane_area_m2, cy = sign * sy / 6 / s.waterplane_area_m2;
    s.flotation = add(o, add(mul(u, cx), mul(w, cy)));
    s.i_transverse_m4 = sign * ixx / 12 - s.waterplane_area_m2 * cy * cy;
    s.i_longitudinal_m4 = sign * iyy / 12 - s.waterplane_area_m2 * cx * cx;
  }
  return s;
}

Result<Hydrostatics> hydrostatics(const Hull& hull, const LoadCase& load) {
  if (!(load.mass_kg > 0) || !std::isfinite(load.mass_kg)) return invalid("--mass must be a positive number of kg");
  if (!(load.density > 0)) return invalid("the water density must be positive");
  if (!(load.kg_m >= 0) || !(load.kg_m <= hull.depth_m * 3)) return invalid("--kg must be a height above the keel [m] (0 .. 3x the hull's depth)");
  const double volume = load.mass_kg / load.density;
  if (volume >= hull.volume_m3)
    return invalid("the hull cannot float " + number(load.mass_kg) + " kg: fully submerged it displaces " +
                   number(hull.volume_m3 * load.density) + " kg");
  // Below a ten-thousandth of its volume a hull floats on a film of water whose waterplane is a
  // rounding error (a mass of 1e-300 kg was taken and its motions printed).
  if (volume < 1e-4 * hull.volume_m3)
    return invalid("--mass " + number(load.mass_kg) + " kg puts less than 0.01 % of the hull under water: give at least " +
                   number(1e-4 * hull.volume_m3 * load.density) + " kg");
  Hydrostatics h;
  // LCG: given, or where the hull floats on an even keel (the LCB at that draft).
  const double even_offset = offset_for(hull, {0, 0, 1}, volume);
  const Submerged even = submerged(hull, {{0, 0, 1}, even_offset});
  h.lcg_m = load.lcg_m.value_or(even.buoyancy.x);
  if (!std::isfinite(h.lcg_m) || h.lcg_m < hull.x_min || h.lcg_m > hull.x_max) return invalid("--lcg must lie within the hull's length");
  const Vec3 g{h.lcg_m, 0, load.kg_m};
  const Floating eq = free_trim(hull, volume, g, 0);
  const Submerged& s = eq.s;
  h.volume_m3 = s.volume_m3;
  h.waterplane_area_m2 = s.waterplane_area_m2;
  const double a = eq.plane.normal.x / eq.plane.normal.z;  // tan of the trim
  h.trim_deg = std::atan(a) / kDeg;
  const double x_mid = 0.5 * (hull.x_min + hull.x_max);
  h.draft_m = eq.plane.offset / eq.plane.normal.z - a * x_mid;
  h.lcb_m = s.buoyancy.x;
  h.lcf_m = s.flotation.x;
  h.kb_m = s.buoyancy.z;
  h.bm_m = s.i_transverse_m4 / s.volume_m3;
  h.bm_l_m = s.i_longitudinal_m4 / s.volume_m3;
  h.gm_m = h.kb_m + h.bm_m - load.kg_m;
  h.gm_l_m = h.kb_m + h.bm_l_m - load.kg_m;
  if (h.gm_m <= 0) {
    char m[160];
    std::snprintf(m, sizeof m, "KG %.3f m leaves the hull unstable upright: GM = %.3f m (KB %.3f + BM %.3f - KG)", load.kg_m, h.gm_m, h.kb_m, h.bm_m);
    return invalid(m);
  }
  h.gyration_m = load.gyration_m.value_or(std::array<double, 3>{0.35 * hull.beam_m, 0.25 * hull.length_m, 0.25 * hull.length_m});
  for (double r : h.gyration_m)
    if (!(r > 0) || !std::isfinite(r)) return invalid("--gyration must be three positive radii [m]");
  const double m = load.mass_kg, rho_g = load.density * kGravity;
  const double rx2 = h.gyration_m[0] * h.gyration_m[0], ry2 = h.gyration_m[1] * h.gyration_m[1];
  h.heave_period_s = 2 * std::numbers::pi * std::sqrt((m + m) / (rho_g * h.waterplane_area_m2));
  h.roll_period_s = 2 * std::numbers::pi * std::sqrt(1.2 * m * rx2 / (rho_g * h.volume_m3 * h.gm_m));
  h.pitch_period_s = h.gm_l_m > 0 ? 2 * std::numbers::pi * std::sqrt(2 * m * ry2 / (rho_g * h.volume_m3 * h.gm_l_m)) : 0;
  // GZ at every degree to 90 (reported) and on to 180 (for the angle of vanishing stability).
  std::vector<double> gz(181, 0.0);
  for (std::size_t d = 1; d < 180; ++d) gz[d] = free_trim(hull, volume, g, static_cast<double>(d) * kDeg).gz;  // 180: upside down, no lever
  for (std::size_t d = 0; d <= 90; ++d) h.gz.emplace_back(static_cast<double>(d), gz[d]);
  h.avs_deg = 180;
  if (gz[1] <= 0) {
    h.avs_deg = 0;
  } else {
    for (std::size_t d = 2; d <= 180; ++d)
      if (gz[d] <= 0) {
        h.avs_deg = static_cast<double>(d) - 1 + gz[d - 1] / (gz[d - 1] - gz[d]);
        break;
      }
  }
  for (std::size_t d = 0; d <= 90; ++d)
    if (gz[d] > h.gz_max_m) h.gz_max_m = gz[d], h.gz_max_deg = static_cast<double>(d);
  auto area = [&](std::size_t from, std::size_t to) {  // trapezoids on whole degrees [m rad]
    double s2 = 0;
    for (std::size_t d = from; d < to; ++d) s2 += 0.5 * (gz[d] + gz[d + 1]) * kDeg;
    return s2;
  };
  h.imo.area_0_30_m_rad = area(0, 30);
  h.imo.area_0_40_m_rad = area(0, 40);
  h.imo.area_30_40_m_rad = area(30, 40);
  h.imo.gz_30_m = *std::max_element(gz.begin() + 30, gz.begin() + 91);  // GZ at 30 degrees or more
  h.imo.gz_max_deg = h.gz_max_deg;
  h.imo.gm0_m = h.gm_m;
  h.imo.pass = h.imo.area_0_30_m_rad >= 0.055 && h.imo.area_0_40_m_rad >= 0.09 && h.imo.area_30_40_m_rad >= 0.03 && h.imo.gz_30_m >= 0.20 &&
               h.imo.gz_max_deg >= 25 && h.imo.gm0_m >= 0.15;
  return h;
}

}  // namespace furrow::ships

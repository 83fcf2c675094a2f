#include "furrow/ships/motion.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <numbers>

#include "common.h"

namespace furrow::ships {
namespace {

using V3 = std::array<double, 3>;
using Q = std::array<double, 4>;

V3 rotate(const Q& q, const V3& v) {  // q v q*
  const double w = q[0], x = q[1], y = q[2], z = q[3];
  const double tx = 2 * (y * v[2] - z * v[1]), ty = 2 * (z * v[0] - x * v[2]), tz = 2 * (x * v[1] - y * v[0]);
  return {v[0] + w * tx + (y * tz - z * ty), v[1] + w * ty + (z * tx - x * tz), v[2] + w * tz + (x * ty - y * tx)};
}
V3 rotate_back(const Q& q, const V3& v) { return rotate({q[0], -q[1], -q[2], -q[3]}, v); }
Q multiply(const Q& a, const Q& b) {
  return {a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3], a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
          a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1], a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0]};
}
Q axis_angle(const V3& axis, double angle) {
  const double s = std::sin(angle / 2);
  return {std::cos(angle / 2), axis[0] * s, axis[1] * s, axis[2] * s};
}
V3 cross(const V3& a, const V3& b) { return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]}; }
V3 sub(const V3& a, const V3& b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }

// Panels: the hull's triangles refined by longest-edge bisection until no edge is longer than
// `edge`. Each round splits the longest edge of every triangle that is too long, and a triangle
// with split edges becomes 2, 3 or 4 triangles, so the mesh stays conforming (each new vertex's
// pressure is computed once) and long thin faces become a few well-shaped panels, not 4^n slivers.
void panelize(const mesh::TriMesh& m, double edge, std::vector<mesh::Vec3>& vs, std::vector<std::array<std::uint32_t, 3>>& ts) {
  vs = m.vertices;
  ts = m.triangles;
  using Edge = std::pair<std::uint32_t, std::uint32_t>;
  auto len2 = [&](std::uint32_t a, std::uint32_t b) {
    const double dx = vs[a].x - vs[b].x, dy = vs[a].y - vs[b].y, dz = vs[a].z - vs[b].z;
    return dx * dx + dy * dy + dz * dz;
  };
  for (int round = 0; round < 64; ++round) {
    std::map<Edge, std::uint32_t> mid;  // edges to split, and their midpoints
    for (const auto& t : ts) {
      std::size_t longest = 0;
      for (std::size_t k = 1; k < 3; ++k)
        if (len2(t[k], t[(k + 1) % 3]) > len2(t[longest], t[(longest + 1) % 3])) longest = k;
      if (len2(t[longest], t[(longest + 1) % 3]) > edge * edge) mid.emplace(std::minmax(t[longest], t[(longest + 1) % 3]), 0);
    }
    if (mid.empty()) break;
    for (auto& [e, index] : mid) {
      const auto& p = vs[e.first];
      const auto& q = vs[e.second];
      vs.push_back({(p.x + q.x) / 2, (p.y + q.y) / 2, (p.z + q.z) / 2});
      index = static_cast<std::uint32_t>(vs.size() - 1);
    }
    std::vector<std::array<std::uint32_t, 3>> next;
    next.reserve(ts.size() * 2);
    for (const auto& t : ts) {
      std::array<std::int64_t, 3> m3{-1, -1, -1};  // midpoint of edge k (t[k], t[k+1]), or -1
      int splits = 0;
      for (std::size_t k = 0; k < 3; ++k) {
        auto it = mid.find(std::minmax(t[k], t[(k + 1) % 3]));
        if (it != mid.end()) m3[k] = it->second, ++splits;
      }
      if (splits == 0) {
        next.push_back(t);
        continue;
      }
      const auto u = [&](std::size_t k) { return static_cast<std::uint32_t>(m3[k]); };
      if (splits == 3) {
        next.push_back({t[0], u(0), u(2)});
        next.push_back({u(0), t[1], u(1)});
        next.push_back({u(2), u(1), t[2]});
        next.push_back({u(0), u(1), u(2)});
        continue;
      }
      // Rotate so that edge 0 (t[0], t[1]) is split.
      std::size_t r = 0;
      while (m3[r] < 0) ++r;
      if (splits == 2 && m3[(r + 2) % 3] >= 0) r = (r + 2) % 3;  // the first of two consecutive split edges
      const std::uint32_t a = t[r], b = t[(r + 1) % 3], c = t[(r + 2) % 3];
      const std::uint32_t ab = u(r);
      if (splits == 1) {
        next.push_back({a, ab, c});
        next.push_back({ab, b, c});
        continue;
      }
      const std::uint32_t bc = u((r + 1) % 3);
      next.push_back({a, ab, c});
      next.push_back({ab, b, bc});
      next.push_back({ab, bc, c});
    }
    ts = std::move(next);
  }
}

}  // namespace

ShipMotion::ShipMotion(const Hull& hull, const Hydrostatics& eq, const LoadCase& load, const ocean::SeaSurface* waves, const MotionConfig& config)
    : waves_(waves), config_(config) {
  const double edge = config.panel_m > 0 ? config.panel_m : hull.length_m / 30;
  panelize(hull.mesh, edge, vertices_, panels_);
  grid_m_ = config.wave_grid_m > 0 ? config.wave_grid_m : config.wave_grid_m == 0 ? hull.length_m / 40 : 0;
  if (!(config.wave_level_m > 0) || !waves_) grid_m_ = 0;
  const mesh::Vec3 g{eq.lcg_m, 0, load.kg_m};
  g_ = g;
  for (auto& v : vertices_) v = {v.x - g.x, v.y - g.y, v.z - g.z};
  mass_ = load.mass_kg;
  density_ = load.density;
  avs_deg_ = eq.avs_deg > 0 ? eq.avs_deg : 72;
  for (std::size_t k = 0; k < 3; ++k) inertia_[k] = mass_ * eq.gyration_m[k] * eq.gyration_m[k];
  added_ = {0.2 * inertia_[0], inertia_[1], 0.0};
  added_heave_ = mass_;
  const double rho_g = density_ * kGravity;
  // Sway and the controllers: first-order, with time constants of 10 s (sway, surge) and a yaw
  // loop of 30 s period, critically damped.
  sway_damping_ = mass_ / 10;
  surge_gain_ = mass_ / 10;
  yaw_gain_ = 2 * std::numbers::pi / 30;
  // At rest on the equilibrium plane: G at its height above it, tilted by the trim.
  const double a = std::tan(eq.trim_deg * kDeg), s = std::sqrt(1 + a * a);
  const double x_mid = 0.5 * (hull.x_min + hull.x_max);
  const double offset = (eq.draft_m + a * x_mid) / s;  // the plane's offset, back from the reported draft
  equilibrium_z_ = (a * g.x + g.z) / s - offset;
  state_.position = {config.x_m, config.y_m, equilibrium_z_};
  state_.attitude = multiply(axis_angle({0, 0, 1}, config.course_deg * kDeg), axis_angle({0, 1, 0}, -std::atan(a)));
  state_.velocity = {config.speed_mps * std::cos(config.course_deg * kDeg), config.speed_mps * std::sin(config.course_deg * kDeg), 0};
  state_.yaw_deg = std::remainder(config.course_deg, 360.0);
  state_.pitch_deg = -eq.trim_deg;

  // Damping per mode: stiffness C and inertia M + A of heave, roll and pitch.
  const std::array<double, 3> stiff{rho_g * eq.waterplane_area_m2, rho_g * eq.volume_m3 * std::max(eq.gm_m, 0.0),
                                    rho_g * eq.volume_m3 * std::max(eq.gm_l_m, 0.0)};
  const std::array<double, 3> inert{mass_ + added_heave_, inertia_[0] + added_[0], inertia_[1] + added_[1]};
  std::array<double, 3> b{};
  if (config.damping == MotionConfig::Damping::kHaskind) {
    b = haskind_damping(stiff, inert, std::atan(a));
    b[1] += 2 * config.roll_damping * std::sqrt(stiff[1] * inert[1]);  // viscous roll damping
  } else {
    const double zeta[3] = {config.heave_damping, config.roll_damping, config.pitch_damping};
    for (std::size_t k = 0; k < 3; ++k) b[k] = 2 * zeta[k] * std::sqrt(stiff[k] * inert[k]);
  }
  heave_damping_ = b[0];
  damping_ = {b[1], b[2], 0.0};
  for (std::size_t k = 0; k < 3; ++k) damping_ratios_[k] = stiff[k] > 0 ? b[k] / (2 * std::sqrt(stiff[k] * inert[k])) : 0.0;
}

std::array<double, 3> ShipMotion::haskind_damping(const std::array<double, 3>& stiff, const std::array<double, 3>& inert, double trim_rad) const {
  // The wetted hull at rest, clipped at the calm surface: each sub-triangle's centroid and area
  // vector (outward), relative to G.
  const double rho_g = density_ * kGravity;
  struct Piece { V3 c, area; };
  std::vector<Piece> pieces;
  // In the ship's axes (its trim, not its course): roll and pitch are moments about them.
  const Q rest = axis_angle({0, 1, 0}, -trim_rad);
  std::vector<V3> world(vertices_.size());
  for (std::size_t i = 0; i < vertices_.size(); ++i) {
    const V3 r = rotate(rest, {vertices_[i].x, vertices_[i].y, vertices_[i].z});
    world[i] = {r[0], r[1], r[2] + equilibrium_z_};  // G above the origin, the surface at z = 0
  }
  auto piece = [&](const V3& a, const V3& bb, const V3& c) {
    const V3 n = cross(sub(bb, a), sub(c, a));
    pieces.push_back({{(a[0] + bb[0] + c[0]) / 3, (a[1] + bb[1] + c[1]) / 3, (a[2] + bb[2] + c[2]) / 3}, {n[0] / 2, n[1] / 2, n[2] / 2}});
  };
  for (const auto& t : panels_) {
    V3 poly[4];
    int count = 0;
    for (std::size_t k = 0; k < 3; ++k) {
      const V3& p = world[t[k]];
      const V3& q = world[t[(k + 1) % 3]];
      if (p[2] < 0) poly[count++] = p;
      if ((p[2] < 0) != (q[2] < 0)) {
        const double s = p[2] / (p[2] - q[2]);
        poly[count++] = {p[0] + s * (q[0] - p[0]), p[1] + s * (q[1] - p[1]), 0.0};
      }
    }
    for (int k = 1; k + 1 < count; ++k) piece(poly[0], poly[k], poly[k + 1]);
  }
  std::array<double, 3> b{};
  constexpr int kHeadings = 72;
  for (std::size_t mode = 0; mode < 3; ++mode) {
    if (!(stiff[mode] > 0 && inert[mode] > 0)) continue;
    const double omega = std::sqrt(stiff[mode] / inert[mode]), k = omega * omega / kGravity, cg = kGravity / (2 * omega);
    double sum = 0;
    for (int h = 0; h < kHeadings; ++h) {
      const double beta = 2 * std::numbers::pi * h / kHeadings, cb = std::cos(beta), sb = std::sin(beta);
      // X = -sum p n dA (force) or -sum p (r x n) dA (moment), p = rho g e^{kz} e^{i k (x cos + y sin)}
      double re = 0, im = 0;
      for (const Piece& p : pieces) {
        const double amp = rho_g * std::exp(k * p.c[2]), phase = k * (p.c[0] * cb + p.c[1] * sb);
        const V3 r{p.c[0], p.c[1], p.c[2] - equilibrium_z_};
        const double arm = mode == 0 ? p.area[2] : mode == 1 ? cross(r, p.area)[0] : cross(r, p.area)[1];
        re -= amp * std::cos(phase) * arm;
        im -= amp * std::sin(phase) * arm;
      }
      sum += (re * re + im * im) * (2 * std::numbers::pi / kHeadings);
    }
    b[mode] = k / (8 * std::numbers::pi * density_ * kGravity * cg) * sum;
  }
  return b;
}

void ShipMotion::place(double dz, double roll, double pitch) {
  state_.position[2] = equilibrium_z_ + dz;
  state_.attitude = multiply(state_.attitude, multiply(axis_angle({1, 0, 0}, roll * kDeg), axis_angle({0, 1, 0}, pitch * kDeg)));
}

std::array<double, 3> ShipMotion::to_world(const mesh::Vec3& p) const {
  const V3 r = rotate(state_.attitude, {p.x - g_.x, p.y - g_.y, p.z - g_.z});
  return {state_.position[0] + r[0], state_.position[1] + r[1], state_.position[2] + r[2]};
}

void ShipMotion::world_triangles(const mesh::TriMesh& m, double ox, double oy, double oz, std::vector<float>& out) const {
  for (const auto& t : m.triangles) {
    const V3 a = to_world(m.vertices[t[0]]), b = to_world(m.vertices[t[1]]), c = to_world(m.vertices[t[2]]);
    V3 n = cross(sub(b, a), sub(c, a));
    const double len = std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
    if (len > 0) n = {n[0] / len, n[1] / len, n[2] / len};
    for (const V3* p : {&a, &b, &c})
      for (double v : {(*p)[0] - ox, (*p)[1] - oy, (*p)[2] - oz, n[0], n[1], n[2]}) out.push_back(static_cast<float>(v));
  }
}

double ShipMotion::elevation(double x, double y) const { return waves_ ? waves_->elevation(x, y, state_.t_s) : 0.0; }

void ShipMotion::forces(V3& f, V3& m_body) const {
  const double rho_g = density_ * kGravity;
  const V3 pos = state_.position;
  // Each vertex in the world, its depth below the surface and its pressure.
  const std::size_t n = vertices_.size();
  world_.resize(n), depth_.resize(n), pressure_.resize(n);
  auto& world = world_;
  auto& depth = depth_;
  auto& pressure = pressure_;
  const double crest = waves_ ? waves_->crest_bound_m() : 0.0;  // above it a vertex is dry
  for (std::size_t i = 0; i < n; ++i) {
    const V3 r = rotate(state_.attitude, {vertices_[i].x, vertices_[i].y, vertices_[i].z});
    world[i] = {pos[0] + r[0], pos[1] + r[1], pos[2] + r[2]};
  }
  if (!sample_on_grid(crest)) {
    grid_nodes_ = 0;
    for (std::size_t i = 0; i < n; ++i) {
      double fk = 0, eta = 0;
      if (waves_ && world[i][2] <= crest) waves_->sample(world[i][0], world[i][1], world[i][2], state_.t_s, eta, fk);
      depth[i] = world[i][2] - eta;  // negative under water
      pressure[i] = fk;              // the head, for now
    }
  }
  // Froude-Krylov below the mean level, hydrostatic from the surface above it (Wheeler-like).
  for (std::size_t i = 0; i < n; ++i) {
    const double z = world[i][2], eta = z - depth[i];
    pressure[i] = depth[i] >= 0 ? 0.0 : rho_g * (z <= 0 ? pressure[i] - z : eta - z);
  }
  f = {0, 0, -mass_ * kGravity};
  V3 m_world{0, 0, 0};
  auto add = [&](const V3& a, const V3& b, const V3& c, double pa, double pb, double pc) {
    const V3 area = cross(sub(b, a), sub(c, a));  // twice the area, outward
    const double mean = (pa + pb + pc) / 3;
    // Force -p n dA; moment about G with the exact first moment of a linear p over the triangle.
    for (std::size_t k = 0; k < 3; ++k) f[k] -= 0.5 * mean * area[k];
    const V3 ra = sub(a, pos), rb = sub(b, pos), rc = sub(c, pos);
    // The integral of p r over the triangle, over its area: (sum p_i r_i + sum p_i sum r_i) / 12.
    V3 pr{};
    for (std::size_t k = 0; k < 3; ++k) pr[k] = (pa * ra[k] + pb * rb[k] + pc * rc[k] + (pa + pb + pc) * (ra[k] + rb[k] + rc[k])) / 12;
    // (integral of p r dA) x n-hat, with A n-hat = area / 2 and pr the integral over A.
    const V3 mom = cross(pr, area);
    for (std::size_t k = 0; k < 3; ++k) m_world[k] -= 0.5 * mom[k];
  };
  for (const auto& t : panels_) {
    const double d[3] = {depth[t[0]], depth[t[1]], depth[t[2]]};
    if (d[0] >= 0 && d[1] >= 0 && d[2] >= 0) continue;
    if (d[0] < 0 && d[1] < 0 && d[2] < 0) {
      add(world[t[0]], world[t[1]], world[t[2]], pressure[t[0]], pressure[t[1]], pressure[t[2]]);
      continue;
    }
    // Clip at the surface (d = 0, where the pressure is 0), then fan.
    V3 poly[4];
    double pp[4];
    int count = 0;
    for (std::size_t k = 0; k < 3; ++k) {
      const std::size_t j = (k + 1) % 3;
      if (d[k] < 0) poly[count] = world[t[k]], pp[count++] = pressure[t[k]];
      if ((d[k] < 0) != (d[j] < 0)) {
        const double s = d[k] / (d[k] - d[j]);
        poly[count] = {world[t[k]][0] + s * (world[t[j]][0] - world[t[k]][0]), world[t[k]][1] + s * (world[t[j]][1] - world[t[k]][1]),
                       world[t[k]][2] + s * (world[t[j]][2] - world[t[k]][2])};
        pp[count++] = 0;
      }
    }
    for (int k = 1; k + 1 < count; ++k) add(poly[0], poly[k], poly[k + 1], pp[0], pp[k], pp[k + 1]);
  }
  m_body = rotate_back(state_.attitude, m_world);
}

bool ShipMotion::sample_on_grid(double crest) const {
  // Asked each step: a world's sea gains fields as its tiles load under the ship.
  if (!(grid_m_ > 0) || waves_->components_per_point() < 8) return false;
  const std::size_t n = world_.size();
  // The grid's axes: along the heading (the bow projected on the plane), across it.
  const V3 bow = rotate(state_.attitude, {1, 0, 0});
  double ux = bow[0], uy = bow[1];
  const double norm = std::hypot(ux, uy);
  if (norm > 1e-6) ux /= norm, uy /= norm;
  else ux = 1, uy = 0;
  const V3& pos = state_.position;
  double u0 = 1e300, u1 = -1e300, v0 = 1e300, v1 = -1e300, z0 = 0;
  std::size_t wet = 0;  // vertices that may be under water
  for (std::size_t i = 0; i < n; ++i) {
    if (world_[i][2] > crest) continue;
    const double dx = world_[i][0] - pos[0], dy = world_[i][1] - pos[1];
    const double u = dx * ux + dy * uy, v = dy * ux - dx * uy;
    u0 = std::min(u0, u), u1 = std::max(u1, u), v0 = std::min(v0, v), v1 = std::max(v1, v);
    z0 = std::min(z0, world_[i][2]);
    ++wet;
  }
  if (wet == 0) {  // all above every crest: dry
    std::fill(depth_.begin(), depth_.end(), 1.0);
    grid_nodes_ = 0;
    return true;
  }
  const double h = grid_m_, dz = config_.wave_level_m;
  ocean::SeaSurface::Grid g;
  g.ux = ux, g.uy = uy, g.spacing_m = h, g.level_spacing_m = dz;
  const double span_u = (u1 - u0) / h, span_v = (v1 - v0) / h, span_z = -z0 / dz;
  if (!(span_u < 1e6 && span_v < 1e6 && span_z < 1e6)) return false;  // not finite: the exact path says so
  g.nu = static_cast<int>(std::ceil(span_u)) + 1;
  g.nv = static_cast<int>(std::ceil(span_v)) + 1;
  g.nu = std::max(g.nu, 2), g.nv = std::max(g.nv, 2);
  g.levels = std::max(2, static_cast<int>(std::ceil(span_z)) + 1);
  if (g.nodes() > wet) return false;  // summing at the vertices costs less
  g.x0_m = pos[0] + u0 * ux - v0 * uy;
  g.y0_m = pos[1] + u0 * uy + v0 * ux;
  const std::size_t levels = static_cast<std::size_t>(g.levels), nu = static_cast<std::size_t>(g.nu);
  grid_eta_.resize(g.nodes());
  grid_head_.resize(g.nodes() * levels);
  waves_->sample_grid(g, state_.t_s, grid_eta_.data(), grid_head_.data());
  grid_nodes_ = g.nodes();
  const double* eta = grid_eta_.data();
  const double* head = grid_head_.data();
  for (std::size_t i = 0; i < n; ++i) {
    const double z = world_[i][2];
    if (z > crest) {
      depth_[i] = z, pressure_[i] = 0;
      continue;
    }
    const double dx = world_[i][0] - g.x0_m, dy = world_[i][1] - g.y0_m;
    const double s = (dx * ux + dy * uy) / h, r = (dy * ux - dx * uy) / h;
    const int a = std::clamp(static_cast<int>(std::floor(s)), 0, g.nu - 2), b = std::clamp(static_cast<int>(std::floor(r)), 0, g.nv - 2);
    const double fa = s - a, fb = r - b;
    const std::size_t n00 = static_cast<std::size_t>(a) + nu * static_cast<std::size_t>(b), n10 = n00 + 1, n01 = n00 + nu, n11 = n01 + 1;
    const double w00 = (1 - fa) * (1 - fb), w10 = fa * (1 - fb), w01 = (1 - fa) * fb, w11 = fa * fb;
    const double e = w00 * eta[n00] + w10 * eta[n10] + w01 * eta[n01] + w11 * eta[n11];
    double fk = e;
    if (z < 0) {
      const double q = -z / dz;
      const int l = std::min(static_cast<int>(q), g.levels - 2);
      const double fl = q - l;
      const std::size_t l0 = static_cast<std::size_t>(l);
      auto at = [&](std::size_t level) {
        return w00 * head[n00 * levels + level] + w10 * head[n10 * levels + level] + w01 * head[n01 * levels + level] + w11 * head[n11 * levels + level];
      };
      fk = (1 - fl) * at(l0) + fl * at(l0 + 1);
    }
    depth_[i] = z - e;
    pressure_[i] = fk;  // the head, for now
  }
  return true;
}

void ShipMotion::step() {
  const double dt = config_.dt_s;
  V3 f, m;
  forces(f, m);
  ShipState& s = state_;
  // Body axes in the world: surge along the bow, sway to port.
  const V3 bow = rotate(s.attitude, {1, 0, 0}), port = rotate(s.attitude, {0, 1, 0});
  const double surge = s.velocity[0] * bow[0] + s.velocity[1] * bow[1];
  const double sway = s.velocity[0] * port[0] + s.velocity[1] * port[1];
  const double thrust = surge_gain_ * (config_.speed_mps - surge);
  for (std::size_t k = 0; k < 2; ++k) f[k] += thrust * bow[k] - sway_damping_ * sway * port[k];
  f[2] -= heave_damping_ * s.velocity[2];
  // Translation: heave with its added mass.
  const double mz = mass_ + added_heave_;
  s.velocity[0] += dt * f[0] / mass_;
  s.velocity[1] += dt * f[1] / mass_;
  s.velocity[2] += dt * f[2] / mz;
  for (std::size_t k = 0; k < 3; ++k) s.position[k] += dt * s.velocity[k];
  // Rotation in the body frame: damping, the yaw controller, Euler's equations.
  const double yaw = std::atan2(bow[1], bow[0]);
  double yaw_error = config_.course_deg * kDeg - yaw;
  yaw_error = std::remainder(yaw_error, 2 * std::numbers::pi);
  const double i6 = inertia_[2] + added_[2];
  m[2] += i6 * (yaw_gain_ * yaw_gain_ * yaw_error - 2 * yaw_gain_ * s.omega[2]);
  for (std::size_t k = 0; k < 2; ++k) m[k] -= damping_[k] * s.omega[k];
  const V3 iw{(inertia_[0] + added_[0]) * s.omega[0], (inertia_[1] + added_[1]) * s.omega[1], i6 * s.omega[2]};
  const V3 gyro = cross(s.omega, iw);
  for (std::size_t k = 0; k < 3; ++k) s.omega[k] += dt * (m[k] - gyro[k]) / (inertia_[k] + added_[k]);
  const Q dq = multiply(s.attitude, {0, s.omega[0], s.omega[1], s.omega[2]});
  double norm = 0;
  for (std::size_t k = 0; k < 4; ++k) s.attitude[k] += 0.5 * dt * dq[k], norm += s.attitude[k] * s.attitude[k];
  for (auto& q : s.attitude) q /= std::sqrt(norm);
  s.t_s += dt;
  // Reported angles (Z-Y-X: yaw, pitch, roll) and heave.
  const auto& q = s.attitude;
  s.roll_deg = std::atan2(2 * (q[0] * q[1] + q[2] * q[3]), 1 - 2 * (q[1] * q[1] + q[2] * q[2])) / kDeg;
  s.pitch_deg = std::asin(std::clamp(2 * (q[0] * q[2] - q[3] * q[1]), -1.0, 1.0)) / kDeg;
  s.yaw_deg = std::atan2(2 * (q[0] * q[3] + q[1] * q[2]), 1 - 2 * (q[2] * q[2] + q[3] * q[3])) / kDeg;
  s.heave_m = s.position[2] - equilibrium_z_;
  if (!s.capsized && std::abs(s.roll_deg) > avs_deg_) s.capsized = true, s.capsize_time_s = s.t_s;
}

}  // namespace furrow::ships

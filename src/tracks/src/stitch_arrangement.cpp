// The stitcher, steps 1-4: snapping, contacts, segments, their points and pieces (stitcher.h lists the stitcher's translation units).

#include "stitcher.h"

#include <cstdio>
#include <limits>

namespace furrow::tracks::detail {

// --------------------------------------------------------------------------------------------
// setup

Status Stitcher::snap() {
  if (terrain_.vertices.empty() || terrain_.triangles.empty())
    return make_error(ErrorCode::kInvalidArgument, "terrain mesh is empty");
  double lo_x = std::numeric_limits<double>::infinity(), lo_y = lo_x, hi_x = -lo_x, hi_y = -lo_x;
  for (const Vec3& v : terrain_.vertices) {
    if (!std::isfinite(v.x) || !std::isfinite(v.y) || !std::isfinite(v.z))
      return make_error(ErrorCode::kInvalidArgument, "terrain mesh has a vertex that is not a finite number");
    lo_x = std::min(lo_x, v.x);
    lo_y = std::min(lo_y, v.y);
    hi_x = std::max(hi_x, v.x);
    hi_y = std::max(hi_y, v.y);
  }
  if (const auto& f = options_.frame_m) {
    if (!((*f)[0] <= lo_x && (*f)[1] <= lo_y && (*f)[2] >= hi_x && (*f)[3] >= hi_y))
      return make_error(ErrorCode::kInvalidArgument, "the stitch's frame does not hold the terrain mesh");
    lo_x = (*f)[0], lo_y = (*f)[1], hi_x = (*f)[2], hi_y = (*f)[3];
  }
  const double extent = std::max({hi_x - lo_x, hi_y - lo_y, 1e-6});
  // The largest power-of-two step that still puts the extent within 2^28 steps (with a margin).
  unit_ = std::exp2(std::ceil(std::log2(extent)) - (exact::kLatticeBits - 1));
  origin_x_ = std::floor(lo_x / unit_) * unit_;
  origin_y_ = std::floor(lo_y / unit_) * unit_;
  h_ = options_.max_edge_m / unit_;
  // Four 32-bit float steps of the extent (or of the output grid): what survives an export or a
  // quantised store.
  eps_ = options_.merge_distance_m > 0 ? options_.merge_distance_m / unit_
                                       : std::max(4.0, std::max(extent * std::exp2(-22), 4 * options_.output_grid_m) / unit_);
  if (!(options_.max_edge_m > 0) || !std::isfinite(h_))
    return make_error(ErrorCode::kInvalidArgument, "patch resolution must be a positive length");
  if (options_.max_edge_m < extent * 1e-6)
    return make_error(ErrorCode::kInvalidArgument, "patch resolution is absurdly fine for the mesh's extent");
  auto q = [&](double v, double o) { return static_cast<i64>(std::llround((v - o) / unit_)); };
  tv_.reserve(terrain_.vertices.size());
  vertices_.reserve(terrain_.vertices.size() + 1024);
  for (const Vec3& v : terrain_.vertices) {
    tv_.push_back({q(v.x, origin_x_), q(v.y, origin_y_)});
    const std::uint32_t id = new_vertex(static_cast<double>(tv_.back().x), static_cast<double>(tv_.back().y));
    vertices_[id].z = v.z;
    vertices_[id].has_z = true;
  }
  const i64 limit = i64{1} << exact::kLatticeBits;
  pv_.resize(patches_.size());
  patch_box_.resize(patches_.size());
  for (std::size_t p = 0; p < patches_.size(); ++p) {
    auto& bb = patch_box_[p];
    bb = {1e300, 1e300, -1e300, -1e300};
    if (patches_[p].field != nullptr)
      for (const Point2& c : patches_[p].field->quad.corners)
        bb = {std::min(bb[0], c.x), std::min(bb[1], c.y), std::max(bb[2], c.x), std::max(bb[3], c.y)};
    for (const Point2& c : patches_[p].polygon) {
      if (!std::isfinite(c.x) || !std::isfinite(c.y))
        return make_error(ErrorCode::kInvalidArgument, "patch " + std::to_string(p) + " has a corner that is not a finite number");
      const LP l{q(c.x, origin_x_), q(c.y, origin_y_)};
      if (l.x < -limit || l.y < -limit || l.x > 2 * limit || l.y > 2 * limit)
        return make_error(ErrorCode::kInvalidArgument, "patch " + std::to_string(p) + " is outside the mesh");
      if (pv_[p].empty() || !(pv_[p].back() == l)) pv_[p].push_back(l);
    }
    while (pv_[p].size() > 1 && pv_[p].front() == pv_[p].back()) pv_[p].pop_back();
  }
  return Status::Ok();
}

Status Stitcher::check_terrain() {
  const std::size_t nt = terrain_.triangles.size();
  if (nt > std::numeric_limits<std::uint32_t>::max() / 3) return make_error(ErrorCode::kInvalidArgument, "terrain mesh has too many triangles");
  tri_edge_.resize(nt);
  for (std::size_t t = 0; t < nt; ++t) {
    const auto& tri = terrain_.triangles[t];
    for (std::uint32_t v : tri)
      if (v >= tv_.size()) return make_error(ErrorCode::kInvalidArgument, "terrain triangle " + std::to_string(t) + " refers to a missing vertex");
  }
  // The edges under their lower vertex, in arrays indexed by vertex (the terrain's triangles come
  // in grid order: nearly sequential, where a hash map of its 200,000 edges allocated a node each
  // and missed the cache at every probe): each lower vertex's higher neighbours, sorted; an edge
  // is numbered where the triangles first name it, as before.
  const std::size_t nv = tv_.size();
  std::vector<std::uint32_t> first(nv + 1, 0);
  for (const auto& tri : terrain_.triangles)
    for (int k = 0; k < 3; ++k) ++first[std::min(tri[static_cast<std::size_t>(k)], tri[static_cast<std::size_t>((k + 1) % 3)]) + 1];
  for (std::size_t v = 0; v < nv; ++v) first[v + 1] += first[v];
  std::vector<std::uint32_t> higher(first[nv]);
  {
    std::vector<std::uint32_t> next(first.begin(), first.end() - 1);
    for (const auto& tri : terrain_.triangles)
      for (int k = 0; k < 3; ++k) {
        const std::uint32_t a = tri[static_cast<std::size_t>(k)], b = tri[static_cast<std::size_t>((k + 1) % 3)];
        higher[next[std::min(a, b)]++] = std::max(a, b);
      }
  }
  for (std::size_t v = 0; v < nv; ++v) std::sort(higher.begin() + first[v], higher.begin() + first[v + 1]);
  std::vector<std::uint32_t> edge_at(higher.size(), kNone);  // the edge at its first slot
  for (std::size_t t = 0; t < nt; ++t) {
    const auto& tri = terrain_.triangles[t];
    if (exact::orient(tv_[tri[0]], tv_[tri[1]], tv_[tri[2]]) <= 0)
      return make_error(ErrorCode::kInvalidArgument,
                        "terrain mesh is not a height field over the xy-plane: triangle " + std::to_string(t) +
                            " is clockwise or degenerate seen from above");
    for (int k = 0; k < 3; ++k) {
      const std::uint32_t a = tri[static_cast<std::size_t>(k)], b = tri[static_cast<std::size_t>((k + 1) % 3)];
      const std::uint32_t lo = std::min(a, b), hi = std::max(a, b);
      const auto slot = static_cast<std::size_t>(std::lower_bound(higher.begin() + first[lo], higher.begin() + first[lo + 1], hi) - higher.begin());
      if (edge_at[slot] == kNone) {
        edge_at[slot] = static_cast<std::uint32_t>(edge_v_.size());
        edge_v_.push_back({lo, hi});
        edge_t_.push_back({kNone, kNone});
      }
      auto& slots = edge_t_[edge_at[slot]];
      // The triangle on the left of lo -> hi goes in slot 0, the one on its right in slot 1.
      const std::size_t side = a < b ? 0 : 1;
      if (slots[side] != kNone)
        return make_error(ErrorCode::kInvalidArgument,
                          "terrain mesh is not a height field over the xy-plane: an edge has two triangles on one side (overlap or inconsistent orientation)");
      slots[side] = static_cast<std::uint32_t>(t);
      tri_edge_[t][static_cast<std::size_t>(k)] = edge_at[slot];
    }
  }
  edge_seg_.assign(edge_v_.size(), kNone);
  // Degree-1 covering: every interior vertex's triangles turn once around it. Sum of the angles.
  std::vector<double> angle(tv_.size(), 0.0);
  std::vector<std::uint8_t> on_border(tv_.size(), 0);
  for (std::size_t e = 0; e < edge_v_.size(); ++e)
    if (edge_t_[e][0] == kNone || edge_t_[e][1] == kNone) on_border[edge_v_[e][0]] = on_border[edge_v_[e][1]] = 1;
  for (const auto& tri : terrain_.triangles)
    for (int k = 0; k < 3; ++k) {
      const LP o = tv_[tri[static_cast<std::size_t>(k)]], a = tv_[tri[static_cast<std::size_t>((k + 1) % 3)]],
               b = tv_[tri[static_cast<std::size_t>((k + 2) % 3)]];
      const double ax = static_cast<double>(a.x - o.x), ay = static_cast<double>(a.y - o.y), bx = static_cast<double>(b.x - o.x),
                   by = static_cast<double>(b.y - o.y);
      angle[tri[static_cast<std::size_t>(k)]] += std::atan2(ax * by - ay * bx, ax * bx + ay * by);
    }
  for (std::size_t v = 0; v < tv_.size(); ++v)
    if (!on_border[v] && angle[v] > 0 && std::abs(angle[v] - 2 * std::numbers::pi) > 1.0)
      return make_error(ErrorCode::kInvalidArgument, "terrain mesh is not a height field over the xy-plane: it folds over itself at vertex " + std::to_string(v));
  return Status::Ok();
}

// A well-shaped mesh whose longest edge is h has triangles of 0.36 to 0.4 h^2 (measured): refuse
// what would not fit in memory before making it (2 m^2 at 0.1 mm: 500 million triangles). Each
// polygon counts as far as it lies over the mesh's bounding box (with clip_to_mesh, parts
// outside are dropped); overlapping patches count once each, so this is an upper bound.
Status Stitcher::check_size() {
  double x0 = 1e300, y0 = 1e300, x1 = -1e300, y1 = -1e300;
  for (const Vec3& v : terrain_.vertices) x0 = std::min(x0, v.x), y0 = std::min(y0, v.y), x1 = std::max(x1, v.x), y1 = std::max(y1, v.y);
  double area = 0;
  for (const Patch& p : patches_) {
    const std::vector<Point2> poly = clip_to_box(p.polygon, x0, y0, x1, y1);
    for (std::size_t k = 0; k < poly.size(); ++k) {
      const Point2 &a = poly[k], &b = poly[(k + 1) % poly.size()];
      area += 0.5 * (a.x * b.y - b.x * a.y);
    }
  }
  area = std::abs(area);
  const double triangles = area / (0.36 * options_.max_edge_m * options_.max_edge_m);
  if (!(triangles <= static_cast<double>(kMaxPatchTriangles))) {
    char what[240];
    std::snprintf(what, sizeof what,
                  "the patches' %.4g m^2 at a resolution of %.3g m would make about %.1f million triangles (at most %zu million): use a coarser resolution",
                  area, options_.max_edge_m, triangles / 1e6, kMaxPatchTriangles / 1000000);
    return make_error(ErrorCode::kInvalidArgument, what);
  }
  triangle_cap_ = static_cast<std::size_t>(std::min(static_cast<double>(kMaxPatchTriangles), 8 * triangles + 1e6));
  return Status::Ok();
}

Status Stitcher::check_patches() {
  for (std::size_t p = 0; p < pv_.size(); ++p) {
    const auto& poly = pv_[p];
    const std::string name = "patch " + std::to_string(p);
    if (poly.size() < 3) return make_error(ErrorCode::kInvalidArgument, name + " has fewer than three distinct corners");
    const std::size_t n = poly.size();
    for (std::size_t k = 0; k < n; ++k) {
      const i64 o = exact::orient(poly[k], poly[(k + 1) % n], poly[(k + 2) % n]);
      if (o < 0) return make_error(ErrorCode::kInvalidArgument, name + " is not convex and counter-clockwise seen from above");
      if (o == 0) return make_error(ErrorCode::kInvalidArgument, name + " has three corners on a line (degenerate)");
    }
    // Convex and counter-clockwise at every corner, and it turns once (no star polygons).
    double turn = 0;
    for (std::size_t k = 0; k < n; ++k) {
      const LP a = poly[k], b = poly[(k + 1) % n], c = poly[(k + 2) % n];
      turn += std::atan2(static_cast<double>(exact::orient(a, b, c)), static_cast<double>(exact::dot(b, c, a)) * -1.0);
    }
    if (std::abs(turn - 2 * std::numbers::pi) > 1e-6) return make_error(ErrorCode::kInvalidArgument, name + " is not convex (it winds more than once)");
  }
  return Status::Ok();
}

void Stitcher::build_grid() {
  i64 hx = 0, hy = 0;
  for (const LP& p : tv_) {
    hx = std::max(hx, p.x);
    hy = std::max(hy, p.y);
  }
  // Buckets about twice the side of a pair of the mesh's triangles (a grid's cell), from their
  // mean area: a mesh that covers only part of its box (a band of a tile's cells) gets buckets as
  // fine as one that covers all of it.
  double area2 = 0;  // twice the triangles' area, in lattice steps
  for (const auto& tri : terrain_.triangles) area2 += static_cast<double>(exact::orient(tv_[tri[0]], tv_[tri[1]], tv_[tri[2]]));
  const double pair_area = std::max(1.0, area2 / std::max<double>(1.0, static_cast<double>(terrain_.triangles.size())));
  cell_ = std::max<i64>(1, static_cast<i64>(std::sqrt(pair_area) * 2));
  gx_ = hx / cell_ + 1;
  gy_ = hy / cell_ + 1;
  grid_.assign(static_cast<std::size_t>(gx_ * gy_), {});
  for (std::size_t t = 0; t < terrain_.triangles.size(); ++t) {
    const auto& tri = terrain_.triangles[t];
    i64 x0 = tv_[tri[0]].x, x1 = x0, y0 = tv_[tri[0]].y, y1 = y0;
    for (std::uint32_t v : tri) {
      x0 = std::min(x0, tv_[v].x), x1 = std::max(x1, tv_[v].x);
      y0 = std::min(y0, tv_[v].y), y1 = std::max(y1, tv_[v].y);
    }
    for (i64 cy = std::max<i64>(0, y0 / cell_); cy <= std::min(gy_ - 1, y1 / cell_); ++cy)
      for (i64 cx = std::max<i64>(0, x0 / cell_); cx <= std::min(gx_ - 1, x1 / cell_); ++cx)
        grid_[static_cast<std::size_t>(cy * gx_ + cx)].push_back(static_cast<std::uint32_t>(t));
  }
}

// Closed convex polygons a and b meet (touching counts) unless an edge of one has all of the
// other strictly outside.
bool convex_meet(std::span<const LP> a, std::span<const LP> b) {
  auto separates = [](std::span<const LP> p, std::span<const LP> q) {
    for (std::size_t k = 0; k < p.size(); ++k) {
      const LP u = p[k], v = p[(k + 1) % p.size()];
      bool all_out = true;
      for (const LP& w : q)
        if (exact::orient(u, v, w) >= 0) {
          all_out = false;
          break;
        }
      if (all_out) return true;
    }
    return false;
  };
  return !separates(a, b) && !separates(b, a);
}

Status Stitcher::find_contacts() {
  tri_patches_.assign(terrain_.triangles.size(), {});
  patch_tris_.assign(pv_.size(), {});
  patch_patches_.assign(pv_.size(), {});
  std::vector<std::uint32_t> mark(terrain_.triangles.size(), kNone);
  for (std::uint32_t p = 0; p < pv_.size(); ++p) {
    const auto& poly = pv_[p];
    i64 x0 = poly[0].x, x1 = x0, y0 = poly[0].y, y1 = y0;
    for (const LP& c : poly) x0 = std::min(x0, c.x), x1 = std::max(x1, c.x), y0 = std::min(y0, c.y), y1 = std::max(y1, c.y);
    for (i64 cy = std::max<i64>(0, y0 / cell_); cy <= std::min(gy_ - 1, y1 / cell_); ++cy)
      for (i64 cx = std::max<i64>(0, x0 / cell_); cx <= std::min(gx_ - 1, x1 / cell_); ++cx)
        for (std::uint32_t t : grid_[static_cast<std::size_t>(cy * gx_ + cx)]) {
          if (mark[t] == p) continue;
          mark[t] = p;
          const auto& tri = terrain_.triangles[t];
          const LP tl[3] = {tv_[tri[0]], tv_[tri[1]], tv_[tri[2]]};
          if (!convex_meet(tl, poly)) continue;
          tri_patches_[t].push_back(p);
          patch_tris_[p].push_back(t);
        }
    if (patch_tris_[p].empty()) {
      if (options_.clip_to_mesh) continue;
      return make_error(ErrorCode::kInvalidArgument, "patch " + std::to_string(p) + " is outside the mesh");
    }
    if (!options_.clip_to_mesh) {
      // Every corner inside (or on) a triangle, and no patch edge crossing the mesh's border.
      for (const LP& c : poly) {
        bool inside = false;
        for (std::uint32_t t : patch_tris_[p]) {
          const auto& tri = terrain_.triangles[t];
          if (exact::orient(tv_[tri[0]], tv_[tri[1]], c) >= 0 && exact::orient(tv_[tri[1]], tv_[tri[2]], c) >= 0 &&
              exact::orient(tv_[tri[2]], tv_[tri[0]], c) >= 0) {
            inside = true;
            break;
          }
        }
        if (!inside) return make_error(ErrorCode::kInvalidArgument, "patch " + std::to_string(p) + " is outside the mesh (a corner is off it)");
      }
      for (std::uint32_t t : patch_tris_[p])
        for (std::uint32_t e : tri_edge_[t]) {
          if (edge_t_[e][0] != kNone && edge_t_[e][1] != kNone) continue;
          const LP a = tv_[edge_v_[e][0]], b = tv_[edge_v_[e][1]];
          for (std::size_t k = 0; k < poly.size(); ++k) {
            const LP c = poly[k], d = poly[(k + 1) % poly.size()];
            const i64 o1 = exact::orient(a, b, c), o2 = exact::orient(a, b, d), o3 = exact::orient(c, d, a), o4 = exact::orient(c, d, b);
            if (((o1 > 0 && o2 < 0) || (o1 < 0 && o2 > 0)) && ((o3 > 0 && o4 < 0) || (o3 < 0 && o4 > 0)))
              return make_error(ErrorCode::kInvalidArgument, "patch " + std::to_string(p) + " is outside the mesh (it crosses the border)");
          }
        }
    }
  }
  // Patches that meet each other (through a shared triangle, since both lie on the mesh).
  std::vector<std::uint32_t> pmark(pv_.size(), kNone);
  for (std::uint32_t p = 0; p < pv_.size(); ++p)
    for (std::uint32_t t : patch_tris_[p])
      for (std::uint32_t o : tri_patches_[t])
        if (o != p && pmark[o] != p) {
          pmark[o] = p;
          if (convex_meet(pv_[p], pv_[o])) patch_patches_[p].push_back(o);
        }
  for (std::uint32_t t = 0; t < tri_patches_.size(); ++t)
    if (!tri_patches_[t].empty()) affected_.push_back(t);
  // Patch corners: a corner on a terrain vertex is that vertex.
  pvid_.resize(pv_.size());
  std::unordered_map<std::uint64_t, std::uint32_t> corner_id;
  for (std::uint32_t p = 0; p < pv_.size(); ++p) {
    for (const LP& c : pv_[p]) {
      std::uint32_t id = kNone;
      for (std::uint32_t t : patch_tris_[p]) {
        for (std::uint32_t v : terrain_.triangles[t])
          if (tv_[v] == c) id = v;
        if (id != kNone) break;
      }
      if (id == kNone) {
        const std::uint64_t key = (static_cast<std::uint64_t>(c.x) << 32) ^ static_cast<std::uint64_t>(c.y & 0xFFFFFFFF);
        auto [it, fresh] = corner_id.try_emplace(key, 0);
        if (fresh) it->second = new_vertex(static_cast<double>(c.x), static_cast<double>(c.y));
        id = it->second;
      }
      pvid_[p].push_back(id);
    }
  }
  lattice_vertices_ = static_cast<std::uint32_t>(vertices_.size());
  return Status::Ok();
}

// --------------------------------------------------------------------------------------------
// segments

std::uint32_t Stitcher::line_of(LP p, LP q) {
  i64 a = q.y - p.y, b = p.x - q.x;
  const i64 g = std::gcd(a < 0 ? -a : a, b < 0 ? -b : b);
  a /= g, b /= g;
  if (a < 0 || (a == 0 && b < 0)) a = -a, b = -b;
  const i64 c = -(a * p.x + b * p.y);
  auto [it, fresh] = lines_.try_emplace(LineKey{a, b, c}, static_cast<std::uint32_t>(lines_.size()));
  return it->second;
}

std::uint32_t Stitcher::terrain_segment(std::uint32_t e) {
  if (edge_seg_[e] != kNone) return edge_seg_[e];
  Segment s;
  s.va = edge_v_[e][0];
  s.vb = edge_v_[e][1];
  s.a = tv_[s.va];
  s.b = tv_[s.vb];
  s.edge = e;
  s.line = line_of(s.a, s.b);
  segs_.push_back(std::move(s));
  edge_seg_[e] = static_cast<std::uint32_t>(segs_.size() - 1);
  return edge_seg_[e];
}

std::uint32_t Stitcher::find(std::uint32_t v) {
  while (parent_[v] != v) {
    parent_[v] = parent_[parent_[v]];
    v = parent_[v];
  }
  return v;
}
void Stitcher::unite(std::uint32_t a, std::uint32_t b) {
  a = find(a), b = find(b);
  if (a == b) return;
  // The representative: a lattice point (terrain vertex, patch corner) over a point on a terrain
  // edge over any other, then the older; so merged points stay on the terrain's lines.
  auto rank = [&](std::uint32_t v) { return v < lattice_vertices_ ? 0 : (vertices_[v].has_z ? 1 : 2); };
  if (rank(b) < rank(a) || (rank(b) == rank(a) && b < a)) std::swap(a, b);
  parent_[b] = a;
  Vertex &keep = vertices_[a], &gone = vertices_[b];
  if (!keep.has_z && gone.has_z) keep.z = gone.z, keep.has_z = true;
}

void Stitcher::tag(std::uint32_t v, std::uint32_t line) {
  if (tags_.size() <= v) tags_.resize(vertices_.size());
  auto& t = tags_[v];
  auto it = std::lower_bound(t.begin(), t.end(), line);
  if (it == t.end() || *it != line) t.insert(it, line);
}

std::uint32_t Stitcher::crossing_vertex(std::uint32_t s, std::uint32_t o, Param t) {
  const std::uint64_t key = pair_key(s, o);
  auto [it, fresh] = crossing_.try_emplace(key, 0);
  if (!fresh) return it->second;
  const Segment& seg = segs_[s];
  const double f = t.value();
  const std::uint32_t v = new_vertex(static_cast<double>(seg.a.x) + f * static_cast<double>(seg.b.x - seg.a.x),
                                     static_cast<double>(seg.a.y) + f * static_cast<double>(seg.b.y - seg.a.y));
  it->second = v;
  ++stats_.crossings;
  // Heights along a terrain edge are interpolated along it, so both triangles agree.
  const Segment* te = seg.edge != kNone ? &seg : (segs_[o].edge != kNone ? &segs_[o] : nullptr);
  if (te != nullptr) {
    const double g = te == &seg ? f : -1.0;
    double tt = g;
    if (g < 0) {
      // The parameter along the other (terrain) segment: recompute it exactly there.
      const Segment& e = *te;
      const i64 na = exact::orient(seg.a, seg.b, e.a), nb = exact::orient(seg.a, seg.b, e.b);
      tt = exact::make_param(na, na - nb).value();
    }
    vertices_[v].z = vertices_[te->va].z + tt * (vertices_[te->vb].z - vertices_[te->va].z);
    vertices_[v].has_z = true;
  }
  return v;
}

// Lattice vertices lying strictly inside the segment become events on it.
void Stitcher::add_point_events(Segment& seg, std::uint32_t /*sid*/, std::span<const std::uint32_t> ids) {
  const i64 len2 = exact::dot(seg.a, seg.b, seg.b);
  for (std::uint32_t id : ids) {
    const LP p{static_cast<i64>(vertices_[id].x), static_cast<i64>(vertices_[id].y)};
    if (exact::orient(seg.a, seg.b, p) != 0) continue;
    const i64 d = exact::dot(seg.a, seg.b, p);
    if (d <= 0 || d >= len2) continue;
    seg.events.push_back({exact::make_param(d, len2), id});
    if (seg.edge != kNone && !vertices_[id].has_z) {
      const double f = static_cast<double>(d) / static_cast<double>(len2);
      vertices_[id].z = vertices_[seg.va].z + f * (vertices_[seg.vb].z - vertices_[seg.va].z);
      vertices_[id].has_z = true;
    }
  }
}

std::vector<std::uint32_t> Stitcher::candidate_patches(const Segment& seg) const {
  std::vector<std::uint32_t> cand;
  if (seg.edge != kNone) {
    for (std::uint32_t t : edge_t_[seg.edge])
      if (t != kNone) cand.insert(cand.end(), tri_patches_[t].begin(), tri_patches_[t].end());
  } else {
    cand = patch_patches_[seg.patch];
  }
  std::sort(cand.begin(), cand.end());
  cand.erase(std::unique(cand.begin(), cand.end()), cand.end());
  return cand;
}

void Stitcher::build_segment(std::uint32_t s) {
  if (segs_[s].built) return;
  segs_[s].built = true;
  segs_[s].events.push_back({{0, 1}, segs_[s].va});
  segs_[s].events.push_back({{1, 1}, segs_[s].vb});
  const Segment seg{segs_[s].a, segs_[s].b, segs_[s].va, segs_[s].vb, segs_[s].line, segs_[s].patch, segs_[s].edge, {}, {}, {}, {}, true};
  // The other segments and lattice points near this one.
  std::vector<std::uint32_t> others, points;
  const std::vector<std::uint32_t> cand_patches = candidate_patches(seg);
  if (seg.edge == kNone) {
    // Terrain edges of the triangles this patch meets.
    for (std::uint32_t t : patch_tris_[seg.patch])
      for (std::uint32_t e : tri_edge_[t]) others.push_back(terrain_segment(e));
    for (std::uint32_t t : patch_tris_[seg.patch])
      for (std::uint32_t v : terrain_.triangles[t]) points.push_back(v);
  }
  for (std::uint32_t p : cand_patches) {
    if (p == seg.patch) continue;
    for (std::size_t k = 0; k < pv_[p].size(); ++k) others.push_back(patch_seg_[p] + static_cast<std::uint32_t>(k));
    for (std::uint32_t id : pvid_[p]) points.push_back(id);
  }
  std::sort(others.begin(), others.end());
  others.erase(std::unique(others.begin(), others.end()), others.end());
  std::sort(points.begin(), points.end());
  points.erase(std::unique(points.begin(), points.end()), points.end());
  Segment& me = segs_[s];  // terrain_segment() above may have grown segs_
  add_point_events(me, s, points);
  for (std::uint32_t o : others) {
    if (o == s) continue;
    const Segment& ot = segs_[o];
    const i64 o1 = exact::orient(me.a, me.b, ot.a), o2 = exact::orient(me.a, me.b, ot.b);
    const i64 o3 = exact::orient(ot.a, ot.b, me.a), o4 = exact::orient(ot.a, ot.b, me.b);
    if (((o1 > 0 && o2 < 0) || (o1 < 0 && o2 > 0)) && ((o3 > 0 && o4 < 0) || (o3 < 0 && o4 > 0))) {
      const Param t = exact::make_param(o3, o3 - o4);
      me.events.push_back({t, crossing_vertex(s, o, t)});
    }
  }
  std::sort(me.events.begin(), me.events.end(), [](const Event& x, const Event& y) { return exact::less(x.t, y.t); });
  for (std::size_t k = 1; k < me.events.size(); ++k)
    if (exact::compare(me.events[k - 1].t, me.events[k].t) == 0) unite(me.events[k - 1].v, me.events[k].v);
}

// After every segment's events are in: pieces with their covers.
void Stitcher::split_pieces(std::uint32_t s) {
  Segment& seg = segs_[s];
  std::vector<std::uint32_t> ids;
  for (const Event& e : seg.events) {
    const std::uint32_t v = find(e.v);
    if (!ids.empty() && (v == ids.back() || exact::compare(seg.last.back(), e.t) == 0)) {
      seg.last.back() = e.t;
      continue;
    }
    seg.first.push_back(e.t);
    seg.last.push_back(e.t);
    ids.push_back(v);
  }
  for (std::uint32_t v : ids) tag(v, seg.line);
  const std::size_t n = ids.size() - 1;
  seg.pieces.assign(n, {});
  for (std::size_t k = 0; k < n; ++k) {
    seg.pieces[k].v0 = ids[k];
    seg.pieces[k].v1 = ids[k + 1];
  }
  if (seg.patch != kNone)
    for (auto& pc : seg.pieces) pc.cover_left = true;
  auto mark = [&](Param lo, Param hi, auto&& f) {
    for (std::size_t k = 0; k < n; ++k)
      if (exact::compare(lo, seg.last[k]) <= 0 && exact::compare(seg.first[k + 1], hi) <= 0) f(seg.pieces[k]);
  };
  const i64 len2 = exact::dot(seg.a, seg.b, seg.b);
  auto project = [&](LP p) { return exact::make_param(exact::dot(seg.a, seg.b, p), len2); };
  auto overlap = [&](LP c, LP d, Param& lo, Param& hi) {
    Param pc = project(c), pd = project(d);
    if (exact::less(pd, pc)) std::swap(pc, pd);
    lo = exact::less(pc, Param{0, 1}) ? Param{0, 1} : pc;
    hi = exact::less(Param{1, 1}, pd) ? Param{1, 1} : pd;
    return exact::less(lo, hi);
  };
  for (std::uint32_t p : candidate_patches(seg)) {
    if (p == seg.patch) continue;
    const auto& poly = pv_[p];
    Param lo{0, 1}, hi{1, 1};
    bool empty = false;
    for (std::size_t k = 0; k < poly.size() && !empty; ++k) {
      const LP c = poly[k], d = poly[(k + 1) % poly.size()];
      const i64 fa = exact::orient(c, d, seg.a), fb = exact::orient(c, d, seg.b);
      if (fa == 0 && fb == 0) {
        // Along this patch edge: the patch covers the side of the segment it lies on.
        Param olo, ohi;
        if (overlap(c, d, olo, ohi)) {
          const bool same_dir = exact::dot(seg.a, seg.b, LP{seg.a.x + d.x - c.x, seg.a.y + d.y - c.y}) > 0;
          mark(olo, ohi, [&](Piece& pc) {
            if (same_dir) {
              pc.cover_left = true;
              if (seg.patch != kNone && p < seg.patch) pc.suppressed = true;  // the same seam, drawn by the older patch
            } else {
              pc.cover_right = true;
            }
          });
        }
        empty = true;
      } else if (fa <= 0 && fb <= 0) {
        empty = true;
      } else if (fa > 0 && fb <= 0) {
        const Param u = exact::make_param(fa, fa - fb);
        if (exact::less(u, hi)) hi = u;
      } else if (fa <= 0 && fb > 0) {
        const Param u = exact::make_param(-fa, fb - fa);
        if (exact::less(lo, u)) lo = u;
      }
    }
    if (!empty && exact::less(lo, hi))
      mark(lo, hi, [](Piece& pc) { pc.cover_left = pc.cover_right = true; });
  }
  if (seg.patch != kNone) {
    // Pieces along a terrain edge are that edge's business.
    for (std::uint32_t t : patch_tris_[seg.patch])
      for (std::uint32_t e : tri_edge_[t]) {
        const LP a = tv_[edge_v_[e][0]], b = tv_[edge_v_[e][1]];
        if (exact::orient(seg.a, seg.b, a) != 0 || exact::orient(seg.a, seg.b, b) != 0) continue;
        Param olo, ohi;
        if (overlap(a, b, olo, ohi)) mark(olo, ohi, [](Piece& pc) { pc.on_terrain = true; });
      }
  }
  // Seam flags: the ends of pieces with the patches on one side only.
  for (auto& pc : seg.pieces) {
    const bool seam = seg.patch != kNone ? (!pc.cover_right && !pc.suppressed && !pc.on_terrain) : (pc.cover_left != pc.cover_right);
    if (seam) vertices_[pc.v0].seam = vertices_[pc.v1].seam = true;
  }
}

// Splits a piece in the patches into parts no longer than the patch resolution; the new vertices
// lie on the piece (tagged with its line) and are shared by both sides.
void Stitcher::subdivide(std::uint32_t s, std::uint32_t k) {
  Piece& pc = segs_[s].pieces[k];
  if (pc.subdivided) return;
  pc.subdivided = true;
  const Vertex a = vertices_[pc.v0], b = vertices_[pc.v1];
  const double len = std::hypot(b.x - a.x, b.y - a.y);
  const auto n = static_cast<std::uint32_t>(std::min(1e6, std::ceil(len / h_ - 1e-9)));
  pc.sub_begin = static_cast<std::uint32_t>(subdiv_.size());
  const bool seam = segs_[s].patch != kNone ? true : (pc.cover_left != pc.cover_right);
  const bool terrain_edge = segs_[s].edge != kNone;
  const std::uint32_t line = segs_[s].line;
  for (std::uint32_t i = 1; i < n; ++i) {
    const double f = static_cast<double>(i) / n;
    const std::uint32_t v = new_vertex(a.x + f * (b.x - a.x), a.y + f * (b.y - a.y));
    Vertex& nv = vertices_[v];
    nv.seam = seam;
    if (terrain_edge) {
      nv.z = a.z + f * (b.z - a.z);
      nv.has_z = true;
    }
    tag(v, line);
    subdiv_.push_back(v);
  }
  segs_[s].pieces[k].sub_end = static_cast<std::uint32_t>(subdiv_.size());
}

}  // namespace furrow::tracks::detail

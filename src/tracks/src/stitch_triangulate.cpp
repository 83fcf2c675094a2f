// The stitcher, step 5: predicates, loops, ear clipping, flips and longest-edge refinement (stitcher.h lists the stitcher's translation units).

#include "stitcher.h"

namespace furrow::tracks::detail {

// --------------------------------------------------------------------------------------------
// predicates on vertices

bool Stitcher::share_line(std::uint32_t a, std::uint32_t b, std::uint32_t c) const {
  if (a >= tags_.size() || b >= tags_.size() || c >= tags_.size()) return false;
  const auto &ta = tags_[a], &tb = tags_[b], &tc = tags_[c];
  for (std::uint32_t l : ta)
    if (std::binary_search(tb.begin(), tb.end(), l) && std::binary_search(tc.begin(), tc.end(), l)) return true;
  return false;
}

int Stitcher::orient_v(std::uint32_t a, std::uint32_t b, std::uint32_t c) const {
  if (a == b || b == c || a == c) return 0;
  if (share_line(a, b, c)) return 0;
  const Vertex &p = vertices_[a], &q = vertices_[b], &r = vertices_[c];
  const int o = orient2d(p.x, p.y, q.x, q.y, r.x, r.y);
  // Within eps of a line counts as on it: a corner of 179.99 degrees (two patch edges that
  // nearly continue each other) is straight for ear clipping, so no cap thinner than the
  // precision the mesh is stored in is ever made.
  const double area2 = std::abs((q.x - p.x) * (r.y - p.y) - (q.y - p.y) * (r.x - p.x));
  const double l2 = std::max({(q.x - p.x) * (q.x - p.x) + (q.y - p.y) * (q.y - p.y), (r.x - q.x) * (r.x - q.x) + (r.y - q.y) * (r.y - q.y),
                              (p.x - r.x) * (p.x - r.x) + (p.y - r.y) * (p.y - r.y)});
  if (area2 * area2 < eps_ * eps_ * l2 * 0.25) return 0;
  return o;
}

bool Stitcher::well_shaped(std::uint32_t a, std::uint32_t b, std::uint32_t c) const {
  const Vertex &p = vertices_[a], &q = vertices_[b], &w = vertices_[c];
  const double area2 = (q.x - p.x) * (w.y - p.y) - (q.y - p.y) * (w.x - p.x);
  const double l = std::max({std::hypot(q.x - p.x, q.y - p.y), std::hypot(w.x - q.x, w.y - q.y), std::hypot(p.x - w.x, p.y - w.y)});
  if (!(area2 >= eps_ * l)) return false;
  const Point2 wp = world(p), wq = world(q), ww = world(w);
  return rounded_ccw(wp.x, wp.y, wq.x, wq.y, ww.x, ww.y, options_);
}

double Stitcher::plane_z(std::uint32_t t, double x, double y) const {
  const auto& tri = terrain_.triangles[t];
  const Vertex &a = vertices_[tri[0]], &b = vertices_[tri[1]], &c = vertices_[tri[2]];
  const double det = (b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x);
  const double l1 = ((x - a.x) * (c.y - a.y) - (y - a.y) * (c.x - a.x)) / det;
  const double l2 = ((b.x - a.x) * (y - a.y) - (b.y - a.y) * (x - a.x)) / det;
  return a.z + l1 * (b.z - a.z) + l2 * (c.z - a.z);
}

// --------------------------------------------------------------------------------------------
// loops and triangulation

void Stitcher::append_piece(std::uint32_t s, std::uint32_t k, bool forward, std::vector<std::pair<std::uint32_t, std::uint32_t>>& out) {
  const Piece& pc = segs_[s].pieces[k];
  std::vector<std::uint32_t> chain;
  chain.push_back(pc.v0);
  for (std::uint32_t i = pc.sub_begin; i < pc.sub_end; ++i) chain.push_back(subdiv_[i]);
  chain.push_back(pc.v1);
  if (!forward) std::reverse(chain.begin(), chain.end());
  for (std::size_t i = 0; i + 1 < chain.size(); ++i)
    if (chain[i] != chain[i + 1]) out.emplace_back(chain[i], chain[i + 1]);
}

namespace {

double loop_area(const std::vector<Vertex>& vs, const std::vector<std::uint32_t>& loop) {
  double a = 0;
  for (std::size_t i = 0; i < loop.size(); ++i) {
    const Vertex &p = vs[loop[i]], &q = vs[loop[(i + 1) % loop.size()]];
    a += p.x * q.y - q.x * p.y;
  }
  return a / 2;
}

}  // namespace

void Stitcher::triangulate_loops(const std::vector<std::pair<std::uint32_t, std::uint32_t>>& edges,
                                 std::vector<std::array<std::uint32_t, 3>>& out) {
  if (edges.empty()) return;
  // Trace loops. At a vertex with several ways out (two regions touching at a point), take the
  // one that turns furthest clockwise from the way back, which keeps each loop simple.
  std::unordered_map<std::uint32_t, std::vector<std::uint32_t>> out_of;  // vertex -> edge indices
  for (std::uint32_t i = 0; i < edges.size(); ++i) out_of[edges[i].first].push_back(i);
  std::vector<std::uint8_t> used(edges.size(), 0);
  std::vector<std::vector<std::uint32_t>> loops;
  for (std::uint32_t start = 0; start < edges.size(); ++start) {
    if (used[start]) continue;
    std::vector<std::uint32_t> loop;
    std::uint32_t e = start;
    while (!used[e]) {
      used[e] = 1;
      loop.push_back(edges[e].first);
      const std::uint32_t from = edges[e].first, at = edges[e].second;
      auto it = out_of.find(at);
      if (it == out_of.end()) break;
      std::uint32_t best = kNone;
      double best_angle = 10;
      const Vertex& pa = vertices_[at];
      const double bx = vertices_[from].x - pa.x, by = vertices_[from].y - pa.y;
      for (std::uint32_t c : it->second) {
        if (used[c]) continue;
        const Vertex& pn = vertices_[edges[c].second];
        const double nx = pn.x - pa.x, ny = pn.y - pa.y;
        // Clockwise angle from the way back to this way out, in (0, 2 pi].
        double ang = std::atan2(bx * ny - by * nx, bx * nx + by * ny);  // counter-clockwise from back
        ang = ang <= 0 ? -ang : 2 * std::numbers::pi - ang;
        if (it->second.size() == 1 || ang < best_angle) best_angle = ang, best = c;
      }
      if (best == kNone) break;
      e = best;
    }
    if (loop.size() >= 3) loops.push_back(std::move(loop));
  }
  // Outer loops (counter-clockwise) and holes (clockwise); each hole goes to the smallest outer
  // loop around it.
  std::vector<std::vector<std::uint32_t>> outer, holes;
  for (auto& l : loops) {
    const double a = loop_area(vertices_, l);
    if (a > 0) outer.push_back(std::move(l));
    else if (a < 0) holes.push_back(std::move(l));
  }
  std::vector<std::vector<std::size_t>> holes_of(outer.size());
  for (std::size_t h = 0; h < holes.size(); ++h) {
    std::size_t best = 0;
    double best_area = std::numeric_limits<double>::infinity();
    const Vertex& p = vertices_[holes[h][0]];
    for (std::size_t o = 0; o < outer.size(); ++o) {
      // Point in polygon by crossing number (the hole's vertex is not on the outer loop).
      bool in = false;
      const auto& l = outer[o];
      for (std::size_t i = 0, j = l.size() - 1; i < l.size(); j = i++) {
        const Vertex &a = vertices_[l[i]], &b = vertices_[l[j]];
        if ((a.y > p.y) != (b.y > p.y) && p.x < (b.x - a.x) * (p.y - a.y) / (b.y - a.y) + a.x) in = !in;
      }
      const double area = loop_area(vertices_, l);
      if ((in || outer.size() == 1) && area < best_area) best = o, best_area = area;
    }
    if (!outer.empty()) holes_of[best].push_back(h);
  }
  for (std::size_t o = 0; o < outer.size(); ++o) {
    std::vector<std::uint32_t> poly = outer[o];
    // Bridge each hole, rightmost first, to a vertex of the polygon it can see.
    std::vector<std::size_t> order = holes_of[o];
    auto max_x = [&](std::size_t h) {
      double m = -std::numeric_limits<double>::infinity();
      for (std::uint32_t v : holes[h]) m = std::max(m, vertices_[v].x);
      return m;
    };
    std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return max_x(a) > max_x(b); });
    for (std::size_t h : order) {
      const auto& hole = holes[h];
      std::size_t mi = 0;
      for (std::size_t i = 1; i < hole.size(); ++i)
        if (vertices_[hole[i]].x > vertices_[hole[mi]].x ||
            (vertices_[hole[i]].x == vertices_[hole[mi]].x && vertices_[hole[i]].y > vertices_[hole[mi]].y))
          mi = i;
      const std::uint32_t m = hole[mi];
      auto in_cone = [&](std::uint32_t prev, std::uint32_t at, std::uint32_t next, std::uint32_t to) {
        if (orient_v(prev, at, next) >= 0) return orient_v(prev, at, to) > 0 && orient_v(at, next, to) > 0;
        return orient_v(prev, at, to) > 0 || orient_v(at, next, to) > 0;
      };
      auto blocked = [&](std::uint32_t a, std::uint32_t b) {
        auto hits = [&](const std::vector<std::uint32_t>& l) {
          for (std::size_t i = 0; i < l.size(); ++i) {
            const std::uint32_t c = l[i], d = l[(i + 1) % l.size()];
            if (c == a || c == b || d == a || d == b) continue;
            const int o1 = orient_v(a, b, c), o2 = orient_v(a, b, d), o3 = orient_v(c, d, a), o4 = orient_v(c, d, b);
            if (o1 * o2 <= 0 && o3 * o4 <= 0 && !(o1 == 0 && o2 == 0 && o3 == 0 && o4 == 0)) return true;
            if (o1 == 0 && o2 == 0) {  // collinear: blocked if they overlap
              const Vertex &pa = vertices_[a], &pb = vertices_[b], &pc = vertices_[c], &pd = vertices_[d];
              const double dx = pb.x - pa.x, dy = pb.y - pa.y;
              const double tc = (pc.x - pa.x) * dx + (pc.y - pa.y) * dy, td = (pd.x - pa.x) * dx + (pd.y - pa.y) * dy, tb = dx * dx + dy * dy;
              if (std::max(tc, td) > 0 && std::min(tc, td) < tb) return true;
            }
          }
          return false;
        };
        if (hits(poly)) return true;
        for (std::size_t other : holes_of[o])
          if (hits(holes[other])) return true;
        return false;
      };
      std::vector<std::size_t> cand(poly.size());
      std::iota(cand.begin(), cand.end(), std::size_t{0});
      const Vertex& pm = vertices_[m];
      std::sort(cand.begin(), cand.end(), [&](std::size_t a, std::size_t b) {
        const Vertex &va = vertices_[poly[a]], &vb = vertices_[poly[b]];
        return std::hypot(va.x - pm.x, va.y - pm.y) < std::hypot(vb.x - pm.x, vb.y - pm.y);
      });
      std::size_t pick = kNone;
      for (std::size_t c : cand) {
        const std::uint32_t v = poly[c];
        if (v == m) {  // the hole touches the outer loop here: join at the shared vertex
          pick = c;
          break;
        }
        const std::uint32_t vp = poly[(c + poly.size() - 1) % poly.size()], vn = poly[(c + 1) % poly.size()];
        const std::uint32_t hp = hole[(mi + hole.size() - 1) % hole.size()], hn = hole[(mi + 1) % hole.size()];
        if (!in_cone(vp, v, vn, m) || !in_cone(hp, m, hn, v)) continue;
        if (blocked(v, m)) continue;
        pick = c;
        break;
      }
      if (pick == kNone) pick = cand.front();  // no visible vertex (rounding): the check will say so
      std::vector<std::uint32_t> merged(poly.begin(), poly.begin() + static_cast<std::ptrdiff_t>(pick) + 1);
      if (poly[pick] != m) {
        for (std::size_t i = 0; i <= hole.size(); ++i) merged.push_back(hole[(mi + i) % hole.size()]);
        merged.push_back(poly[pick]);
      } else {
        for (std::size_t i = 1; i <= hole.size(); ++i) merged.push_back(hole[(mi + i) % hole.size()]);
      }
      merged.insert(merged.end(), poly.begin() + static_cast<std::ptrdiff_t>(pick) + 1, poly.end());
      poly = std::move(merged);
    }
    // Ear clipping. An ear is a strictly convex corner whose triangle holds no other vertex, not
    // even on its border; corners on a straight run (combinatorially collinear) never are.
    std::vector<std::uint32_t> prv(poly.size()), nxt(poly.size());
    for (std::size_t i = 0; i < poly.size(); ++i) {
      prv[i] = static_cast<std::uint32_t>((i + poly.size() - 1) % poly.size());
      nxt[i] = static_cast<std::uint32_t>((i + 1) % poly.size());
    }
    std::size_t left = poly.size();
    std::uint32_t i = 0;
    std::size_t misses = 0;
    // 0: well-shaped ears only; 1: any ear; 2: any ear by the rounded geometry alone (points merged
    // within eps sit slightly off the lines they are counted on); 3: any convex corner.
    int mode = 0;
    auto orient_m = [&](std::uint32_t p, std::uint32_t q, std::uint32_t r) {
      if (mode < 2) return orient_v(p, q, r);
      if (p == q || q == r || p == r) return 0;
      return orient2d(vertices_[p].x, vertices_[p].y, vertices_[q].x, vertices_[q].y, vertices_[r].x, vertices_[r].y);
    };
    while (left > 3) {
      const std::uint32_t a = poly[prv[i]], b = poly[i], c = poly[nxt[i]];
      bool ear = orient_m(a, b, c) > 0;
      if (ear && mode < 3) {
        for (std::uint32_t j = nxt[nxt[i]]; j != prv[i]; j = nxt[j]) {
          const std::uint32_t w = poly[j];
          if (w == a || w == b || w == c) continue;
          if (orient_m(a, b, w) >= 0 && orient_m(b, c, w) >= 0 && orient_m(c, a, w) >= 0) {
            ear = false;
            break;
          }
        }
      }
      if (ear && mode == 0 && !well_shaped(a, b, c)) ear = false;
      // By the geometry alone, still no sliver along a run the lines call straight.
      if (ear && mode == 2 && share_line(a, b, c) && !well_shaped(a, b, c)) ear = false;
      if (ear) {
        out.push_back({a, b, c});
        nxt[prv[i]] = nxt[i];
        prv[nxt[i]] = prv[i];
        i = prv[i];
        --left;
        misses = 0;
        mode = 0;
        continue;
      }
      i = nxt[i];
      if (++misses > left) {
        misses = 0;
        if (++mode > 3) {  // nothing convex left: the check will refuse the mesh
          ++stats_.triangulation_failures;
          break;
        }
      }
    }
    if (left == 3) {
      const std::uint32_t a = poly[prv[i]], b = poly[i], c = poly[nxt[i]];
      const int geometric = orient2d(vertices_[a].x, vertices_[a].y, vertices_[b].x, vertices_[b].y, vertices_[c].x, vertices_[c].y);
      if (geometric > 0) out.push_back({a, b, c});
      else if (geometric < 0) ++stats_.triangulation_failures;
    }
  }
}

// Longest-edge bisection (Rivara) of the patch region until no edge is longer than h. The border
// edges are already short enough, so only interior edges split and the seam is untouched.
void Stitcher::refine(std::vector<std::array<std::uint32_t, 3>>& tris) {
  EdgeMap adj(tris.size() * 3);
  auto len2 = [&](std::uint32_t a, std::uint32_t b) {
    const Vertex &p = vertices_[a], &q = vertices_[b];
    return (p.x - q.x) * (p.x - q.x) + (p.y - q.y) * (p.y - q.y);
  };
  auto add = [&](std::uint32_t t) {
    for (int k = 0; k < 3; ++k) {
      auto [it, fresh] = adj.try_emplace(pair_key(tris[t][static_cast<std::size_t>(k)], tris[t][static_cast<std::size_t>((k + 1) % 3)]));
      (it->second[0] == kNone ? it->second[0] : it->second[1]) = t;
    }
  };
  auto drop = [&](std::uint32_t t, std::uint32_t a, std::uint32_t b) {
    auto* it = adj.find(pair_key(a, b));
    if (it == nullptr) return;
    if (it->second[0] == t) it->second[0] = it->second[1], it->second[1] = kNone;
    else if (it->second[1] == t) it->second[1] = kNone;
    if (it->second[0] == kNone) adj.erase(it);
  };
  // The longest edge of a triangle: index k of edge (k, k+1), ties broken by vertex ids.
  auto longest = [&](std::uint32_t t) {
    int best = 0;
    double bl = -1;
    std::uint64_t bk = 0;
    for (int k = 0; k < 3; ++k) {
      const std::uint32_t a = tris[t][static_cast<std::size_t>(k)], b = tris[t][static_cast<std::size_t>((k + 1) % 3)];
      const double l = len2(a, b);
      const std::uint64_t key = pair_key(a, b);
      if (l > bl || (l == bl && key > bk)) best = k, bl = l, bk = key;
    }
    return std::pair<int, double>{best, bl};
  };
  for (std::uint32_t t = 0; t < tris.size(); ++t) add(t);
  // Lawson flips toward the Delaunay triangulation of the region (interior edges only; the
  // border is the seam and the cut terrain edges): the fans ear clipping leaves would otherwise
  // bisect into many more triangles than the resolution needs.
  // Lawson's flips end: an edge flipped away never comes back (each flip lowers the lifted
  // surface), so n vertices take at most n(n-1)/2 flips, each queueing 4 edges. The fan that ear
  // clipping leaves along a finely split border needs O(n^2) of them (a 0.5 m cell's triangle at
  // 0.01 m: 170 border vertices, 14 k flips); a budget of 20 per edge stopped them early, and the
  // needles left bisected into ten times the triangles the resolution needs (8 GB at 0.005 m).
  auto full_budget = [&](std::size_t queued) {
    std::vector<std::uint32_t> ids;
    ids.reserve(tris.size() * 3);
    for (const auto& t : tris) ids.insert(ids.end(), t.begin(), t.end());
    std::sort(ids.begin(), ids.end());
    const auto n = static_cast<std::size_t>(std::unique(ids.begin(), ids.end()) - ids.begin());
    return queued + 2 * n * n + 100;
  };
  // No flip makes an edge longer than longest (squared): the last pass keeps the resolution.
  auto delaunay = [&](std::vector<std::uint64_t> work, std::size_t budget, double longest2) {
    while (!work.empty() && budget-- > 0) {
      const std::uint64_t key = work.back();
      work.pop_back();
      auto* it = adj.find(key);
      if (it == nullptr || it->second[1] == kNone) continue;
      const std::uint32_t t1 = it->second[0], t2 = it->second[1];
      const auto u = static_cast<std::uint32_t>(key >> 32), w = static_cast<std::uint32_t>(key & 0xFFFFFFFFu);
      // Orient so that t1 holds a -> b.
      std::uint32_t a = u, b = w, c = kNone, d = kNone;
      int k1 = 0;
      while (!(tris[t1][static_cast<std::size_t>(k1)] == a && tris[t1][static_cast<std::size_t>((k1 + 1) % 3)] == b) &&
             !(tris[t1][static_cast<std::size_t>(k1)] == b && tris[t1][static_cast<std::size_t>((k1 + 1) % 3)] == a))
        ++k1;
      a = tris[t1][static_cast<std::size_t>(k1)];
      b = tris[t1][static_cast<std::size_t>((k1 + 1) % 3)];
      c = tris[t1][static_cast<std::size_t>((k1 + 2) % 3)];
      for (std::uint32_t v : tris[t2])
        if (v != a && v != b) d = v;
      const Vertex &pa = vertices_[a], &pb = vertices_[b], &pc = vertices_[c], &pd = vertices_[d];
      // d inside the circumcircle of (a, b, c)?
      const double adx = pa.x - pd.x, ady = pa.y - pd.y, bdx = pb.x - pd.x, bdy = pb.y - pd.y, cdx = pc.x - pd.x, cdy = pc.y - pd.y;
      const double det = (adx * adx + ady * ady) * (bdx * cdy - cdx * bdy) - (bdx * bdx + bdy * bdy) * (adx * cdy - cdx * ady) +
                         (cdx * cdx + cdy * cdy) * (adx * bdy - bdx * ady);
      const double scale = (adx * adx + ady * ady + bdx * bdx + bdy * bdy + cdx * cdx + cdy * cdy);
      if (!(det > 1e-12 * scale * scale)) continue;
      if (orient_v(a, d, c) <= 0 || orient_v(d, b, c) <= 0 || !well_shaped(a, d, c) || !well_shaped(d, b, c) || len2(c, d) > longest2) continue;
      for (std::uint32_t tt : {t1, t2}) {
        const auto tri = tris[tt];
        drop(tt, tri[0], tri[1]);
        drop(tt, tri[1], tri[2]);
        drop(tt, tri[2], tri[0]);
      }
      tris[t1] = {a, d, c};
      tris[t2] = {d, b, c};
      add(t1);
      add(t2);
      for (std::uint64_t e : {pair_key(a, d), pair_key(d, b), pair_key(b, c), pair_key(c, a)}) work.push_back(e);
    }
  };
  auto all_edges = [&] {
    std::vector<std::uint64_t> e;
    e.reserve(adj.size());
    adj.for_each([&e](const EdgeMap::Entry& en) {
      if (en.second[1] != kNone) e.push_back(en.first);
    });
    std::sort(e.begin(), e.end());  // deterministic order
    return e;
  };
  {
    auto e = all_edges();
    const std::size_t b = full_budget(e.size());
    delaunay(std::move(e), b, std::numeric_limits<double>::infinity());
  }
  const double h2 = h_ * h_ * (1 + 1e-9);
  bool any_long = false;
  for (std::uint32_t t = 0; t < tris.size() && !any_long; ++t) any_long = longest(t).second > h2;
  // Points of a triangular lattice of spacing h inside the region, at least h/2 from its border,
  // each inserted by splitting the triangle that holds it in three and flipping back to Delaunay.
  // The border's points alone triangulate into needles as long as the region is wide, and
  // bisection keeps a mesh's smallest angle (halved at worst): from needles it made 5 times the
  // triangles of a well-shaped mesh at the same longest edge.
  if (any_long) {
    std::vector<std::array<std::uint32_t, 2>> border;
    double x0 = 1e300, y0 = 1e300, x1 = -1e300, y1 = -1e300;
    adj.for_each([&](const EdgeMap::Entry& en) {
      if (en.second[1] != kNone) return;
      const auto a = static_cast<std::uint32_t>(en.first >> 32), b = static_cast<std::uint32_t>(en.first & 0xFFFFFFFFu);
      border.push_back({a, b});
      for (std::uint32_t v : {a, b}) {
        x0 = std::min(x0, vertices_[v].x), x1 = std::max(x1, vertices_[v].x);
        y0 = std::min(y0, vertices_[v].y), y1 = std::max(y1, vertices_[v].y);
      }
    });
    const double s = 0.98 * h_, row = s * std::sqrt(3.0) / 2, clear2 = 0.25 * s * s;
    auto side = [&](std::uint32_t a, std::uint32_t b, double x, double y) {
      const Vertex &p = vertices_[a], &q = vertices_[b];
      return (q.x - p.x) * (y - p.y) - (q.y - p.y) * (x - p.x);
    };
    std::vector<std::array<std::uint32_t, 2>> near_row;  // the border edges within reach of the row
    auto near_border = [&](double x, double y) {
      for (const auto& e : near_row) {
        const Vertex &p = vertices_[e[0]], &q = vertices_[e[1]];
        const double dx = q.x - p.x, dy = q.y - p.y, l2 = dx * dx + dy * dy;
        const double u = l2 > 0 ? std::clamp(((x - p.x) * dx + (y - p.y) * dy) / l2, 0.0, 1.0) : 0.0;
        const double ex = p.x + u * dx - x, ey = p.y + u * dy - y;
        if (ex * ex + ey * ey < clear2) return true;
      }
      return false;
    };
    // The triangle holding (x, y): a walk from the last one (a Delaunay triangulation's walk ends),
    // all of them where it leaves a region that is not convex.
    auto holds = [&](std::uint32_t t, double x, double y) {
      return side(tris[t][0], tris[t][1], x, y) > 0 && side(tris[t][1], tris[t][2], x, y) > 0 && side(tris[t][2], tris[t][0], x, y) > 0;
    };
    std::uint32_t at = 0;
    auto locate = [&](double x, double y) -> std::uint32_t {
      std::uint32_t cur = at;
      for (std::size_t step = 0; step < 64 + tris.size(); ++step) {
        int out = -1;
        for (std::size_t i = 0; i < 3 && out < 0; ++i) {
          const int k = static_cast<int>((i + step) % 3);  // not always the first edge: such a walk can cycle
          if (side(tris[cur][static_cast<std::size_t>(k)], tris[cur][static_cast<std::size_t>((k + 1) % 3)], x, y) <= 0) out = k;
        }
        if (out < 0) return cur;
        const EdgeMap::Entry* en =
            adj.find(pair_key(tris[cur][static_cast<std::size_t>(out)], tris[cur][static_cast<std::size_t>((out + 1) % 3)]));
        const std::uint32_t nb = en == nullptr ? kNone : en->second[0] == cur ? en->second[1] : en->second[0];
        if (nb == kNone) break;
        cur = nb;
      }
      for (std::uint32_t t = 0; t < tris.size(); ++t)
        if (holds(t, x, y)) return t;
      return kNone;
    };
    const auto rows = static_cast<long>(std::floor((y1 - y0) / row));
    std::vector<double> cuts;
    for (long j = 1; j <= rows; ++j) {
      const double y = y0 + static_cast<double>(j) * row, off = (j % 2) ? 0.5 * s : 0.0;
      // The row's runs inside the region: between pairs of its crossings with the border.
      cuts.clear();
      near_row.clear();
      const double reach = 0.5 * s;  // sqrt(clear2)
      for (const auto& e : border) {
        const Vertex &p = vertices_[e[0]], &q = vertices_[e[1]];
        if ((p.y > y) != (q.y > y)) cuts.push_back(p.x + (y - p.y) * (q.x - p.x) / (q.y - p.y));
        if (std::min(p.y, q.y) - reach <= y && y <= std::max(p.y, q.y) + reach) near_row.push_back(e);
      }
      std::sort(cuts.begin(), cuts.end());
      for (std::size_t r = 0; r + 1 < cuts.size(); r += 2) {
      for (double x = x0 + off + s * std::ceil((cuts[r] + 0.5 * s - x0 - off) / s); x < cuts[r + 1] - 0.5 * s; x += s) {
        if (near_border(x, y)) continue;
        const std::uint32_t t = locate(x, y);
        if (t == kNone) continue;  // outside the region
        const auto [a, b, c] = tris[t];
        const std::uint32_t m = new_vertex(x, y);
        if (!well_shaped(a, b, m) || !well_shaped(b, c, m) || !well_shaped(c, a, m)) {
          vertices_.pop_back();
          parent_.pop_back();
          continue;
        }
        drop(t, a, b);
        drop(t, b, c);
        drop(t, c, a);
        tris[t] = {a, b, m};
        tris.push_back({b, c, m});
        tris.push_back({c, a, m});
        for (std::uint32_t u : {t, static_cast<std::uint32_t>(tris.size() - 2), static_cast<std::uint32_t>(tris.size() - 1)}) add(u);
        at = t;
        delaunay({pair_key(a, b), pair_key(b, c), pair_key(c, a)}, 4 * tris.size() + 100, std::numeric_limits<double>::infinity());
      }
      }
    }
  }
  for (std::uint32_t t = 0; t < tris.size(); ++t) {
    // Needles that no flip could mend bisect without end: stop at the cap (run() refuses the stitch).
    if (stats_.patch_triangles + tris.size() > triangle_cap_) {
      grew_past_cap_ = true;
      return;
    }
    for (int guard = 0; guard < 100000 && longest(t).second > h2; ++guard) {
      // Walk the longest-edge propagation path to a terminal edge, then split it.
      std::uint32_t cur = t;
      for (int step = 0; step < 1000; ++step) {
        const int k = longest(cur).first;
        const std::uint32_t a = tris[cur][static_cast<std::size_t>(k)], b = tris[cur][static_cast<std::size_t>((k + 1) % 3)];
        const EdgeMap::Entry* entry = adj.find(pair_key(a, b));
        if (entry == nullptr) break;  // cannot happen: every edge of a triangle is in the map
        const auto owners = entry->second;
        const std::uint32_t nb = owners[0] == cur ? owners[1] : owners[0];
        bool terminal = nb == kNone;
        if (!terminal) {
          const int kn = longest(nb).first;
          const std::uint32_t na = tris[nb][static_cast<std::size_t>(kn)], nbb = tris[nb][static_cast<std::size_t>((kn + 1) % 3)];
          terminal = pair_key(na, nbb) == pair_key(a, b);
        }
        if (!terminal) {
          cur = nb;
          continue;
        }
        // Split edge (a, b) in cur and nb.
        const Vertex &pa = vertices_[a], &pb = vertices_[b];
        const std::uint32_t m = new_vertex(0.5 * (pa.x + pb.x), 0.5 * (pa.y + pb.y));
        for (std::uint32_t tt : {cur, nb}) {
          if (tt == kNone) continue;
          auto tri = tris[tt];
          int k2 = 0;
          while (!((tri[static_cast<std::size_t>(k2)] == a && tri[static_cast<std::size_t>((k2 + 1) % 3)] == b) ||
                   (tri[static_cast<std::size_t>(k2)] == b && tri[static_cast<std::size_t>((k2 + 1) % 3)] == a)))
            ++k2;
          const std::uint32_t u = tri[static_cast<std::size_t>(k2)], w = tri[static_cast<std::size_t>((k2 + 1) % 3)],
                              c = tri[static_cast<std::size_t>((k2 + 2) % 3)];
          drop(tt, u, w);
          drop(tt, w, c);
          drop(tt, c, u);
          tris[tt] = {u, m, c};
          tris.push_back({m, w, c});
          add(tt);
          add(static_cast<std::uint32_t>(tris.size() - 1));
        }
        break;
      }
    }
  }
  auto e = all_edges();
  const std::size_t b = full_budget(e.size());
  delaunay(std::move(e), b, h2);
}

}  // namespace furrow::tracks::detail

#include "furrow/tracks/track_tile.h"

#include <zlib.h>
#include <zstd.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <mutex>
#include <optional>
#include <cstdio>
#include <cstring>
#include <limits>
#include <iterator>
#include <numbers>
#include <tuple>
#include <unordered_map>
#include <unordered_set>

#include "furrow/terrain_db/envelope.h"
#include "furrow/tracks/mesh_check.h"
#include "furrow/tracks/patch.h"
#include "cover.h"
#include "track_format.h"

namespace furrow::tracks {
namespace {

using format::kGrid;
using format::kNoGrid;
using format::kZ;
using format::q;

double smooth_rim(double o, double f) { return std::sin(std::numbers::pi * std::clamp(o / f, 0.0, 1.0)); }

// The grid's two triangles per cell (grid_mesh's order): 2 * cell + 0 is (a, b, c), + 1 is (a, c, d).
std::array<std::uint32_t, 3> grid_triangle(std::uint32_t t, std::uint32_t n) {
  const std::uint32_t cell = t / 2, row = cell / (n - 1), col = cell % (n - 1);
  const std::uint32_t a = row * n + col, b = a + 1, c = a + n + 1, d = a + n;
  return t % 2 == 0 ? std::array<std::uint32_t, 3>{a, b, c} : std::array<std::uint32_t, 3>{a, c, d};
}

// Some of a tile's grid cells as a mesh of their own.
struct TerrainPart {
  TriMesh mesh;
  std::vector<std::uint32_t> grid_vertex, grid_triangle;  // per part vertex and triangle: its id in the grid
  std::vector<std::uint32_t> vertex_of;                   // per grid vertex: its id in the part, or kNoGrid
};
// The grid's triangles in the marked cells, but those `skip` marks, and the cells' vertices, at
// grid_mesh's positions and in its order.
TerrainPart grid_cells(std::span<const float> heights, std::uint32_t cells, double spacing, double ox, double oy, const std::vector<std::uint8_t>& marked,
                       const std::vector<std::uint8_t>* skip = nullptr) {
  const std::uint32_t n = cells + 1;
  TerrainPart part;
  part.vertex_of.assign(std::size_t{n} * n, kNoGrid);
  for (std::uint32_t c = 0; c < marked.size(); ++c)
    if (marked[c])
      for (std::uint32_t t : {2 * c, 2 * c + 1})
        for (std::uint32_t v : grid_triangle(t, n)) part.vertex_of[v] = 0;
  for (std::size_t g = 0; g < part.vertex_of.size(); ++g) {
    if (part.vertex_of[g] == kNoGrid) continue;
    part.vertex_of[g] = static_cast<std::uint32_t>(part.grid_vertex.size());
    part.grid_vertex.push_back(static_cast<std::uint32_t>(g));
    const auto i = static_cast<std::uint32_t>(g % n), j = static_cast<std::uint32_t>(g / n);
    part.mesh.vertices.push_back({ox + i * spacing, oy + j * spacing, static_cast<double>(heights[g])});
  }
  for (std::uint32_t c = 0; c < marked.size(); ++c)
    if (marked[c])
      for (std::uint32_t t : {2 * c, 2 * c + 1}) {
        if (skip && (*skip)[t]) continue;
        std::array<std::uint32_t, 3> tri = grid_triangle(t, n);
        for (std::uint32_t& v : tri) v = part.vertex_of[v];
        part.mesh.triangles.push_back(tri);
        part.grid_triangle.push_back(t);
      }
  return part;
}
// The part of a tile's grid that a stitch needs: the cells that the patches' bounding boxes
// reach and two cells around them (a margin: the stitch reads the cut triangles and those across
// their edges), or every cell (whole). In the grid's order, vertices and triangles alike, so that
// with the whole grid's box as the stitch's frame it stitches as the whole grid does. A truck's
// trail across a 256-cell tile is a band of a few cells: the stitch's arrays shrink with it.
TerrainPart terrain_part(std::span<const float> heights, std::uint32_t cells, double spacing, double ox, double oy, const std::vector<Patch>& cut,
                         bool whole) {
  std::vector<std::uint8_t> use(std::size_t{cells} * cells, whole ? 1 : 0);
  if (!whole) {
    constexpr std::int64_t kRing = 2;
    const auto cell_of = [&](double v, double o) { return static_cast<std::int64_t>(std::floor((v - o) / spacing)); };
    for (const Patch& p : cut) {
      double x0 = 1e300, y0 = 1e300, x1 = -1e300, y1 = -1e300;
      for (const Point2& c : p.polygon) x0 = std::min(x0, c.x), y0 = std::min(y0, c.y), x1 = std::max(x1, c.x), y1 = std::max(y1, c.y);
      const std::int64_t last = static_cast<std::int64_t>(cells) - 1;
      const std::int64_t i0 = std::clamp<std::int64_t>(cell_of(x0, ox) - kRing, 0, last), i1 = std::clamp<std::int64_t>(cell_of(x1, ox) + kRing, 0, last);
      const std::int64_t j0 = std::clamp<std::int64_t>(cell_of(y0, oy) - kRing, 0, last), j1 = std::clamp<std::int64_t>(cell_of(y1, oy) + kRing, 0, last);
      for (std::int64_t j = j0; j <= j1; ++j)
        std::fill_n(use.begin() + j * cells + i0, i1 - i0 + 1, std::uint8_t{1});
    }
  }
  return grid_cells(heights, cells, spacing, ox, oy, use);
}

}  // namespace

Result<TrackTile> stitch_tile(std::span<const float> heights, const TerrainPart& part, double ox, double oy,
                              const std::vector<TrackPatch>& patches, const std::vector<PatchField>& fields, const std::vector<Patch>& cut,
                              const StitchOptions& opt, TrackTile tile, std::vector<Point2>* failures, std::vector<std::uint8_t>* blob_out);
namespace {
// Patches build_track_tile may drop from one tile where near-degenerate overlaps defeat rounding:
// 16, and one more for every 16 patches the tile stitches.
std::size_t max_dropped_patches(std::size_t patches) { return 16 + patches / 16; }
// Stitching rounds that drop patches (each stitches the tile up to three times): 16.
constexpr std::uint32_t kMaxDropRounds = 16;
// A dropped patch that changes the surface by no more than this is covered by another pass.
constexpr double kDropCovered_m = 2e-3;
// canonical: the blob must be byte for byte what encode_track_tile makes of the tile (db verify);
// otherwise its version, layer header and payload (a blob encode_track_tile just made, whose
// compression is its own).
Status check_decoded(const TrackTile* t, std::span<const std::uint8_t> blob, std::span<const float> heights,
                     std::vector<Point2>* failures = nullptr, bool refined = false, bool canonical = true);
}  // namespace

namespace {

// The v3 section for a rim fraction rf: make_cross_section (the tested model) for a tire of unit
// width, once with a unit rut and no rims and once with unit rims and no rut. The section is
// linear in both, and its shape depends only on (nu, aspect, rf), all stored quantised: so a
// tile's fields cost one Froehlich integration per distinct shape, not per patch.
struct UnitSections {
  CrossSection rut, rim;
};
UnitSections unit_sections(double nu, double aspect, double rf) {
  static std::mutex mu;
  static std::map<std::array<std::int64_t, 3>, UnitSections> cache;
  const std::array<std::int64_t, 3> key{q(nu, 0.1), q(aspect, 1e-3), q(rf, 1.0 / 255)};
  {
    std::lock_guard lock(mu);
    if (auto it = cache.find(key); it != cache.end()) return it->second;
  }
  // The shape from the key's values (what the blob stores), never the caller's unrounded ones:
  // the same stored patch gives the same field in every process, whatever came first.
  terra::SoilParams soil;
  soil.nu = static_cast<double>(key[0]) * 0.1;
  terra::Contact contact;
  contact.half_length_m = static_cast<double>(key[1]) * 1e-3;  // for a tire of unit width
  const double f = std::clamp(static_cast<double>(key[2]) / 255, 0.02, 0.45);
  terra::RimResult rim;
  rim.rim_width_m = f / (1 - 2 * f);
  rim.rim_height_m = 0;
  UnitSections u;
  u.rut = make_cross_section(soil, contact, 1.0, 1.0, rim);
  rim.rim_height_m = 1;
  u.rim = make_cross_section(soil, contact, 1.0, 0.0, rim);
  std::lock_guard lock(mu);
  if (cache.size() > 4096) cache.clear();  // bounded; entries are cheap to make again
  return cache.emplace(key, std::move(u)).first->second;
}

// v1 and v2: a sin^0.7 rut between sine rims, as those tiles were laid.
void legacy_section(const TrackPatch& p, double rf, CrossSection& section) {
  auto push = [&section](double o, double d) {
    section.offset_m.push_back(o);
    section.displacement_m.push_back(d);
  };
  constexpr int kRim = 6, kRut = 12;
  for (int k = 0; k < kRim; ++k) push(rf * k / kRim, p.rim_height_m * smooth_rim(rf * k / kRim, rf));
  for (int k = 0; k <= kRut; ++k) {
    const double t = static_cast<double>(k) / kRut;
    push(rf + (1 - 2 * rf) * t, -p.depth_m * std::pow(std::sin(std::numbers::pi * t), 0.7));
  }
  for (int k = 1; k <= kRim; ++k) push(1 - rf + rf * k / kRim, p.rim_height_m * smooth_rim(rf - rf * k / kRim, rf));
}

}  // namespace

PatchField track_field(const TrackPatch& p) {
  PatchField f;
  f.quad = p.quad;
  f.options.taper_back = p.taper_back;
  f.options.taper_front = p.taper_front;
  f.options.distance_along_m = p.distance_along_m;
  const double rf = std::clamp(p.rim_fraction, 0.02, 0.45);
  if (p.froehlich_nu > 0) {
    const UnitSections u = unit_sections(p.froehlich_nu, p.contact_aspect, rf);
    f.section.offset_m = u.rut.offset_m;
    f.section.displacement_m.resize(u.rut.displacement_m.size());
    for (std::size_t k = 0; k < u.rut.displacement_m.size(); ++k)
      f.section.displacement_m[k] = p.depth_m * u.rut.displacement_m[k] + p.rim_height_m * u.rim.displacement_m[k];
  } else {
    legacy_section(p, rf, f.section);
  }
  f.section.displacement_m.front() = f.section.displacement_m.back() = 0;
  if (p.groove_m > 0) f.tread = Tread::chevron(p.groove_m);
  return f;
}

std::vector<TreadPoint> tread_points(const TrackTile& t, const TriMesh& mesh) {
  if (std::none_of(t.patches.begin(), t.patches.end(), [](const TrackPatch& p) { return p.groove_m > 0; })) return {};
  std::vector<PatchField> fields;  // every patch's: a deeper pass without a tread hides one below it
  for (const TrackPatch& p : t.patches) fields.push_back(track_field(p));
  // Buckets of 2 m over the tile: the patches whose quad's box meets each.
  constexpr double kBucket_m = 2.0;
  const double size = t.cells * t.spacing_m;
  const auto per_side = static_cast<std::uint32_t>(std::clamp(std::ceil(size / kBucket_m), 1.0, 4096.0));
  const double bucket = size / per_side;
  auto index = [&](double v) { return static_cast<std::uint32_t>(std::clamp(std::floor(v / bucket), 0.0, per_side - 1.0)); };
  std::vector<std::vector<std::uint32_t>> buckets(std::size_t{per_side} * per_side);
  for (std::size_t k = 0; k < fields.size(); ++k) {
    double x0 = 1e300, x1 = -1e300, y0 = 1e300, y1 = -1e300;
    for (const Point2& c : fields[k].quad.corners) x0 = std::min(x0, c.x), x1 = std::max(x1, c.x), y0 = std::min(y0, c.y), y1 = std::max(y1, c.y);
    if (!(x1 >= t.origin_x && x0 <= t.origin_x + size && y1 >= t.origin_y && y0 <= t.origin_y + size)) continue;
    for (std::uint32_t j = index(y0 - t.origin_y); j <= index(y1 - t.origin_y); ++j)
      for (std::uint32_t i = index(x0 - t.origin_x); i <= index(x1 - t.origin_x); ++i) buckets[std::size_t{j} * per_side + i].push_back(static_cast<std::uint32_t>(k));
  }
  std::vector<TreadPoint> out(mesh.vertices.size());
  for (std::size_t v = 0; v < mesh.vertices.size(); ++v) {
    const Point2 p{mesh.vertices[v].x, mesh.vertices[v].y};
    if (!(std::isfinite(p.x) && std::isfinite(p.y))) continue;
    // The deepest cut's tread; where none cuts (the rims), the coordinates of a patch there
    // (weight 0), so that they interpolate smoothly up to the floor.
    double deepest = 0;
    bool found = false;
    for (std::uint32_t k : buckets[std::size_t{index(p.y - t.origin_y)} * per_side + index(p.x - t.origin_x)]) {
      double u = 0, w = 0;  // the quad's coordinates, once for both
      if (!quad_uv(fields[k].quad, p, u, w)) continue;
      const double d = fields[k].at_uv(u, w);
      TreadPoint tp;
      if ((d < deepest || !found) && fields[k].tread_at_uv(u, w, tp)) {
        if (d < deepest) deepest = d;
        if (!(d < 0)) tp.weight = tp.depth_m = 0;
        out[v] = tp, found = true;
      }
    }
  }
  return out;
}

std::vector<TrackPatch> all_patches(const TrackTile& tile) {
  std::vector<TrackPatch> all = tile.patches;
  all.insert(all.end(), tile.set_aside.begin(), tile.set_aside.end());
  std::sort(all.begin(), all.end(), patch_less);
  all.erase(std::unique(all.begin(), all.end(), same_patch), all.end());
  return all;
}

Result<TrackMerge> merge_track_tiles(std::span<const std::uint8_t> stored, std::span<const std::uint8_t> incoming,
                                     std::span<const float> heights, double max_edge_m) {
  auto a = decode_track_tile(stored);
  if (!a) return make_error(a.error().code, "the stored tracks tile: " + a.error().message);
  auto b = decode_track_tile(incoming);
  if (!b) return make_error(b.error().code, "the tracks tile written: " + b.error().message);
  const std::vector<TrackPatch> sa = all_patches(*a), sb = all_patches(*b);
  TrackMerge out;
  if (std::includes(sb.begin(), sb.end(), sa.begin(), sa.end(), patch_less)) {
    out.blob.assign(incoming.begin(), incoming.end());
    return out;
  }
  if (std::includes(sa.begin(), sa.end(), sb.begin(), sb.end(), patch_less)) {
    out.blob.assign(stored.begin(), stored.end());
    return out;
  }
  std::vector<TrackPatch> both;
  std::set_union(sa.begin(), sa.end(), sb.begin(), sb.end(), std::back_inserter(both), patch_less);
  auto built = build_track_tile(heights, b->cells, b->spacing_m, b->origin_x, b->origin_y, std::move(both), max_edge_m, false, &out.blob);
  if (!built) return make_error(built.error().code, "merging two tracks tiles: " + built.error().message);
  out.merged = true;
  out.patches_dropped = built->patches_dropped;
  out.patches_near_copies = built->patches_near_copies;
  out.drop_excess_m = built->drop_excess_m;
  return out;
}

namespace {

// The patches build_track_tile drops after a failed stitch: at each place where the check failed,
// of the patches wholly inside the tile that cover it or whose edges pass within `slack` of it
// (a failure inside overlapping patches is in their meshes), the one that adds
// least to the surface of the others there (detail::surface_excess; ties: the later in the
// canonical order, the newer pass); each patch once, with what it adds. Only patches wholly
// inside: the neighbouring tile stores one that crosses the border too, and would keep it.
// Whether p lies within d of one of the quad's edges.
bool near_edge(const PatchQuad& q, Point2 p, double d) {
  for (std::size_t k = 0; k < 4; ++k) {
    const Point2 a = q.corners[k], b = q.corners[(k + 1) % 4];
    const double ex = b.x - a.x, ey = b.y - a.y, l2 = ex * ex + ey * ey;
    const double t = l2 > 0 ? std::clamp(((p.x - a.x) * ex + (p.y - a.y) * ey) / l2, 0.0, 1.0) : 0.0;
    if (std::hypot(p.x - (a.x + t * ex), p.y - (a.y + t * ey)) <= d) return true;
  }
  return false;
}

struct Victim {
  std::size_t patch;
  double excess_m;
};
std::vector<Victim> drop_candidates(const std::vector<TrackPatch>& patches, const std::vector<PatchField>& fields,
                                    const std::vector<Point2>& failures, double ox, double oy, double x1, double y1,
                                    double slack = 2e-3) {
  struct Box {
    double x0, y0, x1, y1;
  };
  // The patches' boxes on a grid of 1 m cells.
  constexpr double kCell = 1.0;
  auto cell = [](double v) { return static_cast<std::int64_t>(std::floor(v / kCell)); };
  const auto key = detail::cell_key;
  std::vector<Box> boxes(patches.size());
  std::unordered_map<std::uint64_t, std::vector<std::uint32_t>> grid;
  for (std::size_t k = 0; k < patches.size(); ++k) {
    Box b{1e300, 1e300, -1e300, -1e300};
    for (const Point2& c : patches[k].quad.corners) b = {std::min(b.x0, c.x), std::min(b.y0, c.y), std::max(b.x1, c.x), std::max(b.y1, c.y)};
    boxes[k] = b;
    if (!(std::isfinite(b.x0) && std::isfinite(b.y0) && std::isfinite(b.x1) && std::isfinite(b.y1)) || b.x1 - b.x0 > 64 || b.y1 - b.y0 > 64) continue;
    for (std::int64_t i = cell(b.x0 - slack); i <= cell(b.x1 + slack); ++i)
      for (std::int64_t j = cell(b.y0 - slack); j <= cell(b.y1 + slack); ++j) grid[key(i, j)].push_back(static_cast<std::uint32_t>(k));
  }
  // The places once each (a turned-over triangle names three corners, its neighbours some of them).
  std::vector<Point2> places;
  {
    std::unordered_set<std::uint64_t> seen;
    for (const Point2& f : failures)
      if (std::isfinite(f.x) && std::isfinite(f.y) && seen.insert(key(std::llround(f.x * 1e4), std::llround(f.y * 1e4))).second) places.push_back(f);
  }
  std::vector<std::uint8_t> taken(patches.size(), 0);
  std::vector<Victim> victims;
  std::vector<const PatchField*> others;
  std::vector<std::uint32_t> near;
  auto gather = [&](const Box& b, std::vector<std::uint32_t>& out) {
    out.clear();
    if (b.x1 - b.x0 > 64 || b.y1 - b.y0 > 64) {  // a hand-made quad: every patch
      for (std::size_t k = 0; k < patches.size(); ++k) out.push_back(static_cast<std::uint32_t>(k));
      return;
    }
    for (std::int64_t i = cell(b.x0); i <= cell(b.x1); ++i)
      for (std::int64_t j = cell(b.y0); j <= cell(b.y1); ++j)
        if (auto it = grid.find(key(i, j)); it != grid.end()) out.insert(out.end(), it->second.begin(), it->second.end());
    std::sort(out.begin(), out.end());
    out.erase(std::unique(out.begin(), out.end()), out.end());
  };
  for (const Point2& f : places) {
    std::vector<std::size_t> here;
    bool settled = false;  // a patch dropped already reaches this place
    gather({f.x, f.y, f.x, f.y}, near);
    for (std::uint32_t k : near) {
      const Box& b = boxes[k];
      if (!(f.x >= b.x0 - slack && f.x <= b.x1 + slack && f.y >= b.y0 - slack && f.y <= b.y1 + slack)) continue;
      double u = 0, v = 0;
      if (!near_edge(patches[k].quad, f, slack) && !quad_uv(patches[k].quad, f, u, v)) continue;  // neither its edges nor its mesh are there
      if (taken[k]) settled = true;
      if (!detail::wholly_inside(patches[k].quad, ox, oy, x1, y1)) continue;
      here.push_back(k);
    }
    if (settled || here.empty()) continue;
    std::size_t best = here.back();
    double least = std::numeric_limits<double>::infinity();
    for (std::size_t k : here) {
      // The others: every patch whose box meets this one's, but those dropped already.
      const Box& b = boxes[k];
      gather(b, near);
      others.clear();
      for (std::uint32_t o : near)
        if (o != k && !taken[o] && boxes[o].x0 <= b.x1 && boxes[o].x1 >= b.x0 && boxes[o].y0 <= b.y1 && boxes[o].y1 >= b.y0) others.push_back(&fields[o]);
      const double e = detail::surface_excess(fields[k], others);
      if (e <= least) least = e, best = k;  // later ones win ties
    }
    taken[best] = 1;
    victims.push_back({best, least});
  }
  return victims;
}

}  // namespace

Result<TrackTile> build_track_tile(std::span<const float> heights, std::uint32_t cells, double spacing, double ox, double oy,
                                   std::vector<TrackPatch> patches, double max_edge_m, bool whole_grid, std::vector<std::uint8_t>* blob) {
  const std::uint32_t n = cells + 1;
  if (cells < 1 || heights.size() != std::size_t{n} * n) return make_error(ErrorCode::kInvalidArgument, "track tile: heights do not match the cells");
  TrackTile tile;
  tile.origin_x = ox;
  tile.origin_y = oy;
  tile.spacing_m = spacing;
  tile.cells = cells;
  std::vector<TrackPatch> all;  // the tile's patch set
  all.reserve(patches.size());
  for (auto& p : patches) all.push_back(quantise(p, ox, oy));
  // The patch set, in its canonical order: the tile is the same whatever order its patches
  // were laid or merged in, and a patch laid twice is there once.
  std::sort(all.begin(), all.end(), patch_less);
  all.erase(std::unique(all.begin(), all.end(), same_patch), all.end());
  std::vector<std::uint8_t> is_dropped(all.size(), 0);
  std::vector<std::uint32_t> stitched_of;  // tile.patches[i] is all[stitched_of[i]]
  // The patches stitched: those not dropped but the near copies among them (of patches not
  // dropped: a copy of a dropped patch comes back) that lie wholly inside the tile; one that
  // crosses the border is kept by the neighbouring tile, whose set may not hold the deeper
  // patch (a step at the seam). The rest is set aside, in the canonical order.
  auto choose = [&] {
    std::vector<TrackPatch> candidates;
    std::vector<std::uint32_t> index;
    for (std::size_t k = 0; k < all.size(); ++k)
      if (!is_dropped[k]) candidates.push_back(all[k]), index.push_back(static_cast<std::uint32_t>(k));
    const std::vector<std::uint8_t> copy = near_copies(candidates);
    const double tx1 = ox + cells * spacing, ty1 = oy + cells * spacing;
    std::vector<std::uint8_t> aside = is_dropped;
    tile.patches.clear();
    stitched_of.clear();
    tile.patches_near_copies = 0;
    for (std::size_t i = 0; i < candidates.size(); ++i) {
      if (copy[i] != 0 && detail::wholly_inside(candidates[i].quad, ox, oy, tx1, ty1)) {
        aside[index[i]] = 1;
        ++tile.patches_near_copies;
      } else {
        tile.patches.push_back(candidates[i]);
        stitched_of.push_back(index[i]);
      }
    }
    tile.set_aside.clear();
    for (std::size_t k = 0; k < all.size(); ++k)
      if (aside[k]) tile.set_aside.push_back(all[k]);
  };
  const double x1 = ox + cells * spacing, y1 = oy + cells * spacing;
  StitchOptions opt;
  // The whole grid's box (grid_mesh's corner positions): a part of the grid stitches as the whole.
  opt.frame_m = std::array<double, 4>{ox, oy, ox + cells * spacing, oy + cells * spacing};
  opt.max_edge_m = max_edge_m;
  if (max_edge_m < kCoarseEdge_m) {
    // Stored coarse, refined when read; the resolution as the header stores it (0.1 mm).
    opt.max_edge_m = kCoarseEdge_m;
    tile.refine_m = static_cast<double>(std::clamp<std::int64_t>(q(max_edge_m, 1e-4), 1, 65535)) * 1e-4;
  }
  opt.clip_to_mesh = true;  // clipped corners sit on the border; rounding must not push them off
  opt.output_grid_m = kGrid;
  opt.output_origin_x = ox;
  opt.output_origin_y = oy;
  Error last{ErrorCode::kCorrupt, ""};
  std::uint32_t dropped = 0;
  double drop_excess = 0;
  std::uint32_t rounds = 0;
  for (;;) {
    choose();
    std::vector<PatchField> fields;
    fields.reserve(tile.patches.size());
    for (const auto& p : tile.patches) fields.push_back(track_field(p));
    std::vector<Patch> cut;
    for (std::size_t i = 0; i < fields.size(); ++i) {
      auto poly = clip_to_box(fields[i].quad.corners, ox, oy, x1, y1);
      double area = 0;
      for (std::size_t k = 0; k < poly.size(); ++k) area += poly[k].x * poly[(k + 1) % poly.size()].y - poly[(k + 1) % poly.size()].x * poly[k].y;
      if (poly.size() >= 3 && area > 1e-8) cut.push_back({std::move(poly), &fields[i]});
    }
    // Points closer than four storage steps merge; where that leaves a triangle that rounding
    // turns over (patches laid again within micrometres of each other), merge more coarsely: at
    // 16 steps (0.24 mm), then 64 (1 mm). Deterministic: the same patches always take the same path.
    std::vector<Point2> failures, at_level;  // the last merge level's places that has some
    // (No patch left on the tile once clipped, one whose box only reached it: the whole grid,
    // which the stitch leaves as it is.)
    const TerrainPart part = terrain_part(heights, cells, spacing, ox, oy, cut, whole_grid || cut.empty());
    for (double merge : {0.0, 16 * kGrid, 64 * kGrid}) {
      opt.merge_distance_m = merge;
      at_level.clear();
      auto built = stitch_tile(heights, part, ox, oy, tile.patches, fields, cut, opt, tile, &at_level, blob);
      if (!at_level.empty()) failures.swap(at_level);
      if (built) {
        built->patches_dropped = dropped;
        built->drop_excess_m = drop_excess;
        built->patches_near_copies = tile.patches_near_copies;
        return std::move(*built);
      }
      last = std::move(built).error();
    }
    // Still invalid after rounding: near-degenerate overlaps of passes. Rather than lose the
    // tile, drop at every place where it failed the patch there that adds least to the surface
    // the others make (another pass lies within a millimetre of it: often nothing), and stitch
    // again; the tile reports how many it dropped.
    std::vector<Victim> victims = drop_candidates(tile.patches, fields, failures, ox, oy, x1, y1);
    // None within 2 mm of where it failed (a merge moved the point off the edges): those within 5 cm.
    if (victims.empty()) victims = drop_candidates(tile.patches, fields, failures, ox, oy, x1, y1, 0.05);
    const std::size_t budget = max_dropped_patches(tile.patches.size() + dropped);
    if (victims.empty() || dropped >= budget || rounds >= kMaxDropRounds) return last;
    // One place in the first round, then twice as many each round (one bad spot can turn over
    // hundreds of triangles, so the places are not independent), those another pass covers
    // first: dropping them may mend places where every patch would leave a gap.
    std::stable_sort(victims.begin(), victims.end(), [](const Victim& a, const Victim& b) {
      return (a.excess_m > kDropCovered_m) < (b.excess_m > kDropCovered_m);
    });
    victims.resize(std::min({victims.size(), budget - dropped, std::size_t{1} << std::min(rounds++, 20u)}));
    for (const Victim& v : victims) {
      is_dropped[stitched_of[v.patch]] = 1;
      drop_excess = std::max(drop_excess, v.excess_m);
    }
    dropped += static_cast<std::uint32_t>(victims.size());
  }
}

Result<TrackTile> stitch_tile(std::span<const float> heights, const TerrainPart& part, double ox, double oy,
                              const std::vector<TrackPatch>&, const std::vector<PatchField>&, const std::vector<Patch>& cut,
                              const StitchOptions& opt, TrackTile tile, std::vector<Point2>* failures, std::vector<std::uint8_t>* blob_out) {
  auto r = stitch(part.mesh, cut, opt);
  if (!r) return std::move(r).error();
  // Keep the new triangles only, with positions and heights rounded as stored.
  std::vector<std::uint32_t> remap(r->mesh.vertices.size(), kNoGrid);
  std::vector<std::uint32_t> part_of;  // per stored vertex: the part's (grid) vertex, or kNoGrid
  for (std::size_t t = 0; t < r->first_untouched; ++t) {
    std::array<std::uint32_t, 3> tri{};
    for (std::size_t k = 0; k < 3; ++k) {
      const std::uint32_t v = r->mesh.triangles[t][k];
      if (remap[v] == kNoGrid) {
        remap[v] = static_cast<std::uint32_t>(tile.mesh.vertices.size());
        Vec3 p = r->mesh.vertices[v];
        const std::uint32_t pv = r->input_vertex[v];
        if (pv == kNoGrid) {
          p.x = ox + static_cast<double>(q(p.x - ox, kGrid)) * kGrid;
          p.y = oy + static_cast<double>(q(p.y - oy, kGrid)) * kGrid;
        } else {
          p.x = part.mesh.vertices[pv].x;
          p.y = part.mesh.vertices[pv].y;
        }
        p.z = static_cast<double>(q(p.z, kZ)) * kZ;
        tile.mesh.vertices.push_back(p);
        part_of.push_back(pv);
      }
      tri[k] = remap[v];
    }
    tile.mesh.triangles.push_back(tri);
    tile.is_patch.push_back(r->is_patch[t]);
  }
  tile.replaced.clear();
  for (std::uint32_t t : r->cut_triangles) tile.replaced.push_back(part.grid_triangle[t]);  // still sorted: the part keeps the grid's order
  // A grid vertex the stored mesh shares with the untouched grid keeps the grid's own height, so
  // that rounding cannot open a step at the edge of the cut cells. (The untouched triangles
  // around a cut one are in the part: it reaches two cells beyond the patches.)
  std::vector<std::uint8_t> cut_tri(part.mesh.triangles.size(), 0);
  for (std::uint32_t t : r->cut_triangles) cut_tri[t] = 1;
  std::vector<std::uint8_t> shared(part.mesh.vertices.size(), 0);
  for (std::size_t t = 0; t < cut_tri.size(); ++t)
    if (!cut_tri[t])
      for (std::uint32_t v : part.mesh.triangles[t]) shared[v] = 1;
  for (std::size_t v = 0; v < tile.mesh.vertices.size(); ++v)
    if (part_of[v] != kNoGrid && shared[part_of[v]]) tile.mesh.vertices[v].z = static_cast<double>(heights[part.grid_vertex[part_of[v]]]);
  // The stored form must be a valid tile.
  std::vector<std::uint8_t> blob = encode_track_tile(tile);
  auto back = decode_track_tile(blob);
  if (!back) return std::move(back).error();
  // Refinement is exact (so the refined mesh valid) when the tile's grid positions are dyadic, as
  // the stored ones are; a spacing or origin that is not (0.3 m, a geographic conversion) gets the
  // refined mesh checked too before storing.
  auto dyadic = [](double v) { return std::ldexp(v, 16) == std::round(std::ldexp(v, 16)); };
  const bool exact = dyadic(back->spacing_m) && dyadic(back->origin_x) && dyadic(back->origin_y);
  // The blob is encode_track_tile's own: its version, header and payload say it all.
  if (auto st = check_decoded(&*back, blob, heights, failures, !exact, false); !st) return std::move(st).error();
  // And CGAL's check of the stitched part as stored: a valid oriented 2-manifold, no degenerate
  // face, no self-intersection, every face up, covering exactly the grid triangles it replaces.
  const double replaced_area = static_cast<double>(back->replaced.size()) * 0.5 * back->spacing_m * back->spacing_m;
  if (const MeshReport cg = cgal_check(back->mesh, replaced_area); !cg.ok)
    return make_error(ErrorCode::kCorrupt, "tracks tile: the stitched mesh fails CGAL's check: " + cg.message);
  if (blob_out) *blob_out = std::move(blob);
  return std::move(*back);
}

namespace {

// A mesh's positions as an exporter or a renderer writes them: relative to (ox, oy), as 32-bit floats.
std::vector<Vec3> local_floats(std::vector<Vec3> vs, double ox, double oy) {
  for (Vec3& v : vs) {
    v.x = float_rounded(v.x - ox);
    v.y = float_rounded(v.y - oy);
    v.z = float_rounded(v.z);
  }
  return vs;
}

// The part of a tile's stored mesh (tile_mesh's, not refined) that its check needs, made without
// the rest: the stitched triangles and the grid's untouched triangles in the cells beside the
// replaced ones, with the border of those cells (counter-clockwise around them; as computed and,
// relative to the tile's corner, as 32-bit floats). The rest of the tile is the plain grid, a
// valid height field whose edges meet the part's border: the tile is one where the part is one
// over those cells (the check's degree argument holds for any region; a stitched triangle
// reaching out of the cells would cover the outside once, and fails it). None where nothing is
// replaced or the replaced ids are out of range (the whole mesh is checked then).
struct CheckedPart {
  TriMesh mesh;
  std::vector<Segment2> border, local_border;
};
std::optional<CheckedPart> part_to_check(const TrackTile& t, std::span<const float> heights) {
  const std::uint32_t cells = t.cells, n = cells + 1;
  const std::size_t grid_triangles = std::size_t{2} * cells * cells;
  if (t.replaced.empty() || heights.size() != std::size_t{n} * n) return std::nullopt;
  std::vector<std::uint8_t> cut(grid_triangles, 0), near(std::size_t{cells} * cells, 0);
  for (std::uint32_t r : t.replaced) {
    if (r >= grid_triangles) return std::nullopt;
    cut[r] = 1;
    const std::uint32_t i = r / 2 % cells, j = r / 2 / cells;
    for (std::uint32_t y = j > 0 ? j - 1 : 0; y <= std::min(j + 1, cells - 1); ++y)
      for (std::uint32_t x = i > 0 ? i - 1 : 0; x <= std::min(i + 1, cells - 1); ++x) near[std::size_t{y} * cells + x] = 1;
  }
  CheckedPart part;
  TerrainPart grid = grid_cells(heights, cells, t.spacing_m, t.origin_x, t.origin_y, near, &cut);
  part.mesh = std::move(grid.mesh);
  const std::vector<std::uint32_t>& id = grid.vertex_of;
  // The stored vertices: a grid vertex where one lies on the grid (with the stored height, as
  // tile_mesh does), a vertex of their own elsewhere (and where a grid point lies off the cells,
  // which a valid tile never has: the check then fails on it).
  std::vector<std::uint32_t> stored(t.mesh.vertices.size());
  for (std::size_t v = 0; v < t.mesh.vertices.size(); ++v) {
    const Vec3& p = t.mesh.vertices[v];
    std::uint32_t i = 0, j = 0;
    if (grid_point(t, p.x, p.y, i, j) && id[std::size_t{j} * n + i] != kNoGrid) {
      stored[v] = id[std::size_t{j} * n + i];
      part.mesh.vertices[stored[v]].z = p.z;
    } else {
      stored[v] = static_cast<std::uint32_t>(part.mesh.vertices.size());
      part.mesh.vertices.push_back(p);
    }
  }
  for (const auto& tri : t.mesh.triangles) part.mesh.triangles.push_back({stored[tri[0]], stored[tri[1]], stored[tri[2]]});
  // The cells' border, each side with its cell on the left (as grid_border's points).
  auto side = [&](std::uint32_t i0, std::uint32_t j0, std::uint32_t i1, std::uint32_t j1) {
    part.border.push_back({{t.origin_x + i0 * t.spacing_m, t.origin_y + j0 * t.spacing_m}, {t.origin_x + i1 * t.spacing_m, t.origin_y + j1 * t.spacing_m}});
    part.local_border.push_back({{float_rounded(i0 * t.spacing_m), float_rounded(j0 * t.spacing_m)}, {float_rounded(i1 * t.spacing_m), float_rounded(j1 * t.spacing_m)}});
  };
  auto marked = [&](std::uint32_t i, std::uint32_t j) { return near[std::size_t{j} * cells + i] != 0; };
  for (std::uint32_t j = 0; j < cells; ++j)
    for (std::uint32_t i = 0; i < cells; ++i) {
      if (!marked(i, j)) continue;
      if (j == 0 || !marked(i, j - 1)) side(i, j, i + 1, j);                  // south, eastward
      if (i + 1 == cells || !marked(i + 1, j)) side(i + 1, j, i + 1, j + 1);  // east, northward
      if (j + 1 == cells || !marked(i, j + 1)) side(i + 1, j + 1, i, j + 1);  // north, westward
      if (i == 0 || !marked(i - 1, j)) side(i, j + 1, i, j);                  // west, southward
    }
  return part;
}

// check_track_tile on a tile already decoded from `blob`. The tile's mesh must be a height field
// as computed (doubles) and float-safe: still one with its positions relative to the tile's
// south-west corner as 32-bit floats, which is what db mesh writes and a renderer uploads. The
// stitcher rounds so (StitchOptions::output_grid_m) and refinement splits so (tile_mesh); this
// proves it.
Status check_decoded(const TrackTile* t, std::span<const std::uint8_t> blob, std::span<const float> heights, std::vector<Point2>* failures,
                     bool refined, bool canonical) {
  const std::uint32_t n = t->cells + 1;
  if (heights.size() != std::size_t{n} * n) return make_error(ErrorCode::kCorrupt, "tracks tile: its size does not match the height tile");
  const auto border = mesh::grid_border(n, n, t->spacing_m, t->spacing_m, t->origin_x, t->origin_y);
  std::vector<Segment2> local_border = mesh::grid_border(n, n, t->spacing_m, t->spacing_m);
  for (Segment2& s : local_border)
    for (Point2* p : {&s.a, &s.b}) *p = {float_rounded(p->x), float_rounded(p->y)};
  auto check = [&](const TriMesh& mesh, const char* what, std::span<const Segment2> world_edge, std::span<const Segment2> local_edge,
                   std::vector<Point2>* places) -> Status {
    // As computed and as floats, one topology: the edges are hashed once.
    const std::vector<Vec3> as_floats = local_floats(mesh.vertices, t->origin_x, t->origin_y);
    const std::array<mesh::HeightFieldPositions, 2> versions{{{mesh.vertices, world_edge}, {as_floats, local_edge}}};
    std::size_t failed = 0;
    MeshReport rep = check_height_field(mesh.triangles, versions, &failed);
    if (!rep.ok && failed == 1) {
      if (rep.has_where) rep.where_x += t->origin_x, rep.where_y += t->origin_y;
      rep.message = "as 32-bit floats in the tile's frame (what exports and renderers write): " + rep.message;
    }
    if (rep.ok) return Status::Ok();
    if (places) {
      // Where it failed: the check's first place, and every triangle turned over or flat in
      // either version (what near-degenerate overlaps leave; the check stops at the first).
      if (rep.has_where) places->push_back({rep.where_x, rep.where_y});
      for (const auto& tri : mesh.triangles) {
        for (const std::vector<Vec3>* vs : {&mesh.vertices, &as_floats}) {
          const Vec3 &a = (*vs)[tri[0]], &b = (*vs)[tri[1]], &c = (*vs)[tri[2]];
          if (mesh::orient2d(a.x, a.y, b.x, b.y, c.x, c.y) > 0) continue;
          // The places: its corners, not its centroid (a remainder triangle of a coarse grid cell
          // reaches metres away from where it turned over), the one nearest the line of the
          // other two first (a needle's short side, a cap's apex).
          const Vec3* corner[3] = {&a, &b, &c};
          std::size_t at = 0;
          double nearest = std::numeric_limits<double>::infinity();
          for (std::size_t k = 0; k < 3; ++k) {
            const Vec3 &p = *corner[k], &q = *corner[(k + 1) % 3], &w = *corner[(k + 2) % 3];
            const double len = std::hypot(w.x - q.x, w.y - q.y);
            const double d = len > 0 ? std::abs((q.x - p.x) * (w.y - p.y) - (q.y - p.y) * (w.x - p.x)) / len : 0.0;
            if (d < nearest) nearest = d, at = k;
          }
          const double dx = vs == &as_floats ? t->origin_x : 0, dy = vs == &as_floats ? t->origin_y : 0;
          for (std::size_t k = 0; k < 3; ++k) places->push_back({corner[(at + k) % 3]->x + dx, corner[(at + k) % 3]->y + dy});
          break;
        }
      }
    }
    return make_error(ErrorCode::kCorrupt, std::string("tracks tile: ") + what + " fails the check: " + rep.message);
  };
  if (const std::optional<CheckedPart> part = part_to_check(*t, heights)) {
    if (auto st = check(part->mesh, "stitched mesh", part->border, part->local_border, nullptr); !st) {
      // Where it failed, for the build's drop loop: as the whole tile's check finds it (the
      // part's numbering may find another first place), so that a tile drops what it always did.
      if (failures)
        if (auto whole = check(tile_mesh(*t, heights, false).mesh, "stitched mesh", border, local_border, failures); !whole) return whole;
      return st;
    }
  } else if (auto st = check(tile_mesh(*t, heights, false).mesh, "stitched mesh", border, local_border, failures); !st) {
    return st;
  }
  // (Refinement may split the untouched grid's triangles beside the stitched ones: checked whole.)
  if (refined && t->refine_m > 0)
    if (auto st = check(tile_mesh(*t, heights, true).mesh, "the mesh refined to its resolution", border, local_border, failures); !st) return st;
  bool same = false;
  if (canonical) {
    const auto again = encode_track_tile(*t);
    same = std::equal(again.begin(), again.end(), blob.begin(), blob.end());
  } else {
    same = encodes_as(*t, blob);
  }
  if (!same) return make_error(ErrorCode::kCorrupt, "tracks tile: does not re-encode to the same bytes");
  return Status::Ok();
}

}  // namespace

Status check_track_tile(std::span<const std::uint8_t> blob, std::span<const float> heights) {
  auto t = decode_track_tile(blob);
  if (!t) return std::move(t).error();
  return check_decoded(&*t, blob, heights, nullptr, true);
}

bool track_height_at(const TrackTile& t, std::span<const float> heights, double x, double y, double& z) {
  const double fx = (x - t.origin_x) / t.spacing_m, fy = (y - t.origin_y) / t.spacing_m;
  if (!(fx >= 0 && fy >= 0 && fx <= t.cells && fy <= t.cells)) return false;
  if (heights.size() != std::size_t{t.cells + 1} * (t.cells + 1)) return false;
  // The stored mesh, or the mesh refined to the tile's resolution (its stitched part).
  std::optional<TileMesh> fine;
  if (t.refine_m > 0) fine = tile_mesh(t, heights);
  const TriMesh& mesh = fine ? fine->mesh : t.mesh;
  for (std::size_t k = 0; k < mesh.triangles.size(); ++k) {
    if (fine && fine->label[k] == 0) continue;
    const auto& tri = mesh.triangles[k];
    const Vec3 &a = mesh.vertices[tri[0]], &b = mesh.vertices[tri[1]], &c = mesh.vertices[tri[2]];
    if (x < std::min({a.x, b.x, c.x}) || x > std::max({a.x, b.x, c.x}) || y < std::min({a.y, b.y, c.y}) || y > std::max({a.y, b.y, c.y})) continue;
    const double det = (b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x);
    const double l1 = ((x - a.x) * (c.y - a.y) - (y - a.y) * (c.x - a.x)) / det, l2 = ((b.x - a.x) * (y - a.y) - (b.y - a.y) * (x - a.x)) / det;
    if (l1 >= -1e-12 && l2 >= -1e-12 && l1 + l2 <= 1 + 1e-12) {
      z = a.z + l1 * (b.z - a.z) + l2 * (c.z - a.z);
      return true;
    }
  }
  // The terrain: the cell's triangles (tdb::cell_height).
  const std::uint32_t n = t.cells + 1;
  const auto i = std::min<std::uint32_t>(static_cast<std::uint32_t>(fx), t.cells - 1), j = std::min<std::uint32_t>(static_cast<std::uint32_t>(fy), t.cells - 1);
  const double u = fx - i, v = fy - j;
  z = tdb::cell_height(static_cast<double>(heights[j * n + i]), static_cast<double>(heights[j * n + i + 1]), static_cast<double>(heights[(j + 1) * n + i]), static_cast<double>(heights[(j + 1) * n + i + 1]), u, v);
  return true;
}

std::vector<float> tile_heights_m(const tdb::HeightTile& h) {
  std::vector<float> heights(h.q.size());
  for (std::size_t k = 0; k < heights.size(); ++k) heights[k] = static_cast<float>(h.q[k] * h.quantum_m);
  return heights;
}

Result<SurfaceHeight> surface_height(tdb::TerrainDb& db, double x, double y) {
  auto terrain = db.height_at(x, y);
  if (!terrain) return std::move(terrain).error();
  SurfaceHeight out;
  out.height_m = out.terrain_height_m = *terrain;
  const tdb::TileId id = tdb::tile_at(db.meta(), 0, x, y).id;
  auto blob = db.read_blob(tdb::Layer::kTracks, id);
  if (!blob) {
    if (blob.error().code == ErrorCode::kNotFound) return out;
    return std::move(blob).error();
  }
  auto tile = decode_track_tile(*blob);
  if (!tile) return make_error(tile.error().code, "tracks tile " + id.to_string() + ": " + tile.error().message);
  auto h = db.read_height(id);
  if (!h) return std::move(h).error();
  double z = 0;
  if (track_height_at(*tile, tile_heights_m(*h), x, y, z)) {
    out.height_m = z;
    out.on_tracks = true;
  }
  return out;
}

Result<std::map<tdb::TileId, std::vector<SampleDisplacement>>> level_displacements(tdb::TerrainDb& db, std::uint32_t level) {
  if (level >= db.meta().levels) return make_error(ErrorCode::kInvalidArgument, "level " + std::to_string(level) + " does not exist");
  auto counts = db.count_tiles(tdb::Layer::kTracks);
  if (!counts) return std::move(counts).error();
  if (counts->total() == 0) return make_error(ErrorCode::kNotFound, "the world has no tracks (drive over it first: furrow drive)");
  const tdb::LevelGrid g0 = db.grid(0), gl = db.grid(level);
  const std::uint32_t step = 1u << level;
  std::map<std::pair<std::uint32_t, std::uint32_t>, double> coarse;  // level sample -> combined displacement
  Status st = db.for_each_tile(tdb::Layer::kTracks, 0u, [&](const tdb::TileInfo& ti) -> Status {
    auto blob = db.read_blob(tdb::Layer::kTracks, ti.id);
    if (!blob) return std::move(blob).error();
    auto tile = decode_track_tile(*blob);
    if (!tile) return make_error(tile.error().code, "tracks tile " + ti.id.to_string() + ": " + tile.error().message);
    auto h = db.read_height(ti.id);
    if (!h) return std::move(h).error();
    if (h->width != tile->cells + 1 || h->height != tile->cells + 1)
      return make_error(ErrorCode::kCorrupt, "tracks tile " + ti.id.to_string() + " does not match its height tile");
    for (const auto& v : tile->mesh.vertices) {
      std::uint32_t i = 0, j = 0;
      if (!grid_point(*tile, v.x, v.y, i, j)) continue;
      const double d = v.z - h->height_m(i, j);
      if (std::abs(d) < 1e-6) continue;
      const std::uint32_t gi = g0.tile_first(ti.id.x) + i, gj = g0.tile_first(ti.id.y) + j;
      const std::pair<std::uint32_t, std::uint32_t> c{(gi + step / 2) / step, (gj + step / 2) / step};
      auto [it, fresh] = coarse.try_emplace(c, d);
      if (!fresh) it->second = deeper_wins(it->second, d);
    }
    return Status::Ok();
  });
  if (!st) return std::move(st).error();
  std::map<tdb::TileId, std::vector<SampleDisplacement>> out;
  for (const auto& [c, d] : coarse) {
    // A sample on a tile edge belongs to both tiles.
    const auto tiles_of = [&](std::uint32_t s) {
      const std::uint32_t t = s / gl.tile_size;
      return std::array<std::uint32_t, 2>{t, s % gl.tile_size == 0 && s > 0 ? t - 1 : t};
    };
    for (std::uint32_t tx : tiles_of(c.first))
      for (std::uint32_t ty : tiles_of(c.second)) {
        if (tx >= gl.tiles_x || ty >= gl.tiles_y) continue;
        auto& v = out[{level, tx, ty}];
        const SampleDisplacement e{c.first - gl.tile_first(tx), c.second - gl.tile_first(ty), d};
        if (std::none_of(v.begin(), v.end(), [&](const SampleDisplacement& o) { return o.i == e.i && o.j == e.j; })) v.push_back(e);
      }
  }
  return out;
}

Status register_tracks_layer(tdb::LayerRegistry& registry) {
  tdb::LayerCodec c;
  c.id = tdb::Layer::kTracks;
  c.name = "tracks";
  c.newest_version = kTrackTileVersion;
  c.decode = [](std::span<const std::uint8_t> blob) -> Status {
    auto t = decode_track_tile(blob);
    return t ? Status::Ok() : Status(std::move(t).error());
  };
  c.check = [](std::span<const std::uint8_t> blob, const tdb::LayerCheckContext& ctx) -> Status {
    if (ctx.id.level != 0) return make_error(ErrorCode::kCorrupt, "tracks tiles belong to level 0");
    auto height = ctx.height();
    if (!height) return std::move(height).error();
    return check_track_tile(blob, tile_heights_m(*height));
  };
  c.describe = [](std::span<const std::uint8_t> blob) -> std::string {
    auto t = decode_track_tile(blob);
    if (!t) return t.error().message;
    std::string s = "v";
    s += std::to_string(t->version);
    s += ", " + std::to_string(t->patches.size()) + " patches";
    if (!t->set_aside.empty()) s += " (" + std::to_string(t->set_aside.size()) + " more set aside)";
    s += ", " + std::to_string(t->mesh.triangles.size()) + " triangles";
    return s;
  };
  FURROW_TRY(registry.add(std::move(c)));

  tdb::LayerCodec p;
  p.id = tdb::Layer::kTrackPatches;
  p.name = "track_patches";
  p.newest_version = kPatchSetVersion;
  p.decode = [](std::span<const std::uint8_t> blob) -> Status {
    auto t = decode_patch_set(blob);
    return t ? Status::Ok() : Status(std::move(t).error());
  };
  p.check = [](std::span<const std::uint8_t> blob, const tdb::LayerCheckContext& ctx) -> Status {
    if (ctx.id.level != 0) return make_error(ErrorCode::kCorrupt, "track patches belong to level 0");
    auto t = decode_patch_set(blob);
    if (!t) return std::move(t).error();
    auto height = ctx.height();
    if (!height) return std::move(height).error();
    if (height->width != t->cells + 1 || height->height != t->cells + 1)
      return make_error(ErrorCode::kCorrupt, "track patches: " + std::to_string(t->cells) + " cells, the height tile has " +
                                                 std::to_string(height->width) + " samples");
    const auto again = encode_patch_set(*t);
    if (!std::equal(again.begin(), again.end(), blob.begin(), blob.end()))
      return make_error(ErrorCode::kCorrupt, "track patches: re-encoding gives other bytes (not in canonical order)");
    return Status::Ok();
  };
  p.describe = [](std::span<const std::uint8_t> blob) -> std::string {
    auto t = decode_patch_set(blob);
    return t ? "v1, " + std::to_string(t->patches.size()) + " patches published, not stitched yet" : t.error().message;
  };
  return registry.add(std::move(p));
}

}  // namespace furrow::tracks

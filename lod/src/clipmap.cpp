#include "furrow/lod/clipmap.h"

#include "furrow/streaming/layer_loaders.h"

#include <algorithm>
#include <cassert>
#include <chrono>
#include <cmath>
#include <limits>

namespace furrow::lod {
namespace {

std::int64_t floor_div(std::int64_t a, std::int64_t b) { return a / b - ((a % b != 0) && ((a < 0) != (b < 0))); }
std::int64_t mod(std::int64_t a, std::int64_t n) { const std::int64_t m = a % n; return m < 0 ? m + n : m; }

}  // namespace

Clipmap::Clipmap(const tdb::WorldMeta& meta, const ClipmapConfig& config) : meta_(meta), config_(config) {
  assert(config_.n >= 15 && ((config_.n + 1) & config_.n) == 0 && "n must be 2^k - 1");
  assert(config_.levels >= 1 && config_.levels <= 24);
  tw_ = config_.transition_width ? config_.transition_width : std::max<std::uint32_t>(2, config_.n / 10);
  levels_.resize(config_.levels);
  refill_.resize(config_.levels);
  for (auto& l : levels_) {
    l.heights.assign(std::size_t{config_.n} * config_.n, 0.0f);
    l.relief.assign(std::size_t{config_.n} * config_.n, 0.0f);
    l.coverage.assign(std::size_t{config_.n} * config_.n, 0);
  }
}

double Clipmap::spacing_m(std::uint32_t level) const { return meta_.spacing_x_m * std::ldexp(1.0, static_cast<int>(level)); }

std::uint32_t Clipmap::pyramid_level(std::uint32_t level) const { return std::min(level, meta_.levels - 1); }

IRect Clipmap::desired_window(std::uint32_t level, double x_m, double y_m) const {
  const double sx = spacing_m(level), sy = meta_.spacing_y_m * std::ldexp(1.0, static_cast<int>(level));
  const auto cx = static_cast<std::int64_t>(std::llround(x_m / sx)), cy = static_cast<std::int64_t>(std::llround(y_m / sy));
  // Even origins put a level's corners on its parent's samples, so the levels nest exactly.
  const std::int64_t ox = 2 * floor_div(cx - half(), 2), oy = 2 * floor_div(cy - half(), 2);
  return {ox, oy, ox + n() - 1, oy + n() - 1};
}

bool Clipmap::wants_active(std::uint32_t level, double agl_m) const {
  if (level + 1 == config_.levels) return true;
  return agl_m <= config_.active_height_factor * (n() - 1) * spacing_m(level);
}

bool Clipmap::resident(std::uint32_t level, const IRect& r, stream::Pager& pager) const {
  const std::uint32_t p = pyramid_level(level);
  const std::int64_t st = std::int64_t{1} << (level - p);
  const tdb::LevelGrid g = tdb::level_grid(meta_, p);
  const std::int64_t T = meta_.tile_size;
  auto tile_range = [&](std::int64_t a, std::int64_t b, std::uint32_t samples, std::uint32_t tiles) {
    const std::int64_t pa = std::clamp<std::int64_t>(a * st, 0, samples - 1), pb = std::clamp<std::int64_t>(b * st, 0, samples - 1);
    return std::pair{std::min<std::int64_t>(pa / T, tiles - 1), std::min<std::int64_t>(pb / T, tiles - 1)};
  };
  const auto [tx0, tx1] = tile_range(r.x0, r.x1, g.width, g.tiles_x);
  const auto [ty0, ty1] = tile_range(r.y0, r.y1, g.height, g.tiles_y);
  for (std::int64_t ty = ty0; ty <= ty1; ++ty)
    for (std::int64_t tx = tx0; tx <= tx1; ++tx)
      if (!pager.find({p, static_cast<std::uint32_t>(tx), static_cast<std::uint32_t>(ty)})) return false;
  return true;
}

bool Clipmap::fill(std::uint32_t level, const IRect& r, stream::Pager& pager) {
  if (r.empty()) return true;
  if (!resident(level, r, pager)) return false;
  const std::uint32_t p = pyramid_level(level);
  const std::int64_t st = std::int64_t{1} << (level - p);
  const tdb::LevelGrid g = tdb::level_grid(meta_, p);
  const std::int64_t T = meta_.tile_size, N = n();
  ClipLevel& lv = levels_[level];
  // Outside the world there is sea, a little below sea level: the world ends at a coast
  // rather than in a plateau that runs to the horizon.
  const auto outside = static_cast<float>(meta_.sea_level_m - 20.0);
  const std::int64_t last_i = (g.width - 1) / st;  // the last level sample inside the world along x
  for (std::int64_t gj = r.y0; gj <= r.y1; ++gj) {
    const bool row_out = gj * st < 0 || gj * st > g.height - 1;
    const std::int64_t pj = std::clamp<std::int64_t>(gj * st, 0, g.height - 1);
    const auto ty = static_cast<std::uint32_t>(std::min<std::int64_t>(pj / T, g.tiles_y - 1));
    const std::int64_t lj = pj - std::int64_t{ty} * T;
    float* row = &lv.heights[static_cast<std::size_t>(mod(gj, N) * N)];
    float* relief_row = &lv.relief[static_cast<std::size_t>(mod(gj, N) * N)];
    std::uint8_t* coverage_row = &lv.coverage[static_cast<std::size_t>(mod(gj, N) * N)];
    // The row in runs that share a source (outside, or one tile) and do not wrap the window.
    for (std::int64_t gi = r.x0; gi <= r.x1;) {
      const std::int64_t d0 = mod(gi, N);
      std::int64_t end = std::min(r.x1, gi + (N - 1 - d0));  // no wrap within [gi, end]
      const bool out = row_out || gi < 0 || gi > last_i;
      if (out) {
        if (!row_out) end = gi < 0 ? std::min(end, std::int64_t{-1}) : end;
        std::fill(row + d0, row + d0 + (end - gi + 1), outside);
        std::fill(relief_row + d0, relief_row + d0 + (end - gi + 1), 0.0f);
        std::fill(coverage_row + d0, coverage_row + d0 + (end - gi + 1), std::uint8_t{0});
        gi = end + 1;
        continue;
      }
      const std::int64_t pi = gi * st;
      const auto tx = static_cast<std::uint32_t>(std::min<std::int64_t>(pi / T, g.tiles_x - 1));
      // The tile's samples along x are tx T .. tx T + T - 1 (the last tile: to the world's edge).
      const std::int64_t tile_last = tx + 1 == g.tiles_x ? g.width - 1 : std::int64_t{tx + 1} * T - 1;
      end = std::min({end, tile_last / st, last_i});
      const stream::ResidentTile* tile = pager.find({p, tx, ty});
      const std::int32_t* q = tile->tile.q.data() + static_cast<std::size_t>(lj) * tile->tile.width;
      const double quantum = tile->tile.quantum_m;
      const tdb::ReliefTile* lowered = stream::find_relief(*tile);  // the relief overlay's, if the pager has it
      const std::int16_t* relief = lowered ? lowered->depth_mm.data() + static_cast<std::size_t>(lj) * tile->tile.width : nullptr;
      const std::int64_t li0 = pi - std::int64_t{tx} * T, count = end - gi + 1;
      float* out_h = row + d0;
      float* out_r = relief_row + d0;
      std::uint8_t* out_c = coverage_row + d0;
      const std::uint8_t* cover =
          lowered && lowered->coverage.size() == lowered->depth_mm.size() ? lowered->coverage.data() + static_cast<std::size_t>(lj) * tile->tile.width : nullptr;
      for (std::int64_t k = 0; k < count; ++k) out_h[k] = static_cast<float>(q[li0 + k * st] * quantum);
      if (relief)
        for (std::int64_t k = 0; k < count; ++k) out_r[k] = 0.001f * relief[li0 + k * st];
      else
        std::fill(out_r, out_r + count, 0.0f);
      if (cover)
        for (std::int64_t k = 0; k < count; ++k) out_c[k] = cover[li0 + k * st];
      else
        std::fill(out_c, out_c + count, std::uint8_t{0});
      gi = end + 1;
    }
  }
  lv.dirty.push_back(r);
  return true;
}

bool Clipmap::rebuild(std::uint32_t level, std::int64_t origin_i, std::int64_t origin_j, stream::Pager& pager) {
  ClipLevel& lv = levels_[level];
  const IRect w{origin_i, origin_j, origin_i + n() - 1, origin_j + n() - 1};
  if (!fill(level, w, pager)) return false;
  lv.origin_i = origin_i;
  lv.origin_j = origin_j;
  lv.valid = true;
  return true;
}

ClipmapStats Clipmap::update(double x_m, double y_m, double agl_m, stream::Pager& pager) {
  const auto t0 = std::chrono::steady_clock::now();
  ClipmapStats stats;
  std::uint64_t budget = config_.fill_budget_samples;
  bool chain_ok = true;  // every coarser level is at its desired window
  const std::int64_t N = n();
  stats.finest_active = config_.levels - 1;
  for (std::uint32_t l = config_.levels; l-- > 0;) {
    ClipLevel& lv = levels_[l];
    lv.active = false;
    if (!wants_active(l, agl_m)) continue;  // too fine to matter for a high viewer
    if (!chain_ok) {
      ++stats.cropped;
      continue;
    }
    const IRect want = desired_window(l, x_m, y_m);
    const std::int64_t dx = want.x0 - lv.origin_i, dy = want.y0 - lv.origin_j;
    if (lv.valid && dx == 0 && dy == 0) {
      lv.active = true;
      stats.finest_active = l;
      continue;
    }
    // The new samples: the L-shaped strips, or the whole window after a jump.
    std::vector<IRect> strips;
    if (lv.valid && std::abs(dx) < N && std::abs(dy) < N) {
      const IRect old{lv.origin_i, lv.origin_j, lv.origin_i + N - 1, lv.origin_j + N - 1};
      if (dx > 0) strips.push_back({old.x1 + 1, want.y0, want.x1, want.y1});
      if (dx < 0) strips.push_back({want.x0, want.y0, old.x0 - 1, want.y1});
      const std::int64_t cx0 = std::max(want.x0, old.x0), cx1 = std::min(want.x1, old.x1);
      if (dy > 0) strips.push_back({cx0, old.y1 + 1, cx1, want.y1});
      if (dy < 0) strips.push_back({cx0, want.y0, cx1, old.y0 - 1});
    } else {
      strips.push_back(want);
    }
    std::uint64_t cost = 0;
    bool ready = true;
    for (const auto& s : strips) {
      if (s.empty()) continue;
      cost += static_cast<std::uint64_t>(s.width() * s.height());
      ready = ready && resident(l, s, pager);
    }
    if (!ready || cost > budget) {
      // Behind: this level keeps its old window if it still nests in its parent, and every
      // finer level is cropped until this one catches up.
      chain_ok = false;
      bool nests = lv.valid;
      if (nests && l + 1 < config_.levels) {
        const IRect hole = hole_of(lv, levels_[l + 1], n());
        nests = hole.x0 >= 1 && hole.y0 >= 1 && hole.x1 <= N - 2 && hole.y1 <= N - 2;
      }
      lv.active = nests;
      if (nests) stats.finest_active = l;
      else ++stats.cropped;
      continue;
    }
    for (const auto& s : strips) fill(l, s, pager);
    budget -= cost;
    stats.samples_filled += cost;
    lv.origin_i = want.x0;
    lv.origin_j = want.y0;
    lv.valid = true;
    lv.active = true;
    stats.finest_active = l;
    ++stats.levels_moved;
  }
  stats.samples_filled += refill(budget, pager);
  stats.update_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  return stats;
}

void Clipmap::invalidate(const tdb::TileId& id) {
  const std::int64_t T = meta_.tile_size;
  for (std::uint32_t l = 0; l < config_.levels; ++l) {
    if (pyramid_level(l) != id.level) continue;
    // Level samples gi with gi * st inside the tile's pyramid samples [x T, (x + 1) T].
    const std::int64_t st = std::int64_t{1} << (l - id.level);
    const IRect r{(std::int64_t{id.x} * T + st - 1) / st, (std::int64_t{id.y} * T + st - 1) / st, (std::int64_t{id.x} + 1) * T / st,
                  (std::int64_t{id.y} + 1) * T / st};
    refill_[l].push_back(r);
  }
}

std::size_t Clipmap::pending_refills() const {
  std::size_t n = 0;
  for (const auto& r : refill_) n += r.size();
  return n;
}

std::uint64_t Clipmap::refill(std::uint64_t budget, stream::Pager& pager) {
  std::uint64_t filled = 0;
  const std::int64_t N = n();
  for (std::uint32_t l = 0; l < config_.levels; ++l) {
    ClipLevel& lv = levels_[l];
    std::vector<IRect> keep;
    for (const IRect& r : refill_[l]) {
      if (!lv.valid) continue;  // filled whole when it becomes valid
      const IRect in{std::max(r.x0, lv.origin_i), std::max(r.y0, lv.origin_j), std::min(r.x1, lv.origin_i + N - 1), std::min(r.y1, lv.origin_j + N - 1)};
      if (in.empty()) continue;  // outside the window: filled from the new tile as it moves in
      const auto cost = static_cast<std::uint64_t>(in.width() * in.height());
      if (cost > budget || !fill(l, in, pager)) {
        keep.push_back(r);
        continue;
      }
      budget -= cost;
      filled += cost;
    }
    refill_[l] = std::move(keep);
  }
  return filled;
}

std::vector<NeededRegion> Clipmap::needed_regions(double x_m, double y_m, double agl_m) const {
  std::vector<NeededRegion> out;
  for (std::uint32_t l = config_.levels; l-- > 0;) {
    if (!wants_active(l, agl_m)) break;
    const IRect w = desired_window(l, x_m, y_m);
    const double sx = spacing_m(l), sy = meta_.spacing_y_m * std::ldexp(1.0, static_cast<int>(l));
    const double ex = (meta_.width - 1) * meta_.spacing_x_m, ey = (meta_.height - 1) * meta_.spacing_y_m;
    NeededRegion r;
    r.pyramid_level = pyramid_level(l);
    r.x0_m = std::clamp(static_cast<double>(w.x0) * sx, 0.0, ex);
    r.y0_m = std::clamp(static_cast<double>(w.y0) * sy, 0.0, ey);
    r.x1_m = std::clamp(static_cast<double>(w.x1) * sx, 0.0, ex);
    r.y1_m = std::clamp(static_cast<double>(w.y1) * sy, 0.0, ey);
    r.priority = 1e5 + 1e3 * l;  // coarse first
    out.push_back(r);
  }
  return out;
}

float Clipmap::sample(std::uint32_t level, std::int64_t gi, std::int64_t gj) const {
  const std::int64_t N = n();
  return levels_[level].heights[static_cast<std::size_t>(mod(gj, N) * N + mod(gi, N))];
}

float Clipmap::height_half(std::uint32_t level, std::int64_t hx, std::int64_t hy) const {
  const bool ox = (hx & 1) != 0, oy = (hy & 1) != 0;
  if (!ox && !oy) return sample(level, hx / 2, hy / 2);
  if (ox && !oy) return 0.5f * (sample(level, (hx - 1) / 2, hy / 2) + sample(level, (hx + 1) / 2, hy / 2));
  if (!ox && oy) return 0.5f * (sample(level, hx / 2, (hy - 1) / 2) + sample(level, hx / 2, (hy + 1) / 2));
  return 0.5f * (sample(level, (hx - 1) / 2, (hy - 1) / 2) + sample(level, (hx + 1) / 2, (hy + 1) / 2));
}

float Clipmap::blend_alpha(std::uint32_t level, std::int64_t hx, std::int64_t hy) const {
  if (level + 1 >= config_.levels) return 0.0f;
  const ClipLevel& lv = levels_[level];
  const std::int64_t cx2 = 2 * (lv.origin_i + half()), cy2 = 2 * (lv.origin_j + half());
  const std::int64_t d2 = std::max(std::abs(hx - cx2), std::abs(hy - cy2));
  const float a = (static_cast<float>(d2) - static_cast<float>(2 * (half() - tw_))) / static_cast<float>(2 * tw_);
  return std::clamp(a, 0.0f, 1.0f);
}

float Clipmap::vertex_height(std::uint32_t level, std::int64_t hx, std::int64_t hy) const {
  const float zf = height_half(level, hx, hy);
  const float a = blend_alpha(level, hx, hy);
  if (a <= 0.0f) return zf;
  assert((hx & 1) == 0 && (hy & 1) == 0 && "seam midpoints lie inside the blend-free region");
  // A sample of this level is a half-unit of its parent.
  const float zc = height_half(level + 1, hx / 2, hy / 2);
  return zf * (1.0f - a) + zc * a;  // GLSL mix(): exactly zc on the border
}

std::pair<float, float> Clipmap::height_range(std::uint32_t level, const IRect& cells) const {
  constexpr float kInf = std::numeric_limits<float>::infinity();
  const ClipLevel& lv = levels_[level];
  if (!lv.valid) return {-kInf, kInf};
  float lo = kInf, hi = -kInf;
  bool finite = true;
  const std::int64_t N = n();
  // Samples i0..i1 x j0..j1 of a level (toroidal: each row in at most two runs).
  auto take = [&](std::uint32_t l, std::int64_t i0, std::int64_t j0, std::int64_t i1, std::int64_t j1) {
    const std::vector<float>& h = levels_[l].heights;
    for (std::int64_t j = j0; j <= j1; ++j) {
      const std::size_t row = static_cast<std::size_t>(mod(j, N) * N);
      for (std::int64_t i = i0; i <= i1;) {
        const std::int64_t start = mod(i, N), run = std::min(i1 - i + 1, N - start);
        for (std::size_t k = row + static_cast<std::size_t>(start), e = k + static_cast<std::size_t>(run); k < e; ++k) {
          const float z = h[k];
          finite = finite && std::isfinite(z);
          lo = std::min(lo, z), hi = std::max(hi, z);
        }
        i += run;
      }
    }
  };
  const std::int64_t i0 = lv.origin_i + cells.x0, j0 = lv.origin_j + cells.y0, i1 = lv.origin_i + cells.x1, j1 = lv.origin_j + cells.y1;
  take(level, i0, j0, i1, j1);
  if (level + 1 < config_.levels && levels_[level + 1].valid) {
    // A sample (i, j) of this level is the parent's half-unit (i, j): between the parent's samples
    // floor(i / 2) and ceil(i / 2). (A renderer blends toward a parent only where it is filled.)
    auto floor_half = [](std::int64_t v) { return v >= 0 ? v / 2 : -((-v + 1) / 2); };
    take(level + 1, floor_half(i0), floor_half(j0), floor_half(i1 + 1), floor_half(j1 + 1));
  }
  if (!finite || !(lo <= hi)) return {-kInf, kInf};
  // The blend rounds: a mix of two heights may fall an ulp or two outside them.
  const float margin = 1e-6f * std::max(std::abs(lo), std::abs(hi)) + 1e-6f;
  return {lo - margin, hi + margin};
}

std::vector<IRect> Clipmap::take_dirty(std::uint32_t level) {
  std::vector<IRect> out;
  out.swap(levels_[level].dirty);
  return out;
}

CameraOrigin camera_origin(const tdb::WorldMeta& meta, double x_m, double y_m) {
  const double hsx = meta.spacing_x_m / 2, hsy = meta.spacing_y_m / 2;
  CameraOrigin c;
  c.hx = static_cast<std::int64_t>(std::floor(x_m / hsx));
  c.hy = static_cast<std::int64_t>(std::floor(y_m / hsy));
  c.fx_m = x_m - static_cast<double>(c.hx) * hsx;
  c.fy_m = y_m - static_cast<double>(c.hy) * hsy;
  return c;
}

std::pair<float, float> relative_xy(const tdb::WorldMeta& meta, const CameraOrigin& cam, std::int64_t hx, std::int64_t hy) {
  const float hsx = static_cast<float>(meta.spacing_x_m / 2), hsy = static_cast<float>(meta.spacing_y_m / 2);
  return {static_cast<float>(hx - cam.hx) * hsx - static_cast<float>(cam.fx_m),
          static_cast<float>(hy - cam.hy) * hsy - static_cast<float>(cam.fy_m)};
}

IRect hole_of(const ClipLevel& fine, const ClipLevel& coarse, std::uint32_t n) {
  const std::int64_t x0 = fine.origin_i / 2 - coarse.origin_i, y0 = fine.origin_j / 2 - coarse.origin_j;
  const std::int64_t h = (n - 1) / 2;
  return {x0, y0, x0 + h, y0 + h};
}

LevelMesh build_level_mesh(std::uint32_t n, const std::optional<IRect>& hole) {
  LevelMesh m;
  const auto N = static_cast<std::int64_t>(n);
  // The grid's rows are numbered S apart, S >= N: a software rasteriser's vertex cache is small
  // and direct-mapped on the index (Mesa's draw module, used by llvmpipe: 256 slots, index mod
  // 256, cleared every 1,024 indices), and with S = 255 the row above a vertex lands one slot
  // below it, so every cell shades its corners again (3.25 shadings a cell, against 1.26 with
  // rows a block's width apart in the slots). Where N's own rows already fall at least a block
  // row apart in the slots, S = N; else the next S that does. A block row over half the slots
  // cannot be kept whole: S = 128 in the slots then keeps at least a cell's corners apart. The
  // extra vertices of a row repeat its last one (never indexed; a level's capture reads valid
  // positions).
  constexpr std::int64_t kSlots = 256;
  const std::int64_t row_vertices = (N - 1 + LevelMesh::kBlocks - 1) / LevelMesh::kBlocks + 1;
  const std::int64_t apart = std::min(row_vertices, kSlots / 2);
  std::int64_t S = N;
  if (const std::int64_t r = N % kSlots; r < apart || r > kSlots - apart) S = N + ((apart - r) % kSlots + kSlots) % kSlots;
  m.vertices.reserve(static_cast<std::size_t>(2 * S * N + 8 * N));
  for (std::int64_t j = 0; j < N; ++j)
    for (std::int64_t i = 0; i < S; ++i) {
      m.vertices.push_back(static_cast<std::int32_t>(2 * std::min(i, N - 1)));
      m.vertices.push_back(static_cast<std::int32_t>(2 * j));
    }
  auto grid = [&](std::int64_t i, std::int64_t j) { return static_cast<std::uint32_t>(j * S + i); };
  auto add_vertex = [&](std::int64_t hx, std::int64_t hy) {
    m.vertices.push_back(static_cast<std::int32_t>(hx));
    m.vertices.push_back(static_cast<std::int32_t>(hy));
    return static_cast<std::uint32_t>(m.vertices.size() / 2 - 1);
  };
  auto tri = [&](std::uint32_t a, std::uint32_t b, std::uint32_t c) { m.indices.insert(m.indices.end(), {a, b, c}); };
  const std::int64_t cells = N - 1, B = LevelMesh::kBlocks;
  for (std::int64_t by = 0; by < B; ++by)
    for (std::int64_t bx = 0; bx < B; ++bx) {
      LevelMesh::Block block;
      block.first = static_cast<std::uint32_t>(m.indices.size());
      block.cells = {bx * cells / B, by * cells / B, (bx + 1) * cells / B, (by + 1) * cells / B};
      for (std::int64_t j = block.cells.y0; j < block.cells.y1; ++j)
        for (std::int64_t i = block.cells.x0; i < block.cells.x1; ++i) {
      const std::uint32_t sw = grid(i, j), se = grid(i + 1, j), ne = grid(i + 1, j + 1), nw = grid(i, j + 1);
      if (hole) {
        const IRect& h = *hole;
        const bool in_x = i >= h.x0 && i + 1 <= h.x1, in_y = j >= h.y0 && j + 1 <= h.y1;
        if (in_x && in_y) continue;  // the finer level covers this cell
        // A cell edge on the hole's border gets its midpoint (the finer level has a vertex
        // there), and the cell becomes a fan from it over the other corners. Edges are
        // numbered from corner e to corner e+1 of (sw, se, ne, nw): south, east, north, west.
        int edge = -1;
        std::int64_t mx = 0, my = 0;
        if (in_x && j == h.y1) edge = 0, mx = 2 * i + 1, my = 2 * j;
        else if (in_y && i + 1 == h.x0) edge = 1, mx = 2 * i + 2, my = 2 * j + 1;
        else if (in_x && j + 1 == h.y0) edge = 2, mx = 2 * i + 1, my = 2 * j + 2;
        else if (in_y && i == h.x1) edge = 3, mx = 2 * i, my = 2 * j + 1;
        if (edge >= 0) {
          const std::uint32_t corner[4] = {sw, se, ne, nw};
          const std::uint32_t mid = add_vertex(mx, my);
          for (int k = 1; k <= 3; ++k) tri(mid, corner[(edge + k) % 4], corner[(edge + k + 1) % 4]);
          continue;
        }
      }
      tri(sw, se, ne);
      tri(sw, ne, nw);
        }
      block.count = static_cast<std::uint32_t>(m.indices.size()) - block.first;
      m.blocks.push_back(block);
    }
  return m;
}

}  // namespace furrow::lod

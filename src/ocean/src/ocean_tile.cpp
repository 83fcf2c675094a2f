#include "furrow/ocean/ocean_tile.h"

#include <cmath>
#include <cstdio>
#include <cstring>

#include "furrow/terrain_db/envelope.h"
#include "furrow/terrain_db/world.h"

namespace furrow::ocean {
namespace {

constexpr std::size_t kPayloadBytes = 64;
Error corrupt(const std::string& m) { return make_error(ErrorCode::kCorrupt, "ocean tile: " + m); }

}  // namespace

Status check_sea_state(const SeaState& s) {
  auto bad = [](const std::string& m) { return make_error(ErrorCode::kInvalidArgument, m); };
  if (static_cast<int>(s.spectrum) < 0 || static_cast<int>(s.spectrum) > 3) return bad("unknown spectrum");
  // What older worlds stored (decoded and sailed as they are); new tiles also pass check_wave_shape.
  if (!(s.tp_s > 0 && s.tp_s < 100)) return bad("the period must be in (0, 100) s");
  if (!(s.hs_m > 0 && s.hs_m < 50)) return bad("the wave height must be in (0, 50) m");
  if (!(s.gamma >= 1 && s.gamma <= 10)) return bad("JONSWAP's gamma must be in [1, 10]");
  if (!std::isfinite(s.direction_deg) || std::abs(s.direction_deg) > 3600) return bad("the direction must be finite degrees");
  if (!(s.spreading_s >= 0 && s.spreading_s <= 100)) return bad("the spreading must be in [0, 100]");
  return Status::Ok();
}

Result<std::vector<std::uint8_t>> encode_ocean_tile(const OceanTile& t) {
  FURROW_TRY(check_sea_state(t.sea));
  FURROW_TRY(check_wave_shape(t.sea.tp_s, t.sea.hs_m));
  if (!(std::hypot(t.current_x_mps, t.current_y_mps) < 10)) return make_error(ErrorCode::kInvalidArgument, "the current must be under 10 m/s");
  std::uint8_t raw[kPayloadBytes] = {};
  raw[0] = static_cast<std::uint8_t>(t.sea.spectrum);
  const double v[7] = {t.sea.hs_m, t.sea.tp_s, t.sea.gamma, t.sea.direction_deg, t.sea.spreading_s, t.current_x_mps, t.current_y_mps};
  for (std::size_t k = 0; k < 7; ++k) tdb::le::put_f64(raw + 8 + 8 * k, v[k]);
  return tdb::seal_envelope(tdb::Layer::kOcean, kOceanTileVersion, {}, {raw, kPayloadBytes});
}

Result<OceanTile> decode_ocean_tile(std::span<const std::uint8_t> blob) {
  if (!tdb::is_envelope(blob)) return corrupt("not a furrow layer blob");
  auto e = tdb::read_envelope(blob, {tdb::Layer::kOcean, "ocean tile", kOceanTileVersion, kPayloadBytes});
  if (!e) return e.error();
  if (!e->layer_header.empty()) return corrupt("unexpected layer header");
  if (e->raw_bytes != kPayloadBytes) return corrupt("payload of the wrong size");
  auto raw = tdb::unpack_payload(*e, "ocean tile");
  if (!raw) return raw.error();
  if ((*raw)[0] > 3) return corrupt("unknown spectrum");
  for (std::size_t k = 1; k < 8; ++k)
    if ((*raw)[k] != 0) return corrupt("padding is not zero");
  OceanTile t;
  t.sea.spectrum = static_cast<Spectrum>((*raw)[0]);
  double v[7];
  for (std::size_t k = 0; k < 7; ++k) v[k] = tdb::le::get_f64(raw->data() + 8 + 8 * k);
  t.sea.hs_m = v[0], t.sea.tp_s = v[1], t.sea.gamma = v[2], t.sea.direction_deg = v[3], t.sea.spreading_s = v[4];
  t.current_x_mps = v[5], t.current_y_mps = v[6];
  if (auto st = check_sea_state(t.sea); !st) return corrupt(st.error().message);
  if (!(std::hypot(t.current_x_mps, t.current_y_mps) < 10)) return corrupt("current out of range");
  return t;
}

Status register_ocean_layer(tdb::LayerRegistry& registry) {
  tdb::LayerCodec c;
  c.id = tdb::Layer::kOcean;
  c.name = "ocean";
  c.newest_version = kOceanTileVersion;
  c.decode = [](std::span<const std::uint8_t> blob) -> Status {
    auto t = decode_ocean_tile(blob);
    if (!t) return std::move(t).error();
    return Status::Ok();
  };
  c.check = [](std::span<const std::uint8_t> blob, const tdb::LayerCheckContext& ctx) -> Status {
    if (ctx.id.level != 0) return corrupt("ocean tiles belong to level 0");
    auto t = decode_ocean_tile(blob);
    if (!t) return std::move(t).error();
    auto h = ctx.height();
    if (!h) return std::move(h).error();
    if (h->min_m() > ctx.meta.sea_level_m) return corrupt("its height tile lies above the sea everywhere");
    return Status::Ok();
  };
  c.describe = [](std::span<const std::uint8_t> blob) -> std::string {
    auto t = decode_ocean_tile(blob);
    if (!t) return t.error().message;
    char line[160];
    std::snprintf(line, sizeof line, "v%u, %s Hs %.2f m Tp %.1f s toward %.0f deg", tdb::blob_version(blob), to_string(t->sea.spectrum), t->sea.hs_m,
                  t->sea.tp_s, t->sea.direction_deg);
    return line;
  };
  return registry.add(std::move(c));
}

}  // namespace furrow::ocean

// furrow db sea DB --waves SPEC [--direction DEG] [--spreading S] [--current VX,VY] [--tile L/X/Y]:
// writes the ocean layer's sea states (src/ocean) for every ocean and coast tile of level 0, or
// for one, in one transaction; with --raster HS_TP_DIR.tif, each tile's Hs, Tp and direction
// from the raster under its centre.

#include <cmath>
#include <cstdio>

#include "commands.h"
#include "furrow/ocean/ocean_tile.h"
#include "furrow/preprocess/raster.h"
#include "furrow/terrain_db/database.h"

namespace furrow::cli {

void add_sea_command(CLI::App& db, Outcome& outcome) {
  struct Args {
    std::string db, waves, tile, current = "0,0", raster;
    double direction = 0, spreading = 0;
    bool json = false;
  };
  auto a = std::make_shared<Args>();
  CLI::App* cmd = db.add_subcommand("sea", "Set the sea state of the world's ocean and coast tiles (the ocean layer)");
  cmd->add_option("DB", a->db, "World database (opened read-write)")->required();
  cmd->add_option("--waves", a->waves, "regular:PERIOD:AMPLITUDE, jonswap:HS:TP[:GAMMA], pm:HS:TP or ittc:HS:TP")->required();
  cmd->add_option("--direction", a->direction, "Where the waves travel toward, counter-clockwise from east [deg]")->capture_default_str();
  cmd->add_option("--spreading", a->spreading, "cos^2s directional spreading exponent s (0: long-crested)")->capture_default_str();
  cmd->add_option("--current", a->current, "Surface current VX,VY [m/s]")->capture_default_str();
  cmd->add_option("--tile", a->tile, "Only this level-0 tile (0/X/Y)");
  cmd->add_option("--raster", a->raster, "Sea states per tile from a raster of three bands, Hs [m], Tp [s] and direction [deg], read under each "
                                         "tile's centre (GDAL; in the world's CRS or reprojected); tiles outside it or on nodata keep --waves");
  cmd->add_flag("--json", a->json, "Print figures as JSON");
  cmd->callback([a, &outcome] {
    auto run = [&]() -> Result<nlohmann::json> {
      auto sea = ocean::parse_sea_state(a->waves);
      if (!sea) return sea.error();
      sea->direction_deg = a->direction;
      sea->spreading_s = a->spreading;
      ocean::OceanTile tile;
      tile.sea = *sea;
      auto current = parse_wind(a->current);  // the same VX,VY form
      if (!current) return make_error(ErrorCode::kInvalidArgument, "--current must be VX,VY in m/s");
      tile.current_x_mps = current->first;
      tile.current_y_mps = current->second;
      auto blob = ocean::encode_ocean_tile(tile);
      if (!blob) return blob.error();
      std::optional<tdb::TileId> only;
      if (!a->tile.empty()) {
        auto id = tdb::parse_tile_id(a->tile);
        if (!id) return id.error();
        if (id->level != 0) return make_error(ErrorCode::kInvalidArgument, "--tile: sea states belong to level-0 tiles");
        only = *id;
      }
      auto world = tdb::TerrainDb::open(a->db, tdb::OpenMode::kReadWrite);
      if (!world) return world.error();
      std::vector<tdb::TileWrite> writes;
      std::uint64_t terrain = 0;
      FURROW_TRY(world->for_each_tile(tdb::Layer::kHeight, 0u, [&](const tdb::TileInfo& info) -> Status {
        if (only && !(info.id == *only)) return Status::Ok();
        if (info.kind == tdb::TileKind::kTerrain) {
          ++terrain;
          return Status::Ok();
        }
        tdb::TileWrite w;
        w.layer = tdb::Layer::kOcean;
        w.id = info.id;
        w.kind = info.kind;
        w.blob = *blob;
        writes.push_back(std::move(w));
        return Status::Ok();
      }));
      // --raster: each tile's Hs, Tp and direction from the pixel under its centre.
      std::uint64_t from_raster = 0;
      if (!a->raster.empty() && !writes.empty()) {
        const tdb::WorldMeta& m = world->meta();
        const tdb::LevelGrid g = world->grid(0);
        std::vector<std::array<double, 2>> centres;
        for (const auto& w : writes)
          centres.push_back({(g.tile_first(w.id.x) + (g.tile_width(w.id.x) - 1) / 2.0) * m.spacing_x_m,
                             (g.tile_first(w.id.y) + (g.tile_height(w.id.y) - 1) / 2.0) * m.spacing_y_m});
        auto values = pre::sample_raster(a->raster, m, centres, 3);
        if (!values) return values.error();
        for (std::size_t k = 0; k < writes.size(); ++k) {
          if (!(*values)[k]) continue;
          ocean::OceanTile t = tile;
          t.sea.hs_m = (*(*values)[k])[0];
          t.sea.tp_s = (*(*values)[k])[1];
          t.sea.direction_deg = (*(*values)[k])[2];
          auto b = ocean::encode_ocean_tile(t);
          if (!b) return make_error(ErrorCode::kInvalidArgument, a->raster + " at tile " + writes[k].id.to_string() + ": " + b.error().message);
          writes[k].blob = std::move(*b);
          ++from_raster;
        }
      }
      if (only && writes.empty())
        return make_error(ErrorCode::kInvalidArgument, terrain > 0 ? "--tile " + a->tile + " lies above the sea everywhere (a terrain tile)"
                                                                   : "--tile " + a->tile + " is not a level-0 tile of the world");
      if (writes.empty()) return make_error(ErrorCode::kInvalidArgument, "the world has no ocean or coast tiles (sea level " + std::to_string(world->meta().sea_level_m) + " m)");
      FURROW_TRY(world->write_tiles(writes));
      return nlohmann::json{{"tiles_written", writes.size()}, {"tiles_from_raster", from_raster}, {"spectrum", ocean::to_string(sea->spectrum)}, {"hs_m", sea->hs_m},
                            {"tp_s", sea->tp_s}, {"direction_deg", sea->direction_deg}, {"spreading", sea->spreading_s}};
    };
    auto j = run();
    if (!j) return void(outcome.exit_code = fail(j.error()));
    if (a->json) return print_json(*j);
    std::printf("%llu ocean tiles: %s Hs %.2f m, Tp %.1f s\n", (*j)["tiles_written"].get<unsigned long long>(), (*j)["spectrum"].get<std::string>().c_str(),
                (*j)["hs_m"].get<double>(), (*j)["tp_s"].get<double>());
  });
}

}  // namespace furrow::cli

// furrow db soil (the soil map layer) and furrow db mesh (a tile's stitched mesh through assimp).

#include <charconv>
#include <cmath>
#include <map>
#include <memory>
#include <sstream>

#include "commands.h"
#include "furrow/preprocess/raster.h"
#include "furrow/terramechanics/soil_map.h"
#include "furrow/terrain_db/database.h"
#include "furrow/terrain_db/grid_layers.h"
#include "furrow/tracks/mesh_check.h"
#include "furrow/tracks/mesh_io.h"
#include "furrow/tracks/tile_export.h"
#include "furrow/tracks/track_tile.h"
#include "progress.h"

namespace furrow::cli {
namespace {

// "1=grass,2=sand": codes to soil names (each a soil furrow knows).
Result<std::map<std::int64_t, std::string>> parse_classes(const std::string& s) {
  std::map<std::int64_t, std::string> out;
  std::istringstream in(s);
  for (std::string item; std::getline(in, item, ',');) {
    const auto eq = item.find('=');
    std::int64_t code = 0;
    const char* b = item.data();
    if (eq == std::string::npos || std::from_chars(b, b + eq, code).ptr != b + eq)
      return make_error(ErrorCode::kInvalidArgument, "--classes item '" + item + "' is not CODE=SOIL");
    const std::string soil = item.substr(eq + 1);
    if (!terra::find_soil(soil)) return make_error(ErrorCode::kInvalidArgument, "--classes: unknown soil '" + soil + "'");
    out[code] = soil;
  }
  if (out.empty()) return make_error(ErrorCode::kInvalidArgument, "--classes is empty");
  return out;
}

}  // namespace

Status check_soil_args(const SoilArgs& a) {
  if (!a.tile.empty() == a.tile_soil.empty()) return make_error(ErrorCode::kInvalidArgument, "--tile and --soil go together");
  if (!a.raster.empty() == a.classes.empty()) return make_error(ErrorCode::kInvalidArgument, "--raster and --classes go together");
  if (!a.set_default.empty() && !terra::find_soil(a.set_default))
    return make_error(ErrorCode::kInvalidArgument, "unknown default soil '" + a.set_default + "' (grass, mud, sand, snow, or a row of Wong's table)");
  if (!a.tile_soil.empty() && !terra::find_soil(a.tile_soil)) return make_error(ErrorCode::kInvalidArgument, "--soil: unknown soil '" + a.tile_soil + "'");
  if (!a.rule.empty())
    if (auto r = terra::SoilRule::parse(a.rule); !r) return std::move(r).error();
  if (!a.classes.empty())
    if (auto c = parse_classes(a.classes); !c) return std::move(c).error();
  return Status::Ok();
}

Result<nlohmann::json> run_soil(const SoilArgs& a) {
  const int modes = !a.set_default.empty() + !a.rule.empty() + !a.tile.empty() + !a.raster.empty();
  if (modes == 0) return make_error(ErrorCode::kInvalidArgument, "say what to do: --default, --rule, --tile with --soil, or --raster with --classes");
  if (auto st = check_soil_args(a); !st) return std::move(st).error();
  std::optional<terra::SoilRule> rule;
  if (!a.rule.empty()) {
    auto r = terra::SoilRule::parse(a.rule);
    if (!r) return std::move(r).error();
    rule = std::move(*r);
  }
  std::map<std::int64_t, std::string> classes;
  if (!a.classes.empty()) {
    auto c = parse_classes(a.classes);
    if (!c) return std::move(c).error();
    classes = std::move(*c);
  }
  nlohmann::json j = {{"db", a.db}};
  auto db = tdb::TerrainDb::open(a.db, tdb::OpenMode::kReadWrite);
  if (!db) return std::move(db).error();
  if (!a.set_default.empty()) {
    if (auto st = db->set_meta_value("default_soil", a.set_default); !st) return std::move(st).error();
    j["default_soil"] = a.set_default;
  }
  const std::string default_soil = db->meta().default_soil;
  std::map<std::string, std::uint64_t> cells;
  std::uint64_t tiles = 0;
  auto add = [&](const terra::SoilWriteReport& r) {
    tiles += r.tiles_written;
    for (const auto& [k, v] : r.cells_by_soil) cells[k] += v;
  };
  if (rule) {
    Progress bar("soil", !a.json);
    auto r = terra::write_soil_from_rule(*db, *rule, [&](std::uint64_t done, std::uint64_t total) { bar.update(done, total); });
    bar.finish();
    if (!r) return std::move(r).error();
    add(*r);
  }
  if (!a.tile.empty()) {
    auto id = tdb::parse_tile_id(a.tile);
    if (!id) return std::move(id).error();
    auto r = terra::write_uniform_soil(*db, *id, a.tile_soil);
    if (!r) return make_error(r.error().code, "--tile: " + r.error().message);
    add(*r);
  }
  if (!a.raster.empty()) {
    Progress bar("soil", !a.json);
    pre::SoilRasterOptions o;
    o.classes = classes;
    o.default_soil = default_soil;
    o.progress = [&](std::uint64_t d, std::uint64_t t) { bar.update(d, t); };
    auto r = pre::write_soil_from_raster(a.db, a.raster, o);
    bar.finish();
    if (!r) return std::move(r).error();
    tiles += r->tiles_written;
    for (const auto& [k, v] : r->cells_by_soil) cells[k] += v;
    j["cells_from_raster"] = r->cells_from_raster;
    j["cells_default"] = r->cells_default;
    // Almost always the wrong raster or CRS: say so rather than report tiles written.
    if (r->cells_from_raster == 0)
      return make_error(ErrorCode::kInvalidArgument, "no cell of the world took a class from " + a.raster +
                                                         " (it lies outside the world, is all nodata, or holds only codes --classes does not map); the world's cells keep the default soil");
  }
  j["tiles_written"] = tiles;
  j["cells_by_soil"] = cells;
  return j;
}

namespace {

struct MeshArgs {
  std::string db, tile, out;
  bool tracks_only = false, world_origin = false, json = false;
};

Result<nlohmann::json> run_mesh(const MeshArgs& a) {
  if (tracks::exporter_for(a.out).empty())
    return make_error(ErrorCode::kInvalidArgument, a.out + ": unknown mesh format (.obj, .ply, .gltf, .glb, .stl)");
  auto id = tdb::parse_tile_id(a.tile);
  if (!id) return std::move(id).error();
  auto db = tdb::TerrainDb::open(a.db);
  if (!db) return std::move(db).error();
  auto surface = tracks::read_tile_surface(*db, *id);
  if (!surface) return std::move(surface).error();
  auto w = tracks::write_tile_surface(*surface, a.out, a.world_origin, a.tracks_only);
  if (!w) return std::move(w).error();
  return nlohmann::json{{"path", a.out},
                        {"tile", a.tile},
                        {"vertices", w->vertices},
                        {"triangles", w->triangles},
                        {"stitched_triangles", surface->stitched_triangles()},
                        {"resolution_m", surface->resolution_m},
                        {"edges_left_long", surface->edges_left_long},
                        {"positions", tracks::to_string(w->precision)},
                        {"frame", !a.world_origin ? "tile" : surface->crs ? "crs" : "world"},
                        {"origin_x_m", a.world_origin ? surface->placed_x : 0.0},
                        {"origin_y_m", a.world_origin ? surface->placed_y : 0.0}};
}

}  // namespace

void add_soil_command(CLI::App& db, Outcome& outcome) {
  auto a = std::make_shared<SoilArgs>();
  CLI::App* cmd = db.add_subcommand("soil", "Set the soil map: the world's default, a rule on height and slope, one tile, or a raster");
  cmd->add_option("DB", a->db, "World database (opened read-write)")->required();
  cmd->add_option("--default", a->set_default, "The world's default soil (cells without a soil tile); any soil may be SOIL@DEPTH: a layer DEPTH m deep over a firm base");
  cmd->add_option("--rule", a->rule, "Per cell, first match wins: \"snow:height>800, grass:slope<0.15&height>20, sand\"");
  cmd->add_option("--tile", a->tile, "One level-0 tile LEVEL/X/Y (with --soil)");
  cmd->add_option("--soil", a->tile_soil, "The soil for --tile");
  cmd->add_option("--raster", a->raster, "A raster of integer class codes (GDAL), in the world's CRS (with --classes)");
  cmd->add_option("--classes", a->classes, "Codes to soils: \"1=grass,2=mud,3=sand,4=snow\"");
  cmd->add_flag("--json", a->json, "Print figures as JSON");
  cmd->callback([a, &outcome] {
    auto j = run_soil(*a);
    if (!j) return void(outcome.exit_code = fail(j.error()));
    if (a->json) print_json(*j);
    else std::printf("%s: %llu soil tiles written\n", a->db.c_str(), (*j)["tiles_written"].get<unsigned long long>());
  });
}

void add_tile_mesh_command(CLI::App& db, Outcome& outcome) {
  auto a = std::make_shared<MeshArgs>();
  CLI::App* cmd = db.add_subcommand("mesh", "A level-0 tile's mesh with its stitched tracks, through assimp (OBJ, PLY, glTF, STL)");
  cmd->add_option("DB", a->db, "World database")->required();
  cmd->add_option("TILE", a->tile, "Level-0 tile LEVEL/X/Y, as furrow drive's tile_hashes name it")->required();
  cmd->add_option("OUT", a->out, "Output mesh (.obj, .ply, .gltf, .glb, .stl)")->required();
  cmd->add_flag("--tracks-only", a->tracks_only, "Only the stitched triangles (the cells the tracks cut)");
  cmd->add_flag("--world-origin", a->world_origin,
               "Place the mesh at the tile's corner in the world's CRS (metres; else the world's frame): OBJ and PLY hold doubles, "
               "glTF a local mesh under translated nodes (default: relative to the tile's south-west corner)");
  cmd->add_flag("--json", a->json, "Print figures as JSON");
  cmd->callback([a, &outcome] {
    auto j = run_mesh(*a);
    if (!j) return void(outcome.exit_code = fail(j.error()));
    if (a->json) print_json(*j);
    else std::printf("%s: %llu triangles (%llu stitched)\n", a->out.c_str(), (*j)["triangles"].get<unsigned long long>(),
                     (*j)["stitched_triangles"].get<unsigned long long>());
  });
}

}  // namespace furrow::cli

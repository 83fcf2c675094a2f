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
#include "furrow/tracks/track_tile.h"
#include "progress.h"

namespace furrow::cli {
namespace {

Result<tdb::TileId> parse_tile(const std::string& s) {
  tdb::TileId id;
  char a = 0, b = 0;
  std::istringstream in(s);
  if (!(in >> id.level >> a >> id.x >> b >> id.y) || a != '/' || b != '/' || in.peek() != EOF)
    return make_error(ErrorCode::kInvalidArgument, "tile '" + s + "' is not LEVEL/X/Y");
  return id;
}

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
  {
    auto db = tdb::TerrainDb::open(a.db, tdb::OpenMode::kReadWrite);
    if (!db) return std::move(db).error();
    if (!a.set_default.empty()) {
      if (auto st = db->set_meta_value("default_soil", a.set_default); !st) return std::move(st).error();
      j["default_soil"] = a.set_default;
    }
  }
  auto db = tdb::TerrainDb::open(a.db, tdb::OpenMode::kReadWrite);  // reopened: the default may have changed
  if (!db) return std::move(db).error();
  const std::string default_soil = db->meta().default_soil;
  const tdb::LevelGrid g = db->grid(0);
  std::map<std::string, std::uint64_t> cells;
  std::uint64_t tiles = 0;
  if (rule) {
    Progress bar("soil", !a.json);
    for (std::uint32_t ty = 0; ty < g.tiles_y; ++ty) {
      std::vector<tdb::TileWrite> writes;
      for (std::uint32_t tx = 0; tx < g.tiles_x; ++tx) {
        const tdb::TileId id{0, tx, ty};
        auto h = db->read_height(id);
        if (!h) return std::move(h).error();
        if (h->width < 2 || h->height < 2) continue;
        const tdb::SoilTile t = terra::soil_tile_from_rule(*rule, *h, db->meta().spacing_x_m, default_soil);
        for (std::uint32_t cj = 0; cj < t.cells_y; ++cj)
          for (std::uint32_t ci = 0; ci < t.cells_x; ++ci) ++cells[t.soil_at(ci, cj)];
        auto blob = tdb::encode_soil_tile(t);
        if (!blob) return std::move(blob).error();
        writes.push_back({tdb::Layer::kSoil, id, tdb::TileKind::kTerrain, 0, 0, std::move(*blob)});
      }
      if (auto st = db->write_tiles(writes); !st) return std::move(st).error();
      tiles += writes.size();
      bar.update(ty + 1, g.tiles_y);
    }
    bar.finish();
  }
  if (!a.tile.empty()) {
    auto id = parse_tile(a.tile);
    if (!id) return std::move(id).error();
    if (id->level != 0 || !g.contains(*id)) return make_error(ErrorCode::kInvalidArgument, "--tile " + a.tile + " is not a level-0 tile of this world");
    const std::uint32_t cx = g.tile_width(id->x) - 1, cy = g.tile_height(id->y) - 1;
    if (cx == 0 || cy == 0) return make_error(ErrorCode::kInvalidArgument, "--tile " + a.tile + " has no cells");
    auto blob = tdb::encode_soil_tile(terra::uniform_soil_tile(cx, cy, a.tile_soil));
    if (!blob) return std::move(blob).error();
    const tdb::TileWrite w{tdb::Layer::kSoil, *id, tdb::TileKind::kTerrain, 0, 0, std::move(*blob)};
    if (auto st = db->write_tiles({&w, 1}); !st) return std::move(st).error();
    cells[a.tile_soil] += std::uint64_t{cx} * cy;
    ++tiles;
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
  auto id = parse_tile(a.tile);
  if (!id) return std::move(id).error();
  auto db = tdb::TerrainDb::open(a.db);
  if (!db) return std::move(db).error();
  if (id->level != 0 || !db->grid(0).contains(*id)) return make_error(ErrorCode::kInvalidArgument, "tile " + a.tile + " is not a level-0 tile of this world");
  auto h = db->read_height(*id);
  if (!h) return std::move(h).error();
  const std::vector<float> heights = tracks::tile_heights_m(*h);
  tracks::TriMesh mesh;
  std::uint64_t stitched = 0;
  double resolution = 0;
  auto blob = db->read_blob(tdb::Layer::kTracks, *id);
  if (blob) {
    auto tile = tracks::decode_track_tile(*blob);
    if (!tile) return make_error(tile.error().code, "tracks tile " + a.tile + ": " + tile.error().message);
    if (tile->cells + 1 != h->width || h->width != h->height)
      return make_error(ErrorCode::kCorrupt, "tracks tile " + a.tile + " does not match its height tile (db verify names such tiles)");
    tracks::TileMesh tm = tracks::tile_mesh(*tile, heights);  // refined to the tile's resolution
    resolution = tile->refine_m;
    if (a.tracks_only) {
      // The stitched triangles only (the cells the tracks cut), with their vertices.
      std::vector<std::uint32_t> remap(tm.mesh.vertices.size(), ~0u);
      for (std::size_t t = 0; t < tm.mesh.triangles.size(); ++t) {
        if (tm.label[t] == 0) continue;
        std::array<std::uint32_t, 3> tri{};
        for (std::size_t k = 0; k < 3; ++k) {
          std::uint32_t& v = remap[tm.mesh.triangles[t][k]];
          if (v == ~0u) v = static_cast<std::uint32_t>(mesh.vertices.size()), mesh.vertices.push_back(tm.mesh.vertices[tm.mesh.triangles[t][k]]);
          tri[k] = v;
        }
        mesh.triangles.push_back(tri);
      }
    } else {
      mesh = std::move(tm.mesh);
    }
    for (std::uint8_t l : tm.label) stitched += l != 0;
  } else if (blob.error().code != ErrorCode::kNotFound) {
    return std::move(blob).error();
  } else if (a.tracks_only) {
    return make_error(ErrorCode::kNotFound, "tile " + a.tile + " has no tracks (drive over it first: furrow drive)");
  } else {
    const auto& m = db->meta();
    const tdb::LevelGrid g = db->grid(0);
    mesh = tracks::grid_mesh(heights, h->width, h->height, m.spacing_x_m, m.spacing_y_m, g.tile_first(id->x) * m.spacing_x_m,
                             g.tile_first(id->y) * m.spacing_y_m);
  }
  // Local to the tile's south-west corner unless asked otherwise: assimp's formats hold floats.
  const auto& m = db->meta();
  const tdb::LevelGrid g = db->grid(0);
  const double ox = a.world_origin ? 0 : g.tile_first(id->x) * m.spacing_x_m, oy = a.world_origin ? 0 : g.tile_first(id->y) * m.spacing_y_m;
  for (auto& v : mesh.vertices) v.x -= ox, v.y -= oy;
  // The file holds floats: flip what rounding to them would turn over, then check what is written.
  std::vector<std::uint8_t> labels;
  const std::uint64_t flipped = tracks::repair_for_output(mesh, labels, tracks::StitchOptions{});
  tracks::TriMesh as_written = mesh;
  for (auto& v : as_written.vertices) v = {static_cast<float>(v.x), static_cast<float>(v.y), static_cast<float>(v.z)};
  if (!a.tracks_only) {
    const std::uint32_t w = g.tile_width(id->x), hh = g.tile_height(id->y);  // partial at the world's east and north edges
    const auto rep = tracks::check_height_field(
        as_written, tracks::border_edges(tracks::grid_mesh(std::vector<float>(std::size_t{w} * hh, 0.f), w, hh, m.spacing_x_m, m.spacing_y_m,
                                                           a.world_origin ? g.tile_first(id->x) * m.spacing_x_m : 0,
                                                           a.world_origin ? g.tile_first(id->y) * m.spacing_y_m : 0)));
    if (!rep.ok) return make_error(ErrorCode::kCorrupt, "tile " + a.tile + ": the mesh as written (32-bit floats) fails the check: " + rep.message);
  }
  if (auto st = tracks::write_mesh(mesh, a.out); !st) return std::move(st).error();
  return nlohmann::json{{"path", a.out},
                        {"tile", a.tile},
                        {"vertices", mesh.vertices.size()},
                        {"triangles", mesh.triangles.size()},
                        {"stitched_triangles", stitched},
                        {"resolution_m", resolution},
                        {"slivers_flipped", flipped},
                        {"origin_x_m", ox},
                        {"origin_y_m", oy}};
}

}  // namespace

void add_soil_command(CLI::App& db, Outcome& outcome) {
  auto a = std::make_shared<SoilArgs>();
  CLI::App* cmd = db.add_subcommand("soil", "Set the soil map: the world's default, a rule on height and slope, one tile, or a raster");
  cmd->add_option("DB", a->db, "World database (opened read-write)")->required();
  cmd->add_option("--default", a->set_default, "The world's default soil (cells without a soil tile)");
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
  cmd->add_flag("--world-origin", a->world_origin, "World coordinates (default: relative to the tile's south-west corner)");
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

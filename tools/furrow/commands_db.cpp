// furrow db synth | import | info | verify | push | pull | export, and furrow height.

#include <cmath>
#include <filesystem>
#include <memory>
#include <optional>

#include <algorithm>
#include <array>
#include <map>

#include <set>

#include "commands.h"
#include "furrow/terramechanics/soil_map.h"
#include "furrow/tracks/track_tile.h"
#include "furrow/preprocess/raster.h"
#include "furrow/dust/deposit.h"
#include "furrow/ocean/ocean_tile.h"
#include "furrow/vehicles/trail.h"
#include "furrow/preprocess/synth.h"
#include "furrow/terrain_db/copy.h"
#include "furrow/terrain_db/database.h"
#include "furrow/terrain_db/format.h"
#include "furrow/terrain_db/pipeline.h"
#include "furrow/terrain_db/verify.h"
#include "progress.h"

namespace furrow::cli {

using nlohmann::json;

const tdb::LayerRegistry& world_layers() {
  static const tdb::LayerRegistry registry = [] {
    tdb::LayerRegistry r = tdb::LayerRegistry::core();
    (void)tracks::register_tracks_layer(r);  // fails only on a duplicate: a programming error
    (void)dust::register_dust_layer(r);
    (void)ocean::register_ocean_layer(r);
    return r;
  }();
  return registry;
}

nlohmann::json world_info_json(const std::string& db_path, Error* error) {
  auto db = tdb::TerrainDb::open(db_path);
  if (!db) {
    *error = db.error();
    return {};
  }
  const tdb::WorldMeta& m = db->meta();
  json j;
  j["path"] = db->location();
  j["store"] = db->shared() ? "postgresql" : "sqlite";
  j["format_version"] = m.format_version;
  j["width"] = m.width;
  j["height"] = m.height;
  j["spacing_m"] = m.spacing_x_m;
  j["spacing_y_m"] = m.spacing_y_m;
  j["extent_m"] = {(m.width - 1) * m.spacing_x_m, (m.height - 1) * m.spacing_y_m};
  j["origin"] = {m.origin_x, m.origin_y};
  j["crs_spacing"] = {m.crs_spacing_x, m.crs_spacing_y};
  j["crs_wkt"] = m.crs_wkt;
  j["levels"] = m.levels;
  j["tile_size"] = m.tile_size;
  j["height_encoding"] = "quantized-int32-zstd";
  j["predictor"] = m.predictor == tdb::Predictor::kLorenzo ? "lorenzo" : m.predictor == tdb::Predictor::kRow ? "row" : "none";
  j["quantum_m"] = m.quantum_m;
  j["sea_level_m"] = m.sea_level_m;
  j["default_soil"] = m.default_soil;
  j["source"] = m.source;
  j["complete"] = m.complete;
  auto counts = db->count_tiles(tdb::Layer::kHeight);
  if (!counts) {
    *error = counts.error();
    return {};
  }
  j["tiles"] = {{"terrain", counts->terrain}, {"ocean", counts->ocean}, {"coast", counts->coast}};
  // Every layer the world holds, named by the registry (unknown ones by id), with the newest
  // format version this build writes for it.
  auto summary = db->layers();
  if (!summary) {
    *error = summary.error();
    return {};
  }
  json layers = json::object(), layer_detail = json::array();
  for (const auto& codec : world_layers().codecs()) layers[codec.name] = 0;
  for (const auto& l : *summary) {
    const std::string name = tdb::layer_name(world_layers(), l.layer);
    layers[name] = l.tiles;
    json d = {{"id", l.layer}, {"name", name}, {"tiles", l.tiles}, {"blob_bytes", l.blob_bytes}};
    if (const auto* codec = world_layers().find(static_cast<tdb::Layer>(l.layer))) d["writes_version"] = codec->newest_version;
    layer_detail.push_back(d);
  }
  j["layers"] = layers;
  j["layer_detail"] = layer_detail;
  json per_level = json::array();
  for (std::uint32_t l = 0; l < m.levels; ++l) {
    const auto g = db->grid(l);
    auto c = db->count_tiles(tdb::Layer::kHeight, l);
    per_level.push_back({{"level", l}, {"width", g.width}, {"height", g.height}, {"tiles_x", g.tiles_x},
                         {"tiles_y", g.tiles_y}, {"tiles_stored", c ? c->total() : 0}});
  }
  j["per_level"] = per_level;
  j["file_bytes"] = db->file_bytes();
  const double samples = static_cast<double>(m.width) * m.height;
  j["bytes_per_sample"] = static_cast<double>(db->file_bytes()) / samples;
  return j;
}

namespace {

void print_info_text(const json& j) {
  std::printf("%s\n", j["path"].get<std::string>().c_str());
  std::printf("  format version  %u%s\n", j["format_version"].get<unsigned>(), j["complete"].get<bool>() ? "" : "  (INCOMPLETE: a build did not finish)");
  std::printf("  size            %u x %u samples, spacing %.4g x %.4g m, extent %.3f x %.3f km\n", j["width"].get<unsigned>(),
              j["height"].get<unsigned>(), j["spacing_m"].get<double>(), j["spacing_y_m"].get<double>(),
              j["extent_m"][0].get<double>() / 1000, j["extent_m"][1].get<double>() / 1000);
  std::printf("  levels          %u, tiles of %u intervals\n", j["levels"].get<unsigned>(), j["tile_size"].get<unsigned>());
  std::printf("  heights         %s, %s predictor, quantum %.4g m\n", j["height_encoding"].get<std::string>().c_str(),
              j["predictor"].get<std::string>().c_str(), j["quantum_m"].get<double>());
  std::printf("  sea level       %.3f m\n", j["sea_level_m"].get<double>());
  std::printf("  tiles           %llu terrain, %llu ocean, %llu coast\n",
              j["tiles"]["terrain"].get<unsigned long long>(), j["tiles"]["ocean"].get<unsigned long long>(),
              j["tiles"]["coast"].get<unsigned long long>());
  std::printf("  layers          ");
  for (auto& [k, v] : j["layers"].items()) std::printf("%s %llu  ", k.c_str(), v.get<unsigned long long>());
  std::printf("\n  CRS             %s\n", j["crs_wkt"].get<std::string>().empty() ? "(local metric frame)" : j["crs_wkt"].get<std::string>().substr(0, 60).c_str());
  std::printf("  source          %s\n", j["source"].get<std::string>().c_str());
  std::printf("  file            %.1f MB, %.3f bytes per sample\n", j["file_bytes"].get<double>() / 1e6, j["bytes_per_sample"].get<double>());
}

struct SynthArgs {
  std::string out, default_soil;
  std::uint32_t size = 0;
  double spacing = 2.0;
  std::uint64_t seed = 1;
  double sea_level = 0.0;
  double quantum = 0.01;
  unsigned threads = 0;
  bool force = false, json = false;
};

struct ImportArgs {
  std::string raster, out, default_soil, soil_raster, soil_classes;
  std::optional<double> spacing;
  double quantum = 0.01, sea_level = 0.0;
  int band = 1;
  unsigned threads = 0;
  std::size_t cache_mb = 256;
  bool force = false, json = false, keep_grid = false;
};

}  // namespace

void add_db_commands(CLI::App& app, Outcome& outcome) {
  CLI::App* db = app.add_subcommand("db", "Build, inspect and check world databases");
  db->require_subcommand(1);
  add_soil_command(*db, outcome);
  add_tile_mesh_command(*db, outcome);
  add_sea_command(*db, outcome);

  // synth
  auto sa = std::make_shared<SynthArgs>();
  CLI::App* synth = db->add_subcommand("synth", "A synthetic world: fBm with ridges, valleys, plains and a sea");
  synth->add_option("OUT", sa->out, "Output database")->required();
  synth->add_option("--size", sa->size, "Samples per side (2..131073; 2^k*256+1 fills whole tiles)")->required();
  synth->add_option("--spacing", sa->spacing, "Sample spacing [m]")->capture_default_str();
  synth->add_option("--seed", sa->seed, "Random seed")->capture_default_str();
  synth->add_option("--sea-level", sa->sea_level, "Sea level [m]")->capture_default_str();
  synth->add_option("--quantum", sa->quantum, "Height quantum [m]")->capture_default_str();
  synth->add_option("--threads", sa->threads, "Worker threads (0: all cores)")->capture_default_str()->check(CLI::Range(0u, tdb::kMaxThreads));
  synth->add_option("--default-soil", sa->default_soil, "The world's default soil (grass if not given)");
  synth->add_flag("--force", sa->force, "Replace OUT if it exists");
  synth->add_flag("--json", sa->json, "Print figures as JSON");
  synth->callback([sa, &outcome] {
    const SoilArgs soil{sa->out, sa->default_soil, "", "", "", "", "", true};
    if (auto st = check_soil_args(soil); !st) return void(outcome.exit_code = fail(st.error()));
    pre::SynthParams p;
    p.size = sa->size;
    p.spacing_m = sa->spacing;
    p.seed = sa->seed;
    p.sea_level_m = sa->sea_level;
    p.quantum_m = sa->quantum;
    if (!(std::isfinite(sa->spacing) && sa->spacing > 0))
      return void(outcome.exit_code = fail("--spacing must be a positive number of metres, got " + std::to_string(sa->spacing)));
    Progress bar("synth");
    pre::SynthOptions o;
    o.overwrite = sa->force;
    o.threads = sa->threads;
    o.progress = [&](std::uint64_t d, std::uint64_t t) { bar.update(d, t); };
    auto r = pre::synth_world(sa->out, p, o);
    bar.finish();
    if (!r) return void(outcome.exit_code = fail(r.error()));
    if (!soil.set_default.empty())
      if (auto sr = run_soil(soil); !sr) return void(outcome.exit_code = fail(sr.error()));
    Error err;
    json info = world_info_json(sa->out, &err);
    if (info.is_null()) return void(outcome.exit_code = fail(err));
    info["seconds"] = r->seconds;
    info["tiles_written"] = r->tiles_written;
    info["samples_per_s"] = static_cast<double>(p.size) * p.size / r->seconds;
    info["peak_rss_bytes"] = peak_rss_bytes();
    if (sa->json) print_json(info);
    else std::printf("wrote %s: %u x %u samples, %llu tiles, %.1f MB in %.1f s\n", sa->out.c_str(), p.size, p.size,
                     static_cast<unsigned long long>(r->tiles_written), info["file_bytes"].get<double>() / 1e6, r->seconds);
  });

  // import
  auto ia = std::make_shared<ImportArgs>();
  CLI::App* imp = db->add_subcommand("import", "A world from any raster GDAL reads (GeoTIFF, ...)");
  imp->add_option("RASTER", ia->raster, "Input raster")->required();
  imp->add_option("OUT", ia->out, "Output database")->required();
  imp->add_option("--spacing", ia->spacing, "Override the sample spacing [m]");
  imp->add_option("--quantum", ia->quantum, "Height quantum [m]")->capture_default_str();
  imp->add_option("--sea-level", ia->sea_level, "Sea level [m]")->capture_default_str();
  imp->add_option("--band", ia->band, "Raster band")->capture_default_str();
  imp->add_option("--threads", ia->threads, "Worker threads (0: all cores)")->capture_default_str()->check(CLI::Range(0u, tdb::kMaxThreads));
  imp->add_option("--gdal-cache-mb", ia->cache_mb, "GDAL block cache [MiB]")->capture_default_str();
  imp->add_option("--default-soil", ia->default_soil, "The world's default soil (grass if not given)");
  imp->add_option("--soil-raster", ia->soil_raster, "A raster of integer soil class codes in the DEM's CRS: the soil map (with --soil-classes)");
  imp->add_option("--soil-classes", ia->soil_classes, "Codes to soils for --soil-raster: \"1=grass,2=mud,3=sand,4=snow\"");
  imp->add_flag("--force", ia->force, "Replace OUT if it exists");
  imp->add_flag("--keep-grid", ia->keep_grid,
                "Import a geographic raster on its own grid in degrees (default: resampled to the UTM zone of its centre on square cells)");
  imp->add_flag("--json", ia->json, "Print figures as JSON");
  imp->callback([ia, &outcome] {
    SoilArgs soil{ia->out, ia->default_soil, "", "", "", ia->soil_raster, ia->soil_classes, true};
    if (auto st = check_soil_args(soil); !st) return void(outcome.exit_code = fail(st.error()));
    pre::ImportOptions o;
    o.spacing_m = ia->spacing;
    o.quantum_m = ia->quantum;
    o.sea_level_m = ia->sea_level;
    o.band = ia->band;
    o.overwrite = ia->force;
    o.keep_grid = ia->keep_grid;
    o.threads = ia->threads;
    o.gdal_cache_mb = ia->cache_mb;
    Progress bar("import");
    o.progress = [&](std::uint64_t d, std::uint64_t t) { bar.update(d, t); };
    // The soil map is written into the staged world before it is renamed over OUT: a soil raster
    // that fails leaves OUT as it was.
    json soil_report;
    if (!soil.set_default.empty() || !soil.raster.empty())
      o.before_commit = [&](const std::filesystem::path& staged) -> Status {
        SoilArgs staged_soil = soil;
        staged_soil.db = staged.string();
        auto sr = run_soil(staged_soil);
        if (!sr) return make_error(sr.error().code, "the soil map: " + sr.error().message + " (nothing written)");
        soil_report = std::move(*sr);
        soil_report["db"] = ia->out;
        return Status::Ok();
      };
    auto r = pre::import_raster(ia->raster, ia->out, o);
    bar.finish();
    if (!r) return void(outcome.exit_code = fail(r.error()));
    Error err;
    json info = world_info_json(ia->out, &err);
    if (info.is_null()) return void(outcome.exit_code = fail(err));
    info["seconds"] = r->seconds;
    info["data_type"] = r->data_type;
    info["geographic"] = r->geographic;
    info["resampled_to"] = r->resampled_to;
    info["nodata_filled"] = r->nodata_filled;
    info["notes"] = r->notes;
    info["peak_rss_bytes"] = peak_rss_bytes();
    if (!soil_report.is_null()) info["soil"] = soil_report;
    if (ia->json) {
      print_json(info);
    } else {
      for (const auto& n : r->notes) std::fprintf(stderr, "furrow: note: %s\n", n.c_str());
      std::printf("wrote %s: %u x %u samples (%s), %.1f MB in %.1f s\n", ia->out.c_str(), r->width, r->height,
                  r->data_type.c_str(), info["file_bytes"].get<double>() / 1e6, r->seconds);
    }
  });

  // info
  auto info_db = std::make_shared<std::string>();
  auto info_json = std::make_shared<bool>(false);
  CLI::App* info = db->add_subcommand("info", "Extent, spacing, levels, tile counts by kind and layer, sizes");
  info->add_option("DB", *info_db, "World database")->required();
  info->add_flag("--json", *info_json, "Print as JSON");
  info->callback([info_db, info_json, &outcome] {
    Error err;
    json j = world_info_json(*info_db, &err);
    if (j.is_null()) return void(outcome.exit_code = fail(err));
    if (*info_json) print_json(j);
    else print_info_text(j);
  });

  // verify
  auto vdb = std::make_shared<std::string>();
  auto vjson = std::make_shared<bool>(false);
  auto vthreads = std::make_shared<unsigned>(0);
  CLI::App* verify = db->add_subcommand("verify", "Decode and check every tile, its checksums and the pyramid");
  verify->add_option("DB", *vdb, "World database")->required();
  verify->add_option("--threads", *vthreads, "Worker threads (0: all cores)")->check(CLI::Range(0u, tdb::kMaxThreads));
  verify->add_flag("--json", *vjson, "Print as JSON");
  verify->callback([vdb, vjson, vthreads, &outcome] {
    Progress bar("verify");
    tdb::VerifyOptions o;
    o.threads = *vthreads;
    o.progress = [&](std::uint64_t d, std::uint64_t t) { bar.update(d, t); };
    o.layers = &world_layers();
    auto r = tdb::verify_world(*vdb, o);
    bar.finish();
    if (!r) return void(outcome.exit_code = fail(r.error()));
    if (*vjson) {
      print_json({{"ok", r->ok}, {"complete", r->complete}, {"tiles_checked", r->tiles_checked},
                  {"tiles_missing", r->tiles_missing}, {"errors", r->errors}});
    } else {
      // The report (one line per bad tile) is output; stderr gets the one-line reason below.
      for (const auto& e : r->errors) std::printf("bad: %s\n", e.c_str());
      std::printf("%s: %s, %llu tiles checked%s\n", vdb->c_str(), r->ok ? "ok" : "FAILED",
                  static_cast<unsigned long long>(r->tiles_checked),
                  r->complete ? "" : " (the world is incomplete: a build did not finish)");
    }
    if (!r->ok) {
      std::fflush(stdout);
      const std::string first = r->errors.empty() ? std::string("unknown problem") : r->errors.front();
      outcome.exit_code = fail(*vdb + " failed verification: " + std::to_string(r->errors.size()) +
                               (r->errors.size() == 1 ? " problem: " : " problems, the first: ") + first);
    }
  });

  // settle: stitch what hosts published and nobody is left to stitch
  struct SettleArgs { std::string db; double resolution_m = 0.1; bool json = false; };
  auto st_args = std::make_shared<SettleArgs>();
  CLI::App* settle = db->add_subcommand(
      "settle", "Stitch the tracks hosts published in tiles that no host is in any more (one killed while alone in its tile)");
  settle->add_option("DB", st_args->db, "World (a file, or a server URL)")->required();
  settle->add_option("--resolution", st_args->resolution_m, "Longest edge of the patch meshes [m]: the drives' --resolution")->capture_default_str();
  settle->add_flag("--json", st_args->json, "Print the report as JSON");
  settle->callback([st_args, &outcome] {
    if (!(st_args->resolution_m >= 0.01 && st_args->resolution_m <= 5)) return void(outcome.exit_code = fail("--resolution must be in [0.01, 5] m"));
    auto opened = tdb::TerrainDb::open(st_args->db, tdb::OpenMode::kReadWrite);
    if (!opened) return void(outcome.exit_code = fail(opened.error()));
    tdb::TerrainDb& w = *opened;
    auto published = w.count_tiles(tdb::Layer::kTrackPatches, 0);
    if (!published) return void(outcome.exit_code = fail(published.error()));
    veh::TrailOptions o;
    o.resolution_m = st_args->resolution_m;
    veh::TrailWriter trail(w, o);
    // What it did is reported whatever stopped it (a server that went away midway).
    const Status settled = trail.take_over_published();
    auto left = w.count_tiles(tdb::Layer::kTrackPatches, 0);
    if (!left) return void(outcome.exit_code = fail(settled ? left.error() : settled.error()));
    const veh::TrailStats& s = trail.stats();
    if (st_args->json) {
      print_json({{"world", w.location()}, {"tiles_published", published->total()}, {"tiles_settled", s.tiles_settled},
                  {"settle_failures", s.settle_failures}, {"tiles_still_published", left->total()}, {"seconds", s.settle_s},
                  {"tile_hashes", trail.settled_hashes()}});
    } else {
      std::printf("%s: %llu tiles with published patches, %llu stitched, %llu still published (a host is in them, or their stitch failed)\n",
                  w.location().c_str(), static_cast<unsigned long long>(published->total()), static_cast<unsigned long long>(s.tiles_settled),
                  static_cast<unsigned long long>(left->total()));
    }
    std::fflush(stdout);
    if (!settled) outcome.exit_code = fail("settling stopped: " + settled.error().message);
    else if (s.settle_failures > 0)
      outcome.exit_code = fail(std::to_string(s.settle_failures) + " tiles could not be settled, the last: " + trail.last_settle_error());
  });

  // push, pull: a world between a file and a server (or any two locations)
  struct CopyArgs { std::string from, to; bool force = false, json = false; };
  auto add_copy = [&](const char* name, const char* help, const char* from_help, const char* to_help) {
    auto ca = std::make_shared<CopyArgs>();
    CLI::App* c = db->add_subcommand(name, help);
    c->add_option("FROM", ca->from, from_help)->required();
    c->add_option("TO", ca->to, to_help)->required();
    c->add_flag("--force", ca->force, "Replace a world that exists at TO");
    c->add_flag("--json", ca->json, "Print the report as JSON");
    c->callback([ca, name, &outcome] {
      // Both sides verified: the source before (a damaged world is not spread), the copy after.
      Progress bar(name);
      tdb::VerifyOptions vo;
      vo.layers = &world_layers();
      auto before = tdb::verify_world(ca->from, vo);
      if (!before) return void(outcome.exit_code = fail(before.error()));
      if (!before->ok)
        return void(outcome.exit_code = fail(ca->from + " failed verification (" + std::to_string(before->errors.size()) +
                                             " problems, the first: " + before->errors.front() + "); nothing was copied"));
      tdb::CopyOptions o;
      o.overwrite = ca->force;
      o.progress = [&](std::uint64_t d, std::uint64_t t) { bar.update(d, t); };
      auto r = tdb::copy_world(ca->from, ca->to, o);
      bar.finish();
      if (!r) return void(outcome.exit_code = fail(r.error()));
      auto after = tdb::verify_world(ca->to, vo);
      if (!after) return void(outcome.exit_code = fail(after.error()));
      if (!after->ok)
        return void(outcome.exit_code = fail("the copy failed verification: " + after->errors.front()));
      if (ca->json) {
        print_json({{"from", ca->from}, {"to", ca->to}, {"tiles", r->tiles}, {"layers", r->layers}, {"blob_bytes", r->blob_bytes},
                    {"digest", r->digest}, {"seconds", r->seconds}, {"verified_tiles_from", before->tiles_checked},
                    {"verified_tiles_to", after->tiles_checked}});
      } else {
        std::printf("%s -> %s: %llu tiles in %llu layers, %.1f MB, %.1f s, digest %s, verified on both sides\n",
                    ca->from.c_str(), ca->to.c_str(), static_cast<unsigned long long>(r->tiles),
                    static_cast<unsigned long long>(r->layers), static_cast<double>(r->blob_bytes) / 1e6, r->seconds,
                    r->digest.c_str());
      }
    });
  };
  add_copy("push", "Copy a world into a server that many hosts share (or anywhere): verified on both sides",
           "World to copy (a file, or a server URL)", "Where to (postgresql://HOST/DB?world=NAME, \"host=... dbname=... world=NAME\", or a file)");
  add_copy("pull", "Copy a world out of a server into a file (or anywhere): verified on both sides",
           "World to copy (postgresql://HOST/DB?world=NAME, \"host=... dbname=... world=NAME\", or a file)", "Where to (a file, or a server URL)");

  // export
  struct ExportArgs { std::string db, out; std::uint32_t level = 0, cache_mb = 256, threads = 0; bool with_tracks = false, cog = false, json = false; };
  auto ea = std::make_shared<ExportArgs>();
  CLI::App* exp = db->add_subcommand("export", "A GeoTIFF (or COG) of one level, georeferenced, in bounded memory");
  exp->add_option("DB", ea->db, "World database")->required();
  exp->add_option("OUT", ea->out, "Output GeoTIFF")->required();
  exp->add_option("--level", ea->level, "Pyramid level (0 is the finest)")->capture_default_str();
  exp->add_flag("--with-tracks", ea->with_tracks, "Burn track depressions in (needs the tracks layer)");
  exp->add_flag("--cog", ea->cog, "Cloud-Optimized GeoTIFF, with the pyramid's own levels as its overviews");
  exp->add_option("--cache-mb", ea->cache_mb, "Memory for furrow's strips and GDAL's block cache [MiB]")->capture_default_str()->check(CLI::Range(1u, 1u << 20));
  exp->add_option("--threads", ea->threads, "Threads compressing blocks (0: every core)")->capture_default_str()->check(CLI::Range(0u, 1024u));
  exp->add_flag("--json", ea->json, "Print figures as JSON");
  exp->callback([ea, &outcome] {
    Progress bar("export");
    pre::ExportOptions o;
    o.level = ea->level;
    o.cache_mb = ea->cache_mb;
    o.threads = ea->threads;
    o.cog = ea->cog;
    // --with-tracks: the samples the tracks displace (tracks::level_displacements) are burnt in.
    std::map<tdb::TileId, std::vector<tracks::SampleDisplacement>> burn;
    std::uint64_t burned = 0, dusted = 0;
    // ... and the settled dust (the dust layer) over them, filling ruts first.
    std::optional<tdb::TerrainDb> world;
    std::optional<veh::TrailWriter> trail;
    std::optional<dust::StoredDeposit> deposit;
    std::set<tdb::TileId> dust_tiles;
    std::string dust_error;
    if (ea->with_tracks) {
      auto opened = tdb::TerrainDb::open(ea->db);
      if (!opened) return void(outcome.exit_code = fail(opened.error()));
      world.emplace(std::move(*opened));
      auto d = tracks::level_displacements(*world, ea->level);
      if (!d) return void(outcome.exit_code = fail(d.error().code == ErrorCode::kNotFound ? "--with-tracks: " + d.error().message
                                                                                            : d.error().message));
      burn = std::move(*d);
      trail.emplace(*world, veh::TrailOptions{});
      deposit.emplace(*world);
      auto ids = deposit->tiles();
      if (!ids) return void(outcome.exit_code = fail(ids.error()));
      dust_tiles.insert(ids->begin(), ids->end());
      o.adjust = [&](tdb::TileId id, std::uint32_t w, std::uint32_t hh, std::vector<float>& heights) {
        std::map<std::pair<std::uint32_t, std::uint32_t>, double> tracked;
        if (auto it = burn.find(id); it != burn.end())
          for (const auto& s : it->second)
            if (s.i < w && s.j < hh) {
              heights[static_cast<std::size_t>(s.j) * w + s.i] += static_cast<float>(s.displacement_m);
              tracked[{s.i, s.j}] = s.displacement_m;
              ++burned;
            }
        if (dust_tiles.empty()) return;
        const tdb::WorldMeta& m = world->meta();
        const tdb::LevelGrid g = world->grid(id.level);
        const double sx = m.spacing_x_m * std::ldexp(1.0, static_cast<int>(id.level)), sy = m.spacing_y_m * std::ldexp(1.0, static_cast<int>(id.level));
        const double tile0_x = m.tile_size * m.spacing_x_m, tile0_y = m.tile_size * m.spacing_y_m;
        for (std::uint32_t j = 0; j < hh; ++j)
          for (std::uint32_t i = 0; i < w; ++i) {
            const double x = (g.tile_first(id.x) + i) * sx, y = (g.tile_first(id.y) + j) * sy;
            const tdb::TileId under{0, static_cast<std::uint32_t>(x / tile0_x), static_cast<std::uint32_t>(y / tile0_y)};
            if (!dust_tiles.count(under)) continue;
            auto t = tracked.find({i, j});
            auto raise = deposit->raise_m(x, y, t == tracked.end() ? 0.0 : t->second, [&](double px, double py) { return trail->displacement_at(px, py); });
            if (!raise) {
              if (dust_error.empty()) dust_error = raise.error().message;
              continue;
            }
            if (*raise > 0) heights[static_cast<std::size_t>(j) * w + i] += static_cast<float>(*raise), ++dusted;
          }
      };
    }
    o.progress = [&](std::uint64_t d, std::uint64_t t) { bar.update(d, t); };
    auto s = pre::export_geotiff(ea->db, ea->out, o);
    bar.finish();
    if (!s) return void(outcome.exit_code = fail(s.error()));
    if (!dust_error.empty()) {
      std::error_code ec;
      std::filesystem::remove(ea->out, ec);
      return void(outcome.exit_code = fail("--with-tracks: " + dust_error));
    }
    if (ea->json)
      print_json({{"path", ea->out},
                  {"level", ea->level},
                  {"width", s->width},
                  {"height", s->height},
                  {"cog", ea->cog},
                  {"overviews", s->overviews},
                  {"file_bytes", s->file_bytes},
                  {"seconds", s->seconds},
                  {"threads", s->threads},
                  {"cache_mb", ea->cache_mb},
                  {"strip_bytes", s->strip_bytes},
                  {"gdal_cache_bytes", s->gdal_cache_bytes},
                  {"peak_rss_bytes", peak_rss_bytes()},
                  {"with_tracks", ea->with_tracks},
                  {"samples_burned", burned},
                  {"samples_dusted", dusted}});
  });
}

void add_height_command(CLI::App& app, Outcome& outcome) {
  struct Args { std::string db; double x = 0, y = 0; bool crs = false, json = false; };
  auto a = std::make_shared<Args>();
  CLI::App* cmd = app.add_subcommand("height", "Surface height at a world point");
  cmd->add_option("DB", a->db, "World database")->required();
  cmd->add_option("X", a->x, "East [m] from the world's south-west sample (or CRS x with --crs)")->required();
  cmd->add_option("Y", a->y, "North [m] from the world's south-west sample (or CRS y with --crs)")->required();
  cmd->add_flag("--crs", a->crs, "X and Y are coordinates in the world's CRS");
  cmd->add_flag("--json", a->json, "Print as JSON");
  cmd->callback([a, &outcome] {
    auto db = tdb::TerrainDb::open(a->db);
    if (!db) return void(outcome.exit_code = fail(db.error()));
    double x = a->x, y = a->y;
    if (a->crs) {
      const auto& m = db->meta();
      x = (a->x - m.origin_x) / m.crs_spacing_x * m.spacing_x_m;
      y = (a->y - m.origin_y) / m.crs_spacing_y * m.spacing_y_m;
    }
    auto surface = tracks::surface_height(*db, x, y);
    if (!surface) return void(outcome.exit_code = fail(surface.error()));
    // Settled dust (the dust layer) over the tracks: it fills ruts first, so its rise at the
    // point depends on the tracks around it (their patches, as the drive saw them).
    veh::TrailWriter trail(*db, {});
    dust::StoredDeposit deposit(*db);
    auto dust_m = deposit.raise_m(x, y, surface->height_m - surface->terrain_height_m, [&](double px, double py) { return trail.displacement_at(px, py); });
    if (!dust_m) return void(outcome.exit_code = fail(dust_m.error()));
    if (!trail.last_error().empty()) return void(outcome.exit_code = fail(trail.last_error()));
    surface->height_m += *dust_m;
    auto soils = terra::SoilMap::open(*db, 1);
    if (!soils) return void(outcome.exit_code = fail(soils.error()));
    auto soil = soils->at(x, y);
    if (!soil) return void(outcome.exit_code = fail(soil.error()));
    if (a->json)
      print_json({{"x_m", x}, {"y_m", y}, {"height_m", surface->height_m}, {"terrain_height_m", surface->terrain_height_m},
                  {"tracks", surface->on_tracks}, {"dust_m", *dust_m}, {"soil", (*soil)->name}});
    else std::printf("%.4f\n", surface->height_m);
  });
}

}  // namespace furrow::cli

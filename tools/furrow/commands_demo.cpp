// furrow demo: the main job end to end on a small synthetic world. Each part of furrow that
// works adds its step here, so the demo always shows everything that works.

#include <chrono>
#include <filesystem>
#include <fstream>

#include "commands.h"
#include "furrow/tracks/track_tile.h"
#include "flythrough.h"
#include "furrow/preprocess/raster.h"
#include "furrow/preprocess/synth.h"
#include "furrow/terrain_db/verify.h"
#include "progress.h"

namespace furrow::cli {

using nlohmann::json;

void add_demo_command(CLI::App& app, Outcome& outcome) {
  struct Args {
    std::string out = "demo-out";
    std::uint32_t size = 2049;
    double spacing = 4.0;
    std::uint64_t seed = 7;
    std::uint32_t frames = 90;
    bool json = false;
  };
  auto a = std::make_shared<Args>();
  CLI::App* cmd = app.add_subcommand("demo", "The main job end to end on a small synthetic world");
  cmd->add_option("--out", a->out, "Output folder")->capture_default_str();
  cmd->add_option("--size", a->size, "World samples per side")->capture_default_str();
  cmd->add_option("--spacing", a->spacing, "Sample spacing [m]")->capture_default_str();
  cmd->add_option("--seed", a->seed, "Random seed")->capture_default_str();
  cmd->add_option("--frames", a->frames, "Frames of the flythrough")->capture_default_str();
  cmd->add_flag("--json", a->json, "Print the report as JSON");
  cmd->callback([a, &outcome] {
    namespace fs = std::filesystem;
    std::error_code ec;
    fs::create_directories(a->out, ec);
    if (ec) return void(outcome.exit_code = fail("cannot create " + a->out + ": " + ec.message()));
    const fs::path dir(a->out);
    const fs::path world = dir / "world.furrow";
    json report;
    auto step = [&](const char* what) {
      if (!a->json) std::printf("== %s\n", what);
      std::fflush(stdout);
    };
    using clock = std::chrono::steady_clock;

    step("synthesising the world");
    pre::SynthParams p;
    p.size = a->size;
    p.spacing_m = a->spacing;
    p.seed = a->seed;
    pre::SynthOptions so;
    so.overwrite = true;
    Progress bar("synth");
    so.progress = [&](std::uint64_t d, std::uint64_t t) { bar.update(d, t); };
    auto synth = pre::synth_world(world, p, so);
    bar.finish();
    if (!synth) return void(outcome.exit_code = fail(synth.error()));
    report["synth_seconds"] = synth->seconds;

    Error err;
    json info = world_info_json(world.string(), &err);
    if (info.is_null()) return void(outcome.exit_code = fail(err));
    report["info"] = info;
    if (!a->json)
      std::printf("   %u x %u samples at %.3g m (%.1f km across), %u levels, %llu terrain / %llu ocean / %llu coast tiles, %.1f MB\n",
                  info["width"].get<unsigned>(), info["height"].get<unsigned>(), info["spacing_m"].get<double>(),
                  info["extent_m"][0].get<double>() / 1000, info["levels"].get<unsigned>(),
                  info["tiles"]["terrain"].get<unsigned long long>(), info["tiles"]["ocean"].get<unsigned long long>(),
                  info["tiles"]["coast"].get<unsigned long long>(), info["file_bytes"].get<double>() / 1e6);

    step("verifying every tile");
    const auto tv = clock::now();
    tdb::VerifyOptions vo;
    vo.tracks = tracks::track_layer_checker();
    auto verified = tdb::verify_world(world, vo);
    if (!verified) return void(outcome.exit_code = fail(verified.error()));
    report["verify"] = {{"ok", verified->ok}, {"tiles_checked", verified->tiles_checked}, {"errors", verified->errors},
                        {"seconds", std::chrono::duration<double>(clock::now() - tv).count()}};
    if (!verified->ok) return void(outcome.exit_code = fail("verify failed: " + verified->errors.front()));
    if (!a->json) std::printf("   ok, %llu tiles\n", static_cast<unsigned long long>(verified->tiles_checked));

    step("exporting a GeoTIFF and a shaded relief");
    const fs::path tif = dir / "world.tif", png = dir / "relief.png";
    if (auto s = pre::export_geotiff(world, tif); !s) return void(outcome.exit_code = fail(s.error()));
    if (auto s = pre::write_relief_png(world, png); !s) return void(outcome.exit_code = fail(s.error()));
    report["geotiff"] = tif.string();
    report["pictures"] = {png.string()};
    if (!a->json) std::printf("   %s\n   %s\n", tif.c_str(), png.c_str());

    step("flying over it: streaming, clipmap, EGL rendering (and a brute-force comparison)");
    FlyOptions fly;
    fly.db = world.string();
    fly.path = "orbit";
    fly.frames = a->frames;
    fly.speed_mps = 150;
    fly.width = 640;
    fly.height = 360;
    fly.n = 127;
    fly.out = (dir / "fly").string();
    fly.frames_to_write = 3;
    fly.brute_max_triangles = 2'000'000;
    fly.progress = !a->json;
    auto flown = run_flythrough(fly);
    if (!flown) return void(outcome.exit_code = fail(flown.error()));
    report["fly"] = *flown;
    if (!a->json) {
      std::printf("   %u frames at %.2f fps, %.0f triangles per frame, CPU update p50 %.2f ms\n", fly.frames,
                  (*flown)["fps"].get<double>(), (*flown)["triangles_p50"].get<double>(), (*flown)["cpu_update_ms_p50"].get<double>());
      for (const auto& f : (*flown)["frames_written"]) std::printf("   %s\n", f.get<std::string>().c_str());
      if (flown->contains("plot")) std::printf("   %s\n", (*flown)["plot"].get<std::string>().c_str());
    }
    for (const auto& f : (*flown)["frames_written"]) report["pictures"].push_back(f);
    if (flown->contains("plot")) report["pictures"].push_back((*flown)["plot"]);

    report["peak_rss_bytes"] = peak_rss_bytes();
    const fs::path report_path = dir / "report.json";
    std::ofstream(report_path) << report.dump(2) << "\n";
    if (a->json) print_json(report);
    else std::printf("== report: %s\n", report_path.c_str());
  });
}

}  // namespace furrow::cli

// furrow fly: the flythrough benchmark (see flythrough.h).

#include <cmath>
#include <cstdio>

#include "commands.h"
#include "flythrough.h"

namespace furrow::cli {

void add_fly_command(CLI::App& app, Outcome& outcome) {
  auto o = std::make_shared<FlyOptions>();
  auto size = std::make_shared<std::string>("1280x720");
  auto no_render = std::make_shared<bool>(false), json_out = std::make_shared<bool>(false), pacing = std::make_shared<bool>(false);
  auto no_brute = std::make_shared<bool>(false);
  CLI::App* cmd = app.add_subcommand("fly", "Flythrough benchmark: streaming, clipmap updates and EGL rendering along a path");
  cmd->add_option("DB", o->db, "World database")->required();
  cmd->add_option("--path", o->path, "Camera path: orbit, straight, low, high, trail (beside the drive's loop), ruts (beside it at walking height), pass (20 m over it, looking along it), sea (low over water near a coast)")->capture_default_str();
  auto view = std::make_shared<std::string>();
  cmd->add_option("--view", *view, "A still view instead of --path: X,Y,DIST,HEADING,PITCH looks at the ground at X,Y [m] from DIST m away, "
                                   "along HEADING (degrees, 0 east, 90 north), PITCH degrees down");
  cmd->add_option("--frames", o->frames, "Frames to run")->capture_default_str();
  cmd->add_option("--speed", o->speed_mps, "Camera speed [m/s]")->capture_default_str();
  cmd->add_option("--fps", o->fps, "Simulation rate: the camera advances speed/fps per frame")->capture_default_str();
  cmd->add_option("--size", *size, "Frame size WxH")->capture_default_str();
  cmd->add_option("--cache-mb", o->cache_mb, "Pager budget [MiB]")->capture_default_str();
  cmd->add_option("--workers", o->workers, "The pager's load and decode threads (0: one per core but the frame thread's)")->capture_default_str()->check(CLI::Range(0u, 64u));
  cmd->add_option("--levels", o->levels, "Clipmap levels (capped to what the world needs)")->capture_default_str();
  cmd->add_option("--n", o->n, "Clipmap level size, 2^k - 1")->capture_default_str();
  cmd->add_option("--write-frames", o->frames_to_write, "Frames to write as PNG (with --out)")->capture_default_str();
  cmd->add_option("--brute-max-triangles", o->brute_max_triangles, "Triangle cap of the brute-force mesh")->capture_default_str();
  cmd->add_option("--out", o->out, "Folder for fly.json, frames and the frame-time plot");
  cmd->add_flag("--no-render", *no_render, "Stream and update the clipmap without drawing");
  cmd->add_flag("--no-brute-force", *no_brute, "Skip the brute-force comparison");
  auto no_relief = std::make_shared<bool>(false);
  cmd->add_flag("--no-relief", *no_relief, "Do not lower the terrain by the tracks' relief layer");
  cmd->add_flag("--dust", o->dust, "With --path trail: a truck drives the loop ahead of the camera (at --dust-speed, the camera with it), "
                                    "raising dust that is drawn over the terrain (its tracks and deposit are written to the world)");
  auto wind = std::make_shared<std::string>("0,0");
  cmd->add_option("--wind", *wind, "With --dust: wind VX,VY [m/s]")->capture_default_str();
  cmd->add_option("--dust-soil", o->dust_soil, "With --dust: the soil the truck drives on")->capture_default_str();
  cmd->add_option("--dust-speed", o->dust_speed_mps, "With --dust: the truck's speed (and the camera's) [m/s]")->capture_default_str();
  cmd->add_flag("--no-tracks", [o](std::int64_t) { o->track_meshes = false; }, "Do not draw the stitched track meshes near the camera (the clipmap only)");
  cmd->add_option("--tracks-range", o->tracks_range_m, "Draw the track meshes of tiles within this distance of the camera [m]")->capture_default_str();
  cmd->add_option("--tracks-edge-px", o->tracks_edge_px,
                  "Refine each track tile until its patch edges are at most this long on screen, at its nearest point [px]")
      ->capture_default_str();
  cmd->add_option("--tracks-budget", o->tracks_budget, "Track mesh triangles kept resident at most")->capture_default_str();
  cmd->add_flag("--tracks-wait", o->tracks_wait, "Each frame waits for the track tiles it wants (reproducible frames; otherwise they load on a worker and appear when ready)");
  cmd->add_flag("--no-sea", [o](std::int64_t) { o->sea = false; }, "Draw the sea flat at sea level, not on the waves of the world's ocean layer");
  cmd->add_option("--ship", o->ship, "Ships of this hull (mesh file, box:LxBxD, wigley:LxBxTxD) ride the waves; best seen with --path sea");
  cmd->add_option("--ships", o->ships, "With --ship: how many")->capture_default_str()->check(CLI::Range(1u, 200u));
  cmd->add_option("--ship-mass", o->ship_mass_kg, "With --ship: displacement [kg] (default: floating at 40 % of its depth)");
  cmd->add_option("--ship-kg", o->ship_kg_m, "With --ship: centre of gravity above the keel [m] (default: 40 % of its depth)");
  cmd->add_option("--sea-seed", o->sea_seed, "The irregular sea's seed")->capture_default_str();
  cmd->add_flag("--pacing", *pacing, "Without rendering: wait for each frame's deadline (real time)");
  cmd->add_flag("--json", *json_out, "Print figures as JSON");
  cmd->callback([cmd, o, size, no_render, json_out, pacing, no_brute, no_relief, wind, view, &outcome] {
    if (cmd->count("--view") > 0) {
      if (cmd->count("--path") > 0) return void(outcome.exit_code = fail("--view and --path: give one (--view is a still camera)"));
      FlyOptions::View v;
      char tail = 0;
      if (std::sscanf(view->c_str(), "%lf,%lf,%lf,%lf,%lf%c", &v.x_m, &v.y_m, &v.distance_m, &v.heading_deg, &v.pitch_deg, &tail) != 5)
        return void(outcome.exit_code = fail("--view must be X,Y,DIST,HEADING,PITCH (metres and degrees), got '" + *view + "'"));
      if (!std::isfinite(v.x_m) || !std::isfinite(v.y_m) || !std::isfinite(v.heading_deg) || !(v.distance_m > 0.1 && v.distance_m <= 1e6) ||
          !(v.pitch_deg >= -89 && v.pitch_deg <= 90))
        return void(outcome.exit_code = fail("--view: DIST must be in (0.1, 1e6] m, PITCH in [-89, 90] degrees, X, Y and HEADING finite"));
      if (o->dust) return void(outcome.exit_code = fail("--dust needs --path trail, not --view"));
      o->view = v;
    }
    if (o->dust || *wind != "0,0") {
      auto w = parse_wind(*wind);
      if (!w) return void(outcome.exit_code = fail(w.error()));
      if (!o->dust) return void(outcome.exit_code = fail("--wind needs --dust"));
      o->wind_x_mps = w->first;
      o->wind_y_mps = w->second;
    }
    if (!(o->cache_mb > 0) || !std::isfinite(o->cache_mb) || o->cache_mb > 1e6)
      return void(outcome.exit_code = fail("--cache-mb must be a positive number of MiB"));
    if (!(o->speed_mps > 0) || !std::isfinite(o->speed_mps) || o->speed_mps > 1e5)
      return void(outcome.exit_code = fail("--speed must be positive and below 100 km/s"));
    if (!(o->fps > 0) || !std::isfinite(o->fps) || o->fps > 10000) return void(outcome.exit_code = fail("--fps must be positive"));
    if (o->frames == 0 || o->frames > 10'000'000) return void(outcome.exit_code = fail("--frames must be 1..10000000"));
    if (o->n < 15 || o->n > 4095 || ((o->n + 1) & o->n) != 0) return void(outcome.exit_code = fail("--n must be 2^k - 1 in 15..4095"));
    if (o->levels < 1 || o->levels > 20) return void(outcome.exit_code = fail("--levels must be 1..20"));
    if (std::sscanf(size->c_str(), "%ux%u", &o->width, &o->height) != 2 || o->width == 0 || o->height == 0 || o->width > 16384 ||
        o->height > 16384)
      return void(outcome.exit_code = fail("--size must be WxH, e.g. 1280x720"));
    o->render = !*no_render;
    o->pacing = *pacing;
    o->brute_force = !*no_brute;
    o->track_relief = !*no_relief;
    o->progress = !*json_out;
    auto r = run_flythrough(*o);
    if (!r) return void(outcome.exit_code = fail(r.error()));
    const auto& j = *r;
    // Tiles that could not be read were drawn as their parents: the figures are printed, and the
    // exit says the world is damaged (a script reading only the exit saw a clean flight).
    auto damaged = [&] {
      const auto failed = j.value("tiles_failed", std::uint64_t{0});
      if (failed == 0) return;
      std::string first = j.contains("failures") && !j["failures"].empty() ? j["failures"][0].get<std::string>() : std::string("?");
      outcome.exit_code = fail(std::to_string(failed) + (failed == 1 ? " tile" : " tiles") + " could not be read and were drawn as their parents (first: " + first +
                               "): run furrow db verify " + o->db);
    };
    if (*json_out) {
      print_json(j);
      return damaged();
    }
    std::printf("%u frames, %s path at %.0f m/s: %.2f fps, CPU update p50 %.2f ms (max %.2f), render p50 %.1f ms, %.0f triangles\n",
                o->frames, o->view ? "view" : o->path.c_str(), o->speed_mps, j["fps"].get<double>(), j["cpu_update_ms_p50"].get<double>(),
                j["cpu_update_ms_max"].get<double>(), j["render_ms_p50"].get<double>(), j["triangles_p50"].get<double>());
    std::printf("pager: %llu tiles loaded, peak %.1f MiB of %.1f, %llu fallback frames, load latency p50 %.1f ms p99 %.1f ms\n",
                j["tiles_loaded"].get<unsigned long long>(), j["peak_resident_bytes"].get<double>() / 1048576.0,
                j["budget_bytes"].get<double>() / 1048576.0, j["ancestor_fallback_frames"].get<unsigned long long>(),
                j["load_latency_ms_p50"].get<double>(), j["load_latency_ms_p99"].get<double>());
    if (j["brute_force"].contains("fps"))
      std::printf("brute force (%.0f m square): %.2f fps, render p50 %.1f ms, %.0f triangles\n", j["brute_force"]["region_m"].get<double>(),
                  j["brute_force"]["fps"].get<double>(), j["brute_force"]["render_ms_p50"].get<double>(),
                  j["brute_force"]["triangles_p50"].get<double>());
    damaged();
  });
}

}  // namespace furrow::cli

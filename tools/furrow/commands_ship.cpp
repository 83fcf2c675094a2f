// furrow ship HULL: a hull's hydrostatics (src/ships): equilibrium draft and trim for a mass and
// centre of gravity, GM, the GZ curve with its angle of vanishing stability, the IMO 2008 IS Code
// general criteria, natural periods. HULL is a mesh file assimp reads, or a built-in test hull:
// box:LxBxD (the validation barge) or wigley:LxBxTxD.

#include <chrono>
#include <cmath>
#include <cstdio>

#include "commands.h"
#include "furrow/render/image.h"
#include "furrow/ocean/waves.h"
#include "furrow/ships/hydrostatics.h"
#include "furrow/ships/motion.h"
#include "furrow/ships/seed_motion.h"
#include "furrow/ships/voyage.h"
#include "furrow/terrain_db/database.h"

#include <fstream>
#include <numbers>

namespace furrow::cli {
namespace {

Result<std::vector<double>> numbers(const std::string& text, char sep, std::size_t count, const char* what) {
  std::vector<double> out;
  std::size_t pos = 0;
  while (pos <= text.size()) {
    const std::size_t end = text.find(sep, pos);
    const std::string part = text.substr(pos, end == std::string::npos ? std::string::npos : end - pos);
    char* stop = nullptr;
    const double v = std::strtod(part.c_str(), &stop);
    if (part.empty() || *stop != '\0' || !std::isfinite(v)) break;
    out.push_back(v);
    if (end == std::string::npos) break;
    pos = end + 1;
  }
  if (out.size() != count) return invalid(std::string(what) + " must be " + std::to_string(count) + " numbers separated by '" + sep + "', not '" + text.substr(0, 60) + "'");
  return out;
}

}  // namespace

void add_ship_command(CLI::App& app, Outcome& outcome) {
  struct Args {
    std::string hull, rotate = "0,0,0", gyration, plot, waves, csv;
    double mass = 0, kg = 0, scale = 1, heading = 180, speed = 0, duration = 300, dt = 0.02;
    std::optional<double> lcg;
    std::uint64_t seed = 1;
    std::string rao, world, at, model = "pressure";
    unsigned rao_points = 12;
    double course = 0, wave_grid = 0;
    bool json = false;
  };
  auto a = std::make_shared<Args>();
  CLI::App* cmd = app.add_subcommand("ship", "A hull's hydrostatics: equilibrium, GM, the GZ curve, IMO 2008 IS Code criteria");
  cmd->add_option("HULL", a->hull, "Hull mesh (OBJ, PLY, glTF, STL; x forward, y to port, z up, metres), or box:LxBxD, wigley:LxBxTxD")->required();
  cmd->add_option("--mass", a->mass, "Displacement [kg]")->required();
  cmd->add_option("--kg", a->kg, "Centre of gravity above the keel [m]")->required();
  cmd->add_option("--lcg", a->lcg, "Centre of gravity along x [m] (default: where the hull floats on an even keel)");
  cmd->add_option("--gyration", a->gyration, "Radii of gyration RX,RY,RZ [m] (default 0.35 B, 0.25 L, 0.25 L)");
  cmd->add_option("--rotate", a->rotate, "Turn the mesh RX,RY,RZ degrees (about x, then y, then z; a y-up glTF: 90,0,0)")->capture_default_str();
  cmd->add_option("--scale", a->scale, "Scale the mesh to metres")->capture_default_str();
  cmd->add_option("--plot", a->plot, "A PNG of the GZ curve");
  cmd->add_option("--waves", a->waves, "Run the ship in waves: regular:PERIOD:AMPLITUDE, jonswap:HS:TP[:GAMMA], pm:HS:TP, ittc:HS:TP");
  cmd->add_option("--heading", a->heading, "With --waves: the waves' heading relative to the bow [deg]: 180 head seas, 0 following, 90 from starboard")
      ->capture_default_str();
  cmd->add_option("--speed", a->speed, "With --waves: forward speed [m/s]")->capture_default_str();
  cmd->add_option("--duration", a->duration, "With --waves: simulated time [s]")->capture_default_str();
  cmd->add_option("--dt", a->dt, "With --waves: the physics step [s]")->capture_default_str();
  cmd->add_option("--seed", a->seed, "With --waves: the irregular sea's seed")->capture_default_str();
  cmd->add_option("--csv", a->csv, "With --waves: time, elevation and the six motions, one row per step");
  cmd->add_option("--rao", a->rao, "A PNG of the heave and pitch RAOs in head seas against wavelength / length, at zero speed and at --speed");
  cmd->add_option("--rao-points", a->rao_points, "Wavelengths of the RAO, from 0.5 to 3 ship lengths")->capture_default_str()->check(CLI::Range(2u, 40u));
  cmd->add_option("--model", a->model, "With --waves or --rao: pressure (six DOF, the wetted hull's pressure; the default) or seed (the seed "
                                       "dissertation's linear head/beam oscillators, for comparison)")
      ->capture_default_str()
      ->check(CLI::IsMember({"pressure", "seed"}));
  cmd->add_option("--wave-grid", a->wave_grid,
                  "With --waves or --world: the spacing of the grid under the hull where an irregular sea is summed each step [m] (0: a fortieth "
                  "of the hull's length; negative: every component at every vertex, exactly and 4-5 times slower)")
      ->capture_default_str();
  cmd->add_option("--world", a->world, "Sail a world's sea (its ocean tiles' sea states and depths, through the pager) with --at, --course, --speed");
  cmd->add_option("--at", a->at, "With --world: the start X,Y in the world's local metres");
  cmd->add_option("--course", a->course, "With --world: the course, clockwise from north (+y) [deg]; 90 is east (+x)")->capture_default_str();
  cmd->add_flag("--json", a->json, "Print figures as JSON");
  cmd->callback([a, &outcome] {
    auto run = [&]() -> Result<nlohmann::json> {
      ships::HullOptions ho;
      auto r = numbers(a->rotate, ',', 3, "--rotate");
      if (!r) return r.error();
      ho.rotate_deg = {(*r)[0], (*r)[1], (*r)[2]};
      ho.scale = a->scale;
      ships::LoadCase load;
      load.mass_kg = a->mass;
      load.kg_m = a->kg;
      load.lcg_m = a->lcg;
      if (!a->gyration.empty()) {
        auto g = numbers(a->gyration, ',', 3, "--gyration");
        if (!g) return g.error();
        load.gyration_m = std::array<double, 3>{(*g)[0], (*g)[1], (*g)[2]};
      }
      auto hull = ships::open_hull(a->hull, ho);
      if (!hull) return hull.error();
      auto h = ships::hydrostatics(*hull, load);
      if (!h) return h.error();
      nlohmann::json gz = nlohmann::json::array();
      for (const auto& [deg, arm] : h->gz) gz.push_back({deg, arm});
      nlohmann::json j = {{"hull", a->hull},
                          {"triangles", hull->mesh.triangles.size()},
                          {"length_m", hull->length_m},
                          {"beam_m", hull->beam_m},
                          {"depth_m", hull->depth_m},
                          {"mass_kg", a->mass},
                          {"volume_m3", h->volume_m3},
                          {"waterplane_area_m2", h->waterplane_area_m2},
                          {"draft_m", h->draft_m},
                          {"trim_deg", h->trim_deg},
                          {"lcg_m", h->lcg_m},
                          {"lcb_m", h->lcb_m},
                          {"lcf_m", h->lcf_m},
                          {"kg_m", a->kg},
                          {"kb_m", h->kb_m},
                          {"bm_m", h->bm_m},
                          {"bm_l_m", h->bm_l_m},
                          {"gm_m", h->gm_m},
                          {"gm_l_m", h->gm_l_m},
                          {"gyration_m", h->gyration_m},
                          {"heave_period_s", h->heave_period_s},
                          {"roll_period_s", h->roll_period_s},
                          {"pitch_period_s", h->pitch_period_s},
                          {"gz", gz},
                          {"gz_max_m", h->gz_max_m},
                          {"gz_max_deg", h->gz_max_deg},
                          {"avs_deg", h->avs_deg},
                          {"imo", {{"area_0_30_m_rad", h->imo.area_0_30_m_rad},
                                   {"area_0_40_m_rad", h->imo.area_0_40_m_rad},
                                   {"area_30_40_m_rad", h->imo.area_30_40_m_rad},
                                   {"gz_30_m", h->imo.gz_30_m},
                                   {"gz_max_deg", h->imo.gz_max_deg},
                                   {"gm0_m", h->imo.gm0_m},
                                   {"pass", h->imo.pass}}}};
      if (!a->world.empty()) {
        if (!a->waves.empty() || !a->rao.empty()) return invalid("--world takes its waves from the world: leave out --waves and --rao");
        if (a->model != "pressure") return invalid("--model seed runs in --waves or --rao, not on a --world");
        if (a->at.empty()) return invalid("--world needs --at X,Y");
        auto at = numbers(a->at, ',', 2, "--at");
        if (!at) return at.error();
        {
          auto db = tdb::TerrainDb::open(a->world);
          if (!db) return db.error();
          auto count = db->count_tiles(tdb::Layer::kOcean);
          if (!count) return count.error();
          if (count->total() == 0) return invalid("the world has no ocean tiles with a sea state (write them with furrow db sea)");
        }
        stream::PagerConfig pc;
        pc.budget_bytes = 256ull << 20;
        auto pager = stream::Pager::open(a->world, pc);
        if (!pager) return pager.error();
        ships::VoyageConfig vc;
        vc.x_m = (*at)[0];
        vc.y_m = (*at)[1];
        vc.course_deg = a->course;
        vc.speed_mps = a->speed;
        vc.duration_s = a->duration;
        vc.dt_s = a->dt;
        vc.seed = a->seed;
        vc.wave_grid_m = a->wave_grid;
        std::ofstream csv;
        if (!a->csv.empty()) {
          csv.open(a->csv);
          if (!csv) return invalid("cannot write --csv '" + a->csv + "'");
          csv << "time_s,x_m,y_m,heave_m,roll_deg,pitch_deg,yaw_deg\n";
        }
        auto v = ships::sail(**pager, *hull, *h, load, vc, [&](const ships::ShipState& st) {
          if (csv) csv << st.t_s << ',' << st.position[0] << ',' << st.position[1] << ',' << st.heave_m << ',' << st.roll_deg << ',' << st.pitch_deg << ','
                       << st.yaw_deg << '\n';
        });
        if (!v) return v.error();
        nlohmann::json sea = nullptr;
        if (v->start_sea)
          sea = {{"spectrum", ocean::to_string(v->start_sea->sea.spectrum)}, {"hs_m", v->start_sea->sea.hs_m}, {"tp_s", v->start_sea->sea.tp_s},
                 {"direction_deg", v->start_sea->sea.direction_deg}};
        j["world"] = a->world;
        j["course_deg"] = a->course;
        j["speed_mps"] = a->speed;
        j["duration_s"] = v->final_state.t_s;
        j["end"] = ships::to_string(v->end);
        j["grounded"] = v->end == ships::VoyageResult::End::kGrounded;
        j["capsized"] = v->end == ships::VoyageResult::End::kCapsized;
        j["final_position_m"] = nlohmann::json::array({v->final_position_m[0], v->final_position_m[1]});
        j["distance_m"] = v->distance_m;
        j["ocean_tiles_loaded"] = v->ocean_tiles_loaded;
        j["sea_tiles"] = v->sea_tiles;
        j["sea_state"] = sea;
        j["start_depth_m"] = v->start_depth_m;
        j["min_depth_m"] = v->min_depth_m;
        j["heave_std_m"] = v->heave_std_m;
        j["roll_std_deg"] = v->roll_std_deg;
        j["pitch_std_deg"] = v->pitch_std_deg;
        return j;
      }
      if (!a->waves.empty()) {
        auto sea = ocean::parse_sea_state(a->waves);
        if (!sea) return sea.error();
        if (!(a->heading >= -360 && a->heading <= 360)) return invalid("--heading must be in [-360, 360] degrees");
        if (!(a->speed >= 0 && a->speed <= 30)) return invalid("--speed must be in [0, 30] m/s");
        if (!(a->duration > 0 && a->duration <= 36000)) return invalid("--duration must be in (0, 36000] s");
        if (!(a->dt >= 0.001 && a->dt <= 0.1)) return invalid("--dt must be in [0.001, 0.1] s");
        // The ship sails along +x; the waves travel at course + heading (180: toward the bow).
        sea->direction_deg = a->heading;
        auto field = ocean::WaveField::make(*sea, a->seed, sea->spectrum == ocean::Spectrum::kRegular ? 1 : 60);
        if (!field) return field.error();
        ships::MotionConfig mc;
        mc.dt_s = a->dt;
        mc.speed_mps = a->speed;
        mc.wave_grid_m = a->wave_grid;
        std::unique_ptr<ships::ShipModel> model;
        if (a->model == "seed") model = std::make_unique<ships::SeedMotion>(*hull, *h, load, &*field, mc);
        else model = std::make_unique<ships::ShipMotion>(*hull, *h, load, &*field, mc);
        ships::ShipModel& motion = *model;
        std::ofstream csv;
        if (!a->csv.empty()) {
          csv.open(a->csv);
          if (!csv) return invalid("cannot write --csv '" + a->csv + "'");
          csv << "time_s,elevation_m,surge_m,sway_m,heave_m,roll_deg,pitch_deg,yaw_deg\n";
        }
        std::vector<double> heave, roll, pitch, eta;
        const auto steps = static_cast<std::size_t>(std::llround(a->duration / a->dt));
        const auto started = std::chrono::steady_clock::now();
        std::size_t stepped = 0;
        for (std::size_t k = 0; k < steps; ++k) {
          motion.step();
          ++stepped;
          const ships::ShipState& st = motion.state();
          const double e = motion.elevation(st.position[0], st.position[1]);
          heave.push_back(st.heave_m), roll.push_back(st.roll_deg), pitch.push_back(st.pitch_deg), eta.push_back(e);
          if (csv) csv << st.t_s << ',' << e << ',' << st.position[0] << ',' << st.position[1] << ',' << st.heave_m << ',' << st.roll_deg << ','
                       << st.pitch_deg << ',' << st.yaw_deg << '\n';
          if (st.capsized && (!std::isfinite(st.roll_deg) || st.t_s > st.capsize_time_s + 5)) break;  // 5 s of it upside down are enough
        }
        // Steady amplitudes and standard deviations over the last half of the run.
        auto half = [](const std::vector<double>& v, bool amplitude) {
          if (v.empty()) return 0.0;
          const std::size_t from = v.size() / 2;
          double lo = v[from], hi = v[from], sum = 0, sum2 = 0;
          for (std::size_t k = from; k < v.size(); ++k) lo = std::min(lo, v[k]), hi = std::max(hi, v[k]), sum += v[k], sum2 += v[k] * v[k];
          const double n = static_cast<double>(v.size() - from), mean = sum / n;
          return amplitude ? (hi - lo) / 2 : std::sqrt(std::max(0.0, sum2 / n - mean * mean));
        };
        const double omega = 2 * std::numbers::pi / sea->tp_s;
        const double omega_e = std::abs(omega - omega * omega * a->speed * std::cos(a->heading * std::numbers::pi / 180) / ocean::kGravity);
        double m0 = 0, mean = 0;
        for (double e : eta) mean += e;
        mean /= static_cast<double>(std::max<std::size_t>(1, eta.size()));
        for (double e : eta) m0 += (e - mean) * (e - mean);
        m0 /= static_cast<double>(std::max<std::size_t>(1, eta.size()));
        const ships::ShipState& st = motion.state();
        j["waves"] = a->waves;
        j["model"] = a->model;
        if (const auto* p = dynamic_cast<const ships::ShipMotion*>(model.get())) {
          j["panels"] = p->panel_count();
          j["wave_grid_nodes"] = p->wave_grid_nodes();
          const auto z = p->damping_ratios();
          j["damping_ratio"] = {{"heave", z[0]}, {"roll", z[1]}, {"pitch", z[2]}, {"method", "haskind-froude-krylov"}};
        }
        j["heading_deg"] = a->heading;
        j["speed_mps"] = a->speed;
        j["duration_s"] = st.t_s;
        j["step_us"] = stepped ? std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - started).count() / static_cast<double>(stepped) : 0.0;
        j["heave_amplitude_m"] = half(heave, true);
        j["pitch_amplitude_deg"] = half(pitch, true);
        j["roll_amplitude_deg"] = half(roll, true);
        j["heave_std_m"] = half(heave, false);
        j["pitch_std_deg"] = half(pitch, false);
        j["roll_std_deg"] = half(roll, false);
        j["encounter_period_s"] = omega_e > 0 ? 2 * std::numbers::pi / omega_e : 0.0;
        j["capsized"] = st.capsized;
        j["capsize_time_s"] = st.capsized ? nlohmann::json(st.capsize_time_s) : nlohmann::json(nullptr);
        j["wave_hm0_m"] = 4 * std::sqrt(m0);
        if (!a->plot.empty()) {
          render::PlotAxes axes;
          axes.x_label = "TIME S";
          axes.dx = a->dt;
          if (auto st2 = render::write_line_plot(a->plot, "SHIP IN WAVES " + a->waves, "M DEG",
                                                 {{"ELEVATION M", eta, 40, 90, 200}, {"HEAVE M", heave, 210, 70, 40}, {"ROLL DEG", roll, 40, 160, 60},
                                                  {"PITCH DEG", pitch, 150, 60, 170}},
                                                 900, 420, axes);
              !st2)
            return st2.error();
          j["plot"] = a->plot;
        }
        return j;
      }
      if (!a->rao.empty()) {
        // Regular head seas of 0.5 m amplitude, wavelengths 0.5..3 L: steady heave and pitch
        // amplitudes over the wave's (heave / a, pitch / (k a)) after ten encounter periods.
        if (!(a->speed >= 0 && a->speed <= 30)) return invalid("--speed must be in [0, 30] m/s");
        nlohmann::json rows = nlohmann::json::array();
        std::vector<double> heave0, pitch0, heave_u, pitch_u;
        const double amplitude = 0.5;
        for (unsigned p = 0; p < a->rao_points; ++p) {
          const double ratio = 0.5 + 2.5 * p / (a->rao_points - 1), lambda = ratio * hull->length_m;
          const double period = std::sqrt(2 * std::numbers::pi * lambda / ocean::kGravity), k = 2 * std::numbers::pi / lambda;
          for (double u : {0.0, a->speed}) {
            ocean::SeaState regular{ocean::Spectrum::kRegular, 2 * amplitude, period, 3.3, 180.0, 0};
            auto field = ocean::WaveField::make(regular, 1);
            if (!field) return field.error();
            ships::MotionConfig mc;
            mc.dt_s = std::min(0.05, period / 60);
            mc.speed_mps = u;
            std::unique_ptr<ships::ShipModel> model;
            if (a->model == "seed") model = std::make_unique<ships::SeedMotion>(*hull, *h, load, &*field, mc);
            else model = std::make_unique<ships::ShipMotion>(*hull, *h, load, &*field, mc);
            ships::ShipModel& motion = *model;
            const double we = 2 * std::numbers::pi / period + std::pow(2 * std::numbers::pi / period, 2) * u / ocean::kGravity;
            const double span = 20 * 2 * std::numbers::pi / we;
            double hlo = 1e9, hhi = -1e9, plo = 1e9, phi = -1e9;
            for (double t = 0; t < span; t += mc.dt_s) {
              motion.step();
              if (motion.state().t_s > span / 2) {
                hlo = std::min(hlo, motion.state().heave_m), hhi = std::max(hhi, motion.state().heave_m);
                plo = std::min(plo, motion.state().pitch_deg), phi = std::max(phi, motion.state().pitch_deg);
              }
            }
            const double heave_rao = (hhi - hlo) / 2 / amplitude, pitch_rao = (phi - plo) / 2 * std::numbers::pi / 180 / (k * amplitude);
            rows.push_back({{"wavelength_over_length", ratio}, {"period_s", period}, {"speed_mps", u}, {"heave_rao", heave_rao}, {"pitch_rao", pitch_rao}});
            (u == 0 ? heave0 : heave_u).push_back(heave_rao);
            (u == 0 ? pitch0 : pitch_u).push_back(pitch_rao);
            if (a->speed == 0) break;
          }
        }
        render::PlotAxes axes;
        axes.x_label = "WAVELENGTH / LENGTH";
        axes.x0 = 0.5;
        axes.dx = 2.5 / (a->rao_points - 1);
        std::vector<render::PlotSeries> series = {{"HEAVE U=0", heave0, 40, 90, 200}, {"PITCH U=0", pitch0, 210, 70, 40}};
        if (a->speed > 0) {
          series.push_back({"HEAVE U", heave_u, 40, 160, 60});
          series.push_back({"PITCH U", pitch_u, 150, 60, 170});
        }
        if (auto st = render::write_line_plot(a->rao, "RAO HEAD SEAS", "-", series, 900, 420, axes); !st) return st.error();
        j["rao"] = rows;
        j["model"] = a->model;
        j["rao_plot"] = a->rao;
        return j;
      }
      if (!a->plot.empty()) {
        std::vector<double> arms;
        for (const auto& [deg, arm] : h->gz) arms.push_back(arm);
        render::PlotAxes axes;
        axes.x_label = "HEEL DEG";
        if (auto st = render::write_line_plot(a->plot, "GZ CURVE", "M", {{"GZ", arms, 40, 90, 200}}, 900, 420, axes); !st) return st.error();
        j["plot"] = a->plot;
      }
      return j;
    };
    auto j = run();
    if (!j) return void(outcome.exit_code = fail(j.error()));
    if (a->json) return print_json(*j);
    std::printf("draft %.3f m, trim %.2f deg, GM %.3f m, GM_L %.1f m, GZ max %.3f m at %.0f deg, AVS %.1f deg, IMO %s\n", (*j)["draft_m"].get<double>(),
                (*j)["trim_deg"].get<double>(), (*j)["gm_m"].get<double>(), (*j)["gm_l_m"].get<double>(), (*j)["gz_max_m"].get<double>(),
                (*j)["gz_max_deg"].get<double>(), (*j)["avs_deg"].get<double>(), (*j)["imo"]["pass"].get<bool>() ? "pass" : "fail");
  });
}

}  // namespace furrow::cli

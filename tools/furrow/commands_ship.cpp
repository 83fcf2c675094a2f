// furrow ship HULL: a hull's hydrostatics (src/ships): equilibrium draft and trim for a mass and
// centre of gravity, GM, the GZ curve with its angle of vanishing stability, the IMO 2008 IS Code
// general criteria, natural periods. HULL is a mesh file assimp reads, or a built-in test hull:
// box:LxBxD (the validation barge) or wigley:LxBxTxD.

#include <cmath>
#include <cstdio>

#include "commands.h"
#include "furrow/render/image.h"
#include "furrow/ships/hydrostatics.h"

namespace furrow::cli {
namespace {

Error invalid(const std::string& m) { return make_error(ErrorCode::kInvalidArgument, m); }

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

Result<ships::Hull> open_hull(const std::string& spec, const ships::HullOptions& o) {
  if (spec.rfind("box:", 0) == 0) {
    auto v = numbers(spec.substr(4), 'x', 3, "box:LxBxD");
    if (!v) return v.error();
    if (!((*v)[0] > 0 && (*v)[1] > 0 && (*v)[2] > 0)) return invalid("box:LxBxD needs positive sizes");
    return ships::make_hull(ships::box_mesh((*v)[0], (*v)[1], (*v)[2]), o);
  }
  if (spec.rfind("wigley:", 0) == 0) {
    auto v = numbers(spec.substr(7), 'x', 4, "wigley:LxBxTxD");
    if (!v) return v.error();
    if (!((*v)[0] > 0 && (*v)[1] > 0 && (*v)[2] > 0 && (*v)[3] >= (*v)[2])) return invalid("wigley:LxBxTxD needs positive sizes and D >= T");
    return ships::make_hull(ships::wigley_mesh((*v)[0], (*v)[1], (*v)[2], (*v)[3], 80, 24), o);
  }
  return ships::load_hull(spec, o);
}

}  // namespace

void add_ship_command(CLI::App& app, Outcome& outcome) {
  struct Args {
    std::string hull, rotate = "0,0,0", gyration, plot;
    double mass = 0, kg = 0, scale = 1;
    std::optional<double> lcg;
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
      auto hull = open_hull(a->hull, ho);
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

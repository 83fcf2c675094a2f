// furrow wheel: the single-wheel soil-bin test (Chrono SCM's single-wheel test, the rigs in Wong's
// book) on terramechanics' rigid wheel (terra::rigid_wheel_forces): the forces at one slip, or the
// curve over a sweep of slips with a PNG plot.

#include <cmath>
#include <memory>
#include <numbers>

#include "commands.h"
#include "furrow/render/image.h"
#include "furrow/terramechanics/soil_map.h"
#include "furrow/terramechanics/wheel.h"

namespace furrow::cli {
namespace {

struct WheelArgs {
  std::string soil = "sand", shear = "janosi", plot;
  double load_n = 500 * 9.81, radius_m = 0.5, width_m = 0.4, slip = 0.2, layer_depth_m = 0, tyre_pressure_kpa = 0;
  bool sweep = false, json = false, bulldozing = false;
  unsigned steps = 19;
};

nlohmann::json forces_json(const terra::RigidWheelForces& f, double slip) {
  return {{"slip", slip},
          {"sinkage_m", f.sinkage_m},
          {"entry_angle_deg", f.entry_angle_rad * 180 / std::numbers::pi},
          {"contact_length_m", f.contact_length_m},
          {"thrust_n", f.thrust_n},
          {"motion_resistance_n", f.motion_resistance_n},
          {"compaction_resistance_n", f.compaction_resistance_n},
          {"bulldozing_resistance_n", f.bulldozing_resistance_n},
          {"drawbar_pull_n", f.drawbar_pull_n},
          {"torque_nm", f.torque_nm},
          {"soil_load_n", f.soil_load_n},
          {"base_load_n", f.base_load_n},
          {"max_normal_stress_pa", f.max_normal_stress_pa},
          {"tyre_deflection_m", f.tyre_deflection_m},
          {"flat_length_m", f.flat_length_m},
          {"on_base", f.on_base},
          {"carried", f.carried}};
}

Result<nlohmann::json> run_wheel(const WheelArgs& a) {
  auto soil = terra::parse_soil(a.soil);
  if (!soil) return make_error(ErrorCode::kInvalidArgument, "--soil: " + soil.error().message);
  if (a.shear != "janosi" && a.shear != "wong-reece") return make_error(ErrorCode::kInvalidArgument, "--shear must be janosi or wong-reece");
  terra::RigidWheelQuery q;
  q.load_n = a.load_n;
  q.radius_m = a.radius_m;
  q.width_m = a.width_m;
  q.layer_depth_m = a.layer_depth_m;
  q.bulldozing = a.bulldozing;
  q.tyre_pressure_pa = a.tyre_pressure_kpa * 1e3;
  q.displacement = a.shear == "janosi" ? terra::RigidWheelQuery::ShearDisplacement::kJanosi : terra::RigidWheelQuery::ShearDisplacement::kWongReece;
  nlohmann::json out = {{"soil", soil->name},
                        {"load_n", a.load_n},
                        {"radius_m", a.radius_m},
                        {"width_m", a.width_m},
                        {"layer_depth_m", a.layer_depth_m > 0 ? a.layer_depth_m : soil->layer_depth_m},
                        {"shear_displacement", a.shear},
                        {"bulldozing", a.bulldozing},
                        {"tyre_pressure_kpa", a.tyre_pressure_kpa},
                        {"bekker_closed_form_sinkage_m", terra::bekker_closed_form_sinkage_m(*soil, a.load_n, a.radius_m, a.width_m)},
                        {"mohr_coulomb_limit_n", nullptr}};
  if (!std::isfinite(out["layer_depth_m"].get<double>())) out["layer_depth_m"] = nullptr;  // no firm base
  if (!a.sweep) {
    q.slip = a.slip;
    auto f = terra::rigid_wheel_forces(*soil, q);
    if (!f) return std::move(f).error();
    out.update(forces_json(*f, a.slip));
    out["mohr_coulomb_limit_n"] = terra::max_thrust_n(*soil, f->contact_length_m * a.width_m, f->soil_load_n);
    return out;
  }
  // The sweep: slip from 0 to 0.9 in `steps` intervals.
  nlohmann::json curve = nlohmann::json::array();
  render::PlotSeries dp{"DRAWBAR PULL N", {}, 200, 40, 40}, thrust{"THRUST N", {}, 40, 120, 200}, resistance{"RESISTANCE N", {}, 90, 90, 90};
  for (unsigned k = 0; k <= a.steps; ++k) {
    q.slip = 0.9 * k / a.steps;
    auto f = terra::rigid_wheel_forces(*soil, q);
    if (!f) return std::move(f).error();
    curve.push_back(forces_json(*f, q.slip));
    dp.y.push_back(f->drawbar_pull_n);
    thrust.y.push_back(f->thrust_n);
    resistance.y.push_back(f->motion_resistance_n);
    out["mohr_coulomb_limit_n"] = terra::max_thrust_n(*soil, f->contact_length_m * a.width_m, f->soil_load_n);
  }
  out["sweep"] = curve;
  if (!a.plot.empty()) {
    render::PlotAxes axes;
    axes.x_label = "SLIP";
    axes.dx = 0.9 / a.steps;
    if (auto st = render::write_line_plot(a.plot, "RIGID WHEEL IN " + soil->name, "N", {thrust, resistance, dp}, 900, 420, axes); !st)
      return std::move(st).error();
    out["plot"] = a.plot;
  }
  return out;
}

}  // namespace

void add_wheel_command(CLI::App& app, Outcome& outcome) {
  auto a = std::make_shared<WheelArgs>();
  CLI::App* cmd = app.add_subcommand("wheel", "The single-wheel soil-bin test: a rigid wheel's sinkage, thrust, resistance, drawbar pull and torque");
  cmd->add_option("--soil", a->soil, "Soil: grass, mud, sand, snow, or a row of Wong's table (\"dry sand\"); SOIL@DEPTH: a layer DEPTH m deep over a firm base")->capture_default_str();
  cmd->add_option("--load", a->load_n, "Vertical load [N]")->capture_default_str()->check(CLI::PositiveNumber);
  cmd->add_option("--radius", a->radius_m, "Wheel radius [m]")->capture_default_str()->check(CLI::PositiveNumber);
  cmd->add_option("--width", a->width_m, "Wheel width [m]")->capture_default_str()->check(CLI::PositiveNumber);
  cmd->add_option("--slip", a->slip, "Slip i = 1 - v / (omega r), in [-1, 1)")->capture_default_str()->check(CLI::Range(-1.0, 0.999999));
  cmd->add_option("--layer-depth", a->layer_depth_m, "Depth of the soil layer over a firm base [m] (default: the soil's)")->check(CLI::PositiveNumber);
  cmd->add_option("--shear", a->shear, "Shear displacement: janosi (j = i x) or wong-reece (the rim's arc)")->capture_default_str();
  cmd->add_flag("--bulldozing", a->bulldozing,
                "Add Bekker's bulldozing resistance of the soil pushed ahead (derived for deep sinkage; too large at small sinkage "
                "in cohesive soils)");
  cmd->add_option("--tyre-pressure", a->tyre_pressure_kpa,
                  "A pneumatic tyre: inflation plus carcass pressure [kPa]; it flattens where the soil pushes back harder (0: rigid)")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 2000.0));
  cmd->add_flag("--slip-sweep", a->sweep, "The curve over slips 0 to 0.9 (--steps intervals)");
  cmd->add_option("--steps", a->steps, "Intervals of the sweep")->capture_default_str()->check(CLI::Range(1u, 1000u));
  cmd->add_option("--plot", a->plot, "With --slip-sweep: a PNG of thrust, resistance and drawbar pull against slip");
  cmd->add_flag("--json", a->json, "Print figures as JSON");
  cmd->callback([a, &outcome] {
    if (!a->plot.empty() && !a->sweep) return void(outcome.exit_code = fail("--plot needs --slip-sweep"));
    auto j = run_wheel(*a);
    if (!j) return void(outcome.exit_code = fail(j.error()));
    if (a->json) return print_json(*j);
    auto line = [](const nlohmann::json& f) {
      const double deflection = f["tyre_deflection_m"].get<double>();
      const std::string flat = deflection > 0 ? ", tyre flattened " + std::to_string(std::lround(deflection * 1000)) + " mm" : "";
      std::printf("slip %.2f: sinkage %.4f m, contact %.3f m, thrust %.0f N, resistance %.0f N, drawbar pull %.0f N, torque %.0f N m%s%s\n",
                  f["slip"].get<double>(), f["sinkage_m"].get<double>(), f["contact_length_m"].get<double>(), f["thrust_n"].get<double>(),
                  f["motion_resistance_n"].get<double>(), f["drawbar_pull_n"].get<double>(), f["torque_nm"].get<double>(), flat.c_str(),
                  f["on_base"].get<bool>() ? " (on the firm base)" : f["carried"].get<bool>() ? "" : " (not carried: sunk to the axle)");
    };
    if (j->contains("sweep")) {
      for (const auto& f : (*j)["sweep"]) line(f);
      if (j->contains("plot")) std::printf("%s\n", (*j)["plot"].get<std::string>().c_str());
    } else {
      line(*j);
    }
  });
}

}  // namespace furrow::cli

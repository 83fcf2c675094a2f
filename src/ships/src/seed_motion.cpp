#include "furrow/ships/seed_motion.h"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "common.h"

namespace furrow::ships {

SeedMotion::SeedMotion(const Hull& hull, const Hydrostatics& eq, const LoadCase& load, const ocean::WaveField* waves, const MotionConfig& config)
    : waves_(waves), config_(config) {
  const double m = load.mass_kg;
  rho_g_ = load.density * kGravity;
  length_ = hull.length_m;
  awp_ = eq.waterplane_area_m2;
  beam_w_ = awp_ / std::max(length_, 1e-9);
  const double i44 = m * eq.gyration_m[0] * eq.gyration_m[0], i55 = m * eq.gyration_m[1] * eq.gyration_m[1];
  a33_ = m;
  m3_ = m + a33_, m4_ = 1.2 * i44, m5_ = 2 * i55;  // the added masses of hydrostatics.h and ShipMotion
  c3_ = rho_g_ * awp_;
  c4_ = rho_g_ * eq.volume_m3 * eq.gm_m;
  c5_ = rho_g_ * eq.volume_m3 * std::max(eq.gm_l_m, 0.0);
  b3_ = 2 * config.heave_damping * std::sqrt(c3_ * m3_);
  b4_ = 2 * config.roll_damping * std::sqrt(std::max(c4_, 0.0) * m4_);
  b5_ = 2 * config.pitch_damping * std::sqrt(c5_ * m5_);
  x0_ = config.x_m, y0_ = config.y_m;
  trim_rad_ = eq.trim_deg * kDeg;
  state_.position = {x0_, y0_, 0};
  state_.yaw_deg = std::remainder(config.course_deg, 360.0);
  state_.pitch_deg = -eq.trim_deg;
}

double SeedMotion::elevation(double x, double y) const { return waves_ ? waves_->elevation(x, y, state_.t_s) : 0.0; }

void SeedMotion::step() {
  const double dt = config_.dt_s, t = state_.t_s;
  double f3 = 0, m4 = 0, m5 = 0;
  if (waves_) {
    const double course = config_.course_deg * kDeg;
    for (const auto& c : waves_->components()) {
      // The component's angle to the ship: 0 or 180 degrees along it, 90 across.
      const double alpha = c.direction_rad - course;
      const double ch = std::abs(std::cos(alpha)), sh = std::abs(std::sin(alpha));
      const double ah = c.amplitude * ch, wh = c.omega * ch, at = c.amplitude * sh, wt = c.omega * sh;
      if (ah > 0 && wh > 0) {
        const double k = wh * wh / kGravity, half = k * length_ / 2;
        const double heave = k > 1e-9 ? 2 * std::sin(half) / k : length_;
        const double pitch = k > 1e-6 ? 2 * std::sin(half) / (k * k) - length_ * std::cos(half) / k : 0.0;
        f3 += rho_g_ * beam_w_ * ah * heave * std::cos(wh * t + c.phase);
        m5 += rho_g_ * beam_w_ * ah * pitch * std::sin(wh * t + c.phase);
      }
      if (at > 0 && wt > 0) {
        const double k = wt * wt / kGravity;
        f3 += (rho_g_ * awp_ - wt * wt * a33_) * at * std::cos(wt * t + c.phase) + b3_ * wt * at * std::sin(wt * t + c.phase);
        m4 += c4_ * k * at * std::sin(wt * t + c.phase);
      }
    }
  }
  // Semi-implicit Euler per mode.
  vz_ += dt * (f3 - b3_ * vz_ - c3_ * z_) / m3_;
  z_ += dt * vz_;
  vroll_ += dt * (m4 - b4_ * vroll_ - c4_ * roll_) / m4_;
  roll_ += dt * vroll_;
  vpitch_ += dt * (m5 - b5_ * vpitch_ - c5_ * pitch_) / m5_;
  pitch_ += dt * vpitch_;
  state_.t_s = t + dt;
  const double course = config_.course_deg * kDeg;
  state_.position = {x0_ + config_.speed_mps * state_.t_s * std::cos(course), y0_ + config_.speed_mps * state_.t_s * std::sin(course), z_};
  state_.velocity = {config_.speed_mps * std::cos(course), config_.speed_mps * std::sin(course), vz_};
  state_.heave_m = z_;
  state_.roll_deg = roll_ / kDeg;
  state_.pitch_deg = (pitch_ - trim_rad_) / kDeg;
  const double half_roll = roll_ / 2, half_pitch = (pitch_ - trim_rad_) / 2, half_yaw = course / 2;
  const double cr = std::cos(half_roll), sr = std::sin(half_roll), cp = std::cos(half_pitch), sp = std::sin(half_pitch), cy = std::cos(half_yaw),
               sy = std::sin(half_yaw);
  state_.attitude = {cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy};
  if (!state_.capsized && std::abs(state_.roll_deg) > 72) state_.capsized = true, state_.capsize_time_s = state_.t_s;
}

}  // namespace furrow::ships

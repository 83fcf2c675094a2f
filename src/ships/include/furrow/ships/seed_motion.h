#pragma once
// The seed dissertation's ship motion (chapter 4.3, `furrow ship --model seed`), kept to compare
// with: three linear oscillators (heave, roll, pitch), (m + A_ii) x'' + B_ii x' + C_ii x = F_i(t),
// with C33 = rho g A_wp, C44 = rho g V GM, C55 = rho g V GM_L, the same added masses and damping
// fractions as ShipMotion, and each wave component split by its angle alpha to the ship into a
// head wave (amplitude A cos alpha, frequency omega cos alpha: eqs. 4-10, 4-11, the seed's
// frequency split) that heaves and pitches it and a transverse wave (A sin alpha, omega sin alpha)
// that heaves and rolls it:
//   head heave  F3 = rho g B_w A_H (2 / k_H) sin(k_H L / 2) cos(omega_H t + phase)   (eq. 4-2,
//               Froude-Krylov over the length: a wave shorter than the ship partly cancels; B_w =
//               A_wp / L, k_H = omega_H^2 / g)
//   head pitch  M5 = rho g B_w A_H (2 sin(k_H L / 2) / k_H^2 - L cos(k_H L / 2) / k_H) sin(...)
//   beam heave  F3 = (rho g A_wp - omega_T^2 A33) A_T cos(omega_T t + phase) + B33 omega_T A_T sin(...)  (eq. 4-7)
//   beam roll   M4 = C44 k_T A_T sin(omega_T t + phase)   (the wave slope acting on GM)
// No depth attenuation, no forward-speed encounter frequency (the seed has neither); capsize at
// the seed's fixed 72 degrees of roll. Surge and sway: the ship keeps its course and speed.

#include "furrow/ocean/waves.h"
#include "furrow/ships/hydrostatics.h"
#include "furrow/ships/motion.h"

namespace furrow::ships {

class SeedMotion final : public ShipModel {
 public:
  SeedMotion(const Hull& hull, const Hydrostatics& eq, const LoadCase& load, const ocean::WaveField* waves, const MotionConfig& config);
  void step() override;
  const ShipState& state() const override { return state_; }
  double elevation(double x, double y) const override;

 private:
  const ocean::WaveField* waves_;
  MotionConfig config_;
  double length_ = 0, beam_w_ = 0, rho_g_ = 0, awp_ = 0;
  double m3_ = 0, c3_ = 0, b3_ = 0, a33_ = 0;  // heave: mass with added, stiffness, damping, added mass
  double m4_ = 0, c4_ = 0, b4_ = 0;             // roll
  double m5_ = 0, c5_ = 0, b5_ = 0;             // pitch
  double z_ = 0, vz_ = 0, roll_ = 0, vroll_ = 0, pitch_ = 0, vpitch_ = 0;  // [m, rad]
  double x0_ = 0, y0_ = 0, z0_ = 0, trim_rad_ = 0;
  ShipState state_;
};

}  // namespace furrow::ships

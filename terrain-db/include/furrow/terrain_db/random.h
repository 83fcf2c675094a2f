#pragma once
// A small portable generator for simulations that must give the same result for a seed on every
// platform and standard library (std::normal_distribution and friends do not): xoshiro256+
// (Blackman and Vigna), seeded through splitmix64, giving doubles in [0, 1) from its top 53 bits.

#include <cstdint>

namespace furrow {

class Xoshiro256Plus {
 public:
  explicit Xoshiro256Plus(std::uint64_t seed) noexcept {
    for (auto& v : s_) {
      std::uint64_t z = (seed += 0x9e3779b97f4a7c15ull);
      z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
      z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
      v = z ^ (z >> 31);
    }
  }
  double operator()() noexcept {
    const std::uint64_t result = s_[0] + s_[3], t = s_[1] << 17;
    s_[2] ^= s_[0];
    s_[3] ^= s_[1];
    s_[1] ^= s_[2];
    s_[0] ^= s_[3];
    s_[2] ^= t;
    s_[3] = (s_[3] << 45) | (s_[3] >> 19);
    return static_cast<double>(result >> 11) * 0x1.0p-53;
  }

 private:
  std::uint64_t s_[4];
};

}  // namespace furrow

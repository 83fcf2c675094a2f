#pragma once
// What the ships module's sources share: vector arithmetic on mesh::Vec3, degrees, and the error
// for a bad argument (once here, not in each file).

#include <cmath>
#include <numbers>
#include <string>

#include "furrow/mesh/mesh.h"
#include "furrow/terrain_db/result.h"

namespace furrow::ships {

inline mesh::Vec3 add(const mesh::Vec3& a, const mesh::Vec3& b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
inline mesh::Vec3 sub(const mesh::Vec3& a, const mesh::Vec3& b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
inline mesh::Vec3 mul(const mesh::Vec3& a, double s) { return {a.x * s, a.y * s, a.z * s}; }
inline double dot(const mesh::Vec3& a, const mesh::Vec3& b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
inline mesh::Vec3 cross(const mesh::Vec3& a, const mesh::Vec3& b) {
  return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}
inline mesh::Vec3 unit(const mesh::Vec3& a) { return mul(a, 1 / std::sqrt(dot(a, a))); }

inline constexpr double kDeg = std::numbers::pi / 180;

inline Error invalid(const std::string& m) { return make_error(ErrorCode::kInvalidArgument, m); }

}  // namespace furrow::ships

#pragma once
// The seed's geometry-shader stitcher (shaders/stitch.geom) driven through transform feedback:
// terrain triangles in, each one's [Q, T, P] case and the triangles left outside the quad out.
// Needs a current GL context (GlContext). Used by the GL tests to compare the shader with the CPU
// stitcher, and as the per-triangle classification a renderer runs while drawing.

#include <array>
#include <cstdint>
#include <memory>
#include <span>
#include <vector>

#include "furrow/terrain_db/result.h"

namespace furrow::render {

struct GsCut {
  std::vector<int> case_code;        // per input triangle: Q * 100 + T * 10 + P (+ 1000 for [2,0,4a])
  std::vector<float> remainder_xyz;  // 9 floats per emitted triangle
  std::vector<int> remainder_source; // the input triangle each came from
};

class GsStitcher {
 public:
  static Result<std::unique_ptr<GsStitcher>> create();
  ~GsStitcher();
  // triangles_xyz: 9 floats per triangle (counter-clockwise from above); quad: 4 corners x, y,
  // counter-clockwise.
  Result<GsCut> cut(std::span<const float> triangles_xyz, const std::array<float, 8>& quad);

 private:
  GsStitcher();
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace furrow::render

#version 450 core
// A dust voxel's point: round, soft at its rim, the colour of dry sand. Every point has the
// same colour, so "over" blending gives the same picture in any draw order.
in float v_alpha;
out vec4 o_colour;
void main() {
  vec2 d = gl_PointCoord * 2.0 - 1.0;
  float r2 = dot(d, d);
  if (r2 > 1.0) discard;
  o_colour = vec4(0.80, 0.70, 0.54, v_alpha * (1.0 - 0.6 * r2));
}

#version 450 core
// Airborne dust: one point per occupied voxel of the plume's octrees, camera-relative [m], its
// extinction coefficient in w [1/m]. A point covers the voxel's size on screen; its opacity is
// what the voxel does to a ray through it, 1 - exp(-sigma voxel) (MODEL.md 1.5.3).
layout(location = 0) in vec4 a_point;
uniform mat4 u_view_proj;
uniform float u_voxel_m;
uniform float u_px_per_m;  // pixels per metre at one metre's distance
out float v_alpha;
void main() {
  gl_Position = u_view_proj * vec4(a_point.xyz, 1.0);
  float dist = max(length(a_point.xyz), 0.5);
  gl_PointSize = clamp(1.2 * u_voxel_m * u_px_per_m / dist, 1.0, 96.0);
  v_alpha = 1.0 - exp(-a_point.w * u_voxel_m);
}

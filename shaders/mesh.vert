#version 450 core
// The brute-force full-resolution mesh: positions already relative to the camera [m].
layout(location = 0) in vec3 a_rel;
layout(location = 1) in vec3 a_normal;
uniform mat4 u_view_proj;
uniform float u_sea_level_rel;  // sea level minus camera height [m]
uniform float u_cam_z;
out vec3 v_rel;
out vec3 v_normal;
out float v_height;
void main() {
  v_rel = a_rel;
  v_normal = a_normal;
  v_height = a_rel.z + u_cam_z;
  gl_Position = u_view_proj * vec4(a_rel.xy, max(a_rel.z, u_sea_level_rel), 1.0);
}

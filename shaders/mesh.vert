#version 450 core
// The brute-force full-resolution mesh: positions already relative to the camera [m].
layout(location = 0) in vec3 a_rel;
layout(location = 1) in vec3 a_normal;
uniform mat4 u_view_proj;
uniform float u_sea_level_rel;  // sea level minus camera height [m]
uniform float u_cam_z;
out vec3 v_rel;
out vec3 v_normal_in;
out vec2 v_uv;
out vec2 v_parent_uv;
out float v_alpha;
out float v_height;
out float v_offset;  // only track meshes have one (track.vert)
out vec4 v_tread;      // and a tread
out vec2 v_tread_dir;
void main() {
  v_rel = a_rel;
  v_normal_in = a_normal;
  v_uv = vec2(0.0);
  v_parent_uv = vec2(0.0);
  v_alpha = 0.0;
  v_height = a_rel.z + u_cam_z;
  v_offset = 0.0;
  v_tread = vec4(0.0);
  v_tread_dir = vec2(1.0, 0.0);
  gl_Position = u_view_proj * vec4(a_rel.xy, max(a_rel.z, u_sea_level_rel), 1.0);
}

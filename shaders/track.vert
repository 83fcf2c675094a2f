#version 450 core
// A track tile's stitched surface (ruts, rims, tread as geometry) near the camera: positions from
// the tile's origin, which the CPU places relative to the camera each frame (u_origin_rel), the
// vertex normal, the offset from the untracked terrain [m] (negative in a rut, positive on a
// rim) for the shading, and the tread under it for the fragment shader's normal map.
layout(location = 0) in vec3 a_pos;
layout(location = 1) in vec3 a_normal;
layout(location = 2) in float a_offset;
layout(location = 3) in vec4 a_tread;      // across the floor, along [m], depth [m], floor width [m]
layout(location = 4) in vec2 a_tread_dir;  // the travel's direction
uniform mat4 u_view_proj;
uniform vec3 u_origin_rel;
uniform float u_cam_z;
out vec3 v_rel;
out vec3 v_normal_in;
out vec2 v_uv;
out vec2 v_parent_uv;
out float v_alpha;
out float v_height;
out float v_offset;
out vec4 v_tread;
out vec2 v_tread_dir;
void main() {
  vec3 rel = a_pos + u_origin_rel;
  v_rel = rel;
  v_normal_in = a_normal;
  v_uv = vec2(0.0);
  v_parent_uv = vec2(0.0);
  v_alpha = 0.0;
  v_height = rel.z + u_cam_z;
  v_offset = a_offset;
  v_tread = a_tread;
  v_tread_dir = a_tread_dir;
  gl_Position = u_view_proj * vec4(rel, 1.0);
}

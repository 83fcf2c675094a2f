#version 450 core
// The sea surface (ocean::build_surface_mesh): camera-relative positions on the wave field the
// ships feel, the surface's normal and a foam weight where it is steep.
layout(location = 0) in vec3 a_rel;
layout(location = 1) in vec3 a_normal;
layout(location = 2) in float a_foam;
uniform mat4 u_view_proj;
out vec3 v_rel;
out vec3 v_normal;
out float v_foam;
void main() {
  v_rel = a_rel;
  v_normal = a_normal;
  v_foam = a_foam;
  gl_Position = u_view_proj * vec4(a_rel, 1.0);
}

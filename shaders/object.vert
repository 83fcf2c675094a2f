#version 450 core
// Objects in the world (ships): camera-relative positions and normals, one colour.
layout(location = 0) in vec3 a_rel;
layout(location = 1) in vec3 a_normal;
uniform mat4 u_view_proj;
out vec3 v_rel;
out vec3 v_normal;
void main() {
  v_rel = a_rel;
  v_normal = a_normal;
  gl_Position = u_view_proj * vec4(a_rel, 1.0);
}

#version 450 core
// Lambert under the terrain's sun and sky, with its fog.
in vec3 v_rel;
in vec3 v_normal;
uniform vec3 u_colour;
uniform vec3 u_sun;
uniform vec3 u_sky;
uniform float u_fog_distance;
out vec4 frag;
void main() {
  vec3 n = normalize(v_normal);
  if (!gl_FrontFacing) n = -n;
  vec3 c = u_colour * (0.3 + 0.8 * max(dot(n, u_sun), 0.0) + 0.15 * max(n.z, 0.0));
  float f = length(v_rel) / u_fog_distance;
  frag = vec4(mix(c, u_sky, 1.0 - exp(-f * f)), 1.0);
}

#version 450 core
// Water: Schlick's Fresnel (F0 = 0.02) between the deep water's colour and the sky it reflects
// (brighter toward the horizon), the sun's glint, foam where the surface is steep, the terrain's
// fog. Translucent where one looks down into it, so the shallows show the sea floor.
in vec3 v_rel;
in vec3 v_normal;
in float v_foam;
uniform vec3 u_sun;
uniform vec3 u_sky;
uniform float u_fog_distance;
out vec4 frag;
void main() {
  vec3 n = normalize(v_normal);
  vec3 view = normalize(-v_rel);
  float cosv = max(dot(n, view), 0.0);
  float fresnel = 0.02 + 0.98 * pow(1.0 - cosv, 5.0);
  vec3 r = reflect(-view, n);
  vec3 sky = mix(u_sky * 1.08, u_sky * 0.78, clamp(r.z, 0.0, 1.0));
  vec3 deep = vec3(0.03, 0.16, 0.27) * (0.55 + 0.45 * max(dot(n, u_sun), 0.0));
  vec3 c = mix(deep, sky, fresnel);
  vec3 h = normalize(u_sun + view);
  c += vec3(1.0, 0.95, 0.85) * pow(max(dot(n, h), 0.0), 240.0) * 1.6;
  c = mix(c, vec3(0.92, 0.95, 0.97) * (0.6 + 0.4 * max(dot(n, u_sun), 0.0)), v_foam * 0.85);
  float dist = length(v_rel);
  float f = dist / u_fog_distance;
  float fog = 1.0 - exp(-f * f);
  float alpha = clamp(0.72 + 0.28 * fresnel + v_foam, 0.0, 1.0);
  frag = vec4(mix(c, u_sky, fog), mix(alpha, 1.0, fog));
}

#version 450 core
// Terrain shading: hypsometric colour by height, rock on steep slopes, snow on high ground,
// water below sea level, Lambert sun with sky ambient, and aerial-perspective fog.

in vec3 v_rel;
in vec2 v_uv;
in vec2 v_parent_uv;
in float v_alpha;
in float v_height;

uniform sampler2D u_level;   // heights, repeating (toroidal), bilinear
uniform sampler2D u_parent;
uniform vec2 u_level_spacing;  // [m]
uniform int u_n;
uniform int u_mesh;            // 1: a plain mesh with per-vertex normals (v_normal_in)
in vec3 v_normal_in;

uniform float u_sea_level;
uniform float u_max_height;   // the world's highest terrain [m]
uniform vec3 u_sun;           // unit, toward the sun
uniform vec3 u_sky;
uniform float u_fog_distance; // [m]
uniform int u_soil;           // 0 grass, 1 mud, 2 sand, 3 snow: the world's default soil

out vec4 frag;

vec3 land_colour(float t, float slope) {
  vec3 low = u_soil == 2 ? vec3(0.78, 0.70, 0.50) : u_soil == 3 ? vec3(0.92, 0.93, 0.96)
           : u_soil == 1 ? vec3(0.36, 0.30, 0.20) : vec3(0.30, 0.46, 0.20);
  vec3 mid = vec3(0.36, 0.42, 0.22);
  vec3 high = vec3(0.47, 0.42, 0.36);
  vec3 c = t < 0.4 ? mix(low, mid, t / 0.4) : mix(mid, high, (t - 0.4) / 0.6);
  vec3 rock = vec3(0.45, 0.42, 0.40);
  c = mix(c, rock, smoothstep(0.55, 0.85, slope));
  c = mix(c, vec3(0.95), smoothstep(0.82, 0.92, t) * (1.0 - smoothstep(0.6, 0.9, slope)));
  return c;
}

vec3 normal_from(sampler2D t, vec2 uv, vec2 spacing) {
  float e = 1.0 / float(u_n);
  float dzdx = (texture(t, uv + vec2(e, 0.0)).r - texture(t, uv - vec2(e, 0.0)).r) / (2.0 * spacing.x);
  float dzdy = (texture(t, uv + vec2(0.0, e)).r - texture(t, uv - vec2(0.0, e)).r) / (2.0 * spacing.y);
  return normalize(vec3(-dzdx, -dzdy, 1.0));
}

void main() {
  vec3 n;
  if (u_mesh != 0) {
    n = normalize(v_normal_in);
  } else {
    n = normal_from(u_level, v_uv, u_level_spacing);
    if (v_alpha > 0.0) n = normalize(mix(n, normal_from(u_parent, v_parent_uv, 2.0 * u_level_spacing), v_alpha));
  }
  float slope = 1.0 - n.z;  // 0 flat, 1 vertical
  float dist = length(v_rel);
  vec3 c;
  if (v_height <= u_sea_level) {
    // Water: shallow to deep, and the sky reflected at grazing angles (Schlick's Fresnel).
    float depth = u_sea_level - v_height;
    c = mix(vec3(0.22, 0.50, 0.58), vec3(0.07, 0.24, 0.42), clamp(depth / 60.0, 0.0, 1.0));
    vec3 view = normalize(-v_rel);
    float fresnel = 0.02 + 0.98 * pow(1.0 - max(view.z, 0.0), 5.0);
    c = mix(c, u_sky, fresnel);
    n = vec3(0.0, 0.0, 1.0);
  } else {
    float t = clamp((v_height - u_sea_level) / max(u_max_height - u_sea_level, 1.0), 0.0, 1.0);
    c = v_height - u_sea_level < 1.5 ? vec3(0.80, 0.74, 0.55) : land_colour(t, slope * 2.5);
  }
  float light = 0.22 + 0.95 * max(dot(n, u_sun), 0.0);
  c *= light;
  float f = dist / u_fog_distance;
  float fog = 1.0 - exp(-f * f);
  frag = vec4(mix(c, u_sky, fog), 1.0);
}

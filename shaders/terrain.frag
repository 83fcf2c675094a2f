#version 450 core
// Terrain shading: hypsometric colour by height, rock on steep slopes, snow on high ground,
// water below sea level, Lambert sun with sky ambient, and aerial-perspective fog.

in vec3 v_rel;
in vec3 v_normal;
in float v_height;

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

void main() {
  vec3 n = normalize(v_normal);
  float slope = 1.0 - n.z;  // 0 flat, 1 vertical
  float dist = length(v_rel);
  vec3 c;
  if (v_height <= u_sea_level) {
    float depth = u_sea_level - v_height;
    c = mix(vec3(0.20, 0.45, 0.55), vec3(0.03, 0.12, 0.30), clamp(depth / 40.0, 0.0, 1.0));
    n = vec3(0.0, 0.0, 1.0);
  } else {
    float t = clamp((v_height - u_sea_level) / max(u_max_height - u_sea_level, 1.0), 0.0, 1.0);
    c = v_height - u_sea_level < 1.5 ? vec3(0.80, 0.74, 0.55) : land_colour(t, slope * 2.5);
  }
  float light = 0.35 + 0.75 * max(dot(n, u_sun), 0.0);
  c *= light;
  float fog = 1.0 - exp(-dist / u_fog_distance);
  frag = vec4(mix(c, u_sky, fog), 1.0);
}

#version 450 core
// Terrain shading: hypsometric colour by height, rock on steep slopes, snow on high ground,
// water below sea level, tracks darker (the relief layer: compacted, churned soil), Lambert sun
// with sky ambient, and aerial-perspective fog.

in vec3 v_rel;
in vec2 v_uv;
in vec2 v_parent_uv;
in float v_alpha;
in float v_height;
in float v_offset;             // track meshes: height above the untracked terrain [m]

uniform sampler2D u_gradient;  // this level's height gradient (dz/dx, dz/dy), bilinear
uniform sampler2D u_parent_gradient;
// The trails' tint: the share of each sample's footprint that is rut times its depth up to 3 cm
// [0, 1], bilinear (so a coarse level shows a trail at its mean darkness, two ruts as two where
// the level resolves them and one lighter band where it does not). u_has_tint: any in this level
// or its parent.
uniform sampler2D u_tint;
uniform sampler2D u_parent_tint;
uniform int u_has_tint;
uniform int u_mesh;            // 1: a plain mesh with per-vertex normals (v_normal_in); 2: a track tile's mesh
// Track tiles drawn as meshes: in the cells of their rectangles (camera-relative x0, y0, x1, y1)
// that they mesh (u_track_mask: 32 x 32 bits a tile, row y in word y, bit x; cells of
// u_track_cells.yz metres from the rectangle's corner) the clipmap gives way as the fade
// (u_track_cells.x) rises, pixel by pixel through a 4 x 4 ordered dither, and the mesh draws
// exactly the pixels the clipmap left (u_track_self: its own fade): no seam, no pop. Elsewhere in
// the rectangle the ground is untracked: the trails' tint there is only the clipmap's spread of a
// rut beside it (bilinear, coarser levels wider), and fades out as the mesh fades in.
uniform vec4 u_track_rects[16];
uniform vec4 u_track_cells[16];
uniform uint u_track_mask[16 * 32];
uniform int u_track_count;
uniform int u_region_on;       // the clipmap only inside u_region (camera-relative x0, y0, x1, y1)
uniform vec4 u_region;
uniform float u_track_self;
uniform vec2 u_cam_mod;        // the camera's position modulo 4096 m, for the surface detail
in vec3 v_normal_in;
// Track meshes coarser than the tread (u_tread_on): the tread as a normal map. v_tread: across
// the rut floor [0, 1], along the travel [m], the pattern's depth there [m], the floor's width
// [m]; v_tread_dir the travel's direction. u_tread: the pattern, unit depth (-1 in a groove),
// across x along; u_tread_texel: its texel (1 / across, 1 / along) and its period along [m].
in vec4 v_tread;
in vec2 v_tread_dir;
uniform int u_tread_on;
uniform sampler2D u_tread;
uniform vec3 u_tread_texel;

uniform float u_sea_level;
uniform int u_seabed;          // 1: a sea surface is drawn over this: shade the sea floor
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

// Value noise for surface detail: colour variation at several scales, so that grass, scree and
// sand do not look painted on. Positions are camera-relative plus the camera modulo 4096 m, so
// the noise keeps its precision anywhere in a large world.
float hash(vec2 p) {  // Hoskins' hash without sine: cheap on a CPU rasteriser
  vec3 q = fract(vec3(p.xyx) * 0.1031);
  q += dot(q, q.yzx + 33.33);
  return fract((q.x + q.y) * q.z);
}
float vnoise(vec2 p) {
  vec2 i = floor(p), f = fract(p);
  vec2 u = f * f * (3.0 - 2.0 * f);
  return mix(mix(hash(i), hash(i + vec2(1, 0)), u.x), mix(hash(i + vec2(0, 1)), hash(i + vec2(1, 1)), u.x), u.y);
}
float detail(vec2 p) { return 0.6 * vnoise(p / 7.0) + 0.4 * vnoise(p / 37.0); }

// The surface normal from the level's gradient texture: central differences of the heights at
// the texels, bilinear between them (the same as differencing the bilinear heights a texel
// apart, in one fetch).
vec3 normal_from(sampler2D gradient, vec2 uv) {
  vec2 g = texture(gradient, uv).rg;
  return normalize(vec3(-g, 1.0));
}

// The 4 x 4 Bayer matrix (0 8 2 10 / 12 4 14 6 / 3 11 1 9 / 15 7 13 5, row y = pixel y mod 4), in
// [0, 1): its entry's bits are those of x ^ y and y interleaved, computed rather than looked up
// (llvmpipe gathers a local array's entries lane by lane: the look-up cost 3-4 ms a frame).
float dither() {
  ivec2 p = ivec2(gl_FragCoord.xy) & 3;
  int e = p.x ^ p.y;
  return (float(((e & 1) << 3) | ((p.y & 1) << 2) | (e & 2) | (p.y >> 1)) + 0.5) / 16.0;
}

void main() {
  // The tread's coordinates and their rate per pixel, before any discard or branch (derivatives
  // are defined only where every pixel of a 2 x 2 quad computes them).
  vec2 tread_tc = vec2(v_tread.x, v_tread.y / u_tread_texel.z);
  float tread_rate = fwidth(tread_tc.y);
  float tint_kept = 1.0;  // the share of the trails' tint kept (untracked cells under a track mesh)
  if (u_mesh == 0) {
    if (u_region_on != 0 && (v_rel.x < u_region.x || v_rel.x > u_region.z || v_rel.y < u_region.y || v_rel.y > u_region.w)) discard;
    for (int i = 0; i < u_track_count; ++i) {
      vec4 r = u_track_rects[i];
      if (v_rel.x < r.x || v_rel.x > r.z || v_rel.y < r.y || v_rel.y > r.w) continue;
      vec4 info = u_track_cells[i];
      ivec2 cell = clamp(ivec2(floor((v_rel.xy - r.xy) / info.yz)), ivec2(0), ivec2(31));
      uint row = u_track_mask[i * 32 + cell.y];
      if (((row >> uint(cell.x)) & 1u) != 0u) {
        if (dither() < info.x) discard;
      } else {
        tint_kept = min(tint_kept, 1.0 - info.x);
      }
    }
  } else if (u_mesh == 2 && dither() >= u_track_self) {
    discard;
  }
  vec3 n;
  float groove = 0.0;  // how deep in a tread groove [0, 1], for its shade
  if (u_mesh != 0) {
    n = normalize(v_normal_in);
    if (u_mesh == 2 && u_tread_on != 0 && v_tread.z > 1e-4) {
      // The pattern's slope from central differences a texel apart (bilinear: the lugs' edges a
      // texel wide), in metres along and across the travel, added to the mesh's own slope; it
      // fades out where a period covers fewer than about four pixels (it would only shimmer).
      vec2 tc = tread_tc;
      vec2 e = u_tread_texel.xy;
      float h = textureLod(u_tread, tc, 0.0).r;
      float dh_u = (textureLod(u_tread, tc + vec2(e.x, 0.0), 0.0).r - textureLod(u_tread, tc - vec2(e.x, 0.0), 0.0).r) / (2.0 * e.x);
      float dh_v = (textureLod(u_tread, tc + vec2(0.0, e.y), 0.0).r - textureLod(u_tread, tc - vec2(0.0, e.y), 0.0).r) / (2.0 * e.y);
      // Faded where a period covers fewer than about four pixels, and where the directions of the
      // passes a triangle's corners lie in disagree (their mean shorter than one).
      float dir_len = length(v_tread_dir);
      float resolved = (1.0 - smoothstep(0.12, 0.25, tread_rate)) * smoothstep(0.5, 0.9, dir_len);
      vec2 along = dir_len > 1e-3 ? v_tread_dir / dir_len : vec2(1.0, 0.0), right = vec2(along.y, -along.x);
      vec2 slope = v_tread.z * resolved * (dh_v / u_tread_texel.z * along + dh_u / max(v_tread.w, 0.05) * right);
      n = normalize(n / max(n.z, 0.05) - vec3(slope, 0.0));
      groove = -h * resolved * clamp(v_tread.z / 0.01, 0.0, 1.0);
    }
  } else {
    n = normal_from(u_gradient, v_uv);
    if (v_alpha > 0.0) n = normalize(mix(n, normal_from(u_parent_gradient, v_parent_uv), v_alpha));
  }
  float slope = 1.0 - n.z;  // 0 flat, 1 vertical
  float dist = length(v_rel);
  vec3 c;
  if (v_height <= u_sea_level && u_seabed != 0) {
    // The sea floor under a drawn sea: sand in the shallows, darker with depth.
    float depth = u_sea_level - v_height;
    c = mix(vec3(0.62, 0.58, 0.44), vec3(0.10, 0.16, 0.20), clamp(depth / 25.0, 0.0, 1.0));
  } else if (v_height <= u_sea_level) {
    // Water: shallow to deep, and the sky reflected at grazing angles (Schlick's Fresnel).
    float depth = u_sea_level - v_height;
    c = mix(vec3(0.22, 0.50, 0.58), vec3(0.07, 0.24, 0.42), clamp(depth / 60.0, 0.0, 1.0));
    vec3 view = normalize(-v_rel);
    float fresnel = 0.02 + 0.98 * pow(1.0 - max(view.z, 0.0), 5.0);
    c = mix(c, u_sky, fresnel);
    n = vec3(0.0, 0.0, 1.0);
  } else {
    float t = clamp((v_height - u_sea_level) / max(u_max_height - u_sea_level, 1.0), 0.0, 1.0);
    // Surface detail, fading with distance where it would only shimmer: brightness at 7 and
    // 37 m, and drier patches of a few hundred metres on the vegetated ground.
    vec2 wp = v_rel.xy + u_cam_mod;
    float fade = 1.0 - smoothstep(2000.0, 12000.0, dist);
    if (v_height - u_sea_level < 1.5) {
      c = vec3(0.80, 0.74, 0.55);
    } else {
      c = land_colour(t, slope * 2.5);
      float patches = u_soil == 3 ? 0.0 : smoothstep(0.55, 0.8, vnoise(wp / 420.0)) * max(1.0 - slope * 2.0, 0.0);  // not on snow
      c = mix(c, c * vec3(1.7, 1.1, 1.4), fade * 0.5 * patches * (1.0 - t));
    }
    c *= mix(1.0, 0.78 + 0.44 * detail(wp), fade);
    if (u_mesh == 2) {
      // The track mesh: a rut's floor is compacted, churned and darker (wet where the soil is
      // sand or mud), a rim's loose heaped soil lighter; both saturate at a few centimetres.
      float rut = clamp(-v_offset / 0.04, 0.0, 1.0), rim = clamp(v_offset / 0.03, 0.0, 1.0);
      vec3 wet = u_soil == 2 || u_soil == 1 ? vec3(0.52, 0.47, 0.40) : vec3(0.66, 0.62, 0.58);
      c = mix(c, c * wet, 0.85 * rut);
      c = mix(c, min(c * 1.28, vec3(1.0)), 0.7 * rim);
      c *= 1.0 - 0.25 * groove;  // the tread's grooves in shade
    }
    if (u_mesh == 0 && u_has_tint != 0) {
      // Where vehicles drove: churned, compacted soil is darker. Near a level's border the tint
      // bends toward the parent level's, as the heights do: no step where the levels meet.
      float rut = texture(u_tint, v_uv).r;
      if (v_alpha > 0.0) rut = mix(rut, texture(u_parent_tint, v_parent_uv).r, v_alpha);
      c = mix(c, c * vec3(0.58, 0.50, 0.40), 0.9 * rut * tint_kept);
    }
  }
  float light = 0.22 + 0.95 * max(dot(n, u_sun), 0.0);
  c *= light;
  float f = dist / u_fog_distance;
  float fog = 1.0 - exp(-f * f);
  frag = vec4(mix(c, u_sky, fog), 1.0);
}

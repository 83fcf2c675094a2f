#version 450 core
// Clipmap terrain (Losasso and Hoppe 2004; Asirvatham and Hoppe, GPU Gems 2 ch. 2).
// The CPU reference of this shader is lod::Clipmap::vertex_height and lod::relative_xy; a GL
// test compares the two through transform feedback.

layout(location = 0) in ivec2 a_half;  // half-units relative to the level's window origin

// This level's heights [m], toroidal, n x n, row-major; and the coarser level's.
layout(std430, binding = 0) readonly buffer LevelHeights { float level_heights[]; };
layout(std430, binding = 1) readonly buffer ParentHeights { float parent_heights[]; };
uniform ivec2 u_origin;      // window origin [level samples]
uniform int u_n;
uniform int u_half;          // (n - 1) / 2
uniform int u_tw;            // transition width [level samples]
uniform int u_level_index;
uniform int u_has_parent;
uniform ivec2 u_cam_h;         // camera, finest half-units (integer part)
uniform vec2 u_cam_frac;       // camera remainder [m]
uniform vec2 u_half_spacing;   // finest half spacing [m]
uniform float u_cam_z;
uniform float u_sea_level;
uniform int u_seabed;        // 1: a sea surface is drawn over the sea floor
uniform mat4 u_view_proj;      // camera-relative

out vec3 v_rel;       // position relative to the camera [m]
out vec2 v_uv;        // this level's texture coordinates (the texture repeats: toroidal)
out vec2 v_parent_uv;
out float v_alpha;    // blend toward the parent
out float v_height;   // terrain height [m] (below the sea surface where it is drawn flat)
out float v_offset;   // only track meshes have one (track.vert)
out vec4 v_tread;      // and a tread
out vec2 v_tread_dir;
out vec3 v_normal_in; // unused here (the mesh path's)

int imod(int a, int n) {
  int m = a - n * (a / n);
  return m < 0 ? m + n : m;
}

float fetch(bool parent, ivec2 g) {
  int k = imod(g.y, u_n) * u_n + imod(g.x, u_n);
  return parent ? parent_heights[k] : level_heights[k];
}

// Samples at even half-units, the mean of two on an edge midpoint, the south-west/north-east
// mean at a cell centre: the same as lod::Clipmap::height_half.
float height_half(bool t, ivec2 h) {
  bool ox = (h.x & 1) != 0, oy = (h.y & 1) != 0;
  if (!ox && !oy) return fetch(t, h >> 1);
  if (ox && !oy) return 0.5 * (fetch(t, ivec2((h.x - 1) >> 1, h.y >> 1)) + fetch(t, ivec2((h.x + 1) >> 1, h.y >> 1)));
  if (!ox && oy) return 0.5 * (fetch(t, ivec2(h.x >> 1, (h.y - 1) >> 1)) + fetch(t, ivec2(h.x >> 1, (h.y + 1) >> 1)));
  return 0.5 * (fetch(t, ivec2((h.x - 1) >> 1, (h.y - 1) >> 1)) + fetch(t, ivec2((h.x + 1) >> 1, (h.y + 1) >> 1)));
}

void main() {
  ivec2 h = 2 * u_origin + a_half;
  precise float zf = height_half(false, h);
  precise float z = zf;
  float blend = 0.0;
  if (u_has_parent != 0) {
    ivec2 c2 = 2 * (u_origin + ivec2(u_half));
    int d2 = max(abs(h.x - c2.x), abs(h.y - c2.y));
    precise float a = clamp((float(d2) - float(2 * (u_half - u_tw))) / float(2 * u_tw), 0.0, 1.0);
    if (a > 0.0) {
      // Near the border the level bends toward its parent: exactly the parent on the border.
      precise float zc = height_half(true, h >> 1);
      z = zf * (1.0 - a) + zc * a;
      blend = a;
    }
  }
  ivec2 fh = h << u_level_index;  // finest half-units, exact
  vec2 rel = vec2(fh - u_cam_h) * u_half_spacing - u_cam_frac;
  v_height = z;
  // Normals are the fragment shader's (texture fetches there run on every rasteriser thread).
  v_uv = (vec2(h) * 0.5 + 0.5) / float(u_n);
  v_parent_uv = (vec2(h) * 0.25 + 0.5) / float(u_n);
  v_alpha = blend;
  v_normal_in = vec3(0.0, 0.0, 1.0);
  v_rel = vec3(rel, z - u_cam_z);
  // Without a sea surface the sea is drawn as a flat surface at sea level over the terrain below
  // it; with one (u_seabed), the sea floor is drawn where it lies.
  v_offset = 0.0;
  v_tread = vec4(0.0);
  v_tread_dir = vec2(1.0, 0.0);
  gl_Position = u_view_proj * vec4(rel, (u_seabed != 0 ? z : max(z, u_sea_level)) - u_cam_z, 1.0);
}

#version 450 core
// The seed's geometry-shader stitcher (seed 3.4, MODEL.md 2.2): each terrain triangle against
// one patch quad, classified by [Q, T, P] (quad corners inside the triangle, triangle corners
// inside the quad, edge crossings) and emitted as the triangles of what is left outside the quad.
// The same steps as furrow::tracks::cut_triangle_by_quad on the CPU (src/tracks/src/single_quad.cpp),
// which the GL tests compare through transform feedback.
//
// Compiled twice: with FURROW_CLASSIFY defined it emits one point per input triangle carrying
// its case (so that a triangle the quad removes is still counted); without, the remainder.

layout(triangles) in;
#ifdef FURROW_CLASSIFY
layout(points, max_vertices = 1) out;
#else
layout(triangle_strip, max_vertices = 48) out;
#endif

in vec3 v_world[];
uniform vec2 u_quad[4];  // counter-clockwise seen from above

out vec3 tf_position;     // captured
flat out int tf_case;     // Q * 100 + T * 10 + P, + 1000 for [2,0,4a] (adjacent corners inside)
flat out int tf_source;   // the input triangle

float orient(vec2 a, vec2 b, vec2 c) { return (b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x); }

vec2 T[3];
float Tz[3];

float plane_z(vec2 p) {
  float det = orient(T[0], T[1], T[2]);
  float l1 = orient(T[0], p, T[2]) / det;
  float l2 = orient(T[0], T[1], p) / det;
  return Tz[0] + l1 * (Tz[1] - Tz[0]) + l2 * (Tz[2] - Tz[0]);
}

bool in_tri(vec2 p) { return orient(T[0], T[1], p) > 0.0 && orient(T[1], T[2], p) > 0.0 && orient(T[2], T[0], p) > 0.0; }
bool in_quad(vec2 p) {
  for (int j = 0; j < 4; ++j)
    if (!(orient(u_quad[j], u_quad[(j + 1) % 4], p) > 0.0)) return false;
  return true;
}

// The polygon being ear-clipped.
vec2 P[16];
int n;

void emit_tri(vec2 a, vec2 b, vec2 c) {
#ifndef FURROW_CLASSIFY
  tf_position = vec3(a, plane_z(a)); gl_Position = vec4(0.0); EmitVertex();
  tf_position = vec3(b, plane_z(b)); gl_Position = vec4(0.0); EmitVertex();
  tf_position = vec3(c, plane_z(c)); gl_Position = vec4(0.0); EmitVertex();
  EndPrimitive();
#endif
}

// Ear clipping: the first ear from the start, repeatedly; an ear holds no other corner (corners
// at the same place as the ear's own, from a bridge, do not count).
void clip_ears() {
  for (int guard = 0; guard < 16 && n > 3; ++guard) {
    int ear = -1;
    for (int i = 0; i < 16; ++i) {
      if (i >= n) break;
      vec2 a = P[(i + n - 1) % n], b = P[i], c = P[(i + 1) % n];
      if (!(orient(a, b, c) > 0.0)) continue;
      bool empty = true;
      for (int j = 0; j < 16; ++j) {
        if (j >= n) break;
        vec2 w = P[j];
        if (w == a || w == b || w == c) continue;
        if (orient(a, b, w) >= 0.0 && orient(b, c, w) >= 0.0 && orient(c, a, w) >= 0.0) {
          empty = false;
          break;
        }
      }
      if (empty) {
        ear = i;
        break;
      }
    }
    if (ear < 0) break;
    emit_tri(P[(ear + n - 1) % n], P[ear], P[(ear + 1) % n]);
    // Remove the ear's corner. Loops here have fixed bounds: a first version whose loop bounds
    // changed inside the loops removed the wrong corner on llvmpipe.
    for (int k = 0; k < 15; ++k)
      if (k >= ear && k < n - 1) P[k] = P[k + 1];
    --n;
  }
  if (n == 3 && orient(P[0], P[1], P[2]) > 0.0) emit_tri(P[0], P[1], P[2]);
}

void main() {
  for (int i = 0; i < 3; ++i) {
    T[i] = v_world[i].xy;
    Tz[i] = v_world[i].z;
  }
  tf_source = gl_PrimitiveIDIn;
  // [Q, T, P]
  int q = 0, t = 0, p = 0, first_in = -1, last_in = -1;
  for (int j = 0; j < 4; ++j)
    if (in_tri(u_quad[j])) {
      if (first_in < 0) first_in = j;
      last_in = j;
      ++q;
    }
  for (int i = 0; i < 3; ++i)
    if (in_quad(T[i])) ++t;
  // Crossings along the triangle's boundary: t-key i + s, q-key j + u, entering the quad or not.
  float tkey[8], qkey[8];
  vec2 xp[8];
  bool enter[8];
  int m = 0;
  for (int i = 0; i < 3; ++i) {
    vec2 a = T[i], b = T[(i + 1) % 3];
    for (int j = 0; j < 4; ++j) {
      vec2 c = u_quad[j], d = u_quad[(j + 1) % 4];
      float o1 = orient(a, b, c), o2 = orient(a, b, d), o3 = orient(c, d, a), o4 = orient(c, d, b);
      if (o1 * o2 < 0.0 && o3 * o4 < 0.0 && m < 8) {
        float s = o3 / (o3 - o4), u = o1 / (o1 - o2);
        tkey[m] = float(i) + s;
        qkey[m] = float(j) + u;
        xp[m] = a + s * (b - a);
        enter[m] = o3 < 0.0;  // the triangle's edge starts outside this quad edge
        ++m;
      }
    }
  }
  p = m;
  int code = q * 100 + t * 10 + p;
  if (q == 2 && t == 0 && p == 4 && (last_in - first_in) % 2 == 1) code += 1000;
  tf_case = code;
#ifdef FURROW_CLASSIFY
  tf_position = vec3(0.0);
  gl_Position = vec4(0.0);
  EmitVertex();
  EndPrimitive();
#else
  if (t == 3) return;  // [0,3,0]: the quad covers the triangle
  if (p == 0) {
    if (q == 0) {  // [0,0,0]: untouched
      emit_tri(T[0], T[1], T[2]);
      return;
    }
    // [4,0,0]: the quad is a hole; bridge the triangle's first corner to the nearest quad corner.
    int k = 0;
    for (int j = 1; j < 4; ++j)
      if (distance(T[0], u_quad[j]) < distance(T[0], u_quad[k])) k = j;
    n = 0;
    P[n++] = T[0]; P[n++] = T[1]; P[n++] = T[2]; P[n++] = T[0];
    for (int j = 0; j <= 4; ++j) P[n++] = u_quad[(k - j + 8) % 4];
    clip_ears();
    return;
  }
  // Sort the crossings along the triangle's boundary.
  for (int a = 0; a < m; ++a)
    for (int b = a + 1; b < m; ++b)
      if (tkey[b] < tkey[a]) {
        float f = tkey[a]; tkey[a] = tkey[b]; tkey[b] = f;
        f = qkey[a]; qkey[a] = qkey[b]; qkey[b] = f;
        vec2 v = xp[a]; xp[a] = xp[b]; xp[b] = v;
        bool e = enter[a]; enter[a] = enter[b]; enter[b] = e;
      }
  // Loops of the remainder: from a crossing that leaves the quad, along the triangle to the next
  // crossing (which enters it), then backwards along the quad to the crossing met first, and on.
  bool used[8];
  for (int a = 0; a < m; ++a) used[a] = false;
  for (int start = 0; start < m; ++start) {
    if (enter[start] || used[start]) continue;
    n = 0;
    int x = start;
    for (int step = 0; step < 8; ++step) {
      used[x] = true;
      P[n++] = xp[x];
      // Along the triangle: its corners up to the next crossing.
      int e = (x + 1) % m;
      int i0 = int(floor(tkey[x])), i1 = int(floor(tkey[e]));
      if (e <= x) i1 += 3;
      for (int i = i0 + 1; i <= i1 && n < 15; ++i) P[n++] = T[i % 3];
      P[n++] = xp[e];
      used[e] = true;
      // Backwards along the quad from e to the crossing with the largest q-key below e's (cyclic).
      int best = -1;
      float best_gap = 10.0;
      for (int c = 0; c < m; ++c) {
        if (c == e) continue;
        float gap = qkey[e] - qkey[c];
        if (gap <= 0.0) gap += 4.0;
        if (gap < best_gap) { best_gap = gap; best = c; }
      }
      int j0 = int(floor(qkey[e])), j1 = int(floor(qkey[best]));
      if (qkey[best] >= qkey[e]) j1 -= 4;
      for (int j = j0; j > j1 && n < 15; --j) P[n++] = u_quad[(j + 8) % 4];
      x = best;
      if (x == start) break;
    }
    clip_ears();
  }
#endif
}

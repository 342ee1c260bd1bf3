#version 300 es
// voxdag viewer: one primary ray per pixel through the DAG, the same traversal rules and shading
// as `voxdag render` (include/voxdag/render.hpp, docs/render.md), in single precision.
//   - rays: pixel centers, row 0 at the top, unit directions; components below 1e-30 -> +/-1e-30;
//   - a box is hit when max(tnear, 0) < tfar; children front to back (entry child mirrored by the
//     octant, then one per middle plane crossed, equal t in axis order);
//   - color slot summed along the path at the hit (counts: sibling loop; prefix: stored sums);
//   - LOD (mips only): stop at a node of size s when s < uLodPerT * t;
//   - shading: albedo * (0.3 + 0.7 * max(0, l . n)) in linear light.
// Arrays are integer textures laid out in rows of 2^k texels (the `Tex` helpers below).
precision highp float;
precision highp int;
precision highp usampler2D;

uniform usampler2D uNodes;   // R32UI: DAG words
uniform usampler2D uBricks;  // RG32UI: brick masks (low, high word)
uniform usampler2D uBig;     // RG32UI: escaped counts (low, high word)
uniform usampler2D uColors;  // R32UI: the color payload, 4 bytes per texel, little-endian
uniform ivec4 uShift;        // log2 of the row width of nodes, bricks, big, colors

uniform int uLevels;
uniform bool uMips;
uniform bool uPrefix;
uniform int uCodec;  // 0 raw, 1 vbr, 2 bc1
// vbr layout, in 32-bit words / bytes of the payload: x = macro headers (word), y = block
// headers (word), z = block colors (word), w = weights (byte); uVbrCounts = (macros, blocks)
uniform uvec4 uVbr;
uniform uvec2 uVbrCounts;

uniform vec3 uEye, uFwd, uRight, uUp;
uniform float uTanHalf, uAspect;
uniform vec2 uSize;    // image size in pixels
uniform float uLodPerT;
uniform vec3 uLight;   // towards the light, normalized, rotated to the up axis
uniform vec3 uBackground;  // 0..255

out vec4 fragColor;

const uint kEscape = 0xFFFFFFu;

uint nodeWord(uint i) {
  return texelFetch(uNodes, ivec2(int(i & ((1u << uShift.x) - 1u)), int(i >> uShift.x)), 0).r;
}
uvec2 brickMask(uint i) {
  return texelFetch(uBricks, ivec2(int(i & ((1u << uShift.y) - 1u)), int(i >> uShift.y)), 0).rg;
}
uint bigCount(uint i) {
  return texelFetch(uBig, ivec2(int(i & ((1u << uShift.z) - 1u)), int(i >> uShift.z)), 0).r;
}
uint colorWord(uint i) {
  return texelFetch(uColors, ivec2(int(i & ((1u << uShift.w) - 1u)), int(i >> uShift.w)), 0).r;
}
// Unaligned little-endian u32 at byte offset `off` of the payload.
uint payloadU32(uint off) {
  uint w = off >> 2u, s = (off & 3u) * 8u;
  uint a = colorWord(w);
  return s == 0u ? a : (a >> s) | (colorWord(w + 1u) << (32u - s));
}

// ---- DAG access (DagView) -----------------------------------------------------------------------

// Population count (GLSL ES 3.00 has no bitCount).
uint popc(uint v) {
  v = v - ((v >> 1) & 0x55555555u);
  v = (v & 0x33333333u) + ((v >> 2) & 0x33333333u);
  return (((v + (v >> 4)) & 0x0F0F0F0Fu) * 0x01010101u) >> 24;
}

uint brickByte(uvec2 m, uint k) {
  return k < 4u ? (m.x >> (8u * k)) & 255u : (m.y >> (8u * (k - 4u))) & 255u;
}
uint brickSlots(uvec2 m) {
  uint v = popc(m.x) + popc(m.y);
  if (uMips) {
    v += 1u;
    for (uint k = 0u; k < 8u; ++k) v += brickByte(m, k) != 0u ? 1u : 0u;
  }
  return v;
}
uint firstChild(uint node) {
  return node + 1u + ((nodeWord(node) >> 8) == kEscape ? 1u : 0u);
}
uint childPtr(uint node, uint rank) {
  if (uPrefix) {
    uint wide = (nodeWord(node) >> 8) & 1u;
    return nodeWord(node + 1u + rank * (wide == 1u ? 3u : 2u));
  }
  return nodeWord(firstChild(node) + rank);
}
// Slots of the existing children of `node` (at `depth`) before the one of this rank.
uint slotsBefore(uint node, int depth, uint rank) {
  if (uPrefix) {
    uint wide = (nodeWord(node) >> 8) & 1u;
    return nodeWord(node + 1u + rank * (wide == 1u ? 3u : 2u) + 1u);
  }
  uint p = firstChild(node);
  uint sum = 0u;
  if (depth + 3 == uLevels) {
    for (uint j = 0u; j < rank; ++j) sum += brickSlots(brickMask(nodeWord(p + j)));
  } else {
    for (uint j = 0u; j < rank; ++j) {
      uint c = nodeWord(p + j);
      uint count = nodeWord(c) >> 8;
      sum += count == kEscape ? bigCount(nodeWord(c + 1u)) : count;
    }
  }
  return sum;
}

// ---- ray -------------------------------------------------------------------------------------

vec3 gOrigin, gInv;
uint gOct;

float planeT(int a, uint coord) {
  return (float(coord) - gOrigin[a]) * gInv[a];
}

// Child cursor (render_detail::ChildCursor) packed: c bits 0-2, axis 3-4, rem 5-7, end bit 8.
struct Cursor {
  float t, tf;
  uint bits;
};

// Starts a cursor over a cell with corner `lo` and half size `hs` (middle planes lo + hs).
Cursor cursorStart(uvec3 lo, uint hs, float tn, float tf, uint axis) {
  uint c = 0u, rem = 0u;
  for (int a = 0; a < 3; ++a) {
    bool past = planeT(a, lo[a] + hs) <= tn;
    c |= ((past ? 1u : 0u) ^ ((gOct >> a) & 1u)) << a;
    rem |= (past ? 0u : 1u) << a;
  }
  return Cursor(tn, tf, c | (axis << 3) | (rem << 5));
}
bool cursorEnd(Cursor q) { return (q.bits & 256u) != 0u; }

// The next child index with its interval [tn, tf] and entry axis; advances the cursor.
uint cursorNext(inout Cursor q, uvec3 lo, uint hs, out float tn, out float tf, out uint axis) {
  uint c = q.bits & 7u;
  uint rem = (q.bits >> 5) & 7u;
  tn = q.t;
  axis = (q.bits >> 3) & 3u;
  float inf = 1.0 / 0.0;
  float tm = (rem & 1u) != 0u ? planeT(0, lo.x + hs) : inf;
  uint a = 0u;
  float ty = (rem & 2u) != 0u ? planeT(1, lo.y + hs) : inf;
  float tz = (rem & 4u) != 0u ? planeT(2, lo.z + hs) : inf;
  if (ty < tm) { tm = ty; a = 1u; }
  if (tz < tm) { tm = tz; a = 2u; }
  if (tm < q.tf) {
    tf = tm;
    uint nc = c ^ (1u << a);
    q.t = tm;
    q.bits = nc | (a << 3) | ((rem & ~(1u << a)) << 5);
  } else {
    tf = q.tf;
    q.bits |= 256u;
  }
  return c;
}

// Entry parameter (clamped at 0) and axis of the cell [lo, lo + size]^3.
float cellEntry(uvec3 lo, uint size, out uint axis) {
  float tn = -1.0 / 0.0;
  axis = 0u;
  for (int a = 0; a < 3; ++a) {
    bool n = ((gOct >> a) & 1u) != 0u;
    float near = planeT(a, n ? lo[a] + size : lo[a]);
    if (near > tn) { tn = near; axis = uint(a); }
  }
  return max(tn, 0.0);
}

struct Hit {
  bool hit;
  uint axis;
  uint slot;  // relative to the brick in traceBrick, absolute after traceRay
};

// Nearest voxel (or LOD sub-cube) of the brick with corner b0, entered at tn through `axis`.
Hit traceBrick(uvec2 mask, uvec3 b0, float tn, float tf, uint axis) {
  Cursor subs = cursorStart(b0, 2u, tn, tf, axis);
  for (int it = 0; it < 4 && !cursorEnd(subs); ++it) {
    float stn, stf;
    uint sax;
    uint sc = cursorNext(subs, b0, 2u, stn, stf, sax);
    uint sub = brickByte(mask, sc);
    if (sub == 0u || !(stn < stf)) continue;
    uvec3 s0 = b0 + 2u * uvec3(sc & 1u, (sc >> 1) & 1u, (sc >> 2) & 1u);
    uint base;
    if (uMips) {
      base = 1u;
      for (uint k = 0u; k < sc; ++k) {
        uint b = brickByte(mask, k);
        if (b != 0u) base += 1u + popc(b);
      }
      if (uLodPerT > 0.0 && 2.0 < uLodPerT * stn) {
        uint hax;
        cellEntry(s0, 2u, hax);
        return Hit(true, hax, base);
      }
    } else {
      // Leaf colors: the voxels of the sub-cubes before this one (bits below 8 * sc).
      base = sc < 4u ? popc(mask.x & ((1u << (8u * sc)) - 1u))
                     : popc(mask.x) + popc(mask.y & ((1u << (8u * (sc - 4u))) - 1u));
    }
    Cursor vox = cursorStart(s0, 1u, stn, stf, sax);
    for (int jt = 0; jt < 4 && !cursorEnd(vox); ++jt) {
      float vtn, vtf;
      uint vax;
      uint vc = cursorNext(vox, s0, 1u, vtn, vtf, vax);
      if (((sub >> vc) & 1u) == 0u || !(vtn < vtf)) continue;
      uvec3 v = s0 + uvec3(vc & 1u, (vc >> 1) & 1u, (vc >> 2) & 1u);
      uint hax;
      cellEntry(v, 1u, hax);
      uint rank = popc(sub & ((1u << vc) - 1u));
      return Hit(true, hax, base + (uMips ? 1u : 0u) + rank);
    }
  }
  return Hit(false, 0u, 0u);
}

const int kMaxLevels = 20;
uint sNode[kMaxLevels], sMask[kMaxLevels], sRank[kMaxLevels];
uvec3 sLo[kMaxLevels];
Cursor sCur[kMaxLevels];

uint pathBase(int top) {
  uint base = 0u;
  uint mip = uMips ? 1u : 0u;
  for (int d = 0; d <= top; ++d) base += mip + slotsBefore(sNode[d], d, sRank[d]);
  return base;
}

Hit traceRay(vec3 origin, vec3 dir) {
  gOrigin = origin;
  gOct = 0u;
  for (int a = 0; a < 3; ++a) {
    float d = dir[a];
    if (!(abs(d) >= 1e-30)) d = d < 0.0 ? -1e-30 : 1e-30;
    gInv[a] = 1.0 / d;
    if (d < 0.0) gOct |= 1u << a;
  }
  uint L = uint(uLevels);
  uint n = 1u << L;
  float tn = -1.0 / 0.0, tf = 1.0 / 0.0;
  uint axis = 0u;
  for (int a = 0; a < 3; ++a) {
    bool neg = ((gOct >> a) & 1u) != 0u;
    float near = planeT(a, neg ? n : 0u), far = planeT(a, neg ? 0u : n);
    if (near > tn) { tn = near; axis = uint(a); }
    if (far < tf) tf = far;
  }
  tn = max(tn, 0.0);
  if (!(tn < tf)) return Hit(false, 0u, 0u);
  if (uLodPerT > 0.0 && float(n) < uLodPerT * tn) return Hit(true, axis, 0u);
  if (L == 2u) return traceBrick(brickMask(0u), uvec3(0u), tn, tf, axis);
  int depth = 0;
  sNode[0] = 0u;
  sMask[0] = nodeWord(0u) & 255u;
  sLo[0] = uvec3(0u);
  sCur[0] = cursorStart(uvec3(0u), n / 2u, tn, tf, axis);
  for (int it = 0; it < 16384 && depth >= 0; ++it) {
    if (cursorEnd(sCur[depth])) {
      --depth;
      continue;
    }
    uint hs = 1u << (L - 1u - uint(depth));
    Cursor q = sCur[depth];
    uint c = cursorNext(q, sLo[depth], hs, tn, tf, axis);
    sCur[depth] = q;
    uint mask = sMask[depth];
    if (((mask >> c) & 1u) == 0u || !(tn < tf)) continue;
    uvec3 lo = sLo[depth] + hs * uvec3(c & 1u, (c >> 1) & 1u, (c >> 2) & 1u);
    uint rank = popc(mask & ((1u << c) - 1u));
    sRank[depth] = rank;
    uint child = childPtr(sNode[depth], rank);
    uint level = uint(depth) + 1u;
    if (uLodPerT > 0.0 && float(hs) < uLodPerT * tn) return Hit(true, axis, pathBase(depth));
    if (level + 2u == L) {
      Hit h = traceBrick(brickMask(child), lo, tn, tf, axis);
      if (h.hit) {
        h.slot += pathBase(depth);
        return h;
      }
      continue;
    }
    ++depth;
    sNode[depth] = child;
    sMask[depth] = nodeWord(child) & 255u;
    sLo[depth] = lo;
    sCur[depth] = cursorStart(lo, hs / 2u, tn, tf, axis);
  }
  return Hit(false, 0u, 0u);
}

// ---- colors (the codecs' decoders, src/color/*_codec.cpp) ---------------------------------------

uvec3 expand565(uint c, bool bc1) {
  uint r = (c >> 11) & 31u, g = (c >> 5) & 63u, b = c & 31u;
  if (bc1) return uvec3((r << 3) | (r >> 2), (g << 2) | (g >> 4), (b << 3) | (b >> 2));
  return uvec3((r * 255u + 15u) / 31u, (g * 255u + 31u) / 63u, (b * 255u + 15u) / 31u);
}

uvec3 decodeRaw(uint slot) {
  uint v = payloadU32(3u * slot);
  return uvec3(v & 255u, (v >> 8) & 255u, (v >> 16) & 255u);
}

uvec3 decodeBc1(uint slot) {
  uint w = 4u + 2u * (slot >> 4);  // 16-byte header, 8 bytes per block of 16
  uint ends = colorWord(w), idx = (colorWord(w + 1u) >> (2u * (slot & 15u))) & 3u;
  uint c0 = ends & 0xFFFFu, c1 = ends >> 16;
  uvec3 a = expand565(c0, true), b = expand565(c1, true);
  if (idx == 0u) return a;
  if (idx == 1u) return b;
  if (c0 > c1) return idx == 2u ? (2u * a + b + 1u) / 3u : (a + 2u * b + 1u) / 3u;
  return idx == 2u ? (a + b + 1u) / 2u : uvec3(0u);
}

uvec3 decodeVbr(uint slot) {
  uint m = slot >> 14, local = slot & 16383u;
  uint first = colorWord(uVbr.x + 4u * m);
  uint bit0 = colorWord(uVbr.x + 4u * m + 2u);
  uint last = m + 1u < uVbrCounts.x ? colorWord(uVbr.x + 4u * m + 4u) : uVbrCounts.y;
  // Largest block in [first, last) whose start <= local.
  uint lo = first, hi = last;
  for (int it = 0; it < 16 && hi - lo > 1u; ++it) {
    uint mid = lo + (hi - lo) / 2u;
    if ((colorWord(uVbr.y + mid) & 0x3FFFu) <= local) lo = mid; else hi = mid;
  }
  uint h = colorWord(uVbr.y + lo);
  uint color = colorWord(uVbr.z + lo);
  uint off = h >> 16;
  if (off == 0xFFFFu) {
    uint r = color & 1023u, g = (color >> 10) & 4095u, b = (color >> 22) & 1023u;
    return uvec3((r * 255u + 511u) / 1023u, (g * 255u + 2047u) / 4095u, (b * 255u + 511u) / 1023u);
  }
  uint bpw = ((h >> 14) & 3u) + 1u;
  uint bit = bit0 + off + (local - (h & 0x3FFFu)) * bpw;
  uint w = (payloadU32(uVbr.w + (bit >> 3)) >> (bit & 7u)) & ((1u << bpw) - 1u);
  uvec3 a = expand565(color & 0xFFFFu, false), b = expand565(color >> 16, false);
  uint mx = (1u << bpw) - 1u;
  const uint recip[5] = uint[5](0u, 1048576u, 349526u, 149797u, 69906u);
  return ((a * (mx - w) + b * w + mx / 2u) * recip[bpw]) >> 20;
}

// ---- shading ---------------------------------------------------------------------------------

float toLinear(float c) {
  c /= 255.0;
  return c <= 0.04045 ? c / 12.92 : pow((c + 0.055) / 1.055, 2.4);
}
float toSrgb(float v) {
  v = clamp(v, 0.0, 1.0);
  float s = v <= 0.0031308 ? 12.92 * v : 1.055 * pow(v, 1.0 / 2.4) - 0.055;
  return floor(s * 255.0 + 0.5);
}

void main() {
  float u = (2.0 * gl_FragCoord.x / uSize.x - 1.0) * uTanHalf * uAspect;
  float v = (2.0 * gl_FragCoord.y / uSize.y - 1.0) * uTanHalf;
  vec3 dir = normalize(uFwd + u * uRight + v * uUp);
  Hit h = traceRay(uEye, dir);
  vec3 rgb = uBackground;
  if (h.hit) {
    uvec3 albedo = uCodec == 1 ? decodeVbr(h.slot) : uCodec == 2 ? decodeBc1(h.slot) : decodeRaw(h.slot);
    float normal = ((gOct >> h.axis) & 1u) != 0u ? 1.0 : -1.0;
    float k = 0.3 + 0.7 * max(0.0, uLight[int(h.axis)] * normal);
    rgb = vec3(toSrgb(toLinear(float(albedo.r)) * k), toSrgb(toLinear(float(albedo.g)) * k),
               toSrgb(toLinear(float(albedo.b)) * k));
  }
  fragColor = vec4(rgb / 255.0, 1.0);
}

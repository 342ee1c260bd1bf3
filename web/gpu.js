// WebGL2 side of the viewer: the scene's arrays as integer textures laid out in rows of 2^k texels
// (so arrays larger than one row of MAX_TEXTURE_SIZE fit), the ray-casting program, one draw.

import { cameraFrame, fromZUp, kLightDir, normalize } from './camera.js';

const CODECS = { raw: 0, vbr: 1, bc1: 2 };

export class SceneDoesNotFit extends Error {}

// Row width (log2) and rows for `texels` texels under the GPU's texture size limit.
export function layout(texels, maxSize) {
  let shift = 10;
  const maxShift = Math.floor(Math.log2(maxSize));
  while (shift < maxShift && Math.ceil(texels / 2 ** shift) > maxSize) ++shift;
  const rows = Math.max(1, Math.ceil(texels / 2 ** shift));
  return { shift, width: 2 ** shift, rows, fits: rows <= maxSize };
}

// Uploads `data` (a Uint32Array of texels * components words) into a new integer texture.
function uploadTexture(gl, unit, data, components, what) {
  const maxSize = gl.getParameter(gl.MAX_TEXTURE_SIZE);
  const texels = Math.max(1, Math.floor(data.length / components));
  const l = layout(texels, maxSize);
  if (!l.fits) {
    throw new SceneDoesNotFit(`${what}: ${texels} texels need ${l.rows} rows of ${l.width}, ` +
        `more than this GPU's texture limit of ${maxSize}x${maxSize}`);
  }
  const tex = gl.createTexture();
  gl.activeTexture(gl.TEXTURE0 + unit);
  gl.bindTexture(gl.TEXTURE_2D, tex);
  const fmt = components === 1 ? gl.R32UI : gl.RG32UI;
  const ext = components === 1 ? gl.RED_INTEGER : gl.RG_INTEGER;
  gl.texStorage2D(gl.TEXTURE_2D, 1, fmt, l.width, l.rows);
  for (const p of [gl.TEXTURE_MIN_FILTER, gl.TEXTURE_MAG_FILTER]) gl.texParameteri(gl.TEXTURE_2D, p, gl.NEAREST);
  const full = Math.floor(texels / l.width);
  if (full > 0) {
    gl.texSubImage2D(gl.TEXTURE_2D, 0, 0, 0, l.width, full, ext, gl.UNSIGNED_INT,
        data.subarray(0, full * l.width * components));
  }
  const rest = texels - full * l.width;
  if (rest > 0 || data.length === 0) {
    const row = new Uint32Array(l.width * components);
    row.set(data.subarray(full * l.width * components));
    gl.texSubImage2D(gl.TEXTURE_2D, 0, 0, full, l.width, 1, ext, gl.UNSIGNED_INT, row);
  }
  return { tex, shift: l.shift, bytes: l.width * l.rows * components * 4 };
}

// An ArrayBuffer as whole u32 words (zero padded to a multiple of 4 bytes, plus one word so that
// unaligned reads near the end stay in range).
function words(buffer) {
  const n = Math.ceil(buffer.byteLength / 4) + 1;
  const out = new Uint32Array(n);
  new Uint8Array(out.buffer).set(new Uint8Array(buffer));
  return out;
}

function compile(gl, type, source) {
  const s = gl.createShader(type);
  gl.shaderSource(s, source);
  gl.compileShader(s);
  if (!gl.getShaderParameter(s, gl.COMPILE_STATUS)) {
    throw new Error(`shader compile error: ${gl.getShaderInfoLog(s)}`);
  }
  return s;
}

export class Renderer {
  // meta: data/scene.json; arrays: { nodes, bricks, big, colors } ArrayBuffers.
  constructor(gl, meta, arrays, vertSrc, fragSrc) {
    this.gl = gl;
    this.meta = meta;
    if (!(meta.codec in CODECS)) throw new Error(`codec ${meta.codec} is not decoded on the GPU`);
    if (meta.slots >= 2 ** 32) throw new SceneDoesNotFit(`${meta.slots} color slots (limit 2^32)`);
    const prog = gl.createProgram();
    gl.attachShader(prog, compile(gl, gl.VERTEX_SHADER, vertSrc));
    gl.attachShader(prog, compile(gl, gl.FRAGMENT_SHADER, fragSrc));
    gl.linkProgram(prog);
    if (!gl.getProgramParameter(prog, gl.LINK_STATUS)) {
      throw new Error(`shader link error: ${gl.getProgramInfoLog(prog)}`);
    }
    this.prog = prog;
    if (window.voxdag) window.voxdag.timeline.push(['linked', Math.round(performance.now())]);
    gl.useProgram(prog);
    this.u = {};
    const n = gl.getProgramParameter(prog, gl.ACTIVE_UNIFORMS);
    for (let i = 0; i < n; ++i) {
      const name = gl.getActiveUniform(prog, i).name.replace(/\[0\]$/, '');
      this.u[name] = gl.getUniformLocation(prog, name);
    }
    const colors = words(arrays.colors);
    this.textures = [
      uploadTexture(gl, 0, new Uint32Array(arrays.nodes), 1, 'DAG nodes'),
      uploadTexture(gl, 1, new Uint32Array(arrays.bricks), 2, 'bricks'),
      uploadTexture(gl, 2, new Uint32Array(arrays.big), 2, 'escaped counts'),
      uploadTexture(gl, 3, colors, 1, 'colors'),
    ];
    this.gpuBytes = this.textures.reduce((s, t) => s + t.bytes, 0);
    ['uNodes', 'uBricks', 'uBig', 'uColors'].forEach((name, i) => gl.uniform1i(this.u[name], i));
    gl.uniform4i(this.u.uShift, ...this.textures.map((t) => t.shift));
    gl.uniform1i(this.u.uLevels, meta.levels);
    gl.uniform1i(this.u.uMips, meta.mips ? 1 : 0);
    gl.uniform1i(this.u.uPrefix, meta.index === 'prefix' ? 1 : 0);
    gl.uniform1i(this.u.uCodec, CODECS[meta.codec]);
    if (meta.codec === 'vbr') {
      // Header: magic, version, u64 count, u64 blocks, u64 weight bits, ... (docs/codecs.md).
      const count = colors[2] + colors[3] * 2 ** 32, blocks = colors[4] + colors[5] * 2 ** 32;
      const macros = Math.ceil(count / 16384);
      const macroWord = 10, headerWord = macroWord + 4 * macros, colorWord = headerWord + blocks;
      const weightByte = 4 * (colorWord + blocks);
      // The shader's bit offsets are 32-bit: weight bits (u64 at word 6) must stay below 2^32.
      if (weightByte >= 2 ** 32 || blocks >= 2 ** 32 || colors[7] !== 0) {
        throw new SceneDoesNotFit('vbr payload with 2^32 weight bits or more (the shader addresses 32 bits)');
      }
      gl.uniform4ui(this.u.uVbr, macroWord, headerWord, colorWord, weightByte);
      gl.uniform2ui(this.u.uVbrCounts, macros, blocks);
    }
    const up = meta.up_axis;
    this.worldUp = fromZUp([0, 0, 1], up);
    gl.uniform3fv(this.u.uLight, fromZUp(normalize(kLightDir), up));
    gl.uniform3f(this.u.uBackground, 40, 44, 52);
    this.vao = gl.createVertexArray();
  }

  // Draws one frame of `camera` into the current framebuffer of width x height pixels.
  // lodPixels > 0 (mips only) stops at nodes below that many pixels.
  draw(camera, width, height, lodPixels) {
    const gl = this.gl;
    const f = cameraFrame(camera);
    gl.viewport(0, 0, width, height);
    gl.useProgram(this.prog);
    gl.bindVertexArray(this.vao);
    gl.uniform3fv(this.u.uEye, f.eye);
    gl.uniform3fv(this.u.uFwd, f.fwd);
    gl.uniform3fv(this.u.uRight, f.right);
    gl.uniform3fv(this.u.uUp, f.up);
    gl.uniform1f(this.u.uTanHalf, f.tanHalf);
    gl.uniform1f(this.u.uAspect, width / height);
    gl.uniform2f(this.u.uSize, width, height);
    const lod = this.meta.mips && lodPixels > 0 ? lodPixels * 2 * f.tanHalf / height : 0;
    gl.uniform1f(this.u.uLodPerT, lod);
    gl.drawArrays(gl.TRIANGLES, 0, 3);
  }
}

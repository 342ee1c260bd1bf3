// voxdag viewer: loads data/*, draws on demand (camera, size or settings changed), orbit and fly
// cameras (mouse, WASD, touch), the overlay, the camera in the URL hash, screenshots.
// window.voxdag = { ready, frames, error, lastMs, meta } is what the headless tests read.

import * as cam from './camera.js';
import { Renderer, SceneDoesNotFit } from './gpu.js';

const $ = (id) => document.getElementById(id);
const state = window.voxdag = { ready: false, frames: 0, error: null, lastMs: 0, meta: null, timeline: [] };
// Load timeline (ms since navigation) for diagnostics and the first-frame measurement.
const mark = (what) => state.timeline.push([what, Math.round(performance.now())]);

function fail(message) {
  state.error = message;
  $('message').textContent = message;
  $('message').hidden = false;
  console.error(`voxdag viewer: ${message}`);
}

async function fetchOk(url, kind) {
  const r = await fetch(url, { cache: 'no-store' });
  if (!r.ok) throw new Error(`${url}: HTTP ${r.status}`);
  return kind === 'json' ? r.json() : kind === 'text' ? r.text() : r.arrayBuffer();
}

async function main() {
  const opts = cam.parseHash(location.hash);
  const canvas = $('view');
  const gl = canvas.getContext('webgl2', { antialias: false, preserveDrawingBuffer: true,
    powerPreference: 'high-performance' });
  if (!gl) return fail('this browser has no WebGL2 (try another browser, or enable hardware acceleration)');
  const [meta, nodes, bricks, big, colors, vert, frag] = await Promise.all([
    fetchOk('data/scene.json', 'json'), fetchOk('data/nodes.bin'), fetchOk('data/bricks.bin'),
    fetchOk('data/big.bin'), fetchOk('data/colors.bin'),
    fetchOk('fullscreen.vert.glsl', 'text'), fetchOk('raycast.frag.glsl', 'text')]);
  state.meta = meta;
  mark('fetched');
  let renderer;
  try {
    renderer = new Renderer(gl, meta, { nodes, bricks, big, colors }, vert, frag);
  } catch (e) {
    return fail(e instanceof SceneDoesNotFit ? `this scene does not fit the GPU: ${e.message}` : e.message);
  }
  mark('uploaded');
  const worldUp = renderer.worldUp;
  // Software WebGL (SwiftShader, llvmpipe) starts at half resolution unless the hash says res=.
  const info = gl.getExtension('WEBGL_debug_renderer_info');
  const gpuName = info ? gl.getParameter(info.UNMASKED_RENDERER_WEBGL) : gl.getParameter(gl.RENDERER);
  const software = /swiftshader|llvmpipe|software/i.test(gpuName);
  state.gpu = gpuName;
  const settings = { res: opts.res > 0 ? Math.min(opts.res, 1) : software ? 0.5 : 1,
    lod: opts.lod > 0 ? opts.lod : 0, mode: opts.mode };
  let camera = opts.camera;
  if (opts.cameraError) console.warn(opts.cameraError);
  const defaultCamera = () => cam.fitCamera(meta.cells, meta.resolution, opts.view, opts.fov,
      canvas.clientWidth / Math.max(1, canvas.clientHeight), meta.up_axis);
  if (!camera || cam.cameraProblem(camera)) camera = defaultCamera();

  // ---- overlay -------------------------------------------------------------------------------
  $('overlay').hidden = !opts.ui;
  $('lod').disabled = !meta.mips;
  $('lod').value = settings.lod;
  $('res').value = settings.res;
  $('mode').value = settings.mode;
  const bpv = meta.bits_per_voxel.toFixed(3), bpc = meta.bits_per_color.toFixed(2);
  const codec = meta.transcoded_from
      ? `${meta.codec} (stored as ${meta.stored_codec}; transcoded for the GPU)` : meta.stored_codec;
  $('scene').textContent = `${meta.name}  ${meta.resolution}³  ${meta.voxels.toLocaleString()} voxels  ` +
      `${bpv} bits/voxel  ${bpc} bits/color  codec ${codec}  ${meta.index}${meta.mips ? ' mips' : ''}`;

  // Waits for the frame: gl.finish() returns at once in Chrome, a 1-pixel readback does not.
  const pixel = new Uint8Array(4);
  const sync = () => gl.readPixels(0, 0, 1, 1, gl.RGBA, gl.UNSIGNED_BYTE, pixel);
  let dirty = true;
  const times = [];
  function updateHash() {
    const h = `camera=${cam.cameraArg(camera)}&fov=${camera.fov}` +
        (settings.lod > 0 ? `&lod=${settings.lod}` : '') + (settings.res !== 1 ? `&res=${settings.res}` : '') +
        (opts.ui ? '' : '&ui=0');
    history.replaceState(null, '', `#${h}`);
    $('cmd').textContent = `voxdag render ${meta.name} -o view.png --camera ${cam.cameraArg(camera)} ` +
        `--fov ${camera.fov} --width ${canvas.width} --height ${canvas.height}` +
        (settings.lod > 0 ? ` --lod ${settings.lod}` : '');
  }
  function resize() {
    const dpr = window.devicePixelRatio || 1;
    const w = Math.max(1, Math.round(canvas.clientWidth * dpr * settings.res));
    const h = Math.max(1, Math.round(canvas.clientHeight * dpr * settings.res));
    if (canvas.width !== w || canvas.height !== h) { canvas.width = w; canvas.height = h; dirty = true; }
  }
  function frame() {
    resize();
    if (dirty || held.size) {
      step();
      const t0 = performance.now();
      renderer.draw(camera, canvas.width, canvas.height, settings.lod);
      sync();
      const ms = performance.now() - t0;
      state.lastMs = ms;
      times.push(ms);
      if (times.length > 30) times.shift();
      const avg = times.reduce((a, b) => a + b, 0) / times.length;
      const fps = 1000 / avg;
      $('stats').textContent = `${fps.toFixed(fps < 10 ? 2 : 1)} fps  ${avg.toFixed(1)} ms/frame  ` +
          `${canvas.width}×${canvas.height}  ${gpuName}${software ? ' (software)' : ''}`;
      updateHash();
      dirty = false;
      state.frames += 1;
      if (!state.ready) { mark('first frame'); state.ready = true; document.title = `voxdag: ${meta.name}`; }
    }
    requestAnimationFrame(frame);
  }

  // ---- input ---------------------------------------------------------------------------------
  const held = new Set();
  let last = performance.now();
  function step() {
    const now = performance.now();
    const dt = Math.min(0.1, (now - last) / 1000);
    last = now;
    if (!held.size) return;
    const speed = (held.has('ShiftLeft') || held.has('ShiftRight') ? 4 : 1) * meta.resolution * 0.25 * dt;
    const f = (held.has('KeyW') ? 1 : 0) - (held.has('KeyS') ? 1 : 0);
    const s = (held.has('KeyD') ? 1 : 0) - (held.has('KeyA') ? 1 : 0);
    const l = (held.has('KeyE') ? 1 : 0) - (held.has('KeyQ') ? 1 : 0);
    if (f || s || l) camera = cam.fly(camera, f * speed, s * speed, l * speed, worldUp);
  }
  const keys = new Set(['KeyW', 'KeyA', 'KeyS', 'KeyD', 'KeyQ', 'KeyE', 'ShiftLeft', 'ShiftRight']);
  window.addEventListener('keydown', (e) => {
    if (e.target.tagName === 'INPUT' || e.target.tagName === 'SELECT') return;
    if (keys.has(e.code)) { held.add(e.code); last = performance.now(); }
    if (e.code === 'KeyF') { settings.mode = settings.mode === 'fly' ? 'orbit' : 'fly'; $('mode').value = settings.mode; }
    if (e.code === 'KeyR') { camera = defaultCamera(); dirty = true; }
  });
  window.addEventListener('keyup', (e) => held.delete(e.code));
  window.addEventListener('blur', () => held.clear());
  let drag = null;
  canvas.addEventListener('contextmenu', (e) => e.preventDefault());
  canvas.addEventListener('pointerdown', (e) => {
    canvas.setPointerCapture(e.pointerId);
    drag = { x: e.clientX, y: e.clientY, button: e.button, shift: e.shiftKey };
  });
  canvas.addEventListener('pointerup', () => { drag = null; });
  canvas.addEventListener('pointermove', (e) => {
    if (!drag || pointers.size > 1) return;
    const dx = (e.clientX - drag.x) / canvas.clientHeight, dy = (e.clientY - drag.y) / canvas.clientHeight;
    drag.x = e.clientX; drag.y = e.clientY;
    if (drag.button === 2 || drag.shift) camera = cam.pan(camera, dx, dy);
    else if (settings.mode === 'fly') camera = cam.look(camera, dx * 2, dy * 2, worldUp);
    else camera = cam.orbit(camera, dx * 4, dy * 4, worldUp);
    dirty = true;
  });
  canvas.addEventListener('wheel', (e) => {
    e.preventDefault();
    const k = Math.exp(Math.sign(e.deltaY) * 0.1);
    if (settings.mode === 'fly') camera = cam.fly(camera, -Math.sign(e.deltaY) * meta.resolution * 0.02, 0, 0, worldUp);
    else camera = cam.dolly(camera, k);
    dirty = true;
  }, { passive: false });
  // Touch: one finger orbits (pointer events above), two fingers pinch to zoom.
  const pointers = new Map();
  let pinch = 0;
  canvas.addEventListener('pointerdown', (e) => { pointers.set(e.pointerId, e); });
  const forget = (e) => { pointers.delete(e.pointerId); pinch = 0; };
  canvas.addEventListener('pointerup', forget);
  canvas.addEventListener('pointercancel', forget);
  canvas.addEventListener('pointermove', (e) => {
    if (!pointers.has(e.pointerId)) return;
    pointers.set(e.pointerId, e);
    if (pointers.size !== 2) return;
    const [a, b] = [...pointers.values()];
    const d = Math.hypot(a.clientX - b.clientX, a.clientY - b.clientY);
    if (pinch > 0) { camera = cam.dolly(camera, pinch / d); dirty = true; }
    pinch = d;
  });
  window.addEventListener('resize', () => { dirty = true; });
  window.addEventListener('hashchange', () => {
    const o = cam.parseHash(location.hash);
    if (o.camera && !cam.cameraProblem(o.camera) && cam.cameraArg(o.camera) !== cam.cameraArg(camera)) {
      camera = o.camera; dirty = true;
    }
  });
  $('lod').addEventListener('input', (e) => { settings.lod = Number(e.target.value); dirty = true; });
  $('res').addEventListener('input', (e) => { settings.res = Number(e.target.value); dirty = true; });
  $('mode').addEventListener('change', (e) => { settings.mode = e.target.value; });
  $('reset').addEventListener('click', () => { camera = defaultCamera(); dirty = true; });
  $('shot').addEventListener('click', () => {
    canvas.toBlob((blob) => {
      const a = document.createElement('a');
      a.href = URL.createObjectURL(blob);
      a.download = `${meta.name.replace(/\.vdag$/, '')}-view.png`;
      a.click();
      setTimeout(() => URL.revokeObjectURL(a.href), 1000);
    }, 'image/png');
  });
  // Frame times for benchmarks: n draws of the current view, each waited for (sync), in ms.
  state.bench = (n) => {
    resize();
    const ms = [];
    for (let i = 0; i < n; ++i) {
      const t0 = performance.now();
      renderer.draw(camera, canvas.width, canvas.height, settings.lod);
      sync();
      ms.push(performance.now() - t0);
    }
    return { width: canvas.width, height: canvas.height, ms };
  };
  state.gpuBytes = renderer.gpuBytes;
  state.renderer = gl.getParameter(gl.RENDERER);
  requestAnimationFrame(frame);
}

main().catch((e) => fail(e.message || String(e)));

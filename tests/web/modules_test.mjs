// Unit tests of the viewer's modules under node (no browser): the texture layout against
// WebGL2 limits, the URL hash format, and fitCamera() against `voxdag render`'s automatic
// camera (the C++ fit_camera) for every view and up axis.
//   node modules_test.mjs VOXDAG    (builds a 64³ demo scene in a temporary folder; exit 0 pass)
import { execFileSync } from 'node:child_process';
import { mkdtempSync, readFileSync, rmSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { strict as assert } from 'node:assert';
import * as cam from '../../web/camera.js';
import { layout } from '../../web/gpu.js';

const voxdag = process.argv[2];
const tmp = mkdtempSync(join(tmpdir(), 'voxdag-web-modules-'));
process.on('exit', () => rmSync(tmp, { recursive: true, force: true }));
const file = join(tmp, 'demo.vdag');
execFileSync(voxdag, ['-q', 'demo', '-o', file, '-r', '64']);
execFileSync(voxdag, ['-q', 'export-web', file, '-o', join(tmp, 'site')]);
const sceneJson = JSON.parse(readFileSync(join(tmp, 'site/data/scene.json'), 'utf8'));

// Layout: rows of 2^k texels, k >= 10, as few rows as the limit needs; never more than the limit.
for (const [n, max] of [[1, 8192], [1024, 8192], [1025, 8192], [8192 * 8192, 8192],
  [8192 * 8192 + 1, 8192], [3e8, 16384], [16384 * 16384, 16384]]) {
  const l = layout(n, max);
  assert.equal(l.width, 2 ** l.shift);
  assert.ok(l.width <= max && l.shift >= 10, `width ${l.width} for ${n}/${max}`);
  assert.equal(l.fits, l.rows <= max);
  assert.equal(l.fits, n <= max * max, `fits for ${n} texels under ${max}`);
  if (l.fits) assert.ok(l.width * l.rows >= n);
  if (l.fits && l.shift > 10) assert.ok(Math.ceil(n / (l.width / 2)) > max, 'smallest width');
}

// Hash: the camera round-trips through cameraArg / parseHash; bad cameras are reported.
const c = { eye: [1.5, -2, 3.25], target: [4, 5, 6], up: [0, 0, 1], fov: 40 };
const h = cam.parseHash(`#camera=${cam.cameraArg(c)}&fov=40&lod=2&res=0.5&ui=0`);
assert.deepEqual(h.camera.eye, c.eye);
assert.deepEqual(h.camera.target, c.target);
assert.equal(h.fov, 40);
assert.equal(h.lod, 2);
assert.equal(h.res, 0.5);
assert.equal(h.ui, false);
assert.ok(cam.parseHash('#camera=1,2,3').cameraError);
assert.equal(cam.cameraProblem({ ...c, eye: c.target }), 'eye and target coincide');
assert.equal(cam.cameraProblem({ ...c, up: [0, 0, 0] }), 'up vector is zero');
assert.equal(cam.cameraProblem(c), null);

// fitCamera against voxdag render --json (camera printed with 3 decimals).
const meta = JSON.parse(execFileSync(voxdag, ['info', file, '--json']).toString());
assert.ok(meta.resolution > 0);
let checked = 0;
for (const view of ['front', 'iso', 'top']) {
  for (const up of ['x', 'y', 'z']) {
    const out = JSON.parse(execFileSync(voxdag, ['render', file, '-o', join(tmp, 'auto.png'), '--width', '64',
      '--height', '48', '--view', view, '--up', up, '--json']).toString());
    const want = out.camera.split(',').map(Number);
    // The cells as the viewer gets them (scene.json) come from the same occupied_cells.
    const got = cam.fitCamera(sceneJson.cells, meta.resolution, view, 50, 64 / 48, 'xyz'.indexOf(up));
    const flat = [...got.eye, ...got.target, ...got.up];
    flat.forEach((v, i) => assert.ok(Math.abs(v - want[i]) <= 0.0015 + 1e-9 * Math.abs(v),
      `${view}/${up} component ${i}: ${v} vs ${want[i]}`));
    ++checked;
  }
}
console.log(`viewer modules: layout, hash and ${checked} automatic cameras agree`);

// Drives the system chromium headless over the DevTools protocol (--remote-debugging-pipe: no
// WebSocket, no npm package, nothing downloaded) for the viewer tests.
//
//   node cdp_shot.mjs JOBS.json
// JOBS.json: { "width": 400, "height": 300, "timeout_s": 120,
//              "jobs": [ { "url": "http://127.0.0.1:8080/#camera=...", "out": "shot.png",
//                          "bench": 0 } ] }
// For each job: loads the page at width x height (device scale 1), waits until the viewer
// reports a frame (window.voxdag.ready) or an error, records console errors, uncaught exceptions
// and error log entries, saves a PNG screenshot when "out" is given, and with "bench": N > 0
// times N more frames (window.voxdag.bench). Prints one JSON line per job; exit status 0 when
// every job rendered without errors, 1 otherwise, 77 when chromium is missing (ctest: skipped).
//
// WebGL2 on SwiftShader in headless chromium needs: --headless=new --use-angle=swiftshader
// --enable-unsafe-swiftshader (docs/web.md); --no-sandbox is passed too. CHROMIUM overrides the
// browser path.
import { spawn, execFileSync } from 'node:child_process';
import { mkdtempSync, readFileSync, rmSync, writeFileSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';

const spec = JSON.parse(readFileSync(process.argv[2], 'utf8'));
const width = spec.width || 400, height = spec.height || 300;
const timeoutMs = (spec.timeout_s || 120) * 1000;

let browserPath = process.env.CHROMIUM || 'chromium';
try {
  execFileSync('sh', ['-c', `command -v ${browserPath}`], { stdio: 'ignore' });
} catch {
  console.log(JSON.stringify({ skipped: `${browserPath} not found` }));
  process.exit(77);
}

const profile = mkdtempSync(join(tmpdir(), 'voxdag-chromium-'));
const args = [
  '--headless=new', '--use-angle=swiftshader', '--enable-unsafe-swiftshader',
  '--remote-debugging-pipe', `--user-data-dir=${profile}`, `--window-size=${width},${height}`,
  '--no-first-run', '--no-default-browser-check', '--disable-extensions', '--hide-scrollbars',
  '--mute-audio', '--disable-background-timer-throttling', '--disable-renderer-backgrounding',
  '--disable-dev-shm-usage', 'about:blank'];
// No sandbox: it fails as root and in many containers, and this browser only loads the test's
// own local pages.
args.unshift('--no-sandbox');
const browser = spawn(browserPath, args, { stdio: ['ignore', 'ignore', 'pipe', 'pipe', 'pipe'] });
let stderr = '';
browser.stderr.on('data', (d) => { stderr += d; if (stderr.length > 1 << 16) stderr = stderr.slice(-(1 << 15)); });
const toBrowser = browser.stdio[3], fromBrowser = browser.stdio[4];

let nextId = 1;
const pending = new Map();
const listeners = [];
let buffer = Buffer.alloc(0);
fromBrowser.on('data', (chunk) => {
  buffer = Buffer.concat([buffer, chunk]);
  let end;
  while ((end = buffer.indexOf(0)) >= 0) {
    const msg = JSON.parse(buffer.subarray(0, end).toString('utf8'));
    buffer = buffer.subarray(end + 1);
    if (msg.id && pending.has(msg.id)) {
      const { resolve, reject } = pending.get(msg.id);
      pending.delete(msg.id);
      if (msg.error) reject(new Error(`${msg.error.message} (${msg.error.code})`));
      else resolve(msg.result);
    } else if (msg.method) {
      for (const l of listeners) l(msg);
    }
  }
});

function send(method, params = {}, sessionId) {
  const id = nextId++;
  const msg = { id, method, params };
  if (sessionId) msg.sessionId = sessionId;
  toBrowser.write(JSON.stringify(msg) + '\0');
  return new Promise((resolve, reject) => pending.set(id, { resolve, reject }));
}

const sleep = (ms) => new Promise((r) => setTimeout(r, ms));

async function runJob(job) {
  const { targetId } = await send('Target.createTarget', { url: 'about:blank' });
  const { sessionId } = await send('Target.attachToTarget', { targetId, flatten: true });
  const errors = [];
  const listener = (m) => {
    if (m.sessionId !== sessionId) return;
    if (m.method === 'Runtime.consoleAPICalled' && (m.params.type === 'error' || m.params.type === 'assert')) {
      errors.push(`console.${m.params.type}: ${m.params.args.map((a) => a.value ?? a.description).join(' ')}`);
    } else if (m.method === 'Runtime.exceptionThrown') {
      const d = m.params.exceptionDetails;
      errors.push(`exception: ${d.exception?.description || d.text}`);
    } else if (m.method === 'Log.entryAdded' && m.params.entry.level === 'error') {
      errors.push(`log: ${m.params.entry.text} ${m.params.entry.url || ''}`);
    }
  };
  listeners.push(listener);
  const s = (method, params) => send(method, params, sessionId);
  await s('Runtime.enable');
  await s('Log.enable');
  await s('Page.enable');
  await s('Emulation.setDeviceMetricsOverride', { width, height, deviceScaleFactor: 1, mobile: false });
  const t0 = Date.now();
  await s('Page.navigate', { url: job.url });
  let status = null;
  while (Date.now() - t0 < timeoutMs) {
    const r = await s('Runtime.evaluate', {
      expression: 'JSON.stringify(window.voxdag ? { ready: voxdag.ready, frames: voxdag.frames, ' +
          'error: voxdag.error, gpu: voxdag.gpu, timeline: voxdag.timeline, gpuBytes: voxdag.gpuBytes, renderer: voxdag.renderer } : null)',
      returnByValue: true });
    status = r.result.value ? JSON.parse(r.result.value) : null;
    if (status && (status.error || status.ready)) break;
    await sleep(100);
  }
  const result = { url: job.url, load_ms: Date.now() - t0, status, errors };
  if (!status || !status.ready) {
    errors.push(status?.error ? `viewer: ${status.error}` : 'timed out waiting for a frame');
    const r = await s('Runtime.evaluate', { expression: 'document.body ? document.body.innerText : ""', returnByValue: true });
    result.page_text = r.result.value;
  }
  if (status && status.ready && job.out) {
    await sleep(50);  // let the frame reach the compositor
    const shot = await s('Page.captureScreenshot', { format: 'png', captureBeyondViewport: false });
    writeFileSync(job.out, Buffer.from(shot.data, 'base64'));
    result.out = job.out;
  }
  if (status && status.ready && job.bench > 0) {
    const r = await s('Runtime.evaluate', { expression: `JSON.stringify(voxdag.bench(${job.bench}))`, returnByValue: true });
    const b = JSON.parse(r.result.value);
    const sorted = b.ms.slice().sort((x, y) => x - y);
    result.bench = { width: b.width, height: b.height, frames: b.ms.length,
      median_ms: sorted[sorted.length >> 1], min_ms: sorted[0], ms: b.ms.map((x) => Math.round(x * 10) / 10) };
  }
  listeners.splice(listeners.indexOf(listener), 1);
  await send('Target.closeTarget', { targetId });
  return result;
}

let ok = true;
const watchdog = setTimeout(() => {
  console.log(JSON.stringify({ error: 'watchdog: the browser did not answer', stderr: stderr.slice(-2000) }));
  browser.kill('SIGKILL');
  process.exit(1);
}, timeoutMs * (spec.jobs.length + 1));
try {
  await Promise.race([send('Target.setDiscoverTargets', { discover: false }),
    sleep(60000).then(() => { throw new Error('chromium did not answer within 60 s'); })]);
  for (const job of spec.jobs) {
    const r = await runJob(job);
    if (r.errors.length) ok = false;
    console.log(JSON.stringify(r));
  }
} catch (e) {
  ok = false;
  console.log(JSON.stringify({ error: e.message, stderr: stderr.slice(-2000) }));
}
clearTimeout(watchdog);
try { await Promise.race([send('Browser.close'), sleep(3000)]); } catch { /* closing */ }
browser.kill('SIGKILL');
await sleep(500);
rmSync(profile, { recursive: true, force: true, maxRetries: 5, retryDelay: 200 });
process.exit(ok ? 0 : 1);

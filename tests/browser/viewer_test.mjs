// The live viewer in a real browser: starts mocapd (the embedded default's synthetic rig with
// the classical filter, on ports of its own), opens the page in Debian's headless Chromium
// (driven by playwright-core) and checks that
//   - the skeleton moves: window.mocapViewer.subjects.actor changes between two reads, and its
//     joints span a standing person's height (metres, Y up);
//   - frames arrive at the stream's rate (30 and 60 fps streams; measured in the page, printed);
//   - a second subject that appears is drawn and listed, and removed when lost;
//   - bad input is refused and counted, the daemon staying up: a malformed WebSocket message,
//     an unknown one, a malformed HTTP request, a path outside the web root, more clients than
//     viewer.max_clients (mocap status shows the counters);
// and saves a screenshot.
//
//   node tests/browser/viewer_test.mjs --mocapd build/service/mocapd --mocap build/service/mocap
//        --out build/viewer_test [--port 31600] [--seconds 5]
import { spawn, execFileSync } from 'node:child_process';
import fs from 'node:fs';
import net from 'node:net';
import path from 'node:path';

let chromium;
try {
  ({ chromium } = await import('playwright-core'));
} catch {
  console.error('viewer_test: playwright-core is missing: run scripts/install-deps.sh ' +
                '(npm ci in tests/browser)');
  process.exit(1);
}

const args = Object.fromEntries(
  process.argv.slice(2).reduce((pairs, a, i, all) => (a.startsWith('--') ? [...pairs, [a.slice(2), all[i + 1]]] : pairs), []));
const mocapd = args.mocapd;
const mocap = args.mocap;
const outDir = args.out ?? 'viewer_test';
const basePort = Number(args.port ?? 31600);
const seconds = Number(args.seconds ?? 5);
if (!mocapd || !mocap) {
  console.error('usage: viewer_test.mjs --mocapd PATH --mocap PATH [--out DIR] [--port N] [--seconds S]');
  process.exit(2);
}
fs.mkdirSync(outDir, { recursive: true });

const sleep = (ms) => new Promise((r) => setTimeout(r, ms));
let failures = 0;
function check(ok, what) {
  console.log(`${ok ? 'ok  ' : 'FAIL'} ${what}`);
  if (!ok) failures += 1;
}

function chromiumPath() {
  for (const p of ['/usr/lib/chromium/chromium', '/usr/bin/chromium', '/usr/bin/chromium-browser'])
    if (fs.existsSync(p)) return p;
  throw new Error('no chromium: apt-get install chromium (scripts/install-deps.sh)');
}

function startMocapd(name, speed, ports) {
  const config = path.join(outDir, `${name}.yaml`);
  fs.writeFileSync(config, `# viewer_test: the embedded default's rig, the classical filter
input:
  synthetic:
    speed: ${speed}
filter:
  kind: one_euro
  lookahead: 0
publish:
  data_endpoint: tcp://127.0.0.1:${ports.data}
  control_endpoint: tcp://127.0.0.1:${ports.control}
viewer:
  listen: 127.0.0.1:${ports.viewer}
  max_clients: 3
logging:
  level: warn
  stats_interval_s: 0
`);
  const child = spawn(mocapd, ['--config', config], { stdio: ['ignore', 'inherit', 'inherit'] });
  child.exitCode_ = null;
  child.on('exit', (code, signal) => { child.exitCode_ = code ?? signal; });
  return child;
}

async function waitForHttp(url, child) {
  for (let i = 0; i < 300; ++i) {
    if (child.exitCode_ !== null) throw new Error(`mocapd exited (${child.exitCode_})`);
    try {
      const r = await fetch(url);
      if (r.ok) return;
    } catch { /* not yet */ }
    await sleep(100);
  }
  throw new Error(`${url} did not answer`);
}

async function stopMocapd(child) {
  if (child.exitCode_ !== null) return child.exitCode_;
  child.kill('SIGINT');
  for (let i = 0; i < 200 && child.exitCode_ === null; ++i) await sleep(50);
  if (child.exitCode_ === null) child.kill('SIGKILL');
  return child.exitCode_;
}

function status(ports) {
  const text = execFileSync(mocap, ['status', '--json', '--control-endpoint', `tcp://127.0.0.1:${ports.control}`,
                                    '--data-endpoint', `tcp://127.0.0.1:${ports.data}`]).toString();
  return JSON.parse(text);
}

// Sends raw bytes on a TCP connection and returns what comes back before the server closes it.
function rawRequest(port, bytes) {
  return new Promise((resolve) => {
    const socket = net.connect(port, '127.0.0.1', () => socket.write(bytes));
    let reply = '';
    socket.on('data', (d) => { reply += d.toString(); });
    socket.on('close', () => resolve(reply));
    socket.on('error', () => resolve(reply));
    socket.setTimeout(5000, () => socket.destroy());
  });
}

async function measure(page, subject, s) {
  const r = await page.evaluate(async ([name, ms]) => {
    const v = window.mocapViewer;
    const f0 = v.framesReceived, t0 = performance.now();
    await new Promise((resolve) => setTimeout(resolve, ms));
    return { frames: v.framesReceived - f0, elapsed_ms: performance.now() - t0 };
  }, [subject, s * 1000]);
  return (r.frames * 1000) / r.elapsed_ms;
}

const browser = await chromium.launch({
  executablePath: chromiumPath(),
  headless: true,
  args: ['--no-sandbox', '--enable-unsafe-swiftshader', '--use-angle=swiftshader', '--ignore-gpu-blocklist'],
});
const children = [];
try {
  const runs = [{ name: 'stream30', speed: 1, rate: 30 }, { name: 'stream60', speed: 2, rate: 60 }];
  for (const [i, run] of runs.entries()) {
    const ports = { data: basePort + 4 * i, control: basePort + 4 * i + 1, viewer: basePort + 4 * i + 2 };
    const child = startMocapd(run.name, run.speed, ports);
    children.push(child);
    const url = `http://127.0.0.1:${ports.viewer}/`;
    await waitForHttp(url, child);
    const page = await browser.newPage({ viewport: { width: 1280, height: 720 } });
    const errors = [];
    page.on('pageerror', (e) => errors.push(String(e)));
    await page.goto(url);
    await page.waitForFunction(() => window.mocapViewer && window.mocapViewer.framesReceived > 10 &&
                                     window.mocapViewer.subjects.actor, null, { timeout: 30000 });

    // The skeleton moves, in metres, Y up.
    const first = await page.evaluate(() => structuredClone(window.mocapViewer.subjects.actor));
    await sleep(500);
    const second = await page.evaluate(() => structuredClone(window.mocapViewer.subjects.actor));
    const moved = Math.max(...first.map((p, j) => Math.hypot(p[0] - second[j][0], p[1] - second[j][1], p[2] - second[j][2])));
    check(first.length > 20 && second.length === first.length, `${run.name}: ${first.length} joints`);
    check(moved > 0.01, `${run.name}: the skeleton moves (largest joint displacement in 0.5 s: ${(moved * 100).toFixed(1)} cm)`);
    const ys = second.map((p) => p[1]);
    const height = Math.max(...ys) - Math.min(...ys);
    check(height > 1.2 && height < 2.5 && Math.min(...ys) > -0.3,
          `${run.name}: joints span ${height.toFixed(2)} m in Y (a standing person, feet near the floor)`);

    const fps = await measure(page, 'actor', seconds);
    // Printed, not asserted: a shared machine decides the browser's rate (the target is
    // >= 29 fps for 30 and >= 55 for 60 on an idle one).
    console.log(`MEASURE ${run.name}: ${fps.toFixed(1)} frames/s received in the browser over ${seconds} s (stream ${run.rate} fps)`);
    check(fps > 0, `${run.name}: frames keep arriving`);

    if (i === 0) {
      await page.screenshot({ path: path.join(outDir, 'viewer.png') });
      console.log(`screenshot: ${path.join(outDir, 'viewer.png')}`);

      // Malformed and unknown client messages: refused with an error message, counted.
      const replies = await page.evaluate(() => new Promise((resolve) => {
        const ws = new WebSocket(`ws://${location.host}/ws`);
        const errors = [];
        ws.onopen = () => { ws.send('not json {'); ws.send('{"type":"launch_missiles"}'); ws.send('{"type":"ping","id":7}'); };
        ws.onmessage = (e) => {
          const m = JSON.parse(e.data);
          if (m.type === 'error') errors.push(m.error);
          if (m.type === 'pong') { ws.onclose = () => resolve({ errors, pong: m.id }); ws.close(); }
        };
      }));
      check(replies.errors.length === 2 && replies.pong === 7,
            `malformed and unknown messages answered with errors (${JSON.stringify(replies.errors)}), ping with pong`);

      // A malformed HTTP request and one outside the web root.
      const bad = await rawRequest(ports.viewer, 'NOT HTTP AT ALL\r\n\r\n');
      check(/^HTTP\/1\.1 4\d\d/.test(bad), `malformed HTTP request refused (${bad.split('\r\n')[0]})`);
      const escape = await fetch(`${url}..%2f..%2fetc%2fpasswd`);
      check(escape.status === 404, `a path outside the web root is not served (${escape.status})`);

      // More clients than viewer.max_clients (3; the page holds one): two more open, the rest refused.
      const flood = await page.evaluate(() => Promise.all(Array.from({ length: 5 }, () => new Promise((resolve) => {
        const ws = new WebSocket(`ws://${location.host}/ws`);
        ws.onopen = () => resolve('open');
        ws.onerror = () => resolve('refused');
        window.floodSockets = [...(window.floodSockets ?? []), ws];
      }))));
      const opened = flood.filter((r) => r === 'open').length;
      check(opened === 2, `connection flood bounded: ${opened} of 5 extra clients accepted with max_clients 3`);
      await page.evaluate(() => window.floodSockets.forEach((ws) => ws.close()));
      await sleep(300);

      const s = status(ports);
      const v = s.viewer ?? {};
      console.log(`mocap status viewer: ${JSON.stringify(v)}`);
      check(Number(v.clients) === 1, `mocap status: 1 viewer client (the page)`);
      check(Number(v.frames_sent ?? 0) > 0, `mocap status: frames sent ${v.frames_sent}`);
      check(Number(v.malformed_messages ?? 0) >= 2, `mocap status: malformed messages ${v.malformed_messages}`);
      check(Number(v.bad_requests ?? 0) >= 2, `mocap status: bad requests ${v.bad_requests}`);
      check(Number(v.refused_connections ?? 0) >= 3, `mocap status: refused connections ${v.refused_connections}`);
      console.log(execFileSync(mocap, ['status', '--control-endpoint', `tcp://127.0.0.1:${ports.control}`,
                                       '--data-endpoint', `tcp://127.0.0.1:${ports.data}`]).toString()
                    .split('\n').filter((l) => l.startsWith('viewer')).join('\n'));
      // Subjects that come and go (several people in the volume): the page draws a second
      // subject from its skeleton and frames, and removes it when it is lost; a subject that an
      // info no longer lists goes too. The messages are the server's (tests/service/output/
      // viewer), handed to the page's own handler next to the live stream.
      const multi = await page.evaluate(async () => {
        const v = window.mocapViewer;
        const joints = [{ name: 'Root', parent: -1, offset_m: [0, 0, 0], end_site: false, translating: true, humanoid_bone: '' },
                        { name: 'Head', parent: 0, offset_m: [0, 1.7, 0], end_site: true, translating: false, humanoid_bone: '' }];
        const frame = (name) => ({ type: 'frame', sequence: 1, frame_number: 1, capture_time_ns: 0, publish_time_ns: Date.now() * 1e6,
                                   pipeline_latency_ms: 1, subjects: [{ name, tracking: 'ok', views: 4, reprojection_error_px: 1, root_m: [2, 0, 0],
                                   translations_m: [[2, 0, 0]], rotations: [[0, 0, 0, 1], [0, 0, 0, 1]], positions_m: [[2, 0, 0], [2, 1.7, 0]], confidence: [1, 1] }] });
        const wait = (ms) => new Promise((r) => setTimeout(r, ms));
        const panel = () => document.querySelector('#subjects tbody').textContent;
        const out = {};
        v.receive({ type: 'skeleton', subject: 'subject_9', revision: 1, joints });
        v.receive({ type: 'subject', subject: 'subject_9', event: 'appeared', frame_number: 1 });
        v.receive(frame('subject_9'));
        await wait(400);
        out.appeared = { views: v.views, drawn: Boolean(v.subjects.subject_9), panel: panel().includes('subject_9') };
        v.receive({ type: 'subject', subject: 'subject_9', event: 'lost', frame_number: 1 });
        await wait(400);
        out.lost = { views: v.views, drawn: Boolean(v.subjects.subject_9), panel: panel().includes('subject_9') };
        v.receive({ type: 'skeleton', subject: 'subject_8', revision: 1, joints });
        v.receive(frame('subject_8'));
        v.receive({ ...v.info, subjects: ['actor'] });
        await wait(400);
        out.info = { views: v.views, drawn: Boolean(v.subjects.subject_8), panel: panel().includes('subject_8') };
        return out;
      });
      console.log(`subjects: ${JSON.stringify(multi)}`);
      check(multi.appeared.views.includes('subject_9') && multi.appeared.views.includes('actor') &&
            multi.appeared.drawn && multi.appeared.panel, 'a subject that appears is drawn beside the first and listed');
      check(!multi.lost.views.includes('subject_9') && multi.lost.views.includes('actor') && !multi.lost.drawn &&
            !multi.lost.panel, 'a lost subject leaves the scene and the panel; the others stay');
      check(!multi.info.views.includes('subject_8') && !multi.info.drawn && !multi.info.panel,
            'a subject the info no longer lists is removed');

      // Still streaming after all that.
      const before = await page.evaluate(() => window.mocapViewer.framesReceived);
      await sleep(500);
      check(await page.evaluate(() => window.mocapViewer.framesReceived) > before, 'the page still receives frames');
    }
    check(errors.length === 0, `${run.name}: no page errors ${errors.join('; ')}`);
    await page.close();
    const code = await stopMocapd(child);
    check(code === 0, `${run.name}: mocapd stopped cleanly (exit ${code})`);
  }
} catch (e) {
  console.error(`viewer_test: ${e.stack ?? e}`);
  failures += 1;
} finally {
  await browser.close();
  for (const c of children) await stopMocapd(c);
}
console.log(failures === 0 ? 'viewer_test: all checks passed' : `viewer_test: ${failures} checks failed`);
process.exit(failures === 0 ? 0 : 1);

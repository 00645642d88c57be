// The viewer's CPU cost (a measurement, not a test): runs `mocap bench --live` with the viewer
// on and one headless Chromium page connected for the whole run, and prints the bench's summary
// (its cpu line is the whole mocap process: daemon threads, subscriber, viewer). Compare with
// the same bench without --viewer-listen.
//
//   node tests/browser/viewer_cpu.mjs --mocap build/service/mocap [--port 47650] -- --fps 120 --frames 3600
import { spawn } from 'node:child_process';
import fs from 'node:fs';
import { chromium } from 'playwright-core';

const argv = process.argv.slice(2);
const split = argv.indexOf('--');
const own = split < 0 ? argv : argv.slice(0, split);
const benchArgs = split < 0 ? [] : argv.slice(split + 1);
const opt = (name, otherwise) => (own.includes(`--${name}`) ? own[own.indexOf(`--${name}`) + 1] : otherwise);
const mocap = opt('mocap');
const port = Number(opt('port', 47650));
const listen = `127.0.0.1:${port}`;
const executable = ['/usr/lib/chromium/chromium', '/usr/bin/chromium'].find((p) => fs.existsSync(p));

const bench = spawn(mocap, ['bench', '--live', '--viewer-listen', listen, ...benchArgs],
                    { stdio: ['ignore', 'inherit', 'inherit'] });
const done = new Promise((resolve) => bench.on('exit', resolve));
const browser = await chromium.launch({ executablePath: executable, headless: true,
  args: ['--no-sandbox', '--enable-unsafe-swiftshader', '--use-angle=swiftshader'] });
const page = await browser.newPage({ viewport: { width: 1280, height: 720 } });
for (let i = 0; i < 300; ++i) {
  try { await page.goto(`http://${listen}/`); break; } catch { await new Promise((r) => setTimeout(r, 100)); }
}
const code = await done;
const received = await page.evaluate(() => window.mocapViewer?.framesReceived ?? 0).catch(() => -1);
console.log(`viewer_cpu: the page received ${received} frames; bench exit ${code}`);
await browser.close();
process.exit(code ?? 1);

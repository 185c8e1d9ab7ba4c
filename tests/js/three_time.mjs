#!/usr/bin/env node
// How long a felt .glb takes to open in three.js: felt's viewer (viewer_samples/, GLTFLoader) in headless
// Debian Chromium (playwright-core; WebGL through SwiftShader, the flags three_check.mjs uses), and a
// front render to compare looks with.
//
//   node tests/js/three_time.mjs GLB [--screenshot PNG] [--width PX] [--timeout SECONDS]
//   node tests/js/three_time.mjs --compare A.png B.png [--min R]
//
// Timing: from the page's navigation to the viewer's first frame on screen (the loader's fetch, parse and
// Draco decode, the upload and the first draw, read back as a screenshot of the 640 x 640 canvas): one
// line "three_time: GLB: N bytes, first frame MS ms (ready MS ms, loader MS ms)".
// --screenshot: then a front render (feltRender az 0, el 0, orthographic) WIDTH px wide (default: the
// output raster's, one screen pixel per output pixel, as felt's preview draws; lines stay one screen pixel
// wide in three.js, so a closer view thins them and shows more of the layers below), fitted to the report's view_box (<stem>.json beside GLB: the preview's box, the same for two outputs of
// one felt whatever strands they hold), saved as PNG.
// --compare: the per-channel Pearson correlation of two such renders (same size), over every pixel and
// over 8 x 8 px blocks' means; exit 1 if a channel's per-pixel correlation is under --min (default none).
// Exit 77: cannot run here.
import fs from 'node:fs';
import path from 'node:path';
import { fileURLToPath } from 'node:url';
import { decodePng } from './lib/png.mjs';
import { serve } from './lib/browser.mjs';

const root = path.resolve(path.dirname(fileURLToPath(import.meta.url)), '../..');
const chromiumPath = process.env.FELT_CHROMIUM || '/usr/bin/chromium';
const args = process.argv.slice(2);

// Pearson correlation per channel of two equal-size RGBA images, per pixel and on block x block means.
function correlate(a, b, block = 8) {
  if (a.width !== b.width || a.height !== b.height) throw new Error(`sizes differ: ${a.width}x${a.height} and ${b.width}x${b.height}`);
  const r = (xs, ys) => {
    const n = xs.length;
    let ma = 0, mb = 0;
    for (let i = 0; i < n; i++) { ma += xs[i]; mb += ys[i]; }
    ma /= n; mb /= n;
    let sab = 0, saa = 0, sbb = 0;
    for (let i = 0; i < n; i++) { const p = xs[i] - ma, q = ys[i] - mb; sab += p * q; saa += p * p; sbb += q * q; }
    return saa && sbb ? sab / Math.sqrt(saa * sbb) : (saa === sbb ? 1 : 0);
  };
  const bw = Math.floor(a.width / block), bh = Math.floor(a.height / block);
  const pixel = [], blocks = [];
  for (let k = 0; k < 3; k++) {
    const xs = new Float64Array(a.width * a.height), ys = new Float64Array(a.width * a.height);
    const bx = new Float64Array(bw * bh), by = new Float64Array(bw * bh);
    for (let y = 0; y < a.height; y++) for (let x = 0; x < a.width; x++) {
      const i = y * a.width + x;
      xs[i] = a.rgba[4 * i + k]; ys[i] = b.rgba[4 * i + k];
      const bi = Math.floor(y / block), bj = Math.floor(x / block);
      if (bi < bh && bj < bw) { bx[bi * bw + bj] += xs[i]; by[bi * bw + bj] += ys[i]; }
    }
    pixel.push(r(xs, ys));
    blocks.push(r(bx, by));
  }
  return { pixel, blocks };
}

if (args[0] === '--compare') {
  const [fa, fb] = [args[1], args[2]];
  const mi = args.indexOf('--min');
  const min = mi >= 0 ? Number(args[mi + 1]) : -Infinity;
  const c = correlate(decodePng(fs.readFileSync(fa)), decodePng(fs.readFileSync(fb)));
  console.log(`three_time: ${path.basename(fa)} against ${path.basename(fb)}: per-pixel r ${c.pixel.map((x) => x.toFixed(4)).join(',')}, ` +
    `8x8 blocks r ${c.blocks.map((x) => x.toFixed(4)).join(',')}`);
  for (let k = 0; k < 3; k++)
    if (!(c.pixel[k] >= min)) {
      console.error(`three_time: FAIL: channel ${'rgb'[k]} correlates ${c.pixel[k].toFixed(4)} per pixel (need >= ${min})`);
      process.exit(1);
    }
  process.exit(0);
}

let glbPath = null, shotPath = null, width = 0, timeoutS = 600;
for (let i = 0; i < args.length; i++) {
  const a = args[i];
  if (a === '--screenshot') shotPath = path.resolve(args[++i]);
  else if (a === '--width') width = Number(args[++i]);
  else if (a === '--timeout') timeoutS = Number(args[++i]);
  else if (a.startsWith('--') || glbPath) { console.error('usage: three_time.mjs GLB [--screenshot PNG] [--width PX] [--timeout S]'); process.exit(2); }
  else glbPath = path.resolve(a);
}
if (!glbPath) { console.error('usage: three_time.mjs GLB [--screenshot PNG] [--width PX] [--timeout S]'); process.exit(2); }
if (!fs.existsSync(chromiumPath)) { console.error(`three_time: SKIP: ${chromiumPath} not found`); process.exit(77); }
let chromium;
try { ({ chromium } = await import('playwright-core')); } catch (e) {
  console.error(`three_time: SKIP: playwright-core not importable (${e.message})`); process.exit(77);
}
const label = path.basename(glbPath);
const reportPath = glbPath.replace(/\.glb$/i, '') + '.json';
const report = fs.existsSync(reportPath) ? JSON.parse(fs.readFileSync(reportPath, 'utf8')) : null;

const inputUrl = '/input/' + encodeURIComponent(label);
// The repository (the viewer, node_modules) and the file, on 127.0.0.1 (lib/browser.mjs).
const { server, origin } = await serve({ [decodeURIComponent(inputUrl)]: glbPath, '/': root });  // the file first: mounts match in order
const browser = await chromium.launch({
  executablePath: chromiumPath, headless: true,
  args: ['--headless', '--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run', '--disable-background-networking',
    '--disable-component-update', '--disable-sync', '--use-angle=swiftshader', '--enable-unsafe-swiftshader'],
});
let failure = null;
try {
  const page = await browser.newPage({ viewport: { width: 640, height: 640 } });
  const errors = [];
  page.on('pageerror', (e) => errors.push(e.message));
  // When the viewer first says it is ready, on the page's clock (from its navigation).
  await page.addInitScript(() => {
    let v;
    Object.defineProperty(window, 'feltViewer', { configurable: true, get: () => v,
      set: (x) => { v = x; if (x && x.ready && window.feltReadyAt === undefined) window.feltReadyAt = performance.now(); } });
  });
  const t0 = performance.now();
  await page.goto(`${origin}/viewer_samples/?src=${inputUrl}`);
  await page.waitForFunction(() => window.feltViewer && window.feltViewer.ready, null, { timeout: timeoutS * 1000, polling: 50 });
  const tReady = performance.now() - t0;
  const v = await page.evaluate(() => ({ error: window.feltViewer.error, loadMs: window.feltViewer.loadMs, bytes: window.feltViewer.bytes,
    vertices: window.feltViewer.vertices, readyAt: window.feltReadyAt,
    fetched: (performance.getEntriesByType('resource').find((r) => r.name.includes('/input/')) || {}).responseEnd }));
  if (v.error) throw new Error(`viewer error: ${v.error}`);
  if (errors.length) throw new Error(`page error: ${errors[0]}`);
  // The first frame drawn: the viewer has issued its draw calls; reading a pixel back waits for them.
  await page.evaluate(() => {
    const c = document.querySelector('canvas');
    const gl = c.getContext('webgl2') || c.getContext('webgl');
    gl.readPixels(0, 0, 1, 1, gl.RGBA, gl.UNSIGNED_BYTE, new Uint8Array(4));
  });
  const tFrame = performance.now() - t0;
  console.log(`three_time: ${label}: ${v.bytes} bytes, ${v.vertices} vertices, first frame ${tFrame.toFixed(0)} ms ` +
    `(seen ready ${tReady.toFixed(0)} ms; on the page's clock: file fetched ${(v.fetched || 0).toFixed(0)} ms, ready ${v.readyAt.toFixed(0)} ms, loader ${v.loadMs.toFixed(0)} ms)`);
  if (shotPath) {
    await page.evaluate(() => { document.getElementById('panel').style.display = 'none'; });
    const [pw, ph] = report ? report.output_size : [width || 640, width || 640];
    const W = width || pw, H = Math.round(W * ph / pw);
    const box = report && report.view_box ? report.view_box : null;
    // The page first grows to hold the render: resizing it redraws the viewer's own (perspective) view on
    // its resize event, which must come before the orthographic render, not over it.
    await page.setViewportSize({ width: Math.max(640, W), height: Math.max(640, H) });
    await page.evaluate(() => new Promise((ok) => requestAnimationFrame(() => requestAnimationFrame(ok))));
    await page.evaluate(([w, h, b]) => window.feltRender({ az: 0, el: 0, width: w, height: h, box: b }), [W, H, box]);
    const clip = await page.evaluate(() => { const r = document.querySelector('canvas').getBoundingClientRect(); return { x: r.x, y: r.y, width: r.width, height: r.height }; });
    await page.screenshot({ path: shotPath, clip, timeout: timeoutS * 1000 });
  }
} catch (e) {
  failure = e.message;
} finally {
  await browser.close();
  server.close();
}
if (failure) { console.error(`three_time: FAIL ${label}: ${failure}`); process.exit(1); }

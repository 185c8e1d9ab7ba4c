#!/usr/bin/env node
// 3D Tiles check of felt --merge's tileset.json (issue 27 goal 4): NASA-AMMOS 3d-tiles-renderer (npm,
// three.js; tests/js/tiles-renderer/, its own folder and lock file) streams DIR/tileset.json in headless
// Debian Chromium (playwright-core; WebGL through SwiftShader), and
//   - the front view (the piece filling the picture) correlates per channel >= --min-r (0.95) with the
//     merged preview DIR/<stem>.png, on 16 x 16 block means;
//   - a far view (the piece --far times as far) requests no leaf (no tile-K/ content): only the parent;
//   - a near view (the camera at 1/--near (16) of the front view's distance, over the piece's centre: a
//     parent texel 16 pixels wide, past the renderer's errorTarget of 16 for an error of two texels) does
//     load leaves (the tiles' strands), and its picture correlates >= --near-min-r (0.6) with that part of
//     the preview on 8 x 8 blocks: three.js draws a line one pixel wide at any zoom, so at 16x the strands
//     cover a fraction of the picture (black between them) and only the colours' places can agree.
//
//   node tests/js/tiles_check.mjs DIR [--screenshot PREFIX] [--min-r R] [--near-min-r R] [--far F] [--near N]
//
// Exit 0: every check passed; 1: a check failed (a line "tiles_check: FAIL ..." on stderr); 77: cannot
// run here (no Chromium, no tests/js/tiles-renderer/node_modules: scripts/setup --test).
import fs from 'node:fs';
import os from 'node:os';
import path from 'node:path';
import { fileURLToPath } from 'node:url';
import { SKIP, Skip, serve, launch, guardPage } from './lib/browser.mjs';
import { decodePng } from './lib/png.mjs';
import { blockMeans, pearson } from './lib/shells.mjs';

const here = path.dirname(fileURLToPath(import.meta.url));
const root = path.resolve(here, '../..');
const mods = path.join(here, 'tiles-renderer', 'node_modules');

const args = process.argv.slice(2);
if (!args.length || args[0].startsWith('--')) {
  console.error('usage: tiles_check.mjs DIR [--screenshot PREFIX] [--min-r R] [--near-min-r R] [--far F] [--near N]');
  process.exit(2);
}
const dir = path.resolve(args[0]);
const opt = (name, dflt) => { const i = args.indexOf(name); return i >= 0 ? args[i + 1] : dflt; };
const minR = Number(opt('--min-r', 0.95)), nearMinR = Number(opt('--near-min-r', 0.6));
const far = Number(opt('--far', 20)), near = Number(opt('--near', 16));
const shotPrefix = opt('--screenshot', null);
const failures = [];
const fail = (what) => { failures.push(what); console.error(`tiles_check: FAIL ${dir}: ${what}`); };

async function main() {
  if (!fs.existsSync(path.join(mods, '3d-tiles-renderer')) || !fs.existsSync(path.join(mods, 'three')))
    throw new Skip(`${mods} has no 3d-tiles-renderer or three (scripts/setup --test)`);
  const plan = JSON.parse(fs.readFileSync(path.join(dir, 'plan.json'), 'utf8'));
  const tileset = JSON.parse(fs.readFileSync(path.join(dir, 'tileset.json'), 'utf8'));
  const previewName = fs.readdirSync(dir).find((f) => f.endsWith('.png'));
  if (!previewName) throw new Error(`${dir} has no merged preview (.png)`);
  const preview = decodePng(fs.readFileSync(path.join(dir, previewName)));
  const leaves = (tileset.root.children || []).map((c) => c.content.uri);
  if (tileset.asset.version !== '1.1') fail(`asset.version is ${tileset.asset.version}, not 1.1`);
  if (!tileset.root.content) fail('the root has no content (the parent level)');
  if (leaves.length !== plan.tiles[0] * plan.tiles[1]) fail(`${leaves.length} leaves for ${plan.tiles[0]}x${plan.tiles[1]} tiles`);

  const page0 = `<!doctype html><html><body style="margin:0;background:#000">
<script type="importmap">{"imports":{"three":"/three/build/three.module.js","three/addons/":"/three/examples/jsm/",
"3d-tiles-renderer":"/tiles/build/index.js","3d-tiles-renderer/plugins":"/tiles/build/index.plugins.js"}}</script>
<script type="module">
import * as THREE from 'three';
import { TilesRenderer } from '3d-tiles-renderer';
import { GLTFExtensionsPlugin } from '3d-tiles-renderer/plugins';
import { DRACOLoader } from 'three/addons/loaders/DRACOLoader.js';
const S = 512;
const renderer = new THREE.WebGLRenderer({ antialias: false, preserveDrawingBuffer: true });
renderer.setPixelRatio(1);
renderer.setSize(S, S);
document.body.appendChild(renderer.domElement);
const scene = new THREE.Scene();
scene.background = new THREE.Color(0, 0, 0);
scene.add(new THREE.AmbientLight(0xffffff, Math.PI));  // the parent quad's standard material shows its texture
const camera = new THREE.PerspectiveCamera(30, 1, 0.001, 100);
const tiles = new TilesRenderer('/set/tileset.json');
const draco = new DRACOLoader();
draco.setDecoderPath('/three/examples/jsm/libs/draco/gltf/');
tiles.registerPlugin(new GLTFExtensionsPlugin({ dracoLoader: draco }));
tiles.group.rotation.x = -Math.PI / 2;  // the tileset's z up as three.js's y up: felt's own frame again
scene.add(tiles.group);
tiles.setCamera(camera);
tiles.setResolutionFromRenderer(camera, renderer);
window.view = async (cx, cy, dist) => {
  camera.position.set(cx, cy, dist);
  camera.lookAt(cx, cy, 0);
  camera.updateMatrixWorld();
  let still = 0;
  for (let i = 0; i < 600 && still < 20; i++) {
    tiles.update();
    renderer.render(scene, camera);
    await new Promise((r) => setTimeout(r, 25));
    still = tiles.loadProgress >= 1 ? still + 1 : 0;
  }
  tiles.update();
  renderer.render(scene, camera);
  return { progress: tiles.loadProgress };
};
window.ready = true;
</script></body></html>`;
  const tmp = fs.mkdtempSync(path.join(os.tmpdir(), 'felt-tiles-'));
  fs.writeFileSync(path.join(tmp, 'index.html'), page0);
  const { server, origin } = await serve({ '/index.html': path.join(tmp, 'index.html'), '/three/': path.join(mods, 'three'),
    '/tiles/': path.join(mods, '3d-tiles-renderer'), '/set/': dir });
  const browser = await launch(root);
  try {
    const context = await browser.newContext({ viewport: { width: 512, height: 512 } });
    const page = await context.newPage();
    const problems = await guardPage(page, origin);
    const requested = [];
    page.on('request', (r) => requested.push(decodeURIComponent(new URL(r.url()).pathname)));
    page.on('console', (m) => { if (m.type() === 'error') problems.push(`console: ${m.text()}`); });
    await page.goto(`${origin}/index.html`);
    await page.waitForFunction(() => window.ready === true, null, { timeout: 60000 });
    const lo = plan.frame.lo, hi = plan.frame.hi;
    const cx = 0.5 * (lo[0] + hi[0]), cy = 0.5 * (lo[1] + hi[1]), h = Math.max(hi[0] - lo[0], hi[1] - lo[1]);
    const front = hi[2] + 0.5 * h / Math.tan(15 * Math.PI / 180);  // the piece's top filling the picture
    const leafRequests = () => requested.filter((u) => leaves.some((l) => u.endsWith('/set/' + l)));
    const shot = async (name) => {
      const png = await page.locator('canvas').screenshot();
      if (shotPrefix) fs.writeFileSync(`${shotPrefix}${name}.png`, png);
      return decodePng(png);
    };

    // Far: the parent only.
    await page.evaluate(([x, y, d]) => window.view(x, y, d), [cx, cy, front * far]);
    const farLeaves = leafRequests().length;
    if (farLeaves) fail(`the far view (${far}x the front view's distance) requested ${farLeaves} leaves`);
    if (!requested.some((u) => u.endsWith('/set/' + tileset.root.content.uri))) fail('the far view did not load the parent');
    // Front: the preview.
    await page.evaluate(([x, y, d]) => window.view(x, y, d), [cx, cy, front]);
    const f = await shot('front');
    const a = blockMeans(f, 16), b = blockMeans(preview, 16);
    const rFront = [0, 1, 2].map((k) => pearson(a[k], b[k]).r);
    rFront.forEach((r, k) => { if (!(r >= minR)) fail(`the front view correlates ${r.toFixed(4)} with the merged preview in ${'rgb'[k]} (need >= ${minR})`); });
    // Near: the leaves, over the middle of the piece.
    await page.evaluate(([x, y, d]) => window.view(x, y, d), [cx, cy, hi[2] + (front - hi[2]) / near]);
    const nearLeaves = leafRequests().length;
    if (!nearLeaves) fail(`the near view (1/${near} of the front view's distance) requested no leaf`);
    const n = await shot('near');
    const W = preview.width, H = preview.height, half = 0.5 / near;
    const crop = [W * (0.5 - half), H * (0.5 - half), W * (0.5 + half), H * (0.5 + half)];
    const na = blockMeans(n, 8), nb = blockMeans(preview, 8, crop);
    const rNear = [0, 1, 2].map((k) => pearson(na[k], nb[k]).r);
    rNear.forEach((r, k) => { if (!(r >= nearMinR)) fail(`the near view correlates ${r.toFixed(4)} with its part of the preview in ${'rgb'[k]} (need >= ${nearMinR})`); });
    for (const p of problems) fail(p);
    console.log(`tiles_check: ${dir}: far view ${farLeaves} leaves of ${leaves.length}; front r ${rFront.map((r) => r.toFixed(4)).join(', ')}; ` +
      `near view ${nearLeaves} leaves, r ${rNear.map((r) => r.toFixed(4)).join(', ')}; ${requested.filter((u) => u.startsWith('/set/')).length} tileset requests`);
  } finally {
    await browser.close();
    server.close();
    fs.rmSync(tmp, { recursive: true, force: true });
  }
}

main().then(() => process.exit(failures.length ? 1 : 0)).catch((e) => {
  if (e instanceof Skip) { console.log(`SKIP: ${e.message}`); process.exit(SKIP); }
  console.error(`tiles_check: FAIL ${dir}: ${e.stack || e}`);
  process.exit(1);
});

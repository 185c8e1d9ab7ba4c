#!/usr/bin/env node
// three.js check of a felt .glb: opens viewer_samples/ in headless Debian Chromium (playwright-core; WebGL
// through SwiftShader) on GLB and compares what three.js's GLTFLoader built with felt's own report.
//
//   node tests/js/three_check.mjs GLB [--report JSON] [--screenshot PNG] [--timeout SECONDS] [--linear]
//        [--min-r R] [--crop X0,Y0,X1,Y1 [--crop-min-r R]] [--max-r R] [--compare-preview MIN_R]
//        [--compare-shot PNG --compare-shot-min-r R]
//
// --linear: the viewer blends in linear light (?linear=1), as felt's preview composites.
// --compare-preview MIN_R: lines and ribbons too are drawn from the preview's view and compared with felt's
// preview on block means (per-channel correlation >= MIN_R; --crop too); shells always are (--min-r).
// Shells: --min-r, the least per-channel correlation with felt's preview (default 0.95); --crop, also
// the correlation on that part of the picture (fractions of its width and height, 16 x 16 blocks), at
// least --crop-min-r (default --min-r); --max-r: the opposite assertion, that the render does NOT match
// (some channel of the whole, or of the crop, below R): the check of a path known wrong, so that the
// correlation is shown to tell a wrong texture from a right one.
// Hashed shells (--shell-alpha hashed, alphaMode MASK): each shell must be alpha-tested at the file's
// alphaCutoff, opaque and depth-written, and the front render with the shells drawn in reversed order must
// be the same picture, pixel for pixel. Lit shells (--material lit): each a MeshPhysicalMaterial whose sheen
// is on (> 0) with the file's KHR_materials_sheen factors, rendered under felt's light (the report's
// --light, --ambient, --diffuse as three.js lights). --compare-shot PNG: the front render also correlates
// with that screenshot (another run's --screenshot, of the same size: e.g. the blended shells') on the
// same blocks, each channel >= --compare-shot-min-r (default --min-r).
// JSON defaults to <stem>.json next to GLB. Exit 0: every check passed; 1: a check failed (one line
// "three_check: FAIL <file>: <what>" on stderr); 77: cannot run here (no Chromium / node_modules).
import http from 'node:http';
import fs from 'node:fs';
import path from 'node:path';
import { fileURLToPath } from 'node:url';
import { launch, playwright } from './lib/browser.mjs';

const SKIP = 77;
const root = path.resolve(path.dirname(fileURLToPath(import.meta.url)), '../..');
const chromiumPath = process.env.FELT_CHROMIUM || '/usr/bin/chromium';

function usage() {
  console.error('usage: three_check.mjs GLB [--report JSON] [--screenshot PNG] [--timeout SECONDS] [--linear] [--min-r R] [--crop X0,Y0,X1,Y1 [--crop-min-r R]] [--max-r R] [--compare-preview MIN_R]');
  process.exit(2);
}

const args = process.argv.slice(2);
let glbPath = null, reportPath = null, shotPath = null, timeoutS = 180, linearBlend = false;
let minR = 0.95, crop = null, cropMinR = null, maxR = null, comparePreview = null, compareShot = null, compareShotMinR = null;
for (let i = 0; i < args.length; i++) {
  const a = args[i];
  if (a === '--report') reportPath = args[++i];
  else if (a === '--screenshot') shotPath = args[++i];
  else if (a === '--timeout') timeoutS = Number(args[++i]);
  else if (a === '--linear') linearBlend = true;
  else if (a === '--min-r') minR = Number(args[++i]);
  else if (a === '--compare-preview') comparePreview = Number(args[++i]);
  else if (a === '--crop-min-r') cropMinR = Number(args[++i]);
  else if (a === '--max-r') maxR = Number(args[++i]);
  else if (a === '--compare-shot') compareShot = path.resolve(args[++i]);
  else if (a === '--compare-shot-min-r') compareShotMinR = Number(args[++i]);
  else if (a === '--crop') {
    crop = String(args[++i]).split(',').map(Number);
    if (crop.length !== 4 || crop.some((x) => !(x >= 0 && x <= 1)) || !(crop[0] < crop[2] && crop[1] < crop[3])) usage();
  }
  else if (a.startsWith('--') || glbPath) usage();
  else glbPath = a;
}
if (!glbPath) usage();
glbPath = path.resolve(glbPath);
reportPath = path.resolve(reportPath || glbPath.replace(/\.glb$/i, '') + '.json');
const label = path.basename(glbPath);

function fail(msg) {
  console.error(`three_check: FAIL ${label}: ${msg}`);
  process.exit(1);
}

if (!fs.existsSync(chromiumPath)) { console.error(`three_check: SKIP: ${chromiumPath} not found (scripts/setup --test installs chromium)`); process.exit(SKIP); }
if (!fs.existsSync(path.join(root, 'node_modules/three/build/three.module.js'))) {
  console.error(`three_check: SKIP: ${root}/node_modules/three missing (run scripts/setup --test)`); process.exit(SKIP);
}
try { playwright(root); } catch (e) { console.error(`three_check: SKIP: ${e.message}`); process.exit(SKIP); }
if (!fs.existsSync(glbPath)) fail(`no such file ${glbPath}`);
if (!fs.existsSync(reportPath)) fail(`no report ${reportPath}`);
const report = JSON.parse(fs.readFileSync(reportPath, 'utf8'));
// Hashed and lit shells (the report's settings; the file's own materials say the same, checked below).
// Hashed: the file's shell materials are MASK (--shell-alpha hashed, or auto under an engine target).
const settings = report.settings || {};
const { readGlb } = await import('./glb_facts.mjs');
const fileJson = fs.existsSync(glbPath) ? readGlb(new Uint8Array(fs.readFileSync(glbPath))).json : null;
const hashedShells = settings.geometry === 'shells' && !!fileJson && (fileJson.materials || []).some((m) => m.alphaMode === 'MASK');
if (settings['shell-alpha'] === 'hashed' && !hashedShells) fail("the report says --shell-alpha hashed, the file has no MASK material");
const litShells = settings.geometry === 'shells' && settings.material === 'lit';
const vec = (t) => String(t).split(',').map(Number);
const feltLight = litShells ? { dir: vec(settings.light), ambient: vec(settings.ambient), diffuse: vec(settings.diffuse) } : null;
// Shells are compared with felt's own preview, beside the .glb.
const previewFile = (report.files || []).find((f) => f.kind === 'preview' && /\.png$/.test(f.path));
const previewPath = previewFile ? path.join(path.dirname(glbPath), path.basename(previewFile.path)) : null;

// Draws the felt from the preview's view (a sculpture's from its view box), fitted as felt fits its preview,
// and compares the render with the preview on G x G block means per channel (and on --crop's part of it,
// 16 x 16 blocks): { stats, cropStats, compared (a line saying so), sculpture, W, H } or { error }.
async function compareWithPreview(page) {
  if (!previewPath || !fs.existsSync(previewPath)) return { error: 'no PNG preview beside the .glb to compare with' };
  await page.evaluate(() => { document.getElementById('panel').style.display = 'none'; });
  const [pw, ph] = report.output_size;
  const f = 640 / Math.max(pw, ph);
  const W = Math.round(pw * f), H = Math.round(ph * f);
  const G = Math.min(64, Math.floor(Math.min(pw, ph) / 2));
  // Block means of an image (or of its part r: fractions x0, y0, x1, y1) on a G x G grid, per channel,
  // 0..255 sRGB.
  const blocks = async (b64, g = G, r = [0, 0, 1, 1]) => page.evaluate(async ([data, g, r]) => {
    const bmp = await createImageBitmap(await (await fetch(data)).blob());
    const c = new OffscreenCanvas(bmp.width, bmp.height);
    const x2 = c.getContext('2d');
    x2.drawImage(bmp, 0, 0);
    const d = x2.getImageData(0, 0, bmp.width, bmp.height).data;
    const out = [new Float64Array(g * g), new Float64Array(g * g), new Float64Array(g * g)];
    const n = new Float64Array(g * g);
    const X0 = Math.round(r[0] * bmp.width), Y0 = Math.round(r[1] * bmp.height), X1 = Math.round(r[2] * bmp.width), Y1 = Math.round(r[3] * bmp.height);
    for (let y = Y0; y < Y1; y++) for (let x = X0; x < X1; x++) {
      const b = Math.floor((y - Y0) * g / (Y1 - Y0)) * g + Math.floor((x - X0) * g / (X1 - X0)), i = 4 * (y * bmp.width + x);
      for (let k = 0; k < 3; k++) out[k][b] += d[i + k];
      n[b]++;
    }
    return out.map((a) => Array.from(a, (s, j) => s / n[j]));
  }, [b64, g, r]);
  const pearson = (a, b) => {
    const n = a.length, ma = a.reduce((s, x) => s + x, 0) / n, mb = b.reduce((s, x) => s + x, 0) / n;
    let sab = 0, saa = 0, sbb = 0;
    for (let i = 0; i < n; i++) { sab += (a[i] - ma) * (b[i] - mb); saa += (a[i] - ma) ** 2; sbb += (b[i] - mb) ** 2; }
    return { r: sab / Math.sqrt(saa * sbb), dm: mb - ma };
  };
  // A sculpture's preview is from its view (a three-quarter one by default), fitted to its view box.
  const sculpture = report.kind === 'sculpture';
  const [az, el] = sculpture ? report.view : [0, 0];
  const box = sculpture ? report.view_box : null;
  await page.evaluate(([w, h, a, e, b, l]) => window.feltRender({ az: a, el: e, width: w, height: h, box: b, light: l }), [W, H, az, el, box, feltLight]);
  const shot = await page.locator('canvas').screenshot({ timeout: timeoutS * 1000, ...(shotPath ? { path: shotPath } : {}) });
  // Hashed shells: the same view with the shells drawn in reversed order, compared pixel for pixel.
  let reversed = null;
  if (hashedShells) {
    await page.evaluate(([w, h, a, e, b, l]) => window.feltRender({ az: a, el: e, width: w, height: h, box: b, light: l, reverse: true }), [W, H, az, el, box, feltLight]);
    const back = await page.locator('canvas').screenshot({ timeout: timeoutS * 1000 });
    reversed = await page.evaluate(async ([p, q]) => {
      const px = async (data) => {
        const bmp = await createImageBitmap(await (await fetch(data)).blob());
        const c = new OffscreenCanvas(bmp.width, bmp.height);
        const x2 = c.getContext('2d');
        x2.drawImage(bmp, 0, 0);
        return x2.getImageData(0, 0, bmp.width, bmp.height).data;
      };
      const a = await px(p), b = await px(q);
      let differ = 0, max = 0;
      for (let i = 0; i < a.length; i += 4) {
        const d = Math.max(Math.abs(a[i] - b[i]), Math.abs(a[i + 1] - b[i + 1]), Math.abs(a[i + 2] - b[i + 2]));
        if (d) differ++;
        max = Math.max(max, d);
      }
      return { pixels: a.length / 4, differ, max };
    }, ['data:image/png;base64,' + shot.toString('base64'), 'data:image/png;base64,' + back.toString('base64')]);
  }
  const previewB64 = 'data:image/png;base64,' + fs.readFileSync(previewPath).toString('base64'), shotB64 = 'data:image/png;base64,' + shot.toString('base64');
  const a = await blocks(previewB64);
  const b = await blocks(shotB64);
  const stats = [0, 1, 2].map((k) => pearson(a[k], b[k]));
  let cropStats = null;
  if (crop) {
    const ca = await blocks(previewB64, 16, crop), cb = await blocks(shotB64, 16, crop);
    cropStats = [0, 1, 2].map((k) => pearson(ca[k], cb[k]));
  }
  let shotStats = null;
  if (compareShot) {
    if (!fs.existsSync(compareShot)) return { error: `no screenshot ${compareShot} to compare with (--compare-shot)` };
    const c = await blocks('data:image/png;base64,' + fs.readFileSync(compareShot).toString('base64'));
    shotStats = [0, 1, 2].map((k) => pearson(c[k], b[k]));
  }
  const compared = `${sculpture ? `view ${az},${el}` : 'front'} render${feltLight ? " under felt's light" : ''} against felt's preview on ${G}x${G} blocks: r ${stats.map((s) => s.r.toFixed(4)).join(',')}, ` +
    `mean difference ${stats.map((s) => s.dm.toFixed(2)).join(',')} of 255` +
    (cropStats ? `; on the crop ${crop.join(',')} (16x16 blocks): r ${cropStats.map((s) => s.r.toFixed(4)).join(',')}` : '') +
    (shotStats ? `; against ${path.basename(path.dirname(compareShot))}/${path.basename(compareShot)}: r ${shotStats.map((s) => s.r.toFixed(4)).join(',')}` : '') +
    (reversed ? `; the shells drawn in reversed order: ${reversed.differ} of ${reversed.pixels} pixels differ (max ${reversed.max})` : '');
  return { stats, cropStats, shotStats, reversed, compared, sculpture, W, H };
}

// --geometry shells: one textured quad per shell over a base, drawn bottom to top. Checks the counts
// and materials against the report, that a front render correlates with felt's preview (>= 0.95 per
// channel on a block-averaged grid; with --linear, means within 8/255 too), and that from 35 degrees the top shell is
// displaced against the bottom one by their height difference x sin 35 (parallax). "" or what failed.
async function checkShells(page, v, eq) {
  const sh = report.glb.shells;
  eq('meshes', v.primitives, report.glb.primitives);
  eq('vertices', v.vertices, report.glb.vertices);
  eq('indices', v.indices, report.glb.indices);
  const shells = v.objects.filter((o) => /^shell[ _]/.test(o.name));
  eq('shell meshes', shells.length, sh.textures);
  let last = -Infinity;
  for (const o of v.objects) {
    if (o.type !== 'Mesh') return `object '${o.name}' is ${o.type}, expected Mesh`;
    if (!o.doubleSided) return `object '${o.name}' is not double-sided`;
    if (!(o.renderOrder > last)) return `object '${o.name}' is drawn out of order (renderOrder ${o.renderOrder} after ${last})`;
    last = o.renderOrder;
  }
  // The file's shell materials, by name (three.js writes the spaces of "shell 00 layers 0-2" as '_').
  const fileMaterial = (o) => (fileJson.materials || []).find((m) => m.name === o.name.replace(/_/g, ' '));
  for (const o of shells) {
    if (!o.map) return `shell '${o.name}' has no texture`;
    if (o.map[0] !== sh.width || o.map[1] !== sh.height) return `shell '${o.name}' texture ${o.map.join('x')}, report ${sh.width}x${sh.height}`;
    if (o.mapColorSpace !== 'srgb') return `shell '${o.name}' texture colour space '${o.mapColorSpace}', expected srgb`;
    const fm = fileMaterial(o);
    if (!fm) return `shell '${o.name}': no material of that name in the file`;
    if (hashedShells) {
      if (fm.alphaMode !== 'MASK') return `shell '${o.name}': the report says --shell-alpha hashed, the file's alphaMode is ${fm.alphaMode}`;
      if (o.transparent || !o.depthWrite || o.alphaTest !== fm.alphaCutoff)
        return `shell '${o.name}' is not alpha-tested at the file's cutoff ${fm.alphaCutoff}, opaque, with depth writes (transparent ${o.transparent}, depthWrite ${o.depthWrite}, alphaTest ${o.alphaTest})`;
    } else if (!o.transparent || o.depthWrite) return `shell '${o.name}' is not alpha-blended without depth writes`;
    if (litShells) {
      const ext = (fm.extensions || {}).KHR_materials_sheen;
      if (!ext) return `shell '${o.name}': the report says --material lit, the file's material has no KHR_materials_sheen`;
      if (o.material !== 'MeshPhysicalMaterial') return `shell '${o.name}' material ${o.material}, expected lit with sheen (MeshPhysicalMaterial)`;
      if (!(o.sheen > 0)) return `shell '${o.name}': three.js's sheen is ${o.sheen}, expected > 0 (KHR_materials_sheen)`;
      if (!(Math.abs(o.sheenRoughness - ext.sheenRoughnessFactor) <= 1e-6) || o.sheenColor.some((c, k) => !(Math.abs(c - ext.sheenColorFactor[k]) <= 1e-6)))
        return `shell '${o.name}': three.js's sheen colour ${o.sheenColor} roughness ${o.sheenRoughness}, the file's ${ext.sheenColorFactor} ${ext.sheenRoughnessFactor}`;
      // The sheen in the fibre's own colour: the shell's texture as its sheenColorTexture.
      if (ext.sheenColorTexture && !o.sheenColorMap) return `shell '${o.name}': the file's sheen has a sheenColorTexture, three.js's material no sheenColorMap`;
      // The felt's relief: a normal map of the texture's size, read as data.
      if (!fm.normalTexture) return `shell '${o.name}': the report says --material lit, the file's material has no normalTexture`;
      if (!o.normalMap || o.normalMap[0] !== sh.width || o.normalMap[1] !== sh.height || o.normalMapColorSpace === 'srgb')
        return `shell '${o.name}': three.js's normal map ${o.normalMap ? o.normalMap.join('x') + ' ' + o.normalMapColorSpace : 'missing'}, expected ${sh.width}x${sh.height}, not sRGB`;
    } else if (o.material !== 'MeshBasicMaterial') return `shell '${o.name}' material ${o.material}, expected unlit (MeshBasicMaterial)`;
  }
  const cmp = await compareWithPreview(page);
  if (cmp.error) return cmp.error;
  const { stats, cropStats, compared, sculpture, W, H } = cmp;
  if (sculpture) {
    const core = report.glb.core;
    eq('core primitives', v.core.primitives, core.primitives);
    eq('core vertices', v.core.vertices, core.vertices);
    eq('core triangles', v.core.triangles, core.triangles);
    for (const o of v.core.objects) if (o.transparent) return `core object '${o.name}' is blended, expected opaque`;
  }
  const cropNeed = cropMinR ?? minR;
  const correlated = () => {
    if (maxR !== null) {
      // The opposite assertion: some channel, of the whole or of the crop, below maxR.
      const low = Math.min(...stats.map((s) => s.r), ...(cropStats || []).map((s) => s.r));
      return low < maxR ? '' : `the render matches the preview (every channel's r >= ${maxR}, least ${low.toFixed(4)}), expected it not to (--max-r)`;
    }
    for (let k = 0; k < 3; k++) {
      if (!(stats[k].r >= minR)) return `${sculpture ? 'the view' : 'front'} render correlates ${stats[k].r.toFixed(4)} with the preview in channel ${'rgb'[k]} (need >= ${minR})`;
      if (cropStats && !(cropStats[k].r >= cropNeed)) return `on the crop ${crop.join(',')} the render correlates ${cropStats[k].r.toFixed(4)} with the preview in channel ${'rgb'[k]} (need >= ${cropNeed})`;
      // Three.js's default blends in sRGB values (darker over black); --linear blends as felt does.
      // A lit felt's light is the client's (no exposure, a surface's cosine): its lightness is not the preview's.
      if (linearBlend && !litShells && !(Math.abs(stats[k].dm) <= 8)) return `the render's mean differs from the preview's by ${stats[k].dm.toFixed(2)}/255 in channel ${'rgb'[k]} (need <= 8)`;
      const shotNeed = compareShotMinR ?? minR;
      if (cmp.shotStats && !(cmp.shotStats[k].r >= shotNeed))
        return `the render correlates ${cmp.shotStats[k].r.toFixed(4)} with ${compareShot} in channel ${'rgb'[k]} (need >= ${shotNeed})`;
    }
    // Hashed shells need no order: reversed, the same picture.
    if (cmp.reversed && cmp.reversed.differ !== 0)
      return `hashed shells drawn in reversed order change ${cmp.reversed.differ} of ${cmp.reversed.pixels} pixels (max ${cmp.reversed.max}/255): the picture depends on the draw order`;
    return '';
  };
  if (sculpture) {
    // A sculpture's shells are offset surfaces, not planes: no single parallax to predict.
    console.log(`three_check: ${label}: sculpture shells (${linearBlend ? 'linear blending' : "three.js's default sRGB blending"}): ${sh.textures} textures ${sh.width}x${sh.height} over a core of ${v.core.triangles} triangles, ${compared}`);
    const bad = correlated();
    if (bad) return bad;
    console.log(`three_check: ok ${label}: ${v.primitives} shells + ${v.core.primitives} core meshes, ${v.bytes} bytes, loaded in ${v.loadMs.toFixed(0)} ms`);
    return '';
  }
  // From 35 degrees: the top and the bottom shell alone, their centroids' shift along the screen's x.
  const idx = (o) => v.objects.indexOf(o);
  const centroid = async (only, az) => {
    const r = await page.evaluate(([w, h, o, a, l]) => window.feltRender({ az: a, el: 0, width: w, height: h, only: o, light: l }), [W, H, only, az, feltLight]);
    const png = await page.locator('canvas').screenshot({ timeout: timeoutS * 1000 });
    const c = await page.evaluate(async ([data, bg]) => {
      const bmp = await createImageBitmap(await (await fetch(data)).blob());
      const cv = new OffscreenCanvas(bmp.width, bmp.height);
      const x2 = cv.getContext('2d');
      x2.drawImage(bmp, 0, 0);
      const d = x2.getImageData(0, 0, bmp.width, bmp.height).data;
      let sw = 0, sx = 0;
      for (let y = 0; y < bmp.height; y++) for (let x = 0; x < bmp.width; x++) {
        const i = 4 * (y * bmp.width + x);
        const w = Math.abs(d[i] - bg[0]) + Math.abs(d[i + 1] - bg[1]) + Math.abs(d[i + 2] - bg[2]);
        sw += w; sx += w * (x + 0.5);
      }
      return sw ? sx / sw : NaN;
    }, ['data:image/png;base64,' + png.toString('base64'), v.background]);
    return { x: c, k: r.pixelsPerMetre };
  };
  // The shells hold different strands, so their centroids differ from the front too: the parallax is
  // what the 35-degree view adds to the front view's (cos 35 x) difference, in the 35-degree view's pixels.
  const lo = [idx(shells[0])], hi = [idx(shells[shells.length - 1])];
  const b0 = await centroid(lo, 0), t0 = await centroid(hi, 0), b35 = await centroid(lo, 35), t35 = await centroid(hi, 35);
  const want = (sh.heights_m[sh.heights_m.length - 1] - sh.heights_m[0]) * Math.sin(35 * Math.PI / 180) * b35.k;
  const shift = (t35.x - b35.x) - Math.cos(35 * Math.PI / 180) * (t0.x - b0.x) * b35.k / b0.k;
  console.log(`three_check: ${label}: shells (${linearBlend ? 'linear blending' : "three.js's default sRGB blending"}): ${sh.textures} textures ${sh.width}x${sh.height}, ${compared}; ` +
    `35 degrees: the top shell moves ${shift.toFixed(2)} px against the bottom one (their heights predict ${want.toFixed(2)} px)`);
  const bad = correlated();
  if (bad) return bad;
  if (sh.textures > 1) {
    if (!(want >= 2)) return `shells too close for a parallax test (${want.toFixed(2)} px apart at 35 degrees)`;
    if (!(Math.abs(shift - want) <= 0.15 * want + 1)) return `no parallax: from 35 degrees the top shell is ${shift.toFixed(2)} px from the bottom one, expected ${want.toFixed(2)}`;
  }
  console.log(`three_check: ok ${label}: ${v.primitives} meshes (${sh.textures} shells + base), ${v.bytes} bytes, loaded in ${v.loadMs.toFixed(0)} ms`);
  return '';
}

// A static server on a free port of 127.0.0.1: the repo root (page, node_modules) and /input/<name>, the file.
const types = { '.html': 'text/html', '.js': 'text/javascript', '.mjs': 'text/javascript', '.wasm': 'application/wasm',
  '.glb': 'model/gltf-binary', '.json': 'application/json', '.png': 'image/png', '.css': 'text/css' };
const inputUrl = '/input/' + encodeURIComponent(path.basename(glbPath));
const server = http.createServer((req, res) => {
  const url = decodeURIComponent(new URL(req.url, 'http://x').pathname);
  let file = url === decodeURIComponent(inputUrl) ? glbPath : url === '/preview.png' && previewPath ? previewPath : path.join(root, path.normalize(url));
  if (file !== glbPath && file !== previewPath && !file.startsWith(root + path.sep)) { res.writeHead(403); res.end(); return; }
  fs.stat(file, (err, st) => {
    if (!err && st.isDirectory()) { file = path.join(file, 'index.html'); }
    fs.readFile(file, (err2, data) => {
      if (err2) { res.writeHead(404); res.end('not found'); return; }
      res.writeHead(200, { 'Content-Type': types[path.extname(file)] || 'application/octet-stream', 'Cache-Control': 'no-store' });
      res.end(data);
    });
  });
});
await new Promise((ok) => server.listen(0, '127.0.0.1', ok));
const port = server.address().port;

const browser = await launch(root);  // the run's shared Chromium or one of its own (lib/browser.mjs)
let exitMsg = null;
try {
  const page = await browser.newPage({ viewport: { width: 640, height: 640 } });
  const pageErrors = [];
  page.on('pageerror', (e) => pageErrors.push(e.message));
  page.on('console', (m) => { if (m.type() === 'error' && !/Failed to load resource/.test(m.text())) pageErrors.push(m.text()); });
  page.on('response', (r) => { if (r.status() >= 400) pageErrors.push(`HTTP ${r.status()} for ${r.url()}`); });
  await page.goto(`http://127.0.0.1:${port}/viewer_samples/?src=${inputUrl}${linearBlend ? '&linear=1' : ''}`);
  try {
    await page.waitForFunction(() => window.feltViewer && window.feltViewer.ready, null, { timeout: timeoutS * 1000 });
  } catch {
    throw new Error(`viewer not ready after ${timeoutS} s${pageErrors.length ? ': ' + pageErrors[0] : ''}`);
  }
  const v = await page.evaluate(() => window.feltViewer);
  if (v.error) throw new Error(`viewer error: ${v.error}`);
  if (pageErrors.length) throw new Error(`page error: ${pageErrors[0]}`);

  // Counts: what three.js built must equal what felt says it wrote.
  const eq = (what, got, want) => { if (got !== want) throw new Error(`${what}: viewer ${got}, report ${want}`); };
  if (report.settings && report.settings.geometry === 'shells') {
    const msg = await checkShells(page, v, eq);
    if (msg) throw new Error(msg);
  } else {
    const ribbons = report.settings && report.settings.geometry === 'ribbons';
    const compress = report.settings && report.settings.compress;
    eq('primitives', v.primitives, report.glb.primitives);
    // A layer is one mesh of one primitive per chunk (six at the paper's size): its objects all carry its
    // "layer NN" name (three.js writes layer_NN, and adds _1, _2 ... to the later ones).
    // Layers a mask or a layers map left empty are not written: "grown" counts those that hold strands.
    // The .glb may leave out what cannot be seen (--keep-hidden keeps it; src/visibility.cpp): its own
    // counts are the report's glb.layers and glb.segments, every strand's without a selection.
    eq('layers', new Set(v.objects.map((o) => (/^layer[ _](\d+)/.exec(o.name || '') || [])[1])).size,
      report.glb.layers ?? report.layers.grown ?? report.layers.total);
    // The viewer's panel: one toggle per layer, however many primitives a layer is.
    eq("viewer's layer toggles", v.layers, report.glb.layers ?? report.layers.grown ?? report.layers.total);
    const segments = report.glb.segments ?? report.segments;
    if (report.glb.segments === report.segments && report.glb.vertices !== (ribbons ? 2 : 1) * report.vertices)
      throw new Error(`the glb holds every segment (${report.segments}) but ${report.glb.vertices} vertices, not the felt's ${report.vertices}`);
    eq('glb vertices', v.vertices, report.glb.vertices);
    eq('glb indices', v.indices, report.glb.indices);
    eq('file bytes', v.bytes, report.glb.bytes);
    const wantType = ribbons ? 'Mesh' : 'LineSegments';
    for (const o of v.objects) {
      if (o.type !== wantType) throw new Error(`object '${o.name}' is ${o.type}, expected ${wantType}`);
      // COLOR_0: normalized RGBA8, alpha = strand opacity, used by the material; Draco ribbons: RGB, the
      // strand opacity in the layer's material (Babylon.js ignores a Draco COLOR_0's alpha).
      const rgb = compress === 'draco' && ribbons;
      if (o.colorItemSize !== (rgb ? 3 : 4))
        throw new Error(`object '${o.name}' colour has ${o.colorItemSize} components, expected ${rgb ? '3 (RGB)' : '4 (RGBA)'}`);
      if (!o.vertexColors) throw new Error(`object '${o.name}' material does not use vertex colours`);
      if (!o.transparent) throw new Error(`object '${o.name}' material is not transparent (alphaMode BLEND)`);
      if (!o.doubleSided) throw new Error(`object '${o.name}' material is not double-sided`);
      // Each layer's alpha is its strands' opacity ("layer NN kind": the report lists them bottom first).
      const m = /^layer[ _](\d+)/.exec(o.name || '');  // three.js writes spaces in node names as _
      if (!m) throw new Error(`object '${o.name}' is not named after its layer`);
      const opacity = report.layers.opacity[Number(m[1])];
      if (typeof opacity !== 'number') throw new Error(`object '${o.name}': the report has no opacity for its layer`);
      // An opacity map (--map opacity=...) sets each strand's alpha instead: within the map's LO..HI.
      const opacityMap = (report.maps || []).find((x) => x.name === 'opacity');
      const want = opacityMap ? [Math.max(0, opacityMap.lo), Math.min(1, opacityMap.hi)] : [opacity, opacity];
      // The alpha drawn, material opacity times the vertex alpha: within half an 8-bit step of the
      // opacity, or of the map's range (plus float slack).
      const lo = o.opacity * (rgb ? 1 : o.minAlpha), hi = o.opacity * (rgb ? 1 : o.maxAlpha);
      const tol = 0.5 / 255 + 1e-6;
      if (!(lo >= want[0] - tol && lo <= want[1] + tol && hi >= want[0] - tol && hi <= want[1] + tol) ||
          (!opacityMap && !(Math.abs(lo - opacity) <= tol && Math.abs(hi - opacity) <= tol)))
        throw new Error(`object '${o.name}' alpha ${lo}..${hi} (material ${o.opacity}), expected the layer's strand opacity ${opacityMap ? `in ${want[0]}..${want[1]} (an opacity map)` : opacity}`);
    }
    // A sculpture's core: opaque triangles, as many as the report says.
    const core = report.glb.core;
    if (core) {
      eq('core primitives', v.core.primitives, core.primitives);
      eq('core vertices', v.core.vertices, core.vertices);
      eq('core triangles', v.core.triangles, core.triangles);
      for (const o of v.core.objects) if (o.type !== 'Mesh') throw new Error(`core object '${o.name}' is ${o.type}, expected Mesh`);
    } else if (v.core.primitives) throw new Error(`${v.core.primitives} core objects but the report has no core`);
    if (ribbons) {
      // A ribbon strip has two triangles per fiber segment.
      eq('ribbon triangles', v.triangles, 2 * segments);
    } else {
      eq('segments', v.segments, segments);
    }
    const ext = { draco: 'KHR_draco_mesh_compression', meshopt: 'EXT_meshopt_compression' };
    for (const [mode, name] of Object.entries(ext)) {
      if ((mode === compress) !== v.extensionsUsed.includes(name))
        throw new Error(`--compress ${compress} but extensionsUsed is [${v.extensionsUsed.join(', ')}]`);
    }

    // Front-view screenshot of the canvas: the felt fills the framed view, so many pixels differ from the
    // background, and their centroid sits near the centre (the camera is framed on the bounding box).
    // The panel floats over the canvas: hide it, or its text would count as lit pixels.
    await page.evaluate(() => { document.getElementById('panel').style.display = 'none'; });
    const png = await page.locator('canvas').screenshot({ timeout: timeoutS * 1000, ...(shotPath ? { path: shotPath } : {}) });
    const s = await page.evaluate(async ([b64, bg]) => {
      const blob = await (await fetch('data:image/png;base64,' + b64)).blob();
      const bmp = await createImageBitmap(blob);
      const c = new OffscreenCanvas(bmp.width, bmp.height);
      const g = c.getContext('2d');
      g.drawImage(bmp, 0, 0);
      const d = g.getImageData(0, 0, bmp.width, bmp.height).data;
      let n = 0, sx = 0, sy = 0;
      for (let y = 0; y < bmp.height; y++) for (let x = 0; x < bmp.width; x++) {
        const i = 4 * (y * bmp.width + x);
        if (Math.abs(d[i] - bg[0]) > 4 || Math.abs(d[i + 1] - bg[1]) > 4 || Math.abs(d[i + 2] - bg[2]) > 4) { n++; sx += x; sy += y; }
      }
      return { w: bmp.width, h: bmp.height, n, cx: n ? sx / n / bmp.width : 0, cy: n ? sy / n / bmp.height : 0 };
    }, [png.toString('base64'), v.background]);
    const frac = s.n / (s.w * s.h);
    if (frac < 0.05) throw new Error(`screenshot nearly blank: ${(100 * frac).toFixed(2)}% of ${s.w}x${s.h} pixels differ from the background (need >= 5%)`);
    if (Math.abs(s.cx - 0.5) > 0.1 || Math.abs(s.cy - 0.5) > 0.1)
      throw new Error(`felt not centred: non-background centroid at (${s.cx.toFixed(2)}, ${s.cy.toFixed(2)}) of the canvas`);

    let compared = '';
    if (comparePreview !== null) {
      const cmp = await compareWithPreview(page);
      if (cmp.error) throw new Error(cmp.error);
      for (let k = 0; k < 3; k++) {
        if (!(cmp.stats[k].r >= comparePreview))
          throw new Error(`${cmp.sculpture ? 'the view' : 'front'} render correlates ${cmp.stats[k].r.toFixed(4)} with the preview in channel ${'rgb'[k]} (need >= ${comparePreview})`);
        if (cmp.cropStats && !(cmp.cropStats[k].r >= (cropMinR ?? comparePreview)))
          throw new Error(`on the crop ${crop.join(',')} the render correlates ${cmp.cropStats[k].r.toFixed(4)} with the preview in channel ${'rgb'[k]} (need >= ${cropMinR ?? comparePreview})`);
      }
      compared = `, ${cmp.compared}`;
    }
    console.log(`three_check: ok ${label}: ${v.primitives} ${wantType} primitives in ${v.layers} layers, ${v.vertices} vertices, ` +
      (ribbons ? `${v.triangles} triangles` : `${v.segments} segments (+${v.padding} padding)`) +
      (core ? `, core ${v.core.triangles} triangles` : '') +
      `, ${v.bytes} bytes, extensions [${v.extensionsUsed.join(', ')}], ${(100 * frac).toFixed(1)}% of pixels lit, loaded in ${v.loadMs.toFixed(0)} ms${compared}`);
  }
} catch (e) {
  exitMsg = e.message;
} finally {
  await browser.close();
  server.close();
}
if (exitMsg) fail(exitMsg);

#!/usr/bin/env node
// Google model-viewer check of a felt .glb: tests/js/model-viewer/index.html in headless Debian Chromium
// puts GLB in a <model-viewer> element (npm @google/model-viewer in its own folder,
// tests/js/model-viewer/, with the three.js it pins; Draco and meshopt decoders from that folder's
// node_modules) and reports what it built, compared with felt's report and with the file's own contents
// (glb_facts.mjs).
//
//   node tests/js/model_viewer_check.mjs GLB [--report JSON] [--screenshot PNG] [--timeout SECONDS]
//        [--known-failure REGEX]
//
// Prints one line of facts: loaded or model-viewer's error event, the materials its public API lists,
// and, from its three.js scene (reached through the element's 'scene' symbol), objects, vertices,
// indices, object type, COLOR_0 min/max per channel and the lit fraction of a front screenshot.
// --geometry shells (the report's settings.geometry): a second line, the shells as model-viewer built and
// drew them and its front screenshot against felt's preview (checkShellsHere, below).
// --known-failure REGEX: the load must fail with an error matching REGEX (see babylon_check.mjs).
// Exit 0: as expected; 1: a check failed ("model_viewer_check: FAIL <file>: <what>"); 77: cannot run here.
import fs from 'node:fs';
import path from 'node:path';
import { fileURLToPath } from 'node:url';
import { SKIP, Skip, serve, launch, guardPage, measureShot } from './lib/browser.mjs';
import { checkAgainstFile } from './lib/expect.mjs';
import { decodePng } from './lib/png.mjs';
import { isShells, shellFacts, checkShells, compareBlocks } from './lib/shells.mjs';

const here = path.dirname(fileURLToPath(import.meta.url));
const root = path.resolve(here, '../..');
const mvDir = path.join(here, 'model-viewer');
const args = process.argv.slice(2);
let glbPath = null, reportPath = null, shotPath = null, timeoutS = 180, knownFailure = null;
const usage = () => { console.error('usage: model_viewer_check.mjs GLB [--report JSON] [--screenshot PNG] [--timeout S] [--known-failure REGEX]'); process.exit(2); };
for (let i = 0; i < args.length; i++) {
  const a = args[i];
  if (a === '--report') reportPath = args[++i];
  else if (a === '--screenshot') shotPath = args[++i];
  else if (a === '--timeout') timeoutS = Number(args[++i]);
  else if (a === '--known-failure') knownFailure = new RegExp(args[++i]);
  else if (a.startsWith('--') || glbPath) usage();
  else glbPath = a;
}
if (!glbPath) usage();
glbPath = path.resolve(glbPath);
reportPath = path.resolve(reportPath || glbPath.replace(/\.glb$/i, '') + '.json');
const label = path.basename(path.dirname(glbPath)) + '/' + path.basename(glbPath);
const fail = (msg) => { console.error(`model_viewer_check: FAIL ${label}: ${msg}`); process.exit(1); };
const skip = (msg) => { console.error(`model_viewer_check: SKIP: ${msg}`); process.exit(SKIP); };

for (const f of ['@google/model-viewer/dist/model-viewer.js', 'three/build/three.module.js', 'meshoptimizer/meshopt_decoder.cjs',
  'three/examples/jsm/libs/draco/gltf/draco_wasm_wrapper.js'])
  if (!fs.existsSync(path.join(mvDir, 'node_modules', f))) skip(`tests/js/model-viewer/node_modules/${f} missing (run scripts/setup --test)`);
if (!fs.existsSync(path.join(root, 'node_modules/draco3dgltf'))) skip('node_modules/draco3dgltf missing (run scripts/setup --test)');
if (!fs.existsSync(glbPath)) fail(`no such file ${glbPath}`);
if (!fs.existsSync(reportPath)) fail(`no report ${reportPath}`);
const report = JSON.parse(fs.readFileSync(reportPath, 'utf8'));
const version = JSON.parse(fs.readFileSync(path.join(mvDir, 'node_modules/@google/model-viewer/package.json'), 'utf8')).version;
const { glbFacts } = await import('./glb_facts.mjs');
const file = await glbFacts(glbPath);
let shells = null;
try { if (isShells(report)) shells = shellFacts(glbPath, report); } catch (e) { fail(e.message); }

// --geometry shells, in the page: per mesh of model-viewer's three.js scene its material (three.js's
// MeshBasicMaterial is glTF's unlit), texture size, blending, sides and height along the felt's normal
// (world z: model-viewer recentres the model); the order one frame draws them in (each mesh's
// onBeforeRender, called as the renderer draws it); and each mesh's rectangle on the screen (its
// bounding box's x-y corners through model-viewer's camera, in the element's pixels).
async function inspectShells() {
  const mv = document.querySelector('model-viewer');
  const sym = Object.getOwnPropertySymbols(mv).find((s) => s.description === 'scene');
  const scene = mv[sym];
  const objects = [], drawn = [];
  scene.target.traverse((o) => {
    if (!o.isMesh) return;
    const m = o.material;
    o.updateMatrixWorld();
    o.onBeforeRender = () => drawn.push(o.name);
    objects.push({ o, name: o.name, type: o.type, material: m.type, transparent: m.transparent, depthWrite: m.depthWrite,
      doubleSided: m.side === 2, renderOrder: o.renderOrder, userRenderOrder: o.userData.renderOrder,
      map: m.map ? { width: m.map.image.width, height: m.map.image.height, colorSpace: m.map.colorSpace } : null,
      height: o.matrixWorld.elements[14] });
  });
  scene.queueRender();
  for (let i = 0; i < 600 && drawn.length < objects.length; i++) await new Promise((r) => requestAnimationFrame(r));
  const cam = scene.getCamera(), box = mv.getBoundingClientRect();
  cam.updateMatrixWorld();
  for (const x of objects) {
    const g = x.o.geometry;
    g.computeBoundingBox();
    const c = [[g.boundingBox.min.x, g.boundingBox.max.y], [g.boundingBox.max.x, g.boundingBox.min.y]].map(([px, py]) => {
      const v = g.boundingBox.min.clone().set(px, py, 0).applyMatrix4(x.o.matrixWorld).project(cam);
      return [(v.x + 1) / 2 * box.width, (1 - v.y) / 2 * box.height];
    });
    x.rect = [c[0][0], c[0][1], c[1][0], c[1][1]];
    delete x.o;
  }
  return { objects, drawn: drawn.slice(0, objects.length), camera: cam.type, toneMapping: scene.toneMapping };
}

const { server, origin } = await serve({ '/mv/': mvDir, '/input/felt.glb': glbPath });
let browser;
try {
  browser = await launch(root);
} catch (e) {
  server.close();
  if (e instanceof Skip) skip(e.message);
  throw e;
}
let m = null, problem = null;
try {
  const page = await browser.newPage({ viewport: { width: 640, height: 640 } });
  const problems = await guardPage(page, origin);
  await page.goto(`${origin}/mv/?src=/input/felt.glb`);
  try {
    await page.waitForFunction(() => window.feltModelViewer && window.feltModelViewer.ready, null, { timeout: timeoutS * 1000 });
  } catch {
    throw new Error(`page not ready after ${timeoutS} s${problems.length ? ': ' + problems[0] : ''}`);
  }
  m = await page.evaluate(() => window.feltModelViewer);
  if (shells && !m.error) m.shells = await page.evaluate(inspectShells);
  const png = await page.locator('model-viewer').screenshot(shotPath ? { path: shotPath } : {});
  if (shells) m.png = png;
  m.shot = await measureShot(page, png, [0, 0, 0]);
  m.problems = problems.filter((p) => !/HTTP 404 for .*favicon/.test(p));
} catch (e) {
  problem = e.message;
} finally {
  await browser.close();
  server.close();
}
if (problem) fail(problem);
const offline = m.problems.filter((p) => /off this machine/.test(p));
if (offline.length) fail(offline[0]);

const f3 = (v) => v.map((x) => x.toFixed(3)).join(',');
const types = [...new Set((m.objects || []).map((o) => o.type))];
const facts = m.error
  ? `not loaded: "${m.error}"`
  : `loaded, materials [${m.materials.map((x) => x.error ? `${x.name}: ${x.error}` : `${x.name} ${x.alphaMode}${x.doubleSided ? ' double-sided' : ''}`).join('; ')}], ` +
    `${m.meshes} objects, ${m.vertices} vertices, ${m.indices} indices, ${types.join('/')}, ` +
    (m.colorMin ? `COLOR_0 min ${f3(m.colorMin)} max ${f3(m.colorMax)}, ${m.objects.every((o) => o.vertexColors) ? 'vertex colours used' : 'vertex colours NOT used'}` : 'no COLOR_0');
console.log(`model_viewer_check: ${label}: model-viewer ${version}: ${facts}; ` +
  `${(100 * m.shot.lit).toFixed(1)}% of pixels lit (mean ${m.shot.mean.map((x) => x.toFixed(0)).join(',')})`);

if (knownFailure) {
  if (!m.error) fail(`expected the known failure /${knownFailure.source}/ but model-viewer loaded the file: its behaviour changed, update README's client table and this test`);
  if (!knownFailure.test(m.error)) fail(`expected the known failure /${knownFailure.source}/, model-viewer said "${m.error}"`);
  console.log(`model_viewer_check: KNOWN FAILURE (documented in README): ${label} does not load in model-viewer: "${m.error}"`);
  process.exit(0);
}
if (m.error) fail(`model-viewer error: ${m.error}`);
if (m.problems.length) fail(m.problems[0]);
if (!m.loaded) fail('the element does not report loaded');
if (!m.sceneFound) fail("model-viewer's scene symbol not found: cannot count what it built");
if (shells) checkShellsHere();
const ribbons = report.settings.geometry === 'ribbons';
const err = checkAgainstFile({ meshes: m.meshes, vertices: m.vertices, indices: m.indices, colorMin: m.colorMin, colorMax: m.colorMax,
  alpha: m.alpha }, report, file);
if (err) fail(err);
const wantType = ribbons ? 'Mesh' : 'LineSegments';
if (types.length !== 1 || types[0] !== wantType) fail(`objects are ${types.join('/')}, expected ${wantType}`);
if (!m.objects.every((o) => o.vertexColors && o.transparent)) fail('a material does not use vertex colours or is not transparent');
// felt writes one material (Draco ribbons: one per strand opacity, all 'felt strands'); for lines model-viewer also lists the 'Default' it makes for the line
// material three.js builds, with the same settings.
if (!m.materials.some((x) => x.name === 'felt strands') || !m.materials.every((x) => x.alphaMode === 'BLEND' && x.doubleSided))
  fail(`materials ${JSON.stringify(m.materials)}: expected 'felt strands', every one BLEND and double-sided`);
if (m.shot.lit < 0.05) fail(`screenshot nearly blank: ${(100 * m.shot.lit).toFixed(2)}% of pixels lit (need >= 5%)`);
if (Math.abs(m.shot.cx - 0.5) > 0.1 || Math.abs(m.shot.cy - 0.5) > 0.1)
  fail(`felt not centred: lit centroid at (${m.shot.cx.toFixed(2)}, ${m.shot.cy.toFixed(2)})`);
console.log(`model_viewer_check: ok ${label}`);

// --geometry shells: what checkShells (lib/shells.mjs) asks of every client, with model-viewer's draw order
// as measured in one frame, and the front screenshot, cropped to where the shells land (their rectangles'
// mean: the preview is orthographic, model-viewer's camera perspective), against felt's preview on block
// means: r >= 0.98 per channel (felt's own shells composited in the reverse order correlate 0.93 with the
// preview) and means within 8/255 (model-viewer blends in the canvas's sRGB values, not in linear light
// as the preview: the file's textures blended so are 2.7-3.1/255 darker than the preview).
function checkShellsHere() {
  const s = m.shells, sh = report.glb.shells, byName = new Map(s.objects.map((o) => [o.name, o]));
  const drawn = s.drawn.map((n) => byName.get(n));
  const textured = s.objects.filter((o) => o.map);
  let stats = null, rect = null, G = 0;
  if (shells.preview && textured.length) {
    rect = [0, 1, 2, 3].map((k) => textured.reduce((a, o) => a + o.rect[k], 0) / textured.length);
    G = Math.min(48, Math.floor(Math.min(shells.preview.width, shells.preview.height) / 2));
    stats = compareBlocks(shells.preview, decodePng(m.png), G, undefined, rect);
  }
  console.log(`model_viewer_check: ${label}: shells: textures ${textured.map((o) => `${o.map.width}x${o.map.height} ${o.map.colorSpace}`).join(', ')}; ` +
    `drawn ${s.drawn.join(' < ')} (renderOrder ${[...new Set(s.objects.map((o) => o.renderOrder))].join('/')}, userData.renderOrder ` +
    `${drawn.map((o) => o.userRenderOrder).join(',')}); materials ${[...new Set(s.objects.map((o) => o.material))].join('/')}; ` +
    (stats ? `front screenshot on [${rect.map((x) => x.toFixed(1)).join(',')}] against felt's preview on ${G}x${G} blocks: ` +
      `r ${stats.map((x) => x.r.toFixed(4)).join(',')}, mean difference ${stats.map((x) => x.dm.toFixed(2)).join(',')} of 255` : 'no screenshot comparison'));
  if (s.drawn.length !== s.objects.length) fail(`one frame drew ${s.drawn.length} of the ${s.objects.length} meshes`);
  const got = { primitives: m.meshes, vertices: m.vertices, indices: m.indices,
    objects: drawn.map((o) => ({ name: o.name, texture: o.map, blend: o.transparent && !o.depthWrite, doubleSided: o.doubleSided,
      unlit: o.material === 'MeshBasicMaterial', height: o.height })) };
  const err = checkShells(got, report, shells);
  if (err) fail(err);
  for (const o of s.objects) {
    if (o.type !== 'Mesh') fail(`'${o.name}' is a ${o.type}, expected Mesh`);
    if (o.map && o.map.colorSpace !== 'srgb') fail(`'${o.name}' texture colour space '${o.map.colorSpace}', expected srgb`);
  }
  if (!stats) fail('no PNG preview beside the .glb to compare the screenshot with');
  for (let k = 0; k < 3; k++) {
    if (!(stats[k].r >= 0.98)) fail(`front screenshot correlates ${stats[k].r.toFixed(4)} with felt's preview in channel ${'rgb'[k]} (need >= 0.98)`);
    if (!(Math.abs(stats[k].dm) <= 8)) fail(`front screenshot's mean differs from felt's preview's by ${stats[k].dm.toFixed(2)}/255 in channel ${'rgb'[k]} (need <= 8)`);
  }
  console.log(`model_viewer_check: ok ${label}: ${m.meshes} meshes (${sh.textures} shells + base) textured, blended, double-sided, unlit, drawn bottom to top`);
  process.exit(0);
}

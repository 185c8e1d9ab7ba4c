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
// drew them and its front screenshot against felt's preview (checkShellsHere, below); a sculpture's, with
// its core, seen from the report's view (checkSculptureHere).
// --known-failure REGEX: the load must fail with an error matching REGEX (see babylon_check.mjs).
// Exit 0: as expected; 1: a check failed ("model_viewer_check: FAIL <file>: <what>"); 77: cannot run here.
import fs from 'node:fs';
import path from 'node:path';
import { fileURLToPath } from 'node:url';
import { SKIP, Skip, serve, launch, guardPage, measureShot } from './lib/browser.mjs';
import { checkAgainstFile } from './lib/expect.mjs';
import { decodePng } from './lib/png.mjs';
import { isShells, shellFacts, checkShells, compareBlocks, blockMeans, pearson, plainName, sculptureMeasures } from './lib/shells.mjs';

const here = path.dirname(fileURLToPath(import.meta.url));
// A sculpture is seen from the report's view through model-viewer's perspective camera at this field of
// view (degrees), to be near felt's orthographic preview (checkSculptureHere).
const SCULPTURE_FOV = 2;
const toSrgb = (l) => (l <= 0.0031308 ? 12.92 * l : 1.055 * l ** (1 / 2.4) - 0.055);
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
// The preview's background (settings.background, linear), as sRGB bytes.
const background = (report.settings.background || '0,0,0').split(',').slice(0, 3).map((x) => Math.round(255 * toSrgb(Number(x))));

// --geometry shells, in the page: per mesh of model-viewer's three.js scene its material (three.js's
// MeshBasicMaterial is glTF's unlit), texture size, blending, sides and height along the felt's normal
// (world z: model-viewer recentres the model); the order one frame draws them in (each mesh's
// onBeforeRender, called as the renderer draws it); and each mesh's rectangle on the screen (its
// bounding box's x-y corners through model-viewer's camera, in the element's pixels). A sculpture's
// (sculpture true): which meshes are the core's (under the node "core"), whether each uses vertex
// colours, each mesh's world box and each shell's vertices' moves from the core's (the same vertex i:
// offsetStats of lib/shells.mjs, written again here, in the page).
// What both shell checks ask of model-viewer's scene: one frame drew every mesh, the shared property
// check (tests/js/lib/shells.mjs) passes, every object is a Mesh and every texture sRGB.
function checkDrawnShells(s, got, shells) {
  if (s.drawn.length !== s.objects.length) fail(`one frame drew ${s.drawn.length} of the ${s.objects.length} meshes`);
  const err = checkShells(got, report, shells);
  if (err) fail(err);
  for (const o of s.objects) {
    if (o.type !== 'Mesh') fail(`'${o.name}' is a ${o.type}, expected Mesh`);
    if (o.map && o.map.colorSpace !== 'srgb') fail(`'${o.name}' texture colour space '${o.map.colorSpace}', expected srgb`);
  }
}

async function inspectShells(sculpture) {
  const mv = document.querySelector('model-viewer');
  const sym = Object.getOwnPropertySymbols(mv).find((s) => s.description === 'scene');
  const scene = mv[sym];
  const objects = [], drawn = [];
  const inCore = (o) => { for (let p = o; p; p = p.parent) if (p.name === 'core') return true; return false; };
  const world = (o, attr, point) => {
    const e = o.matrixWorld.elements, out = new Float64Array(attr.count * 3);
    for (let i = 0; i < attr.count; i++) {
      const x = attr.getX(i), y = attr.getY(i), z = attr.getZ(i);
      for (let k = 0; k < 3; k++) out[3 * i + k] = e[k] * x + e[4 + k] * y + e[8 + k] * z + (point ? e[12 + k] : 0);
    }
    return out;
  };
  scene.target.traverse((o) => {
    if (!o.isMesh) return;
    const m = o.material;
    o.updateMatrixWorld();
    o.onBeforeRender = () => drawn.push(o.name);
    objects.push({ o, name: o.name, type: o.type, material: m.type, materialName: m.name, transparent: m.transparent, depthWrite: m.depthWrite, alphaTest: m.alphaTest,
      doubleSided: m.side === 2, renderOrder: o.renderOrder, userRenderOrder: o.userData.renderOrder, vertexColors: !!m.vertexColors,
      core: sculpture && inCore(o),
      map: m.map ? { width: m.map.image.width, height: m.map.image.height, colorSpace: m.map.colorSpace } : null,
      height: o.matrixWorld.elements[14] });
  });
  if (sculpture) {
    const core = objects.find((x) => x.core);
    const cpos = core && world(core.o, core.o.geometry.attributes.position, true), cnor = core && world(core.o, core.o.geometry.attributes.normal, false);
    for (const x of objects) {
      const p = world(x.o, x.o.geometry.attributes.position, true), lo = [Infinity, Infinity, Infinity], hi = [-Infinity, -Infinity, -Infinity];
      for (let i = 0; i < p.length; i += 3) for (let k = 0; k < 3; k++) { lo[k] = Math.min(lo[k], p[i + k]); hi[k] = Math.max(hi[k], p[i + k]); }
      x.box = [lo, hi];
      if (x.core || !cpos || p.length !== cpos.length) continue;
      let min = Infinity, max = -Infinity, cosMin = Infinity;
      for (let i = 0; i < p.length; i += 3) {
        const d = [0, 1, 2].map((k) => p[i + k] - cpos[i + k]), n = [0, 1, 2].map((k) => cnor[i + k]);
        const len = Math.hypot(...d), nl = Math.hypot(...n);
        min = Math.min(min, len); max = Math.max(max, len);
        cosMin = Math.min(cosMin, len > 0 && nl > 0 ? (d[0] * n[0] + d[1] * n[1] + d[2] * n[2]) / (len * nl) : -1);
      }
      x.offset = { min, max, cosMin };
    }
  }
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

// A sculpture, in the page: model-viewer's camera turned to felt's view (az about +Y, then el about +X:
// camera-orbit theta -az, phi 90 - el) with a field of view of fov degrees at the distance that fits
// the model's bounding sphere or the view box's, whichever is larger (5% more, as its "auto";
// max-camera-orbit lifted to allow it), the element's
// background the preview's (bg, a CSS colour). Returns where felt's preview raster (W x H, fitted to the
// view box as feltRender fits it) lies on the screen: its rectangle at the depth of the box's centre, in
// the element's pixels, and the camera model-viewer set.
async function viewSculpture([az, el, fov, bg, viewBox, W, H]) {
  const mv = document.querySelector('model-viewer');
  const sym = Object.getOwnPropertySymbols(mv).find((s) => s.description === 'scene');
  const scene = mv[sym];
  // The view box's corners must be on the screen too (the preview's raster fits their projection).
  const half = Math.hypot(...[0, 1, 2].map((a) => viewBox[1][a] - viewBox[0][a])) / 2;
  const r = 1.05 * Math.max(scene.boundingSphere.radius, half) / Math.sin(fov / 2 * Math.PI / 180);
  mv.style.backgroundColor = bg;
  mv.minFieldOfView = `${fov / 2}deg`;
  mv.fieldOfView = `${fov}deg`;
  mv.maxCameraOrbit = `auto auto ${2 * r}m`;
  mv.cameraOrbit = `${-az}deg ${90 - el}deg ${r}m`;
  await mv.updateComplete;
  mv.jumpCameraToGoal();
  for (let i = 0; i < 20; i++) await new Promise((ok) => requestAnimationFrame(ok));
  let core = null;
  scene.target.traverse((o) => { if (!core && o.isMesh) for (let p = o; p; p = p.parent) if (p.name === 'core') { core = o; break; } });
  const cam = scene.getCamera(), el2 = mv.getBoundingClientRect();
  cam.updateMatrixWorld();
  core.updateMatrixWorld();
  const V = cam.matrixWorldInverse, M = core.matrixWorld;  // the file's frame to the world's
  const Vector3 = core.position.constructor;  // three.js's, as the page imports it
  let lox = Infinity, hix = -Infinity, loy = Infinity, hiy = -Infinity;
  for (let c = 0; c < 8; c++) {
    const p = new Vector3(viewBox[c & 1][0], viewBox[(c >> 1) & 1][1], viewBox[(c >> 2) & 1][2]).applyMatrix4(M).applyMatrix4(V);
    lox = Math.min(lox, p.x); hix = Math.max(hix, p.x); loy = Math.min(loy, p.y); hiy = Math.max(hiy, p.y);
  }
  const k = Math.min(W / (hix - lox), H / (hiy - loy));  // the preview's pixels a metre
  const mid = new Vector3(...[0, 1, 2].map((a) => (viewBox[0][a] + viewBox[1][a]) / 2)).applyMatrix4(M);
  const depth = -mid.clone().applyMatrix4(V).z, s = mid.clone().project(cam);
  const ppm = (el2.height / 2) * cam.projectionMatrix.elements[5] / depth;  // the screen's pixels a metre there
  const sx = (s.x + 1) / 2 * el2.width, sy = (1 - s.y) / 2 * el2.height, hw = W / (2 * k) * ppm, hh = H / (2 * k) * ppm;
  const orbit = mv.getCameraOrbit();
  return { rect: [sx - hw, sy - hh, sx + hw, sy + hh], fov: mv.getFieldOfView(), orbit: [orbit.theta * 180 / Math.PI, orbit.phi * 180 / Math.PI, orbit.radius] };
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
  // A sculpture: turned to the report's view first, so the draw order measured is the screenshot's.
  if (shells && shells.core && !m.error) {
    m.view = await page.evaluate(viewSculpture, [...report.view, SCULPTURE_FOV, `rgb(${background.join(',')})`, report.view_box,
      shells.preview ? shells.preview.width : report.output_size[0], shells.preview ? shells.preview.height : report.output_size[1]]);
  }
  if (shells && !m.error) m.shells = await page.evaluate(inspectShells, !!shells.core);
  const png = await page.locator('model-viewer').screenshot({ timeout: timeoutS * 1000, ...(shotPath ? { path: shotPath } : {}) });
  if (shells) m.png = png;
  m.shot = await measureShot(page, png, m.view ? background : [0, 0, 0]);  // a sculpture's is drawn over the preview's background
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
    (m.colorMin ? `COLOR_0 min ${f3(m.colorMin)} max ${f3(m.colorMax)}, ${m.objects.filter((o) => o.colorItemSize).every((o) => o.vertexColors) ? 'vertex colours used' : 'vertex colours NOT used'}` : 'no COLOR_0');
console.log(`model_viewer_check: ${label}: model-viewer ${version}: ${facts}; ` +
  `${(100 * m.shot.lit).toFixed(1)}% of pixels lit (mean ${m.shot.mean.map((x) => x.toFixed(0)).join(',')})`);

if (knownFailure) {
  if (!m.error) fail(`expected the known failure /${knownFailure.source}/ but model-viewer loaded the file: its behaviour changed, update docs/clients.md's client table and this test`);
  if (!knownFailure.test(m.error)) fail(`expected the known failure /${knownFailure.source}/, model-viewer said "${m.error}"`);
  console.log(`model_viewer_check: KNOWN FAILURE (documented in docs/clients.md): ${label} does not load in model-viewer: "${m.error}"`);
  process.exit(0);
}
if (m.error) fail(`model-viewer error: ${m.error}`);
if (m.problems.length) fail(m.problems[0]);
if (!m.loaded) fail('the element does not report loaded');
if (!m.sceneFound) fail("model-viewer's scene symbol not found: cannot count what it built");
if (shells) checkShellsHere();
const ribbons = report.settings.geometry === 'ribbons';
// The core (node "core": a sculpture's model, opaque triangles; an image's opaque base layers drawn as one
// textured quad, alpha-tested) counted apart, against the report's glb.core; the felt's objects against
// glb, and the file's facts without the core's (as the report's glb counts are).
const core = report.glb.core ? report.glb.core : null, image = report.kind === 'image';
const coreObjects = m.objects.filter((o) => o.core), felt = m.objects.filter((o) => !o.core);
if (core) {
  const v = coreObjects.reduce((a, o) => a + o.vertices, 0), t = coreObjects.reduce((a, o) => a + o.indices, 0) / 3;
  if (coreObjects.length !== core.primitives || t !== core.triangles || !(image ? v === core.vertices : v >= core.vertices))
    fail(`core: model-viewer ${coreObjects.length} meshes, ${v} vertices, ${t} triangles; the report's core ${core.primitives}, ${core.vertices}, ${core.triangles}`);
  if (coreObjects.some((o) => o.transparent)) fail('a core mesh is blended, expected opaque');
  if (image)
    for (const o of coreObjects)
      if (o.type !== 'Mesh' || o.alphaTest !== 0.5 || !o.map || o.map[0] !== report.output_size[0] || o.map[1] !== report.output_size[1])
        fail(`base quad '${o.name}': ${o.type}, alphaTest ${o.alphaTest}, texture ${JSON.stringify(o.map)}; expected a Mesh alpha-tested at 0.5 (MASK) ` +
          `textured at the output raster ${report.output_size.join('x')}`);
} else if (coreObjects.length) fail(`${coreObjects.length} core meshes but the report has no core`);
const sum = (k) => felt.reduce((a, o) => a + o[k], 0);
const coreFile = core ? file.perPrimitive.filter((p) => p.name === 'core') : [];
// An image's base quad is white (COLOR_0 1): its colours are the strands' alone, against the file's.
const feltFile = core ? { ...file, vertices: file.vertices - coreFile.reduce((a, p) => a + p.vertices, 0),
  indices: file.indices - coreFile.reduce((a, p) => a + p.indices, 0), ...(image ? { color: file.felt.color, alpha: file.felt.alpha } : {}) } : file;
const err = checkAgainstFile({ meshes: felt.length, vertices: sum('vertices'), indices: sum('indices'),
  colorMin: core && image ? m.feltColorMin : m.colorMin, colorMax: core && image ? m.feltColorMax : m.colorMax,
  alpha: core && image ? m.feltAlpha : m.alpha }, report, feltFile);
if (err) fail(err);
const wantType = ribbons ? 'Mesh' : 'LineSegments';
const feltTypes = [...new Set(felt.map((o) => o.type))];
if (feltTypes.length !== 1 || feltTypes[0] !== wantType) fail(`objects are ${feltTypes.join('/')}, expected ${wantType}`);
if (!felt.every((o) => o.vertexColors && o.transparent)) fail('a material does not use vertex colours or is not transparent');
// felt writes one material (Draco ribbons: one per strand opacity, all 'felt strands'); for lines model-viewer also lists the 'Default' it makes for the line
// material three.js builds, with the same settings.
const feltMaterials = m.materials.filter((x) => !(core && /^core /.test(x.name || '')));  // a core's are opaque
if (!feltMaterials.some((x) => x.name === 'felt strands') || !feltMaterials.every((x) => x.alphaMode === 'BLEND' && x.doubleSided))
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
  if (shells.core) checkSculptureHere();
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
  const got = { primitives: m.meshes, vertices: m.vertices, indices: m.indices,
    objects: drawn.map((o) => ({ name: o.name, texture: o.map, blend: o.transparent && !o.depthWrite, alphaTest: o.alphaTest, doubleSided: o.doubleSided,
      unlit: o.material === 'MeshBasicMaterial', height: o.height })) };
  checkDrawnShells(s, got, shells);
  if (!stats) fail('no PNG preview beside the .glb to compare the screenshot with');
  // Hashed shells (alphaMode MASK) are dithered: 0.97 (issue 30's bar), where blended ones hold 0.98.
  const need = shells.nodes.some((n) => n.material.alphaMode === 'MASK') ? 0.97 : 0.98;
  for (let k = 0; k < 3; k++) {
    if (!(stats[k].r >= need)) fail(`front screenshot correlates ${stats[k].r.toFixed(4)} with felt's preview in channel ${'rgb'[k]} (need >= ${need})`);
    if (!(Math.abs(stats[k].dm) <= 8)) fail(`front screenshot's mean differs from felt's preview's by ${stats[k].dm.toFixed(2)}/255 in channel ${'rgb'[k]} (need <= 8)`);
  }
  console.log(`model_viewer_check: ok ${label}: ${m.meshes} meshes (${sh.textures} shells + base) textured, ` +
    `${need < 0.98 ? 'alpha-tested (MASK, any order)' : 'blended'}, double-sided, unlit, drawn bottom to top`);
  process.exit(0);
}

// A sculpture's shells: checkShells (lib/shells.mjs) with the core counted apart, the draw order one frame
// drew (the core's meshes, opaque, before the shells), each shell's box and its vertices' moves from the
// core's; and a screenshot from the report's view (viewSculpture: model-viewer's perspective camera at a
// narrow field of view, SCULPTURE_FOV) against felt's preview where that preview's raster lies on the
// screen, on block means.
function checkSculptureHere() {
  const s = m.shells, sh = report.glb.shells, v = m.view;
  const at = (o) => m.objects[s.objects.indexOf(o)];  // the page's counts, in the same traversal order
  const byName = new Map(s.objects.map((o) => [o.name, o]));
  const core = s.objects.filter((o) => o.core), drawn = s.drawn.map((n) => byName.get(n)).filter((o) => !o.core);
  const got = { primitives: drawn.length, vertices: drawn.reduce((a, o) => a + at(o).vertices, 0), indices: drawn.reduce((a, o) => a + at(o).indices, 0),
    objects: drawn.map((o) => ({ name: o.name, texture: o.map, blend: o.transparent && !o.depthWrite, doubleSided: o.doubleSided,
      unlit: o.material === 'MeshBasicMaterial', box: o.box, offset: o.offset })),
    core: { primitives: core.length, vertices: new Set(core.map((o) => at(o).vertices)).size === 1 ? at(core[0]).vertices : undefined,
      triangles: core.reduce((a, o) => a + at(o).indices / 3, 0), box: core.length ? core[0].box : null,
      objects: core.map((o) => ({ name: o.materialName, blend: o.transparent, texture: o.map, unlit: o.material === 'MeshBasicMaterial', vertexColors: o.vertexColors })) },
    order: s.drawn };
  const G = Math.min(64, Math.floor(Math.min(shells.preview ? shells.preview.width : 0, shells.preview ? shells.preview.height : 0) / 2));
  let stats = null, inside = null;
  if (shells.preview) {
    let a, b;
    try { a = blockMeans(shells.preview, G); b = blockMeans(decodePng(m.png), G, v.rect); } catch (e) { fail(`the preview's raster on the screen [${v.rect.map((x) => x.toFixed(1))}]: ${e.message}`); }
    stats = [0, 1, 2].map((k) => pearson(a[k], b[k]));
    // Inside the silhouette: the blocks whose preview, and every neighbour's, is off the background by
    // more than 32/255 in a channel, so the outline's agreement does not count.
    const off = (j) => [0, 1, 2].some((k) => Math.abs(a[k][j] - background[k]) > 32), blocks = [];
    for (let y = 1; y < G - 1; y++) for (let x = 1; x < G - 1; x++)
      if ([-1, 0, 1].every((dy) => [-1, 0, 1].every((dx) => off((y + dy) * G + x + dx)))) blocks.push(y * G + x);
    inside = { n: blocks.length, stats: [0, 1, 2].map((k) => pearson(blocks.map((j) => a[k][j]), blocks.map((j) => b[k][j]))) };
  }
  const inOrder = shells.nodes.map((n) => got.objects.find((o) => plainName(o.name) === n.name));
  console.log(`model_viewer_check: ${label}: sculpture shells: core ${core.map((o) => `'${o.materialName}' ${o.material}${o.transparent ? ' transparent' : ' opaque'}` +
    `${o.vertexColors ? ' vertex colours' : ''} ${o.map ? `${o.map.width}x${o.map.height} ${o.map.colorSpace}` : 'no texture'}`).join(', ')}; ` +
    `shells ${drawn.map((o) => `${o.map ? `${o.map.width}x${o.map.height} ${o.map.colorSpace}` : 'no texture'}`).join(', ')}; drawn ${s.drawn.join(' < ')} ` +
    `(renderOrder ${[...new Set(s.objects.map((o) => o.renderOrder))].join('/')}); materials ${[...new Set(s.objects.map((o) => o.material))].join('/')}; ` +
    `${sculptureMeasures(inOrder.map((o) => o || {}), got.core.box, sh.heights_m)}; camera-orbit ${v.orbit.map((x) => x.toFixed(3)).join(' ')}, field of view ${v.fov.toFixed(2)} deg; ` +
    (stats ? `view ${report.view.join(',')} screenshot on [${v.rect.map((x) => x.toFixed(1)).join(',')}] against felt's preview on ${G}x${G} blocks: ` +
      `r ${stats.map((x) => x.r.toFixed(4)).join(',')}, mean difference ${stats.map((x) => x.dm.toFixed(2)).join(',')} of 255; inside the silhouette (${inside.n} blocks) ` +
      `r ${inside.stats.map((x) => x.r.toFixed(4)).join(',')}, mean difference ${inside.stats.map((x) => x.dm.toFixed(2)).join(',')}` : 'no screenshot comparison'));
  checkDrawnShells(s, got, shells);
  if (!stats) fail('no PNG preview beside the .glb to compare the screenshot with');
  if (!(inside.n >= G * G / 10)) fail(`only ${inside.n} of the ${G}x${G} blocks lie inside the preview's silhouette (need a tenth)`);
  for (let k = 0; k < 3; k++) {
    if (!(stats[k].r >= 0.95)) fail(`the view's screenshot correlates ${stats[k].r.toFixed(4)} with felt's preview in channel ${'rgb'[k]} (need >= 0.95)`);
    if (!(inside.stats[k].r >= 0.95)) fail(`inside the silhouette the view's screenshot correlates ${inside.stats[k].r.toFixed(4)} with felt's preview in channel ${'rgb'[k]} (need >= 0.95)`);
    if (!(Math.abs(stats[k].dm) <= 8)) fail(`the view's screenshot's mean differs from felt's preview's by ${stats[k].dm.toFixed(2)}/255 in channel ${'rgb'[k]} (need <= 8)`);
  }
  console.log(`model_viewer_check: ok ${label}: ${core.length} core + ${drawn.length} shell meshes, the core opaque with the model's texture, the shells textured, ` +
    `blended, double-sided, unlit, drawn after it bottom to top, each the core moved out by its height`);
  process.exit(0);
}

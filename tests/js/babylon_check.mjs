#!/usr/bin/env node
// Babylon.js check of a felt .glb: tests/js/babylon/index.html in headless Debian Chromium loads GLB with
// Babylon's glTF loader (npm babylonjs + babylonjs-loaders; Draco and meshopt decoders from node_modules)
// and reports what Babylon built, compared with felt's report and with the file's own contents
// (glb_facts.mjs, decoded by the compressors' reference decoders).
//
//   node tests/js/babylon_check.mjs GLB [--report JSON] [--screenshot PNG] [--timeout SECONDS]
//        [--known-failure REGEX]
//
// Prints one line of facts: loaded or Babylon's error, meshes, vertices, indices, draw mode, COLOR_0
// min/max per channel, alpha, whether the strands blend, and the lit fraction of a front screenshot.
// With no option the file must load and every fact must match the report and the file. The strand alpha
// checked is the one Babylon draws with: the material's alpha times the vertex alpha when the mesh has
// hasVertexAlpha on (Babylon's shader reads COLOR_0's alpha only then; its Draco loader never sets it, so
// felt puts Draco ribbons' alpha in the material), per mesh equal to its layer's opacity in the report.
// --known-failure REGEX: documents a failure measured in this Babylon version (docs/clients.md,
// output"): the load must fail with an error matching REGEX. If it loads, the check fails, so a changed
// Babylon is noticed.
// Exit 0: as expected; 1: a check failed ("babylon_check: FAIL <file>: <what>"); 77: cannot run here.
import fs from 'node:fs';
import path from 'node:path';
import { fileURLToPath } from 'node:url';
import { SKIP, Skip, serve, launch, guardPage, measureShot } from './lib/browser.mjs';
import { checkAgainstFile } from './lib/expect.mjs';

const here = path.dirname(fileURLToPath(import.meta.url));
const root = path.resolve(here, '../..');
const args = process.argv.slice(2);
let glbPath = null, reportPath = null, shotPath = null, timeoutS = 180, knownFailure = null;
for (let i = 0; i < args.length; i++) {
  const a = args[i];
  if (a === '--report') reportPath = args[++i];
  else if (a === '--screenshot') shotPath = args[++i];
  else if (a === '--timeout') timeoutS = Number(args[++i]);
  else if (a === '--known-failure') knownFailure = new RegExp(args[++i]);
  else if (a.startsWith('--') || glbPath) { console.error('usage: babylon_check.mjs GLB [--report JSON] [--screenshot PNG] [--timeout S] [--known-failure REGEX]'); process.exit(2); }
  else glbPath = a;
}
if (!glbPath) { console.error('usage: babylon_check.mjs GLB [...]'); process.exit(2); }
glbPath = path.resolve(glbPath);
reportPath = path.resolve(reportPath || glbPath.replace(/\.glb$/i, '') + '.json');
const label = path.basename(path.dirname(glbPath)) + '/' + path.basename(glbPath);
const fail = (msg) => { console.error(`babylon_check: FAIL ${label}: ${msg}`); process.exit(1); };
const skip = (msg) => { console.error(`babylon_check: SKIP: ${msg}`); process.exit(SKIP); };

for (const f of ['babylonjs/babylon.js', 'babylonjs-loaders/babylonjs.loaders.min.js', 'meshoptimizer/meshopt_decoder.cjs',
  'three/examples/jsm/libs/draco/gltf/draco_wasm_wrapper.js', 'draco3dgltf/draco3dgltf.js'])
  if (!fs.existsSync(path.join(root, 'node_modules', f))) skip(`node_modules/${f} missing (run scripts/setup --test)`);
if (!fs.existsSync(glbPath)) fail(`no such file ${glbPath}`);
if (!fs.existsSync(reportPath)) fail(`no report ${reportPath}`);
const report = JSON.parse(fs.readFileSync(reportPath, 'utf8'));
const { glbFacts } = await import('./glb_facts.mjs');
const file = await glbFacts(glbPath);

const { server, origin } = await serve({ '/node_modules/': path.join(root, 'node_modules'), '/page/': path.join(here, 'babylon'),
  '/input/felt.glb': glbPath });
let browser;
try {
  browser = await launch(root);
} catch (e) {
  server.close();
  if (e instanceof Skip) skip(e.message);
  throw e;
}
let result = null, problem = null;
try {
  const page = await browser.newPage({ viewport: { width: 640, height: 640 } });
  const problems = await guardPage(page, origin);
  await page.goto(`${origin}/page/?src=/input/felt.glb`);
  try {
    await page.waitForFunction(() => window.feltBabylon && window.feltBabylon.ready, null, { timeout: timeoutS * 1000 });
  } catch {
    throw new Error(`page not ready after ${timeoutS} s${problems.length ? ': ' + problems[0] : ''}`);
  }
  const b = await page.evaluate(() => window.feltBabylon);
  const png = await page.locator('canvas').screenshot(shotPath ? { path: shotPath } : {});
  b.shot = await measureShot(page, png, [0, 0, 0]);
  b.problems = problems.filter((p) => !/HTTP 404 for .*favicon/.test(p));
  result = b;
} catch (e) {
  problem = e.message;
} finally {
  await browser.close();
  server.close();
}
if (problem) fail(problem);
const b = result;
// A request off this machine is a failure whatever was expected: nothing may come from the network.
const offline = b.problems.filter((p) => /off this machine/.test(p));
if (offline.length) fail(offline[0]);

const f3 = (v) => v.map((x) => x.toFixed(3)).join(',');
// The alpha Babylon draws a mesh's strands with (see the file comment): [min, max].
const drawnAlpha = (o) => {
  const m = o.materialAlpha ?? 1;
  return o.hasVertexAlpha && o.vertexAlpha ? [m * o.vertexAlpha[0], m * o.vertexAlpha[1]] : [m, m];
};
const strands = (b.objects || []).filter((o) => !/^core/.test(o.name || ''));  // a sculpture's core is opaque
const alphaRange = strands.reduce(([lo, hi], o) => { const [a, c] = drawnAlpha(o); return [Math.min(lo, a), Math.max(hi, c)]; },
  [Infinity, -Infinity]);
const modeName = { 0: 'triangles', 1: 'wireframe', 2: 'points', 3: 'points', 4: 'lines', 5: 'line_loop', 6: 'line_strip', 7: 'triangle_strip', 8: 'triangle_fan' };
const modes = [...new Set((b.objects || []).map((o) => modeName[o.fillMode] ?? `fillMode ${o.fillMode}`))];
const facts = b.error
  ? `not loaded: "${b.error}"; ${b.meshes} meshes with vertices`
  : `loaded, ${b.meshes} meshes, ${b.vertices} vertices, ${b.indices} indices, mode ${modes.join('/')}, ` +
    (b.colorMin ? `COLOR_0 min ${f3(b.colorMin)} max ${f3(b.colorMax)}` : 'no COLOR_0') +
    `, vertex alpha ${b.objects.every((o) => o.hasVertexAlpha) ? 'on' : b.objects.some((o) => o.hasVertexAlpha) ? 'partly' : 'off'}` +
    `, material alpha ${[...new Set(b.objects.map((o) => o.materialAlpha))].join('/')}, drawn alpha ${f3(alphaRange)}` +
    `, ${b.objects.every((o) => o.blends) ? 'blended' : b.objects.some((o) => o.blends) ? 'partly blended' : 'opaque'}` +
    `, ${b.objects.every((o) => o.unlit) ? 'unlit' : 'lit'}`;
const shot = `${(100 * b.shot.lit).toFixed(1)}% of pixels lit (mean ${b.shot.mean.map((x) => x.toFixed(0)).join(',')})`;
console.log(`babylon_check: ${label}: Babylon.js ${b.version}: ${facts}; ${shot}`);

if (knownFailure) {
  if (!b.error) fail(`expected the known failure /${knownFailure.source}/ but Babylon loaded the file: Babylon's behaviour changed, update docs/clients.md's client table and this test`);
  if (!knownFailure.test(b.error)) fail(`expected the known failure /${knownFailure.source}/, Babylon said "${b.error}"`);
  if (b.meshes !== 0) fail(`failed to load but left ${b.meshes} meshes with vertices`);
  console.log(`babylon_check: KNOWN FAILURE (documented in docs/clients.md): ${label} does not load in Babylon.js ${b.version}: "${b.error}"`);
  process.exit(0);
}
if (b.error) fail(`Babylon error: ${b.error}`);
if (b.problems.length) fail(b.problems[0]);

// --geometry shells: textured quads, no COLOR_0. Counts as the report says; every shell textured at the
// report's size (sRGB), alpha-blended, double-sided, unlit; the base opaque; the front view shows them.
if (report.settings.geometry === 'shells') {
  const sh = report.glb.shells;
  // A sculpture's shells lie over its core (node "core", opaque, its own texture): counted apart.
  const core = report.glb.core || { primitives: 0, vertices: 0, triangles: 0 };
  for (const [what, got, want] of [['meshes', b.meshes, report.glb.primitives + core.primitives],
    ['vertices', b.vertices, report.glb.vertices + core.vertices], ['indices', b.indices, report.glb.indices + 3 * core.triangles]])
    if (got !== want) fail(`${what}: Babylon ${got}, report ${want}`);
  if (modes.length !== 1 || modes[0] !== 'triangles') fail(`draw mode ${modes.join('/')}, expected triangles`);
  const shells = b.objects.filter((o) => o.texture && !/^core/.test(o.name || ''));
  if (shells.length !== sh.textures) fail(`${shells.length} textured meshes, report ${sh.textures} shells`);
  // --shell-alpha hashed: alphaMode MASK, alpha-tested (not blended) at the file's cutoff. --material lit:
  // the shells and a sculpture's core lit, with the file's KHR_materials_sheen on (an image's base quad,
  // the preview's background, stays unlit).
  const { readGlb } = await import('./glb_facts.mjs');
  const fileMaterials = readGlb(new Uint8Array(fs.readFileSync(glbPath))).json.materials || [];
  const fileSheen = new Set(fileMaterials.map((m) => (m.extensions || {}).KHR_materials_sheen).filter(Boolean).map((e) => e.sheenRoughnessFactor));
  // Hashed: the file's shells are MASK (--shell-alpha hashed, or auto under an engine target).
  const hashed = fileMaterials.some((m) => m.alphaMode === 'MASK'), lit = report.settings.material === 'lit';
  if (report.settings['shell-alpha'] === 'hashed' && !hashed) fail("the report says --shell-alpha hashed, the file has no MASK material");
  for (const o of b.objects) {
    const feltPart = o.texture || /^core/.test(o.name || '');
    if (lit && feltPart) {
      if (o.unlit) fail(`mesh '${o.name}' is unlit, the report says --material lit`);
      if (!(o.sheen && o.sheen.isEnabled)) fail(`mesh '${o.name}': Babylon's sheen is not enabled (KHR_materials_sheen)`);
      if (![...fileSheen].some((r) => Math.abs(r - o.sheen.roughness) <= 1e-6))
        fail(`mesh '${o.name}': Babylon's sheen roughness ${o.sheen.roughness}, none of the file's [${[...fileSheen].join(', ')}]`);
    } else if (!o.unlit) fail(`mesh '${o.name}' is not unlit (KHR_materials_unlit)`);
    if (o.backFaceCulling) fail(`mesh '${o.name}' culls its back faces (the file asks for double-sided)`);
  }
  for (const o of shells) {
    if (o.texture.width !== sh.width || o.texture.height !== sh.height) fail(`mesh '${o.name}' texture ${o.texture.width}x${o.texture.height}, report ${sh.width}x${sh.height}`);
    if (hashed) {
      if (o.blends || !o.alphaTests || !o.textureHasAlpha || o.alphaCutOff !== 0.5)
        fail(`shell '${o.name}' is not alpha-tested at 0.5 with its texture's alpha (blends ${o.blends}, alpha test ${o.alphaTests}, cutoff ${o.alphaCutOff})`);
    } else if (!o.blends || !o.textureHasAlpha) fail(`shell '${o.name}' is not alpha-blended with its texture's alpha`);
    // Lit: the felt's relief as its bump (normal) texture, the shell's size (Babylon's bump shader reads
    // its texels as data whatever the texture's gammaSpace flag).
    const fm = fileMaterials.find((m) => m.name === o.materialName);
    if (lit && !(fm && fm.normalTexture)) fail(`shell '${o.name}': the report says --material lit, the file's material has no normalTexture`);
    if (fm && fm.normalTexture) {
      if (!o.bump) fail(`shell '${o.name}': the file has a normalTexture, Babylon's material has no bumpTexture`);
      else if (o.bump.size.width !== sh.width || o.bump.size.height !== sh.height)
        fail(`shell '${o.name}': bump texture ${o.bump.size.width}x${o.bump.size.height}, expected ${sh.width}x${sh.height}`);
    }
  }
  const sheens = shells.filter((o) => o.sheen && o.sheen.isEnabled).map((o) => `${o.sheen.color.map((x) => x.toFixed(3)).join(',')}/${o.sheen.roughness}`);
  if (b.shot.lit < 0.05) fail(`screenshot nearly blank: ${(100 * b.shot.lit).toFixed(2)}% of pixels lit (need >= 5%)`);
  if (Math.abs(b.shot.cx - 0.5) > 0.1 || Math.abs(b.shot.cy - 0.5) > 0.1)
    fail(`felt not centred: lit centroid at (${b.shot.cx.toFixed(2)}, ${b.shot.cy.toFixed(2)})`);
  console.log(`babylon_check: ok ${label}: ${shells.length} shells ${sh.width}x${sh.height} + ${report.glb.core ? 'core' : 'base'}, ` +
    `${hashed ? 'alpha-tested (MASK)' : 'blended'}, ${lit ? `lit with sheen (colour/roughness ${[...new Set(sheens)].join(' ')}) and a bump texture on ${shells.filter((o) => o.bump).length}` : 'unlit'}, double-sided` +
    ` (texture gammaSpace ${shells.map((o) => o.textureGamma).join(',')})`);
  process.exit(0);
}

// Counts and colours: what Babylon built must be what felt wrote.
const ribbons = report.settings.geometry === 'ribbons';
const err = checkAgainstFile({ meshes: b.meshes, vertices: b.vertices, indices: b.indices, colorMin: b.colorMin, colorMax: b.colorMax,
  alpha: alphaRange }, report, file);
if (err) fail(err);
const wantMode = ribbons ? 'triangles' : 'lines';
if (modes.length !== 1 || modes[0] !== wantMode) fail(`draw mode ${modes.join('/')}, expected ${wantMode}`);
if (!b.objects.every((o) => o.unlit)) fail('a material is not unlit (KHR_materials_unlit)');
if (!b.objects.every((o) => o.blends)) fail('strands are not alpha-blended (needAlphaBlending off)');
// Each mesh draws with its layer's strand opacity ("layer NN kind": the report lists them bottom first),
// within half an 8-bit step: a COLOR_0 alpha Babylon ignores (hasVertexAlpha off) shows here as 1.
for (const o of strands) {
  const m = /^layer[ _](\d+)/.exec(o.name || '');
  if (!m) fail(`mesh '${o.name}' is not named after its layer`);
  const opacity = report.layers.opacity[Number(m[1])];
  const [lo, hi] = drawnAlpha(o);
  if (!(Math.abs(lo - opacity) <= 0.5 / 255 + 1e-6 && Math.abs(hi - opacity) <= 0.5 / 255 + 1e-6))
    fail(`mesh '${o.name}' is drawn with alpha ${lo.toFixed(4)}..${hi.toFixed(4)} (material ${o.materialAlpha}, hasVertexAlpha ` +
      `${o.hasVertexAlpha}), its layer's strand opacity is ${opacity}`);
}
// The front screenshot shows the felt: lit pixels, centred.
if (b.shot.lit < 0.05) fail(`screenshot nearly blank: ${(100 * b.shot.lit).toFixed(2)}% of pixels lit (need >= 5%)`);
if (Math.abs(b.shot.cx - 0.5) > 0.1 || Math.abs(b.shot.cy - 0.5) > 0.1)
  fail(`felt not centred: lit centroid at (${b.shot.cx.toFixed(2)}, ${b.shot.cy.toFixed(2)})`);
console.log(`babylon_check: ok ${label}: every mesh blended with its layer's strand alpha`);

#!/usr/bin/env node
// A felt .usda read by a USD reader that is not felt's: TinyUSDZ (npm tinyusdz, WebAssembly; installed in
// tests/js/usd/ by scripts/setup --test), compared with the .glb of the same run (--compress none: its
// floats as written) and with felt's report.
//
//   node tests/js/usd_check.mjs USDA --glb GLB [--report JSON]
//
// What TinyUSDZ can read, and so what is checked:
// - Its render scene (Tydra) converts meshes only: a BasisCurves prim becomes an empty xform node. So the
//   strands are read from TinyUSDZ's layer (its parse of the file, printed back by layerToString, which
//   writes floats as their shortest round-trip decimal): per layer, curveVertexCounts, points, widths,
//   primvars:displayColor and primvars:displayOpacity (with their interpolation), compared with the .glb
//   layer of the same index: its lines' (or ribbons') runs of joined vertices, point by point. Lines:
//   points, colours and opacities equal as 32-bit floats; ribbons: a point is its pair's midpoint and the
//   width the pair's distance (to float rounding). The widths also equal the report's usd.width_m.
// - The core: TinyUSDZ's render mesh (points, triangles, st) against the .glb's core mesh (POSITION, the
//   triangles of every material, TEXCOORD_0 with v flipped), and each texture file the .usda names against
//   the .glb's image bytes.
// - The Volume's OpenVDBAsset fields name the run's .vdb, beside the .usda; metersPerUnit 1, upAxis Y.
// - GroomAPI: TinyUSDZ drops an API schema it does not know (its layer prints the prim's metadata empty),
//   so that one is checked in the file's own text.
// Exits 0 when all hold, 1 (with what differs) when not, 77 when TinyUSDZ is not installed.
import fs from 'node:fs';
import path from 'node:path';
import { fileURLToPath } from 'node:url';
import { readGlb, readAccessor } from './glb_facts.mjs';

const SKIP = 77;
const here = path.dirname(fileURLToPath(import.meta.url));
const tinyDir = path.join(here, 'usd/node_modules/tinyusdz');

const args = process.argv.slice(2);
let usdaPath = null, glbPath = null, reportPath = null;
for (let i = 0; i < args.length; i++) {
  if (args[i] === '--glb') glbPath = args[++i];
  else if (args[i] === '--report') reportPath = args[++i];
  else if (!usdaPath && !args[i].startsWith('--')) usdaPath = args[i];
  else { console.error(`usd_check: unknown argument ${args[i]}`); process.exit(2); }
}
if (!usdaPath || !glbPath) { console.error('usage: usd_check.mjs USDA --glb GLB [--report JSON]'); process.exit(2); }
reportPath = reportPath || usdaPath.replace(/\.usda$/, '.json');
const name = path.basename(usdaPath);
const fail = (msg) => { console.error(`usd_check: FAIL ${name}: ${msg}`); process.exit(1); };

if (!fs.existsSync(path.join(tinyDir, 'tinyusdz.js')))
  { console.error(`usd_check: SKIP: ${tinyDir} missing (scripts/setup --test installs tests/js/usd)`); process.exit(SKIP); }

// TinyUSDZ's module is built for the web, not node: it refuses to start where it sees node (process.type
// 'renderer' is Electron's page, which it takes for a browser) and wants a window. Given its wasm bytes it
// fetches nothing.
async function tinyusdz() {
  globalThis.window = globalThis;
  const saved = process.type;
  process.type = 'renderer';
  try {
    const init = (await import(path.join(tinyDir, 'tinyusdz.js'))).default;
    return await init({ wasmBinary: fs.readFileSync(path.join(tinyDir, 'tinyusdz.wasm')) });
  } finally {
    process.type = saved;
  }
}

// The prims of a type in a USDA text: name and body (to the brace closing it, at its own indent).
function primsOf(text, type) {
  const out = [];
  const re = new RegExp(`^( *)def ${type} "([^"]+)"`, 'gm');
  for (let m; (m = re.exec(text));) {
    const end = text.indexOf(`\n${m[1]}}\n`, m.index);
    out.push({ name: m[2], body: text.slice(m.index, end < 0 ? text.length : end) });
  }
  return out;
}
const NUMBER = /[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?/g;
// An array attribute's values (null: not there) and its interpolation (null: none given).
function arrayOf(body, decl) {
  const i = body.indexOf(`${decl} = [`);
  if (i < 0) return null;
  const at = i + decl.length + 4, j = body.indexOf(']', at);
  const values = (body.slice(at, j).match(NUMBER) || []).map(Number);
  const m = /^ \(\s*interpolation = "([a-zA-Z]+)"/.exec(body.slice(j + 1, j + 200));
  return { values, interpolation: m ? m[1] : null };
}

// A .glb layer's strands as curves: per curve its vertices' points, widths, colours and alphas.
async function glbLayers(doc, bin) {
  const layers = [];
  for (const mesh of doc.meshes || []) {
    if (!/^layer /.test(mesh.name || '')) continue;
    const L = { name: mesh.name, counts: [], points: [], widths: [], colors: [], alphas: [], exact: true, ribbons: false };
    for (const p of mesh.primitives) {
      if (p.extensions && Object.keys(p.extensions).length) fail(`${mesh.name}: compressed (${Object.keys(p.extensions)}): compare with a --compress none .glb`);
      const P = (await readAccessor(doc, bin, p.attributes.POSITION)).values;
      const C = await readAccessor(doc, bin, p.attributes.COLOR_0);
      if (C.normalized) L.exact = false;
      const I = (await readAccessor(doc, bin, p.indices)).values;
      const ribbons = p.mode === 4;
      L.ribbons = ribbons;
      const step = ribbons ? 6 : 2;
      const put = (o) => {
        if (ribbons) {
          const a = 2 * o, b = 2 * o + 1;
          const d = [0, 1, 2].map((k) => P[3 * a + k] - P[3 * b + k]);
          L.points.push(...[0, 1, 2].map((k) => (P[3 * a + k] + P[3 * b + k]) / 2));
          L.widths.push(Math.hypot(...d));
          o = a;
        } else {
          L.points.push(P[3 * o], P[3 * o + 1], P[3 * o + 2]);
        }
        L.colors.push(C.values[C.width * o], C.values[C.width * o + 1], C.values[C.width * o + 2]);
        L.alphas.push(C.width === 4 ? C.values[C.width * o + 3] : 1);
      };
      let prev = -1;
      for (let k = 0; k < I.length; k += step) {
        const a = ribbons ? I[k] / 2 : I[k], b = ribbons ? I[k] / 2 + 1 : I[k + 1];
        if (a !== prev) { L.counts.push(1); put(a); }
        L.counts[L.counts.length - 1]++;
        put(b);
        prev = b;
      }
    }
    layers.push(L);
  }
  return layers;
}

function compareLayer(u, g, width) {
  const where = `${u.name} (glb '${g.name}')`;
  const counts = arrayOf(u.body, 'int[] curveVertexCounts'), points = arrayOf(u.body, 'point3f[] points');
  const widths = arrayOf(u.body, 'float[] widths');
  const color = arrayOf(u.body, 'color3f[] primvars:displayColor'), opacity = arrayOf(u.body, 'float[] primvars:displayOpacity');
  for (const [k, a] of Object.entries({ counts, points, widths, color, opacity })) if (!a) fail(`${where}: TinyUSDZ's layer has no ${k}`);
  if (!/uniform token type = "linear"/.test(u.body)) fail(`${where}: not type "linear"`);
  const n = points.values.length / 3;
  const sum = counts.values.reduce((s, c) => s + c, 0);
  if (sum !== n) fail(`${where}: curveVertexCounts sum to ${sum}, ${n} points`);
  if (counts.values.length !== g.counts.length) fail(`${where}: ${counts.values.length} curves, the glb ${g.counts.length}`);
  for (let i = 0; i < g.counts.length; i++) if (counts.values[i] !== g.counts[i]) fail(`${where}: curve ${i} has ${counts.values[i]} points, the glb's ${g.counts[i]}`);
  if (color.interpolation !== 'vertex' || opacity.interpolation !== 'vertex') fail(`${where}: displayColor/displayOpacity not per vertex`);
  if (color.values.length !== 3 * n || opacity.values.length !== n) fail(`${where}: ${color.values.length / 3} colours, ${opacity.values.length} opacities for ${n} points`);
  if (widths.interpolation !== 'constant' || widths.values.length !== 1) fail(`${where}: widths not one constant value`);
  const w = Math.fround(widths.values[0]);
  if (width !== undefined && w !== Math.fround(width)) fail(`${where}: width ${w}, the report's ${width}`);
  const scale = Math.max(...g.points.map(Math.abs));
  for (let i = 0; i < 3 * n; i++) {
    const got = Math.fround(points.values[i]), want = g.points[i];
    if (g.ribbons ? Math.abs(got - want) > 1e-6 * scale : got !== want) fail(`${where}: point ${Math.floor(i / 3)} component ${i % 3}: ${got}, the glb's ${want}`);
    const c = Math.fround(color.values[i]), cw = g.colors[i];
    if (g.exact ? c !== cw : Math.abs(c - cw) > 0.5 / 255 + 1e-6) fail(`${where}: colour ${Math.floor(i / 3)} channel ${i % 3}: ${c}, the glb's ${cw}`);
  }
  for (let i = 0; i < n; i++) {
    const a = Math.fround(opacity.values[i]);
    if (g.exact ? a !== g.alphas[i] : Math.abs(a - g.alphas[i]) > 0.5 / 255 + 1e-6) fail(`${where}: opacity ${i}: ${a}, the glb's ${g.alphas[i]}`);
    if (g.ribbons && Math.abs(g.widths[i] - w) > 1e-3 * w) fail(`${where}: width ${w}, the glb ribbon's ${g.widths[i]} at point ${i}`);
  }
  return { curves: counts.values.length, points: n, segments: n - counts.values.length };
}

// The core: TinyUSDZ's render mesh against the .glb's core mesh.
async function compareCore(native, usdBytes, doc, bin, text) {
  const stage = new native.TinyUSDZLoaderNative();
  if (!stage.loadFromBinary(usdBytes, usdaPath)) fail(`TinyUSDZ cannot load the stage: ${stage.error()}`);
  let mesh = null;
  for (let i = 0; i < stage.numMeshes(); i++) if (stage.getMesh(i).absPath === '/felt/core') mesh = stage.getMesh(i);
  const gm = (doc.meshes || []).find((m) => m.name === 'core');
  if (!gm) { if (mesh) fail('a core Mesh, but the glb has no core'); return null; }
  if (!mesh) fail(`the glb has a core, TinyUSDZ's render scene none (${stage.numMeshes()} meshes)`);
  const prim = gm.primitives[0];
  const P = (await readAccessor(doc, bin, prim.attributes.POSITION)).values;
  const pts = Float32Array.from(Object.values(mesh.points));
  if (pts.length !== P.length) fail(`core: ${pts.length / 3} points, the glb's ${P.length / 3}`);
  for (let i = 0; i < P.length; i++) if (pts[i] !== P[i]) fail(`core point ${Math.floor(i / 3)}: ${pts[i]}, the glb's ${P[i]}`);
  const tri = (I, k) => [I[k], I[k + 1], I[k + 2]].join(',');
  const want = [];
  for (const p of gm.primitives) {
    const I = (await readAccessor(doc, bin, p.indices)).values;
    for (let k = 0; k < I.length; k += 3) want.push(tri(I, k));
  }
  const FI = Object.values(mesh.faceVertexIndices), got = [];
  for (let k = 0; k < FI.length; k += 3) got.push(tri(FI, k));
  want.sort(); got.sort();
  if (want.join(' ') !== got.join(' ')) fail(`core: TinyUSDZ's ${got.length} triangles are not the glb's ${want.length}`);
  if (prim.attributes.TEXCOORD_0 !== undefined) {
    const T = (await readAccessor(doc, bin, prim.attributes.TEXCOORD_0)).values;
    const st = Float32Array.from(Object.values(mesh.texcoords || {}));
    if (st.length !== T.length) fail(`core: ${st.length / 2} st, the glb's ${T.length / 2} TEXCOORD_0`);
    for (let i = 0; i < T.length; i += 2)
      if (st[i] !== T[i] || st[i + 1] !== Math.fround(1 - T[i + 1])) fail(`core st ${i / 2}: (${st[i]}, ${st[i + 1]}), the glb's uv (${T[i]}, ${T[i + 1]})`);
  }
  // Each texture file the .usda names, beside it, is the glb's image of that index.
  const files = [...text.matchAll(/asset inputs:file = @\.\/([^@]+)@/g)].map((m) => m[1]);
  if ((doc.images || []).length && !files.length) fail('the glb has textures, the .usda names none');
  for (const f of files) {
    const m = /\.usd(\d+)\.(png|jpg)$/.exec(f);
    if (!m) fail(`texture '${f}' is not named <stem>.usd<i>.png|jpg`);
    const img = doc.images[Number(m[1])], v = doc.bufferViews[img.bufferView];
    const bytes = bin.subarray(v.byteOffset || 0, (v.byteOffset || 0) + v.byteLength);
    const file = path.join(path.dirname(usdaPath), f);
    if (!fs.existsSync(file)) fail(`texture '${f}' is not beside the .usda`);
    if (!Buffer.from(bytes).equals(fs.readFileSync(file))) fail(`texture '${f}' is not the glb's image ${m[1]}`);
  }
  return { points: pts.length / 3, triangles: got.length, textures: files.length, material: mesh.materialId };
}

const native = await tinyusdz();
const usdBytes = new Uint8Array(fs.readFileSync(usdaPath));
const raw = new TextDecoder().decode(usdBytes);
const layer = new native.TinyUSDZLoaderNative();
if (!layer.loadAsLayerFromBinary(usdBytes, usdaPath)) fail(`TinyUSDZ cannot load the layer: ${layer.error()}`);
const text = layer.layerToString();
const report = JSON.parse(fs.readFileSync(reportPath, 'utf8'));
const { json: doc, bin } = readGlb(new Uint8Array(fs.readFileSync(glbPath)));

if (!/metersPerUnit = 1\b/.test(text) || !/upAxis = "Y"/.test(text)) fail('TinyUSDZ reads no metersPerUnit = 1 and upAxis = "Y"');
if (!/def Xform "strands" \(\s*prepend apiSchemas = \["GroomAPI"\]/.test(raw)) fail('no GroomAPI on /felt/strands in the file');
const curves = primsOf(text, 'BasisCurves');
const glbL = await glbLayers(doc, bin);
if (curves.length !== glbL.length) fail(`${curves.length} BasisCurves in TinyUSDZ's layer, ${glbL.length} layers in the glb`);
const total = { curves: 0, points: 0, segments: 0 };
for (let i = 0; i < curves.length; i++) {
  if (curves[i].name.replace(/_/, ' ').replace(/^layer(\d)/, 'layer $1') !== glbL[i].name) fail(`layer ${i}: '${curves[i].name}', the glb's '${glbL[i].name}'`);
  const r = compareLayer(curves[i], glbL[i], report.usd && Number(report.usd.width_m));
  for (const k of Object.keys(total)) total[k] += r[k];
}
if (!report.usd) fail('the report has no usd section');
for (const k of Object.keys(total)) if (report.usd[k] !== total[k]) fail(`${k}: TinyUSDZ ${total[k]}, the report's ${report.usd[k]}`);
if (report.glb && report.glb.segments !== undefined && report.glb.segments !== total.segments)
  fail(`segments: TinyUSDZ ${total.segments}, the report's glb ${report.glb.segments}`);

const core = await compareCore(native, usdBytes, doc, bin, text);

// The Volume: its fields name the run's .vdb, beside the .usda.
const vdb = (report.files || []).find((f) => f.kind === 'vdb');
const volumes = primsOf(text, 'Volume');
if (vdb) {
  if (volumes.length !== 1) fail(`the run wrote ${path.basename(vdb.path)}, TinyUSDZ's layer has ${volumes.length} Volume prims`);
  const assets = primsOf(volumes[0].body, 'OpenVDBAsset');
  for (const field of ['density', 'transmittance']) {
    const a = assets.find((x) => x.name === field);
    if (!a || !a.body.includes(`token fieldName = "${field}"`)) fail(`no OpenVDBAsset '${field}' with fieldName "${field}"`);
    const m = /asset filePath = @\.\/([^@]+)@/.exec(a.body);
    if (!m || m[1] !== path.basename(vdb.path)) fail(`OpenVDBAsset '${field}' names '${m && m[1]}', the run's .vdb is '${path.basename(vdb.path)}'`);
    if (!fs.existsSync(path.join(path.dirname(usdaPath), m[1]))) fail(`'${m[1]}' is not beside the .usda`);
  }
} else if (volumes.length) fail('a Volume, but the run wrote no .vdb');

console.log(`usd_check: ok ${name}: TinyUSDZ read ${curves.length} BasisCurves layers, ${total.curves} curves, ${total.points} points ` +
  `(points, counts, widths, colours, opacities equal the glb's ${glbL[0] && glbL[0].ribbons ? 'ribbons' : 'lines'})` +
  (core ? `; core ${core.points} points, ${core.triangles} triangles, ${core.textures} texture files as the glb's` : '') +
  (vdb ? `; Volume fields density, transmittance -> ${path.basename(vdb.path)}` : '') +
  '; GroomAPI in the file (TinyUSDZ drops API schemas it does not know); its render scene converts no BasisCurves');

#!/usr/bin/env node
// glTF-Transform check of a felt .glb: `gltf-transform inspect --format csv` (npm @gltf-transform/cli, with
// its Draco and meshopt decoders) must list what felt wrote, mesh by mesh; the same package's reader
// (@gltf-transform/core + extensions, as a script using glTF-Transform would read the file) must decode
// COLOR_0 to the file's values (glb_facts.mjs, the compressors' reference decoders).
//
//   node tests/js/gltftransform_check.mjs GLB [--report JSON]
//
// Prints one line of facts: meshes, mode, vertices, index count (from inspect's primitive counts), the
// attributes inspect lists, and COLOR_0 min/max per channel. --geometry shells (the report's
// settings.geometry): inspect's meshes, materials and textures, and the reader's nodes, materials and
// images, against the report and the file (checkShellsHere, below). Exit 0: every check passed; 1: a
// check failed ("gltftransform_check: FAIL <file>: <what>"); 77: cannot run here.
import fs from 'node:fs';
import path from 'node:path';
import os from 'node:os';
import { execFileSync } from 'node:child_process';
import { createRequire } from 'node:module';
import { fileURLToPath } from 'node:url';
import { checkAgainstFile } from './lib/expect.mjs';
import { decodePng } from './lib/png.mjs';
import { isShells, shellFacts, checkShells, checkShellPixels, offsetStats, boxOf, sculptureMeasures } from './lib/shells.mjs';

const here = path.dirname(fileURLToPath(import.meta.url));
const root = path.resolve(here, '../..');
const require = createRequire(path.join(root, 'package.json'));
const args = process.argv.slice(2);
let glbPath = null, reportPath = null;
for (let i = 0; i < args.length; i++) {
  if (args[i] === '--report') reportPath = args[++i];
  else if (args[i].startsWith('--') || glbPath) { console.error('usage: gltftransform_check.mjs GLB [--report JSON]'); process.exit(2); }
  else glbPath = args[i];
}
if (!glbPath) { console.error('usage: gltftransform_check.mjs GLB [--report JSON]'); process.exit(2); }
glbPath = path.resolve(glbPath);
reportPath = path.resolve(reportPath || glbPath.replace(/\.glb$/i, '') + '.json');
const label = path.basename(path.dirname(glbPath)) + '/' + path.basename(glbPath);
const fail = (msg) => { console.error(`gltftransform_check: FAIL ${label}: ${msg}`); process.exit(1); };

const cli = path.join(root, 'node_modules/@gltf-transform/cli/bin/cli.js');
for (const f of [cli, path.join(root, 'node_modules/@gltf-transform/core'), path.join(root, 'node_modules/@gltf-transform/extensions'),
  path.join(root, 'node_modules/draco3dgltf'), path.join(root, 'node_modules/meshoptimizer')])
  if (!fs.existsSync(f)) { console.error(`gltftransform_check: SKIP: ${path.relative(root, f)} missing (run scripts/setup --test)`); process.exit(77); }
if (!fs.existsSync(glbPath)) fail(`no such file ${glbPath}`);
if (!fs.existsSync(reportPath)) fail(`no report ${reportPath}`);
const report = JSON.parse(fs.readFileSync(reportPath, 'utf8'));
const { glbFacts } = await import('./glb_facts.mjs');
const file = await glbFacts(glbPath);
const version = JSON.parse(fs.readFileSync(path.join(root, 'node_modules/@gltf-transform/cli/package.json'), 'utf8')).version;

// inspect's CSV: sections titled by a line of capitals, each a header row and data rows.
let text;
try {
  text = execFileSync(process.execPath, [cli, 'inspect', glbPath, '--format', 'csv'], { encoding: 'utf8', stdio: ['ignore', 'pipe', 'pipe'] });
} catch (e) {
  fail(`gltf-transform inspect failed: ${(e.stderr || e.message).trim().split('\n').slice(-3).join(' ')}`);
}
function csvRow(line) {
  const out = [];
  let cur = '', q = false;
  for (const ch of line) {
    if (ch === '"') q = !q;
    else if (ch === ',' && !q) { out.push(cur); cur = ''; }
    else cur += ch;
  }
  out.push(cur);
  return out;
}
function section(name) {
  const lines = text.split('\n');
  const at = lines.findIndex((l) => l.trim() === name);
  if (at < 0) return [];
  const rows = [];
  let header = null;
  for (let i = at + 2; i < lines.length && lines[i].trim() !== ''; i++) {
    const r = csvRow(lines[i]);
    if (!header) header = r;
    else rows.push(Object.fromEntries(header.map((h, k) => [h, r[k]])));
  }
  return rows;
}
const meshes = section('MESHES');
const scenes = section('SCENES');
const materials = section('MATERIALS');
if (!meshes.length) fail(`inspect printed no MESHES table:\n${text}`);
if (isShells(report)) await checkShellsHere();

const perIndex = { LINES: 2, TRIANGLES: 3 };
// The core (the mesh felt names "core": a sculpture's, opaque triangles with the model's texture; an
// image's opaque base layers drawn as one textured quad, alpha-tested) is counted apart, against the
// report's glb.core; the felt's meshes against glb.
const core = report.glb.core ? report.glb.core : null;
const isCore = (m) => core !== null && m.name === 'core';
const modes = [...new Set(meshes.filter((m) => !isCore(m)).map((m) => m.mode))];
let vertices = 0, indices = 0;
for (const [i, m] of meshes.entries()) {
  if (isCore(m)) {
    const prims = file.perPrimitive.filter((p) => p.mesh === i);
    const v = Number(m.vertices), tris = Number(m.glPrimitives);
    if (prims.length !== core.primitives || v !== core.vertices || tris !== core.triangles)
      fail(`core mesh: inspect ${m.meshPrimitives} primitives, ${v} vertices, ${tris} triangles; the report's core ${core.primitives}, ${core.vertices}, ${core.triangles} (the file ${prims.length} primitives)`);
    continue;
  }
  // A layer's mesh has one primitive per chunk (six at the paper's size): inspect's row sums them.
  const prims = file.perPrimitive.filter((p) => p.mesh === i);
  if (!prims.length) fail(`mesh ${i} '${m.name}': the file has no primitives for it`);
  const f = { name: prims[0].name, modeName: prims[0].modeName, vertices: prims.reduce((s, p) => s + p.vertices, 0),
    indices: prims.reduce((s, p) => s + p.indices, 0), color: prims[0].color };
  if (prims.some((p) => (p.color && p.color.componentType) !== (f.color && f.color.componentType)))
    fail(`mesh ${i}: primitives of several COLOR_0 encodings`);
  if (m.meshPrimitives !== String(prims.length)) fail(`mesh ${i} '${m.name}': ${m.meshPrimitives} primitives, the file has ${prims.length}`);
  if (prims.some((p) => p.modeName !== f.modeName)) fail(`mesh ${i}: primitives of several modes`);
  if (m.name !== f.name) fail(`mesh ${i}: inspect names it '${m.name}', the file '${f.name}'`);
  if (m.mode !== f.modeName.toUpperCase()) fail(`mesh ${i}: inspect mode ${m.mode}, the file ${f.modeName}`);
  const v = Number(m.vertices), n = Number(m.glPrimitives) * perIndex[m.mode];
  if (v !== f.vertices || n !== f.indices) fail(`mesh ${i}: inspect ${v} vertices, ${n} indices; the file ${f.vertices}, ${f.indices}`);
  // The file's own COLOR_0 encoding (--colors): inspect's name for it.
  const want = { 5121: 'u8_norm', 5123: 'u16_norm', 5126: 'f32' }[f.color && f.color.componentType];
  if (!want || !new RegExp(`COLOR_0:${want}\\b`).test(m.attributes)) fail(`mesh ${i}: attributes '${m.attributes}', expected COLOR_0:${want} (the file's)`);
  vertices += v; indices += n;
}
const wantRender = report.glb.indices + (core ? 3 * core.triangles : 0), wantUpload = report.glb.vertices + (core ? core.vertices : 0);
if (scenes.length !== 1 || Number(scenes[0].renderVertexCount) !== wantRender || Number(scenes[0].uploadVertexCount) !== wantUpload)
  fail(`scene table ${JSON.stringify(scenes)}: expected renderVertexCount ${wantRender}, uploadVertexCount ${wantUpload}` + (core ? ' (the core included)' : ''));
// One BLEND material (Draco ribbons: one per strand opacity, whose alpha is the material's); a core's
// materials are opaque.
const coreMesh = meshes.findIndex(isCore);
const feltPrims = file.perPrimitive.filter((p) => p.mesh !== coreMesh);
const wantMaterials = new Set(feltPrims.map((p) => p.material)).size;
const blended = materials.filter((x) => !/^core /.test(x.name || ''));
if (blended.length !== wantMaterials || !blended.every((x) => x.alphaMode === 'BLEND'))
  fail(`materials ${JSON.stringify(materials)}: expected ${wantMaterials} BLEND material(s), as the file's primitives use`);
const coreAlpha = report.kind === 'image' ? 'MASK' : 'OPAQUE';  // an image's base quad: open where no strand lies
if (core && !materials.filter((x) => /^core /.test(x.name || '')).every((x) => x.alphaMode === coreAlpha))
  fail(`materials ${JSON.stringify(materials)}: the core's are not all ${coreAlpha}`);

// COLOR_0 through glTF-Transform's reader, decoders registered as its documentation shows.
const { NodeIO } = await import(require.resolve('@gltf-transform/core'));
const { ALL_EXTENSIONS } = await import(require.resolve('@gltf-transform/extensions'));
const { MeshoptDecoder } = await import(require.resolve('meshoptimizer/decoder'));
await MeshoptDecoder.ready;
const io = new NodeIO().registerExtensions(ALL_EXTENSIONS).registerDependencies({
  'draco3d.decoder': await require('draco3dgltf').createDecoderModule(),
  'meshopt.decoder': MeshoptDecoder,
});
let doc;
try {
  doc = await io.read(glbPath);
} catch (e) {
  fail(`glTF-Transform cannot read the file: ${e.message}`);
}
const lo = [Infinity, Infinity, Infinity, Infinity], hi = [-Infinity, -Infinity, -Infinity, -Infinity];
const alpha = [Infinity, -Infinity];  // the material's alpha times COLOR_0's (1 for RGB)
for (const mesh of doc.getRoot().listMeshes()) for (const prim of mesh.listPrimitives()) {
  if (core && mesh.getName() === 'core') continue;
  const c = prim.getAttribute('COLOR_0');
  if (!c) fail(`mesh '${mesh.getName()}' has no COLOR_0 after reading`);
  const factor = prim.getMaterial() ? prim.getMaterial().getAlpha() : 1;
  const el = [];
  for (let i = 0; i < c.getCount(); i++) {
    c.getElement(i, el);  // normalized integers come back as 0..1
    const v = [el[0], el[1], el[2], c.getElementSize() > 3 ? el[3] : 1];
    for (let k = 0; k < 4; k++) { lo[k] = Math.min(lo[k], v[k]); hi[k] = Math.max(hi[k], v[k]); }
    alpha[0] = Math.min(alpha[0], factor * v[3]); alpha[1] = Math.max(alpha[1], factor * v[3]);
  }
}
const f3 = (v) => v.map((x) => x.toFixed(3)).join(',');
console.log(`gltftransform_check: ${label}: glTF-Transform ${version}: ${meshes.length} meshes, ${modes.join('/')}, ` +
  `${vertices} vertices, ${indices} indices, attributes ${meshes[0].attributes}, COLOR_0 min ${f3(lo)} max ${f3(hi)}`);
const feltMeshes = meshes.filter((m) => !isCore(m));
const primitives = feltMeshes.reduce((s, m) => s + Number(m.meshPrimitives), 0);
// The file's facts without the core, as the report's glb counts are (glb_facts's felt). Its COLOR_0
// range too: over the felt's primitives, as the client's above (a core lit at full light reaches 1.0
// where no strand does; an image's base quad is white, RGBA, where Draco ribbons' COLOR_0 is RGB).
const feltFile = core ? { ...file, perPrimitive: feltPrims, vertices: file.vertices - core.vertices, indices: file.indices - 3 * core.triangles,
  color: file.felt.color, alpha: file.felt.alpha } : file;
const err = checkAgainstFile({ meshes: feltMeshes.length, primitives, vertices, indices, colorMin: lo, colorMax: hi, alpha }, report, feltFile);
if (err) fail(err);
console.log(`gltftransform_check: ok ${label}`);

// --geometry shells: inspect's tables and the reader's document, through checkShells (lib/shells.mjs); the
// order is the reader's nodes sorted by the extras.renderOrder it keeps (glTF-Transform draws nothing).
// Colour: each shell's texture, as the reader holds it, is the file's PNG byte for byte, and those
// textures decoded (lib/png.mjs) and composited in that order over the base's baseColorFactor are felt's
// preview (checkShellPixels). A sculpture's core (node "core") is counted apart against report glb.core,
// its textures the file's bytes too, and each shell's positions, as the reader holds them, are the core's
// moved outward by its height (offsetStats, boxOf). Then the document written back by glTF-Transform's
// writer keeps all of it (renderOrder, unlit, the PNGs).
async function checkShellsHere() {
  const facts = (from, what) => { try { return shellFacts(from, report); } catch (e) { fail(`${what}: ${e.message}`); } };
  const file = facts(glbPath, 'the file'), sh = report.glb.shells, sculpture = !!file.core;
  const core = report.glb.core || { primitives: 0, vertices: 0, triangles: 0 };
  const textures = section('TEXTURES');
  const named = (name) => file.nodes.find((n) => n.mesh === name);
  for (const m of meshes) {
    if (sculpture && m.name === file.core.mesh) {
      if (Number(m.meshPrimitives) !== core.primitives || m.mode !== 'TRIANGLES' || Number(m.vertices) !== core.vertices || Number(m.glPrimitives) !== core.triangles)
        fail(`core mesh '${m.name}': inspect ${m.meshPrimitives} primitives ${m.mode}, ${m.vertices} vertices, ${m.glPrimitives} triangles; ` +
          `report glb.core ${core.primitives} TRIANGLES, ${core.vertices}, ${core.triangles}`);
      continue;
    }
    const f = named(m.name);
    if (!f) fail(`inspect lists mesh '${m.name}', the file draws no node of it`);
    if (m.meshPrimitives !== '1' || m.mode !== 'TRIANGLES' || Number(m.vertices) !== f.vertices || 3 * Number(m.glPrimitives) !== f.indices)
      fail(`mesh '${m.name}': inspect ${m.meshPrimitives} primitives ${m.mode}, ${m.vertices} vertices, ${m.glPrimitives} triangles; the file 1 TRIANGLES, ${f.vertices}, ${f.indices / 3}`);
  }
  if (sculpture && !meshes.some((m) => m.name === file.core.mesh)) fail(`inspect lists no core mesh '${file.core.mesh}'`);
  const felt = meshes.filter((m) => !(sculpture && m.name === file.core.mesh));
  const inspected = { primitives: felt.reduce((s, m) => s + Number(m.meshPrimitives), 0), vertices: felt.reduce((s, m) => s + Number(m.vertices), 0),
    indices: felt.reduce((s, m) => s + 3 * Number(m.glPrimitives), 0) };
  for (const k of ['primitives', 'vertices', 'indices'])
    if (inspected[k] !== report.glb[k]) fail(`${k}: inspect's meshes${sculpture ? ' but the core' : ''} ${inspected[k]}, report glb.${k} ${report.glb[k]}`);
  // uploadVertexCount counts shared POSITION accessors once (an image's quads share one; a sculpture's core
  // has its own, each shell its own); the naive count each use.
  const upload = sculpture ? ['uploadVertexCount', report.glb.vertices + core.vertices] : ['uploadNaiveVertexCount', report.glb.vertices];
  if (scenes.length !== 1 || Number(scenes[0].renderVertexCount) !== report.glb.indices + 3 * core.triangles || Number(scenes[0][upload[0]]) !== upload[1])
    fail(`scene table ${JSON.stringify(scenes)}: expected renderVertexCount ${report.glb.indices + 3 * core.triangles}, ${upload[0]} ${upload[1]}`);
  // inspect's material table as the file's (what felt asks of them is checkShells's, on the reader's).
  for (const n of [...file.nodes, ...(sculpture ? file.core.primitives : [])]) {
    const x = materials.find((y) => y.name === n.material.name);
    if (!x || x.alphaMode !== n.material.alphaMode || (x.doubleSided === '✓') !== n.material.doubleSided || x.textures !== (n.image ? 'baseColorTexture' : ''))
      fail(`inspect's material '${n.material.name}' is ${JSON.stringify(x)}, the file's ${n.material.alphaMode}, ` +
        `${n.material.doubleSided ? 'double-sided' : 'single-sided'}${n.image ? ', baseColorTexture' : ''}`);
  }
  // inspect's textures are the file's images, in order: the shells' at the report's size, a core's at its own.
  const shellRows = file.nodes.filter((n) => n.image).map((n) => textures[n.image.index]);
  const coreImages = sculpture ? [...new Map(file.core.primitives.filter((p) => p.image).map((p) => [p.image.index, p.image])).values()] : [];
  const size = (k) => shellRows.reduce((s, t) => s + Number(t ? t[k] : NaN), 0);
  if (textures.length !== sh.textures + coreImages.length || shellRows.some((t) => !t || t.resolution !== `${sh.width}x${sh.height}` || t.mimeType !== sh.format))
    fail(`inspect's textures ${textures.map((t) => `${t.resolution} ${t.mimeType}`).join(', ')}; report ${sh.textures} of ${sh.width}x${sh.height} ${sh.format}` +
      (coreImages.length ? `, and the core's ${coreImages.length}` : ''));
  for (const im of coreImages) {
    const t = textures[im.index];
    if (!t || (im.width !== undefined && t.resolution !== `${im.width}x${im.height}`) || t.mimeType !== im.mimeType || Number(t.size) !== im.bytes.length)
      fail(`inspect's texture ${im.index} ${JSON.stringify(t)}, the file's core image ${im.width}x${im.height} ${im.mimeType} of ${im.bytes.length} bytes`);
  }
  if (size('size') !== sh.image_bytes) fail(`inspect's shell textures are ${size('size')} bytes, report glb.shells.image_bytes ${sh.image_bytes}`);
  // Both count RGBA8 with mipmaps: glTF-Transform each level, felt 4/3 of the top one.
  if (!(Math.abs(size('gpuSize') - sh.gpu_bytes) <= 0.01 * sh.gpu_bytes))
    fail(`inspect's shell textures take ${size('gpuSize')} bytes of GPU memory, report glb.shells.gpu_bytes ${sh.gpu_bytes} (need within 1%)`);

  const { NodeIO } = await import(require.resolve('@gltf-transform/core'));
  const { ALL_EXTENSIONS } = await import(require.resolve('@gltf-transform/extensions'));
  const io = new NodeIO().registerExtensions(ALL_EXTENSIONS);
  // An attribute's elements in world space (felt's nodes carry translations at most).
  const world = (n, attr, point) => {
    const a = attr.getArray(), m = n.getWorldMatrix(), out = new Float64Array(a.length);
    for (let i = 0; i < a.length; i += 3) for (let k = 0; k < 3; k++)
      out[i + k] = m[k] * a[i] + m[4 + k] * a[i + 1] + m[8 + k] * a[i + 2] + (point ? m[12 + k] : 0);
    return out;
  };
  const describe = (mat, tex) => ({ texture: tex ? { width: tex.getSize()[0], height: tex.getSize()[1] } : null, image: tex ? tex.getImage() : null,
    mimeType: tex && tex.getMimeType(), blend: mat.getAlphaMode() === 'BLEND', doubleSided: mat.getDoubleSided(),
    unlit: !!mat.getExtension('KHR_materials_unlit'), base: mat.getBaseColorFactor() });
  const read = async (from) => {
    let doc;
    try { doc = await io.read(from); } catch (e) { fail(`glTF-Transform cannot read ${path.basename(from)}: ${e.message}`); }
    const all = doc.getRoot().listNodes().filter((n) => n.getMesh()).map((n) => {
      const prims = n.getMesh().listPrimitives(), mat = prims[0] && prims[0].getMaterial(), tex = mat && mat.getBaseColorTexture();
      return { n, prims, name: n.getName(), renderOrder: n.getExtras().renderOrder, height: n.getTranslation()[2], primitives: prims.length,
        vertices: new Set(prims.map((p) => p.getAttribute('POSITION'))).size === 1 ? prims[0].getAttribute('POSITION').getCount() : NaN,
        indices: prims.reduce((s, p) => s + (p.getIndices() ? p.getIndices().getCount() : 0), 0), ...describe(mat, tex) };
    }).sort((a, b) => a.renderOrder - b.renderOrder);
    const c = sculpture ? all.find((x) => x.name === 'core') : null;
    const nodes = all.filter((x) => x !== c);
    let got = null;
    if (c) {
      const pos = world(c.n, c.prims[0].getAttribute('POSITION'), true), nrm = world(c.n, c.prims[0].getAttribute('NORMAL'), false);
      for (const x of nodes) {
        const p = world(x.n, x.prims[0].getAttribute('POSITION'), true);
        Object.assign(x, { box: boxOf(p), offset: offsetStats(pos, nrm, p) });
      }
      got = { primitives: c.primitives, vertices: c.vertices, triangles: c.indices / 3, box: boxOf(pos),
        objects: c.prims.map((p) => ({ name: p.getMaterial().getName(), vertexColors: !!p.getAttribute('COLOR_0'),
          ...describe(p.getMaterial(), p.getMaterial().getBaseColorTexture()) })) };
    }
    return { doc, nodes, core: got, order: all.map((x) => x.name) };
  };
  const judge = async (what, r, fileNow) => {
    const { nodes } = r;
    const got = { primitives: nodes.reduce((s, n) => s + n.primitives, 0), vertices: nodes.reduce((s, n) => s + n.vertices, 0),
      indices: nodes.reduce((s, n) => s + n.indices, 0), objects: nodes, core: r.core, order: r.order };
    const err = checkShells(got, report, fileNow);
    if (err) fail(`${what}: ${err}`);
    for (const [i, n] of nodes.entries()) {
      const f = fileNow.nodes[i];
      if (f.image && !(n.image && Buffer.compare(Buffer.from(n.image), Buffer.from(f.image.bytes)) === 0))
        fail(`${what}: '${n.name}' texture is not the file's PNG (${n.image ? n.image.length : 0} bytes, the file's ${f.image.bytes.length})`);
    }
    for (const o of r.core ? r.core.objects : []) {
      const f = fileNow.core.primitives.find((p) => p.material.name === o.name);
      if (f && f.image && !(o.image && Buffer.compare(Buffer.from(o.image), Buffer.from(f.image.bytes)) === 0))
        fail(`${what}: core '${o.name}' texture is not the file's image (${o.image ? o.image.length : 0} bytes, the file's ${f.image.bytes.length})`);
    }
    const pixels = (o) => ({ ...o, image: o.image && o.mimeType === 'image/png' ? decodePng(o.image) : null });
    const c = checkShellPixels({ objects: nodes.map(pixels), base: sculpture ? null : nodes.find((n) => !n.texture).base,
      core: r.core && { objects: r.core.objects.map(pixels) } }, fileNow);
    if (c.err) fail(`${what}: ${c.err}`);
    return c;
  };
  const first = await read(glbPath);
  const c = await judge('the reader', first, file);
  // Written back by glTF-Transform (as a pipeline that reads, edits and writes the file would): still shells.
  const dir = fs.mkdtempSync(path.join(os.tmpdir(), 'felt-gltftransform-')), out = path.join(dir, path.basename(glbPath));
  process.on('exit', () => fs.rmSync(dir, { recursive: true, force: true }));  // fail() exits at once
  fs.writeFileSync(out, await io.writeBinary(first.doc));
  if (file.preview) fs.copyFileSync(file.preview.path, path.join(dir, path.basename(file.preview.path)));
  const again = await read(out);
  const c2 = await judge('written back', again, facts(out, 'written back'));
  const geometry = sculpture ? `core ${first.core.primitives} primitive(s), ${first.core.vertices} vertices, ${first.core.triangles} triangles, ` +
    `opaque, textures ${first.core.objects.map((o) => o.texture ? `${o.texture.width}x${o.texture.height}` : 'none').join(',')}; shells: ` +
    `${sculptureMeasures(first.nodes, first.core.box, sh.heights_m)}; ` : '';
  console.log(`gltftransform_check: ${label}: glTF-Transform ${version}: shells: ${meshes.length} meshes, ${inspected.vertices} vertices, ${inspected.indices} indices; ` +
    `materials ${materials.map((x) => `${x.name} ${x.alphaMode}${x.doubleSided === '✓' ? ' double-sided' : ''}`).join('; ')}; textures ${textures.map((t) => t.resolution).join(',')}, ` +
    `${size('size')} bytes, ${size('gpuSize')} bytes GPU (report ${sh.gpu_bytes}); reader: order ${first.order.join(' < ')}, unlit ${first.nodes.every((n) => n.unlit)}, ` +
    `${geometry}${c.what}` + (sculpture ? '; written back: the same' : `; written back: composited ${c2.composite}`));
  console.log(`gltftransform_check: ok ${label}`);
  process.exit(0);
}

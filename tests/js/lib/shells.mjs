// felt's --geometry shells in the client checks (model_viewer_check.mjs, gltftransform_check.mjs,
// blender_facts.py): what the .glb holds, read with no glTF library (glb_facts.mjs's readGlb) and its PNG
// textures decoded by png.mjs; the properties every client's view of it must have against felt's report;
// and the image comparisons the colour facts use.
//
//   node tests/js/lib/shells.mjs GLB [--report JSON] [--check]
//        prints shellFacts as JSON, every decoded image as base64 RGBA; with --check, judges a client's
//        facts given as JSON on stdin (blender_facts.py: see the CLI at the end)
import fs from 'node:fs';
import path from 'node:path';
import { fileURLToPath } from 'node:url';
import { readGlb } from '../glb_facts.mjs';
import { decodePng, imageStats } from './png.mjs';

export const isShells = (report) => !!(report && report.settings && report.settings.geometry === 'shells');

// Node names as the file spells them: three.js writes the spaces of "shell 00 layers 0-2" as '_'.
export const plainName = (s) => String(s || '').replace(/_/g, ' ');

// What the file says, per drawn node in its draw order (extras.renderOrder, bottom to top): name, height
// (its translation along the felt's normal, +z), box (its POSITION accessors' min and max, the file's
// frame), material (alphaMode, doubleSided, unlit, baseColorFactor) and its baseColorTexture's image,
// decoded (null for the base). A sculpture's (a node "core", the model, under its shells): core, the
// core's node apart, with one entry per primitive (its material and image) and sameAsModel, whether
// each of its images is the model's own (the report's input .glb, its material of that name: the same
// bytes or pixels; null when the input is not a .glb here); nodes then holds the shells alone, and order
// every drawn node's name, core included, in renderOrder. The preview: felt's PNG beside the .glb, as the
// report names it.
export function shellFacts(glbPath, report) {
  const { json, bin } = readGlb(new Uint8Array(fs.readFileSync(glbPath)));
  const geometry = ((json.asset || {}).extras || {}).geometry;
  const images = (json.images || []).map((im, i) => {
    const v = json.bufferViews[im.bufferView];
    const bytes = bin.subarray(v.byteOffset || 0, (v.byteOffset || 0) + v.byteLength);
    const img = im.mimeType === 'image/png' ? decodePng(bytes) : {};
    return { index: i, mimeType: im.mimeType, bytes, ...img, stats: img.rgba ? imageStats(img) : null };
  });
  const sculpture = (json.nodes || []).some((n) => n.name === 'core' && n.mesh !== undefined);
  const material = (p) => {
    const m = p.material === undefined ? {} : json.materials[p.material];
    const pbr = m.pbrMetallicRoughness || {};
    const tex = pbr.baseColorTexture ? json.textures[pbr.baseColorTexture.index] : null;
    return { material: { name: m.name || '', alphaMode: m.alphaMode || 'OPAQUE', doubleSided: !!m.doubleSided,
      unlit: !!(m.extensions && m.extensions.KHR_materials_unlit), baseColorFactor: pbr.baseColorFactor || [1, 1, 1, 1] },
    image: tex ? images[tex.source] : null };
  };
  const all = [];
  for (const [i, n] of (json.nodes || []).entries()) {
    if (n.mesh === undefined) continue;
    if (n.matrix || n.rotation || n.scale) throw new Error(`node ${i} '${n.name}': a matrix, rotation or scale (felt writes translations only)`);
    const mesh = json.meshes[n.mesh], isCore = sculpture && n.name === 'core';
    // A sculpture's core: one primitive per material the model uses; everything else one.
    if (!isCore && mesh.primitives.length !== 1) throw new Error(`mesh '${mesh.name}': ${mesh.primitives.length} primitives, felt writes one per shell`);
    const p = mesh.primitives[0], t = n.translation || [0, 0, 0];
    const box = [[0, 1, 2].map((k) => Math.min(...mesh.primitives.map((q) => json.accessors[q.attributes.POSITION].min[k] + t[k]))),
      [0, 1, 2].map((k) => Math.max(...mesh.primitives.map((q) => json.accessors[q.attributes.POSITION].max[k] + t[k])))];
    all.push({
      node: i, name: n.name || '', mesh: mesh.name || '', renderOrder: (n.extras || {}).renderOrder,
      height: t[2], box,
      vertices: new Set(mesh.primitives.map((q) => q.attributes.POSITION)).size === 1 ? json.accessors[p.attributes.POSITION].count : NaN,
      indices: mesh.primitives.reduce((s, q) => s + (q.indices === undefined ? 0 : json.accessors[q.indices].count), 0),
      ...material(p),
      ...(isCore ? { primitives: mesh.primitives.map((q) => ({ ...material(q), indices: q.indices === undefined ? 0 : json.accessors[q.indices].count })) } : {}),
    });
  }
  if (all.some((n) => typeof n.renderOrder !== 'number')) throw new Error('a drawn node has no extras.renderOrder');
  all.sort((a, b) => a.renderOrder - b.renderOrder);
  const core = sculpture ? all.find((n) => n.name === 'core') : null;
  const nodes = all.filter((n) => n !== core);
  if (core) core.sameAsModel = sameAsModel(core, report);
  const pf = report && (report.files || []).find((f) => f.kind === 'preview' && /\.png$/i.test(f.path));
  const previewPath = pf ? path.join(path.dirname(path.resolve(glbPath)), path.basename(pf.path)) : null;
  const preview = previewPath && fs.existsSync(previewPath) ? { path: previewPath, ...decodePng(fs.readFileSync(previewPath)) } : null;
  return { geometry, nodes, images, preview, core, order: all.map((n) => n.name) };
}

// Whether each of the core's materials has the model's own texture: the input .glb's material of the same
// name (felt names the core's "core <name>") has a texture where it has one, of the same bytes, or a PNG of
// the same pixels (felt re-encodes a texture it holds in no format glTF takes). null: the input is no .glb
// on this machine.
function sameAsModel(core, report) {
  const input = report && report.input && report.input.path;
  if (!input || !/\.glb$/i.test(input) || !fs.existsSync(input)) return null;
  const { json, bin } = readGlb(new Uint8Array(fs.readFileSync(input)));
  for (const p of core.primitives) {
    const m = (json.materials || []).find((x) => 'core ' + (x.name || '') === p.material.name);
    if (!m) return false;
    const t = m.pbrMetallicRoughness && m.pbrMetallicRoughness.baseColorTexture;
    const im = t && json.images[json.textures[t.index].source];
    if (!im !== !p.image) return false;
    if (!im) continue;
    if (im.bufferView === undefined) return null;  // an image beside the model: not read here
    const v = json.bufferViews[im.bufferView], bytes = bin.subarray(v.byteOffset || 0, (v.byteOffset || 0) + v.byteLength);
    if (Buffer.compare(Buffer.from(bytes), Buffer.from(p.image.bytes)) === 0) continue;
    const own = im.mimeType === 'image/png' && p.image.rgba ? decodePng(bytes) : null;
    if (!(own && own.width === p.image.width && own.height === p.image.height && compareImages(own, p.image).max === 0)) return false;
  }
  return true;
}

// The facts about a sculpture's shell a client's positions give, against its core's (the same vertex i in
// both: felt shares NORMAL and TEXCOORD_0 and writes each shell's POSITION in the core's vertex order):
// the distance every vertex moved (min, max) and the least cosine between that move and the core's NORMAL
// there (> 0: outward). Flat arrays of x, y, z, in any one frame.
export function offsetStats(corePos, coreNormal, shellPos) {
  let min = Infinity, max = -Infinity, cosMin = Infinity;
  for (let i = 0; i + 2 < corePos.length; i += 3) {
    const d = [0, 1, 2].map((k) => shellPos[i + k] - corePos[i + k]), n = [0, 1, 2].map((k) => coreNormal[i + k]);
    const len = Math.hypot(...d), nl = Math.hypot(...n);
    min = Math.min(min, len); max = Math.max(max, len);
    cosMin = Math.min(cosMin, len > 0 && nl > 0 ? (d[0] * n[0] + d[1] * n[1] + d[2] * n[2]) / (len * nl) : -1);
  }
  return { min, max, cosMin };
}

// The box of flat x, y, z positions: [[lo], [hi]].
export function boxOf(pos) {
  const lo = [Infinity, Infinity, Infinity], hi = [-Infinity, -Infinity, -Infinity];
  for (let i = 0; i + 2 < pos.length; i += 3) for (let k = 0; k < 3; k++) { lo[k] = Math.min(lo[k], pos[i + k]); hi[k] = Math.max(hi[k], pos[i + k]); }
  return [lo, hi];
}

// How far each face of box ([[lo], [hi]]) lies out of the box below it: the least and the most, metres.
export function boxGrowth(below, box) {
  const grow = [0, 1, 2].flatMap((a) => [below[0][a] - box[0][a], box[1][a] - below[1][a]]);
  return { lo: Math.min(...grow), hi: Math.max(...grow) };
}

// A sculpture's shells as a client holds them (objects in the file's order, with box and offset; the
// core's box): the largest distance of any vertex's move from its shell's height, the least cosine of a
// move with the core's normal, and the least and most any box face lies out of the one below over their
// height difference. For the facts lines.
export function sculptureMeasures(objects, coreBox, heights) {
  let dev = 0, cos = Infinity, lo = Infinity, hi = -Infinity;
  for (const [k, o] of objects.entries()) {
    if (o.offset) { dev = Math.max(dev, Math.abs(o.offset.min - heights[k]), Math.abs(o.offset.max - heights[k])); cos = Math.min(cos, o.offset.cosMin); }
    const below = k ? objects[k - 1].box : coreBox, dh = heights[k] - (k ? heights[k - 1] : 0);
    if (o.box && below) { const g = boxGrowth(below, o.box); lo = Math.min(lo, g.lo / dh); hi = Math.max(hi, g.hi / dh); }
  }
  return (objects.some((o) => o.offset) ? `every vertex moved its shell's height to ${(1e6 * dev).toFixed(3)} um, ` +
    `the least cosine of a move with the core's normal ${cos.toFixed(4)}, ` : 'no vertex moves (not the core\'s vertex count), ') +
    `each box's faces out of the one below by ${lo.toFixed(4)}-${hi.toFixed(4)} of the height difference`;
}

// What a client built, against felt's report and the file. got:
//   { primitives, vertices?, indices?, objects: [{ name, texture: { width, height } | null, blend, doubleSided,
//     unlit? (undefined: the client does not say), height? (m along the felt's normal, any origin),
//     alphaTest? (the cutoff the client tests alpha against; undefined: it does not say) }] }
// Shells whose file material is alphaMode MASK (--shell-alpha hashed) must be alpha-tested, not blended,
// and may be drawn in any order (each texel is opaque or empty, depth-tested); lit ones (no
// KHR_materials_unlit in the file, --material lit) must be lit in the client.
// with objects in the order the client draws them (or, for a client that sorts by depth, the order of
// their heights). A sculpture's (report kind "sculpture"): objects are the shells alone, their counts
// the report's glb.primitives, vertices and indices, and got also holds
//   core: { primitives, vertices?, triangles?, box?, objects: [{ name (its material's), blend, texture,
//     unlit?, vertexColors?, image? (as checkShellPixels) }] }, what the client built of the node "core";
//   order: the names the client draws, in its order, core included (its objects or node under any name
//     but a shell's);
//   each shell object's box? ([[lo], [hi]], the client's frame, the core's too) and offset? (offsetStats
//   against the core's vertices).
// Returns "" when all hold, else what does not.
export function checkShells(got, report, file) {
  if (!isShells(report)) return `the report's settings.geometry is '${report.settings && report.settings.geometry}', not shells`;
  const sh = report.glb && report.glb.shells;
  if (!sh) return 'the report has no glb.shells';
  if (file.geometry !== 'shells') return `the file's asset.extras.geometry is '${file.geometry}', not shells`;
  const sculpture = report.kind === 'sculpture';
  if (sculpture !== !!file.core) return `the report's kind is '${report.kind}' but the file ${file.core ? 'has' : 'has no'} node 'core'`;
  for (const [what, g, want, from] of [
    ['primitives', got.primitives, report.glb.primitives, 'report glb.primitives'],
    ['primitives', got.primitives, file.nodes.length, `the file's drawn nodes${sculpture ? " but the core" : ''}`],
    ['vertices', got.vertices, report.glb.vertices, 'report glb.vertices'],
    ['indices', got.indices, report.glb.indices, 'report glb.indices'],
    ['textured objects', got.objects.filter((o) => o.texture).length, sh.textures, 'report glb.shells.textures']])
    if (g !== undefined && g !== want) return `${what}: client ${g}, ${from} ${want}`;
  const names = got.objects.map((o) => plainName(o.name)), want = file.nodes.map((n) => n.name);
  if ([...names].sort().join('|') !== [...want].sort().join('|')) return `the client's objects [${names.join(', ')}], the file draws [${want.join(', ')}]`;
  // What felt writes (exporters/shells.cpp), object by object; then the order.
  for (const o of got.objects) {
    const f = file.nodes.find((n) => n.name === plainName(o.name)), what = `'${f.name}'`;
    if (!o.doubleSided) return `${what} is not double-sided`;
    if (f.material.unlit && o.unlit === false) return `${what} is lit (felt writes KHR_materials_unlit)`;
    if (!f.material.unlit && o.unlit === true) return `${what} is unlit (the file's material is lit: --material lit)`;
    if (!f.image) {
      if (o.texture) return `${what}: the base has a texture in the client`;
      if (o.blend) return `${what}: the base is alpha-blended (felt writes it OPAQUE)`;
      continue;
    }
    if (!o.texture) return `${what} has no texture`;
    if (o.texture.width !== sh.width || o.texture.height !== sh.height)
      return `${what}: texture ${o.texture.width}x${o.texture.height}, report ${sh.width}x${sh.height}`;
    if (f.material.alphaMode === 'MASK') {
      if (o.blend) return `${what} is alpha-blended, the file's alphaMode is MASK (hashed: alpha-tested)`;
      if (o.alphaTest !== undefined && !(o.alphaTest > 0)) return `${what} is not alpha-tested (alphaTest ${o.alphaTest}), the file's alphaMode is MASK`;
    } else if (!o.blend) return `${what} is not alpha-blended`;
  }
  if (sculpture) return checkSculpture(got, report, file);
  // Hashed shells need no draw order; blended ones must be drawn bottom to top.
  const orderFree = file.nodes.every((n) => !n.image || n.material.alphaMode === 'MASK');
  if (!orderFree && names.join('|') !== want.join('|'))
    return `draw order: the client draws [${names.join(', ')}], the file's renderOrder (bottom to top) is [${want.join(', ')}]`;
  // Heights: the shells' spacing as the report's heights_m (to 1 um), the base below the bottom shell.
  if (got.objects.every((o) => typeof o.height === 'number')) {
    const shells = got.objects.filter((o) => o.texture), base = got.objects.find((o) => !o.texture);
    if (shells.length !== sh.heights_m.length) return `${shells.length} shells, report heights_m lists ${sh.heights_m.length}`;
    for (const [k, o] of shells.entries()) {
      const d = o.height - shells[0].height, w = sh.heights_m[k] - sh.heights_m[0];
      if (!(Math.abs(d - w) <= 1e-6))
        return `shell ${k} '${plainName(o.name)}' is ${(1e3 * d).toFixed(4)} mm above the bottom shell in the client, report heights_m ${(1e3 * w).toFixed(4)} mm`;
    }
    if (base && !(base.height < shells[0].height)) return 'the base is not below the bottom shell';
  }
  return '';
}

// A sculpture's core and the shells' geometry (checkShells has judged each shell's material): the core
// counted apart against report glb.core, opaque, unlit, textured with the model's own texture (each of its
// materials' images at the size the file holds; the file's image the model's); drawn before every shell,
// the shells in the file's renderOrder; each shell the core moved outward by its height in heights_m: every
// vertex by that distance (to 1 um) along the core's normal's side, and its box holding the one below
// (the core's for the bottom shell) and each face of it out by at least half their height difference and
// at most all of it (a unit normal moves no coordinate further; a smooth extreme moves by all of it, a
// cube's welded corner by 1/sqrt 3).
function checkSculpture(got, report, file) {
  const sh = report.glb.shells, rc = report.glb.core, fc = file.core, c = got.core;
  if (!rc) return 'the report has no glb.core';
  if (!c) return 'the client shows no core';
  if (fc.renderOrder >= Math.min(...file.nodes.map((n) => n.renderOrder))) return "the file's core is not drawn first (renderOrder)";
  for (const [what, g, want, from] of [
    ['core primitives', c.primitives, rc.primitives, 'report glb.core.primitives'],
    ['core primitives', c.primitives, fc.primitives.length, "the file's core mesh"],
    ['core vertices', c.vertices, rc.vertices, 'report glb.core.vertices'],
    ['core triangles', c.triangles, rc.triangles, 'report glb.core.triangles'],
    ['core triangles', c.triangles, fc.indices / 3, "the file's core mesh"],
    ['core materials', c.objects.length, fc.primitives.length, "the file's core primitives"]])
    if (g !== undefined && g !== want) return `${what}: client ${g}, ${from} ${want}`;
  if (fc.sameAsModel === false) return `the file's core textures are not the model's own (${report.input.path})`;
  for (const o of c.objects) {
    const f = fc.primitives.find((p) => p.material.name === o.name);
    if (!f) return `the client's core material '${o.name}' is none of the file's [${fc.primitives.map((p) => p.material.name).join(', ')}]`;
    if (o.blend) return `core '${o.name}' is alpha-blended (felt writes it OPAQUE)`;
    if (o.unlit === false) return `core '${o.name}' is lit (felt writes KHR_materials_unlit: its light is baked in COLOR_0)`;
    if (o.vertexColors === false) return `core '${o.name}' does not use its COLOR_0 (the baked light)`;
    if (!f.image !== !o.texture) return `core '${o.name}': ${o.texture ? 'a texture in the client, none in the file' : "no texture in the client, the model's in the file"}`;
    if (f.image && f.image.width !== undefined && (o.texture.width !== f.image.width || o.texture.height !== f.image.height))
      return `core '${o.name}': texture ${o.texture.width}x${o.texture.height}, the file's (the model's) ${f.image.width}x${f.image.height}`;
  }
  // Draw order: the core's objects (any name but a shell's) before the first shell, the shells as the file.
  const order = (got.order || []).map(plainName), shellNames = new Set(file.nodes.map((n) => n.name));
  const firstShell = order.findIndex((n) => shellNames.has(n)), coreAt = order.map((n, i) => (shellNames.has(n) ? -1 : i)).filter((i) => i >= 0);
  if (!coreAt.length) return `draw order [${order.join(', ')}]: the core is not drawn`;
  if (coreAt.some((i) => i > firstShell)) return `draw order: the client draws [${order.join(', ')}], the core after a shell`;
  const drawn = order.filter((n) => shellNames.has(n)), wantOrder = file.nodes.map((n) => n.name);
  if (drawn.join('|') !== wantOrder.join('|'))
    return `draw order: the client draws the shells [${drawn.join(', ')}], the file's renderOrder (bottom to top) is [${wantOrder.join(', ')}]`;
  if (sh.heights_m.length !== got.objects.length) return `${got.objects.length} shells, report heights_m lists ${sh.heights_m.length}`;
  const byOrder = wantOrder.map((n) => got.objects.find((o) => plainName(o.name) === n));
  for (const [k, o] of byOrder.entries()) {
    const h = sh.heights_m[k], what = `shell ${k} '${plainName(o.name)}'`;
    if (o.offset) {
      const { min, max, cosMin } = o.offset;
      if (!(Math.abs(min - h) <= 1e-6 && Math.abs(max - h) <= 1e-6))
        return `${what}: its vertices are ${(1e3 * min).toFixed(4)}-${(1e3 * max).toFixed(4)} mm from the core's, report heights_m ${(1e3 * h).toFixed(4)} mm`;
      if (!(cosMin > 0)) return `${what}: a vertex moved inward (cosine ${cosMin.toFixed(3)} with the core's normal)`;
    }
    const below = k ? byOrder[k - 1].box : c.box, dh = h - (k ? sh.heights_m[k - 1] : 0);
    if (o.box && below) {
      const { lo, hi } = boxGrowth(below, o.box);
      if (!(lo >= 0.5 * dh - 1e-6 && hi <= dh + 1e-6))
        return `${what}: its box's faces are ${(1e3 * lo).toFixed(4)}-${(1e3 * hi).toFixed(4)} mm out of the ${k ? 'shell below' : "core's"}, ` +
          `the report's heights_m ${(1e3 * dh).toFixed(4)} mm apart (need half that to all of it)`;
    }
  }
  return '';
}

// Block means of an RGB(A) image's region on a g x g grid, per channel (0..255): the pixels whose centres
// fall in rect = [x0, y0, x1, y1] (pixels; default the whole image), each block the mean of its pixels.
export function blockMeans(img, g, rect = [0, 0, img.width, img.height]) {
  const [x0, y0, x1, y1] = rect, out = [0, 1, 2].map(() => new Float64Array(g * g)), n = new Float64Array(g * g);
  for (let y = Math.max(0, Math.floor(y0)); y < Math.min(img.height, Math.ceil(y1)); y++) {
    const v = (y + 0.5 - y0) / (y1 - y0);
    if (v < 0 || v >= 1) continue;
    for (let x = Math.max(0, Math.floor(x0)); x < Math.min(img.width, Math.ceil(x1)); x++) {
      const u = (x + 0.5 - x0) / (x1 - x0);
      if (u < 0 || u >= 1) continue;
      const b = Math.floor(v * g) * g + Math.floor(u * g), i = 4 * (y * img.width + x);
      for (let k = 0; k < 3; k++) out[k][b] += img.rgba[i + k];
      n[b]++;
    }
  }
  if (n.some((c) => c === 0)) throw new Error(`a ${g}x${g} block of the ${img.width}x${img.height} image's region [${rect.map((x) => x.toFixed(1))}] holds no pixel`);
  return out.map((a) => Array.from(a, (s, j) => s / n[j]));
}

// Pearson r of two equal-length series, and the mean of b minus the mean of a.
export function pearson(a, b) {
  const n = a.length, ma = a.reduce((s, x) => s + x, 0) / n, mb = b.reduce((s, x) => s + x, 0) / n;
  let sab = 0, saa = 0, sbb = 0;
  for (let i = 0; i < n; i++) { sab += (a[i] - ma) * (b[i] - mb); saa += (a[i] - ma) ** 2; sbb += (b[i] - mb) ** 2; }
  return { r: sab / Math.sqrt(saa * sbb), dm: mb - ma };
}

// Per channel r and mean difference of b against a on a g x g grid of block means.
export function compareBlocks(a, b, g, rectA, rectB) {
  const ba = blockMeans(a, g, rectA), bb = blockMeans(b, g, rectB);
  return [0, 1, 2].map((k) => pearson(ba[k], bb[k]));
}

// b against a, RGB: the largest and the mean absolute difference (0..255), per pixel when the two are the
// same size, else on block means (textures smaller than the preview, --shell-size): a grid that divides
// both (their sizes' common divisor, at most 64; 32 when there is none of at least 8). what says which.
export function compareImages(a, b) {
  const same = a.width === b.width && a.height === b.height;
  const gcd = (x, y) => (y ? gcd(y, x % y) : x);
  const gw = gcd(a.width, b.width), gh = gcd(a.height, b.height);
  const g = gw === gh && gw >= 8 ? Math.min(64, gw) : 32;
  const [pa, pb] = same ? [[0, 1, 2].map((k) => Array.from({ length: a.width * a.height }, (_, i) => a.rgba[4 * i + k])),
    [0, 1, 2].map((k) => Array.from({ length: b.width * b.height }, (_, i) => b.rgba[4 * i + k]))] : [blockMeans(a, g), blockMeans(b, g)];
  let max = 0, sum = 0, n = 0;
  for (let k = 0; k < 3; k++) for (let j = 0; j < pa[k].length; j++) {
    const d = Math.abs(pa[k][j] - pb[k][j]);
    max = Math.max(max, d); sum += d; n++;
  }
  const on = same ? `${a.width}x${a.height} pixels` : `${g}x${g} blocks (${b.width}x${b.height} against ${a.width}x${a.height})`;
  return { max, mean: sum / n, resampled: !same, what: `on ${on} max difference ${max.toFixed(2)}, mean ${(sum / n).toFixed(3)} of 255` };
}

const toLinear = (c) => (c <= 0.04045 ? c / 12.92 : ((c + 0.055) / 1.055) ** 2.4);
const toSrgb = (l) => (l <= 0.0031308 ? 12.92 * l : 1.055 * l ** (1 / 2.4) - 0.055);

// The layers (decoded straight-alpha sRGB images of one size), composited in this order (first at the
// bottom) "over" a base of linear colour baseRgb, in linear light as felt's preview composites: an sRGB
// RGBA8 image.
export function compositeOver(layers, baseRgb) {
  const { width, height } = layers[0];
  if (layers.some((l) => l.width !== width || l.height !== height)) throw new Error('layers of different sizes');
  const lut = Float64Array.from({ length: 256 }, (_, i) => toLinear(i / 255));
  const rgba = new Uint8Array(width * height * 4);
  for (let i = 0; i < width * height; i++) {
    const c = [...baseRgb];
    for (const l of layers) {
      const a = l.rgba[4 * i + 3] / 255;
      for (let k = 0; k < 3; k++) c[k] = lut[l.rgba[4 * i + k]] * a + c[k] * (1 - a);
    }
    for (let k = 0; k < 3; k++) rgba[4 * i + k] = Math.round(255 * toSrgb(Math.min(Math.max(c[k], 0), 1)));
    rgba[4 * i + 3] = 255;
  }
  return { width, height, rgba };
}

// The colour a client holds: objects (in its draw order, as for checkShells) with image, the texture's
// pixels as the client holds them ({ width, height, rgba }, RGBA8, top row first), and base, the linear RGB
// it gives the base. Each shell's pixels must be the file's PNG decoded here (png.mjs), exactly, and the
// shells composited in the client's order over its base, in linear light, must be felt's preview: per
// pixel within 2/255, mean within 0.5/255 (textures and preview are 8-bit; the reverse order is 203 and
// 26 on the 24x24 test input). Textures smaller than the preview are box-filtered layers, whose
// composite is the filtered preview only roughly: block means within 4/255 on average (64 px shells of
// the 96 px test raster: 1.9; the reverse order 16). A sculpture's: the shells' pixels and the core's
// (got.core.objects' image, each the file's image for that material, the model's own) exactly; its
// shells lie in the model's UV space, so no composite is the preview (the clients' renders are).
// Returns { err: "" or what fails, what: the measures }.
export function checkShellPixels(got, file) {
  const shells = got.objects.filter((o) => o.texture), want = file.nodes.filter((n) => n.image);
  const parts = [];
  for (const [k, o] of shells.entries()) {
    if (!o.image) return { err: `'${plainName(o.name)}': no pixels from the client` };
    const d = compareImages(want[k].image, o.image), st = imageStats(o.image);
    parts.push(`${plainName(o.name).split(' layers')[0]} mean ${st.mean.map((x) => x.toFixed(1)).join(',')} alpha>0 ${(100 * st.coverage).toFixed(1)}%`);
    if (d.max !== 0) return { err: `'${plainName(o.name)}': the client's texture is not the file's PNG: ${d.what}` };
  }
  if (file.core) {
    for (const o of got.core.objects) {
      const f = file.core.primitives.find((p) => p.material.name === o.name);
      if (!f || !f.image) continue;
      if (!f.image.rgba) { parts.push(`core '${o.name}' ${f.image.mimeType}, not compared`); continue; }
      if (!o.image) return { err: `core '${o.name}': no pixels from the client` };
      const d = compareImages(f.image, o.image);
      parts.push(`core '${o.name}' ${o.image.width}x${o.image.height} ${d.max === 0 ? 'the same' : 'different'}`);
      if (d.max !== 0) return { err: `core '${o.name}': the client's texture is not the file's (the model's) image: ${d.what}` };
    }
    const what = `textures the file's PNGs exactly (${parts.join('; ')})${file.core.sameAsModel ? ", the core's the model's own" : ''}`;
    return { err: '', what, composite: '' };
  }
  if (!file.preview) return { err: 'no PNG preview beside the .glb to compare with' };
  if (!Array.isArray(got.base) || got.base.length < 3) return { err: "no base colour from the client" };
  if (want.every((n) => n.material.alphaMode === 'MASK')) {
    // Hashed shells (every texel's alpha 0 or 1): a renderer's depth test shows the highest kept texel
    // whatever the draw order, so they are composited by the file's heights (renderOrder), not in the
    // client's order; dithered, they are the preview only on block means (r >= 0.97 per channel, mean
    // absolute difference within 8/255, three_check's bound on means; the 24x24 test input's 96 px raster
    // on 16x16 blocks: r 0.9974-0.9977, 4.18, part of it the sRGB means of dithered pixels, which are not
    // the sRGB of their mean).
    const byHeight = want.map((n) => shells.find((o) => plainName(o.name) === n.name));
    const comp = compositeOver(byHeight.map((o) => o.image), got.base.slice(0, 3));
    const g = Math.min(16, Math.floor(Math.min(comp.width, comp.height) / 4));
    const st = compareBlocks(file.preview, comp, g);
    const mean = blockMeans(file.preview, g), mc = blockMeans(comp, g);
    let d = 0;
    for (let k = 0; k < 3; k++) for (let j = 0; j < mean[k].length; j++) d += Math.abs(mean[k][j] - mc[k][j]);
    d /= 3 * mean[0].length;
    const what = `textures the file's PNGs exactly (${parts.join('; ')}); hashed: composited by height over its base against felt's preview on ` +
      `${g}x${g} blocks: r ${st.map((x) => x.r.toFixed(4)).join(',')}, mean difference ${d.toFixed(2)} of 255`;
    if (st.some((x) => !(x.r >= 0.97)) || !(d <= 8)) return { err: `hashed shells composited by height are not felt's preview: ${what} (need r >= 0.97, mean <= 8)`, what };
    return { err: '', what, composite: what };
  }
  const c = compareImages(file.preview, compositeOver(shells.map((o) => o.image), got.base.slice(0, 3)));
  const what = `textures the file's PNGs exactly (${parts.join('; ')}); composited in the client's order over its base against felt's preview: ${c.what}`;
  if (c.resampled ? !(c.mean <= 4) : !(c.max <= 2 && c.mean <= 0.5))
    return { err: `the client's textures composited in its order over its base are not felt's preview: ${c.what} ` +
      `(need ${c.resampled ? 'mean <= 4' : 'max <= 2, mean <= 0.5'})`, what };
  return { err: '', what, composite: c.what };
}

// The CLI: facts as JSON, or with --check, a client's facts (JSON on stdin: checkShells' got, each
// texture's pixels as base64 RGBA8 in image.rgba) judged by checkShells and checkShellPixels: prints
// what checkShellPixels measured, or "FAIL <what>" and exits 1.
if (process.argv[1] && path.resolve(process.argv[1]) === fileURLToPath(import.meta.url)) {
  const args = process.argv.slice(2);
  const at = args.indexOf('--report');
  const glb = args.find((a, i) => !a.startsWith('--') && (at < 0 || i !== at + 1));
  if (!glb) { console.error('usage: shells.mjs GLB [--report JSON] [--check]'); process.exit(2); }
  const reportPath = at >= 0 ? args[at + 1] : glb.replace(/\.glb$/i, '') + '.json';
  try {
    const report = fs.existsSync(reportPath) ? JSON.parse(fs.readFileSync(reportPath, 'utf8')) : null;
    const f = shellFacts(glb, report);
    if (args.includes('--check')) {
      if (!report) throw new Error(`no report ${reportPath}`);
      const got = JSON.parse(fs.readFileSync(0, 'utf8'));
      for (const o of [...got.objects, ...(got.core ? got.core.objects : [])]) if (o.image) o.image.rgba = new Uint8Array(Buffer.from(o.image.rgba, 'base64'));
      let err = checkShells(got, report, f), what = '';
      if (!err) ({ err, what } = checkShellPixels(got, f));
      if (!err && f.core) {
        const inOrder = f.nodes.map((n) => got.objects.find((o) => plainName(o.name) === n.name));
        what = `${sculptureMeasures(inOrder, got.core.box, report.glb.shells.heights_m)}; ${what}`;
      }
      console.log(err ? `FAIL ${err}` : what);
      process.exit(err ? 1 : 0);
    }
    const img = (x) => x && { width: x.width, height: x.height, srgb: x.srgb, rgba: x.rgba && Buffer.from(x.rgba).toString('base64') };
    const node = (n) => ({ ...n, image: n.image && { index: n.image.index, mimeType: n.image.mimeType, bytes: n.image.bytes.length,
      stats: n.image.stats, ...img(n.image) } });
    console.log(JSON.stringify({
      geometry: f.geometry,
      nodes: f.nodes.map(node),
      core: f.core && { ...node(f.core), primitives: f.core.primitives.map(node) },
      order: f.order,
      preview: f.preview && { path: f.preview.path, ...img(f.preview) },
    }));
  } catch (e) {
    console.error(`shells: FAIL ${path.basename(glb)}: ${e.message}`);
    process.exit(1);
  }
}

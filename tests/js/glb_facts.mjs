#!/usr/bin/env node
// What a felt .glb holds, decoded by the compressors' own decoders (Google's draco3dgltf, meshoptimizer's
// MeshoptDecoder) and read with no glTF library: the reference the client checks compare with.
//
//   node tests/js/glb_facts.mjs GLB          prints the facts as JSON
//   import { glbFacts } from './glb_facts.mjs'
//
// Facts: per primitive (file order: mesh by mesh) its mode, vertex and index counts, and COLOR_0's
// component type and per-channel min/max as the shader sees them (normalized integers divided by their
// maximum); totals over the file; `levels`, the number of distinct values per channel (a client that
// reads each channel as 0 or 1 shows 2 where the file has many); and `alpha`, the strand alpha a client
// draws: the material's baseColorFactor alpha times COLOR_0's (1 for an RGB COLOR_0), min and max.
// `felt`: the same totals, modes, COLOR_0 and alpha over every primitive but the core's (mesh "core": an
// image's opaque base drawn as one textured quad, or a sculpture's model), as felt's report counts glb
// (its glb.core apart); `core`: the core's primitives, vertices and indices (0 when there is none).
import fs from 'node:fs';
import path from 'node:path';
import { createRequire } from 'node:module';
import { fileURLToPath } from 'node:url';

const root = path.resolve(path.dirname(fileURLToPath(import.meta.url)), '../..');
const require = createRequire(path.join(root, 'package.json'));

const WIDTH = { SCALAR: 1, VEC2: 2, VEC3: 3, VEC4: 4 };
const ARRAY = { 5120: Int8Array, 5121: Uint8Array, 5122: Int16Array, 5123: Uint16Array, 5125: Uint32Array, 5126: Float32Array };
const NORM = { 5120: 127, 5121: 255, 5122: 32767, 5123: 65535 };
export const MODE_NAMES = { 0: 'points', 1: 'lines', 2: 'line_loop', 3: 'line_strip', 4: 'triangles', 5: 'triangle_strip', 6: 'triangle_fan' };

export function readGlb(bytes) {
  const dv = new DataView(bytes.buffer, bytes.byteOffset, bytes.byteLength);
  if (dv.getUint32(0, true) !== 0x46546c67) throw new Error('not a binary glTF file');
  const length = dv.getUint32(8, true);
  let json = null, bin = null;
  for (let off = 12; off + 8 <= length;) {
    const len = dv.getUint32(off, true), type = dv.getUint32(off + 4, true);
    const chunk = bytes.subarray(off + 8, off + 8 + len);
    if (type === 0x4e4f534a) json = JSON.parse(new TextDecoder().decode(chunk));
    else if (type === 0x004e4942) bin = chunk;
    off += 8 + len;
  }
  if (!json) throw new Error('no JSON chunk');
  return { json, bin };
}

let dracoModule = null;
async function draco() {
  if (!dracoModule) dracoModule = await require('draco3dgltf').createDecoderModule({});
  return dracoModule;
}
let meshopt = null;
async function meshoptDecoder() {
  if (!meshopt) {
    ({ MeshoptDecoder: meshopt } = await import(require.resolve('meshoptimizer/decoder')));
    await meshopt.ready;
  }
  return meshopt;
}

// The bytes of a buffer view, decoded when it is EXT_meshopt_compression.
async function viewBytes(doc, bin, vi) {
  const v = doc.bufferViews[vi];
  const m = v.extensions && v.extensions.EXT_meshopt_compression;
  if (m) {
    if (m.buffer !== 0) throw new Error(`bufferView ${vi}: meshopt data in buffer ${m.buffer}, expected the GLB buffer 0`);
    const d = await meshoptDecoder();
    const out = new Uint8Array(m.count * m.byteStride);
    const src = bin.subarray(m.byteOffset || 0, (m.byteOffset || 0) + m.byteLength);
    d.decodeGltfBuffer(out, m.count, m.byteStride, src, m.mode, m.filter || 'NONE');
    return { bytes: out, stride: m.byteStride };
  }
  if (v.buffer !== 0) throw new Error(`bufferView ${vi}: buffer ${v.buffer}, expected the GLB buffer 0`);
  return { bytes: bin.subarray(v.byteOffset || 0, (v.byteOffset || 0) + v.byteLength), stride: v.byteStride || 0 };
}

// An accessor as a flat array of numbers (count x width), normalized integers divided by their maximum.
export async function readAccessor(doc, bin, ai) {
  const a = doc.accessors[ai];
  const T = ARRAY[a.componentType], width = WIDTH[a.type];
  const { bytes, stride } = await viewBytes(doc, bin, a.bufferView);
  const elem = T.BYTES_PER_ELEMENT * width, step = stride || elem;
  const out = new Float64Array(a.count * width);
  for (let i = 0; i < a.count; i++) {
    const at = (a.byteOffset || 0) + i * step;
    const row = new T(bytes.slice(at, at + elem).buffer);
    for (let k = 0; k < width; k++) out[i * width + k] = a.normalized ? Math.max(row[k] / NORM[a.componentType], -1) : row[k];
  }
  return { values: out, width, componentType: a.componentType, normalized: !!a.normalized, count: a.count };
}

// A KHR_draco_mesh_compression primitive, decoded: point count, index count and the COLOR_0 attribute.
async function readDraco(doc, bin, ext, colorAccessor) {
  const dm = await draco();
  const { bytes } = await viewBytes(doc, bin, ext.bufferView);
  const decoder = new dm.Decoder();
  const buffer = new dm.DecoderBuffer();
  buffer.Init(new Int8Array(bytes), bytes.length);
  const mesh = new dm.Mesh();
  try {
    const status = decoder.DecodeBufferToMesh(buffer, mesh);
    if (!status.ok()) throw new Error(`Draco: ${status.error_msg()}`);
    const points = mesh.num_points(), faces = mesh.num_faces();
    let color = null;
    if (ext.attributes.COLOR_0 !== undefined) {
      const att = decoder.GetAttributeByUniqueId(mesh, ext.attributes.COLOR_0);
      const a = doc.accessors[colorAccessor];
      const width = att.num_components();
      const n = points * width;
      const ptr = dm._malloc(n);
      decoder.GetAttributeDataArrayForAllPoints(mesh, att, dm.DT_UINT8, n, ptr);
      const raw = new Uint8Array(dm.HEAPU8.buffer, ptr, n).slice();
      dm._free(ptr);
      if (a.componentType !== 5121) throw new Error(`Draco COLOR_0 of component type ${a.componentType}: only unsigned bytes are read here`);
      const values = Float64Array.from(raw, (x) => (a.normalized ? x / 255 : x));
      color = { values, width, componentType: a.componentType, normalized: !!a.normalized, count: points };
    }
    return { vertices: points, indices: faces * 3, color };
  } finally {
    dm.destroy(mesh);
    dm.destroy(buffer);
    dm.destroy(decoder);
  }
}

function channelStats(c) {
  const min = [], max = [], levels = [];
  for (let k = 0; k < c.width; k++) {
    let lo = Infinity, hi = -Infinity;
    const seen = new Set();
    for (let i = k; i < c.values.length; i += c.width) {
      const x = c.values[i];
      if (x < lo) lo = x;
      if (x > hi) hi = x;
      seen.add(x);
    }
    min.push(lo); max.push(hi); levels.push(seen.size);
  }
  return { min, max, levels };
}

export async function glbFacts(file) {
  const bytes = new Uint8Array(fs.readFileSync(file));
  const { json: doc, bin } = readGlb(bytes);
  const prims = [];
  const all = { values: [], width: 0 }, strands = { values: [], width: 0 };
  for (const [mi, mesh] of (doc.meshes || []).entries()) {
    for (const [pi, p] of mesh.primitives.entries()) {
      const mode = p.mode === undefined ? 4 : p.mode;
      const ext = p.extensions && p.extensions.KHR_draco_mesh_compression;
      let vertices, indices, color = null;
      if (ext) {
        ({ vertices, indices, color } = await readDraco(doc, bin, ext, p.attributes.COLOR_0));
      } else {
        vertices = doc.accessors[p.attributes.POSITION].count;
        indices = p.indices === undefined ? 0 : doc.accessors[p.indices].count;
        if (p.attributes.COLOR_0 !== undefined) color = await readAccessor(doc, bin, p.attributes.COLOR_0);
      }
      const f = { mesh: mi, primitive: pi, name: mesh.name || '', mode, modeName: MODE_NAMES[mode], vertices, indices,
        draco: !!ext, material: p.material };
      const mat = p.material === undefined ? {} : doc.materials[p.material];
      const factor = ((mat.pbrMetallicRoughness || {}).baseColorFactor || [1, 1, 1, 1])[3];
      if (color) {
        f.color = { components: color.width, componentType: color.componentType, normalized: color.normalized, ...channelStats(color) };
        f.alpha = color.width === 4 ? { min: factor * f.color.min[3], max: factor * f.color.max[3] } : { min: factor, max: factor };
        for (const acc of f.name === 'core' ? [all] : [all, strands]) {
          acc.width = color.width;
          acc.componentType = color.componentType;
          acc.values.push(color.values);
        }
      }
      prims.push(f);
    }
  }
  const sum = (k, ps = prims) => ps.reduce((s, p) => s + p[k], 0);
  const facts = {
    file: path.basename(file), bytes: bytes.length,
    extensionsUsed: doc.extensionsUsed || [], extensionsRequired: doc.extensionsRequired || [],
    primitives: prims.length, vertices: sum('vertices'), indices: sum('indices'),
    modes: [...new Set(prims.map((p) => p.modeName))],
    materials: (doc.materials || []).map((m) => ({ name: m.name || '', alphaMode: m.alphaMode || 'OPAQUE', doubleSided: !!m.doubleSided,
      unlit: !!(m.extensions && m.extensions.KHR_materials_unlit) })),
    perPrimitive: prims,
  };
  const summary = (ps, acc) => {
    const s = {};
    const alphas = ps.filter((p) => p.alpha);
    if (alphas.length) s.alpha = { min: Math.min(...alphas.map((p) => p.alpha.min)), max: Math.max(...alphas.map((p) => p.alpha.max)) };
    if (acc.width) {
      const flat = new Float64Array(acc.values.reduce((n, v) => n + v.length, 0));
      let o = 0;
      for (const v of acc.values) { flat.set(v, o); o += v.length; }
      s.color = { components: acc.width, componentType: acc.componentType, ...channelStats({ values: flat, width: acc.width }) };
    }
    return s;
  };
  Object.assign(facts, summary(prims, all));
  const feltPrims = prims.filter((p) => p.name !== 'core'), corePrims = prims.filter((p) => p.name === 'core');
  facts.felt = { primitives: feltPrims.length, vertices: sum('vertices', feltPrims), indices: sum('indices', feltPrims),
    modes: [...new Set(feltPrims.map((p) => p.modeName))], ...summary(feltPrims, strands) };
  facts.core = { primitives: corePrims.length, vertices: sum('vertices', corePrims), indices: sum('indices', corePrims) };
  return facts;
}

if (process.argv[1] && path.resolve(process.argv[1]) === fileURLToPath(import.meta.url)) {
  const file = process.argv[2];
  if (!file || process.argv.length > 3) { console.error('usage: glb_facts.mjs GLB'); process.exit(2); }
  try {
    console.log(JSON.stringify(await glbFacts(file), null, 1));
  } catch (e) {
    console.error(`glb_facts: FAIL ${path.basename(file)}: ${e.message}`);
    process.exit(1);
  }
}

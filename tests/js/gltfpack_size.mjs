#!/usr/bin/env node
// felt's meshopt file against gltfpack's on the same geometry (issue 12: meshopt ribbons within 5% of
// `gltfpack -c`): gltfpack (npm, WebAssembly) packs felt's --compress none file with -c, and felt's
// --compress meshopt file of the same run settings must be at most RATIO times gltfpack's size.
//
//   node tests/js/gltfpack_size.mjs NONE_GLB MESHOPT_GLB [--ratio R]      (R default 1.05)
//
// Prints one line: both sizes, their ratio, and each file's compressed bytes by meshopt mode (ATTRIBUTES,
// TRIANGLES, INDICES), so a change in either is seen where it lies. gltfpack also merges the layers into
// one mesh (felt keeps one per layer, for the painter's order); the JSON it saves is counted in its size.
// Exit 0: within; 1: larger ("gltfpack_size: FAIL ..."); 77: gltfpack not installed (scripts/setup --test).
import fs from 'node:fs';
import os from 'node:os';
import path from 'node:path';
import { execFileSync } from 'node:child_process';
import { fileURLToPath } from 'node:url';

const root = path.resolve(path.dirname(fileURLToPath(import.meta.url)), '../..');
const args = process.argv.slice(2);
let ratio = 1.05;
const files = [];
for (let i = 0; i < args.length; i++) {
  if (args[i] === '--ratio') ratio = Number(args[++i]);
  else files.push(args[i]);
}
if (files.length !== 2 || !(ratio > 0)) { console.error('usage: gltfpack_size.mjs NONE_GLB MESHOPT_GLB [--ratio R]'); process.exit(2); }
const cli = path.join(root, 'node_modules/gltfpack/cli.js');
if (!fs.existsSync(cli)) { console.error('gltfpack_size: SKIP: node_modules/gltfpack missing (run scripts/setup --test)'); process.exit(77); }
const [plain, felt] = files.map((f) => path.resolve(f));
for (const f of [plain, felt]) if (!fs.existsSync(f)) { console.error(`gltfpack_size: FAIL: no such file ${f}`); process.exit(1); }

// Compressed bytes per EXT_meshopt_compression mode.
function byMode(file) {
  const b = fs.readFileSync(file);
  const j = JSON.parse(b.subarray(20, 20 + b.readUInt32LE(12)).toString());
  const out = {};
  for (const v of j.bufferViews || []) {
    const m = v.extensions && (v.extensions.EXT_meshopt_compression || v.extensions.KHR_meshopt_compression);
    if (m) out[m.mode] = (out[m.mode] || 0) + m.byteLength;
  }
  return out;
}

const tmp = fs.mkdtempSync(path.join(os.tmpdir(), 'felt-gltfpack-'));
try {
  const packed = path.join(tmp, 'packed.glb');
  const version = execFileSync(process.execPath, [cli, '-v']).toString().trim().split('\n')[0];
  execFileSync(process.execPath, [cli, '-i', plain, '-o', packed, '-c'], { stdio: ['ignore', 'ignore', 'inherit'] });
  const g = fs.statSync(packed).size, f = fs.statSync(felt).size;
  const fmt = (o) => Object.entries(o).map(([k, v]) => `${k} ${v}`).join(', ');
  console.log(`gltfpack_size: ${path.basename(felt)}: felt meshopt ${f} bytes (${fmt(byMode(felt))}); ${version} -c ${g} bytes ` +
    `(${fmt(byMode(packed))}); felt / gltfpack = ${(f / g).toFixed(4)}`);
  if (!(f <= ratio * g)) {
    console.error(`gltfpack_size: FAIL ${path.basename(felt)}: ${f} bytes is ${(100 * (f / g - 1)).toFixed(1)}% more than gltfpack's ${g} (allowed ${(100 * (ratio - 1)).toFixed(1)}%)`);
    process.exit(1);
  }
  console.log(`gltfpack_size: ok: within ${(100 * (ratio - 1)).toFixed(1)}% of gltfpack -c`);
} finally {
  fs.rmSync(tmp, { recursive: true, force: true });
}

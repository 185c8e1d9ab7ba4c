// Khronos glTF-Validator on felt's .glb files: prints every issue, exits 1 when any file has an error.
//
//   node tests/js/validate.mjs FILE.glb [FILE.glb ...]
//
// When felt's report <stem>.json sits beside a file, the validator's own counts must match it: draw calls
// = glb.primitives, total vertex count (from the accessors) = glb.vertices, file size = glb.bytes.
//
// The validator does not decode Draco or meshopt payloads: it checks the JSON, the extension objects and
// the uncompressed data; the Draco/meshopt payloads are checked by the unit tests' own decoders.
import { createRequire } from 'node:module';
import { readFile } from 'node:fs/promises';
import path from 'node:path';
import { fileURLToPath } from 'node:url';

const here = path.dirname(fileURLToPath(import.meta.url));
const require = createRequire(path.join(here, '..', '..', 'package.json'));
const validator = require('gltf-validator');

const files = process.argv.slice(2);
if (files.length === 0) {
    console.error('usage: node validate.mjs FILE.glb [FILE.glb ...]');
    process.exit(2);
}
let failed = false;
for (const file of files) {
    const bytes = new Uint8Array(await readFile(file));
    const report = await validator.validateBytes(bytes, {
        uri: path.basename(file),
        maxIssues: 1000,
        // A felt .glb is self-contained: any external reference is a defect.
        externalResourceFunction: (uri) => Promise.reject(new Error(`unexpected external resource ${uri}`)),
    });
    const i = report.issues;
    console.log(`${file}: ${i.numErrors} errors, ${i.numWarnings} warnings, ${i.numInfos} infos, ${i.numHints} hints`);
    const severity = ['error', 'warning', 'info', 'hint'];
    for (const m of i.messages) console.log(`  ${severity[m.severity]} ${m.code} ${m.pointer ?? ''}: ${m.message}`);
    const info = report.info ?? {};
    console.log(`  extensionsUsed: ${(info.extensionsUsed ?? []).join(', ')}; ${info.drawCallCount} draw calls, ${info.totalVertexCount} vertices`);
    if (i.numErrors > 0) failed = true;
    const reportPath = file.replace(/\.glb$/, '.json');
    let felt = null;
    try { felt = JSON.parse(await readFile(reportPath, 'utf8')); } catch { /* no report: nothing to compare */ }
    if (felt?.glb) {
        // A sculpture's core mesh draws too.
        const core = felt.glb.core ?? { primitives: 0, vertices: 0 };
        const want = { draws: felt.glb.primitives + core.primitives, vertices: felt.glb.vertices + core.vertices, bytes: felt.glb.bytes };
        const got = { draws: info.drawCallCount, vertices: info.totalVertexCount, bytes: bytes.length };
        for (const k of Object.keys(want)) {
            if (want[k] !== got[k]) {
                console.log(`  MISMATCH ${k}: report ${want[k]}, file ${got[k]}`);
                failed = true;
            }
        }
        if (!failed) console.log(`  matches ${path.basename(reportPath)}: ${want.draws} primitives, ${want.vertices} vertices, ${want.bytes} bytes`);
    }
}
process.exit(failed ? 1 : 0);

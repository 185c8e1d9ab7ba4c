// What every client check asserts once a client has loaded a felt .glb: its counts equal felt's report
// (<stem>.json) and the file's own (glb_facts.mjs), and the COLOR_0 it holds is the file's, per channel.
//
// got: { meshes, vertices, indices, colorMin: [r,g,b(,a)], colorMax: [r,g,b(,a)], alpha: [min, max] } as the
// client reports them; meshes are the client's objects, one per glTF primitive, unless the client also
// gives primitives (then meshes are glTF meshes, one per layer, and primitives a layer's chunks summed).
// alpha is the strand alpha the client draws with: its material's alpha times its vertex alpha (without
// it, COLOR_0's alpha is taken). COLOR_0 is compared on the file's channels (RGB, or RGBA). Returns ""
// when all hold, else what does not.

// Half an 8-bit step, plus float slack: a client may hold the colours as floats.
export const COLOR_TOLERANCE = 0.5 / 255 + 1e-6;

export function checkAgainstFile(got, report, file) {
  const pairs = [
    [got.primitives === undefined ? 'meshes' : 'primitives', got.primitives ?? got.meshes, report.glb.primitives, 'report glb.primitives'],
    ['vertices', got.vertices, report.glb.vertices, 'report glb.vertices'],
    ['indices', got.indices, report.glb.indices, 'report glb.indices'],
    ['vertices', got.vertices, file.vertices, 'the file'],
    ['indices', got.indices, file.indices, 'the file'],
  ];
  if (got.primitives !== undefined)
    pairs.push(['meshes', got.meshes, new Set(file.perPrimitive.map((p) => p.mesh)).size, "the file's meshes"]);
  for (const [what, g, want, from] of pairs) if (g !== want) return `${what}: client ${g}, ${from} ${want}`;
  if (!got.colorMin || !got.colorMax) return 'no COLOR_0 in what the client built';
  if (!file.color) return 'the file has no COLOR_0';
  const channels = file.color.components;
  if (got.colorMin.length < channels) return `COLOR_0: the client holds ${got.colorMin.length} channels, the file ${channels}`;
  for (let k = 0; k < channels; k++) {
    const lo = got.colorMin[k], hi = got.colorMax[k];
    if (!(Math.abs(lo - file.color.min[k]) <= COLOR_TOLERANCE && Math.abs(hi - file.color.max[k]) <= COLOR_TOLERANCE))
      return `COLOR_0 channel ${'rgba'[k]}: client ${lo.toFixed(4)}..${hi.toFixed(4)}, file ${file.color.min[k].toFixed(4)}..${file.color.max[k].toFixed(4)}`;
  }
  // Alpha over the whole file: from the lowest to the highest strand opacity of the layers it writes as
  // strands (its primitives are named "layer NN kind"; an image's opaque base layers, drawn as the core's
  // textured quad, are not among them), as many layers as the report's glb.layers.
  const opacity = report.layers && report.layers.opacity;
  if (!Array.isArray(opacity) || !opacity.length) return 'the report lists no layer opacities';
  const written = [...new Set(file.perPrimitive.filter((p) => p.name !== 'core').map((p) => /^layer[ _](\d+)/.exec(p.name || ''))
    .filter(Boolean).map((m) => Number(m[1])))];
  if (written.length && report.glb.layers !== undefined && written.length !== report.glb.layers)
    return `the file's strands are named after ${written.length} layers, report glb.layers ${report.glb.layers}`;
  const ops = written.length ? written.map((i) => opacity[i]) : opacity;
  const aLo = Math.min(...ops), aHi = Math.max(...ops);
  const [gLo, gHi] = got.alpha || [got.colorMin[3], got.colorMax[3]];
  if (!(Math.abs(gLo - aLo) <= COLOR_TOLERANCE && Math.abs(gHi - aHi) <= COLOR_TOLERANCE))
    return `alpha ${gLo.toFixed(4)}..${gHi.toFixed(4)}, expected the layers' strand opacities ${aLo}..${aHi}`;
  if (file.alpha && !(Math.abs(gLo - file.alpha.min) <= COLOR_TOLERANCE && Math.abs(gHi - file.alpha.max) <= COLOR_TOLERANCE))
    return `alpha ${gLo.toFixed(4)}..${gHi.toFixed(4)}, the file's (material x COLOR_0) ${file.alpha.min.toFixed(4)}..${file.alpha.max.toFixed(4)}`;
  return '';
}

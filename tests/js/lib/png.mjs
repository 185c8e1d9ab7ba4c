// A PNG decoder of its own (node's zlib, no image library), so a client's texture can be compared with the
// file's PNG decoded independently of every client: 8-bit greyscale, grey+alpha, RGB, RGBA or palette,
// not interlaced (what felt's shells and previews are; anything else is refused, not guessed).
//
//   decodePng(bytes) -> { width, height, rgba: Uint8Array (width x height x 4, top row first), srgb }
//   imageStats(img)  -> { mean: [r,g,b,a] 0..255 over every pixel, coverage: the fraction with alpha > 0,
//                         alphaMean: mean alpha 0..1, premultMean: [r,g,b] mean of colour x alpha, 0..255 }
import zlib from 'node:zlib';

const SIGNATURE = [137, 80, 78, 71, 13, 10, 26, 10];
const CHANNELS = { 0: 1, 2: 3, 3: 1, 4: 2, 6: 4 };

export function decodePng(bytes) {
  const b = bytes instanceof Uint8Array ? bytes : new Uint8Array(bytes);
  if (!SIGNATURE.every((x, i) => b[i] === x)) throw new Error('not a PNG (bad signature)');
  const dv = new DataView(b.buffer, b.byteOffset, b.byteLength);
  let width = 0, height = 0, depth = 0, type = 0, interlace = 0, palette = null, trns = null, srgb = false;
  const idat = [];
  for (let off = 8; off + 8 <= b.length;) {
    const len = dv.getUint32(off), kind = String.fromCharCode(...b.subarray(off + 4, off + 8));
    const data = b.subarray(off + 8, off + 8 + len);
    if (kind === 'IHDR') {
      width = dv.getUint32(off + 8); height = dv.getUint32(off + 12);
      depth = data[8]; type = data[9]; interlace = data[12];
    } else if (kind === 'PLTE') palette = data;
    else if (kind === 'tRNS') trns = data;
    else if (kind === 'sRGB') srgb = true;
    else if (kind === 'IDAT') idat.push(data);
    else if (kind === 'IEND') break;
    off += 12 + len;
  }
  if (depth !== 8 || !(type in CHANNELS) || interlace !== 0)
    throw new Error(`PNG of bit depth ${depth}, colour type ${type}, interlace ${interlace}: only 8-bit non-interlaced is decoded here`);
  const raw = zlib.inflateSync(Buffer.concat(idat.map((x) => Buffer.from(x.buffer, x.byteOffset, x.byteLength))));
  const bpp = CHANNELS[type], stride = width * bpp;
  if (raw.length !== height * (stride + 1)) throw new Error(`PNG data is ${raw.length} bytes, expected ${height * (stride + 1)}`);
  // Undo the per-row filters (PNG spec 9.2): None, Sub, Up, Average, Paeth.
  const px = new Uint8Array(height * stride);
  for (let y = 0; y < height; y++) {
    const f = raw[y * (stride + 1)], src = raw.subarray(y * (stride + 1) + 1, (y + 1) * (stride + 1));
    const row = px.subarray(y * stride, (y + 1) * stride), up = y ? px.subarray((y - 1) * stride, y * stride) : null;
    for (let i = 0; i < stride; i++) {
      const a = i >= bpp ? row[i - bpp] : 0, u = up ? up[i] : 0, c = up && i >= bpp ? up[i - bpp] : 0;
      let p;
      if (f === 0) p = 0;
      else if (f === 1) p = a;
      else if (f === 2) p = u;
      else if (f === 3) p = (a + u) >> 1;
      else if (f === 4) {
        const pa = Math.abs(u - c), pb = Math.abs(a - c), pc = Math.abs(a + u - 2 * c);
        p = pa <= pb && pa <= pc ? a : pb <= pc ? u : c;
      } else throw new Error(`PNG row ${y}: filter type ${f}`);
      row[i] = (src[i] + p) & 255;
    }
  }
  const rgba = new Uint8Array(width * height * 4);
  for (let i = 0; i < width * height; i++) {
    const s = px.subarray(i * bpp, (i + 1) * bpp), o = 4 * i;
    if (type === 6) rgba.set(s, o);
    else if (type === 2) { rgba.set(s, o); rgba[o + 3] = 255; }
    else if (type === 4) { rgba[o] = rgba[o + 1] = rgba[o + 2] = s[0]; rgba[o + 3] = s[1]; }
    else if (type === 0) { rgba[o] = rgba[o + 1] = rgba[o + 2] = s[0]; rgba[o + 3] = 255; }
    else {
      if (!palette || 3 * s[0] + 2 >= palette.length) throw new Error('PNG palette index out of range');
      rgba.set(palette.subarray(3 * s[0], 3 * s[0] + 3), o);
      rgba[o + 3] = trns && s[0] < trns.length ? trns[s[0]] : 255;
    }
  }
  return { width, height, rgba, srgb };
}

export function imageStats(img) {
  const n = img.width * img.height, d = img.rgba;
  const sum = [0, 0, 0, 0], pm = [0, 0, 0];
  let covered = 0;
  for (let i = 0; i < n; i++) {
    const a = d[4 * i + 3];
    for (let k = 0; k < 4; k++) sum[k] += d[4 * i + k];
    for (let k = 0; k < 3; k++) pm[k] += d[4 * i + k] * a / 255;
    if (a > 0) covered++;
  }
  return { mean: sum.map((s) => s / n), coverage: covered / n, alphaMean: sum[3] / n / 255, premultMean: pm.map((s) => s / n) };
}

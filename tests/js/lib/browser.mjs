// Shared by the headless-Chromium client checks (babylon_check.mjs, model_viewer_check.mjs): a static
// server on 127.0.0.1, Debian's Chromium through playwright-core (WebGL through SwiftShader, the flags
// three_check.mjs uses), a guard that fails any request that would leave this machine, and the
// screenshot measure.
import http from 'node:http';
import fs from 'node:fs';
import path from 'node:path';
import { createRequire } from 'node:module';

export const SKIP = 77;
export const chromiumPath = process.env.FELT_CHROMIUM || '/usr/bin/chromium';

export class Skip extends Error {}

const types = { '.html': 'text/html', '.js': 'text/javascript', '.cjs': 'text/javascript', '.mjs': 'text/javascript',
  '.wasm': 'application/wasm', '.glb': 'model/gltf-binary', '.json': 'application/json', '.png': 'image/png', '.css': 'text/css' };

// mounts: URL prefix -> folder, and exact URL -> file ('/input/x.glb': '/abs/x.glb'). Nothing outside them.
export async function serve(mounts) {
  const entries = Object.entries(mounts).map(([url, p]) => [url, path.resolve(p)]);
  const server = http.createServer((req, res) => {
    const url = decodeURIComponent(new URL(req.url, 'http://x').pathname);
    let file = null;
    for (const [prefix, p] of entries) {
      if (url === prefix) { file = p; break; }
      if (prefix.endsWith('/') && url.startsWith(prefix)) {
        const f = path.join(p, path.normalize(url.slice(prefix.length)));
        if (f === p || f.startsWith(p + path.sep)) { file = f; break; }
      }
    }
    if (!file) { res.writeHead(404); res.end('not found'); return; }
    fs.stat(file, (err, st) => {
      if (!err && st.isDirectory()) file = path.join(file, 'index.html');
      fs.readFile(file, (err2, data) => {
        if (err2) { res.writeHead(404); res.end('not found'); return; }
        res.writeHead(200, { 'Content-Type': types[path.extname(file)] || 'application/octet-stream', 'Cache-Control': 'no-store' });
        res.end(data);
      });
    });
  });
  await new Promise((ok) => server.listen(0, '127.0.0.1', ok));
  return { server, origin: `http://127.0.0.1:${server.address().port}` };
}

// Debian's Chromium with WebGL through SwiftShader (no GPU here or in CI).
export const chromiumArgs = ['--headless', '--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run',
  '--disable-background-networking', '--disable-component-update', '--disable-sync', '--use-angle=swiftshader',
  '--enable-unsafe-swiftshader'];

// playwright-core's chromium from the folder whose node_modules is given (each npm folder pins its own).
export function playwright(nodeModulesOwner) {
  try {
    const require = createRequire(path.join(nodeModulesOwner, 'package.json'));
    return require('playwright-core').chromium;
  } catch (e) {
    throw new Skip(`playwright-core not importable from ${nodeModulesOwner} (${e.message}); run scripts/setup --test`);
  }
}

// The browser a check runs in: the CTest run's shared one (browser_server.mjs, FELT_BROWSER_WS_FILE) when
// it is up, else one of its own. close() on a shared one ends only this check's connection and contexts.
export async function launch(nodeModulesOwner) {
  if (!fs.existsSync(chromiumPath)) throw new Skip(`${chromiumPath} not found (scripts/setup --test installs chromium)`);
  const chromium = playwright(nodeModulesOwner);
  const wsFile = process.env.FELT_BROWSER_WS_FILE;
  if (wsFile && fs.existsSync(wsFile)) {
    try {
      return await chromium.connect(fs.readFileSync(wsFile, 'utf8').trim(), { timeout: 15000 });
    } catch (e) {
      console.log(`shared browser unreachable (${e.message.split('\n')[0]}): launching one`);
    }
  }
  return chromium.launch({ executablePath: chromiumPath, headless: true, args: chromiumArgs });
}

// Every request must go to our server: anything else (a CDN decoder, a font) is aborted and reported.
export async function guardPage(page, origin) {
  const problems = [];
  await page.route('**/*', (route) => {
    const url = route.request().url();
    if (url.startsWith(origin + '/') || url.startsWith('data:') || url.startsWith('blob:')) return route.continue();
    problems.push(`request off this machine: ${url}`);
    return route.abort();
  });
  page.on('pageerror', (e) => problems.push(`page error: ${e.message}`));
  page.on('response', (r) => { if (r.status() >= 400) problems.push(`HTTP ${r.status()} for ${r.url()}`); });
  return problems;
}

// Fraction of a screenshot's pixels that differ from the background by more than 4/255 in any channel,
// their centroid (0..1 of the width and height) and their mean colour (0..255).
export async function measureShot(page, png, bg) {
  return page.evaluate(async ([b64, background]) => {
    const blob = await (await fetch('data:image/png;base64,' + b64)).blob();
    const bmp = await createImageBitmap(blob);
    const c = new OffscreenCanvas(bmp.width, bmp.height);
    const g = c.getContext('2d');
    g.drawImage(bmp, 0, 0);
    const d = g.getImageData(0, 0, bmp.width, bmp.height).data;
    let n = 0, sx = 0, sy = 0;
    const sum = [0, 0, 0];
    for (let y = 0; y < bmp.height; y++) for (let x = 0; x < bmp.width; x++) {
      const i = 4 * (y * bmp.width + x);
      if (Math.abs(d[i] - background[0]) > 4 || Math.abs(d[i + 1] - background[1]) > 4 || Math.abs(d[i + 2] - background[2]) > 4) {
        n++; sx += x; sy += y;
        sum[0] += d[i]; sum[1] += d[i + 1]; sum[2] += d[i + 2];
      }
    }
    return { width: bmp.width, height: bmp.height, lit: n / (bmp.width * bmp.height),
      cx: n ? sx / n / bmp.width : 0, cy: n ? sy / n / bmp.height : 0, mean: sum.map((s) => (n ? s / n : 0)) };
  }, [png.toString('base64'), bg]);
}

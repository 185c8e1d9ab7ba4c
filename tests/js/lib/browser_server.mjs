// One headless Chromium for the whole CTest run (issue 29: 73 client checks each launched their own,
// about 3 s of start-up apiece on two cores). The fixture test 'browser_start' runs
//   node browser_server.mjs start FILE
// which starts a detached server (playwright-core's launchServer, the flags of browser.mjs's launch),
// waits until it writes its WebSocket endpoint to FILE and exits; launch() in browser.mjs connects to it
// when FELT_BROWSER_WS_FILE names that file (each check in a browser context of its own), and launches
// its own browser when there is none. 'browser_stop' runs
//   node browser_server.mjs stop FILE
// which ends the server it started (its PID is in FILE.pid). The server also ends by itself after an
// hour, so a run that is killed before its cleanup leaves nothing behind for long.
// start always exits 0: without Chromium there is no server, and each check says why it skips.
import { spawn } from 'node:child_process';
import fs from 'node:fs';
import path from 'node:path';
import { fileURLToPath } from 'node:url';
import { chromiumArgs, chromiumPath, playwright } from './browser.mjs';

const [mode, file] = process.argv.slice(2);
if (!file || !['start', 'stop', 'serve'].includes(mode)) {
  console.error('usage: node browser_server.mjs start|stop FILE');
  process.exit(2);
}
const root = path.resolve(path.dirname(fileURLToPath(import.meta.url)), '../../..');
const sleep = (ms) => new Promise((ok) => setTimeout(ok, ms));

function stop() {
  try {
    const pid = Number(fs.readFileSync(`${file}.pid`, 'utf8'));
    if (pid > 0) process.kill(pid, 'SIGTERM');
    console.log(`browser server ${pid} stopped`);
  } catch (e) {
    console.log(`no browser server to stop (${e.code || e.message})`);
  }
  fs.rmSync(file, { force: true });
  fs.rmSync(`${file}.pid`, { force: true });
}

if (mode === 'stop') {
  stop();
} else if (mode === 'start') {
  stop();  // one left by a killed run
  if (!fs.existsSync(chromiumPath)) {
    console.log(`no browser server: ${chromiumPath} not found (each client check skips or launches its own)`);
    process.exit(0);
  }
  const child = spawn(process.execPath, [fileURLToPath(import.meta.url), 'serve', file], { detached: true, stdio: 'ignore' });
  child.unref();
  for (let i = 0; i < 300 && !fs.existsSync(file); ++i) await sleep(100);
  console.log(fs.existsSync(file) ? `browser server ${child.pid}: ${fs.readFileSync(file, 'utf8')}`
    : 'no browser server after 30 s (each client check launches its own)');
} else {
  const chromium = playwright(root);
  const server = await chromium.launchServer({ executablePath: chromiumPath, headless: true, args: chromiumArgs });
  fs.writeFileSync(`${file}.pid`, String(process.pid));
  fs.writeFileSync(`${file}.tmp`, server.wsEndpoint());
  fs.renameSync(`${file}.tmp`, file);
  const end = async () => { await server.close().catch(() => {}); process.exit(0); };
  process.on('SIGTERM', end);
  process.on('SIGINT', end);
  setTimeout(end, 3600 * 1000);
}

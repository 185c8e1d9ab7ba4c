// felt viewer: loads a felt .glb (Draco, meshopt or uncompressed; lines or ribbons) with three.js's
// GLTFLoader, frames it, and publishes what it loaded in window.feltViewer for scripts
// (tests/js/three_check.mjs) and in the side panel for people.
import * as THREE from 'three';
import { GLTFLoader } from 'three/addons/loaders/GLTFLoader.js';
import { DRACOLoader } from 'three/addons/loaders/DRACOLoader.js';
import { MeshoptDecoder } from 'three/addons/libs/meshopt_decoder.module.js';
import { OrbitControls } from 'three/addons/controls/OrbitControls.js';
import { EffectComposer } from 'three/addons/postprocessing/EffectComposer.js';
import { RenderPass } from 'three/addons/postprocessing/RenderPass.js';
import { OutputPass } from 'three/addons/postprocessing/OutputPass.js';

// The background the harness compares screenshot pixels against (sRGB 8-bit, as displayed).
const BACKGROUND = [26, 26, 26];

const view = document.getElementById('view');
const statusEl = document.getElementById('status');
const infoEl = document.getElementById('info');
const layersEl = document.getElementById('layers');

window.feltViewer = { ready: false, error: null, background: BACKGROUND };

// preserveDrawingBuffer: the canvas keeps its last frame, so a screenshot (or toDataURL) taken at any
// time after 'ready' shows the felt rather than a cleared buffer.
const renderer = new THREE.WebGLRenderer({ antialias: false, preserveDrawingBuffer: true });
renderer.setPixelRatio(1);   // 1 px lines stay 1 px; also what the harness measures
renderer.setSize(view.clientWidth, view.clientHeight);
renderer.outputColorSpace = THREE.SRGBColorSpace;  // COLOR_0 is linear; the display is sRGB
view.appendChild(renderer.domElement);

const scene = new THREE.Scene();
scene.background = new THREE.Color().setRGB(BACKGROUND[0] / 255, BACKGROUND[1] / 255, BACKGROUND[2] / 255, THREE.SRGBColorSpace);
const camera = new THREE.PerspectiveCamera(30, view.clientWidth / view.clientHeight, 0.001, 100);
camera.position.set(0, 0, 1);
const controls = new OrbitControls(camera, renderer.domElement);
controls.addEventListener('change', render);

const draco = new DRACOLoader();
draco.setDecoderPath('../node_modules/three/examples/jsm/libs/draco/');
const loader = new GLTFLoader();
loader.setDRACOLoader(draco);
loader.setMeshoptDecoder(MeshoptDecoder);

let current = null;   // the loaded glTF scene

// ?linear=1: blend in linear light, as felt's preview composites, through a half-float target and
// three.js's OutputPass. By default three.js blends transparent objects in the canvas's sRGB values,
// which darkens translucent layers over a dark background (README, "Shells").
const linear = new URLSearchParams(location.search).get('linear') === '1';
let composer = null, renderPass = null;
if (linear) {
  composer = new EffectComposer(renderer);
  renderPass = new RenderPass(scene, camera);
  composer.addPass(renderPass);
  composer.addPass(new OutputPass());
}
function draw(cam) {
  if (!composer) { renderer.render(scene, cam); return; }
  renderPass.camera = cam;
  composer.setSize(renderer.domElement.width, renderer.domElement.height);
  composer.render();
}
function render() { draw(camera); }

window.addEventListener('resize', () => {
  camera.aspect = view.clientWidth / view.clientHeight;
  camera.updateProjectionMatrix();
  renderer.setSize(view.clientWidth, view.clientHeight);
  render();
});

// Front view (+Z toward the viewer, +Y up), far enough back that the whole bounding box fits.
function frame(object) {
  const box = new THREE.Box3().setFromObject(object);
  if (box.isEmpty()) return;
  const size = box.getSize(new THREE.Vector3());
  const centre = box.getCenter(new THREE.Vector3());
  const tanHalf = Math.tan(THREE.MathUtils.degToRad(camera.fov / 2));
  const fitH = size.y / 2 / tanHalf;
  const fitW = size.x / 2 / (tanHalf * camera.aspect);
  const dist = 1.08 * Math.max(fitH, fitW, 1e-4) + size.z / 2;
  camera.position.set(centre.x, centre.y, centre.z + dist);
  camera.near = dist / 100;
  camera.far = dist * 100;
  camera.updateProjectionMatrix();
  controls.target.copy(centre);
  controls.update();
  render();
}

window.addEventListener('keydown', (e) => {
  if (e.key === 'f' && current) frame(current);
  if (e.key === 'h') { const p = document.getElementById('panel'); p.style.display = p.style.display === 'none' ? '' : 'none'; }
});

// What one drawable holds. Lines: segments are index pairs with two different vertices; the Draco form
// pads the index list with zero-length segments (a, a) to a multiple of 3, counted apart as padding.
function describe(obj, order) {
  const g = obj.geometry;
  const pos = g.getAttribute('position');
  const col = g.getAttribute('color');
  const idx = g.getIndex();
  const n = idx ? idx.count : pos.count;
  const a = idx ? idx.array : null;
  const at = (i) => (a ? a[i] : i);
  const d = {
    name: obj.name || (obj.parent && obj.parent.name) || '',
    type: obj.type,
    order,
    vertices: pos.count,
    indices: idx ? idx.count : 0,
    segments: 0, padding: 0, triangles: 0, degenerateTriangles: 0,
    colorItemSize: col ? col.itemSize : 0,
    colorNormalized: col ? col.normalized : false,
    colorArray: col ? col.array.constructor.name : '',
    minAlpha: null, maxAlpha: null,
    material: obj.material.type,
    opacity: obj.material.opacity,
    vertexColors: !!obj.material.vertexColors,
    transparent: !!obj.material.transparent,
    depthWrite: !!obj.material.depthWrite,
    doubleSided: obj.material.side === THREE.DoubleSide,
    renderOrder: obj.renderOrder,
    // Hashed shells (alphaMode MASK): alpha-tested, opaque. Lit ones (--material lit): their sheen.
    alphaTest: obj.material.alphaTest || 0,
    sheen: obj.material.sheen || 0,
    sheenRoughness: obj.material.sheenRoughness ?? null,
    sheenColor: obj.material.sheenColor ? obj.material.sheenColor.toArray() : null,
    sheenColorMap: !!obj.material.sheenColorMap,
    color: obj.material.color ? obj.material.color.toArray() : null,
    // Shells (--geometry shells): the layer group's texture.
    map: obj.material.map ? [obj.material.map.image.width, obj.material.map.image.height] : null,
    mapColorSpace: obj.material.map ? obj.material.map.colorSpace : '',
    // Lit shells' relief (normalTexture): its size and colour space (data, not sRGB).
    normalMap: obj.material.normalMap ? [obj.material.normalMap.image.width, obj.material.normalMap.image.height] : null,
    normalMapColorSpace: obj.material.normalMap ? obj.material.normalMap.colorSpace : '',
  };
  if (obj.isLineSegments) {
    for (let i = 0; i + 1 < n; i += 2) {
      if (at(i) === at(i + 1)) d.padding++; else d.segments++;
    }
  } else if (obj.isMesh) {
    for (let i = 0; i + 2 < n; i += 3) {
      const p = at(i), q = at(i + 1), r = at(i + 2);
      if (p === q || q === r || p === r) d.degenerateTriangles++; else d.triangles++;
    }
  }
  if (col && col.itemSize === 4) {
    let lo = Infinity, hi = -Infinity;
    for (let i = 0; i < col.count; i++) { const v = col.getW(i); if (v < lo) lo = v; if (v > hi) hi = v; }
    d.minAlpha = lo; d.maxAlpha = hi;
  }
  return d;
}

function formatBytes(b) {
  if (b < 1024) return b + ' B';
  if (b < 1048576) return (b / 1024).toFixed(1) + ' KiB';
  return (b / 1048576).toFixed(2) + ' MiB';
}

function row(k, v, num) {
  const tr = document.createElement('tr');
  const a = document.createElement('td'); a.textContent = k;
  const b = document.createElement('td'); b.textContent = v; if (num) b.className = 'num';
  tr.append(a, b);
  infoEl.append(tr);
}

function showError(msg) {
  statusEl.innerHTML = '';
  const e = document.createElement('div'); e.className = 'err'; e.textContent = msg;
  statusEl.append(e);
}

async function loadBuffer(buffer, name, basePath) {
  const t0 = performance.now();
  infoEl.innerHTML = ''; layersEl.innerHTML = '';
  statusEl.textContent = 'Loading ' + name + ' ...';
  window.feltViewer = { ready: false, error: null, background: BACKGROUND };
  try {
    const gltf = await loader.parseAsync(buffer, basePath);
    if (current) {
      scene.remove(current);
      current.traverse((o) => { if (o.geometry) o.geometry.dispose(); });
    }
    current = gltf.scene;
    scene.add(current);

    // A sculpture's core (its node is named 'core') is opaque triangles under the felt; every other
    // object is a felt layer.
    const inCore = (o) => { for (let p = o; p; p = p.parent) if (p.name === 'core') return true; return false; };
    const objects = [], coreObjects = [];
    let order = 0;
    current.traverse((o) => {
      if (!o.geometry) return;
      // Layers come bottom to top in the file (the painter's order from the front): draw them in that
      // order rather than by three.js's distance sort, which is ambiguous for coplanar layers.
      o.renderOrder = order++;
      (inCore(o) ? coreObjects : objects).push(o);
    });
    const stats = objects.map((o, i) => describe(o, i));
    // A felt layer past 2^17 vertices is several primitives (felt cuts it between fibres): its objects
    // share the layer's name ("layer 03 directed"; three.js writes layer_03_directed, adding _1, _2 ... to
    // the later ones), and the layer is one toggle. Shells and other objects are one each.
    const layerOf = (d, i) => { const m = /^layer[ _](\d+)/.exec(d.name || ''); return m ? 'layer ' + m[1] : 'object ' + i; };
    const groups = [];
    stats.forEach((d, i) => {
      const key = layerOf(d, i);
      let g = groups.find((x) => x.key === key);
      if (!g) groups.push(g = { key, name: d.name.replace(/_\d+$/, '').replace(/_/g, ' ') || key, members: [] });
      g.members.push(i);
    });
    const coreStats = coreObjects.map((o, i) => describe(o, i));
    const sum = (k) => stats.reduce((s, d) => s + d[k], 0);
    const coreSum = (k) => coreStats.reduce((s, d) => s + d[k], 0);
    const json = gltf.parser.json;
    frame(current);
    const ms = performance.now() - t0;

    window.feltViewer = {
      ready: true, error: null, background: BACKGROUND,
      file: name, bytes: buffer.byteLength,
      generator: (json.asset && json.asset.generator) || '',
      extensionsUsed: json.extensionsUsed || [], extensionsRequired: json.extensionsRequired || [],
      primitives: objects.length, layers: groups.length,
      vertices: sum('vertices'), indices: sum('indices'),
      segments: sum('segments'), padding: sum('padding'),
      triangles: sum('triangles'), degenerateTriangles: sum('degenerateTriangles'),
      objects: stats, loadMs: ms,
      core: { primitives: coreObjects.length, vertices: coreSum('vertices'), triangles: coreSum('triangles'), objects: coreStats },
      canvas: [renderer.domElement.width, renderer.domElement.height],
    };

    const v = window.feltViewer;
    statusEl.textContent = '';
    row('file', name);
    row('size', formatBytes(v.bytes), true);
    row('generator', v.generator);
    row('extensions', v.extensionsUsed.join(', ') || 'none');
    row('layers', String(v.layers), true);
    row('vertices', v.vertices.toLocaleString('en'), true);
    if (v.segments) row('segments', v.segments.toLocaleString('en'), true);
    if (v.triangles) row('triangles', v.triangles.toLocaleString('en'), true);
    row('load', ms.toFixed(0) + ' ms', true);
    // One toggle per layer, whatever its primitives: the node names say which layer is which (undirected,
    // directed, upright).
    groups.forEach((g) => {
      const label = document.createElement('label');
      const box = document.createElement('input'); box.type = 'checkbox'; box.checked = true;
      box.addEventListener('change', () => { for (const i of g.members) objects[i].visible = box.checked; render(); });
      const mesh = stats[g.members[0]].type === 'Mesh';
      const n = g.members.reduce((s, i) => s + (mesh ? stats[i].triangles : stats[i].segments), 0);
      const parts = g.members.length > 1 ? ', ' + g.members.length + ' primitives' : '';
      label.append(box, ' ' + g.name + ' (' + n.toLocaleString('en') + (mesh ? ' tris' : ' segs') + parts + ')');
      layersEl.append(label);
    });
  } catch (err) {
    const msg = String((err && err.message) || err);
    window.feltViewer = { ready: true, error: msg, background: BACKGROUND, file: name, bytes: buffer.byteLength,
                          vertices: 0, segments: 0, objects: [] };
    showError('Could not load ' + name + ': ' + msg);
  }
}

async function loadUrl(url) {
  const name = url.split('/').pop();
  try {
    const res = await fetch(url);
    if (!res.ok) throw new Error('HTTP ' + res.status + ' for ' + url);
    const buffer = await res.arrayBuffer();
    await loadBuffer(buffer, name, new URL(url, location.href).href.replace(/[^/]*$/, ''));
  } catch (err) {
    const msg = String((err && err.message) || err);
    window.feltViewer = { ready: true, error: msg, background: BACKGROUND, file: name, vertices: 0, segments: 0, objects: [] };
    showError(msg);
  }
}

async function loadFile(file) {
  await loadBuffer(await file.arrayBuffer(), file.name, '');
}

// Drop zone: the whole window.
window.addEventListener('dragover', (e) => { e.preventDefault(); document.body.classList.add('dragging'); });
window.addEventListener('dragleave', (e) => { if (e.target === document.documentElement || !e.relatedTarget) document.body.classList.remove('dragging'); });
window.addEventListener('drop', (e) => {
  e.preventDefault();
  document.body.classList.remove('dragging');
  const f = e.dataTransfer.files[0];
  if (f) loadFile(f);
});
document.getElementById('file').addEventListener('change', (e) => { if (e.target.files[0]) loadFile(e.target.files[0]); });

// For scripts: draws the loaded felt with an orthographic camera from azimuth az and elevation el
// (degrees, felt's --view: the object turned by az about +Y, then el about +X, seen down -Z), the box
// fitted to a width x height canvas as felt's preview fits it, with only the objects whose indices (in
// feltViewer.objects order) are in `only` visible (null: all). The canvas keeps the frame. box: the world
// box to fit, [[x, y, z], [x, y, z]] (felt's report's view_box: its preview's), else the scene's.
// reverse: the objects drawn in the opposite order (renderOrder top to bottom), to show that hashed
// shells (alphaMode MASK) need no order. light: { dir: [x, y, z] toward the light, ambient: [r, g, b],
// diffuse: [r, g, b] } lights the scene as felt's Eq. 5 (lit materials, --material lit): three.js's
// Lambert BRDF is albedo / pi, so intensities pi x ambient and pi x diffuse give c (A + D cos).
let lights = null;
window.feltRender = ({ az = 0, el = 0, width, height, only = null, box: given = null, reverse = false, light = null }) => {
  const objs = [];
  current.traverse((o) => { if (o.geometry) objs.push(o); });
  objs.forEach((o, i) => { o.visible = !only || only.includes(i); });
  const orders = objs.map((o) => o.renderOrder);
  if (reverse) objs.forEach((o, i) => { o.renderOrder = orders[objs.length - 1 - i]; });
  if (lights) { scene.remove(lights); lights = null; }
  if (light) {
    lights = new THREE.Group();
    const c = (v) => new THREE.Color().setRGB(v[0], v[1], v[2], THREE.LinearSRGBColorSpace);
    lights.add(new THREE.AmbientLight(c(light.ambient), Math.PI));
    const d = new THREE.DirectionalLight(c(light.diffuse), Math.PI);
    d.position.set(...light.dir).normalize();
    lights.add(d, d.target);
    scene.add(lights);
  }
  renderer.setSize(width, height, false);
  renderer.domElement.style.width = width + 'px';
  renderer.domElement.style.height = height + 'px';
  const box = given ? new THREE.Box3(new THREE.Vector3(...given[0]), new THREE.Vector3(...given[1])) : new THREE.Box3().setFromObject(current);
  const centre = box.getCenter(new THREE.Vector3());
  const q = new THREE.Quaternion().setFromEuler(new THREE.Euler(THREE.MathUtils.degToRad(-el), THREE.MathUtils.degToRad(-az), 0, 'YXZ'));
  const size = box.getSize(new THREE.Vector3()).length();
  const cam = new THREE.OrthographicCamera(-1, 1, 1, -1, 0.001 * size, 10 * size);
  cam.quaternion.copy(q);
  cam.position.copy(new THREE.Vector3(0, 0, 2 * size).applyQuaternion(q).add(centre));
  cam.updateMatrixWorld();
  let lox = Infinity, hix = -Infinity, loy = Infinity, hiy = -Infinity;
  for (let c = 0; c < 8; c++) {
    const p = new THREE.Vector3(c & 1 ? box.max.x : box.min.x, c & 2 ? box.max.y : box.min.y, c & 4 ? box.max.z : box.min.z);
    p.applyMatrix4(cam.matrixWorldInverse);
    lox = Math.min(lox, p.x); hix = Math.max(hix, p.x); loy = Math.min(loy, p.y); hiy = Math.max(hiy, p.y);
  }
  const k = Math.min(width / (hix - lox), height / (hiy - loy));
  const cx = (lox + hix) / 2, cy = (loy + hiy) / 2;
  cam.left = cx - width / (2 * k); cam.right = cx + width / (2 * k);
  cam.bottom = cy - height / (2 * k); cam.top = cy + height / (2 * k);
  cam.updateProjectionMatrix();
  draw(cam);
  objs.forEach((o, i) => { o.visible = true; o.renderOrder = orders[i]; });
  return { pixelsPerMetre: k };
};

const src = new URLSearchParams(location.search).get('src');
if (src) loadUrl(src);
else { render(); }

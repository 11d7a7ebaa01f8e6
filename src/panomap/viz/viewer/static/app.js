// panomap viewer: draws the scene description that panomap.viz.viewer.scene writes.
// Served: fetches /scene.json and /arrays/<name>, polls /status.json while mapping runs.
// Exported: reads the same description from the <script id="panomap-scene"> element.
"use strict";
const T = window.THREE;
const CAR = 1; // SemanticKITTI training id of 'car'
const DTYPES = { f4: Float32Array, u1: Uint8Array, u4: Uint32Array };
const embedded = document.getElementById("panomap-scene");

const S = {
  version: -1, manifest: null, arrays: {}, userMoved: false, loading: false,
  classOn: {}, base: "semantic", cars: "completed", colour: "classes",
  showTrajectory: true, showReplay: false, groups: [], carObjects: [], pinned: null,
};

const view = document.getElementById("view");
const renderer = new T.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
// The colours are the palette's bytes as they are: no sRGB transform, no lights.
renderer.outputColorSpace = T.LinearSRGBColorSpace;
renderer.setPixelRatio(1);
renderer.setClearColor(0xffffff, 1);
view.appendChild(renderer.domElement);
const scene = new T.Scene();
const camera = new T.PerspectiveCamera(50, 1, 0.1, 1e5);
camera.up.set(0, 0, 1);
const controls = new T.OrbitControls(camera, renderer.domElement);
controls.addEventListener("change", () => render());
// Until the user turns the view, each refresh frames the whole (growing) map.
controls.addEventListener("start", () => { S.userMoved = true; });
const root = new T.Group();
scene.add(root);

function render() {
  renderer.render(scene, camera);
}

function resize() {
  const w = view.clientWidth, h = view.clientHeight;
  renderer.setSize(w, h, false);
  renderer.domElement.style.width = w + "px";
  renderer.domElement.style.height = h + "px";
  camera.aspect = w / Math.max(h, 1);
  camera.updateProjectionMatrix();
  render();
}
window.addEventListener("resize", resize);

function decodeB64(b64, dtype) {
  const bin = atob(b64);
  const bytes = new Uint8Array(bin.length);
  for (let i = 0; i < bin.length; i++) bytes[i] = bin.charCodeAt(i);
  return new DTYPES[dtype](bytes.buffer);
}

async function loadScene() {
  if (embedded) {
    const doc = JSON.parse(embedded.textContent);
    const arrays = {};
    for (const [name, a] of Object.entries(doc.arrays)) arrays[name] = decodeB64(a.b64, a.dtype);
    return [doc, arrays];
  }
  const manifest = await (await fetch("scene.json", { cache: "no-store" })).json();
  const arrays = {};
  await Promise.all(Object.entries(manifest.arrays).map(async ([name, a]) => {
    const buf = await (await fetch("arrays/" + name, { cache: "no-store" })).arrayBuffer();
    arrays[name] = new DTYPES[a.dtype](buf);
  }));
  return [manifest, arrays];
}

// --- colours ---------------------------------------------------------------------------------
function classColours(cls, shade, palette) {
  const out = new Float32Array(cls.length * 3);
  for (let i = 0; i < cls.length; i++) {
    const c = palette[cls[i]], s = shade[i] / 65025; // /255 for the colour, /255 for the shade
    out[3 * i] = c[0] * s; out[3 * i + 1] = c[1] * s; out[3 * i + 2] = c[2] * s;
  }
  return out;
}

function rgbColours(rgb, shade) {
  const out = new Float32Array(rgb.length);
  for (let i = 0; i < shade.length; i++) {
    const s = shade[i] / 65025;
    out[3 * i] = rgb[3 * i] * s; out[3 * i + 1] = rgb[3 * i + 1] * s; out[3 * i + 2] = rgb[3 * i + 2] * s;
  }
  return out;
}

function errorColours(err, shade, bar) {
  const out = new Float32Array(err.length * 3), n = bar.lut.length - 1;
  for (let i = 0; i < err.length; i++) {
    const c = bar.lut[Math.round(Math.min(err[i] / bar.max_m, 1) * n)], s = shade[i] / 65025;
    out[3 * i] = c[0] * s; out[3 * i + 1] = c[1] * s; out[3 * i + 2] = c[2] * s;
  }
  return out;
}

function flatColours(n, rgb, shade) {
  const out = new Float32Array(n * 3);
  for (let i = 0; i < n; i++) {
    const s = shade ? shade[i] / 65025 : 1 / 255;
    out[3 * i] = rgb[0] * s; out[3 * i + 1] = rgb[1] * s; out[3 * i + 2] = rgb[2] * s;
  }
  return out;
}

// --- objects ---------------------------------------------------------------------------------
function meshLayer(layer, A, palette) {
  const p = layer.prefix, g = new T.BufferGeometry();
  g.setAttribute("position", new T.BufferAttribute(A[p + "_pos"], 3));
  const own = A[p + "_rgb"]; // a geometry-only map brings its own colours (by height)
  g.setAttribute("color", new T.BufferAttribute(own ? rgbColours(own, A[p + "_shade"])
    : classColours(A[p + "_cls"], A[p + "_shade"], palette), 3));
  g.setIndex(new T.BufferAttribute(A[p + "_index"], 1));
  const mats = layer.groups.map((gr, i) => {
    g.addGroup(gr.start, gr.count, i);
    return new T.MeshBasicMaterial({ vertexColors: true, side: T.DoubleSide });
  });
  const mesh = new T.Mesh(g, mats);
  mesh.userData = { layer, classes: layer.groups.map((gr) => gr.class) };
  return mesh;
}

function carObjects(cars, A) {
  return cars.map((car) => {
    const pos = A.cars_pos.subarray(3 * car.vstart, 3 * (car.vstart + car.vcount));
    const idx = Uint32Array.from(A.cars_index.subarray(car.istart, car.istart + car.icount),
      (k) => k - car.vstart);
    const g = new T.BufferGeometry();
    g.setAttribute("position", new T.BufferAttribute(pos, 3));
    g.setAttribute("color", new T.BufferAttribute(
      flatColours(car.vcount, car.colour, A.cars_shade.subarray(car.vstart, car.vstart + car.vcount)), 3));
    g.setIndex(new T.BufferAttribute(idx, 1));
    const completed = new T.Mesh(g, new T.MeshBasicMaterial({ vertexColors: true, side: T.DoubleSide }));
    const og = new T.BufferGeometry();
    og.setAttribute("position", new T.BufferAttribute(
      A.cars_obs.subarray(3 * car.ostart, 3 * (car.ostart + car.ocount)), 3));
    const observed = new T.Points(og, new T.PointsMaterial({
      color: new T.Color(car.colour[0] / 255, car.colour[1] / 255, car.colour[2] / 255),
      size: 4, sizeAttenuation: false }));
    completed.userData.car = observed.userData.car = car;
    return { car, completed, observed };
  });
}

function pointsObject(pos, colours, size) {
  const g = new T.BufferGeometry();
  g.setAttribute("position", new T.BufferAttribute(pos, 3));
  g.setAttribute("color", new T.BufferAttribute(colours, 3));
  return new T.Points(g, new T.PointsMaterial({ vertexColors: true, size, sizeAttenuation: false }));
}

function build(m, A) {
  for (const o of [...root.children]) {
    root.remove(o);
    o.traverse((x) => { if (x.geometry) x.geometry.dispose(); });
  }
  const palette = m.classes.map((c) => c.color);
  const objs = {};
  if (m.semantic) objs.semantic = meshLayer(m.semantic, A, palette);
  if (m.panoptic) objs.panoptic = meshLayer(m.panoptic, A, palette);
  S.carObjects = m.cars ? carObjects(m.cars, A) : [];
  for (const c of S.carObjects) { root.add(c.completed); root.add(c.observed); }
  if (m.trajectory && A.traj.length >= 6) {
    const g = new T.BufferGeometry();
    g.setAttribute("position", new T.BufferAttribute(A.traj, 3));
    objs.trajectory = new T.Group();
    objs.trajectory.add(new T.Line(g, new T.LineBasicMaterial({ color: 0x202020 })));
    objs.trajectory.add(pointsObject(A.keyframes, flatColours(A.keyframes.length / 3, [20, 20, 20]), 7));
  }
  if (m.replay) objs.replay = pointsObject(A.replay_pos, classColours(A.replay_cls,
    new Uint8Array(A.replay_cls.length).fill(255), palette), 2);
  for (const o of Object.values(objs)) root.add(o);
  S.objects = objs;
  S.semanticClassColours = objs.semantic && objs.semantic.geometry.getAttribute("color").array.slice();
  S.semanticMode = "classes";
}

// --- what is visible ---------------------------------------------------------------------------
function applyState() {
  // The error and confidence layers are measured on the semantic mesh, so they show that mesh
  // (without cars).
  const o = S.objects, pan = S.base === "panoptic" && o.panoptic && S.colour === "classes";
  if (o.semantic) {
    o.semantic.visible = !pan;
    const attr = o.semantic.geometry.getAttribute("color");
    const want = S.manifest[S.colour] ? S.colour : "classes";
    if (S.semanticMode !== want) {
      attr.array.set(want === "error"
        ? errorColours(S.arrays.semantic_err, S.arrays.semantic_shade, S.manifest.error)
        : want === "confidence"
          ? errorColours(S.arrays.semantic_conf, S.arrays.semantic_shade,
            { ...S.manifest.confidence, max_m: 1 })
          : S.semanticClassColours);
      S.semanticMode = want;
      attr.needsUpdate = true;
    }
  }
  if (o.panoptic) o.panoptic.visible = !!pan;
  for (const mesh of [o.semantic, o.panoptic]) {
    if (!mesh) continue;
    mesh.userData.classes.forEach((c, i) => { mesh.material[i].visible = S.classOn[c] !== false; });
  }
  const carsOn = S.classOn[CAR] !== false && !!pan;
  for (const c of S.carObjects) {
    c.completed.visible = carsOn && S.cars === "completed";
    c.observed.visible = carsOn && S.cars === "observed";
  }
  if (o.trajectory) o.trajectory.visible = S.showTrajectory;
  if (o.replay) o.replay.visible = S.showReplay;
  render();
}

function fitCamera(pos) {
  const box = new T.Box3();
  box.setFromArray(pos);
  const c = box.getCenter(new T.Vector3()), size = box.getSize(new T.Vector3());
  const r = Math.max(size.x, size.y, size.z, 1);
  camera.near = r / 2000; camera.far = r * 20; camera.updateProjectionMatrix();
  camera.position.set(c.x - 0.45 * r, c.y - 0.75 * r, c.z + 0.8 * r);
  controls.target.copy(c);
  controls.update();
}

// --- panel -------------------------------------------------------------------------------------
const el = (tag, attrs = {}, ...kids) => {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) {
    if (k.startsWith("on")) e.addEventListener(k.slice(2), v); else e.setAttribute(k, v);
  }
  for (const k of kids) e.append(k);
  return e;
};

function choice(type, name, value, label, checked, onchange, extra = {}) {
  const input = el("input", { type, name, id: `${name}-${value}`, value, ...extra,
    onchange: (ev) => onchange(ev.target) });
  input.checked = checked;
  return el("label", { for: input.id }, input, " " + label);
}

function buildPanel(m) {
  const panel = document.getElementById("panel");
  panel.replaceChildren(el("h1", {}, m.title));
  const status = el("div", { id: "status" }, m.live ? "live: waiting for the first mesh" : "");
  panel.append(status);
  const layers = el("section", {}, el("h2", {}, "Layers"));
  const setBase = (t) => { S.base = t.value; applyState(); };
  layers.append(choice("radio", "base", "semantic", "semantic mesh", S.base !== "panoptic", setBase));
  if (m.panoptic) {
    layers.append(choice("radio", "base", "panoptic", `panoptic (${m.cars.length} cars)`,
      S.base === "panoptic", setBase));
    const setCars = (t) => { S.cars = t.value; applyState(); };
    layers.append(el("div", { class: "indent" },
      choice("radio", "cars", "completed", "completed cars", S.cars === "completed", setCars),
      choice("radio", "cars", "observed", "observed points only", S.cars === "observed", setCars)));
  }
  if (m.error || m.confidence) {
    const setColour = (t) => { S.colour = t.value; applyState(); };
    layers.append(choice("radio", "colour", "classes", "colour by class", S.colour === "classes",
      setColour));
    if (m.error) {
      layers.append(choice("radio", "colour", "error", `error to the ${m.error.reference || "ground truth"}`,
        S.colour === "error", setColour));
      layers.append(colourBar(m.error));
    }
    if (m.confidence) {
      layers.append(choice("radio", "colour", "confidence", "confidence (observations near)",
        S.colour === "confidence", setColour));
      layers.append(confidenceBar(m.confidence));
    }
  }
  if (m.trajectory) layers.append(choice("checkbox", "show", "trajectory",
    `trajectory (${m.trajectory.keyframes} keyframes)`, S.showTrajectory,
    (t) => { S.showTrajectory = t.checked; applyState(); }));
  if (m.replay) layers.append(choice("checkbox", "show", "replay",
    `replay points (${m.replay.points.toLocaleString()} of ${m.replay.of.toLocaleString()})`,
    S.showReplay, (t) => { S.showReplay = t.checked; applyState(); }));
  panel.append(layers);
  panel.append(el("div", { id: "info" }, m.cars && m.cars.length ? "hover or click a car" : ""));
  const legend = el("section", { id: "legend" }, el("h2", {}, "Classes"));
  const counts = {};
  for (const layer of [m.semantic, m.panoptic]) {
    if (!layer) continue;
    for (const [c, n] of Object.entries(layer.face_counts)) counts[c] = Math.max(counts[c] || 0, n);
  }
  for (const c of m.classes) {
    if (!counts[c.id]) continue;
    const sw = el("span", { class: "swatch", style: `background: rgb(${c.color.join(",")})` });
    const row = choice("checkbox", "cls", String(c.id), c.name, S.classOn[c.id] !== false,
      (t) => { S.classOn[c.id] = t.checked; applyState(); });
    row.insertBefore(sw, row.childNodes[1]);
    legend.append(el("div", { class: "row" }, row, el("span", { class: "count" },
      counts[c.id].toLocaleString())));
  }
  panel.append(legend);
  if (m.loss) panel.append(el("section", {}, el("h2", {}, "Loss"), lossPlot(m.loss)));
}

function colourBar(bar) {
  const c = el("canvas", { id: "colourbar", width: 256, height: 14 });
  const g = c.getContext("2d");
  bar.lut.forEach((rgb, i) => { g.fillStyle = `rgb(${rgb.join(",")})`; g.fillRect(i, 0, 1, 14); });
  const ticks = el("div", { class: "ticks" }, el("span", {}, "0 m"),
    el("span", {}, `${(bar.max_m / 2).toFixed(2)} m`), el("span", {}, `≥ ${bar.max_m.toFixed(2)} m`));
  return el("div", { class: "bar" }, c, ticks,
    el("div", { class: "small" }, `median ${bar.median_m.toFixed(3)} m, 90 % below ${bar.p90_m.toFixed(3)} m`));
}

function confidenceBar(bar) {
  const c = el("canvas", { id: "confidencebar", width: 256, height: 14 });
  const g = c.getContext("2d");
  bar.lut.forEach((rgb, i) => { g.fillStyle = `rgb(${rgb.join(",")})`; g.fillRect(i, 0, 1, 14); });
  const ticks = el("div", { class: "ticks" }, el("span", {}, "0 (unsure)"), el("span", {}, "0.5"),
    el("span", {}, "1 (seen all over)"));
  return el("div", { class: "bar" }, c, ticks, el("div", { class: "small" },
    `median ${bar.median.toFixed(2)}, ${(100 * bar.share_below_half).toFixed(1)} % below 0.5`));
}

function lossPlot(loss) {
  const W = 268, H = 150, c = el("canvas", { id: "loss", width: W, height: H });
  const g = c.getContext("2d"), x = loss.iteration;
  const keys = Object.keys(loss).filter((k) => k !== "iteration");
  const colours = ["#000", "#d62728", "#1f77b4", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b"];
  const vals = keys.flatMap((k) => loss[k]).filter((v) => v > 0 && isFinite(v));
  if (!vals.length || x.length < 2) return c;
  const lo = Math.log10(Math.min(...vals)), hi = Math.log10(Math.max(...vals)) + 1e-9;
  const X = (v) => 30 + (W - 36) * (v - x[0]) / Math.max(x[x.length - 1] - x[0], 1);
  const Y = (v) => 6 + (H - 24) * (1 - (Math.log10(v) - lo) / (hi - lo));
  g.font = "10px sans-serif"; g.fillStyle = "#444";
  g.fillText(`1e${hi.toFixed(1)}`, 0, 12); g.fillText(`1e${lo.toFixed(1)}`, 0, H - 18);
  g.fillText(`iteration ${x[x.length - 1]}`, W - 90, 12);
  keys.forEach((k, j) => {
    g.strokeStyle = g.fillStyle = colours[j % colours.length];
    g.beginPath();
    loss[k].forEach((v, i) => { if (v > 0) (i ? g.lineTo : g.moveTo).call(g, X(x[i]), Y(v)); });
    g.stroke();
    g.fillText(k, 32 + 38 * j, H - 4 - 10);
  });
  return c;
}

// --- picking -----------------------------------------------------------------------------------
const ray = new T.Raycaster();
ray.params.Points.threshold = 0.3;
function pickCar(ev) {
  const r = renderer.domElement.getBoundingClientRect();
  const p = new T.Vector2(((ev.clientX - r.left) / r.width) * 2 - 1, -((ev.clientY - r.top) / r.height) * 2 + 1);
  ray.setFromCamera(p, camera);
  const targets = S.carObjects.flatMap((c) => [c.completed, c.observed]).filter((o) => o.visible);
  const hit = ray.intersectObjects(targets, false)[0];
  return hit ? hit.object.userData.car : null;
}
function showCar(car) {
  const info = document.getElementById("info");
  if (!info) return;
  info.textContent = car ? `car ${car.id}: ${car.points.toLocaleString()} points, fit error ` +
    (car.fit_loss === null ? "n/a" : car.fit_loss.toPrecision(3)) : (S.pinned ? "" : "hover or click a car");
  if (car) info.dataset.car = car.id; else delete info.dataset.car;
}
renderer.domElement.addEventListener("pointermove", (ev) => { if (!S.pinned) showCar(pickCar(ev)); });
renderer.domElement.addEventListener("click", (ev) => { S.pinned = pickCar(ev); showCar(S.pinned); });

// --- loading and the live refresh ----------------------------------------------------------------
async function refresh() {
  if (S.loading) return;
  S.loading = true;
  try {
    const [m, A] = await loadScene();
    S.manifest = m; S.arrays = A; S.version = m.version;
    build(m, A);
    buildPanel(m);
    if (!S.userMoved && m.semantic) fitCamera(A.semantic_pos);
    applyState();
    document.body.dataset.version = String(m.version);
    document.body.dataset.ready = m.semantic ? "scene" : "empty";
  } catch (err) {
    document.body.dataset.ready = "error";
    const status = document.getElementById("status") || document.getElementById("panel");
    status.textContent = "could not load the scene: " + err;
  } finally {
    S.loading = false;
  }
}

async function poll() {
  try {
    const st = await (await fetch("status.json", { cache: "no-store" })).json();
    if (st.version !== S.version) await refresh();
    const status = document.getElementById("status");
    if (status && st.message) status.textContent = st.message;
  } catch (err) { /* the server stopped: keep what is shown */ }
}

window.panomap = {
  state: S,
  // Where a car's centre lands on the canvas, in CSS pixels (for tests and scripts).
  carScreen(id) {
    const car = S.manifest.cars.find((c) => c.id === id);
    const v = new T.Vector3(...car.centre).project(camera);
    return [(v.x + 1) / 2 * view.clientWidth, (1 - v.y) / 2 * view.clientHeight];
  },
};

resize();
refresh().then(() => { if (!embedded && S.manifest && S.manifest.live) setInterval(poll, 1500); });

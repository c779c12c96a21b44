// fringe studio page: plain JavaScript, no libraries. Binary messages from the server are
// `u32 LE header length | JSON header | payload` (see the crate's `wire` module).
"use strict";

const $ = (id) => document.getElementById(id);
const studio = (window.studio = {
  ws: null, state: null, frames: 0, fpsShown: 0, scan: null, panels: [], cloudPoints: 0,
  cloudDrawn: 0, wrappedVersion: 0, wrappedHash: 0, lastScanMs: null, errors: [],
  window: null, roi: null, ftpBusy: false, ftpPending: null, spectrumSize: null,
  scanStart: 0, patternCache: {}, liveOn: false,
});

// ---- connection -------------------------------------------------------------------------
function send(obj) {
  if (studio.ws && studio.ws.readyState === 1) studio.ws.send(JSON.stringify(obj));
}

function connect() {
  const ws = new WebSocket(`ws://${location.host}/ws`);
  ws.binaryType = "arraybuffer";
  ws.onopen = () => { send({ type: "hello" }); send({ type: "history" }); };
  ws.onclose = () => { $("source").textContent = "disconnected — reload the page"; };
  ws.onmessage = (ev) => {
    if (typeof ev.data === "string") onText(JSON.parse(ev.data));
    else onBinary(ev.data);
  };
  studio.ws = ws;
}

function onText(m) {
  switch (m.type) {
    case "state": onState(m); break;
    case "error": showError(m.message); break;
    case "progress": onProgress(m); break;
    case "scan_done": onScanDone(m); break;
    case "history": onHistory(m.scans); break;
  }
}

function onBinary(buf) {
  const n = new DataView(buf).getUint32(0, true);
  const header = JSON.parse(new TextDecoder().decode(new Uint8Array(buf, 4, n)));
  const payload = buf.slice(4 + n);
  switch (header.kind) {
    case "frame": onFrame(header, new Uint8Array(payload)); break;
    case "capture": onCapture(header, new Uint8Array(payload)); break;
    case "pattern": onPattern(header, new Uint8Array(payload)); break;
    case "spectrum": onSpectrum(header.header, new Uint8Array(payload)); break;
    case "wrapped": onWrapped(header.header, new Uint8Array(payload)); break;
    case "map": onMap(header, new Float32Array(payload)); break;
    case "cloud": onCloud(header, new Float32Array(payload)); break;
  }
}

function showError(text, warn) {
  const d = document.createElement("div");
  d.textContent = text;
  if (warn) d.className = "warn";
  $("errors").appendChild(d);
  studio.errors.push(text);
  setTimeout(() => d.remove(), 12000);
  console.warn("studio:", text);
  $("scan-btn").disabled = false;
  if (studio.ftpBusy && !warn) ftpDone();
}

function onState(m) {
  studio.state = m;
  const s = m.source;
  $("source").textContent = `${s.kind} ${s.width}×${s.height}, ${s.patterns} patterns (f = ${s.frequencies.join("/")}, ${s.steps} step${s.steps > 1 ? "s" : ""})`;
  $("scans-dir").textContent = m.scans;
  for (const id of ["exposure", "gain"]) $(id).disabled = !s.adjustable;
  $("exposure").value = m.camera.exposure_ms; $("gain").value = m.camera.gain_db;
  $("exposure-v").textContent = `${m.camera.exposure_ms} ms`; $("gain-v").textContent = `${m.camera.gain_db} dB`;
  if (m.sim) {
    $("steps").value = Math.max(3, m.sim.steps); $("freqs").value = m.sim.frequencies.join(",");
    $("t-scene").value = m.sim.scene;
  }
  studio.patternCache = {};
  studio.window = null;
  if (currentMethod().method === "ftp" || $("tab-method").classList.contains("on")) requestFtp(true);
}

// ---- tabs -------------------------------------------------------------------------------
for (const b of document.querySelectorAll("#tabs button")) {
  b.onclick = () => {
    for (const o of document.querySelectorAll("#tabs button")) o.classList.toggle("on", o === b);
    for (const t of document.querySelectorAll(".tab")) t.classList.toggle("on", t.id === `tab-${b.dataset.tab}`);
    if (b.dataset.tab === "method") requestFtp(true);
    if (b.dataset.tab === "scans") send({ type: "history" });
    if (b.dataset.tab === "teach") teachShow(teach.index);
    if (b.dataset.tab === "results") drawCloud();
  };
}

// ---- images -----------------------------------------------------------------------------
// Colour maps as piecewise-linear tables (0..1 -> rgb).
const VIRIDIS = [[68, 1, 84], [59, 82, 139], [33, 145, 140], [94, 201, 98], [253, 231, 37]];
const TURBO = [[48, 18, 59], [70, 134, 251], [27, 229, 181], [164, 252, 60], [251, 185, 56], [209, 58, 4], [122, 4, 3]];
const CYCLIC = [[40, 40, 200], [220, 220, 240], [200, 40, 40], [30, 30, 30], [40, 40, 200]];
function cmap(table, t) {
  t = Math.min(1, Math.max(0, t)) * (table.length - 1);
  const i = Math.min(table.length - 2, Math.floor(t)), f = t - i, a = table[i], b = table[i + 1];
  return [a[0] + (b[0] - a[0]) * f, a[1] + (b[1] - a[1]) * f, a[2] + (b[2] - a[2]) * f];
}

// An offscreen canvas holding `w×h` pixels made by `px(i) -> [r,g,b,a]`.
function offscreen(w, h, px) {
  const c = document.createElement("canvas");
  c.width = w; c.height = h;
  const ctx = c.getContext("2d");
  const img = ctx.createImageData(w, h);
  const d = img.data;
  for (let i = 0; i < w * h; i++) {
    const v = px(i);
    d[4 * i] = v[0]; d[4 * i + 1] = v[1]; d[4 * i + 2] = v[2]; d[4 * i + 3] = 255;
  }
  ctx.putImageData(img, 0, 0);
  return c;
}

function greyCanvas(w, h, pixels) {
  const c = document.createElement("canvas");
  c.width = w; c.height = h;
  const ctx = c.getContext("2d");
  const img = ctx.createImageData(w, h);
  const d32 = new Uint32Array(img.data.buffer);
  for (let i = 0; i < w * h; i++) { const v = pixels[i]; d32[i] = 0xff000000 | (v << 16) | (v << 8) | v; }
  ctx.putImageData(img, 0, 0);
  return c;
}

function blit(canvas, src) {
  const ctx = canvas.getContext("2d");
  const s = Math.min(canvas.width / src.width, canvas.height / src.height);
  ctx.fillStyle = "#000"; ctx.fillRect(0, 0, canvas.width, canvas.height);
  ctx.imageSmoothingEnabled = true;
  ctx.drawImage(src, 0, 0, src.width * s, src.height * s);
  return s;
}

// ---- live view --------------------------------------------------------------------------
let liveFrame = null, fpsCount = 0, fpsT0 = performance.now();
function onFrame(h, px) {
  liveFrame = { h, px };
  studio.frames++; fpsCount++;
  if (!studio.patternCache[h.pattern]) { studio.patternCache[h.pattern] = "pending"; send({ type: "pattern", index: h.pattern }); }
}
function liveLoop(now) {
  if (liveFrame) {
    const { h, px } = liveFrame;
    liveFrame = null;
    blit($("live"), greyCanvas(h.width, h.height, px));
    drawHistogram(h.histogram, h.saturated);
    const p = studio.patternCache[h.pattern];
    if (p && p !== "pending") blit($("pattern"), p);
    $("pattern-index").textContent = `#${h.pattern}`;
  }
  if (now - fpsT0 > 1000) {
    studio.fpsShown = (fpsCount * 1000) / (now - fpsT0);
    $("live-fps").textContent = studio.liveOn ? `${studio.fpsShown.toFixed(1)} fps` : "";
    fpsCount = 0; fpsT0 = now;
  }
  requestAnimationFrame(liveLoop);
}
requestAnimationFrame(liveLoop);

function drawHistogram(hist, sat) {
  const c = $("histogram"), ctx = c.getContext("2d");
  ctx.fillStyle = "#000"; ctx.fillRect(0, 0, c.width, c.height);
  const max = Math.max(1, ...hist.slice(1, 255));
  for (let i = 0; i < 256; i++) {
    const v = Math.min(1, hist[i] / max);
    ctx.fillStyle = i >= 255 ? "#ff6b6b" : "#8fb8ff";
    ctx.fillRect(i, c.height - v * c.height, 1, v * c.height);
  }
  const pct = 100 * sat;
  $("saturation").textContent = pct > 0.1 ? `⚠ ${pct.toFixed(2)}% saturated: lower the exposure or gain` : `${pct.toFixed(2)}% saturated`;
  $("saturation").style.color = pct > 0.1 ? "var(--err)" : "";
}

function onPattern(h, px) { studio.patternCache[h.pattern] = greyCanvas(h.width, h.height, px); teach.pattern = studio.patternCache[h.pattern]; if (teach.wait === "pattern") teachDraw(teach.pattern); }
function onCapture(h, px) { teach.capture = greyCanvas(h.width, h.height, px); if (teach.wait === "capture") teachDraw(teach.capture); }

$("live-toggle").onclick = () => {
  studio.liveOn = !studio.liveOn;
  send({ type: "live", on: studio.liveOn, fps: 30 });
  $("live-toggle").textContent = studio.liveOn ? "Stop live view" : "Start live view";
};
let cameraTimer = null;
for (const id of ["exposure", "gain"]) {
  $(id).oninput = () => {
    $("exposure-v").textContent = `${$("exposure").value} ms`; $("gain-v").textContent = `${$("gain").value} dB`;
    clearTimeout(cameraTimer);
    cameraTimer = setTimeout(() => send({ type: "camera", exposure_ms: +$("exposure").value, gain_db: +$("gain").value }), 250);
  };
}

// ---- method panel: spectrum, window, wrapped phase -------------------------------------
function currentMethod() {
  const m = document.querySelector("input[name=method]:checked").value;
  if (m === "ftp") return { method: "ftp", window: studio.windowManual ? studio.window : null };
  return { method: "phase-shift", unwrap: $("unwrap").value };
}
for (const r of document.querySelectorAll("input[name=method]")) r.onchange = () => { studio.windowManual = false; requestFtp(true); };

function requestFtp(spectrum) {
  const req = { type: "ftp", frame: 0, spectrum: !!spectrum, window: studio.windowManual ? studio.window : null, roi: studio.roi };
  if (studio.ftpBusy) { studio.ftpPending = req; return; }
  studio.ftpBusy = true;
  send(req);
}
function ftpDone() {
  studio.ftpBusy = false;
  if (studio.ftpPending) { const r = studio.ftpPending; studio.ftpPending = null; studio.ftpBusy = true; send(r); }
}

let spectrumImg = null;
function onSpectrum(h, px) {
  studio.spectrumSize = [h.width, h.height];
  spectrumImg = greyCanvas(h.width, h.height, px);
  teach.spectrum = spectrumImg;
  drawSpectrum();
}
function onWrapped(h, px) {
  studio.window = { shape: h.window.shape, center: h.window.center, radius: h.window.radius };
  if (!studio.windowManual) teach.autoRadius = h.window.radius.slice();
  let hash = 0;
  for (let i = 0; i < px.length; i += 97) hash = (hash * 31 + px[i]) >>> 0;
  studio.wrappedHash = hash; studio.wrappedVersion++;
  const img = offscreen(h.width, h.height, (i) => (px[i] === 0 ? [0, 0, 0] : cmap(CYCLIC, (px[i] - 1) / 254)));
  studio.wrappedImg = img; studio.wrappedSize = [h.width, h.height];
  teach.wrapped = img;
  drawWrapped();
  drawSpectrum();
  const w = h.window;
  $("window-info").textContent = `window ${w.shape} centre (${num(w.center[0], 1)}, ${num(w.center[1], 1)}) radius (${num(w.radius[0], 1)}, ${num(w.radius[1], 1)}) bins; carrier ${num(h.carrier[0], 4)} cycles/px; lobe/median ${num(h.peak_ratio, 0)}`;
  $("wrapped-info").textContent = `frame #${h.frame}${studio.roi ? `, ROI ${studio.roi.join(",")}` : ""}`;
  for (const w2 of h.warnings) showError(w2, true);
  if (teach.wait === "spectrum") teachDraw(teach.spectrum, true);
  ftpDone();
}

function spectrumScale() {
  const c = $("spectrum"), [w, h] = studio.spectrumSize || [c.width, c.height];
  return Math.min(c.width / w, c.height / h);
}
// Window centre/radius <-> canvas coordinates (DC at the image centre).
function windowCanvas() {
  const s = spectrumScale(), [w, h] = studio.spectrumSize, win = studio.window;
  return { x: (w / 2 + win.center[0]) * s, y: (h / 2 + win.center[1]) * s, rx: win.radius[0] * s, ry: win.radius[1] * s, s };
}
function drawSpectrum() {
  if (!spectrumImg) return;
  const c = $("spectrum"), ctx = c.getContext("2d");
  blit(c, spectrumImg);
  if (!studio.window || !studio.spectrumSize) return;
  const g = windowCanvas();
  for (const sign of [1, -1]) {
    ctx.beginPath();
    const [w, h] = studio.spectrumSize;
    const cx = sign > 0 ? g.x : (w / 2 - studio.window.center[0]) * g.s, cy = sign > 0 ? g.y : (h / 2 - studio.window.center[1]) * g.s;
    ctx.ellipse(cx, cy, Math.max(1, g.rx), Math.max(1, g.ry), 0, 0, 2 * Math.PI);
    ctx.strokeStyle = sign > 0 ? "#4fa3ff" : "rgba(79,163,255,0.35)"; ctx.lineWidth = 2; ctx.stroke();
  }
}
function drawWrapped() {
  if (!studio.wrappedImg) return;
  const c = $("wrapped"), s = blit(c, studio.wrappedImg), ctx = c.getContext("2d");
  const r = dragRoi || studio.roi;
  if (r) { ctx.strokeStyle = "#ffb347"; ctx.lineWidth = 2; ctx.strokeRect(r[0] * s, r[1] * s, (r[2] - r[0]) * s, (r[3] - r[1]) * s); }
}

// Drag the window (inside: move; near the edge: resize).
let drag = null;
$("spectrum").addEventListener("pointerdown", (e) => {
  if (!studio.window || !studio.spectrumSize) return;
  const g = windowCanvas(), p = canvasPoint(e, $("spectrum"));
  const rho = Math.hypot((p.x - g.x) / Math.max(g.rx, 1), (p.y - g.y) / Math.max(g.ry, 1));
  if (rho > 1.25) return;
  drag = { mode: rho > 0.75 ? "resize" : "move", p0: p, win: JSON.parse(JSON.stringify(studio.window)), s: g.s };
  $("spectrum").setPointerCapture(e.pointerId);
});
$("spectrum").addEventListener("pointermove", (e) => {
  if (!drag) return;
  const p = canvasPoint(e, $("spectrum")), dx = (p.x - drag.p0.x) / drag.s, dy = (p.y - drag.p0.y) / drag.s;
  const w = JSON.parse(JSON.stringify(drag.win));
  const [W, H] = studio.spectrumSize;
  if (drag.mode === "move") {
    // The +1 order lives in the half plane u > 0 (its mirror image is drawn faintly).
    w.center = [clamp(w.center[0] + dx, 1, W / 2), clamp(w.center[1] + dy, 1 - H / 2, H / 2 - 1)];
  } else {
    w.radius = [clamp(Math.abs(w.radius[0] + Math.sign(drag.p0.x / drag.s - W / 2 - w.center[0] || 1) * dx), 1, W / 2), clamp(Math.abs(w.radius[1] + Math.sign(drag.p0.y / drag.s - H / 2 - w.center[1] || 1) * dy), 1, H / 2)];
  }
  w.shape = $("ftp-shape").value;
  studio.window = w; studio.windowManual = true;
  drawSpectrum();
  requestFtp(false);
});
$("spectrum").addEventListener("pointerup", () => { drag = null; });
$("ftp-shape").onchange = () => { if (studio.window) { studio.window.shape = $("ftp-shape").value; studio.windowManual = true; requestFtp(false); } };
$("ftp-auto").onclick = () => { studio.windowManual = false; requestFtp(false); };
// A number for display (the server sends NaN as null).
function num(v, digits) { return typeof v === "number" && Number.isFinite(v) ? v.toFixed(digits) : "—"; }
function clamp(v, a, b) { return Math.min(b, Math.max(a, v)); }
function canvasPoint(e, c) {
  const r = c.getBoundingClientRect();
  return { x: ((e.clientX - r.left) * c.width) / r.width, y: ((e.clientY - r.top) * c.height) / r.height };
}

// Region of interest by drag on the wrapped phase.
let roiStart = null, dragRoi = null;
$("wrapped").addEventListener("pointerdown", (e) => {
  if (!studio.wrappedSize) return;
  roiStart = canvasPoint(e, $("wrapped")); $("wrapped").setPointerCapture(e.pointerId);
});
$("wrapped").addEventListener("pointermove", (e) => {
  if (!roiStart) return;
  const p = canvasPoint(e, $("wrapped")), s = Math.min($("wrapped").width / studio.wrappedSize[0], $("wrapped").height / studio.wrappedSize[1]);
  const [W, H] = studio.wrappedSize;
  dragRoi = [clamp(Math.round(Math.min(roiStart.x, p.x) / s), 0, W), clamp(Math.round(Math.min(roiStart.y, p.y) / s), 0, H),
    clamp(Math.round(Math.max(roiStart.x, p.x) / s), 0, W), clamp(Math.round(Math.max(roiStart.y, p.y) / s), 0, H)];
  drawWrapped();
});
$("wrapped").addEventListener("pointerup", () => {
  if (dragRoi && dragRoi[2] - dragRoi[0] >= 16 && dragRoi[3] - dragRoi[1] >= 16) { studio.roi = dragRoi; requestFtp(true); }
  roiStart = null; dragRoi = null; drawWrapped();
});
$("wrapped").addEventListener("dblclick", () => { studio.roi = null; requestFtp(true); });

$("apply-method").onclick = () => {
  if (!studio.state || !studio.state.sim) return showError("the method's patterns can only be changed on the simulated rig");
  const p = Object.assign({}, studio.state.sim);
  if (currentMethod().method === "ftp") { p.steps = 1; p.frequencies = [+$("ftp-freq").value]; }
  else {
    p.steps = +$("steps").value;
    p.frequencies = $("freqs").value.split(",").map((s) => parseInt(s.trim(), 10)).filter((v) => !Number.isNaN(v));
  }
  send({ type: "sim", params: p });
};

// ---- scan -------------------------------------------------------------------------------
$("scan-btn").onclick = () => startScan();
function startScan() {
  $("scan-btn").disabled = true;
  studio.scanStart = performance.now();
  studio.lastScanMs = null;
  send({ type: "scan", method: currentMethod() });
}
function onProgress(m) {
  $("progress").classList.add("on");
  $("progress-stage").textContent = `${m.stage} ${m.done}/${m.total}`;
  $("progress-bar").max = Math.max(1, m.total); $("progress-bar").value = m.done;
}
function onScanDone(m) {
  $("progress").classList.remove("on");
  $("scan-btn").disabled = false;
  selectScan(m.scan, m.panels, m.summary);
  const t = m.summary.truth;
  $("summary").textContent = `${m.scan}: ${m.summary.width}×${m.summary.height} ${m.summary.method} (${m.summary.unwrap} unwrapping), ${(100 * m.summary.valid_fraction).toFixed(1)}% valid, ${m.summary.points} points, ${m.seconds.toFixed(2)} s on the server` +
    (t ? `\ntruth: RMS phase error ${num(t.rms_phase_error_rad, 4)} rad${t.rms_depth_error_mm != null ? `, RMS depth error ${num(t.rms_depth_error_mm, 4)} mm` : ""}, wrong orders ${num(100 * t.wrong_order_fraction, 4)}%` : "") +
    m.summary.warnings.map((w) => `\nwarning: ${w}`).join("");
  if (studio.teachScan) { studio.teachScan = false; teachShow(teach.index); }
  else document.querySelector("#tabs button[data-tab=results]").click();
}
function selectScan(name, panels) {
  studio.scan = name; studio.panels = panels || [];
  const sel = $("map-select");
  sel.innerHTML = "";
  studio.panels.forEach((p, i) => { const o = document.createElement("option"); o.value = i; o.textContent = `${p.title}${p.equation ? ` (${p.equation})` : ""}`; sel.appendChild(o); });
  const hi = studio.panels.findIndex((p) => p.kind === "height");
  sel.value = hi >= 0 ? hi : 0;
  requestMap();
  const dl = $("downloads");
  dl.innerHTML = "Download: ";
  for (const f of ["reconstruction/points.ply", "reconstruction/phase.npy", "reconstruction/depth.npy", "reconstruction/modulation.npy", "reconstruction/phase.png", "reconstruction/modulation.png", "reconstruction/mask.png", "reconstruction/reconstruction.json"]) {
    const a = document.createElement("a");
    a.href = `/files/${name}/${f}`; a.textContent = f.split("/").pop(); a.download = `${name}-${f.split("/").pop()}`;
    if (f.endsWith(".ply")) a.id = "download-ply";
    dl.appendChild(a); dl.appendChild(document.createTextNode(" "));
  }
  const png = document.createElement("a");
  png.href = "#"; png.textContent = "map as PNG"; png.onclick = (e) => { e.preventDefault(); $("map").toBlob((b) => { const u = URL.createObjectURL(b); const a = document.createElement("a"); a.href = u; a.download = `${name}-map.png`; a.click(); }); };
  dl.appendChild(png);
}
$("map-select").onchange = () => requestMap();
function requestMap() {
  const p = studio.panels[+$("map-select").value];
  if (p && studio.scan) send({ type: "map", scan: studio.scan, file: p.file });
}

// ---- maps with a colour bar -------------------------------------------------------------
function percentile(sorted, q) { return sorted.length ? sorted[Math.min(sorted.length - 1, Math.floor(q * (sorted.length - 1)))] : 0; }
function mapImage(h, v) {
  const vals = Array.from(v).filter((x) => Number.isFinite(x)).sort((a, b) => a - b);
  const kind = (studio.panels.find((p) => p.file === h.file) || {}).kind || "";
  let lo = percentile(vals, 0.01), hi = percentile(vals, 0.99);
  if (kind === "wrapped_phase" || kind === "beat_phase") { lo = vals[0]; hi = vals[vals.length - 1]; }
  const table = kind.includes("phase") && !kind.includes("unwrapped") ? CYCLIC : kind === "height" ? TURBO : VIRIDIS;
  const span = hi > lo ? hi - lo : 1;
  const img = offscreen(h.width, h.height, (i) => (Number.isFinite(v[i]) ? cmap(table, (v[i] - lo) / span) : [0, 0, 0]));
  return { img, lo, hi, table, kind };
}
function onMap(h, v) {
  const m = mapImage(h, v);
  if (teach.wait === "map:" + h.file) { teachDraw(m.img); return; }
  blit($("map"), m.img);
  const c = $("colourbar"), ctx = c.getContext("2d");
  ctx.fillStyle = "#1e232a"; ctx.fillRect(0, 0, c.width, c.height);
  for (let x = 0; x < c.width - 120; x++) { const [r, g, b] = cmap(m.table, x / (c.width - 121)); ctx.fillStyle = `rgb(${r},${g},${b})`; ctx.fillRect(60 + x, 4, 1, 18); }
  ctx.fillStyle = "#e6e6e6"; ctx.font = "12px sans-serif";
  ctx.fillText(num(m.lo, 3), 4, 36); ctx.fillText(num(m.hi, 3), c.width - 60, 36); ctx.fillText(h.units || "", c.width / 2 - 10, 36);
  $("map-info").textContent = `${h.file}: ${h.width}×${h.height} shown, range ${num(m.lo, 4)} … ${num(m.hi, 4)} ${h.units || ""}`;
}

// ---- 3-D point cloud (WebGL) ------------------------------------------------------------
const gl = $("cloud").getContext("webgl", { preserveDrawingBuffer: true, antialias: false });
const view = { yaw: 0, pitch: 0, dist: 1, pan: [0, 0], centre: [0, 0, 0], size: 1 };
let glProg = null, glBuf = null, glCount = 0, cloudRange = { z: [0, 1], q: [0, 1] };
function glSetup() {
  if (!gl) { showError("WebGL is not available in this browser: the 3-D view is off"); return; }
  const vs = `attribute vec3 p; attribute float h; attribute float q; uniform mat4 m; uniform vec2 zr; uniform vec2 qr; uniform float byq; varying float t;
    void main(){ gl_Position = m * vec4(p, 1.0); gl_PointSize = 2.0; float th=(zr.y-p.z)/(zr.y-zr.x); float tq=(q-qr.x)/(qr.y-qr.x); t = clamp(mix(th, tq, byq), 0.0, 1.0); }`;
  const fs = `precision mediump float; varying float t;
    void main(){ vec3 a=vec3(0.19,0.07,0.23), b=vec3(0.27,0.53,0.98), c=vec3(0.11,0.9,0.71), d=vec3(0.64,0.99,0.24), e=vec3(0.98,0.73,0.22), f=vec3(0.82,0.23,0.02);
      vec3 col = t<0.2?mix(a,b,t/0.2):t<0.4?mix(b,c,(t-0.2)/0.2):t<0.6?mix(c,d,(t-0.4)/0.2):t<0.8?mix(d,e,(t-0.6)/0.2):mix(e,f,(t-0.8)/0.2); gl_FragColor=vec4(col,1.0);}`;
  const sh = (type, src) => { const s = gl.createShader(type); gl.shaderSource(s, src); gl.compileShader(s); return s; };
  glProg = gl.createProgram();
  gl.attachShader(glProg, sh(gl.VERTEX_SHADER, vs)); gl.attachShader(glProg, sh(gl.FRAGMENT_SHADER, fs));
  gl.linkProgram(glProg);
  glBuf = gl.createBuffer();
}
function onCloud(h, pts) {
  if (!gl) return;
  if (!glProg) glSetup();
  const n = h.points;
  const zs = [], qs = [];
  let cx = 0, cy = 0, cz = 0;
  for (let i = 0; i < n; i++) { cx += pts[4 * i]; cy += pts[4 * i + 1]; cz += pts[4 * i + 2]; if (i % 17 === 0) { zs.push(pts[4 * i + 2]); qs.push(pts[4 * i + 3]); } }
  zs.sort((a, b) => a - b); qs.sort((a, b) => a - b);
  view.centre = [cx / n, cy / n, cz / n];
  let ext = 1;
  for (let i = 0; i < n; i += 37) ext = Math.max(ext, Math.abs(pts[4 * i] - view.centre[0]), Math.abs(pts[4 * i + 1] - view.centre[1]));
  view.size = ext; view.dist = 2.6 * ext; view.yaw = 0; view.pitch = 0; view.pan = [0, 0];
  cloudRange = { z: [percentile(zs, 0.01), percentile(zs, 0.99)], q: [percentile(qs, 0.01), percentile(qs, 0.99)] };
  gl.bindBuffer(gl.ARRAY_BUFFER, glBuf);
  gl.bufferData(gl.ARRAY_BUFFER, pts, gl.STATIC_DRAW);
  glCount = n; studio.cloudPoints = n;
  $("cloud-info").textContent = `${n.toLocaleString()} points shown (${h.scan})`;
  drawCloud();
  if (studio.scanStart) { studio.lastScanMs = performance.now() - studio.scanStart; studio.scanStart = 0; $("cloud-info").textContent += `, scan → view ${(studio.lastScanMs / 1000).toFixed(2)} s`; }
}
function matMul(a, b) { const r = new Float32Array(16); for (let i = 0; i < 4; i++) for (let j = 0; j < 4; j++) { let s = 0; for (let k = 0; k < 4; k++) s += a[k * 4 + j] * b[i * 4 + k]; r[i * 4 + j] = s; } return r; }
function viewMatrix() {
  const c = $("cloud"), aspect = c.width / c.height, f = 1 / Math.tan(0.35), near = view.dist / 50, far = view.dist * 10;
  const P = new Float32Array([f / aspect, 0, 0, 0, 0, f, 0, 0, 0, 0, (far + near) / (near - far), -1, 0, 0, (2 * far * near) / (near - far), 0]);
  // Camera frame of the scanner: x right, y down, z away. Show y up, looking along +z.
  const cy = Math.cos(view.yaw), sy = Math.sin(view.yaw), cp = Math.cos(view.pitch), sp = Math.sin(view.pitch);
  const R = new Float32Array([cy, sp * sy, cp * sy, 0, 0, -cp, sp, 0, sy, -sp * cy, -cp * cy, 0, 0, 0, 0, 1]);
  const T = new Float32Array([1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, -view.centre[0], -view.centre[1], -view.centre[2], 1]);
  const V = new Float32Array([1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, view.pan[0], view.pan[1], -view.dist, 1]);
  return matMul(P, matMul(V, matMul(R, T)));
}
function drawCloud() {
  if (!gl || !glProg) return;
  const c = $("cloud");
  gl.viewport(0, 0, c.width, c.height);
  gl.clearColor(0.06, 0.07, 0.09, 1); gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
  gl.enable(gl.DEPTH_TEST);
  if (!glCount) return;
  gl.useProgram(glProg);
  gl.bindBuffer(gl.ARRAY_BUFFER, glBuf);
  const loc = (n) => gl.getAttribLocation(glProg, n);
  gl.enableVertexAttribArray(loc("p")); gl.vertexAttribPointer(loc("p"), 3, gl.FLOAT, false, 16, 0);
  gl.enableVertexAttribArray(loc("q")); gl.vertexAttribPointer(loc("q"), 1, gl.FLOAT, false, 16, 12);
  gl.uniformMatrix4fv(gl.getUniformLocation(glProg, "m"), false, viewMatrix());
  gl.uniform2f(gl.getUniformLocation(glProg, "zr"), cloudRange.z[0], cloudRange.z[1] + 1e-6);
  gl.uniform2f(gl.getUniformLocation(glProg, "qr"), cloudRange.q[0], cloudRange.q[1] + 1e-6);
  gl.uniform1f(gl.getUniformLocation(glProg, "byq"), $("cloud-colour").value === "quality" ? 1 : 0);
  gl.drawArrays(gl.POINTS, 0, glCount);
  studio.cloudDrawn++;
}
// Pixels of the 3-D view that are not background (for checks and the status line).
studio.cloudLitPixels = () => {
  if (!gl) return 0;
  const c = $("cloud"), px = new Uint8Array(c.width * c.height * 4);
  gl.readPixels(0, 0, c.width, c.height, gl.RGBA, gl.UNSIGNED_BYTE, px);
  let n = 0;
  for (let i = 0; i < px.length; i += 4) if (Math.abs(px[i] - 15) + Math.abs(px[i + 1] - 18) + Math.abs(px[i + 2] - 23) > 30) n++;
  return n;
};
let orbit = null;
$("cloud").addEventListener("pointerdown", (e) => { orbit = { x: e.clientX, y: e.clientY, pan: e.shiftKey }; $("cloud").setPointerCapture(e.pointerId); });
$("cloud").addEventListener("pointermove", (e) => {
  if (!orbit) return;
  const dx = e.clientX - orbit.x, dy = e.clientY - orbit.y;
  orbit.x = e.clientX; orbit.y = e.clientY;
  if (orbit.pan) { view.pan[0] += (dx * view.dist) / 600; view.pan[1] -= (dy * view.dist) / 600; }
  else { view.yaw += dx * 0.01; view.pitch = clamp(view.pitch + dy * 0.01, -1.5, 1.5); }
  drawCloud();
});
$("cloud").addEventListener("pointerup", () => { orbit = null; });
$("cloud").addEventListener("wheel", (e) => { e.preventDefault(); view.dist *= Math.exp(e.deltaY * 0.001); drawCloud(); }, { passive: false });
$("cloud-colour").onchange = drawCloud;
$("cloud-reset").onclick = () => { view.yaw = 0; view.pitch = 0; view.pan = [0, 0]; view.dist = 2.6 * view.size; drawCloud(); };

// ---- scan history -----------------------------------------------------------------------
function onHistory(scans) {
  const tb = document.querySelector("#history tbody");
  tb.innerHTML = "";
  for (const s of scans) {
    const tr = document.createElement("tr");
    const m = s.scan, t = m.truth;
    for (const v of [s.name, `${m.decoder} (${m.unwrap})`, m.points, `${num(100 * m.valid_fraction, 1)}%`, t && t.rms_depth_error_mm != null ? `${num(t.rms_depth_error_mm, 4)} mm` : "—"]) {
      const td = document.createElement("td"); td.textContent = v; tr.appendChild(td);
    }
    const td = document.createElement("td"), b = document.createElement("button");
    b.textContent = "open"; b.onclick = () => { selectScan(s.name, s.panels); send({ type: "cloud", scan: s.name }); document.querySelector("#tabs button[data-tab=results]").click(); };
    td.appendChild(b); tr.appendChild(td); tb.appendChild(tr);
  }
}

// ---- teaching mode ----------------------------------------------------------------------
const teach = {
  index: 0, wait: null,
  steps: [
    { title: "1. Patterns", eq: "eq. 9: I_i = A + B cos(φ + δ_i), δ_i = 2π(i−1)/N", text: "The projector shows sinusoidal fringes, shifted by 2π/N between the N steps, at each frequency of the set. The phase φ of a pixel tells which projector column lit it.", show: () => { teach.wait = "pattern"; send({ type: "pattern", index: 0 }); } },
    { title: "2. Captured frames", eq: "eqs. 2 and 11–14", text: "The camera sees the fringes bent by the object's shape: background A (ambient light and albedo), modulation B and the phase φ, which the object's height shifts. Raise the noise or the gamma and look again.", show: () => { teach.wait = "capture"; send({ type: "pattern", index: 0 }); } },
    { title: "3. Spectrum", eq: "eqs. 4–7: G(u,v) = a(u,v) + c(u−f₀,v) + c*(u+f₀,v)", text: "The Fourier transform of one frame separates the zero order (DC, in the centre) from the two first-order lobes at ± the fringe carrier. FTP keeps one lobe with a window; change the window size to see leakage from DC or the second harmonic.", show: () => { teach.wait = "spectrum"; const r = teachWindow(); send({ type: "ftp", frame: 0, spectrum: true, window: r, roi: null }); } },
    { title: "4. Wrapped phase", eq: "eq. 10 (phase shifting), eq. 8 (FTP)", text: "The arctangent returns the phase only modulo 2π: a saw-tooth with one jump per fringe. Phase shifting needs N ≥ 3 frames; FTP gets it from one frame through the window.", show: () => teachPanel("wrapped_phase", 0) },
    { title: "5. Beat phases", eq: "eqs. 16–21: φ₁₂, φ₂₃, φ₁₂₃ with f₁₂ = f₁ − f₂ …", text: "Subtracting the wrapped phases of two close frequencies gives the phase of their difference frequency: fewer, wider fringes. With 73/64/56 the last beat has a single period across the field, so it needs no unwrapping.", show: () => teachPanel("beat_phase", 0) },
    { title: "6. Fringe orders", eq: "eqs. 22 and 24: k = round((f_a/f_b · φ_b − φ_a) / 2π)", text: "The coarse phase predicts the fine one; rounding the difference gives the integer fringe order k of every pixel. Noise or gamma that move the prediction by more than half a fringe give a wrong order: a jump of one fringe in the result.", show: () => teachPanel("fringe_order", 0) },
    { title: "7. Unwrapped phase", eq: "eqs. 15, 23 and 25: φ = φ̂ + 2kπ", text: "Adding 2π times the order to the wrapped phase of the highest frequency gives the absolute phase: a smooth ramp across the projector, bent by the object.", show: () => teachPanel("unwrapped_phase", 0) },
    { title: "8. Height", eq: "Fig. 4 (triangulation; the paper gives no numbered equation)", text: "With the calibrated camera and projector, each pixel's ray meets the projector plane of its phase: the 3-D point. Shown here as height above the reference plane.", show: () => teachPanel("height", 0) },
  ],
};
function teachWindow() {
  const f = +$("t-window").value;
  if (!teach.autoRadius || !studio.window || Math.abs(f - 1) < 1e-6) return null;
  return { shape: "hann", center: studio.window.center, radius: [teach.autoRadius[0] * f, teach.autoRadius[1] * f] };
}
function teachPanel(kind) {
  const p = studio.panels.find((q) => q.kind === kind);
  if (!p || !studio.scan) { teachDraw(null); $("teach-text").textContent += " — run a phase-shifting scan first (button below)."; return; }
  teach.wait = "map:" + p.file;
  send({ type: "map", scan: studio.scan, file: p.file });
}
function teachDraw(img) {
  const c = $("teach");
  if (!img) { const ctx = c.getContext("2d"); ctx.fillStyle = "#000"; ctx.fillRect(0, 0, c.width, c.height); return; }
  blit(c, img);
  teach.wait = null;
}
function teachShow(i) {
  teach.index = Math.max(0, Math.min(teach.steps.length - 1, i));
  const s = teach.steps[teach.index];
  $("teach-title").textContent = s.title; $("teach-eq").textContent = s.eq; $("teach-text").textContent = s.text;
  document.querySelectorAll("#teach-steps li").forEach((li, k) => li.classList.toggle("on", k === teach.index));
  s.show();
}
teach.steps.forEach((s, k) => { const li = document.createElement("li"); li.textContent = s.title.replace(/^\d+\. /, ""); li.onclick = () => teachShow(k); $("teach-steps").appendChild(li); });
$("teach-prev").onclick = () => teachShow(teach.index - 1);
$("teach-next").onclick = () => teachShow(teach.index + 1);
for (const [id, fmt] of [["t-noise", (v) => v], ["t-gamma", (v) => v], ["t-freq", (v) => v], ["t-steps", (v) => v], ["t-window", (v) => `${(+v).toFixed(2)} × auto`]]) {
  $(id).oninput = () => { $(`${id}-v`).textContent = fmt($(id).value); if (id === "t-window") teachShow(teach.index); };
}
$("t-run").onclick = () => {
  if (!studio.state || !studio.state.sim) return showError("teaching parameters need the simulated rig (fringe studio --rig sim)");
  const f1 = +$("t-freq").value;
  // Three frequencies whose last beat has one period: f1, f1−d, f1−2d+1 (f12 = d, f23 = d−1).
  const d = Math.max(2, Math.round(f1 / 8));
  const p = Object.assign({}, studio.state.sim, { scene: $("t-scene").value, noise: +$("t-noise").value, gamma: +$("t-gamma").value, steps: +$("t-steps").value, frequencies: [f1, f1 - d, f1 - 2 * d + 1] });
  teach.rescan = true;
  send({ type: "sim", params: p });
};
const onStateOrig = onState;
onState = function (m) { onStateOrig(m); if (teach.rescan) { teach.rescan = false; studio.teachScan = true; startScan(); } };
window.addEventListener("error", (e) => studio.errors.push(String(e.message)));

connect();

// quadnav live UI: reads the telemetry stream (/events, Server-Sent Events) and draws it.
// No framework, no CDN: plain DOM and canvas.
"use strict";

const MAX_LOG_ROWS = 5000;
const $ = (id) => document.getElementById(id);
const state = {
  n: 0, kinds: new Set(), hiddenKinds: new Set(), tracks: {}, goal: null, lastCycle: null,
  artifacts: [],
};
const COLORS = { odom: "#4fb3ff", truth: "#6bdc8b", cycle: "#c792ea" };

function fmt(v) {
  if (v === null || v === undefined) return "—";
  if (typeof v === "number") return Number.isInteger(v) ? String(v) : v.toPrecision(4).replace(/\.?0+$/, "");
  if (Array.isArray(v)) return "[" + v.map(fmt).join(", ") + "]";
  if (typeof v === "object") return "{" + Object.entries(v).map(([k, x]) => k + ": " + fmt(x)).join(", ") + "}";
  return String(v);
}

function stamp(rec) {
  if (typeof rec.t_sim === "number") return rec.t_sim.toFixed(2) + "s";
  return new Date((rec.t_wall || 0) * 1000).toLocaleTimeString();
}

// ---------------------------------------------------------------- event log
function extraFields(rec) {
  const skip = new Set(["type", "seq", "t_wall", "t_sim", "kind", "message"]);
  return Object.entries(rec).filter(([k]) => !skip.has(k)).map(([k, v]) => k + "=" + fmt(v)).join("  ");
}

function rowVisible(tr) {
  const type = tr.dataset.type;
  if (type === "cycle" && !$("show-cycles").checked) return false;
  if (type === "event" && state.hiddenKinds.has(tr.dataset.kind)) return false;
  const q = $("text-filter").value.trim().toLowerCase();
  return !q || tr.textContent.toLowerCase().includes(q);
}

function applyFilters() {
  for (const tr of $("log-body").rows) tr.classList.toggle("hidden", !rowVisible(tr));
}

function addKindFilter(kind) {
  if (state.kinds.has(kind)) return;
  state.kinds.add(kind);
  const label = document.createElement("label");
  const box = document.createElement("input");
  box.type = "checkbox"; box.checked = true; box.dataset.kind = kind;
  box.addEventListener("change", () => {
    if (box.checked) state.hiddenKinds.delete(kind); else state.hiddenKinds.add(kind);
    applyFilters();
  });
  label.append(box, " " + kind);
  $("kind-filters").append(label);
}

function logRow(rec) {
  const body = $("log-body");
  const tr = document.createElement("tr");
  const kind = rec.type === "event" ? String(rec.kind) : rec.type === "cycle" ? "#" + rec.index : "";
  tr.dataset.type = rec.type;
  tr.dataset.kind = rec.type === "event" ? String(rec.kind) : "";
  if (rec.type === "event") { tr.className = "k-" + rec.kind; addKindFilter(String(rec.kind)); }
  for (const text of [stamp(rec), rec.type, kind, rec.message || "", extraFields(rec)]) {
    const td = document.createElement("td");
    td.textContent = text;  // never innerHTML: telemetry text is data
    tr.append(td);
  }
  if (!rowVisible(tr)) tr.classList.add("hidden");
  body.append(tr);
  while (body.rows.length > MAX_LOG_ROWS) body.deleteRow(0);
  if ($("autoscroll").checked && !tr.classList.contains("hidden")) $("log").scrollTop = $("log").scrollHeight;
}

// ---------------------------------------------------------------- cycle figures
function flatten(obj, prefix, out) {
  for (const [k, v] of Object.entries(obj)) {
    const key = prefix ? prefix + "." + k : k;
    if (v && typeof v === "object" && !Array.isArray(v)) flatten(v, key, out); else out.push([key, v]);
  }
  return out;
}

function showCycle(rec) {
  state.lastCycle = rec;
  $("cycle-index").textContent = rec.index;
  if (rec.state) $("state").textContent = rec.state;
  const skip = new Set(["type", "seq", "t_wall"]);
  const rows = flatten(Object.fromEntries(Object.entries(rec).filter(([k]) => !skip.has(k))), "", []);
  const tbody = document.createElement("tbody");
  for (const [k, v] of rows) {
    const tr = tbody.insertRow();
    tr.insertCell().textContent = k;
    tr.insertCell().textContent = fmt(v);
  }
  $("cycle-table").replaceChildren(tbody);
}

// ---------------------------------------------------------------- trajectory
function poseOf(p) {
  if (Array.isArray(p) && p.length >= 2) return { x: p[0], y: p[1], yaw: p.length > 2 ? p[2] : null };
  if (p && typeof p === "object" && typeof p.x === "number") return { x: p.x, y: p.y, yaw: p.yaw ?? null };
  return null;
}

function addPose(source, p) {
  if (!p || !Number.isFinite(p.x) || !Number.isFinite(p.y)) return;
  (state.tracks[source] ||= []).push(p);
  scheduleDraw();
}

let drawPending = false;
function scheduleDraw() {
  if (!drawPending) { drawPending = true; requestAnimationFrame(() => { drawPending = false; drawTrajectory(); }); }
}

function drawTrajectory() {
  const cv = $("traj"), ctx = cv.getContext("2d");
  const W = cv.width, H = cv.height;
  ctx.clearRect(0, 0, W, H);
  // Prefer dedicated pose records; fall back to the poses in cycle records.
  const tracks = Object.entries(state.tracks).filter(([s, t]) => t.length && (s !== "cycle" || !state.tracks.odom));
  const pts = tracks.flatMap(([, t]) => t);
  if (state.goal) pts.push(state.goal);
  if (!pts.length) { ctx.fillStyle = "#7d8893"; ctx.fillText("no poses yet", 10, 20); return; }
  let x0 = Math.min(...pts.map((p) => p.x)), x1 = Math.max(...pts.map((p) => p.x));
  let y0 = Math.min(...pts.map((p) => p.y)), y1 = Math.max(...pts.map((p) => p.y));
  const span = Math.max(x1 - x0, y1 - y0, 1.0), pad = 0.15 * span;
  x0 -= pad; y0 -= pad; x1 += pad; y1 += pad;
  const s = Math.min(W / (x1 - x0), H / (y1 - y0));
  const ox = (W - s * (x1 - x0)) / 2, oy = (H - s * (y1 - y0)) / 2;
  // World x to the right, y up (top view).
  const X = (x) => ox + (x - x0) * s, Y = (y) => H - oy - (y - y0) * s;
  let step = Math.pow(10, Math.floor(Math.log10(span)));  // grid: 1-2-5-ish steps, 3-10 lines
  if (span / step < 3) step /= 2;
  ctx.strokeStyle = "#222a33"; ctx.lineWidth = 1; ctx.fillStyle = "#56606b"; ctx.font = "11px sans-serif";
  for (let gx = Math.ceil(x0 / step) * step; gx <= x1; gx += step) {
    ctx.beginPath(); ctx.moveTo(X(gx), 0); ctx.lineTo(X(gx), H); ctx.stroke(); ctx.fillText(gx.toFixed(1), X(gx) + 2, H - 4);
  }
  for (let gy = Math.ceil(y0 / step) * step; gy <= y1; gy += step) {
    ctx.beginPath(); ctx.moveTo(0, Y(gy)); ctx.lineTo(W, Y(gy)); ctx.stroke(); ctx.fillText(gy.toFixed(1), 2, Y(gy) - 2);
  }
  const legend = [];
  for (const [src, t] of tracks) {
    const color = COLORS[src] || "#ffd166";
    legend.push(src);
    ctx.strokeStyle = color; ctx.lineWidth = 2; ctx.beginPath();
    t.forEach((p, i) => (i ? ctx.lineTo(X(p.x), Y(p.y)) : ctx.moveTo(X(p.x), Y(p.y))));
    ctx.stroke();
    const last = t[t.length - 1];
    if (last.yaw !== null && Number.isFinite(last.yaw)) {
      const r = 10, a = last.yaw;
      ctx.fillStyle = color; ctx.beginPath();
      ctx.moveTo(X(last.x) + r * Math.cos(a), Y(last.y) - r * Math.sin(a));
      ctx.lineTo(X(last.x) + r * 0.6 * Math.cos(a + 2.5), Y(last.y) - r * 0.6 * Math.sin(a + 2.5));
      ctx.lineTo(X(last.x) + r * 0.6 * Math.cos(a - 2.5), Y(last.y) - r * 0.6 * Math.sin(a - 2.5));
      ctx.closePath(); ctx.fill();
    }
  }
  if (state.goal) {
    ctx.strokeStyle = "#ff6b6b"; ctx.lineWidth = 2; const gx = X(state.goal.x), gy = Y(state.goal.y);
    ctx.beginPath(); ctx.arc(gx, gy, 7, 0, 2 * Math.PI); ctx.moveTo(gx - 10, gy); ctx.lineTo(gx + 10, gy);
    ctx.moveTo(gx, gy - 10); ctx.lineTo(gx, gy + 10); ctx.stroke(); legend.push("goal");
  }
  $("traj-legend").textContent = legend.join(" · ");
}

// ---------------------------------------------------------------- artifacts
const IMAGE = /\.(png|jpe?g|gif|webp)$/i;
function fileUrl(path) { return "/files/" + String(path).split("/").map(encodeURIComponent).join("/"); }

function showArtifact(rec) {
  const li = document.createElement("li");
  const a = document.createElement("a");
  a.href = fileUrl(rec.path); a.target = "_blank"; a.textContent = rec.path;
  li.append(rec.kind + " ", a);
  $("artifacts").prepend(li);
  if (IMAGE.test(rec.path) && /height|map|elev/i.test(String(rec.kind) + rec.path)) {
    const img = document.createElement("img");
    img.alt = rec.kind; img.src = fileUrl(rec.path) + "?seq=" + rec.seq;
    $("map-box").replaceChildren(img);
    $("map-caption").textContent = rec.path + (rec.cycle !== undefined ? " (cycle " + rec.cycle + ")" : "");
  }
}

// ---------------------------------------------------------------- dispatch
function handle(rec) {
  state.n += 1;
  $("n-records").textContent = state.n;
  if (typeof rec.t_sim === "number") $("t-sim").textContent = rec.t_sim.toFixed(2) + " s";
  if (rec.type === "meta") { logRow({ ...rec, message: "telemetry " + (rec.schema || "") }); return; }
  if (rec.type === "event") {
    if (rec.kind === "state") {
      const s = rec.state ?? rec.next ?? rec.to;
      if (s !== undefined) $("state").textContent = s;
    }
    const g = poseOf(rec.goal); if (g) { state.goal = g; scheduleDraw(); }
  } else if (rec.type === "cycle") {
    showCycle(rec);
    const p = poseOf(rec.pose); if (p) addPose("cycle", p);
    const g = poseOf(rec.goal); if (g) { state.goal = g; scheduleDraw(); }
  } else if (rec.type === "pose") {
    addPose(rec.source || "odom", { x: rec.x, y: rec.y, yaw: rec.yaw });
  } else if (rec.type === "artifact") {
    showArtifact(rec);
  }
  // Poses arrive at the control rate: they go to the trajectory only, so that they never push
  // events out of the bounded log.
  if (rec.type !== "pose") logRow(rec);
}

function connect() {
  const es = new EventSource("/events");
  es.onopen = () => { $("conn").textContent = "live"; $("conn").className = "badge on"; };
  es.onerror = () => { $("conn").textContent = "reconnecting…"; $("conn").className = "badge off"; };
  es.onmessage = (ev) => {
    let rec;
    try { rec = JSON.parse(ev.data); } catch (e) { return; }
    if (rec && typeof rec === "object") handle(rec);
  };
}

for (const id of ["text-filter", "show-cycles"]) $(id).addEventListener("input", applyFilters);
fetch("/api/info").then((r) => r.json()).then((info) => {
  $("run-name").textContent = info.run_dir + (info.exists ? "" : " (waiting for telemetry)");
  document.title = "quadnav — " + info.run_dir;
}).catch(() => {});
drawTrajectory();
connect();

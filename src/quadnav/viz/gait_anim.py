"""The gait visualisation tool (paper figure 32): a self-contained HTML animation of a gait plan.

One HTML file, no external resources: the plan is embedded as JSON and drawn on two canvases
by inline JavaScript, with a time slider, play/pause and playback speed.

Top view (path frame, x right, y up): the Bezier curve, footholds, every leg's reachable region
(disc around its nominal foothold in the gait frame), the body outline, the support polygon of
the stance feet, the centre of mass, stance feet (filled) and swing feet (hollow, with their
swing line), the reference leg highlighted.
Side view (body frame, x forward to the right, z up): each leg's hip, hip-pitch axis, knee and
foot from forward kinematics of the joint targets; swing legs dashed.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from quadnav.conventions import LEG_NAMES, LEG_SIDE
from quadnav.errors import InvalidInput
from quadnav.types import BezierPath, GaitPlan

__all__ = ["animate_gait", "leg_chain_points", "gait_html"]


def leg_chain_points(profile: Any, q: np.ndarray) -> np.ndarray:
    """Joint positions of every leg in the body frame from joint angles.

    Parameters
    ----------
    profile : RobotProfile
    q : ndarray, shape (..., 4, 3)
        Joint angles (abduction, hip, knee) [rad].

    Returns
    -------
    ndarray, shape (..., 4, 4, 3)
        Per leg: abduction-axis point (hip), hip-pitch axis, knee, foot sphere centre [m], using
        the conventions of :mod:`quadnav.gait.kinematics` (the foot equals ``leg_fk``).
    """
    q = np.asarray(q, dtype=np.float64)
    a, h, k = q[..., 0], q[..., 1], q[..., 2]
    l1, l2, la = float(profile.l_upper), float(profile.l_lower), float(profile.l_abd)
    hip = np.asarray(profile.hip_xyz, dtype=np.float64)
    yp = LEG_SIDE * la
    ca, sa = np.cos(a), np.sin(a)

    def place(xp: np.ndarray, zp: np.ndarray) -> np.ndarray:
        out = np.empty(q.shape)
        out[..., 0] = hip[:, 0] + xp
        out[..., 1] = hip[:, 1] + ca * yp - sa * zp
        out[..., 2] = hip[:, 2] + sa * yp + ca * zp
        return out

    zero = np.zeros_like(h)
    hip_pts = np.broadcast_to(hip, q.shape)
    shoulder = place(zero, zero)
    knee = place(-l1 * np.sin(h), -l1 * np.cos(h))
    foot = place(-l1 * np.sin(h) - l2 * np.sin(h + k), -l1 * np.cos(h) - l2 * np.cos(h + k))
    return np.stack([hip_pts, shoulder, knee, foot], axis=-2)


def _r(a: np.ndarray, d: int = 4) -> list:
    return np.round(np.asarray(a, dtype=np.float64), d).tolist()


def _data(plan: GaitPlan, profile: Any, path: BezierPath | None, max_frames: int) -> dict[str, Any]:
    T = len(plan.t)
    if T == 0:
        raise InvalidInput("the gait plan has no samples")
    idx = np.arange(T) if T <= max_frames else np.unique(np.linspace(0, T - 1, max_frames).round().astype(int))
    meta = getattr(plan, "meta", None) or {}
    bp = plan.body_pose[idx]
    gxy = np.asarray(meta.get("gait_xy", plan.body_pose[:, :2]))[idx]
    gyaw = np.asarray(meta.get("gait_yaw", plan.body_pose[:, 5]))[idx]
    nom = np.asarray(profile.stance_feet, dtype=np.float64)[:, :2]
    c, s = np.cos(gyaw)[:, None], np.sin(gyaw)[:, None]
    centres = np.stack([gxy[:, None, 0] + c * nom[:, 0] - s * nom[:, 1],
                        gxy[:, None, 1] + s * nom[:, 0] + c * nom[:, 1]], -1)
    com_local = np.asarray(getattr(profile, "com_xyz", np.zeros(3)), dtype=np.float64)[:2]
    cb, sb = np.cos(bp[:, 5]), np.sin(bp[:, 5])
    com = bp[:, :2] + np.stack([cb * com_local[0] - sb * com_local[1], sb * com_local[0] + cb * com_local[1]], -1)
    chain = leg_chain_points(profile, plan.joint_targets[idx])  # (F, 4, 4, 3)
    # Swing lines: for each frame and leg in swing, the touchdown point of that swing.
    feet = plan.feet_world[idx]
    target = feet[:, :, :2].copy()
    if plan.footholds is not None and len(plan.footholds):
        fh = np.asarray(plan.footholds)
        for leg in range(4):
            rows = fh[fh[:, 1] == leg]
            if not len(rows):
                continue
            k = np.searchsorted(rows[:, 0], plan.t[idx], side="left")
            ok = k < len(rows)
            target[ok, leg] = rows[k[ok], 2:4]
    curve = path.sample(48) if path is not None else plan.body_pose[:, :2]
    ground_z = float(np.min(plan.feet_world[..., 2])) - float(profile.foot_radius_m)
    return {
        "legs": list(LEG_NAMES),
        "gait": plan.gait,
        "t": _r(plan.t[idx], 3),
        "body": _r(bp[:, [0, 1, 2, 4, 5]]),
        "feet": _r(feet),
        "target": _r(target),
        "contacts": plan.contacts[idx].astype(int).tolist(),
        "ref": np.asarray(plan.reference_leg)[idx].astype(int).tolist(),
        "centres": _r(centres),
        "com": _r(com),
        "chain": _r(chain[..., [0, 2]]),  # side view: body-frame x and z
        "footholds": _r(np.asarray(plan.footholds)[:, [0, 1, 2, 3]]) if plan.footholds is not None else [],
        "curve": _r(curve),
        "reach_radius": float(meta.get("reach_radius_m", 0.06)),
        "body_size": [float(profile.body_length_m), float(profile.body_width_m)],
        "body_height": float(profile.body_height_m),
        "foot_radius": float(profile.foot_radius_m),
        "ground_z": ground_z,
        "summary": {k: v for k, v in meta.items() if isinstance(v, (int, float, str)) and not isinstance(v, bool)},
    }


_HTML = """<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>quadnav gait: __TITLE__</title>
<style>
body{font-family:system-ui,sans-serif;margin:12px;background:#fafafa;color:#222}
#views{display:flex;gap:12px;flex-wrap:wrap} canvas{background:#fff;border:1px solid #ccc}
#ctl{margin:8px 0;display:flex;gap:10px;align-items:center} #slider{width:520px}
.legend span{display:inline-block;margin-right:12px} .sw{display:inline-block;width:10px;height:10px;margin-right:4px}
#info{font-family:monospace;white-space:pre}
</style></head><body>
<h3>quadnav gait visualisation: __TITLE__</h3>
<div id="ctl"><button id="play">play</button>
<input id="slider" type="range" min="0" value="0" step="1">
<span id="time"></span>
<label>speed <select id="speed"><option>0.25</option><option>0.5</option><option selected>1</option>
<option>2</option><option>4</option></select></label>
<label><input id="follow" type="checkbox" checked> follow robot</label></div>
<div class="legend" id="legend"></div>
<div id="views"><canvas id="top" width="640" height="520"></canvas><canvas id="side" width="460" height="520"></canvas></div>
<div id="info"></div>
<script id="gait-data" type="application/json">__DATA__</script>
<script>
"use strict";
const D = JSON.parse(document.getElementById("gait-data").textContent);
const COL = ["#d62728", "#1f77b4", "#ff7f0e", "#2ca02c"];
const N = D.t.length;
const slider = document.getElementById("slider"); slider.max = N - 1;
const ctxT = document.getElementById("top").getContext("2d");
const ctxS = document.getElementById("side").getContext("2d");
document.getElementById("legend").innerHTML = D.legs.map((l, i) =>
  `<span><span class="sw" style="background:${COL[i]}"></span>${l}</span>`).join("") +
  "<span>&#9711; reachable region</span><span style='color:#2a2'>&#9632; support polygon</span>" +
  "<span style='color:#c00'>&#9679; centre of mass</span><span style='color:#e6b800'>&#9711; reference leg</span>";
let xs = D.curve.map(p => p[0]), ys = D.curve.map(p => p[1]);
for (const b of D.body) { xs.push(b[0]); ys.push(b[1]); }
const pad = 0.3;
const bounds = [Math.min(...xs) - pad, Math.max(...xs) + pad, Math.min(...ys) - pad, Math.max(...ys) + pad];
function hull(pts) {
  pts = pts.slice().sort((a, b) => a[0] - b[0] || a[1] - b[1]);
  if (pts.length < 3) return pts;
  const cr = (o, a, b) => (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]);
  const lo = [], up = [];
  for (const p of pts) { while (lo.length >= 2 && cr(lo[lo.length - 2], lo[lo.length - 1], p) <= 0) lo.pop(); lo.push(p); }
  for (const p of pts.slice().reverse()) { while (up.length >= 2 && cr(up[up.length - 2], up[up.length - 1], p) <= 0) up.pop(); up.push(p); }
  return lo.slice(0, -1).concat(up.slice(0, -1));
}
function drawTop(k) {
  const W = ctxT.canvas.width, H = ctxT.canvas.height, b = D.body[k];
  let x0, x1, y0, y1;
  if (document.getElementById("follow").checked) {
    const span = 0.9; x0 = b[0] - span; x1 = b[0] + span; y0 = b[1] - span * H / W; y1 = b[1] + span * H / W;
  } else { [x0, x1, y0, y1] = bounds; }
  const sc = Math.min(W / (x1 - x0), H / (y1 - y0));
  const cx = (x0 + x1) / 2, cy = (y0 + y1) / 2;
  const P = (x, y) => [W / 2 + (x - cx) * sc, H / 2 - (y - cy) * sc];
  ctxT.clearRect(0, 0, W, H);
  ctxT.strokeStyle = "#999"; ctxT.lineWidth = 2; ctxT.beginPath();
  D.curve.forEach((p, i) => { const q = P(p[0], p[1]); i ? ctxT.lineTo(q[0], q[1]) : ctxT.moveTo(q[0], q[1]); });
  ctxT.stroke();
  for (const f of D.footholds) { const q = P(f[2], f[3]); ctxT.fillStyle = COL[f[1]] + "55";
    ctxT.beginPath(); ctxT.arc(q[0], q[1], 3, 0, 7); ctxT.fill(); }
  for (let l = 0; l < 4; l++) { const c = D.centres[k][l], q = P(c[0], c[1]);
    ctxT.strokeStyle = COL[l] + "99"; ctxT.setLineDash([4, 3]); ctxT.lineWidth = 1;
    ctxT.beginPath(); ctxT.arc(q[0], q[1], D.reach_radius * sc, 0, 7); ctxT.stroke(); ctxT.setLineDash([]); }
  const st = []; for (let l = 0; l < 4; l++) if (D.contacts[k][l]) st.push(D.feet[k][l].slice(0, 2));
  const hp = hull(st);
  if (hp.length >= 2) { ctxT.fillStyle = "rgba(40,170,40,0.18)"; ctxT.strokeStyle = "#2a2"; ctxT.beginPath();
    hp.forEach((p, i) => { const q = P(p[0], p[1]); i ? ctxT.lineTo(q[0], q[1]) : ctxT.moveTo(q[0], q[1]); });
    ctxT.closePath(); ctxT.fill(); ctxT.stroke(); }
  const L = D.body_size[0] / 2, Wd = D.body_size[1] / 2, c = Math.cos(b[4]), s = Math.sin(b[4]);
  ctxT.strokeStyle = "#333"; ctxT.lineWidth = 2; ctxT.beginPath();
  [[L, Wd], [-L, Wd], [-L, -Wd], [L, -Wd], [L, Wd]].forEach((p, i) => {
    const q = P(b[0] + c * p[0] - s * p[1], b[1] + s * p[0] + c * p[1]); i ? ctxT.lineTo(q[0], q[1]) : ctxT.moveTo(q[0], q[1]); });
  ctxT.stroke();
  const nose = P(b[0] + c * L * 1.2, b[1] + s * L * 1.2), mid = P(b[0], b[1]);
  ctxT.beginPath(); ctxT.moveTo(mid[0], mid[1]); ctxT.lineTo(nose[0], nose[1]); ctxT.stroke();
  for (let l = 0; l < 4; l++) {
    const f = D.feet[k][l], q = P(f[0], f[1]);
    if (D.contacts[k][l]) { ctxT.fillStyle = COL[l]; ctxT.beginPath(); ctxT.arc(q[0], q[1], 6, 0, 7); ctxT.fill(); }
    else { const tg = P(D.target[k][l][0], D.target[k][l][1]);
      ctxT.strokeStyle = COL[l]; ctxT.setLineDash([3, 3]); ctxT.beginPath(); ctxT.moveTo(q[0], q[1]); ctxT.lineTo(tg[0], tg[1]);
      ctxT.stroke(); ctxT.setLineDash([]); ctxT.lineWidth = 2; ctxT.beginPath(); ctxT.arc(q[0], q[1], 6, 0, 7); ctxT.stroke(); }
    if (D.ref[k] === l) { ctxT.strokeStyle = "#e6b800"; ctxT.lineWidth = 3; ctxT.beginPath(); ctxT.arc(q[0], q[1], 11, 0, 7); ctxT.stroke(); }
  }
  const m = P(D.com[k][0], D.com[k][1]); ctxT.fillStyle = "#c00"; ctxT.beginPath(); ctxT.arc(m[0], m[1], 4, 0, 7); ctxT.fill();
}
function drawSide(k) {
  const W = ctxS.canvas.width, H = ctxS.canvas.height, sc = W / 0.55;
  const P = (x, z) => [W / 2 + x * sc, H * 0.3 - z * sc];
  ctxS.clearRect(0, 0, W, H);
  const b = D.body[k];
  const gz = D.ground_z - b[2];  // floor below the body origin (level-body approximation)
  ctxS.strokeStyle = "#bbb"; ctxS.beginPath(); let g = P(-0.3, gz); ctxS.moveTo(g[0], g[1]); g = P(0.3, gz); ctxS.lineTo(g[0], g[1]); ctxS.stroke();
  ctxS.strokeStyle = "#333"; ctxS.lineWidth = 3; const L = D.body_size[0] / 2;
  let a = P(-L, 0), e = P(L, 0); ctxS.beginPath(); ctxS.moveTo(a[0], a[1]); ctxS.lineTo(e[0], e[1]); ctxS.stroke();
  for (let l = 0; l < 4; l++) {
    const ch = D.chain[k][l]; ctxS.strokeStyle = COL[l]; ctxS.lineWidth = D.ref[k] === l ? 4 : 2.5;
    ctxS.setLineDash(D.contacts[k][l] ? [] : [6, 4]); ctxS.beginPath();
    ch.forEach((p, i) => { const q = P(p[0], p[1]); i ? ctxS.lineTo(q[0], q[1]) : ctxS.moveTo(q[0], q[1]); });
    ctxS.stroke(); ctxS.setLineDash([]);
    for (const p of ch.slice(1)) { const q = P(p[0], p[1]); ctxS.fillStyle = COL[l]; ctxS.beginPath(); ctxS.arc(q[0], q[1], 3.5, 0, 7); ctxS.fill(); }
  }
  ctxS.fillStyle = "#555"; ctxS.fillText("side view (body frame: x forward ->, z up); dashed = swing", 8, H - 10);
}
function show(k) {
  drawTop(k); drawSide(k);
  const b = D.body[k];
  document.getElementById("time").textContent = `t = ${D.t[k].toFixed(2)} s / ${D.t[N - 1].toFixed(2)} s`;
  document.getElementById("info").textContent =
    `gait ${D.gait}   frame ${k + 1}/${N}   reference leg ${D.legs[D.ref[k]]}   feet down ${D.contacts[k].reduce((a, c) => a + c, 0)}\\n` +
    `body x ${b[0].toFixed(3)} y ${b[1].toFixed(3)} z ${b[2].toFixed(3)} m  pitch ${(b[3] * 57.2958).toFixed(1)} deg  yaw ${(b[4] * 57.2958).toFixed(1)} deg\\n` +
    Object.entries(D.summary).map(([k, v]) => `${k}: ${typeof v === "number" ? +v.toFixed(4) : v}`).join("   ");
}
let playing = false, last = null, tcur = 0;
slider.oninput = () => { tcur = D.t[+slider.value]; show(+slider.value); };
document.getElementById("follow").onchange = () => show(+slider.value);
document.getElementById("play").onclick = () => { playing = !playing;
  document.getElementById("play").textContent = playing ? "pause" : "play"; last = null;
  if (playing) { if (+slider.value >= N - 1) tcur = D.t[0]; requestAnimationFrame(tick); } };
function tick(ts) {
  if (!playing) return;
  if (last !== null) tcur += (ts - last) / 1000 * parseFloat(document.getElementById("speed").value);
  last = ts;
  let k = +slider.value; while (k < N - 1 && D.t[k + 1] <= tcur) k++;
  if (k >= N - 1) { playing = false; document.getElementById("play").textContent = "play"; }
  slider.value = k; show(k);
  if (playing) requestAnimationFrame(tick);
}
const m0 = location.hash.match(/frame=(\\d+)/);  // open at a frame: GAIT.html#frame=120
const k0 = m0 ? Math.min(+m0[1], N - 1) : 0;
slider.value = k0; tcur = D.t[k0]; show(k0);
</script></body></html>
"""  # noqa: E501 - inline JavaScript, kept readable rather than wrapped


def gait_html(plan: GaitPlan, profile: Any, path: BezierPath | None = None, *, title: str | None = None,
              max_frames: int = 6000) -> str:
    """The HTML page of :func:`animate_gait` as a string."""
    if not isinstance(plan, GaitPlan):
        raise InvalidInput(f"plan must be a GaitPlan, got {type(plan).__name__}")
    data = _data(plan, profile, path, max_frames)
    text = json.dumps(data, separators=(",", ":"), allow_nan=False)
    text = text.replace("</", "<\\/")  # keep the JSON from closing the script element
    name = title or f"{plan.gait}, {plan.duration_s:.1f} s"
    return _HTML.replace("__TITLE__", _escape(name)).replace("__DATA__", text)


def _escape(s: str) -> str:
    return s.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")


def animate_gait(plan: GaitPlan, profile: Any, path: BezierPath | None, out_html: str | Path, *,
                 title: str | None = None, max_frames: int = 6000) -> Path:
    """Write the gait animation of ``plan`` as one self-contained HTML file.

    Parameters
    ----------
    plan : GaitPlan
        From :func:`quadnav.gait.plan_gait` (its ``meta`` adds the reachable regions' centres).
    profile : RobotProfile
    path : BezierPath or None
        The curve to draw (None: the body's track).
    out_html : str or Path
    title : str, optional
    max_frames : int
        Longer plans are subsampled to this many frames.

    Returns
    -------
    Path
    """
    if not (isinstance(max_frames, int) and max_frames >= 2):
        raise InvalidInput(f"max_frames must be an integer >= 2, got {max_frames!r}")
    out = Path(out_html)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(gait_html(plan, profile, path, title=title, max_frames=max_frames), encoding="utf-8")
    return out

"""The replay viewer: one self-contained HTML page (no network; everything inline) that plays a session's
frames (:func:`armcli.analysis.replay.replay_frames`): the 3D scene drawn by armcli's one renderer, the
station's ``scene.js`` on three.js (carried in the page gzip-compressed; drag to orbit), with the
end-effector path of the current trial; top and side views; a timeline with play/pause, speed and a mark
per trial start, grab, drop and timeout; the current input; and the joint angles against time."""

from __future__ import annotations

import base64
import gzip
import html
import json
import re

PAGE = """<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>__TITLE__</title>
<style>
body{font:14px system-ui,sans-serif;margin:12px;color:#222}
#views{display:flex;gap:8px;flex-wrap:wrap}
canvas{border:1px solid #ccc;background:#fafafa}
#controls{margin:8px 0;display:flex;gap:8px;align-items:center}
#timeline{width:760px}
#caption{font-family:monospace;min-height:1.2em}
</style></head><body>
<h1>__TITLE__</h1>
<div id="views">
<canvas id="main" width="640" height="420" title="drag to orbit"></canvas>
<div><canvas id="top" width="260" height="205"></canvas><br><canvas id="side" width="260" height="205"></canvas></div>
</div>
<div id="controls">
<button id="play">play</button>
<select id="speed"><option>0.25</option><option>0.5</option><option selected>1</option><option>2</option>
<option>4</option><option>8</option></select>
<input id="timeline" type="range" min="0" max="0" value="0">
<span id="clock"></span>
</div>
<canvas id="marks" width="760" height="18"></canvas>
<div id="caption"></div>
<canvas id="joints" width="920" height="150"></canvas>
<script id="data" type="application/json">__DATA__</script>
<script id="three-gz" type="application/octet-stream">__THREE__</script>
<script id="scene-src" type="text/plain">__SCENE__</script>
<script>
"use strict";
const D = JSON.parse(document.getElementById("data").textContent);
function unpack(P) {
  const col = {};
  for (const k in P) { let s = 0; col[k] = P[k].map(d => (s += d)); }
  const n = col.t.length, out = [];
  const pt = (name, i) => [col[name + "x"][i], col[name + "y"][i], col[name + "z"][i]];
  for (let i = 0; i < n; i++) {
    out.push({
      t: col.t[i] / 1000, trial: col.trial[i], carrying: col.carrying[i] === 1, input: col.input[i],
      arm: [[0, 0, 0], D.scene.shoulder, pt("elbow", i), pt("wrist", i), pt("ee", i)], ball: pt("ball", i),
      object: col.present[i] ? pt("object", i) : null, q: [col.q0[i], col.q1[i], col.q2[i], col.q3[i]],
    });
  }
  return out;
}
const F = unpack(D.packed), T = F.length ? F[F.length - 1].t : 0;
const el = id => document.getElementById(id);
const slider = el("timeline");
slider.max = Math.max(F.length - 1, 0);
let index = 0, playing = false, yaw = 0.7, pitch = 0.45, last = null;
const COLORS = {start: "#888", grab: "#2a7", drop: "#27c", timeout: "#c33", failed: "#e90", collision: "#a0a",
  landed: "#5aa"};

function project(p, w, h) {
  const x = p[0] / 1000, y = p[1] / 1000 - 0.3, z = p[2] / 1000;
  const cx = Math.cos(yaw), sx = Math.sin(yaw), cp = Math.cos(pitch), sp = Math.sin(pitch);
  const x1 = cx * x - sx * z, z1 = sx * x + cx * z;
  const y2 = cp * y - sp * z1, z2 = sp * y + cp * z1;
  const d = 2.6, f = 1.6 * h;
  const s = f / (d + z2);
  return [w / 2 + s * x1, h / 2 - s * y2, s];
}
function line(ctx, pts, color, width) {
  ctx.strokeStyle = color; ctx.lineWidth = width; ctx.beginPath();
  pts.forEach((p, i) => i ? ctx.lineTo(p[0], p[1]) : ctx.moveTo(p[0], p[1])); ctx.stroke();
}
function circle(ctx, p, r, color, fill) {
  ctx.beginPath(); ctx.arc(p[0], p[1], Math.max(r, 1), 0, 2 * Math.PI);
  if (fill) { ctx.fillStyle = color; ctx.fill(); } else { ctx.strokeStyle = color; ctx.stroke(); }
}
function ring(cx, y, cz, r, n) {
  const out = [];
  for (let i = 0; i <= n; i++) {
    const a = 2 * Math.PI * i / n;
    out.push([cx + r * Math.cos(a), y, cz + r * Math.sin(a)]);
  }
  return out;
}
function box(ctx, P, x, z, hx, hz, height, color) {
  const corners = [[x - hx, z - hz], [x + hx, z - hz], [x + hx, z + hz], [x - hx, z + hz]];
  const base = corners.map(q => P([q[0], 0, q[1]])), top = corners.map(q => P([q[0], height, q[1]]));
  line(ctx, base.concat([base[0]]), color, 1.5); line(ctx, top.concat([top[0]]), color, 1.5);
  base.forEach((q, k) => line(ctx, [q, top[k]], color, 1.5));
}
function trialPath(i) {
  const out = [], trial = F[i].trial;
  for (let j = i; j >= 0 && F[j].trial === trial; j--) out.push(F[j].arm[4]);
  return out;
}
// The 3D view: the station's renderer (scene.js on three.js), loaded from the page itself (three.js is
// gzip-compressed in base64; both become modules through blob addresses, so nothing is fetched).
let view3d = null;
async function loadRenderer() {
  const bytes = Uint8Array.from(atob(el("three-gz").textContent.trim()), c => c.charCodeAt(0));
  const inflated = new Blob([bytes]).stream().pipeThrough(new DecompressionStream("gzip"));
  const three = URL.createObjectURL(new Blob([await new Response(inflated).text()], {type: "text/javascript"}));
  const source = el("scene-src").textContent.replace('"./three.module.min.js"', JSON.stringify(three));
  return (await import(URL.createObjectURL(new Blob([source], {type: "text/javascript"})))).Scene;
}
const metres = p => [p[0] / 1000, p[1] / 1000, p[2] / 1000];
function drawMain(f, i) {
  if (!view3d) return;
  const ee = f.arm[4];
  const object = f.object ? [f.object[0] / 1000, f.object[2] / 1000] : f.carrying ? [ee[0] / 1000, ee[2] / 1000] : null;
  view3d.setPath(trialPath(i).map(metres));
  view3d.setState({arm: f.arm.map(metres), ball: metres(f.ball), object, carrying: f.carrying}, [yaw, pitch, 2.0]);
  view3d.draw();
}
function drawPlane(id, f, i, axes, label) {
  const c = el(id), ctx = c.getContext("2d"), w = c.width, h = c.height;
  ctx.clearRect(0, 0, w, h);
  const s = w / 2400, P = p => [w / 2 + s * p[axes[0]], axes[1] === 1 ? h - 12 - s * p[1] : h / 2 - s * p[axes[1]]];
  ctx.fillStyle = "#666"; ctx.fillText(label, 6, 14);
  const b = D.scene.bin;
  const outline = (x, z, hx, hz, color) => line(ctx, [P([x - hx, 0, z - hz]), P([x + hx, 0, z - hz]),
    P([x + hx, 0, z + hz]), P([x - hx, 0, z + hz]), P([x - hx, 0, z - hz])], color, 1.5);
  if (axes[1] === 2) {
    outline(b[0], b[1], b[2], b[3], "#a86");
    (D.scene.obstacles || []).forEach(o => outline(o[0], o[1], o[2], o[3], "#777"));
  } else {
    line(ctx, [P([-1200, 0, 0]), P([1200, 0, 0])], "#ccc", 1);
  }
  if (f.object) circle(ctx, P(f.object), s * D.scene.object_radius, "#d60", false);
  line(ctx, trialPath(i).map(P), "rgba(40,110,200,0.6)", 1.5);
  line(ctx, f.arm.map(P), "#333", 3);
  circle(ctx, P(f.ball), 3, "#c33", true);
}
function drawMarks() {
  const c = el("marks"), ctx = c.getContext("2d");
  ctx.clearRect(0, 0, c.width, c.height);
  D.marks.forEach(m => {
    ctx.fillStyle = COLORS[m.kind] || "#000";
    ctx.fillRect(Math.round(m.t / Math.max(T, 1e-9) * (c.width - 2)), m.kind === "start" ? 0 : 6, 2, 12);
  });
}
function drawJoints(i) {
  const c = el("joints"), ctx = c.getContext("2d"), w = c.width, h = c.height;
  ctx.clearRect(0, 0, w, h);
  const colors = ["#c33", "#2a7", "#27c", "#a6c"];
  for (let j = 0; j < 4; j++) {
    const pts = [];
    for (let k = 0; k < F.length; k += Math.max(1, Math.floor(F.length / w))) {
      pts.push([k / Math.max(F.length - 1, 1) * w, h / 2 - F[k].q[j] / 3200 * (h / 2 - 4)]);
    }
    line(ctx, pts, colors[j], 1);
  }
  const x = i / Math.max(F.length - 1, 1) * w;
  line(ctx, [[x, 0], [x, h]], "#000", 1);
  ctx.fillStyle = "#666"; ctx.fillText("joint angles (yaw, q1, q2, q3), -pi..pi", 6, 12);
}
function show(i) {
  index = Math.min(Math.max(i, 0), F.length - 1);
  if (index < 0) return;
  const f = F[index];
  drawMain(f, index);
  drawPlane("top", f, index, [0, 2], "top (x, z)");
  drawPlane("side", f, index, [0, 1], "side (x, y)");
  drawJoints(index);
  slider.value = index;
  el("clock").textContent = f.t.toFixed(2) + " / " + T.toFixed(2) + " s, trial " + f.trial;
  el("caption").textContent = D.inputs[f.input];
}
function tick(now) {
  if (playing) {
    if (last !== null) {
      const speed = parseFloat(el("speed").value), step = Math.max(1, Math.round((now - last) / 1000 * D.fps * speed));
      if (index + step >= F.length - 1) { playing = false; el("play").textContent = "play"; }
      show(index + step);
    }
    last = now;
  }
  requestAnimationFrame(tick);
}
el("play").addEventListener("click", () => {
  playing = !playing; last = null; el("play").textContent = playing ? "pause" : "play";
});
slider.addEventListener("input", () => show(parseInt(slider.value, 10)));
let drag = null;
el("main").addEventListener("mousedown", e => { drag = [e.clientX, e.clientY]; });
window.addEventListener("mouseup", () => { drag = null; });
window.addEventListener("mousemove", e => {
  if (!drag) return;
  yaw += (e.clientX - drag[0]) * 0.01; pitch = Math.min(1.4, Math.max(-0.2, pitch + (e.clientY - drag[1]) * 0.01));
  drag = [e.clientX, e.clientY]; show(index);
});
// What the page shows now, for a reader's script or a test: the frame, its time, the end effector (mm) and
// whether the object is carried.
window.armcliReplayState = () => {
  const f = F[index];
  return {index: index, t: f.t, trial: f.trial, carrying: f.carrying, ee: f.arm[4], frames: F.length,
          drawn3d: view3d !== null};
};
drawMarks();
show(0);
loadRenderer().then(Scene => {
  view3d = new Scene(el("main"));
  view3d.setScene(D.scene.view);
  show(index);
});
requestAnimationFrame(tick);
</script>
<p>__SUMMARY__</p>
</body></html>
"""


#: The frames' integer fields, in the order a packed frame holds them (the arm's three points, the ball,
#: the object with a presence flag, the joint angles).
PACKED = (
    "t",
    "trial",
    "carrying",
    "input",
    "present",
    *(f"{p}{a}" for p in ("elbow", "wrist", "ee", "ball", "object") for a in "xyz"),
    "q0",
    "q1",
    "q2",
    "q3",
)


def pack_frames(frames: list[dict]) -> dict:
    """The frames as one column per field, each stored as differences from the frame before (small numbers,
    so a long session stays small); the page adds them up again."""
    rows = []
    for f in frames:
        obj = f["object"] or [0, 0, 0]
        points = [*f["arm"], f["ball"], obj]
        rows.append(
            [round(1000 * f["t"]), f["trial"], int(f["carrying"]), f["input"], int(f["object"] is not None)]
            + [v for p in points for v in p]
            + list(f["q"])
        )
    columns = list(zip(*rows)) if rows else [() for _ in PACKED]
    return {name: [c[0], *(b - a for a, b in zip(c, c[1:]))] if c else [] for name, c in zip(PACKED, columns)}


#: The page's placeholders, each filled once in a single pass (what fills one is never read for another).
PLACEHOLDER = re.compile(r"__(TITLE|SUMMARY|DATA|THREE|SCENE)__")


def replay_html(data: dict, title: str, renderer: tuple[str, str]) -> str:
    """The viewer page for :func:`armcli.analysis.replay.replay_frames`'s ``data``; ``renderer`` is
    (three.js's module, scene.js) as :func:`armcli.station.bundle.renderer_sources` gives them."""
    packed = {k: v for k, v in data.items() if k != "frames"} | {"packed": pack_frames(data["frames"])}
    payload = json.dumps(packed, separators=(",", ":"), allow_nan=False).replace("</", "<\\/")
    done = sum(t["success"] for t in data["trials"])
    summary = (
        f"{len(data['trials'])} trial(s), {done} succeeded; marks: grey trial start, green grab, blue drop, red "
        "timeout, orange failed grab, purple collision, teal landing. Drag the 3D view to orbit."
    )
    three, scene = renderer
    if "</script" in scene.lower():
        raise ValueError("scene.js holds '</script', which would end its script element")
    values = {
        "TITLE": html.escape(title),
        "SUMMARY": html.escape(summary),
        "DATA": payload,
        "THREE": base64.b64encode(gzip.compress(three.encode("utf-8"), mtime=0)).decode("ascii"),
        "SCENE": scene,
    }
    return PLACEHOLDER.sub(lambda m: values[m.group(1)], PAGE)

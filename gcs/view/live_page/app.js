// The formation's live view and replay: draws frames of gcs/view/live_scene.py on canvases.
// Live: frames arrive on /stream (Server-Sent Events); replay: /record.json has them all.
// The drawn state is exposed as window.formationState and in <output id="state">.
"use strict";

const COLOURS = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd",
                 "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22", "#17becf"];
const TRAIL_S = 10;   // mission s of trail behind each agent
const AHEAD_S = 5;    // mission s of m(t) drawn ahead of the leader
const CHART_S = 30;   // mission s shown by the error strip chart
const KEEP_S = 60;    // live: mission s of frames kept
const S = { scene: null, frames: [], events: [], status: { phase: "starting" },
            playing: false, speed: 1, tp: 0, wallPrev: 0, dirty: true, draws: 0,
            box: null };
const $ = (id) => document.getElementById(id);

async function start() {
  S.scene = await (await fetch("scene.json")).json();
  $("name").textContent = S.scene.name;
  $("duration").textContent = S.scene.duration.toFixed(1);
  S.box = initialBox(S.scene);
  if (S.scene.mode === "replay") {
    const rec = await (await fetch("record.json")).json();
    S.frames = rec.frames; S.events = rec.events; S.status = rec.status;
    setupControls();
  } else {
    const es = new EventSource("stream");
    es.addEventListener("history", (e) => { S.frames = JSON.parse(e.data); S.dirty = true; });
    es.addEventListener("frame", (e) => { addFrame(JSON.parse(e.data)); });
    es.addEventListener("log", (e) => { S.events.push(JSON.parse(e.data)); S.dirty = true; });
    es.addEventListener("status", (e) => { S.status = JSON.parse(e.data); S.dirty = true; });
    es.addEventListener("end", () => { es.close(); S.ended = true; S.dirty = true; });
    es.onerror = () => { if (!S.ended) { S.status = { ...S.status, link: "disconnected" }; } };
  }
  S.wallPrev = performance.now();
  setInterval(tick, 50);
}

function addFrame(f) {
  S.frames.push(f);
  while (S.frames.length > 2 && S.frames[0].t < f.t - KEEP_S) S.frames.shift();
  S.dirty = true;
}

function setupControls() {
  $("controls").hidden = false;
  const first = S.frames.length ? S.frames[0].t : 0;
  const last = S.frames.length ? S.frames[S.frames.length - 1].t : 0;
  S.tp = first;
  $("play").onclick = () => {
    if (!S.playing && S.tp >= last) S.tp = first;
    S.playing = !S.playing; S.dirty = true;
  };
  $("speed").onchange = () => { S.speed = parseFloat($("speed").value); };
  $("scrub").oninput = () => {
    S.tp = first + (last - first) * parseFloat($("scrub").value) / 1000; S.dirty = true;
  };
  S.range = [first, last];
}

function tick() {
  const now = performance.now();
  const dt = (now - S.wallPrev) / 1000;
  S.wallPrev = now;
  if (S.playing) {
    S.tp = Math.min(S.tp + dt * S.speed, S.range[1]);
    if (S.tp >= S.range[1]) S.playing = false;
    S.dirty = true;
  }
  if (S.dirty && S.frames.length) { S.dirty = false; draw(); }
}

// index of the last frame at or before t (frames sorted by t)
function frameAt(t) {
  let lo = 0, hi = S.frames.length - 1;
  while (lo < hi) {
    const mid = (lo + hi + 1) >> 1;
    if (S.frames[mid].t <= t) lo = mid; else hi = mid - 1;
  }
  return lo;
}

function mAt(t) {  // the leader's m(t), interpolated from the scene's samples
  const m = S.scene.m, n = m.xyz.length / 3, u = Math.max(0, Math.min(t / m.dt, n - 1));
  const k = Math.min(Math.floor(u), n - 2), a = u - k;
  if (n < 2) return [m.xyz[0], m.xyz[1], m.xyz[2]];
  return [0, 1, 2].map((j) => (1 - a) * m.xyz[3 * k + j] + a * m.xyz[3 * k + 3 + j]);
}

function initialBox(scene) {
  const b = { x: [Infinity, -Infinity], y: [Infinity, -Infinity], z: [0, -Infinity] };
  const add = (arr) => { for (let k = 0; k + 2 < arr.length; k += 3) grow(b, arr, k); };
  add(scene.m.xyz); add(scene.starts);
  return b;
}

function grow(b, arr, k) {
  const x = arr[k], y = arr[k + 1], z = arr[k + 2];
  if (x === null || y === null || z === null) return;
  b.x = [Math.min(b.x[0], x - 0.5), Math.max(b.x[1], x + 0.5)];
  b.y = [Math.min(b.y[0], y - 0.5), Math.max(b.y[1], y + 0.5)];
  b.z = [Math.min(b.z[0], z - 0.2), Math.max(b.z[1], z + 0.3)];
}

// a mapping from world (u, v) to canvas pixels, equal scales, v up
function view(canvas, ur, vr) {
  const pad = 24, w = canvas.width - 2 * pad, h = canvas.height - 2 * pad;
  const s = Math.min(w / (ur[1] - ur[0]), h / (vr[1] - vr[0]));
  const cu = (ur[0] + ur[1]) / 2, cv = (vr[0] + vr[1]) / 2;
  return { s, px: (u) => canvas.width / 2 + (u - cu) * s,
           py: (v) => canvas.height / 2 - (v - cv) * s };
}

function draw() {
  const sc = S.scene, n = sc.agents.length;
  const idx = sc.mode === "replay" ? frameAt(S.tp) : S.frames.length - 1;
  const f = S.frames[idx];
  grow(S.box, f.p, 0);
  for (let k = 0; k < n; k++) grow(S.box, f.p, 3 * k);
  let first = idx;
  while (first > 0 && S.frames[first - 1].t >= f.t - TRAIL_S) first--;
  const trail = S.frames.slice(first, idx + 1);
  drawView($("top"), f, trail, 0, 1, S.box.x, S.box.y);
  drawView($("side"), f, trail, 0, 2, S.box.x, S.box.z);
  drawErrors($("errors"), idx);
  header(f, idx);
  S.draws++;
  const state = {
    mode: sc.mode, phase: S.status.phase, t: f.t, frames: S.frames.length, draws: S.draws,
    events: S.events.length, playing: S.playing, tick: f.tm,
    rtf: Number.parseFloat($("rtf").textContent) || null,
    agents: sc.agents.map((id, k) => ({ id, x: f.p[3 * k], y: f.p[3 * k + 1],
      z: f.p[3 * k + 2], ref: f.ref.slice(3 * k, 3 * k + 3), error_mm: f.e[k] })),
  };
  window.formationState = state;
  $("state").textContent = JSON.stringify(state);
}

function drawView(canvas, f, trail, a, b, ur, vr) {
  const g = canvas.getContext("2d"), v = view(canvas, ur, vr), sc = S.scene;
  const n = sc.agents.length, lead = sc.agents.indexOf(sc.leader);
  g.clearRect(0, 0, canvas.width, canvas.height);
  grid(g, v, canvas, ur, vr);
  // m(t): the whole path faint, the next AHEAD_S seconds dashed, m(t) itself a ring
  const m = sc.m.xyz;
  g.strokeStyle = "#ccc"; g.lineWidth = 1; g.beginPath();
  for (let k = 0; k + 2 < m.length; k += 3) g.lineTo(v.px(m[k + a]), v.py(m[k + b]));
  g.stroke();
  g.strokeStyle = "#333"; g.setLineDash([5, 4]); g.beginPath();
  for (let t = f.t; t <= f.t + AHEAD_S; t += 0.1) {
    const p = mAt(t); g.lineTo(v.px(p[a]), v.py(p[b]));
  }
  g.stroke(); g.setLineDash([]);
  const m0 = mAt(f.t);
  g.beginPath(); g.arc(v.px(m0[a]), v.py(m0[b]), 6, 0, 2 * Math.PI); g.stroke();
  // trails
  g.lineWidth = 1.2;
  for (let k = 0; k < n; k++) {
    g.strokeStyle = COLOURS[k % 10]; g.globalAlpha = 0.6; g.beginPath();
    for (const q of trail) {
      if (q.p[3 * k] !== null) g.lineTo(v.px(q.p[3 * k + a]), v.py(q.p[3 * k + b]));
    }
    g.stroke();
  }
  g.globalAlpha = 1;
  // the graph's edges j -> i between the agents as they are now
  g.strokeStyle = n > 20 ? "rgba(136, 153, 170, 0.3)" : "#89a"; g.lineWidth = 0.8;
  for (const [j, i] of sc.edges) {
    const kj = sc.agents.indexOf(j), ki = sc.agents.indexOf(i);
    if (f.p[3 * kj] === null || f.p[3 * ki] === null) continue;
    g.beginPath(); g.moveTo(v.px(f.p[3 * kj + a]), v.py(f.p[3 * kj + b]));
    g.lineTo(v.px(f.p[3 * ki + a]), v.py(f.p[3 * ki + b])); g.stroke();
  }
  for (let k = 0; k < n; k++) {
    if (f.p[3 * k] === null) continue;
    const x = v.px(f.p[3 * k + a]), y = v.py(f.p[3 * k + b]);
    const rx = v.px(f.ref[3 * k + a]), ry = v.py(f.ref[3 * k + b]);
    g.strokeStyle = g.fillStyle = COLOURS[k % 10]; g.lineWidth = 1;
    g.beginPath(); g.moveTo(rx - 4, ry - 4); g.lineTo(rx + 4, ry + 4);   // reference: x
    g.moveTo(rx - 4, ry + 4); g.lineTo(rx + 4, ry - 4); g.stroke();
    if (k === lead) g.fillRect(x - 5, y - 5, 10, 10);
    else { g.beginPath(); g.arc(x, y, 4, 0, 2 * Math.PI); g.fill(); }
    if (b === 1 && f.yaw[k] !== null) {  // heading, top view only
      g.beginPath(); g.moveTo(x, y);
      g.lineTo(x + 12 * Math.cos(f.yaw[k]), y - 12 * Math.sin(f.yaw[k])); g.stroke();
    }
    if (n <= 12) { g.fillStyle = "#222"; g.fillText("R" + sc.agents[k], x + 7, y - 7); }
  }
}

function grid(g, v, canvas, ur, vr) {
  const span = Math.max(ur[1] - ur[0], vr[1] - vr[0]);
  const step = span > 60 ? 10 : span > 20 ? 5 : span > 6 ? 1 : 0.5;
  g.strokeStyle = "#eee"; g.fillStyle = "#999"; g.lineWidth = 1; g.font = "10px sans-serif";
  for (let u = Math.ceil(ur[0] / step) * step; u <= ur[1]; u += step) {
    g.beginPath(); g.moveTo(v.px(u), 0); g.lineTo(v.px(u), canvas.height); g.stroke();
    g.fillText(+u.toFixed(1), v.px(u) + 2, canvas.height - 3);
  }
  for (let w = Math.ceil(vr[0] / step) * step; w <= vr[1]; w += step) {
    g.beginPath(); g.moveTo(0, v.py(w)); g.lineTo(canvas.width, v.py(w)); g.stroke();
    g.fillText(+w.toFixed(1), 2, v.py(w) - 2);
  }
}

function drawErrors(canvas, idx) {
  const g = canvas.getContext("2d"), sc = S.scene, f = S.frames[idx];
  const W = canvas.width, H = canvas.height, L = 44, B = 18;
  const t1 = Math.max(f.t, CHART_S), t0 = t1 - CHART_S;
  const lo = -1, hi = 4;  // log10 mm: 0.1 mm .. 10 m
  const px = (t) => L + (t - t0) / CHART_S * (W - L - 6);
  const py = (mm) => {
    const l = Math.log10(Math.max(mm, 1e-3));
    return 6 + (hi - Math.min(hi, Math.max(lo, l))) / (hi - lo) * (H - B - 6);
  };
  g.clearRect(0, 0, W, H);
  g.font = "10px sans-serif"; g.strokeStyle = "#eee"; g.fillStyle = "#777";
  for (let l = lo; l <= hi; l++) {
    g.beginPath(); g.moveTo(L, py(10 ** l)); g.lineTo(W, py(10 ** l)); g.stroke();
    g.fillText(10 ** l >= 1 ? String(10 ** l) : "0.1", 4, py(10 ** l) + 3);
  }
  for (let t = Math.ceil(t0 / 5) * 5; t <= t1; t += 5) g.fillText(String(t), px(t) - 6, H - 4);
  const ex = sc.expect;
  if (ex) {
    g.setLineDash([6, 4]);
    const results = S.status.expectations || [];
    // the judged span as the station judged it (a record's mission.yaml of a flight shortened
    // with --duration gives another start), else the scene's
    const judged = results.find((e) => e.from_s !== undefined && e.from_s !== null);
    const from = judged ? judged.from_s : ex.from_s;
    const lines = [[ex.leader_max_mm, "leader.max_mm", "leader max"],
                   [ex.formation_max_mm, "formation.max_mm", "formation max"]];
    for (const [mm, name, label] of lines) {
      if (mm === null || from >= t1) continue;
      // coloured by its verdict once the run has one, as the expectation lines below
      const result = results.find((e) => e.expectation === name);
      const pass = result ? result.pass : null;
      const colour = pass === null ? "#8c8c8c" : pass ? "#262626" : "#c62828";
      const verdict = pass === null ? "" : pass ? " (held)" : " (violated)";
      g.strokeStyle = colour; g.beginPath();
      g.moveTo(px(Math.max(t0, from)), py(mm)); g.lineTo(W, py(mm)); g.stroke();
      g.fillStyle = colour;
      g.fillText(label + " " + mm + " mm" + verdict, W - 150, py(mm) - 3);
    }
    if (from > t0 && from < t1) {
      g.strokeStyle = "#999"; g.beginPath();
      g.moveTo(px(from), 0); g.lineTo(px(from), H - B); g.stroke();
    }
    g.setLineDash([]);
  }
  let first = idx;
  while (first > 0 && S.frames[first - 1].t >= t0) first--;
  for (let k = 0; k < sc.agents.length; k++) {
    g.strokeStyle = COLOURS[k % 10]; g.lineWidth = sc.agents[k] === sc.leader ? 1.6 : 1;
    g.beginPath();
    for (let q = first; q <= idx; q++) {
      const e = S.frames[q].e[k];
      if (e !== null) g.lineTo(px(S.frames[q].t), py(e));
    }
    g.stroke();
  }
}

// the run's stop reason (red) and each expectation, green held, red violated, grey not judged
function verdicts(st) {
  const lines = st.reason ? [["bad", st.reason]] : [];
  for (const e of st.expectations || []) {
    const sign = e.expectation === "min_separation_m" ? ">=" : "<=";
    const measured = e.measured === null ? "-" : e.measured.toFixed(3);
    const [cls, word] = e.pass === null ? ["unjudged", "not judged"]
      : e.pass ? ["ok", "ok"] : ["bad", "VIOLATED"];
    lines.push([cls, `expect ${e.expectation} ${sign} ${e.bound} ${e.unit}: ` +
                     `${measured} (${word})`]);
  }
  const key = JSON.stringify(lines), box = $("reason");
  if (box.dataset.key === key) return;
  box.dataset.key = key;
  box.replaceChildren(...lines.map(([cls, text]) => {
    const div = document.createElement("div");
    div.className = cls; div.textContent = text;
    return div;
  }));
}

function header(f, idx) {
  $("time").textContent = f.t.toFixed(2);
  const st = S.status, phase = $("phase");
  const bad = !["starting", "flying", "finished", "replay", "unknown"].includes(st.phase);
  phase.textContent = st.phase + (st.link ? " (" + st.link + ")" : "");
  phase.className = "phase " + (bad ? "failed" : st.phase);
  let rtf = "-";
  if (S.scene.mode === "replay") {
    // the flight's own pace (first to last setpoint); the run's wall time also holds the
    // start-up and the first compile, so it is only the fallback, and says so
    const pace = st.flight_pace;
    if (pace) {
      rtf = `${pace.factor.toFixed(2)} (recorded flight: ${pace.mission_s.toFixed(1)} s ` +
            `in ${pace.wall_s.toFixed(1)} s wall)`;
    } else if (st.wall_time_s) {
      rtf = (S.range[1] / st.wall_time_s).toFixed(2) + " (recorded run, start-up included)";
    }
  } else if (f.w !== null) {
    let k = idx;
    while (k > 0 && S.frames[k - 1].w !== null && f.w - S.frames[k].w < 1) k--;
    const q = S.frames[k];
    if (f.w > q.w) rtf = ((f.t - q.t) / (f.w - q.w)).toFixed(2);
  }
  $("rtf").textContent = rtf;
  $("timing").textContent = f.tm === null ? "tick: lockstep (no deadlines)"
    : `tick late ${f.tm[0]} ms, telemetry ${f.tm[1]} ms old, compute ${f.tm[2]} ms; ` +
      `${f.late} late, ${f.missed} missed`;
  verdicts(st);
  const shown = S.scene.mode === "replay" ? S.events.filter((e) => e.t <= f.t) : S.events;
  const list = $("events");
  if (list.childElementCount !== shown.length) {
    list.replaceChildren(...shown.map((e) => {
      const li = document.createElement("li");
      li.textContent = `${e.t.toFixed(2)} ${e.text}`;
      if (/fail|lost|degraded|violat|interrupt|refus/i.test(e.text)) li.className = "bad";
      return li;
    }));
    list.scrollTop = list.scrollHeight;
  }
  if (S.range) $("scrub").value = 1000 * (f.t - S.range[0]) / Math.max(1e-9, S.range[1] - S.range[0]);
}

start();

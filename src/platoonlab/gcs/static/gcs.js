// platoonlab GCS page: draws what /ws pushes, sends commands to /api/command.
// Plain JavaScript, no library, no network access beyond the page's own server.
// Access: the URL the GCS prints carries the launch's token in its fragment (#token=...),
// which is never sent to the server; it is kept in this tab's sessionStorage and sent in
// the X-GCS-Token header of every request and as a WebSocket subprotocol.
"use strict";

// Snapshot modes are VehicleMode labels ("cacc") or "lost"; the page prints them in capitals.
const MODE_COLORS = {
  leader: "#2f6fde", cacc: "#1f9d55", acc: "#d98b00", stop: "#6b7585",
  estop: "#d64541", fault: "#8b0000", lost: "#111111", idle: "#9aa3b1", stopped: "#4a8f68",
};
const LINE_COLORS = ["#2f6fde", "#d64541", "#1f9d55", "#d98b00", "#8e44ad", "#16a2b8",
  "#c0398b", "#7f8c3a", "#34495e", "#e67e22"];
const WINDOW = 30.0;          // rolling plot window [s, platform time]
const RECONNECT_MAX = 2000;   // longest wait before reconnecting [ms]

const state = {
  ws: null, snapshot: null, commands: new Set(), series: [], lastT: null,
  reconnectDelay: 250, gainsBuilt: false, targetsBuilt: 0, seeking: false,
  received: [],  // the newest pushes, {seq, snapshot} (for people and tests to inspect)
  connections: 0,
};
window.gcs = state;
const KEEP_RECEIVED = 50;

const TOKEN_KEY = "platoonlab-gcs-token";
const TOKEN = takeToken();

// The token from the address (#token=... or ?token=...), else the one this tab kept; the
// address bar is cleaned so that the token is not left in it, in history or a bookmark.
function takeToken() {
  const fromUrl = new URLSearchParams(location.hash.slice(1)).get("token") ||
    new URLSearchParams(location.search).get("token");
  if (fromUrl) {
    sessionStorage.setItem(TOKEN_KEY, fromUrl);
    history.replaceState(null, "", location.pathname);
  }
  return sessionStorage.getItem(TOKEN_KEY) || "";
}

const $ = (id) => document.getElementById(id);
const GAP_BREAK = 1.0;        // a plot line breaks where samples are further apart [s]
function fmt(x, digits = 2) {
  if (x === null || x === undefined) return "—";
  const text = x.toFixed(digits);
  return Number(text) === 0 ? (0).toFixed(digits) : text;  // no "-0.00"
}

// ------------------------------------------------------------------ connection
function connect() {
  const proto = location.protocol === "https:" ? "wss" : "ws";
  const ws = new WebSocket(`${proto}://${location.host}/ws`,
    ["platoonlab.gcs", `platoonlab.token.${TOKEN}`]);
  state.ws = ws;
  let opened = false;
  ws.onopen = () => {
    opened = true;
    state.reconnectDelay = 250;
    state.connections += 1;
    setConn(true);
  };
  ws.onmessage = (ev) => {
    const msg = JSON.parse(ev.data);
    if (msg.type === "hello") onHello(msg);
    else if (msg.type === "snapshot") onSnapshot(msg);
  };
  ws.onclose = () => {
    setConn(false);
    if (!opened) checkAccess();
    setTimeout(connect, state.reconnectDelay);
    state.reconnectDelay = Math.min(RECONNECT_MAX, state.reconnectDelay * 2);
  };
  ws.onerror = () => ws.close();
}

// A refused handshake does not tell the page why: ask the API, and say so if it is the token.
async function checkAccess() {
  try {
    const res = await fetch("/api/snapshot", { headers: { "X-GCS-Token": TOKEN } });
    if (res.status === 401 || res.status === 403) {
      const msg = $("message");
      msg.textContent = (await res.json()).error;
      msg.className = "error";
    }
  } catch (err) { /* the server is away: reconnecting says so */ }
}

function setConn(up) {
  const el = $("conn");
  el.textContent = up ? "connected" : "reconnecting…";
  el.className = "badge " + (up ? "conn-up" : "conn-down");
  document.body.dataset.connected = up ? "1" : "0";
}

function onHello(msg) {
  state.commands = new Set(msg.commands);
  document.querySelectorAll("[data-command]").forEach((b) => {
    b.disabled = !state.commands.has(b.dataset.command);
  });
  state.series = [];
  state.lastT = null;
  for (const h of msg.history) addSample(h);
}

function onSnapshot(msg) {
  const s = msg.snapshot;
  state.snapshot = s;
  state.received.push({ seq: msg.seq, snapshot: s });
  if (state.received.length > KEEP_RECEIVED) state.received.shift();
  addSample({
    t: s.t,
    v: s.vehicles.map((v) => v.v),
    a: s.vehicles.map((v) => v.a),
    e: s.vehicles.map((v) => v.spacing_error),
  });
  $("clients").textContent = `${msg.clients} browser${msg.clients === 1 ? "" : "s"}`;
  render(s);
}

// ------------------------------------------------------------------ history
function addSample(h) {
  if (h.t === null) return;
  if (state.lastT !== null && h.t < state.lastT - 1e-9) state.series = [];  // replay seek
  if (state.lastT !== null && h.t === state.lastT && state.series.length) return;
  state.series.push(h);
  state.lastT = h.t;
  const t0 = h.t - WINDOW;
  while (state.series.length && state.series[0].t < t0) state.series.shift();
}

// ------------------------------------------------------------------ rendering
function render(s) {
  document.body.classList.toggle("replay", s.source === "replay");
  $("source").textContent = s.source === "replay" ? "replay" : "live";
  $("time").textContent = fmt(s.t, 1);
  const run = $("run-state");
  run.textContent = s.started ? "running" : "not started";
  run.className = "badge" + (s.started ? " run-on" : "");
  const rec = $("rec-state");
  rec.textContent = s.recording ? "● recording" : "not recording";
  rec.className = "badge" + (s.recording ? " rec-on" : "");
  buildGains(s);
  renderVehicles(s);
  renderLinks(s);
  renderAlarms(s);
  if (s.replay) renderReplay(s.replay);
  drawStrip($("strip"), s);
  drawPlot($("plot-v"), "v");
  drawPlot($("plot-a"), "a");
  drawPlot($("plot-e"), "e");
}

function modeSpan(mode) {
  const color = MODE_COLORS[mode] || "#9aa3b1";
  return `<span class="mode" style="background:${color}">${mode.toUpperCase()}</span>`;
}

function maneuverTag(v) {
  // the lane and maneuver phase of a vehicle in a [[maneuvers]] run (none otherwise)
  const lane = v.lane ? ' <span class="lane">lane 1</span>' : "";
  const phase = v.phase && v.phase !== "platoon" ? ` <span class="phase">${v.phase}</span>` : "";
  return lane + phase;
}

function renderVehicles(s) {
  const rows = s.vehicles.map((v) => {
    const hb = v.heartbeat_age === null ? "never" : `${fmt(v.heartbeat_age, 1)} s ago`;
    const cls = v.mode === "lost" ? "lost" : "";
    return `<tr data-index="${v.index}" data-mode="${v.mode}" class="${cls}">` +
      `<td>${v.index}</td><td>${modeSpan(v.mode)}${maneuverTag(v)}</td>` +
      `<td class="p">${fmt(v.p)}</td>` +
      `<td class="v">${fmt(v.v)}</td><td class="a">${fmt(v.a)}</td>` +
      `<td class="gap">${fmt(v.gap)}</td><td class="e">${fmt(v.spacing_error)}</td>` +
      `<td>${hb}</td><td class="dropped${v.dropped ? " warn" : ""}">${v.dropped}</td></tr>`;
  });
  $("vehicles").tBodies[0].innerHTML = rows.join("");
}

function renderLinks(s) {
  const body = $("links").tBodies[0];
  if (!s.links.length) {
    body.innerHTML = '<tr><td colspan="6" class="muted">no link statistics yet</td></tr>';
    return;
  }
  body.innerHTML = s.links.map((l) =>
    `<tr class="${l.stale ? "stale" : ""}" data-link="${l.sender}-${l.receiver}">` +
    `<td>${l.sender} → ${l.receiver}</td><td>${fmt(l.delay * 1e3, 1)}</td>` +
    `<td>${fmt(l.delay_mean * 1e3, 1)}</td><td>${fmt(l.loss * 100, 1)}</td>` +
    `<td>${fmt(l.age, 2)}</td><td>${l.stale ? "STALE" : "ok"}</td></tr>`).join("");
}

function renderAlarms(s) {
  const ul = $("alarms");
  ul.innerHTML = s.alarms.length
    ? s.alarms.map((a) => `<li class="alarm" data-kind="${a.kind}">${a.text}</li>`).join("")
    : '<li class="muted">none</li>';
}

function renderReplay(r) {
  $("replay-toggle").textContent = r.paused || r.ended ? "Play" : "Pause";
  $("replay-label").textContent = `${fmt(r.position, 1)} / ${fmt(r.duration, 1)} s` +
    (r.ended ? " (end)" : "");
  $("replay-path").textContent = r.path;
  const pos = $("replay-pos");
  pos.max = r.duration;
  if (!state.seeking) pos.value = r.position;
  const speed = $("replay-speed");
  if (document.activeElement !== speed) speed.value = String(r.speed);
}

function buildGains(s) {
  const names = Object.keys(s.gains || {});
  if (!state.gainsBuilt && names.length) {
    $("gain-fields").innerHTML = names.map((g) =>
      `<label>${g}<input id="gain-${g}" name="${g}" inputmode="decimal" ` +
      `value="${s.gains[g]}"></label>`).join("");
    state.gainsBuilt = true;
  }
  if (state.targetsBuilt !== s.vehicles.length) {
    const opts = ['<option value="-1">all</option>'].concat(
      s.vehicles.filter((v) => v.index > 0).map((v) => `<option value="${v.index}">${v.index}</option>`));
    $("gain-target").innerHTML = opts.join("");
    state.targetsBuilt = s.vehicles.length;
  }
}

// ------------------------------------------------------------------ canvases
function fitCanvas(canvas) {
  const ratio = window.devicePixelRatio || 1;
  const w = canvas.clientWidth, h = canvas.clientHeight;
  if (canvas.width !== Math.round(w * ratio) || canvas.height !== Math.round(h * ratio)) {
    canvas.width = Math.round(w * ratio);
    canvas.height = Math.round(h * ratio);
  }
  const ctx = canvas.getContext("2d");
  ctx.setTransform(ratio, 0, 0, ratio, 0, 0);
  ctx.clearRect(0, 0, w, h);
  return [ctx, w, h];
}

function niceStep(span, target) {
  const raw = span / target;
  const mag = Math.pow(10, Math.floor(Math.log10(raw)));
  for (const m of [1, 2, 5, 10]) if (m * mag >= raw) return m * mag;
  return 10 * mag;
}

function drawStrip(canvas, s) {
  const [ctx, w, h] = fitCanvas(canvas);
  const vs = s.vehicles.filter((v) => v.p !== null);
  const road = h * 0.55;
  ctx.fillStyle = "#e9edf2";
  ctx.fillRect(0, road - 22, w, 44);
  ctx.strokeStyle = "#c5ccd6";
  ctx.setLineDash([10, 8]);
  ctx.beginPath(); ctx.moveTo(0, road); ctx.lineTo(w, road); ctx.stroke();
  ctx.setLineDash([]);
  if (!vs.length) {
    ctx.fillStyle = "#6b7585"; ctx.font = "14px sans-serif";
    ctx.fillText("waiting for vehicle states…", 16, road - 30);
    return;
  }
  const rear = Math.min(...vs.map((v) => v.p - v.length));
  const front = Math.max(...vs.map((v) => v.p));
  const span = Math.max(front - rear, 5.0);
  const pad = span * 0.08 + 1.0;
  const x0 = rear - pad, x1 = rear + span + pad;
  const X = (p) => ((p - x0) / (x1 - x0)) * w;
  // scale ticks
  const step = niceStep(x1 - x0, 8);
  ctx.fillStyle = "#6b7585"; ctx.font = "11px sans-serif"; ctx.strokeStyle = "#c5ccd6";
  for (let p = Math.ceil(x0 / step) * step; p <= x1; p += step) {
    const x = X(p);
    ctx.beginPath(); ctx.moveTo(x, h - 18); ctx.lineTo(x, h - 12); ctx.stroke();
    if (x < w - 40) ctx.fillText(`${+p.toFixed(3)} m`, x + 2, h - 3);
  }
  // gaps
  const gapMin = s.thresholds.gap_min;
  for (const v of vs) {
    if (v.index === 0 || v.gap === null) continue;
    const pred = s.vehicles[v.index - 1];
    if (!pred || pred.p === null) continue;
    const xa = X(v.p), xb = X(pred.p - pred.length);
    const bad = v.gap < gapMin;
    ctx.strokeStyle = bad ? "#d64541" : "#7d8898";
    ctx.fillStyle = bad ? "#d64541" : "#4b5566";
    ctx.beginPath(); ctx.moveTo(xa, road + 30); ctx.lineTo(xb, road + 30); ctx.stroke();
    ctx.beginPath(); ctx.moveTo(xa, road + 25); ctx.lineTo(xa, road + 35);
    ctx.moveTo(xb, road + 25); ctx.lineTo(xb, road + 35); ctx.stroke();
    ctx.font = (bad ? "bold " : "") + "12px sans-serif";
    const label = `${v.gap.toFixed(2)} m`;
    const tw = ctx.measureText(label).width;
    ctx.fillText(label, (xa + xb) / 2 - tw / 2, road + 47);
  }
  // vehicles
  for (const v of vs) {
    const color = MODE_COLORS[v.mode] || "#9aa3b1";
    const xf = X(v.p);
    const xr = Math.min(X(v.p - v.length), xf - 12);
    ctx.fillStyle = color;
    ctx.fillRect(xr, road - 14, xf - xr, 28);
    ctx.beginPath();  // nose: driving direction
    ctx.moveTo(xf, road - 14); ctx.lineTo(xf + 8, road); ctx.lineTo(xf, road + 14); ctx.fill();
    ctx.fillStyle = "#fff"; ctx.font = "bold 12px sans-serif";
    ctx.fillText(String(v.index), xr + 3, road + 4);
    ctx.fillStyle = color; ctx.font = "bold 11px sans-serif";
    ctx.fillText(v.mode.toUpperCase(), xr, road - 28);
    ctx.fillStyle = "#4b5566"; ctx.font = "11px sans-serif";
    ctx.fillText(`${fmt(v.v, 1)} m/s`, xr, road - 18 - 22);
  }
}

function drawPlot(canvas, key) {
  const [ctx, w, h] = fitCanvas(canvas);
  const data = state.series;
  const left = 44, right = 8, top = 8, bottom = 20;
  const pw = w - left - right, ph = h - top - bottom;
  ctx.strokeStyle = "#dde2ea"; ctx.strokeRect(left, top, pw, ph);
  if (data.length < 2) return;
  const tStart = Math.max(data[0].t, data[data.length - 1].t - WINDOW), tEnd = tStart + WINDOW;
  let lo = Infinity, hi = -Infinity;
  for (const d of data) for (const y of d[key]) if (y !== null) { lo = Math.min(lo, y); hi = Math.max(hi, y); }
  if (!isFinite(lo)) return;
  if (hi - lo < 1e-6) { lo -= 0.5; hi += 0.5; }
  const m = (hi - lo) * 0.08; lo -= m; hi += m;
  const X = (t) => left + ((t - tStart) / WINDOW) * pw;
  const Y = (y) => top + (1 - (y - lo) / (hi - lo)) * ph;
  ctx.fillStyle = "#6b7585"; ctx.font = "11px sans-serif";
  const ys = niceStep(hi - lo, 4);
  for (let y = Math.ceil(lo / ys) * ys; y <= hi; y += ys) {
    ctx.strokeStyle = "#eef1f5";
    ctx.beginPath(); ctx.moveTo(left, Y(y)); ctx.lineTo(left + pw, Y(y)); ctx.stroke();
    ctx.fillText(+y.toFixed(3), 4, Y(y) + 4);
  }
  for (let t = Math.ceil(tStart / 5) * 5; t <= tEnd; t += 5) {
    ctx.fillText(`${t}s`, X(t) - 8, h - 5);
  }
  const n = data[data.length - 1][key].length;
  for (let i = 0; i < n; i++) {
    ctx.strokeStyle = LINE_COLORS[i % LINE_COLORS.length];
    ctx.lineWidth = 1.6;
    ctx.beginPath();
    let pen = false, prevT = -Infinity;
    for (const d of data) {
      const y = d[key][i];
      if (y === null || y === undefined) { pen = false; continue; }
      if (pen && d.t - prevT <= GAP_BREAK) ctx.lineTo(X(d.t), Y(y)); else ctx.moveTo(X(d.t), Y(y));
      pen = true;
      prevT = d.t;
    }
    ctx.stroke();
    ctx.fillStyle = ctx.strokeStyle;
    ctx.fillRect(left + 8 + i * 34, top + 6, 10, 3);
    ctx.fillText(String(i), left + 21 + i * 34, top + 11);
  }
  ctx.lineWidth = 1;
}

// ------------------------------------------------------------------ commands
async function send(body) {
  const msg = $("message");
  try {
    const res = await fetch("/api/command", {
      method: "POST",
      headers: { "Content-Type": "application/json", "X-GCS-Token": TOKEN },
      body: JSON.stringify(body),
    });
    const out = await res.json();
    msg.textContent = out.ok ? out.message : out.error;
    msg.className = out.ok ? "ok" : "error";
    return out.ok;
  } catch (err) {
    msg.textContent = `no answer from the GCS (${err})`;
    msg.className = "error";
    return false;
  }
}

document.querySelectorAll("[data-command]").forEach((b) => {
  b.addEventListener("click", () => send({ command: b.dataset.command }));
});

$("gains").addEventListener("submit", async (ev) => {
  ev.preventDefault();
  const gains = {};
  document.querySelectorAll("#gain-fields input").forEach((inp) => {
    inp.classList.remove("bad");
    if (inp.value.trim() !== "") gains[inp.name] = inp.value.trim();
  });
  const ok = await send({ command: "set_gains", target: Number($("gain-target").value), gains });
  if (!ok) {
    const text = $("message").textContent;
    document.querySelectorAll("#gain-fields input").forEach((inp) => {
      if (text.includes(inp.name)) inp.classList.add("bad");
    });
  }
});

$("replay-toggle").addEventListener("click", () => {
  const r = state.snapshot && state.snapshot.replay;
  send({ command: r && !r.paused && !r.ended ? "pause" : "resume" });
});
$("replay-speed").addEventListener("change", (ev) => send({ command: "speed", value: Number(ev.target.value) }));
$("replay-pos").addEventListener("input", () => { state.seeking = true; });
$("replay-pos").addEventListener("change", async (ev) => {
  await send({ command: "seek", value: Number(ev.target.value) });
  state.seeking = false;
});

window.addEventListener("resize", () => state.snapshot && render(state.snapshot));
connect();

// packtherm dashboard: the fleet table and one canvas chart per vehicle, fed by server-sent
// events from /events. Everything a vehicle sends is set as textContent or drawn on a
// canvas: no payload text ever becomes HTML.
"use strict";

const HISTORY_S = 1800;
const SCENARIO_COLOURS = { recent: "#e8590c", hold: "#2b8a3e", aggressive: "#862e9c", "heat-average": "#8c564b" };
const SPARE_COLOURS = ["#0b7285", "#5c940d", "#a61e4d", "#364fc7"];
const COLOUR = { estimate: "#1c5fb8", band: "rgba(28,95,184,0.20)", can: "#495057", limit: "#c92a2a",
  precool: "rgba(253,126,20,0.16)", grid: "#e9ecef", axis: "#495057" };

const charts = new Map(); // vehicle id -> {card, canvas, caption, legend, points, advice, forecast, limit}
const tbody = document.querySelector("#fleet tbody");
const status = document.getElementById("status");

function fixed(x, digits) {
  return typeof x === "number" && Number.isFinite(x) ? x.toFixed(digits) : "–";
}

function el(tag, className, text) {
  const e = document.createElement(tag);
  if (className) e.className = className;
  if (text !== undefined) e.textContent = text;
  return e;
}

function scenarioColour(name, i) {
  return Object.hasOwn(SCENARIO_COLOURS, name) ? SCENARIO_COLOURS[name] : SPARE_COLOURS[i % SPARE_COLOURS.length];
}

// ------------------------------------------------------------------ table

function precoolText(r) {
  if (r.recommend === undefined) return "–";
  if (!r.recommend) return "no";
  const lead = r.lead_time_s === null ? "above limit" : `lead ${r.lead_time_s} s`;
  return `COOL ${fixed(r.cooling_power_w / 1000, 1)} kW, ${lead}`;
}

function healthText(r) {
  const parts = [];
  const stale = r.stale_inputs || [];
  parts.push(stale.length ? `stale: ${stale.join(", ")}` : "inputs ok");
  parts.push(r.reset_ago_s === null || r.reset_ago_s === undefined
    ? "consistent" : `re-initialised ${r.reset_ago_s} s ago`);
  if (r.resets !== undefined) parts.push(`resets ${r.resets}`);
  if (r.repairs) parts.push(`repairs ${r.repairs}`);
  if (r.implausible) parts.push(`implausible ${r.implausible}`);
  return parts.join(" · ");
}

function cell(tr, field, text, className) {
  const td = el("td", className, text);
  td.dataset.field = field;
  tr.appendChild(td);
  return td;
}

function renderTable(table) {
  const rows = table.rows;
  tbody.replaceChildren();
  for (const r of rows) {
    const tr = el("tr");
    tr.dataset.vehicle = r.vehicle;
    if (r.stale) tr.classList.add("stale");
    else if (r.recommend) tr.classList.add("cooling");
    cell(tr, "vehicle", r.vehicle, "vehicle");
    cell(tr, "temp", `${fixed(r.temp_c, 2)} ± ${fixed(r.sigma_k, 3)}`, "num");
    cell(tr, "t60", fixed(r.t60_c, 2), "num");
    cell(tr, "t120", fixed(r.t120_c, 2), "num");
    cell(tr, "peak", r.peak_c === undefined ? "–" : `${fixed(r.peak_c, 2)} (${r.peak_in_s} s)`, "num");
    cell(tr, "precool", precoolText(r), "precool");
    const health = cell(tr, "health", healthText(r));
    if ((r.stale_inputs || []).length || r.reset_ago_s) health.classList.add("warn");
    const heard = cell(tr, "heard", `${Math.round(r.heard_ago_s)} s ago · tick ${r.tick ?? "–"}`);
    heard.appendChild(el("span", r.stale ? "badge stale" : "badge live", r.stale ? "STALE" : "live"));
    tr.addEventListener("click", () => charts.get(r.vehicle)?.card.scrollIntoView({ behavior: "smooth" }));
    tbody.appendChild(tr);
  }
  document.getElementById("empty").hidden = rows.length > 0;
  const rejected = table.rejected ? ` · ${table.rejected} payloads rejected` : " · 0 rejected";
  status.textContent = `live · ${rows.length} vehicles${rejected} · ${new Date().toLocaleTimeString()}`;
  status.classList.remove("down");
  // the chart cards follow the table's order
  const section = document.getElementById("charts");
  for (const r of rows) {
    const c = charts.get(r.vehicle);
    if (c) section.appendChild(c.card);
  }
}

// ------------------------------------------------------------------ charts

function chartFor(vehicle) {
  let c = charts.get(vehicle);
  if (c) return c;
  const card = el("div", "card");
  card.dataset.vehicle = vehicle;
  const title = el("h2", null, vehicle);
  const caption = el("div", "caption", "");
  const canvas = el("canvas");
  const legend = el("div", "legend");
  card.append(title, caption, canvas, legend);
  document.getElementById("charts").appendChild(card);
  c = { card, canvas, caption, legend, points: [], advice: [], forecast: null, limit: null };
  charts.set(vehicle, c);
  return c;
}

function merge(update) {
  const c = chartFor(update.vehicle);
  c.points.push(...update.points);
  c.advice.push(...update.advice);
  if (update.forecast) c.forecast = update.forecast;
  if (update.limit_c !== null) c.limit = update.limit_c;
  const last = c.points.length ? c.points[c.points.length - 1][1] : 0;
  const keep = (p) => p[1] >= last - HISTORY_S;
  c.points = c.points.filter(keep);
  c.advice = c.advice.filter(keep);
  draw(c);
}

function legendItem(c, colour, text, dashed) {
  const item = el("span");
  const swatch = el("i");
  swatch.style.background = dashed ? `repeating-linear-gradient(90deg, ${colour} 0 5px, transparent 5px 8px)` : colour;
  item.append(swatch, document.createTextNode(text));
  c.legend.appendChild(item);
}

function draw(c) {
  const ratio = window.devicePixelRatio || 1;
  const w = c.canvas.clientWidth || 560, h = c.canvas.clientHeight || 260;
  c.canvas.width = Math.round(w * ratio);
  c.canvas.height = Math.round(h * ratio);
  const g = c.canvas.getContext("2d");
  g.setTransform(ratio, 0, 0, ratio, 0, 0);
  g.clearRect(0, 0, w, h);
  const pts = c.points;
  const fc = c.forecast;
  const now = fc ? fc.t : (pts.length ? pts[pts.length - 1][1] : 0);
  const t0 = pts.length ? Math.max(pts[0][1], now - HISTORY_S) : now - 60;
  const t1 = now + 120;
  let lo = Infinity, hi = -Infinity;
  const see = (y) => { if (typeof y === "number" && Number.isFinite(y)) { lo = Math.min(lo, y); hi = Math.max(hi, y); } };
  for (const p of pts) { see(p[2] - (p[3] || 0)); see(p[2] + (p[3] || 0)); see(p[4]); }
  if (fc) for (const s of fc.scenarios) s.temps_c.forEach(see);
  see(c.limit);
  if (!Number.isFinite(lo)) { lo = 20; hi = 40; }
  const pad = Math.max(0.5, (hi - lo) * 0.08);
  lo -= pad; hi += pad;
  const L = 48, R = 10, T = 8, B = 24;
  const x = (t) => L + (t - t0) / (t1 - t0) * (w - L - R);
  const y = (v) => T + (hi - v) / (hi - lo) * (h - T - B);

  // grid and axes
  g.font = "12px system-ui, 'DejaVu Sans', sans-serif";
  g.fillStyle = COLOUR.axis; g.strokeStyle = COLOUR.grid; g.lineWidth = 1;
  const step = niceStep((hi - lo) / 5);
  g.textAlign = "right"; g.textBaseline = "middle";
  for (let v = Math.ceil(lo / step) * step; v <= hi; v += step) {
    g.beginPath(); g.moveTo(L, y(v)); g.lineTo(w - R, y(v)); g.stroke();
    g.fillText(`${v.toFixed(step < 1 ? 1 : 0)} °C`, L - 4, y(v));
  }
  g.textAlign = "center"; g.textBaseline = "top";
  const minutes = (t1 - t0) / 60;
  const tick = minutes > 20 ? 300 : minutes > 8 ? 120 : 60;
  for (let t = now - Math.floor((now - t0) / tick) * tick; t <= t1 + 1e-6; t += tick) {
    g.beginPath(); g.moveTo(x(t), T); g.lineTo(x(t), h - B); g.stroke();
    const m = Math.round((t - now) / 60);
    g.textAlign = x(t) > w - R - 24 ? "right" : "center";
    g.fillText(m === 0 ? "now" : `${m > 0 ? "+" : ""}${m} min`, Math.min(x(t), w - R), h - B + 4);
  }

  // pre-cool windows: each advice that recommended cooling shades until the next advice
  g.fillStyle = COLOUR.precool;
  for (let i = 0; i < c.advice.length; i++) {
    const [, t, rec] = c.advice[i];
    if (!rec) continue;
    const next = i + 1 < c.advice.length ? c.advice[i + 1][1] : t + 1;
    g.fillRect(x(t), T, Math.max(1, x(next) - x(t)), h - T - B);
  }

  // sigma band, CAN reading (steps), estimate
  if (pts.length) {
    g.fillStyle = COLOUR.band;
    g.beginPath();
    pts.forEach((p, i) => (i ? g.lineTo : g.moveTo).call(g, x(p[1]), y(p[2] + (p[3] || 0))));
    for (let i = pts.length - 1; i >= 0; i--) g.lineTo(x(pts[i][1]), y(pts[i][2] - (pts[i][3] || 0)));
    g.closePath(); g.fill();
    g.strokeStyle = COLOUR.can; g.lineWidth = 1.5;
    g.beginPath();
    let started = false, prev = null;
    for (const p of pts) {
      if (typeof p[4] !== "number") { started = false; continue; }
      if (!started) { g.moveTo(x(p[1]), y(p[4])); started = true; }
      else { g.lineTo(x(p[1]), y(prev)); g.lineTo(x(p[1]), y(p[4])); }
      prev = p[4];
    }
    g.stroke();
    g.strokeStyle = COLOUR.estimate; g.lineWidth = 2.5;
    g.beginPath();
    pts.forEach((p, i) => (i ? g.lineTo : g.moveTo).call(g, x(p[1]), y(p[2])));
    g.stroke();
  }

  // the current forecast of every scenario, from now
  const start = pts.length ? pts[pts.length - 1][2] : null;
  if (fc) {
    g.lineWidth = 2; g.setLineDash([6, 3]);
    fc.scenarios.forEach((s, i) => {
      g.strokeStyle = scenarioColour(s.scenario, i);
      g.beginPath();
      if (start !== null) g.moveTo(x(fc.t), y(start));
      s.temps_c.forEach((v, k) => (start === null && k === 0 ? g.moveTo : g.lineTo).call(g, x(fc.t + k + 1), y(v)));
      g.stroke();
    });
    g.setLineDash([]);
    g.strokeStyle = COLOUR.axis; g.lineWidth = 1;
    g.beginPath(); g.moveTo(x(fc.t), T); g.lineTo(x(fc.t), h - B); g.stroke();
  }

  // the limit
  if (typeof c.limit === "number") {
    g.strokeStyle = COLOUR.limit; g.lineWidth = 1.5; g.setLineDash([8, 4]);
    g.beginPath(); g.moveTo(L, y(c.limit)); g.lineTo(w - R, y(c.limit)); g.stroke();
    g.setLineDash([]);
    g.fillStyle = COLOUR.limit; g.textAlign = "left"; g.textBaseline = "bottom";
    g.fillText(`limit ${c.limit.toFixed(1)} °C`, L + 4, y(c.limit) - 2);
  }

  c.canvas.dataset.drawnPoints = String(pts.length);
  const first = pts.length ? pts[0][5] : null;
  c.caption.textContent = pts.length
    ? `${pts.length} estimates since tick ${first} (${Math.round((now - pts[0][1]) / 60)} min) · forecast tick ${fc ? fc.tick : "–"}`
    : "no estimate yet";
  c.legend.replaceChildren();
  legendItem(c, COLOUR.estimate, "estimate");
  legendItem(c, COLOUR.band, "± σ");
  legendItem(c, COLOUR.can, "CAN temperature");
  if (fc) fc.scenarios.forEach((s, i) => legendItem(c, scenarioColour(s.scenario, i), `forecast: ${s.scenario}`, true));
  legendItem(c, COLOUR.limit, "limit", true);
  legendItem(c, "rgba(253,126,20,0.5)", "pre-cool window");
}

function niceStep(raw) {
  const p = Math.pow(10, Math.floor(Math.log10(raw)));
  for (const m of [1, 2, 5, 10]) if (raw <= m * p) return m * p;
  return 10 * p;
}

// ------------------------------------------------------------------ events

function apply(data) {
  for (const update of data.charts) merge(update);
  renderTable(data.table);
}

const source = new EventSource("/events");
source.addEventListener("snapshot", (e) => {
  for (const c of charts.values()) c.card.remove();
  charts.clear();
  apply(JSON.parse(e.data));
});
source.addEventListener("update", (e) => apply(JSON.parse(e.data)));
source.onerror = () => {
  status.textContent = "connection to the dashboard lost: reconnecting…";
  status.classList.add("down");
};
window.addEventListener("resize", () => { for (const c of charts.values()) draw(c); });

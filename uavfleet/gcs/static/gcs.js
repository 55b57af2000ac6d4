// uavfleet ground station page: draws the state document (docs/gcs.md) in SVG, north up, in
// metres east and north of the area's origin; live updates arrive as server-sent events.
"use strict";

const SVGNS = "http://www.w3.org/2000/svg";
const R_EARTH = 6371008.8;
const settings = JSON.parse(document.getElementById("settings").textContent);
const $ = (id) => document.getElementById(id);
let view = null;      // projection of the current area
let area = null;      // the area's GeoJSON, fetched once
let lastState = null;

// The command token travels in the URL fragment (never sent to a server); keep it for this tab.
(function keepToken() {
  const m = location.hash.match(/token=([^&]+)/);
  if (m) {
    sessionStorage.setItem("gcs-token", decodeURIComponent(m[1]));
    history.replaceState(null, "", location.pathname);
  }
})();

function el(tag, attrs, parent) {
  const e = document.createElementNS(SVGNS, tag);
  for (const [k, v] of Object.entries(attrs || {})) e.setAttribute(k, v);
  if (parent) parent.appendChild(e);
  return e;
}

function clear(id) { const g = $(id); while (g.firstChild) g.removeChild(g.firstChild); return g; }

// Local tangent-plane metres (east, north) of a [lon, lat], about the grid origin.
function makeView(state) {
  const [lat0, lon0] = state.grid.origin;
  const k = Math.PI / 180;
  const toXY = (lon, lat) => [R_EARTH * (lon - lon0) * k * Math.cos(lat0 * k), R_EARTH * (lat - lat0) * k];
  const outline = area.features.find((f) => f.properties.role === "grid").geometry.coordinates[0];
  const pts = outline.map(([lon, lat]) => toXY(lon, lat));
  const xs = pts.map((p) => p[0]), ys = pts.map((p) => p[1]);
  const pad = Math.max(state.grid.cell_size_m * 2, 0.08 * (Math.max(...xs) - Math.min(...xs)));
  const box = { x0: Math.min(...xs) - pad, x1: Math.max(...xs) + pad, y0: Math.min(...ys) - pad, y1: Math.max(...ys) + pad * 1.6 };
  const svg = $("map");
  svg.setAttribute("viewBox", `${box.x0} ${-box.y1} ${box.x1 - box.x0} ${box.y1 - box.y0}`);
  svg.setAttribute("preserveAspectRatio", "xMidYMid meet");
  // SVG y grows south: draw at (x, -y).
  const p = (lon, lat) => { const [x, y] = toXY(lon, lat); return [x, -y]; };
  return { p, box, lat0, lon0, toXY, k };
}

function ring(coords) { return coords.map(([lon, lat]) => view.p(lon, lat).join(",")).join(" "); }

function niceStep(span) {
  const raw = span / 6, mag = Math.pow(10, Math.floor(Math.log10(raw)));
  for (const m of [1, 2, 5, 10]) if (raw <= m * mag) return m * mag;
  return 10 * mag;
}

function drawStatic(state) {
  view = makeView(state);
  const { box } = view;
  const w = box.x1 - box.x0, font = w / 60;
  const grid = clear("grid"), step = niceStep(Math.max(w, box.y1 - box.y0));
  for (let x = Math.ceil(box.x0 / step) * step; x <= box.x1; x += step) {
    el("line", { class: "gridline", x1: x, x2: x, y1: -box.y1, y2: -box.y0 }, grid);
    el("text", { class: "gridlabel", x: x + font * 0.2, y: -box.y0 - font * 0.3, "font-size": font }, grid).textContent = `${Math.round(x)} m`;
  }
  for (let y = Math.ceil(box.y0 / step) * step; y <= box.y1; y += step) {
    el("line", { class: "gridline", x1: box.x0, x2: box.x1, y1: -y, y2: -y }, grid);
    el("text", { class: "gridlabel", x: box.x0 + font * 0.2, y: -y - font * 0.2, "font-size": font }, grid).textContent = `${Math.round(y)} m`;
  }
  const cells = clear("cells-layer");
  for (const f of area.features) {
    if (f.properties.role !== "cell") continue;
    const poly = el("polygon", { points: ring(f.geometry.coordinates[0]), stroke: "#999", "stroke-width": 0.3 }, cells);
    poly.dataset.cell = `${f.properties.row},${f.properties.col}`;
  }
  const outline = clear("outline");
  const grd = area.features.find((f) => f.properties.role === "grid");
  el("polygon", { class: "outline", points: ring(grd.geometry.coordinates[0]) }, outline);
  const base = area.features.find((f) => f.properties.role === "base");
  if (base) {
    const [bx, by] = view.p(...base.geometry.coordinates);
    const s = state.grid.cell_size_m * 0.35;
    el("rect", { x: bx - s, y: by - s, width: 2 * s, height: 2 * s, fill: "none", stroke: "#000", "stroke-width": 1.5 }, outline);
    el("text", { x: bx + s * 1.2, y: by + s, "font-size": font, "font-weight": 700 }, outline).textContent = "H";
  }
  drawDecor(font);
  drawTiles();
}

// Scale bar (bottom left) and north arrow (top right): the map is drawn north up.
function drawDecor(font) {
  const { box } = view, g = clear("decor");
  const w = box.x1 - box.x0, len = niceStep(w) * (niceStep(w) > w / 4 ? 0.5 : 1);
  const x = box.x0 + w * 0.04, y = -box.y0 - (box.y1 - box.y0) * 0.05;
  el("rect", { x, y: y - font * 0.4, width: len, height: font * 0.4, fill: "#000" }, g);
  const bar = el("text", { x, y: y - font * 0.7, "font-size": font }, g);
  bar.textContent = `${len} m`;
  bar.id = "scale-bar";
  const nx = box.x1 - w * 0.06, ny = -box.y1 + (box.y1 - box.y0) * 0.06, a = font * 1.6;
  const arrow = el("g", { id: "north-arrow" }, g);
  el("polygon", { points: `${nx},${ny} ${nx - a / 3},${ny + a} ${nx},${ny + a * 0.75} ${nx + a / 3},${ny + a}`, fill: "#000" }, arrow);
  el("text", { x: nx - font * 0.35, y: ny + a + font * 1.1, "font-size": font }, arrow).textContent = "N";
}

// Optional map tiles (a {z}/{x}/{y} URL): each Web Mercator tile placed by its corners.
function drawTiles() {
  const g = clear("tiles");
  if (!settings.tiles) return;
  const { box, lat0, lon0, k } = view;
  const lonOf = (x) => lon0 + x / (R_EARTH * k * Math.cos(lat0 * k));
  const latOf = (y) => lat0 + y / (R_EARTH * k);
  const z = Math.max(1, Math.min(20, Math.round(Math.log2(40075016 * Math.cos(lat0 * k) / ((box.x1 - box.x0) / 3)))));
  const n = Math.pow(2, z);
  const tx = (lon) => Math.floor(((lon + 180) / 360) * n);
  const ty = (lat) => Math.floor(((1 - Math.log(Math.tan(lat * k) + 1 / Math.cos(lat * k)) / Math.PI) / 2) * n);
  const tileLon = (x) => (x / n) * 360 - 180;
  const tileLat = (y) => Math.atan(Math.sinh(Math.PI * (1 - (2 * y) / n))) / k;
  for (let x = tx(lonOf(box.x0)); x <= tx(lonOf(box.x1)); x++) {
    for (let y = ty(latOf(box.y1)); y <= ty(latOf(box.y0)); y++) {
      const [ax, ay] = view.p(tileLon(x), tileLat(y)), [bx, by] = view.p(tileLon(x + 1), tileLat(y + 1));
      const url = settings.tiles.replace("{z}", z).replace("{x}", x).replace("{y}", y);
      el("image", { href: url, x: ax, y: ay, width: bx - ax, height: by - ay, preserveAspectRatio: "none", opacity: 0.8 }, g);
    }
  }
}

function fmt(v, digits, unit) { return v === null || v === undefined ? "–" : `${Number(v).toFixed(digits)}${unit || ""}`; }

function drawState(state) {
  lastState = state;
  $("mission").textContent = `${state.mission} (${state.mode})`;
  $("coverage").textContent = `${(100 * state.coverage).toFixed(1)} %`;
  $("coverage").dataset.coverage = String(state.coverage);
  $("cells").textContent = `${state.covered_cells}/${state.free_cells}`;
  $("elapsed").textContent = fmt(state.elapsed_s, 1, " s");
  $("warning").textContent = state.warning || "";
  const colours = Object.fromEntries(state.vehicles.map((v) => [v.id, v.colour]));
  const polys = $("cells-layer").children;
  for (const poly of polys) {
    const [r, c] = poly.dataset.cell.split(",").map(Number);
    const who = state.cells[r][c];
    poly.dataset.owner = String(who);
    if (who === -2) { poly.setAttribute("fill", "#444"); poly.setAttribute("fill-opacity", 0.7); }
    else if (who === -3) { poly.setAttribute("fill", "#8b2e1f"); poly.setAttribute("fill-opacity", 0.75); }
    else if (who >= 0) { poly.setAttribute("fill", colours[who] || "#888"); poly.setAttribute("fill-opacity", 0.45); }
    else { poly.setAttribute("fill", "#fff"); poly.setAttribute("fill-opacity", 0.2); }
  }
  const cellPoly = (r, c) => $("cells-layer").querySelector(`[data-cell="${r},${c}"]`);
  const trails = clear("trails"), claims = clear("claims"), vehicles = clear("vehicles");
  const size = state.grid.cell_size_m;
  for (const v of state.vehicles) {
    if (v.trail.length > 1) {
      el("polyline", { class: "trail", stroke: v.colour, points: v.trail.map(([lat, lon]) => view.p(lon, lat).join(",")).join(" ") }, trails);
    }
    if (v.claim) {
      const poly = cellPoly(v.claim[0], v.claim[1]);
      if (poly) el("polygon", { class: "claim", stroke: v.colour, points: poly.getAttribute("points") }, claims);
    }
    if (v.lat === null) continue;
    const [x, y] = view.p(v.lon, v.lat);
    const g = el("g", { class: `vehicle${v.alive ? "" : " lost"}`, "data-id": v.id, "data-phase": v.phase }, vehicles);
    el("circle", { cx: x, cy: y, r: size * 0.3, fill: v.colour }, g);
    el("text", { x: x + size * 0.35, y: y - size * 0.3, "font-size": size * 0.45 }, g).textContent = `${v.id}`;
  }
  drawTable(state);
}

function drawTable(state) {
  const body = $("fleet").querySelector("tbody");
  const rows = state.vehicles.map((v) => {
    const tr = document.createElement("tr");
    tr.dataset.vehicle = v.id;
    const cells = [
      ["id", `● ${v.id}`], ["phase", v.phase], ["mode", v.mode || "–"],
      ["cell", v.cell ? v.cell.join(",") : "–"], ["claim", v.claim ? v.claim.join(",") : "–"],
      ["battery", fmt(v.battery_pct, 0, " %")], ["alt", fmt(v.alt_m, 1, " m")],
      ["link", v.link_age_s === null ? "–" : `${v.link_age_s.toFixed(1)} s`],
    ];
    for (const [cls, text] of cells) {
      const td = document.createElement("td");
      td.className = cls;
      td.textContent = text;
      if (cls === "id") { td.style.color = v.colour; td.classList.add("swatch"); }
      tr.appendChild(td);
    }
    const td = document.createElement("td");
    if (state.commands) {
      const b = document.createElement("button");
      b.type = "button"; b.className = "recall"; b.dataset.vehicle = v.id; b.textContent = "Recall";
      b.addEventListener("click", () => recall(v.id));
      td.appendChild(b);
    }
    tr.appendChild(td);
    return tr;
  });
  body.replaceChildren(...rows);
  $("recall-fleet").hidden = !state.commands;
}

async function recall(vehicle) {
  const who = vehicle === null ? "the whole fleet" : `vehicle ${vehicle}`;
  if (!confirm(`Recall ${who} to base?`)) return;
  let token = sessionStorage.getItem("gcs-token");
  if (!token) {
    token = prompt("Command token (printed when the station started):");
    if (!token) return;
    sessionStorage.setItem("gcs-token", token);
  }
  $("ack").textContent = `recall ${who}: sent, waiting for the acknowledgement…`;
  try {
    const r = await fetch("/api/return", {
      method: "POST",
      headers: { "Content-Type": "application/json", "X-CSRF-Token": settings.csrf, "X-GCS-Token": token },
      body: JSON.stringify({ vehicle }),
    });
    const body = await r.json();
    if (!r.ok) { $("ack").textContent = `recall ${who} refused: ${body.error}`; return; }
    const acked = body.acknowledged.join(", ") || "none";
    const missing = body.missing.length ? `; no acknowledgement from ${body.missing.join(", ")}` : "";
    $("ack").textContent = `recall ${who}: acknowledged by ${acked}${missing}`;
    $("ack").dataset.acknowledged = body.acknowledged.join(",");
  } catch (e) {
    $("ack").textContent = `recall ${who} failed: ${e}`;
  }
}

async function fetchState(t) {
  const r = await fetch(t === undefined ? "/api/state" : `/api/state?t=${t}`);
  return r.json();
}

function live() {
  const src = new EventSource("/api/events");
  src.onmessage = (e) => { drawState(JSON.parse(e.data)); $("link").textContent = "live"; $("link").className = ""; };
  src.onerror = () => { $("link").textContent = "no connection to the station (showing the last state)"; $("link").className = "stale"; };
}

function replay(state) {
  $("replay").hidden = false;
  const slider = $("slider"), dur = state.replay.duration_s;
  slider.max = dur;
  slider.value = 0;
  let timer = null, busy = false;
  const show = async () => {
    if (busy) return;
    busy = true;
    try {
      const s = await fetchState(Number(slider.value));
      drawState(s);
      $("replay-t").textContent = `${s.replay.t.toFixed(1)} / ${dur.toFixed(1)} s`;
    } finally { busy = false; }
  };
  slider.addEventListener("input", show);
  $("play").addEventListener("click", () => {
    if (timer) { clearInterval(timer); timer = null; $("play").textContent = "▶"; return; }
    if (Number(slider.value) >= dur) slider.value = 0;
    $("play").textContent = "⏸";
    timer = setInterval(() => {
      slider.value = Math.min(dur, Number(slider.value) + 1);
      show();
      if (Number(slider.value) >= dur) { clearInterval(timer); timer = null; $("play").textContent = "▶"; }
    }, 250);
  });
  $("link").textContent = "replay";
  $("link").className = "";
  show();
}

async function main() {
  $("recall-fleet").addEventListener("click", () => recall(null));
  const state = await fetchState();
  area = state.area;
  drawStatic(state);
  drawState(state);
  if (state.mode === "replay") replay(state); else live();
}

main();

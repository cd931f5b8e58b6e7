// rowsight operator console: polls the ledger's JSON API and draws it; controls send the operator's token.
// Everything is built with textContent / DOM calls (never innerHTML), and nothing is fetched from elsewhere.
"use strict";

const SVG_NS = "http://www.w3.org/2000/svg";
const POLL_MS = 1000;
const $ = (id) => document.getElementById(id);
let currentField = null;

function el(tag, attrs, text) {
  const node = tag.startsWith("svg:") ? document.createElementNS(SVG_NS, tag.slice(4)) : document.createElement(tag);
  for (const [k, v] of Object.entries(attrs || {})) node.setAttribute(k, String(v));
  if (text !== undefined) node.textContent = String(text);
  return node;
}

async function getJSON(path) {
  const sep = path.includes("?") ? "&" : "?";
  const url = currentField === null ? path : `${path}${sep}field=${encodeURIComponent(currentField)}`;
  const resp = await fetch(url, { cache: "no-store" });
  if (!resp.ok) throw new Error(`${path}: HTTP ${resp.status}`);
  return resp.json();
}

function showMessage(text, outcome) {
  const m = $("message");
  m.textContent = text;
  m.dataset.outcome = outcome;
}

function drawState(state) {
  const badge = $("status-badge");
  badge.dataset.stopped = String(state.stopped);
  badge.textContent = state.stopped ? "spraying stopped" : "spraying allowed";
  const select = $("field");
  const names = state.fields;
  if ([...select.options].map((o) => o.value).join("\u001f") !== names.join("\u001f")) {
    select.replaceChildren(...names.map((f) => el("option", { value: f }, f)));
  }
  select.value = state.field;
  if (currentField === null) currentField = state.field;
  const notice = $("notice");
  notice.hidden = state.notice === null;
  $("notice-detail").textContent = state.notice ? `${state.notice.detail || ""} (${state.notice.t_utc})` : "";
  $("camera-img").hidden = !state.camera;
  $("camera-none").hidden = state.camera;
  if (state.camera) $("camera-img").src = `/api/camera.jpg?t=${Date.now()}`;
}

function drawPlants(plants) {
  const body = $("plants").tBodies[0];
  body.replaceChildren(...plants.map((p) => {
    const row = el("tr", { "data-status": p.status, "data-id": p.id, "data-run": p.run_id });
    row.title = `run ${p.run}`;
    row.append(el("td", {}, p.run_id), el("td", {}, p.id), el("td", {}, p.kind ?? "—"),
      el("td", { class: "status" }, p.status), el("td", {}, p.x_field_m.toFixed(2)), el("td", {}, p.y_field_m.toFixed(2)));
    return row;
  }));
  drawMap(plants);
}

function drawMap(plants) {
  const svg = $("field-map");
  const W = 600, H = 300, pad = 24;
  const xs = plants.map((p) => p.x_field_m), ys = plants.map((p) => p.y_field_m);
  const m = 0.2;  // metres of margin around the plants
  const x0 = Math.min(...xs, 0) - m, x1 = Math.max(...xs, 0.5) + m, y0 = Math.min(...ys, 0) - m, y1 = Math.max(...ys, 0) + m;
  const s = Math.min((W - 2 * pad) / (x1 - x0 || 1), (H - 2 * pad) / (y1 - y0 || 1));
  const px = (x) => pad + (x - x0) * s, py = (y) => H - pad - (y - y0) * s;  // field y up
  const kids = [el("svg:line", { class: "axis", x1: pad, y1: H - pad, x2: W - pad, y2: H - pad }),
    el("svg:text", { x: pad, y: H - 6 }, `x ${x0.toFixed(1)} m`),
    el("svg:text", { x: W - pad, y: H - 6, "text-anchor": "end" }, `x ${x1.toFixed(1)} m`),
    el("svg:text", { x: 4, y: 12 }, `y ${y1.toFixed(1)} m`)];
  const counts = {};
  for (const p of plants) {
    counts[p.status] = (counts[p.status] || 0) + 1;
    const dot = el("svg:circle", { cx: px(p.x_field_m).toFixed(1), cy: py(p.y_field_m).toFixed(1),
      r: Math.max(3, p.radius_m * s).toFixed(1), class: p.status, "data-id": p.id });
    dot.append(el("svg:title", {}, `run ${p.run} plant ${p.id}: ${p.status}`));
    kids.push(dot);
  }
  svg.replaceChildren(...kids);
  $("map-counts").textContent = Object.entries(counts).map(([k, v]) => `${v} ${k}`).join(", ");
}

function drawRuns(runs) {
  $("runs").tBodies[0].replaceChildren(...runs.map((r) => {
    const row = el("tr", { "data-run": r.run_id });
    row.append(el("td", {}, r.run_id), el("td", {}, r.name), el("td", {}, r.last_frame ?? "—"),
      el("td", {}, r.stopped ? "stopped" : "running"));
    return row;
  }));
}

function drawAlarms(alarms) {
  const list = $("alarms");
  if (!alarms.length) { list.replaceChildren(el("li", { class: "none" }, "no alarms")); return; }
  list.replaceChildren(...alarms.slice().reverse().map((a) => {
    const item = el("li", { "data-name": a.name });
    item.append(el("span", { class: "name" }, a.name.replace("_", " ")), document.createTextNode(
      ` ${a.run_id === null ? "field" : "run " + a.run_id} · ${a.t_utc}${a.detail ? " · " + a.detail : ""}`));
    return item;
  }));
}

async function refresh() {
  try {
    const state = await getJSON("/api/state");
    drawState(state);
    const [plants, runs, alarms] = await Promise.all([getJSON("/api/plants"), getJSON("/api/runs"), getJSON("/api/alarms")]);
    drawPlants(plants);
    drawRuns(runs);
    drawAlarms(alarms);
    document.body.dataset.loaded = "true";
  } catch (err) {
    showMessage(`cannot read the ledger: ${err.message}`, "error");
  }
}

async function control(name) {
  const token = $("token").value.trim();
  const headers = { "Content-Type": "application/json" };
  if (token) headers.Authorization = `Bearer ${token}`;
  let resp;
  try {
    resp = await fetch(`/api/control/${name}`, { method: "POST", headers, body: JSON.stringify({ field: currentField }) });
  } catch (err) {
    showMessage(`${name}: the console did not answer (${err.message})`, "refused");
    return;
  }
  const body = await resp.json().catch(() => ({}));
  if (resp.ok) {
    showMessage(`${name}: recorded in the ledger (event ${body.event.event_id})`, "accepted");
  } else {
    showMessage(`${name} refused (HTTP ${resp.status}): ${body.detail || "no reason given"}`, "refused");
  }
  await refresh();
}

function init() {
  const hash = new URLSearchParams(location.hash.slice(1));
  if (hash.get("token")) {
    $("token").value = hash.get("token");
    history.replaceState(null, "", location.pathname + location.search);  // keep it out of the address bar
  }
  $("field").addEventListener("change", (e) => { currentField = e.target.value; refresh(); });
  $("btn-stop").addEventListener("click", () => control("stop"));
  $("btn-start").addEventListener("click", () => control("start"));
  $("btn-cart-moved").addEventListener("click", () => control("cart-moved"));
  refresh();
  setInterval(refresh, POLL_MS);
}

document.addEventListener("DOMContentLoaded", init);

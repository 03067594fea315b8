// The operator page: the grid, start / stop / return to rest, and the live state.
// It polls /api/status (state plus the events since the last poll), so no event is missed.
"use strict";

const $ = (id) => document.getElementById(id);
let selected = null;
let lastEvent = 0;
let config = null;
let busy = false;

function setMessage(text) { $("message").textContent = text || ""; }

async function post(path, body) {
  const response = await fetch(path, {
    method: "POST",
    headers: { "Content-Type": "application/json" },
    body: JSON.stringify(body || {}),
  });
  const data = await response.json().catch(() => ({}));
  if (!response.ok) {
    throw new Error(data.detail || data.error || response.statusText);
  }
  return data;
}

function buildGrid(cfg) {
  const grid = $("grid");
  grid.style.setProperty("--columns", cfg.columns);
  grid.innerHTML = "";
  const byNumber = new Map(cfg.cells.map((c) => [c.number, c]));
  for (let r = cfg.rows; r >= 1; r--) {
    for (let c = 1; c <= cfg.columns; c++) {
      const cell = byNumber.get(10 * r + c);
      const b = document.createElement("button");
      b.id = "cell-" + cell.number;
      b.textContent = String(cell.number);
      b.dataset.cell = String(cell.number);
      if (!cell.reachable) {
        b.disabled = true;
        b.title = "unreachable: " + cell.reason;
        b.setAttribute("aria-label", cell.number + " unreachable: " + cell.reason);
      } else {
        b.title = "cell " + cell.number;
      }
      b.addEventListener("click", () => selectCell(cell.number));
      grid.appendChild(b);
    }
  }
}

function selectCell(number) {
  selected = number;
  for (const b of $("grid").querySelectorAll("button")) {
    b.classList.toggle("selected", Number(b.dataset.cell) === number);
  }
  $("start").disabled = busy;
  setMessage("");
}

function flatten(object, prefix, out) {
  for (const [key, value] of Object.entries(object)) {
    const name = prefix ? prefix + "." + key : key;
    if (value !== null && typeof value === "object" && !Array.isArray(value)) {
      flatten(value, name, out);
    } else {
      out.push([name, value]);
    }
  }
  return out;
}

function renderReport(report) {
  const table = $("report");
  if (!report) { return; }
  table.innerHTML = "";
  for (const [key, value] of flatten(report, "", [])) {
    const tr = document.createElement("tr");
    const th = document.createElement("th");
    const td = document.createElement("td");
    th.textContent = key;
    td.textContent = typeof value === "number" ? Number(value.toPrecision(4)).toString()
      : typeof value === "string" ? value : JSON.stringify(value);
    td.dataset.key = key;
    tr.append(th, td);
    table.appendChild(tr);
  }
}

function render(status) {
  $("seq-state").textContent = status.state;
  $("target").textContent = status.target == null ? "-" : String(status.target);
  const hammer = $("hammer");
  hammer.textContent = status.hammer_on ? "ON" : "off";
  hammer.classList.toggle("on", !!status.hammer_on);
  $("force").textContent = status.force_n == null ? "-" : (status.force_n / 1000).toFixed(1) + " kN";
  const fault = $("fault");
  fault.textContent = status.fault || "none";
  fault.classList.toggle("fault", !!status.fault);
  $("sim-time").textContent = status.time.toFixed(2) + " s";
  busy = !!status.busy;
  $("start").disabled = busy || selected == null;
  for (const b of $("grid").querySelectorAll("button")) {
    b.classList.toggle("active", Number(b.dataset.cell) === status.target && busy);
  }
  for (const event of status.events) {
    const li = document.createElement("li");
    li.textContent = event.time.toFixed(2) + " s  " + event.kind + ": " + event.text;
    li.dataset.kind = event.kind;
    li.dataset.text = event.text;
    $("history").appendChild(li);
    lastEvent = Math.max(lastEvent, event.n);
  }
  if (status.events.length) { $("history").scrollTop = $("history").scrollHeight; }
  if (status.report) { renderReport(status.report); }
}

async function poll() {
  try {
    const response = await fetch("api/status?since=" + lastEvent);
    if (!response.ok) { throw new Error(response.statusText); }
    render(await response.json());
    $("connection").textContent = "live";
    $("connection").className = "badge live";
  } catch (err) {
    $("connection").textContent = "connection lost";
    $("connection").className = "badge lost";
  }
  setTimeout(poll, 150);
}

async function stop() {
  try { await post("api/stop", { reason: "operator stop" }); setMessage("stopped: safe hold"); }
  catch (err) { setMessage("stop: " + err.message); }
}

async function main() {
  $("stop").addEventListener("click", stop);
  document.addEventListener("keydown", (e) => { if (e.key === "Escape") { stop(); } });
  $("start").addEventListener("click", async () => {
    if (selected == null) { return; }
    try { await post("api/start", { cell: selected }); setMessage(""); }
    catch (err) { setMessage(err.message); }
  });
  $("rest").addEventListener("click", async () => {
    try { await post("api/rest"); setMessage(""); }
    catch (err) { setMessage(err.message); }
  });
  config = await (await fetch("api/config")).json();
  $("boom-name").textContent = config.boom + " at " + config.site;
  buildGrid(config);
  // ?view=0 leaves the 3-D view out (a low-power terminal; the state is all on the page)
  const wantView = new URLSearchParams(window.location.search).get("view") !== "0";
  if (config.meshcat_url && wantView) { $("meshcat").src = config.meshcat_url; }
  poll();
}

main();

// The operator page: the grid, start / stop / resume / return to rest, and the live state.
// The state is pushed by the server (server-sent events, /api/events): what the page shows is
// what the server confirmed, never what a request's reply suggests. Every request carries the
// session's CSRF token; a heartbeat tells the server the operator is there while the boom moves.
"use strict";

const $ = (id) => document.getElementById(id);
const CSRF = document.querySelector("meta[name=csrf-token]").content;
const HEARTBEAT_MS = 250;
let selected = null;
let lastEvent = 0;
let config = null;
let current = null;   // the last status the server pushed
let stream = null;
let stopSentAt = null;

function setMessage(text) { $("message").textContent = text || ""; }

async function post(path, body, keepalive) {
  const response = await fetch(path, {
    method: "POST",
    headers: { "Content-Type": "application/json", "X-CSRF-Token": CSRF },
    body: JSON.stringify(body || {}),
    credentials: "same-origin",
    keepalive: !!keepalive,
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
  setMessage("");
  updateButtons();
}

// Why Start cannot be pressed now, in plain words ("" when it can).
function startBlocked() {
  if (!current) { return "waiting for the server"; }
  if (!current.alive) { return "the control loop is not running: restart the server"; }
  if (current.hold) { return "the boom is in the safe hold: press Resume to move it back to standby first"; }
  if (current.busy) { return "the boom is busy with cell " + current.target + ": wait until it is idle"; }
  if (selected == null) { return "select a cell"; }
  return "";
}

function updateButtons() {
  const why = startBlocked();
  $("start").disabled = why !== "";
  $("start-reason").textContent = why;
  $("resume").disabled = !(current && current.hold && current.alive);
  $("rest").disabled = !(current && current.alive) || (current.busy && !current.hold);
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
  current = status;
  $("seq-state").textContent = status.state;
  $("target").textContent = status.target == null ? "-" : String(status.target);
  $("queue").textContent = status.queue.length ? status.queue.join(", ")
    : "empty (one target at a time)";
  const hold = $("hold");
  hold.textContent = status.hold ? "HOLD: valves neutral, hammer off" : "no";
  hold.classList.toggle("hold", !!status.hold);
  const badge = $("hold-badge");
  badge.textContent = status.hold ? "SAFE HOLD" : (status.busy ? "moving" : "idle");
  badge.className = "badge" + (status.hold ? " hold" : "");
  $("alive").textContent = status.alive ? "running (" + status.cycles + " cycles)" : "NOT RUNNING";
  $("loop").textContent = status.alive ? "loop alive" : "loop dead";
  $("loop").className = "badge " + (status.alive ? "ok" : "lost");
  const hammer = $("hammer");
  hammer.textContent = status.hammer_on ? "ON" : "off";
  hammer.classList.toggle("on", !!status.hammer_on);
  $("force").textContent = status.force_n == null ? "-" : (status.force_n / 1000).toFixed(1) + " kN";
  const fault = $("fault");
  fault.textContent = status.fault || "none";
  fault.classList.toggle("fault", !!status.fault);
  $("sim-time").textContent = status.time.toFixed(2) + " s";
  for (const b of $("grid").querySelectorAll("button")) {
    b.classList.toggle("active", Number(b.dataset.cell) === status.target && status.busy);
  }
  for (const event of status.events) {
    if (event.n <= lastEvent) { continue; }
    const li = document.createElement("li");
    li.textContent = event.time.toFixed(2) + " s  " + event.kind + ": " + event.text;
    li.dataset.kind = event.kind;
    li.dataset.text = event.text;
    $("history").appendChild(li);
    lastEvent = event.n;
  }
  if (status.events.length) { $("history").scrollTop = $("history").scrollHeight; }
  if (status.report) { renderReport(status.report); }
  if (status.hold && stopSentAt !== null) {
    setMessage("safe hold confirmed by the server");
    stopSentAt = null;
  }
  updateButtons();
}

function connect() {
  stream = new EventSource("api/events?since=" + lastEvent);
  stream.onopen = () => { $("connection").textContent = "live"; $("connection").className = "badge live"; };
  stream.onmessage = (e) => render(JSON.parse(e.data));
  stream.onerror = () => {
    $("connection").textContent = "connection lost";
    $("connection").className = "badge lost";
    stream.close();
    setTimeout(connect, 500);  // reconnect with the events seen so far
  };
}

function stop() {
  stopSentAt = performance.now();
  setMessage("stop sent: waiting for the server to confirm the hold");
  post("api/stop", { reason: "operator stop" }, true).catch((err) => setMessage("stop: " + err.message));
}

// A modal that says what will move; resolves true only on an explicit "Move the boom".
function confirmMove(text) {
  return new Promise((resolve) => {
    const dialog = $("confirm");
    $("confirm-text").textContent = text;
    const done = (answer) => {
      $("confirm-yes").onclick = null;
      $("confirm-no").onclick = null;
      dialog.onclose = null;
      dialog.close();
      resolve(answer);
    };
    $("confirm-yes").onclick = () => done(true);
    $("confirm-no").onclick = () => done(false);
    dialog.onclose = () => done(false);
    dialog.showModal();
  });
}

async function moveAfterConfirm(text, path, body) {
  if (!(await confirmMove(text))) { setMessage("cancelled: nothing moved"); return; }
  try { await post(path, Object.assign({ confirmed: true }, body || {})); setMessage(""); }
  catch (err) { setMessage(err.message); }
}

function heartbeat() {
  post("api/heartbeat", {}).catch(() => {});
}

async function main() {
  const stopButton = $("stop");
  // pointerdown, not click: the hold is requested as soon as the button is pressed
  stopButton.addEventListener("pointerdown", stop);
  stopButton.addEventListener("keydown", (e) => { if (e.key === "Enter" || e.key === " ") { stop(); } });
  document.addEventListener("keydown", (e) => { if (e.key === "Escape") { stop(); } });
  $("start").addEventListener("click", () => {
    if (selected == null || startBlocked()) { return; }
    const from = current && current.state === "rest" ? "unfold from rest, " : "";
    moveAfterConfirm(
      "Start on cell " + selected + ": the boom will " + from + "move above cell " + selected +
      ", lower the hammer onto the rock and break it, then return to standby.",
      "api/start", { cell: selected });
  });
  $("resume").addEventListener("click", () => moveAfterConfirm(
    "Resume: the boom will leave the safe hold and move from where it stands back to standby.",
    "api/resume"));
  $("rest").addEventListener("click", () => moveAfterConfirm(
    "Return to rest: the boom will " + (current && current.hold ? "leave the safe hold, " : "") +
    "move to standby and fold to its rest pose.", "api/rest"));
  config = await (await fetch("api/config", { credentials: "same-origin" })).json();
  $("boom-name").textContent = config.boom + " at " + config.site;
  buildGrid(config);
  // ?view=0 leaves the 3-D view out (a low-power terminal; the state is all on the page)
  const wantView = new URLSearchParams(window.location.search).get("view") !== "0";
  if (config.meshcat_url && wantView) { $("meshcat").src = config.meshcat_url; }
  connect();
  heartbeat();
  setInterval(heartbeat, HEARTBEAT_MS);
}

main();

// The autopilot panel: the latest scan's detections and the target waiting for a decision.
// Approve (it moves the boom: confirmed in the dialog) or skip; each decision carries the
// one-time ticket the server gave with the target, so a decision is made once. STOP (the
// header's button, operator.js) stops the autopilot too.
"use strict";

const AP_POLL_MS = 300;
let apPending = null;

function renderAutopilot(state) {
  $("ap-state").textContent = state.state + (state.moving ? " (moving)" : "") + (state.error ? ": " + state.error : "");
  const scan = state.scan || {};
  $("ap-scan").textContent = scan.points == null ? "-" :
    scan.points + " points at " + Number(scan.time_s).toFixed(1) + " s" + (scan.usable ? "" : " (unusable: nothing moves)");
  const list = $("ap-rocks");
  list.innerHTML = "";
  for (const rock of scan.rocks || []) {
    const li = document.createElement("li");
    li.dataset.track = String(rock.track);
    li.dataset.status = rock.status;
    li.textContent = "rock " + rock.track + ": " + rock.status.replace("_", " ") + ", " +
      rock.extents_m.map((v) => v.toFixed(2)).join(" x ") + " m";
    list.appendChild(li);
  }
  apPending = state.pending;
  const p = state.pending;
  $("ap-pending").textContent = p ? "target: rock " + p.track + " at " + JSON.stringify(p.point_m) + " m" : "no target waiting";
  $("ap-pending").dataset.track = p ? String(p.track) : "";
  $("ap-approve").disabled = !p;
  $("ap-skip").disabled = !p;
  if (state.report) { renderReport(state.report.summary); }
}

async function pollAutopilot() {
  try {
    const response = await fetch("api/autopilot", { credentials: "same-origin" });
    if (response.ok) { renderAutopilot(await response.json()); }
  } catch (err) { /* the connection badge says it */ }
  setTimeout(pollAutopilot, AP_POLL_MS);
}

async function decide(path, pending, confirmed) {
  try {
    await post(path, { track: pending.track, ticket: pending.ticket, confirmed: confirmed });
    setMessage("");
  } catch (err) { setMessage(err.message); }
}

async function startAutopilotPanel() {
  const cfg = await (await fetch("api/config", { credentials: "same-origin" })).json();
  if (!cfg.autopilot) { return; }
  $("autopilot").hidden = false;
  $("ap-approve").addEventListener("click", async () => {
    const p = apPending;
    if (!p) { return; }
    if (!(await confirmMove("Approve rock " + p.track + ": the boom will move above " + JSON.stringify(p.point_m) +
      ", lower the hammer onto the rock and break it, then return to standby."))) {
      setMessage("cancelled: nothing moved");
      return;
    }
    decide("api/autopilot/approve", p, true);
  });
  $("ap-skip").addEventListener("click", () => { if (apPending) { decide("api/autopilot/skip", apPending, false); } });
  pollAutopilot();
}

startAutopilotPanel();

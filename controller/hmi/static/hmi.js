"use strict";
// The controller's web HMI: status from /api/stream (server-sent events), actions to /api/action.
const $ = (id) => document.getElementById(id);
const trend = { t: [], bit: [], top: [], set: [] };
const TREND_S = 60;

function fmt(value, digits) {
  return value === null || value === undefined ? "-" : Number(value).toFixed(digits);
}

function show(status) {
  $("bit-speed").textContent = fmt(status.bit_speed, 2);
  $("bit-speed-source").textContent = status.bit_speed_source || "";
  $("top-drive-speed").textContent = fmt(status.top_drive_speed, 2);
  $("top-drive-command").textContent = fmt(status.top_drive_command, 2);
  $("command-source").textContent = status.command_source || "";
  $("setpoint-request").textContent = fmt(status.setpoint_request, 2);
  $("setpoint-applied").textContent = fmt(status.setpoint_applied, 2);
  $("ssi").textContent = fmt(status.ssi, 3);
  $("stick-fraction").textContent = status.stick_fraction === null || status.stick_fraction === undefined
    ? "-" : (100 * status.stick_fraction).toFixed(1) + " %";
  $("floor").textContent = fmt(status.stick_slip_floor_rad_s, 2);
  $("max-wob").textContent = status.max_wob_for_request_n === null || status.max_wob_for_request_n === undefined
    ? "any" : (status.max_wob_for_request_n / 1000).toFixed(1);
  $("law").textContent = status.law || "-";
  $("clock-offset").textContent = fmt(status.clock_offset_s, 3);
  $("state").textContent = status.state || "-";
  $("state").className = "state-" + status.state;
  $("state-reason").textContent = status.state_reason ? "(" + status.state_reason + ")" : "";
  for (const el of document.querySelectorAll(".unit")) el.textContent = status.units || "";
  const mwd = status.mwd_age_s === null || status.mwd_age_s === undefined ? "never" : status.mwd_age_s.toFixed(2) + " s ago";
  $("link").textContent = "t = " + fmt(status.t_s, 1) + " s, MWD sample " + mwd;
  const body = $("alarms").querySelector("tbody");
  body.replaceChildren(...(status.alarms || []).map((a) => {
    const row = document.createElement("tr");
    row.className = a.state;
    for (const text of [a.severity, a.name, a.state, fmt(a.raised_s, 1), a.message]) {
      const cell = document.createElement("td");
      cell.textContent = text;
      row.appendChild(cell);
    }
    const cell = document.createElement("td");
    if (!a.acknowledged) {
      const button = document.createElement("button");
      button.textContent = "Acknowledge";
      button.addEventListener("click", () => post("/api/action", { acknowledge: a.name }));
      cell.appendChild(button);
    }
    row.appendChild(cell);
    return row;
  }));
  if (status.operator && status.operator.last_event) $("last-event").textContent = status.operator.last_event;
  remember(status);
}

function remember(status) {
  if (status.t_s === undefined) return;
  trend.t.push(status.t_s); trend.bit.push(status.bit_speed);
  trend.top.push(status.top_drive_speed); trend.set.push(status.setpoint_applied);
  while (trend.t.length && trend.t[0] < status.t_s - TREND_S) {
    for (const key of Object.keys(trend)) trend[key].shift();
  }
  draw();
}

function draw() {
  const canvas = $("trend"), ctx = canvas.getContext("2d");
  ctx.clearRect(0, 0, canvas.width, canvas.height);
  const values = [...trend.bit, ...trend.top, ...trend.set].filter((v) => v !== null && v !== undefined);
  if (!values.length) return;
  const hi = Math.max(...values) * 1.1 + 1e-9, t1 = trend.t[trend.t.length - 1], t0 = t1 - TREND_S;
  const x = (t) => (t - t0) / TREND_S * canvas.width, y = (v) => canvas.height * (1 - v / hi);
  for (const [key, colour] of [["set", "#888"], ["top", "#fc6"], ["bit", "#6cf"]]) {
    ctx.strokeStyle = colour; ctx.beginPath();
    trend[key].forEach((v, i) => { if (v !== null && v !== undefined) ctx.lineTo(x(trend.t[i]), y(v)); });
    ctx.stroke();
  }
}

async function post(path, body) {
  const response = await fetch(path, {
    method: "POST", headers: { "Content-Type": "application/json" }, body: JSON.stringify(body),
  });
  const text = await response.text();
  $("message").textContent = response.ok ? (JSON.parse(text).queued || "") : text;
  return response;
}

$("login-form").addEventListener("submit", async (event) => {
  event.preventDefault();
  const response = await post("/api/login", { user: $("user").value, password: $("password").value });
  if (response.ok) { $("who").textContent = "logged in as " + $("user").value; $("password").value = ""; }
});
$("setpoint-form").addEventListener("submit", (event) => {
  event.preventDefault();
  post("/api/action", { setpoint: Number($("setpoint-input").value) });
});
$("engage").addEventListener("click", () => post("/api/action", { engage: true }));
$("hand-back").addEventListener("click", () => post("/api/action", { engage: false }));
$("acknowledge-all").addEventListener("click", () => post("/api/action", { acknowledge: "all" }));

const source = new EventSource("/api/stream");
source.onmessage = (event) => show(JSON.parse(event.data));
source.onerror = () => { $("link").textContent = "no connection to the controller"; };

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
  drawMap(status);
}

function remember(status) {
  keep(status);
  draw(status.units);
}

// one status into the trend's last minute (a repeated or older one is left out)
function keep(status) {
  if (status.t_s === undefined || status.t_s === null) return;
  if (trend.t.length && status.t_s <= trend.t[trend.t.length - 1]) return;
  trend.t.push(status.t_s); trend.bit.push(status.bit_speed);
  trend.top.push(status.top_drive_speed); trend.set.push(status.setpoint_applied);
  while (trend.t.length && trend.t[0] < status.t_s - TREND_S) {
    for (const key of Object.keys(trend)) trend[key].shift();
  }
}

// 1, 2 or 5 times a power of ten: about five steps from 0 to hi
function niceStep(hi) {
  const rough = hi / 5, power = Math.pow(10, Math.floor(Math.log10(rough)));
  for (const m of [1, 2, 5, 10]) if (m * power >= rough) return m * power;
  return 10 * power;
}

const SVG = "http://www.w3.org/2000/svg";
const PLOT = { left: 56, right: 890, top: 10, bottom: 205 };

function svgText(parent, x, y, text, cls, anchor) {
  const el = document.createElementNS(SVG, "text");
  el.setAttribute("x", x); el.setAttribute("y", y); el.setAttribute("class", cls);
  el.setAttribute("text-anchor", anchor);
  el.textContent = text;
  parent.appendChild(el);
}

// 0 to a round top above top, and its step
function niceScale(top) {
  const step = niceStep(top);
  return [step * Math.ceil(top / step), step];
}

// 0 to hi in steps of step: place(value, its text) for each tick
function ticks(hi, step, place) {
  const digits = step < 1 ? Math.ceil(-Math.log10(step)) : 0;
  for (let v = 0; v <= hi + step / 2; v += step) place(v, v.toFixed(digits));
}

// the y axis of a plot: a grid line and a tick at each step, and its label turned upright
function yAxis(axes, hi, step, y, text) {
  ticks(hi, step, (v, tick) => {
    const grid = document.createElementNS(SVG, "line");
    grid.setAttribute("x1", PLOT.left); grid.setAttribute("x2", PLOT.right);
    grid.setAttribute("y1", y(v)); grid.setAttribute("y2", y(v)); grid.setAttribute("class", "grid");
    axes.appendChild(grid);
    svgText(axes, PLOT.left - 6, y(v) + 4, tick, "y-tick", "end");
  });
  const label = document.createElementNS(SVG, "text");
  label.setAttribute("class", "y-label");
  label.setAttribute("transform", `translate(14 ${(PLOT.top + PLOT.bottom) / 2}) rotate(-90)`);
  label.setAttribute("text-anchor", "middle");
  label.textContent = text;
  axes.appendChild(label);
}

function draw(units) {
  const values = [...trend.bit, ...trend.top, ...trend.set].filter((v) => v !== null && v !== undefined);
  if (!values.length) return;
  const [hi, step] = niceScale(Math.max(...values, 1e-9) * 1.1);
  const t1 = trend.t[trend.t.length - 1], t0 = t1 - TREND_S;
  const x = (t) => PLOT.left + (t - t0) / TREND_S * (PLOT.right - PLOT.left);
  const y = (v) => PLOT.bottom - v / hi * (PLOT.bottom - PLOT.top);
  const axes = $("trend-axes");
  axes.replaceChildren();
  yAxis(axes, hi, step, y, "speed [" + (units || "") + "]");
  for (let s = 0; s <= TREND_S; s += 15) {
    const last = s === TREND_S;
    svgText(axes, x(t0 + s), PLOT.bottom + 16, last ? "now" : (s - TREND_S) + " s", "x-tick", last ? "end" : "middle");
  }
  for (const key of ["set", "top", "bit"]) {
    const points = [];
    trend[key].forEach((v, i) => { if (v !== null && v !== undefined) points.push(x(trend.t[i]).toFixed(1) + "," + y(v).toFixed(1)); });
    $("trend-" + key).setAttribute("points", points.join(" "));
  }
}

// weight on bit [kN] against bit speed: the stick-slip boundary (the floor at each WOB),
// the side where the bit stick-slips shaded, the request and the point the rig is at
function drawMap(status) {
  const curve = status.floor_curve || [];
  if (!curve.length || !status.weight_on_bit_n) return;
  const speeds = [status.bit_speed, status.setpoint_request, ...curve.map((p) => p[1])]
    .filter((v) => v !== null && v !== undefined);
  const [xHi, xStep] = niceScale(Math.max(...speeds, 1e-9) * 1.25);
  const [yHi, yStep] = niceScale(Math.max(...curve.map((p) => p[0])) / 1000);
  const x = (v) => PLOT.left + v / xHi * (PLOT.right - PLOT.left);
  const y = (kn) => PLOT.bottom - kn / yHi * (PLOT.bottom - PLOT.top);
  const axes = $("map-axes");
  axes.replaceChildren();
  yAxis(axes, yHi, yStep, y, "WOB [kN]");
  ticks(xHi, xStep, (v, text) => svgText(axes, x(v), PLOT.bottom + 16, text, "x-tick", "middle"));
  svgText(axes, PLOT.right, PLOT.bottom - 6, "bit speed [" + (status.units || "") + "]", "x-label", "end");
  const points = curve.map((p) => x(p[1]).toFixed(1) + "," + y(p[0] / 1000).toFixed(1));
  $("map-boundary").setAttribute("points", points.join(" "));
  const last = curve[curve.length - 1], first = curve[0];
  $("map-region").setAttribute("points", [
    x(0).toFixed(1) + "," + y(first[0] / 1000).toFixed(1), ...points,
    x(0).toFixed(1) + "," + y(last[0] / 1000).toFixed(1),
  ].join(" "));
  const request = $("map-request");
  request.setAttribute("x1", x(status.setpoint_request)); request.setAttribute("x2", x(status.setpoint_request));
  request.setAttribute("y1", PLOT.top); request.setAttribute("y2", PLOT.bottom);
  const point = $("map-point");
  const here = status.bit_speed === null || status.bit_speed === undefined ? null : status.bit_speed;
  point.setAttribute("cx", here === null ? -10 : x(here));
  point.setAttribute("cy", y(status.weight_on_bit_n / 1000));
}

// the minute before the page opened, then the live stream on top of it
async function backfill() {
  try {
    const response = await fetch("/api/history");
    if (!response.ok) return;
    const history = await response.json();
    history.t_s.forEach((t, i) => keep({
      t_s: t, bit_speed: history.bit_speed[i], top_drive_speed: history.top_drive_speed[i],
      setpoint_applied: history.setpoint_applied[i],
    }));
    draw(history.units);  // once, the whole minute
  } catch (error) {
    // no history: the trend starts with the stream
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

backfill().then(() => {
  const source = new EventSource("/api/stream");
  source.onmessage = (event) => show(JSON.parse(event.data));
  source.onerror = () => { $("link").textContent = "no connection to the controller"; };
});

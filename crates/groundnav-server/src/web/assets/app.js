// groundnav live page: lists the sessions in service (GET /v1/sessions) and shows one live
// over its observer WebSocket (GET /v1/observe/{session}; the protocol is in
// crates/groundnav-server/src/observe/socket.rs and docs/guide.md, "Watching a car").
"use strict";

const $ = (id) => document.getElementById(id);

// The token: from the page's fragment (#token=...; never sent to the server), or typed into
// the form when the API answers 401; kept in this tab's session storage.
function readFragment() {
  const params = new URLSearchParams(location.hash.slice(1));
  if (params.has("token")) {
    sessionStorage.setItem("groundnav-token", params.get("token"));
    params.delete("token");
    const rest = params.toString();
    history.replaceState(null, "", location.pathname + (rest ? "#" + rest : ""));
  }
  return params.get("session");
}
const wantedSession = readFragment();
const token = () => sessionStorage.getItem("groundnav-token") || "";

$("token-form").addEventListener("submit", (e) => {
  e.preventDefault();
  sessionStorage.setItem("groundnav-token", $("token").value);
  $("token-form").hidden = true;
  refreshSessions();
});

function setStatus(text) {
  $("status").textContent = text;
}

async function api(path) {
  const headers = token() ? { Authorization: "Bearer " + token() } : {};
  const r = await fetch(path, { headers });
  if (r.status === 401) {
    $("token-form").hidden = false;
    throw new Error("the server needs its token");
  }
  if (!r.ok) throw new Error(path + ": " + r.status);
  return r.json();
}

// ---- sessions -------------------------------------------------------------------------

let watching = null; // { id, ws }

function fmtUptime(s) {
  s = Math.floor(s);
  const h = Math.floor(s / 3600), m = Math.floor((s % 3600) / 60), r = s % 60;
  return (h ? h + " h " : "") + (h || m ? m + " min " : "") + r + " s";
}

function showSessions(list) {
  const body = $("sessions").tBodies[0];
  body.replaceChildren();
  if (list.length === 0) {
    const tr = body.insertRow();
    const td = tr.insertCell();
    td.colSpan = 6;
    td.className = "muted";
    td.textContent = "no car is connected";
    return;
  }
  for (const s of list) {
    const tr = body.insertRow();
    tr.dataset.session = s.session;
    for (const text of [s.car_id, s.session, String(s.frames), fmtUptime(s.uptime_s), s.mission]) {
      tr.insertCell().textContent = text;
    }
    const button = document.createElement("button");
    button.textContent = watching && watching.id === s.session ? "watching" : "watch";
    button.disabled = !!(watching && watching.id === s.session);
    button.addEventListener("click", () => watch(s.session));
    tr.insertCell().append(button);
  }
}

async function refreshSessions() {
  try {
    const { sessions } = await api("/v1/sessions");
    showSessions(sessions);
    if (!watching && sessions.length > 0) {
      const pick = sessions.find((s) => s.session === wantedSession) || sessions[0];
      watch(pick.session);
    }
    if (!watching) setStatus(sessions.length + " session(s)");
  } catch (e) {
    setStatus(e.message);
  }
}

// ---- one session live -----------------------------------------------------------------

let info = null; // the `session` message
let mapImage = null; // the last map, one canvas pixel per cell
let mapGrid = null; // its size and origin
let drawn = 0; // the newest observation drawn (frames are decoded asynchronously)

function watch(id) {
  if (watching) watching.ws.close();
  info = null;
  mapImage = null;
  mapGrid = null;
  const proto = location.protocol === "https:" ? "wss:" : "ws:";
  const ws = new WebSocket(proto + "//" + location.host + "/v1/observe/" + encodeURIComponent(id));
  watching = { id, ws };
  ws.onopen = () => ws.send(JSON.stringify({ token: token() }));
  ws.onmessage = (ev) => {
    const msg = JSON.parse(ev.data);
    if (msg.type === "session") onSession(msg);
    else if (msg.type === "observation") onObservation(msg);
    else if (msg.type === "error") {
      if (msg.code === "unauthorized") $("token-form").hidden = false;
      setStatus(msg.message);
    } else if (msg.type === "ended") setStatus("session " + id + " ended");
  };
  ws.onclose = () => {
    if (watching && watching.ws === ws) watching = null;
  };
  setStatus("watching " + id);
}

function onSession(msg) {
  info = msg;
  $("live").hidden = false;
  $("live-car").textContent = msg.car_id;
  $("live-session").textContent = msg.session;
  $("mission").textContent = msg.mission;
}

function onObservation(o) {
  const c = o.command;
  const cmd = $("command");
  cmd.textContent =
    "seq " + o.seq + " · " + c.reason + " · steer " + signed(c.steering_rad) + " rad · speed " +
    c.speed_m_s.toFixed(3) + " m/s" + (c.stop ? " · STOP" : "");
  cmd.dataset.seq = String(o.seq);
  cmd.dataset.reason = c.reason;
  cmd.dataset.steering = c.steering_rad.toFixed(4);
  cmd.dataset.speed = c.speed_m_s.toFixed(4);
  $("reason").textContent = c.reason;
  $("goals").textContent = c.goals_reached.length ? c.goals_reached.join(", ") : "none";
  $("next-goal").textContent = c.next_goal || "—";
  for (const td of document.querySelectorAll("#latency td[data-stage]")) {
    const v = o.latency_ms ? o.latency_ms[td.dataset.stage] : null;
    td.textContent = v == null ? "—" : v.toFixed(1);
  }
  if (o.map) setMap(o.map);
  drawMap(o);
  drawFrame(o);
}

function signed(x) {
  return (x >= 0 ? "+" : "") + x.toFixed(3);
}

function bytesOf(b64) {
  const s = atob(b64);
  const out = new Uint8Array(s.length);
  for (let i = 0; i < s.length; i++) out[i] = s.charCodeAt(i);
  return out;
}

async function drawFrame(o) {
  const seq = o.seq;
  const frame = await createImageBitmap(new Blob([bytesOf(o.frame.data_base64)], { type: o.frame.media_type }));
  const mask = o.mask ? await createImageBitmap(new Blob([bytesOf(o.mask.png_base64)], { type: "image/png" })) : null;
  if (seq < drawn) return;
  drawn = seq;
  const canvas = $("frame");
  if (canvas.width !== frame.width || canvas.height !== frame.height) {
    canvas.width = frame.width;
    canvas.height = frame.height;
  }
  const g = canvas.getContext("2d");
  g.drawImage(frame, 0, 0);
  if (!mask) return;
  // The floor: the mask's opaque pixels, tinted green.
  const tint = document.createElement("canvas");
  tint.width = canvas.width;
  tint.height = canvas.height;
  const t = tint.getContext("2d");
  t.drawImage(mask, 0, 0, tint.width, tint.height);
  t.globalCompositeOperation = "source-in";
  t.fillStyle = "rgb(40, 220, 60)";
  t.fillRect(0, 0, tint.width, tint.height);
  g.globalAlpha = 0.45;
  g.drawImage(tint, 0, 0);
  g.globalAlpha = 1;
  // The free-space boundary, one point per column.
  const sx = canvas.width / o.mask.width, sy = canvas.height / o.mask.height;
  g.strokeStyle = "rgb(255, 220, 0)";
  g.lineWidth = 2;
  g.beginPath();
  o.mask.boundary_rows.forEach((row, x) => {
    const px = (x + 0.5) * sx, py = row * sy;
    if (x === 0) g.moveTo(px, py);
    else g.lineTo(px, py);
  });
  g.stroke();
}

const CELL_COLOURS = { ".": [235, 238, 242], "#": [30, 34, 44], "?": [120, 126, 138] };

function setMap(m) {
  const c = document.createElement("canvas");
  c.width = m.width;
  c.height = m.height;
  const g = c.getContext("2d");
  const img = g.createImageData(m.width, m.height);
  m.rows.forEach((row, r) => {
    for (let col = 0; col < row.length; col++) {
      const rgb = CELL_COLOURS[row[col]] || CELL_COLOURS["?"];
      const i = 4 * (r * m.width + col);
      img.data[i] = rgb[0];
      img.data[i + 1] = rgb[1];
      img.data[i + 2] = rgb[2];
      img.data[i + 3] = 255;
    }
  });
  g.putImageData(img, 0, 0);
  mapImage = c;
  mapGrid = { width: m.width, height: m.height, res: m.resolution_m, origin: m.origin_m };
}

// Room metres to map-canvas pixels: the area's south-west corner at the bottom left, north up.
function mapTransform(canvas) {
  const a = info.area;
  const w = a.max_x_m - a.min_x_m, h = a.max_y_m - a.min_y_m;
  const scale = Math.min(canvas.width / w, canvas.height / h);
  const ox = (canvas.width - w * scale) / 2, oy = (canvas.height - h * scale) / 2;
  return {
    scale,
    x: (xm) => ox + (xm - a.min_x_m) * scale,
    y: (ym) => oy + (a.max_y_m - ym) * scale,
  };
}

function drawMap(o) {
  if (!info) return;
  const canvas = $("map");
  const g = canvas.getContext("2d");
  const T = mapTransform(canvas);
  g.fillStyle = "rgb(120, 126, 138)";
  g.fillRect(0, 0, canvas.width, canvas.height);
  if (mapImage) {
    // Cell (col, row) is centred at origin + (col, height - 1 - row) * res.
    const x0 = T.x(mapGrid.origin[0] - mapGrid.res / 2);
    const y0 = T.y(mapGrid.origin[1] + (mapGrid.height - 0.5) * mapGrid.res);
    g.imageSmoothingEnabled = false;
    g.drawImage(mapImage, x0, y0, mapGrid.width * mapGrid.res * T.scale, mapGrid.height * mapGrid.res * T.scale);
  }
  g.lineWidth = 2;
  g.font = "12px system-ui, sans-serif";
  for (const [name, r] of Object.entries(info.regions)) {
    const done = o.command.goals_reached.includes(name);
    g.strokeStyle = name === o.command.next_goal ? "rgb(255, 170, 0)" : done ? "rgb(60, 170, 90)" : "rgb(90, 110, 200)";
    g.strokeRect(T.x(r.min_x_m), T.y(r.max_y_m), (r.max_x_m - r.min_x_m) * T.scale, (r.max_y_m - r.min_y_m) * T.scale);
    g.fillStyle = g.strokeStyle;
    g.fillText(name, T.x(r.min_x_m) + 3, T.y(r.max_y_m) + 13);
  }
  const line = (points, style, dash) => {
    if (points.length < 2) return;
    g.strokeStyle = style;
    g.setLineDash(dash);
    g.beginPath();
    points.forEach(([x, y], i) => (i ? g.lineTo(T.x(x), T.y(y)) : g.moveTo(T.x(x), T.y(y))));
    g.stroke();
    g.setLineDash([]);
  };
  line(o.trail_m, "rgb(40, 120, 255)", []);
  line(o.plan_m, "rgb(0, 200, 80)", [6, 4]);
  // The car: a triangle pointing along its heading.
  const { x_m, y_m, yaw_rad } = o.pose;
  const px = T.x(x_m), py = T.y(y_m), r = 9;
  const at = (a, d) => [px + d * Math.cos(a), py - d * Math.sin(a)];
  g.fillStyle = "rgb(230, 40, 40)";
  g.beginPath();
  g.moveTo(...at(yaw_rad, r * 1.4));
  g.lineTo(...at(yaw_rad + 2.5, r));
  g.lineTo(...at(yaw_rad - 2.5, r));
  g.closePath();
  g.fill();
}

refreshSessions();
setInterval(refreshSessions, 2000);

// The siamfollow operator page: live frames and state over a WebSocket, commands as
// POST /api/cmd/<command> with the MQTT command's JSON body (docs/operator.md).
"use strict";

(function () {
  const $ = (id) => document.getElementById(id);
  const CLICK_PX = 6; // a drag shorter than this is a click: a default-size box
  let pendingHeader = null; // the text header of the next binary frame
  let shown = null; // the header of the frame on screen (frame_ts, size)
  let frames = 0;
  let inControl = false;
  let paramsBuilt = false;
  let requestSeq = 0;
  let dragStart = null;

  function requestId() {
    requestSeq += 1;
    return "ui-" + Date.now().toString(36) + "-" + requestSeq.toString(36);
  }

  function fmt(value, digits, unit) {
    if (value === null || value === undefined || Number.isNaN(value)) return "-";
    return Number(value).toFixed(digits) + (unit ? " " + unit : "");
  }

  // ---- the live link ------------------------------------------------------------

  function connect() {
    const scheme = location.protocol === "https:" ? "wss" : "ws";
    const ws = new WebSocket(scheme + "://" + location.host + "/ws");
    ws.binaryType = "blob";
    let ping = null;
    ws.onopen = () => {
      setLink(true);
      ping = setInterval(() => ws.readyState === 1 && ws.send("ping"), 5000);
    };
    ws.onmessage = (event) => {
      if (typeof event.data === "string") {
        const msg = JSON.parse(event.data);
        if (msg.type === "frame") pendingHeader = msg;
        else if (msg.type === "state") showState(msg);
      } else if (pendingHeader !== null) {
        showFrame(event.data, pendingHeader);
        pendingHeader = null;
      }
    };
    ws.onclose = () => {
      clearInterval(ping);
      setLink(false);
      setTimeout(connect, 1000);
    };
  }

  function setLink(up) {
    const el = $("link");
    el.textContent = up ? "live" : "offline";
    el.className = "badge " + (up ? "ok" : "bad");
  }

  function showFrame(blob, header) {
    const img = $("live");
    const url = URL.createObjectURL(blob);
    img.onload = () => URL.revokeObjectURL(url);
    img.src = url;
    if (shown === null || shown.width_px !== header.width_px) {
      shown = header;
      fitImage();
    }
    shown = header;
    frames += 1;
    $("stage").dataset.frames = String(frames);
    $("waiting").hidden = true;
  }

  // The image as large as its column allows, and short enough that the buttons stay in view.
  function fitImage() {
    if (shown === null) return;
    const column = $("stage").parentElement.clientWidth;
    const tallest = Math.max(200, window.innerHeight - 190);
    const width = Math.min(column, tallest * (shown.width_px / shown.height_px));
    $("live").style.width = Math.floor(width) + "px";
  }

  function showState(msg) {
    const s = msg.state;
    const tel = s.telemetry || {};
    const state = $("state");
    state.textContent = s.state;
    state.dataset.state = s.state;
    $("reason").textContent = s.reason || "-";
    $("mode").textContent = tel.flight_mode || "-";
    $("height").textContent = fmt(tel.height_m, 1, "m");
    $("range").textContent = fmt(s.range_m, 1, "m");
    $("score").textContent = s.lost ? fmt(s.score, 2) + " (LOST)" : fmt(s.score, 2);
    $("fps").textContent = fmt(s.tracker_fps, 1, "fps");
    $("battery").textContent = fmt(tel.battery_pct, 0, "%");
    showGimbal(s.gimbal);
    $("refusal").textContent = msg.last_refusal || "-";
    $("faults").textContent = String(s.fault_count || 0);
    $("vehicle").textContent = msg.vehicle_id || "";
    setControl(msg.control);
    showParams(msg.params || []);
  }

  // The gimbal's angles (pitch from the horizon, yaw from the heading) and who points it.
  function showGimbal(g) {
    if (!g) {
      $("gimbal").textContent = "-";
      $("gimbal-control").textContent = "-";
      return;
    }
    $("gimbal").textContent =
      "pitch " + fmt(g.pitch_deg, 1, "\u00b0") + ", yaw " + fmt(g.yaw_deg, 1, "\u00b0");
    let who = g.controller === "app" ? "this app" : g.controller || "nobody";
    if (g.pointing) who += " (pointing)";
    $("gimbal-control").textContent = who;
  }

  function setControl(control) {
    inControl = Boolean(control && control.you);
    const badge = $("control");
    if (inControl) {
      badge.textContent = "you have control";
      badge.className = "badge ok";
    } else if (control && control.held) {
      badge.textContent = "read-only";
      badge.className = "badge warn";
    } else {
      badge.textContent = "control free";
      badge.className = "badge";
    }
    $("readonly").hidden = inControl || !(control && control.held);
    $("take").hidden = inControl || (control && control.held);
    for (const id of ["engage", "disengage", "hold", "cancel", "apply"]) {
      $(id).disabled = !inControl;
    }
  }

  // ---- commands -----------------------------------------------------------------

  async function post(path, body) {
    const response = await fetch(path, {
      method: "POST",
      headers: { "Content-Type": "application/json" },
      credentials: "same-origin",
      body: JSON.stringify(body),
    });
    let reply;
    try {
      reply = await response.json();
    } catch (err) {
      reply = { status: "rejected", reason: "HTTP " + response.status };
    }
    return reply;
  }

  async function command(name, fields) {
    const body = Object.assign({ v: 1, request_id: requestId() }, fields || {});
    let reply;
    try {
      reply = await post("/api/cmd/" + name, body);
    } catch (err) {
      reply = { status: "rejected", reason: "no answer: " + err };
    }
    const item = document.createElement("li");
    item.className = reply.status;
    item.textContent = name + ": " + reply.status + (reply.reason ? " - " + reply.reason : "");
    const list = $("replies");
    list.prepend(item);
    while (list.children.length > 20) list.lastChild.remove();
    const last = $("replies");
    last.dataset.last = name + ":" + reply.status;
    return reply;
  }

  // ---- selecting on the image -----------------------------------------------------

  function toFrame(event) {
    const rect = $("live").getBoundingClientRect();
    return {
      x: Math.min(Math.max(event.clientX - rect.left, 0), rect.width),
      y: Math.min(Math.max(event.clientY - rect.top, 0), rect.height),
      w: rect.width,
      h: rect.height,
    };
  }

  function drawDrag(a, b) {
    const box = $("drag");
    box.hidden = false;
    box.style.left = Math.min(a.x, b.x) + "px";
    box.style.top = Math.min(a.y, b.y) + "px";
    box.style.width = Math.abs(b.x - a.x) + "px";
    box.style.height = Math.abs(b.y - a.y) + "px";
  }

  function onDown(event) {
    if (!inControl || shown === null) return;
    event.preventDefault();
    dragStart = toFrame(event);
    $("stage").setPointerCapture(event.pointerId);
    drawDrag(dragStart, dragStart);
  }

  function onMove(event) {
    if (dragStart !== null) drawDrag(dragStart, toFrame(event));
  }

  function onUp(event) {
    if (dragStart === null) return;
    const a = dragStart;
    const b = toFrame(event);
    dragStart = null;
    $("drag").hidden = true;
    const frame = shown;
    const sx = frame.width_px / a.w;
    const sy = frame.height_px / a.h;
    if (Math.abs(b.x - a.x) < CLICK_PX && Math.abs(b.y - a.y) < CLICK_PX) {
      command("select", {
        point_px: [Math.round(a.x * sx), Math.round(a.y * sy)],
        frame_ts: frame.frame_ts,
      });
      return;
    }
    const x0 = Math.floor(Math.min(a.x, b.x) * sx);
    const y0 = Math.floor(Math.min(a.y, b.y) * sy);
    const x1 = Math.min(frame.width_px, Math.ceil(Math.max(a.x, b.x) * sx));
    const y1 = Math.min(frame.height_px, Math.ceil(Math.max(a.y, b.y) * sy));
    command("select", { box_px: [x0, y0, x1 - x0, y1 - y0], frame_ts: frame.frame_ts });
  }

  // ---- controller parameters ------------------------------------------------------

  function showParams(params) {
    const holder = $("param-fields");
    if (!paramsBuilt && params.length) {
      for (const p of params) {
        const label = document.createElement("label");
        label.title = p.description;
        const name = document.createElement("span");
        name.textContent = p.name;
        const input = document.createElement("input");
        input.type = "number";
        input.step = "any";
        input.name = p.name;
        input.id = "param-" + p.name;
        if (p.min !== null) input.min = String(p.min);
        if (p.max !== null) input.max = String(p.max);
        input.addEventListener("input", () => (input.dataset.dirty = "1"));
        label.append(name, input);
        holder.append(label);
      }
      paramsBuilt = true;
    }
    for (const p of params) {
      const input = $("param-" + p.name);
      if (input && input.dataset.dirty !== "1" && document.activeElement !== input) {
        input.value = String(Number(p.value.toPrecision(6)));
      }
    }
  }

  async function applyParams(event) {
    event.preventDefault();
    const form = $("params");
    if (!form.reportValidity()) return;
    const params = {};
    for (const input of form.querySelectorAll("input[data-dirty='1']")) {
      params[input.name] = Number(input.value);
    }
    if (!Object.keys(params).length) return;
    const reply = await command("set", { params: params });
    if (reply.status === "accepted") {
      for (const input of form.querySelectorAll("input[data-dirty='1']")) {
        delete input.dataset.dirty;
      }
    }
  }

  // ---- wiring ---------------------------------------------------------------------

  window.addEventListener("DOMContentLoaded", () => {
    const stage = $("stage");
    stage.addEventListener("pointerdown", onDown);
    stage.addEventListener("pointermove", onMove);
    stage.addEventListener("pointerup", onUp);
    stage.addEventListener("pointercancel", () => {
      dragStart = null;
      $("drag").hidden = true;
    });
    $("engage").addEventListener("click", () => command("engage"));
    $("disengage").addEventListener("click", () => command("disengage"));
    $("hold").addEventListener("click", () => command("hold"));
    $("cancel").addEventListener("click", () => command("cancel"));
    $("take").addEventListener("click", () => post("/api/control", { take: true }));
    $("params").addEventListener("submit", applyParams);
    window.addEventListener("resize", fitImage);
    setControl(null);
    connect();
  });
})();

// clusterspace pilot: the page. It draws the world to scale on a canvas (every animation frame, robots
// interpolated between the states the server streams at the control rate), shows the cluster variables,
// and sends the pilot's inputs: keyboard, gamepad (Gamepad API, standard mapping) and pointer. The server
// decides everything else (limits, deadman, heartbeat, e-stop); docs/pilot.md describes the messages.
"use strict";
(() => {
  const INPUT_PERIOD = 50;      // ms between input messages while an input is held
  const HEARTBEAT_PERIOD = 100; // ms between heartbeats (the server holds after 500 ms of silence)
  const DEADZONE = 0.15;        // gamepad sticks
  const TRAIL_SECONDS = 60;
  const MIN_SCALE = 4, MAX_SCALE = 400;  // px per metre
  const ZOOM_STEP = 1.25;       // a zoom button or key
  const FIT_FILL = 0.5;         // the fitted box fills this fraction of the view's width or height ...
  const FIT_MIN = 2;            // ... and is at least this wide and high (m)
  const FIT_NEARBY = 3;         // m: the target and obstacles whose detection region comes this close count
  // The keys of each group the pilot can own (docs/pilot.md's key table), and what the help line calls it.
  const KEY_GROUP = {
    ArrowLeft: "centroid", ArrowRight: "centroid", ArrowUp: "centroid", ArrowDown: "centroid",
    KeyQ: "orientation", KeyE: "orientation",
    Equal: "shape", Minus: "shape", NumpadAdd: "shape", NumpadSubtract: "shape", KeyW: "shape", KeyS: "shape",
  };
  const GROUP_KEYS = {
    centroid: "←↑→↓ centroid · drag the ghost", orientation: "Q/E turn",
    shape: "+/− scale · 1–9 pick, W/S change a shape variable",
  };
  const GROUP_NAMES = { centroid: "the centroid", orientation: "θc", shape: "the shape" };

  const params = new URLSearchParams(location.search);
  const token = params.get("token");
  const $ = (id) => document.getElementById(id);
  const canvas = $("world");
  const ctx = canvas.getContext("2d");

  const view = {
    cx: 0, cy: 0, scale: 60, follow: true, fit: true,  // world point at the centre, px per metre
    placed: false, fitting: false,                      // the fit has placed the view; it is zooming
    toScreen(x, y) {
      return [canvas.clientWidth / 2 + (x - this.cx) * this.scale, canvas.clientHeight / 2 - (y - this.cy) * this.scale];
    },
    toWorld(px, py) {
      return [this.cx + (px - canvas.clientWidth / 2) / this.scale, this.cy - (py - canvas.clientHeight / 2) / this.scale];
    },
  };
  // What the tests (and a curious user's console) can read.
  const pilot = window.pilot = {
    hello: null, state: null, previous: null, connected: false, client: null, isPilot: false,
    fps: 0, frames: 0, sent: { input: 0, heartbeat: 0 }, replies: [], view,
  };

  // -- the connection ----------------------------------------------------------------------------------
  let socket = null;
  let received = 0;     // performance.now() of the last state
  let period = 100;     // ms between states (from the hello)
  function socketUrl() {
    const scheme = location.protocol === "https:" ? "wss:" : "ws:";
    return `${scheme}//${location.host}/ws` + (token ? `?token=${encodeURIComponent(token)}` : "");
  }
  function send(message) {
    if (socket && socket.readyState === WebSocket.OPEN) {
      socket.send(JSON.stringify(message));
      return true;
    }
    return false;
  }
  function connect() {
    socket = new WebSocket(socketUrl());
    socket.onopen = () => { pilot.connected = true; showLink(); };
    socket.onclose = () => { pilot.connected = false; showLink(); setTimeout(connect, 1000); };
    socket.onerror = () => {};  // onclose follows and reconnects
    socket.onmessage = (event) => {
      let message;
      try { message = JSON.parse(event.data); } catch (err) { return; }
      if (message.type === "hello") onHello(message);
      else if (message.type === "state") onState(message);
      else if (message.type === "pilot") { pilot.isPilot = message.pilot; showRole(); }
      else if (message.type === "error") { pilot.replies.push(message); toast(message.reason); }
    };
  }
  function showLink() {
    const el = $("link");
    el.textContent = pilot.connected ? "connected" : "disconnected";
    el.className = "badge " + (pilot.connected ? "ok" : "bad");
  }

  // -- what the server says ------------------------------------------------------------------------------
  let selected = 0;  // the shape variable W/S change
  const trails = [];
  const targetTrail = [];
  function onHello(hello) {
    pilot.hello = hello;
    pilot.client = hello.client;
    pilot.isPilot = hello.pilot;
    period = 1000 / hello.rate;
    trails.length = 0;
    targetTrail.length = 0;
    $("mission").textContent = `${hello.mission.name} (${hello.mission.type}, ${hello.cluster.name})`;
    const source = { sim: "simulation", bridge: "ROS 2 robots", replay: "replay" }[hello.source] || hello.source;
    $("source").textContent = source;
    $("source").className = "badge " + (hello.source === "bridge" ? "warn" : "");
    const rows = $("var-rows");
    rows.textContent = "";
    hello.cluster.variables.forEach((name, i) => {
      const tr = document.createElement("tr");
      tr.dataset.variable = name;
      const unit = hello.cluster.units[i] === "rad" ? "°" : "m";
      tr.innerHTML = `<td>${label(name)}</td><td class="measured">–</td><td class="desired">–</td><td class="unit">${unit}</td>`;
      // a differential-drive robot's heading in the cluster (φi) is not regulated: no desired value
      tr.classList.toggle("unregulated", !hello.holonomic && hello.cluster.headings.includes(name));
      rows.appendChild(tr);
    });
    const replay = hello.source === "replay";
    $("timeline").hidden = !replay;
    $("controls").hidden = replay;
    $("estop-box").hidden = replay;
    if (replay) {
      $("scrub").min = hello.replay.start;
      $("scrub").max = hello.replay.end;
      const rate = $("rate");
      rate.textContent = "";
      for (const r of hello.replay.rates) {
        const option = document.createElement("option");
        option.value = r; option.textContent = `${r}×`; option.selected = r === 1;
        rate.appendChild(option);
      }
    } else {
      $("speed").min = hello.speed_range[0];
      $("speed").max = hello.speed_range[1];
      $("speed").value = hello.speed;
    }
    showRole();
  }
  function label(name) {
    const greek = { theta: "θ", phi: "φ", beta: "β", alpha: "α", gamma: "γ", psi: "ψ", delta: "δ" };
    for (const [word, letter] of Object.entries(greek)) {
      if (name.startsWith(word)) return letter + name.slice(word.length);
    }
    return name;
  }
  function showRole() {
    const hello = pilot.hello;
    if (!hello) return;
    const replay = hello.source === "replay";
    $("role").textContent = replay ? "replay: nothing to drive" : (pilot.isPilot ? "you are the pilot" : "watching");
    $("claim").hidden = replay || pilot.isPilot;
  }

  function onState(state) {
    const now = performance.now();
    if (received) period = 0.8 * period + 0.2 * Math.min(1000, now - received);
    received = now;
    pilot.previous = pilot.state;
    pilot.state = state;
    if (pilot.client !== null && state.pilot !== undefined) {
      const isPilot = state.pilot === pilot.client;
      if (isPilot !== pilot.isPilot) { pilot.isPilot = isPilot; showRole(); }
    }
    const t = state.t;
    state.robots.forEach((pose, i) => {
      if (!trails[i]) trails[i] = [];
      if (pose[0] !== null) trails[i].push([t, pose[0], pose[1]]);
      while (trails[i].length && trails[i][0][0] < t - TRAIL_SECONDS) trails[i].shift();
      if (trails[i].length && trails[i][trails[i].length - 1][0] > t + 1e-9) trails[i].length = 0;  // replay seeked back
    });
    if (state.target) targetTrail.push([t, state.target[0], state.target[1]]);
    while (targetTrail.length && (targetTrail[0][0] < t - TRAIL_SECONDS || targetTrail[targetTrail.length - 1][0] > t + 1e-9)) targetTrail.shift();
    showState(state);
  }

  function fmt(value, unit) {
    if (value === null || value === undefined) return "–";
    return unit === "rad" ? (value * 180 / Math.PI).toFixed(1) : value.toFixed(3);
  }
  function showState(state) {
    const hello = pilot.hello;
    if (!hello) return;
    $("clock").textContent = `t = ${state.t.toFixed(1)} s`;
    const status = $("status");
    status.textContent = state.status;
    status.className = "badge " + (state.status === "ok" ? "ok" : (["stale", "singular", "unsafe", "stopped"].includes(state.status) ? "bad" : "warn"));
    const safety = $("safety");
    safety.textContent = state.safety;
    safety.className = "badge " + (state.safety === "ok" ? "ok" : (state.safety === "heartbeat" ? "warn" : "bad"));
    document.body.classList.toggle("estopped", !!state.estop);
    $("release").hidden = !state.estop;
    const refused = Object.values(state.rejected || {}).reduce((a, b) => a + b, 0);
    $("rejected").textContent = `${refused} refused`;
    const owned = new Set(state.owned || []);
    const shapeVariables = hello.cluster.shape_variables;
    for (const tr of $("var-rows").children) {
      const name = tr.dataset.variable;
      const unit = hello.cluster.units[hello.cluster.variables.indexOf(name)];
      tr.querySelector(".measured").textContent = fmt(state.cluster[name], unit);
      tr.querySelector(".desired").textContent = tr.classList.contains("unregulated") ? "–" : fmt(state.desired[name], unit);
      tr.classList.toggle("owned", owned.has(name));
      tr.classList.toggle("selected", name === shapeVariables[selected]);
    }
    const condition = state.condition;
    $("condition").textContent = condition === null ? "∞ (singular)" : condition.toFixed(1);
    const threshold = state.condition_threshold;
    const warnAt = state.condition_limit || 0.5 * threshold;
    const fill = $("condition-fill");
    const value = condition === null ? threshold : condition;
    fill.style.width = `${Math.min(100, 100 * value / threshold)}%`;
    fill.className = value >= threshold ? "bad" : (value >= warnAt ? "warn" : "");
    $("condition-note").textContent = value >= threshold ? "singular: commands scaled down" : (value >= warnAt ? "near a singular shape" : "");
    if (hello.source === "replay") {
      const r = state.replay;
      $("play").textContent = r.playing ? "pause" : "play";
      if (!scrubbing) $("scrub").value = state.t;
      $("replay-time").textContent = `${state.t.toFixed(1)} / ${r.end.toFixed(1)} s`;
      const inputs = state.inputs;
      $("role").textContent = inputs ? `replay · pilot: ${inputs.mode}${inputs.hold ? ", holding" : (inputs.held ? ", driving" : "")}` : "replay: nothing to drive";
    } else {
      const groups = ownedGroups(state);
      for (const button of document.querySelectorAll("button.group")) button.classList.toggle("on", groups.has(button.dataset.group));
      $("limit").textContent = state.limit ? `held back: ${limitText[state.limit] || state.limit}` : "";
      $("hold").hidden = !state.hold;
      showHelp(state, groups);
      $("speed-value").textContent = `${Math.round(state.speed * 100)} %`;
      if (document.activeElement !== $("speed")) $("speed").value = state.speed;
    }
  }
  // The help line: only the keys that act in this mode, and what the mission owns.
  function showHelp(state, groups) {
    const hello = pilot.hello;
    const keys = pilot.isPilot ? hello.groups.filter((g) => groups.has(g)).map((g) => GROUP_KEYS[g])
      : ["watching: Take control to drive"];
    if (state.hold && pilot.isPilot) keys.push("Enter start");
    $("keys").textContent = keys.join(" · ");
    $("keeps").textContent = missionOwns(groups);
  }
  function missionOwns(groups) {
    const kept = pilot.hello.groups.filter((g) => !groups.has(g));
    if (!kept.length) return "the mission owns no group: you drive them all";
    return "the mission owns " + kept.map((g) => `${GROUP_NAMES[g]} (${pilot.hello.mission_keeps[g]})`).join(", ");
  }
  function ownedGroups(state) { return new Set(state.mode === "mission" ? [] : state.mode.split("+")); }
  const limitText = {
    speed: "a robot would exceed its speed", condition: "the shape nears a singular configuration",
    separation: "two robots would come too close", singular: "singular shape",
  };

  // -- drawing -------------------------------------------------------------------------------------------
  function resize() {
    const dpr = window.devicePixelRatio || 1;
    canvas.width = Math.round(canvas.clientWidth * dpr);
    canvas.height = Math.round(canvas.clientHeight * dpr);
    ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
  }
  window.addEventListener("resize", resize);

  function lerpPoses(a, b, f) {
    if (!a || a.length !== b.length) return b;
    return b.map((p, i) => (p[0] === null || a[i][0] === null) ? p : [
      a[i][0] + (p[0] - a[i][0]) * f, a[i][1] + (p[1] - a[i][1]) * f,
      a[i][2] + Math.atan2(Math.sin(p[2] - a[i][2]), Math.cos(p[2] - a[i][2])) * f]);
  }
  function ring(x, y, r, field, style, fill) {
    const [sx, sy] = view.toScreen(x, y);
    ctx.beginPath();
    ctx.ellipse(sx, sy, r * field.nu * view.scale, r * field.xi * view.scale, 0, 0, 2 * Math.PI);
    if (fill) { ctx.fillStyle = fill; ctx.fill(); }
    if (style) { ctx.strokeStyle = style; ctx.stroke(); }
  }
  function region(x, y, field) {
    ctx.lineWidth = 1;
    ctx.setLineDash([6, 5]);
    ring(x, y, field.detection, field, "rgba(90, 90, 90, 0.7)", null);
    ctx.setLineDash([]);
    ring(x, y, field.avoidance, field, "rgba(200, 30, 30, 0.8)", "rgba(220, 60, 60, 0.18)");
  }
  function star(x, y, size) {
    const [sx, sy] = view.toScreen(x, y);
    ctx.beginPath();
    for (let k = 0; k < 10; k++) {
      const r = (k % 2 ? 0.45 : 1) * size, a = -Math.PI / 2 + k * Math.PI / 5;
      ctx.lineTo(sx + r * Math.cos(a), sy + r * Math.sin(a));
    }
    ctx.closePath();
    ctx.fillStyle = "#ffd700";
    ctx.fill();
    ctx.strokeStyle = "#111";
    ctx.lineWidth = 1.2;
    ctx.stroke();
  }
  function polygon(poses, style, width, dash) {
    const points = poses.filter((p) => p[0] !== null);
    if (points.length < 2) return;
    ctx.beginPath();
    points.forEach((p, i) => { const [sx, sy] = view.toScreen(p[0], p[1]); if (i) ctx.lineTo(sx, sy); else ctx.moveTo(sx, sy); });
    if (points.length > 2) ctx.closePath();
    ctx.strokeStyle = style;
    ctx.lineWidth = width;
    ctx.setLineDash(dash);
    ctx.stroke();
    ctx.setLineDash([]);
  }
  function grid(w, h) {
    const [x0, y1] = view.toWorld(0, 0), [x1, y0] = view.toWorld(w, h);
    let step = 1;
    while (step * view.scale < 25) step *= 5;
    ctx.lineWidth = 1;
    ctx.strokeStyle = "#e4e4df";
    ctx.beginPath();
    for (let x = Math.floor(x0 / step) * step; x <= x1; x += step) { const [sx] = view.toScreen(x, 0); ctx.moveTo(sx, 0); ctx.lineTo(sx, h); }
    for (let y = Math.floor(y0 / step) * step; y <= y1; y += step) { const [, sy] = view.toScreen(0, y); ctx.moveTo(0, sy); ctx.lineTo(w, sy); }
    ctx.stroke();
    const [ox, oy] = view.toScreen(0, 0);  // the world origin
    ctx.strokeStyle = "#c9c9c2";
    ctx.beginPath(); ctx.moveTo(ox, 0); ctx.lineTo(ox, h); ctx.moveTo(0, oy); ctx.lineTo(w, oy); ctx.stroke();
    // scale bar, top centre
    ctx.fillStyle = "#555";
    ctx.fillRect(w / 2 - step * view.scale / 2, 14, step * view.scale, 3);
    ctx.font = "12px system-ui, sans-serif";
    ctx.textAlign = "center";
    ctx.fillText(`${step} m`, w / 2, 32);
  }

  // The box (x0, y0, x1, y1, m) the fit shows: the robots and the ghost, the target, and the obstacles
  // whose detection region comes within FIT_NEARBY of them; null before anything is measured.
  function fitBox(state, hello, robots) {
    const r = hello.radius;
    const points = robots.concat(state.ghost || []).filter((p) => p[0] !== null);
    if (!points.length) return null;
    const box = [Infinity, Infinity, -Infinity, -Infinity];
    const add = (x, y, rx, ry) => {
      box[0] = Math.min(box[0], x - rx); box[1] = Math.min(box[1], y - ry);
      box[2] = Math.max(box[2], x + rx); box[3] = Math.max(box[3], y + ry);
    };
    points.forEach((p) => add(p[0], p[1], r, r));
    const [x0, y0, x1, y1] = box;
    const reach = (x, y, field) => {
      const rx = field ? field.detection * field.nu : r, ry = field ? field.detection * field.xi : r;
      if (x + rx >= x0 - FIT_NEARBY && x - rx <= x1 + FIT_NEARBY && y + ry >= y0 - FIT_NEARBY && y - ry <= y1 + FIT_NEARBY) add(x, y, rx, ry);
    };
    if (state.target) reach(state.target[0], state.target[1], hello.target_field);
    state.obstacles.forEach((o, j) => { if (o[0] !== null) reach(o[0], o[1], hello.obstacle_fields[j]); });
    return box;
  }
  function clampScale(scale) { return Math.min(MAX_SCALE, Math.max(MIN_SCALE, scale)); }

  let lastFrame = performance.now(), frameCount = 0, fpsSince = performance.now();
  function frame(now) {
    requestAnimationFrame(frame);
    const dt = Math.min(0.1, (now - lastFrame) / 1000);
    lastFrame = now;
    frameCount++;
    pilot.frames++;
    if (now - fpsSince >= 1000) {
      pilot.fps = frameCount * 1000 / (now - fpsSince);
      $("fps").textContent = `${pilot.fps.toFixed(0)} frames/s`;
      frameCount = 0; fpsSince = now;
    }
    pollGamepad();
    const w = canvas.clientWidth, h = canvas.clientHeight;
    if (canvas.width !== Math.round(w * (window.devicePixelRatio || 1))) resize();
    ctx.clearRect(0, 0, w, h);
    const state = pilot.state, hello = pilot.hello;
    const f = Math.min(1, (now - received) / Math.max(period, 1));
    const robots = state ? lerpPoses(pilot.previous && pilot.previous.robots, state.robots, f) : [];
    if (state && hello && view.follow) {
      const k = Math.min(1, 3 * dt);
      const box = view.fit ? fitBox(state, hello, robots) : null;
      const seen = robots.filter((p) => p[0] !== null);
      if (box) {
        const bx = (box[0] + box[2]) / 2, by = (box[1] + box[3]) / 2;
        const want = clampScale(Math.min(w * FIT_FILL / Math.max(box[2] - box[0], FIT_MIN),
          h * FIT_FILL / Math.max(box[3] - box[1], FIT_MIN)));
        const off = Math.log(want / view.scale);
        if (!view.placed) { view.cx = bx; view.cy = by; view.scale = want; view.placed = true; }
        view.cx += (bx - view.cx) * k; view.cy += (by - view.cy) * k;
        if (Math.abs(off) > 0.1) view.fitting = true;  // a dead band: the view does not breathe with the shape
        if (view.fitting) { view.scale *= Math.exp(off * k); view.fitting = Math.abs(off) > 0.01; }
      } else if (seen.length) {
        const mx = seen.reduce((s, p) => s + p[0], 0) / seen.length, my = seen.reduce((s, p) => s + p[1], 0) / seen.length;
        view.cx += (mx - view.cx) * k; view.cy += (my - view.cy) * k;
      }
    }
    grid(w, h);
    if (!state || !hello) return;
    // obstacles, the target and their regions
    state.obstacles.forEach((o, j) => { const field = hello.obstacle_fields[j]; if (field && o[0] !== null) region(o[0], o[1], field); });
    if (state.target && hello.target_field) region(state.target[0], state.target[1], hello.target_field);
    // trails
    ctx.lineWidth = 1.5;
    trails.forEach((trail, i) => {
      if (trail.length < 2) return;
      ctx.strokeStyle = hello.colors[i] + "88";
      ctx.beginPath();
      trail.forEach((p, k) => { const [sx, sy] = view.toScreen(p[1], p[2]); if (k) ctx.lineTo(sx, sy); else ctx.moveTo(sx, sy); });
      ctx.stroke();
    });
    if (targetTrail.length > 1) {
      ctx.strokeStyle = "rgba(0, 0, 0, 0.45)";
      ctx.setLineDash([3, 4]);
      ctx.beginPath();
      targetTrail.forEach((p, k) => { const [sx, sy] = view.toScreen(p[1], p[2]); if (k) ctx.lineTo(sx, sy); else ctx.moveTo(sx, sy); });
      ctx.stroke();
      ctx.setLineDash([]);
    }
    // the desired cluster: a ghost
    const radius = hello.radius * view.scale;
    if (state.ghost && state.ghost[0][0] !== null) {
      polygon(state.ghost, "rgba(11, 97, 164, 0.65)", 1.5, [6, 4]);
      ctx.setLineDash([4, 3]);
      ctx.lineWidth = 1.5;
      state.ghost.forEach((p, i) => {
        const [sx, sy] = view.toScreen(p[0], p[1]);
        ctx.strokeStyle = hello.colors[i] + "aa";
        ctx.beginPath(); ctx.arc(sx, sy, radius, 0, 2 * Math.PI); ctx.stroke();
      });
      ctx.setLineDash([]);
      const d = state.desired;
      if (d.xc !== null) {
        const [sx, sy] = view.toScreen(d.xc, d.yc);
        ctx.strokeStyle = dragging ? "#0b61a4" : "rgba(11, 97, 164, 0.8)";
        ctx.lineWidth = 2;
        ctx.beginPath(); ctx.moveTo(sx - 8, sy); ctx.lineTo(sx + 8, sy); ctx.moveTo(sx, sy - 8); ctx.lineTo(sx, sy + 8); ctx.stroke();
      }
    }
    if (state.target) star(state.target[0], state.target[1], Math.max(7, 0.22 * view.scale));
    // the formation and the robots
    polygon(robots, "#444", 2, []);
    robots.forEach((p, i) => {
      if (p[0] === null) return;
      const [sx, sy] = view.toScreen(p[0], p[1]);
      ctx.beginPath(); ctx.arc(sx, sy, radius, 0, 2 * Math.PI);
      ctx.fillStyle = hello.colors[i];
      ctx.fill();
      ctx.lineWidth = 1;
      ctx.strokeStyle = "#222";
      ctx.stroke();
      ctx.beginPath(); ctx.moveTo(sx, sy); ctx.lineTo(sx + radius * Math.cos(p[2]), sy - radius * Math.sin(p[2]));
      ctx.strokeStyle = "#fff"; ctx.lineWidth = 2.5; ctx.stroke();
      ctx.fillStyle = "#111";
      ctx.font = "bold 12px system-ui, sans-serif";
      ctx.textAlign = "left";
      ctx.fillText(String(i + 1), sx + radius + 2, sy - radius);
    });
  }

  // -- input ---------------------------------------------------------------------------------------------
  const keys = new Set();
  const DRIVE = new Set(Object.keys(KEY_GROUP));
  window.addEventListener("keydown", (e) => {
    if (e.target instanceof HTMLInputElement || e.target instanceof HTMLSelectElement) return;
    if (DRIVE.has(e.code) || e.code === "Space" || e.code === "Enter") e.preventDefault();
    if (e.code === "Space") { if (!e.repeat) estop(true); return; }
    if (e.code === "KeyF") { setFollow(!view.follow); return; }
    if (e.code === "BracketRight") { zoom(ZOOM_STEP); return; }
    if (e.code === "BracketLeft") { zoom(1 / ZOOM_STEP); return; }
    if (e.code === "Digit0") { setFit(true); return; }
    if (e.code === "Enter") { if (!e.repeat) start(); return; }
    if (/^Digit[1-9]$/.test(e.code) && pilot.hello) {
      const k = Number(e.code.slice(5)) - 1;
      if (k < pilot.hello.cluster.shape_variables.length) { selected = k; if (pilot.state) showState(pilot.state); }
      return;
    }
    if (DRIVE.has(e.code)) {
      keys.add(e.code);
      const group = KEY_GROUP[e.code], state = pilot.state;
      if (!e.repeat && state && pilot.hello && pilot.hello.source !== "replay" && !ownedGroups(state).has(group)) {
        toast(`the mission owns ${GROUP_NAMES[group]} (${pilot.hello.mission_keeps[group]}): press '${group}' to drive it`);
      }
    }
  });
  window.addEventListener("keyup", (e) => keys.delete(e.code));
  window.addEventListener("blur", () => { keys.clear(); dragging = false; });  // a deadman: focus lost, inputs released

  let pad = null;           // the gamepad's axes this frame
  let padButtons = [];
  function pollGamepad() {
    const pads = navigator.getGamepads ? Array.from(navigator.getGamepads()).filter((g) => g && g.connected) : [];
    const g = pads[0];
    $("gamepad").textContent = g ? `gamepad: ${g.id.slice(0, 28)}` : "no gamepad";
    if (!g) { pad = null; return; }
    const axis = (i) => (g.axes[i] || 0);
    const stick = (ix, iy) => {
      const x = axis(ix), y = axis(iy), m = Math.hypot(x, y);
      return m < DEADZONE ? [0, 0] : [x * (m - DEADZONE) / (1 - DEADZONE) / m, y * (m - DEADZONE) / (1 - DEADZONE) / m];
    };
    const button = (i) => (g.buttons[i] ? g.buttons[i].value || (g.buttons[i].pressed ? 1 : 0) : 0);
    const pressed = g.buttons.map((b) => !!(b && b.pressed));
    const edge = (i) => pressed[i] && !padButtons[i];
    const [lx, ly] = stick(0, 1), [rx] = stick(2, 3);
    pad = { x: lx, y: -ly, turn: -rx, scale: button(7) - button(6), shape: (pressed[12] ? 1 : 0) - (pressed[13] ? 1 : 0) };
    if (edge(1)) estop(true);
    if (pilot.hello) {
      const count = pilot.hello.cluster.shape_variables.length;
      if (edge(5)) selected = (selected + 1) % count;
      if (edge(4)) selected = (selected + count - 1) % count;
    }
    padButtons = pressed;
  }

  let dragging = false, panning = null, pointer = null;
  canvas.addEventListener("pointerdown", (e) => {
    canvas.setPointerCapture(e.pointerId);
    const [x, y] = view.toWorld(e.offsetX, e.offsetY);
    const state = pilot.state;
    if (state && state.ghost && state.desired.xc !== null && state.ghost[0][0] !== null) {
      const reach = Math.max(...state.ghost.map((p) => Math.hypot(p[0] - state.desired.xc, p[1] - state.desired.yc))) + pilot.hello.radius;
      if (Math.hypot(x - state.desired.xc, y - state.desired.yc) <= reach) {
        if ((state.owned || []).includes("xc")) { dragging = true; pointer = [x, y]; return; }
        toast(`the mission owns the centroid (${pilot.hello.mission_keeps.centroid}): press 'centroid' to drive it`);
      }
    }
    panning = [e.offsetX, e.offsetY];
  });
  canvas.addEventListener("pointermove", (e) => {
    if (dragging) pointer = view.toWorld(e.offsetX, e.offsetY);
    else if (panning) {
      setFollow(false);
      view.cx -= (e.offsetX - panning[0]) / view.scale;
      view.cy += (e.offsetY - panning[1]) / view.scale;
      panning = [e.offsetX, e.offsetY];
    }
  });
  const release = () => { dragging = false; panning = null; };
  canvas.addEventListener("pointerup", release);
  canvas.addEventListener("pointercancel", release);
  canvas.addEventListener("wheel", (e) => {
    e.preventDefault();
    const [x, y] = view.toWorld(e.offsetX, e.offsetY);
    setFit(false);
    view.scale = clampScale(view.scale * Math.exp(-e.deltaY * 0.0015));
    const [x2, y2] = view.toWorld(e.offsetX, e.offsetY);
    view.cx += x - x2; view.cy += y - y2;
  }, { passive: false });

  function clamp(v) { return Math.max(-1, Math.min(1, v)); }
  function axes() {
    const on = (code) => (keys.has(code) ? 1 : 0);
    let x = on("ArrowRight") - on("ArrowLeft"), y = on("ArrowUp") - on("ArrowDown");
    let turn = on("KeyQ") - on("KeyE");
    let scale = on("Equal") + on("NumpadAdd") - on("Minus") - on("NumpadSubtract");
    let shape = on("KeyW") - on("KeyS");
    if (pad) { x += pad.x; y += pad.y; turn += pad.turn; scale += pad.scale; shape += pad.shape; }
    const state = pilot.state;
    if (dragging && pointer && state && state.desired.xc !== null) {
      const dx = pointer[0] - state.desired.xc, dy = pointer[1] - state.desired.yc, d = Math.hypot(dx, dy);
      if (d > 0.02) { const m = Math.min(1, d / 0.5); x += m * dx / d; y += m * dy / d; }
    }
    const result = { x: clamp(x), y: clamp(y), turn: clamp(turn), scale: clamp(scale), shape: {} };
    const name = pilot.hello && pilot.hello.cluster.shape_variables[selected];
    if (name && shape) result.shape[name] = clamp(shape);
    return result;
  }
  const held = (a) => a.x || a.y || a.turn || a.scale || Object.keys(a.shape).length > 0;
  let wasHeld = false;
  setInterval(() => {
    if (!pilot.isPilot || !pilot.hello || pilot.hello.source === "replay") { wasHeld = false; return; }
    const a = axes(), now = held(a);
    if ((now || wasHeld) && send({ type: "input", axes: a })) pilot.sent.input++;
    wasHeld = !!now;
  }, INPUT_PERIOD);
  setInterval(() => { if (send({ type: "heartbeat" })) pilot.sent.heartbeat++; }, HEARTBEAT_PERIOD);

  // -- buttons ---------------------------------------------------------------------------------------------
  function estop(on) { send({ type: "estop", on }); }
  function start() { if (pilot.state && pilot.state.hold) send({ type: "start" }); }
  $("start").addEventListener("click", () => { start(); $("start").blur(); });
  $("estop").addEventListener("click", () => estop(true));
  $("release").addEventListener("click", () => estop(false));
  $("claim").addEventListener("click", () => send({ type: "claim" }));
  for (const button of document.querySelectorAll("button.group")) {
    button.addEventListener("click", () => {
      const state = pilot.state;
      if (!state) return;
      const groups = new Set(state.mode === "mission" ? [] : state.mode.split("+"));
      if (groups.has(button.dataset.group)) groups.delete(button.dataset.group); else groups.add(button.dataset.group);
      const mode = pilot.hello.groups.filter((g) => groups.has(g)).join("+") || "mission";
      send({ type: "mode", mode });
      button.blur();
    });
  }
  $("speed").addEventListener("input", () => {
    $("speed-value").textContent = `${Math.round(Number($("speed").value) * 100)} %`;
    send({ type: "speed", value: Number($("speed").value) });
  });
  $("speed").addEventListener("change", () => $("speed").blur());
  // Follow centres the view on the cluster; fit also zooms it to the formation and what is near (and
  // follows). Panning stops both, zooming by hand stops fitting.
  function setFollow(on) {
    view.follow = on;
    $("follow").classList.toggle("on", on);
    if (!on && view.fit) setFit(false);
  }
  function setFit(on) {
    view.fit = on;
    view.fitting = on;
    $("fit").classList.toggle("on", on);
    if (on && !view.follow) setFollow(true);
  }
  function zoom(factor) {
    setFit(false);
    view.scale = clampScale(view.scale * factor);
  }
  $("follow").addEventListener("click", () => { setFollow(!view.follow); $("follow").blur(); });
  $("fit").addEventListener("click", () => { setFit(!view.fit); $("fit").blur(); });
  $("zoom-in").addEventListener("click", () => { zoom(ZOOM_STEP); $("zoom-in").blur(); });
  $("zoom-out").addEventListener("click", () => { zoom(1 / ZOOM_STEP); $("zoom-out").blur(); });
  // replay
  let scrubbing = false;
  $("play").addEventListener("click", () => {
    const playing = pilot.state && pilot.state.replay && pilot.state.replay.playing;
    send({ type: "replay", action: playing ? "pause" : "play" });
  });
  $("scrub").addEventListener("input", () => { scrubbing = true; send({ type: "replay", action: "seek", t: Number($("scrub").value) }); });
  $("scrub").addEventListener("change", () => { scrubbing = false; });
  $("rate").addEventListener("change", () => send({ type: "replay", action: "rate", rate: Number($("rate").value) }));

  let toastTimer = 0;
  function toast(text) {
    const el = $("toast");
    el.textContent = text;
    el.classList.add("show");
    clearTimeout(toastTimer);
    toastTimer = setTimeout(() => el.classList.remove("show"), 2500);
  }

  resize();
  connect();
  requestAnimationFrame(frame);
})();

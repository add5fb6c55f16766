// rodopt serve: the drawing page. Plain JS, no build step, nothing loaded from elsewhere.
// Pixels are y-down; the request says flip_y = true and scale = metres per pixel, so the
// server works in metres, y up, and this page maps its answers back to pixels.
"use strict";

(function () {
  const SAMPLES_PER_ARC = 8;        // polyline points per arc; node i is point 8 i
  const DRAG_INTERVAL_MS = 30;      // at most one solve in flight while drawing, this far apart
  const MIN_STEP_PX = 1.0;          // pointer moves shorter than this are not new points
  const PLAY_FPS = 30;               // frames per second asked of /api/simulate
  const SVG_NS = "http://www.w3.org/2000/svg";
  const $ = (id) => document.getElementById(id);
  const svg = $("canvas");

  const state = {
    points: [],              // the current stroke, pixels
    history: [],             // earlier strokes, for undo
    drawing: false,
    pointerId: null,
    client: Math.random().toString(36).slice(2, 12) + Date.now().toString(36),
    seq: 0,                  // last sequence number sent
    shownSeq: -1,            // sequence number of the result on screen
    inflight: 0,
    pendingDrag: false,
    lastDragSent: 0,
    penUpAt: null,           // performance.now() of the last pen-up, until its result is drawn
    penUpSeq: null,
    latency: null,           // ms from pen-up to the result drawn (last stroke)
    result: null,            // last result.json shown
    body: null,              // the request that produced it
    error: null,
    roundTrip: null,
    solves: 0,
    playAvailable: true,     // /api/info says whether the server can simulate
    play: null,              // the running play: {phase: "computing" | "playing", seq, ...}
    lastPlay: null,          // how the last play ended: {frames, shown, lastFrame, stopped}
    playNote: null,          // status text of the last play (its settings, or its error)
  };

  // ---------------------------------------------------------------- request body

  function num(id) { return Number($(id).value); }

  function body() {
    const scale = num("scale");
    const data = {
      name: "sketch",
      description: "drawn in rodopt serve",
      sketch: { points: state.points.map((p) => [p[0], p[1]]), flip_y: true, scale: scale },
      fit: {},
      material: { g: num("g") },
      statics: { stability: "check", stability_margin: num("margin") },
    };
    if ($("fit-mode").value === "segments") data.fit.segments = Math.round(num("segments"));
    else data.fit.tolerance = num("tolerance");
    if ($("material-mode").value === "stiffness") {
      data.material.EI = num("EI");
      data.material.rhoS = num("rhoS");
    } else {
      data.material.young = num("young");
      data.material.radius = num("radius");
      data.material.density = num("density");
    }
    if ($("bounded").checked) data.statics.rest_curvature_bounds = [num("k0-min"), num("k0-max")];
    return data;
  }

  // ---------------------------------------------------------------- solving

  async function solve(reason) {
    if (state.points.length < 2) return;
    const seq = ++state.seq;
    if (reason === "pen-up") state.penUpSeq = seq;
    const data = body();
    state.inflight += 1;
    const t0 = performance.now();
    let response, payload;
    try {
      response = await fetch(`api/solve?client=${state.client}&seq=${seq}`, {
        method: "POST", headers: { "Content-Type": "application/json" }, body: JSON.stringify(data),
      });
      payload = await response.json();
    } catch (err) {
      response = null;
      payload = { error: `no answer from the server (${err.message})` };
    } finally {
      state.inflight -= 1;
    }
    const t1 = performance.now();
    if (response && response.status === 409) { afterAnswer(); return; }   // superseded
    if (seq < state.shownSeq) { afterAnswer(); return; }                    // an older answer
    // a half-drawn stroke may not fit yet (too short for the arcs asked): keep the last picture
    if (reason === "drag" && !(response && response.ok)) { afterAnswer(); return; }
    state.shownSeq = seq;
    state.roundTrip = t1 - t0;
    if (response && response.ok) {
      state.result = payload;
      state.body = data;
      state.error = null;
      state.solves += 1;
    } else {
      state.error = payload && payload.error ? payload.error : `HTTP ${response ? response.status : "?"}`;
    }
    render();
    if (state.penUpSeq === seq && state.penUpAt !== null) {
      const start = state.penUpAt;
      state.penUpAt = null;
      // the result is on screen once the browser has painted the frame after this one
      requestAnimationFrame(() => {
        state.latency = performance.now() - start;
        renderStatus();
      });
    }
    afterAnswer();
  }

  function afterAnswer() {
    if (state.pendingDrag && state.drawing && state.inflight === 0) {
      state.pendingDrag = false;
      dragSolve();
    }
  }

  function dragSolve() {
    if (state.points.length < 5) return;
    const now = performance.now();
    if (state.inflight > 0 || now - state.lastDragSent < DRAG_INTERVAL_MS) {
      state.pendingDrag = true;
      if (state.inflight === 0) setTimeout(afterAnswer, DRAG_INTERVAL_MS);
      return;
    }
    state.lastDragSent = now;
    solve("drag");
  }

  let settingsTimer = null;
  function settingsChanged() {
    clearTimeout(settingsTimer);
    settingsTimer = setTimeout(() => solve("settings"), 120);
  }

  // ---------------------------------------------------------------- drawing input

  function pointOf(event) {
    const box = svg.getBoundingClientRect();
    return [event.clientX - box.left, event.clientY - box.top];
  }

  function addPoint(p) {
    const last = state.points[state.points.length - 1];
    if (last && Math.hypot(p[0] - last[0], p[1] - last[1]) < MIN_STEP_PX) return false;
    state.points.push([Math.round(p[0] * 100) / 100, Math.round(p[1] * 100) / 100]);
    return true;
  }

  svg.addEventListener("pointerdown", (event) => {
    if (event.button !== 0 || state.drawing) return;
    event.preventDefault();
    stopPlay(true);
    svg.setPointerCapture(event.pointerId);
    if (state.points.length) state.history.push(state.points);
    state.points = [];
    state.result = null;
    state.error = null;
    state.drawing = true;
    state.pointerId = event.pointerId;
    addPoint(pointOf(event));
    render();
  });

  svg.addEventListener("pointermove", (event) => {
    if (!state.drawing || event.pointerId !== state.pointerId) return;
    const events = event.getCoalescedEvents ? event.getCoalescedEvents() : [event];
    let added = false;
    for (const e of (events.length ? events : [event])) added = addPoint(pointOf(e)) || added;
    if (added) { renderStroke(); dragSolve(); }
  });

  function penUp(event) {
    if (!state.drawing || event.pointerId !== state.pointerId) return;
    addPoint(pointOf(event));
    state.drawing = false;
    state.pendingDrag = false;
    state.pointerId = null;
    renderStroke();
    if (state.points.length < 2) {
      state.points = state.history.pop() || [];
      render();
      return;
    }
    state.penUpAt = performance.now();
    solve("pen-up");
  }
  svg.addEventListener("pointerup", penUp);
  svg.addEventListener("pointercancel", penUp);

  // ---------------------------------------------------------------- drawing output

  function toPx(p) {
    const s = num("scale");
    return [p[0] / s, -p[1] / s];
  }

  // Points along each arc of a spline dict (nodes, angles, lengths, curvatures), in pixels.
  function splinePoints(spline) {
    const out = [];
    const n = spline.lengths.length;
    for (let i = 0; i < n; i++) {
      const [x0, y0] = spline.nodes[i];
      const th = spline.angles[i], k = spline.curvatures[i], l = spline.lengths[i];
      for (let j = 0; j < SAMPLES_PER_ARC; j++) {
        const t = (j / SAMPLES_PER_ARC) * l;
        const phi = k * t;
        let dx, dy;
        if (Math.abs(phi) < 1e-4) {       // series of the chord: no cancellation near straight
          dx = t * (Math.cos(th) - 0.5 * phi * Math.sin(th));
          dy = t * (Math.sin(th) + 0.5 * phi * Math.cos(th));
        } else {
          dx = (Math.sin(th + phi) - Math.sin(th)) / k;
          dy = (Math.cos(th) - Math.cos(th + phi)) / k;
        }
        out.push(j === 0 ? toPx([x0, y0]) : toPx([x0 + dx, y0 + dy]));
      }
    }
    out.push(toPx(spline.nodes[n]));
    return out;
  }

  const fmtPts = (pts) => pts.map((p) => `${p[0].toFixed(2)},${p[1].toFixed(2)}`).join(" ");

  function renderStroke() {
    $("stroke").setAttribute("points", fmtPts(state.points));
    $("empty").hidden = state.points.length > 0;
  }

  function render() {
    stopPlay(true);
    renderStroke();
    const r = state.result;
    const show = r && !state.error;
    $("equilibrium").setAttribute("points", show ? fmtPts(splinePoints(r.equilibrium)) : "");
    $("rest").setAttribute("points", show ? fmtPts(splinePoints(r.rest_shape)) : "");
    $("arcs").setAttribute("d", show ? "M" + fmtPts(splinePoints(r.fit.spline)).replace(/ /g, " L") : "");
    const nodes = $("nodes");
    nodes.replaceChildren();
    const clamp = $("clamp");
    clamp.replaceChildren();
    if (show) {
      for (const p of r.fit.spline.nodes) {
        const c = document.createElementNS(SVG_NS, "circle");
        const [x, y] = toPx(p);
        c.setAttribute("cx", x.toFixed(2)); c.setAttribute("cy", y.toFixed(2)); c.setAttribute("r", "1.8");
        nodes.appendChild(c);
      }
      drawClamp(clamp, toPx(r.origin), r.theta0);
    }
    renderScaleBar();
    renderStatus();
  }

  // The clamp: a wall across the rod's first tangent, hatched on the side away from the rod.
  function drawClamp(group, [x, y], theta0) {
    const tx = Math.cos(theta0), ty = -Math.sin(theta0);      // tangent in pixels (y down)
    const nx = -ty, ny = tx;
    const line = (x1, y1, x2, y2) => {
      const el = document.createElementNS(SVG_NS, "line");
      el.setAttribute("x1", x1); el.setAttribute("y1", y1); el.setAttribute("x2", x2); el.setAttribute("y2", y2);
      group.appendChild(el);
    };
    const h = 14;
    line(x - nx * h, y - ny * h, x + nx * h, y + ny * h);
    for (let i = -2; i <= 2; i++) {
      const bx = x + nx * i * 6, by = y + ny * i * 6;
      line(bx, by, bx - tx * 7 - nx * 5, by - ty * 7 - ny * 5);
    }
  }

  function renderScaleBar() {
    const s = num("scale");
    const group = $("scalebar");
    if (!(s > 0)) { group.setAttribute("visibility", "hidden"); return; }
    group.setAttribute("visibility", "visible");
    const target = 120 * s;                              // about 120 px, rounded to 1, 2, 5
    const pow = Math.pow(10, Math.floor(Math.log10(target)));
    const metres = [1, 2, 5, 10].map((m) => m * pow).filter((m) => m <= target).pop();
    const px = metres / s;
    const y = svg.clientHeight - 16;
    const bar = group.querySelector("line"), text = group.querySelector("text");
    bar.setAttribute("x1", 16); bar.setAttribute("x2", 16 + px);
    bar.setAttribute("y1", y); bar.setAttribute("y2", y);
    text.setAttribute("x", 16); text.setAttribute("y", y - 5);
    text.textContent = metres >= 1 ? `${metres} m` : metres >= 0.01 ? `${+(metres * 100).toPrecision(3)} cm`
      : `${+(metres * 1000).toPrecision(3)} mm`;
  }

  const g3 = (x) => (x === null || x === undefined ? "-" : Number(x).toPrecision(3));
  // a length for the status line: m, mm or um, three digits
  const len = (x) => {
    if (x === null || x === undefined) return "-";
    const a = Math.abs(x);
    if (a === 0) return "0 m";
    if (a >= 0.1) return `${g3(x)} m`;
    return a >= 1e-4 ? `${g3(x * 1e3)} mm` : `${g3(x * 1e6)} um`;
  };

  function renderStatus() {
    const el = $("status");
    if (state.error) {
      el.dataset.state = "error";
      el.textContent = `error: ${state.error}`;
      el.title = state.error;
      return;
    }
    const r = state.result;
    if (!r) {
      el.dataset.state = "idle";
      el.textContent = state.points.length ? "drawing..." : "Draw a stroke to start.";
      return;
    }
    const parts = [];
    if (r.stable === null) parts.push("stability not checked");
    else {
      parts.push(r.stable ? "stable" : "UNSTABLE");
      const ratio = r.critical_stiffness > 0 ? ` (${(r.material.EI / r.critical_stiffness).toFixed(2)}x)` : "";
      parts.push(`EI ${g3(r.material.EI)} vs EI_c ${g3(r.critical_stiffness)} N m^2${ratio}`);
    }
    parts.push(`shape error ${len(r.shape_error)}`);
    parts.push(`fit rms ${len(r.fit.rms_distance)}, ${r.fit.segments} arcs`);
    parts.push(`method ${r.solver && r.solver.method ? r.solver.method : "?"}`);
    parts.push(`solve ${(r.timings.total * 1e3).toFixed(1)} ms`);
    if (state.roundTrip !== null) parts.push(`round trip ${state.roundTrip.toFixed(1)} ms`);
    if (state.latency !== null) parts.push(`pen-up to result ${state.latency.toFixed(1)} ms`);
    if (state.play && state.play.phase === "computing") parts.push("play: simulating...");
    else if (state.playNote) parts.push(`play: ${state.playNote}`);
    el.dataset.state = r.stable === false ? "unstable" : "stable";
    el.textContent = parts.join(" | ");
    el.title = el.textContent;
  }

  // ---------------------------------------------------------------- play
  // POST /api/simulate with the shown scene: the tip pulled down, released, and the frames
  // played over the drawn equilibrium. Play requests use their own client id, so that they
  // supersede earlier plays only (never a solve of a changed setting).

  function playBody() {
    const r = state.result;
    const L = r.lengths.reduce((a, b) => a + b, 0);
    const weight = r.material.rhoS * r.material.g * L;       // q L (N)
    const animate = { duration: num("duration"), fps: PLAY_FPS, until: num("pull-until"),
      damping: num("damping") };
    if (weight > 0) animate.pull = [0, -num("pull") * weight];   // else the server's default
    return Object.assign({}, state.body, { animate });
  }

  function setPlayButton() {
    const button = $("play");
    button.textContent = state.play ? "Stop" : "Play";
    button.disabled = !state.playAvailable;
  }

  // The rod at frame k of a motion, as a spline dict for splinePoints (curvature = turn / length).
  function frameSpline(motion, k, lengths) {
    const a = motion.angles[k];
    return { nodes: motion.nodes[k], angles: a, lengths,
      curvatures: lengths.map((l, i) => (a[i + 1] - a[i]) / l) };
  }

  async function startPlay() {
    if (!state.result || !state.body || state.error) return;
    const seq = ++state.seq;
    const data = playBody();
    const lengths = state.result.lengths;
    state.play = { phase: "computing", seq, frame: -1, shown: 0 };
    state.playNote = null;
    setPlayButton();
    renderStatus();
    let response, payload;
    try {
      response = await fetch(`api/simulate?client=${state.client}-play&seq=${seq}`, {
        method: "POST", headers: { "Content-Type": "application/json" }, body: JSON.stringify(data),
      });
      payload = await response.json();
    } catch (err) {
      response = null;
      payload = { error: `no answer from the server (${err.message})` };
    }
    const p = state.play;
    if (!p || p.seq !== seq) return;                     // stopped (or replaced) meanwhile
    if (!(response && response.ok)) {
      state.play = null;
      state.playNote = payload && payload.error ? payload.error : `HTTP ${response ? response.status : "?"}`;
      setPlayButton();
      renderStatus();
      return;
    }
    const a = payload.animate;
    state.playNote = `${a.duration} s, pull ${g3(-a.pull[1])} N until ${a.until} s, damping ` +
      `${a.damping}, simulated in ${payload.stats.wall_time.toFixed(2)} s`;
    Object.assign(p, { phase: "playing", motion: payload, lengths, start: performance.now(),
      endedAt: null });
    $("equilibrium").classList.add("playing");
    renderStatus();
    p.raf = requestAnimationFrame(tick);
  }

  function tick(now) {
    const p = state.play;
    if (!p || p.phase !== "playing") return;
    const m = p.motion, last = m.t.length - 1;
    const k = Math.min(last, Math.max(0, Math.floor(((now - p.start) / 1000) * m.animate.fps)));
    if (k !== p.frame) {
      $("motion").setAttribute("points", fmtPts(splinePoints(frameSpline(m, k, p.lengths))));
      p.frame = k;
      p.shown += 1;
    }
    if (k === last) {                  // the last frame stays on screen for one frame time
      if (p.endedAt === null) p.endedAt = now;
      else if (now - p.endedAt >= 1000 / m.animate.fps) { stopPlay(false); return; }
    }
    p.raf = requestAnimationFrame(tick);
  }

  // Stop the running play (stopped: by the user or a new picture, not at its end).
  function stopPlay(stopped) {
    const p = state.play;
    if (!p) return;
    if (p.raf) cancelAnimationFrame(p.raf);
    state.play = null;
    if (p.motion) state.lastPlay = { frames: p.motion.t.length, shown: p.shown, lastFrame: p.frame, stopped };
    $("motion").setAttribute("points", "");
    $("equilibrium").classList.remove("playing");
    setPlayButton();
    renderStatus();
  }

  $("play").addEventListener("click", () => (state.play ? stopPlay(true) : startPlay()));

  // ---------------------------------------------------------------- export

  // JS prints the shortest string that reads back as the same double: valid TOML, exact
  const tomlNumber = (x) => String(x);

  function sceneToml(data) {
    const lines = ["# Drawn in rodopt serve. Solve it with: rodopt solve scene.toml --out out",
      `name = "${data.name}"`, `description = "${data.description}"`, "", "[sketch]",
      'file = "sketch.csv"     # pixels, y down', "flip_y = true",
      `scale = ${tomlNumber(data.sketch.scale)}      # m per pixel`, "", "[fit]"];
    for (const [k, v] of Object.entries(data.fit)) lines.push(`${k} = ${tomlNumber(v)}`);
    lines.push("", "[material]");
    for (const [k, v] of Object.entries(data.material)) lines.push(`${k} = ${tomlNumber(v)}`);
    lines.push("", "[statics]");
    for (const [k, v] of Object.entries(data.statics)) {
      if (typeof v === "string") lines.push(`${k} = "${v}"`);
      else if (Array.isArray(v)) lines.push(`${k} = [${v.map(tomlNumber).join(", ")}]`);
      else lines.push(`${k} = ${tomlNumber(v)}`);
    }
    return lines.join("\n") + "\n";
  }

  function sketchCsv(data) {
    return "x,y\n" + data.sketch.points.map((p) => `${p[0]},${p[1]}`).join("\n") + "\n";
  }

  // The files of the last solved scene: {"scene.toml", "sketch.csv", "result.json"}.
  function exportFiles() {
    if (!state.result || !state.body) return null;
    return {
      "scene.toml": sceneToml(state.body),
      "sketch.csv": sketchCsv(state.body),
      "result.json": JSON.stringify(state.result, null, 1) + "\n",
    };
  }

  function download(name, text, type) {
    const url = URL.createObjectURL(new Blob([text], { type }));
    const a = document.createElement("a");
    a.href = url; a.download = name;
    document.body.appendChild(a); a.click(); a.remove();
    setTimeout(() => URL.revokeObjectURL(url), 1000);
  }

  $("export-scene").addEventListener("click", () => {
    const files = exportFiles();
    if (!files) return;
    download("scene.toml", files["scene.toml"], "application/toml");
    download("sketch.csv", files["sketch.csv"], "text/csv");
  });
  $("export-result").addEventListener("click", () => {
    const files = exportFiles();
    if (files) download("result.json", files["result.json"], "application/json");
  });

  // ---------------------------------------------------------------- controls

  $("undo").addEventListener("click", () => {
    if (!state.history.length) return;
    state.points = state.history.pop();
    state.result = null;
    render();
    solve("undo");
  });
  $("clear").addEventListener("click", () => {
    if (state.points.length) state.history.push(state.points);
    state.points = [];
    state.result = null;
    state.error = null;
    render();
  });

  function showModes() {
    const material = $("material-mode").value;
    for (const el of document.querySelectorAll("[data-mode]")) el.hidden = el.dataset.mode !== material;
    const fit = $("fit-mode").value;
    for (const el of document.querySelectorAll("[data-fit]")) el.hidden = el.dataset.fit !== fit;
    for (const id of ["k0-min", "k0-max"]) $(id).disabled = !$("bounded").checked;
  }
  // every setting but those of "play" solves again
  for (const el of document.querySelectorAll("#panel select, #panel input[type=number]:not([data-play]), #panel input[type=checkbox]")) {
    el.addEventListener("change", () => { showModes(); settingsChanged(); });
  }

  // Background picture: chosen or dropped; drawn at its own pixel size from the top left.
  function setPicture(file) {
    if (!file || !file.type.startsWith("image/")) return;
    const url = URL.createObjectURL(file);
    const img = new Image();
    img.onload = () => {
      const el = $("picture");
      el.setAttribute("href", url);
      el.setAttribute("width", img.naturalWidth);
      el.setAttribute("height", img.naturalHeight);
      el.setAttribute("visibility", "visible");
      $("empty").hidden = true;
    };
    img.src = url;
  }
  $("background").addEventListener("change", (e) => setPicture(e.target.files[0]));
  svg.addEventListener("dragover", (e) => e.preventDefault());
  svg.addEventListener("drop", (e) => { e.preventDefault(); setPicture(e.dataTransfer.files[0]); });
  $("opacity").addEventListener("input", (e) => $("picture").setAttribute("opacity", e.target.value));
  $("picture").setAttribute("opacity", $("opacity").value);
  window.addEventListener("resize", renderScaleBar);

  fetch("api/info").then((r) => r.json()).then((info) => {
    state.playAvailable = Boolean(info.play);
    if (!info.play) $("play").title = info.play_reason;
    setPlayButton();
  }).catch(() => {});

  showModes();
  render();
  // for tests and the curious: the page's state and its export
  window.rodoptPage = { state, body, playBody, exportFiles, solve, SAMPLES_PER_ARC };
})();

// charanim's joint editor (paper §4, Fig. 2). Plain JavaScript, no build step, no network
// beyond the local server: the page edits a state {joints, inactive, motion, fov_deg}, keeps
// it on the server (so a reload restores it) and asks the server to fit, preview and save.
"use strict";

(() => {
  const SVG = "http://www.w3.org/2000/svg";
  const JOINT_RADIUS = 7; // screen pixels, whatever the zoom
  const HIT_RADIUS = 16; // a finger needs more than the dot
  const LABEL_SIZE = 13;
  const MAX_ZOOM = 32;
  const HISTORY = 200;

  const $ = (id) => document.getElementById(id);
  const svg = $("canvas");
  const viewport = $("viewport");

  let session = null; // GET /api/session
  let state = null; // {joints: {name: [x, y]}, inactive: [names], motion, fov_deg}
  let fit = null; // the last fit: {fit, input, motion, n_frames}
  let selected = null;
  let undoStack = [];
  let redoStack = [];
  const view = { zoom: 1, x: 0, y: 0, fitted: true };
  let pushTimer = null;
  let pushing = Promise.resolve();
  let previewTimer = null;
  let readyResolve;
  const ready = new Promise((resolve) => (readyResolve = resolve));

  // -- helpers -----------------------------------------------------------------------------

  function el(name, attrs, parent) {
    const node = document.createElementNS(SVG, name);
    for (const [k, v] of Object.entries(attrs)) node.setAttribute(k, v);
    if (parent) parent.appendChild(node);
    return node;
  }

  function side(name) {
    return name.startsWith("l_") ? "left" : name.startsWith("r_") ? "right" : "centre";
  }

  function label(name) {
    const base = name.replace(/^[lr]_/, "").replace("_", " ");
    return side(name) === "left" ? "L " + base : side(name) === "right" ? "R " + base : base;
  }

  function copy(s) {
    return JSON.parse(JSON.stringify(s));
  }

  function toast(message, kind) {
    const t = $("toast");
    t.textContent = message;
    t.className = kind || "";
    t.hidden = false;
    clearTimeout(toast.timer);
    toast.timer = setTimeout(() => (t.hidden = true), kind === "error" ? 8000 : 3000);
  }

  // The session's token, which the server asks of every request that changes something.
  const token = document.querySelector('meta[name="charanim-token"]').content;

  async function api(method, path, body) {
    const options = { method, headers: {} };
    if (method !== "GET") options.headers["X-Charanim-Token"] = token;
    if (body !== undefined) {
      options.headers["Content-Type"] = "application/json";
      options.body = JSON.stringify(body);
    }
    const response = await fetch(path, options);
    let doc = null;
    try {
      doc = await response.json();
    } catch (_) {
      doc = { error: `${response.status} ${response.statusText}` };
    }
    if (!response.ok) {
      const error = new Error(doc.error || response.statusText);
      error.status = response.status;
      throw error;
    }
    return doc;
  }

  // -- the view: picture pixels -> screen ----------------------------------------------------

  function viewSize() {
    const r = viewport.getBoundingClientRect();
    return { w: Math.max(r.width, 1), h: Math.max(r.height, 1) };
  }

  function fitView() {
    const { w, h } = viewSize();
    const pw = session.picture.width, ph = session.picture.height;
    view.zoom = Math.min((w - 24) / pw, (h - 24) / ph);
    view.x = -0.5 + pw / 2 - w / 2 / view.zoom;
    view.y = -0.5 + ph / 2 - h / 2 / view.zoom;
    view.fitted = true;
    applyView();
  }

  function applyView() {
    const { w, h } = viewSize();
    svg.setAttribute("viewBox", `${view.x} ${view.y} ${w / view.zoom} ${h / view.zoom}`);
    $("zoom-level").textContent = `${Math.round(view.zoom * 100)}%`;
    svg.classList.toggle("pixelated", view.zoom >= 3);
    render();
  }

  function zoomAt(factor, clientX, clientY) {
    const r = viewport.getBoundingClientRect();
    const sx = clientX - r.left, sy = clientY - r.top;
    const px = view.x + sx / view.zoom, py = view.y + sy / view.zoom;
    const { w, h } = viewSize();
    const smallest = 0.5 * Math.min(w / session.picture.width, h / session.picture.height);
    view.zoom = Math.min(MAX_ZOOM, Math.max(smallest, view.zoom * factor));
    view.x = px - sx / view.zoom;
    view.y = py - sy / view.zoom;
    view.fitted = false;
    applyView();
  }

  function toPicture(clientX, clientY) {
    const r = viewport.getBoundingClientRect();
    return [view.x + (clientX - r.left) / view.zoom, view.y + (clientY - r.top) / view.zoom];
  }

  function toScreen(x, y) {
    const r = viewport.getBoundingClientRect();
    return { x: r.left + (x - view.x) * view.zoom, y: r.top + (y - view.y) * view.zoom };
  }

  function clampToPicture(x, y) {
    const m = session.margin, pw = session.picture.width, ph = session.picture.height;
    const cx = Math.min(Math.max(x, -m * pw), (1 + m) * pw);
    const cy = Math.min(Math.max(y, -m * ph), (1 + m) * ph);
    return [Math.round(cx * 10) / 10, Math.round(cy * 10) / 10];
  }

  // -- drawing -------------------------------------------------------------------------------

  function parentOf(name, points) {
    let p = session.skeleton.parent[name];
    while (p && !(p in points)) p = session.skeleton.parent[p];
    return p;
  }

  function fitIsCurrent() {
    if (!fit) return false;
    const a = fit.input, b = state;
    return (
      JSON.stringify(a.joints) === JSON.stringify(sortedJoints(b.joints)) &&
      JSON.stringify([...a.inactive].sort()) === JSON.stringify([...b.inactive].sort()) &&
      a.motion === b.motion &&
      a.fov_deg === b.fov_deg
    );
  }

  function sortedJoints(joints) {
    const out = {};
    for (const n of session.skeleton.joints) if (n in joints) out[n] = joints[n];
    return out;
  }

  function render() {
    if (!state) return;
    const s = 1 / view.zoom;
    const bones = $("bones"), joints = $("joints"), labels = $("labels"), layer = $("fit-layer");
    for (const g of [bones, joints, labels, layer]) g.replaceChildren();
    const points = state.joints;
    const inactive = new Set(state.inactive);

    // The fitted pose first, under the user's skeleton (paper Fig. 2).
    if (fit) {
      layer.classList.toggle("stale", !fitIsCurrent());
      const rp = fit.fit.reprojected, errors = fit.fit.per_joint_px;
      for (const name of Object.keys(rp)) {
        const p = parentOf(name, rp);
        if (p) {
          const a = rp[p], b = rp[name];
          el("line", { x1: a[0], y1: a[1], x2: b[0], y2: b[1], class: "fit-bone-halo", "stroke-width": 5 * s }, layer);
          el("line", { x1: a[0], y1: a[1], x2: b[0], y2: b[1], class: "fit-bone", "stroke-width": 2.5 * s }, layer);
        }
      }
      for (const [name, err] of Object.entries(errors)) {
        const a = fit.input.joints[name], b = rp[name];
        if (!a || !b) continue;
        el("line", { x1: a[0], y1: a[1], x2: b[0], y2: b[1], class: "fit-error", "stroke-width": 2 * s, "data-error": err.toFixed(2) }, layer);
      }
      for (const [name, b] of Object.entries(rp)) {
        el("circle", { cx: b[0], cy: b[1], r: 4 * s, class: "fit-joint", "stroke-width": 1.5 * s, "data-fit-joint": name }, layer);
      }
      // Each error's number sits beyond the fitted joint, away from the user's joint and
      // its label.
      for (const [name, err] of Object.entries(errors)) {
        const a = fit.input.joints[name], b = rp[name];
        if (!a || !b || err < 1) continue;
        const d = Math.hypot(b[0] - a[0], b[1] - a[1]) || 1;
        const ux = (b[0] - a[0]) / d, uy = (b[1] - a[1]) / d;
        const t = el("text", {
          x: b[0] + ux * 9 * s,
          y: b[1] + uy * 9 * s + 4 * s,
          "text-anchor": ux < -0.3 ? "end" : ux > 0.3 ? "start" : "middle",
          class: "fit-error-label",
          "font-size": 11 * s,
          "stroke-width": 3 * s,
        }, layer);
        t.textContent = `${err.toFixed(0)}`;
      }
    }

    for (const name of Object.keys(points)) {
      const p = parentOf(name, points);
      if (!p) continue;
      const a = points[p], b = points[name];
      el("line", { x1: a[0], y1: a[1], x2: b[0], y2: b[1], class: "bone-halo", "stroke-width": 6 * s }, bones);
      el("line", { x1: a[0], y1: a[1], x2: b[0], y2: b[1], class: `bone ${side(name)}`, "stroke-width": 3 * s }, bones);
    }

    const xs = Object.values(points).map((p) => p[0]).sort((a, b) => a - b);
    const middle = xs.length ? xs[Math.floor(xs.length / 2)] : 0;
    for (const [name, [x, y]] of Object.entries(points)) {
      const classes = ["joint", side(name)];
      if (inactive.has(name)) classes.push("inactive");
      if (name === selected) classes.push("selected");
      const g = el("g", { class: classes.join(" "), "data-joint": name, transform: `translate(${x} ${y})` }, joints);
      el("circle", { r: HIT_RADIUS * s, class: "hit" }, g);
      el("circle", { r: (JOINT_RADIUS + 2) * s, class: "halo", "stroke-width": 0 }, g);
      el("circle", { r: JOINT_RADIUS * s, class: "dot", "stroke-width": 2.5 * s }, g);
      const title = el("title", {}, g);
      title.textContent = `${label(name)} (${x}, ${y})${inactive.has(name) ? " inactive" : ""}`;
    }
    placeLabels(points, inactive, middle, s, labels);
    renderTable();
  }

  // Labels go beside their joint where they cover no joint and no other label: side joints'
  // outward first (away from the body's centre line), then inward, above, below.
  function placeLabels(points, inactive, middle, s, parent) {
    const size = LABEL_SIZE, gap = JOINT_RADIUS + 5;
    const dot = JOINT_RADIUS + 3;
    const boxes = Object.values(points).map(([x, y]) => [x / s - dot, y / s - dot, x / s + dot, y / s + dot]);
    const overlaps = (b) => boxes.some((o) => b[0] < o[2] && o[0] < b[2] && b[1] < o[3] && o[1] < b[3]);
    const names = Object.keys(points).sort((a, b) => (side(a) === "centre") - (side(b) === "centre"));
    for (const name of names) {
      const [x, y] = points[name];
      const text = label(name) + (inactive.has(name) ? " (off)" : "");
      const w = 0.62 * size * text.length, h = size;
      const sx = x / s, sy = y / s; // screen units
      const right = { x: sx + gap, y: sy + 0.35 * h, anchor: "start", box: [sx + gap, sy - h / 2, sx + gap + w, sy + h / 2] };
      const left = { x: sx - gap, y: sy + 0.35 * h, anchor: "end", box: [sx - gap - w, sy - h / 2, sx - gap, sy + h / 2] };
      const above = { x: sx, y: sy - gap, anchor: "middle", box: [sx - w / 2, sy - gap - h, sx + w / 2, sy - gap + 2] };
      const below = { x: sx, y: sy + gap + h - 2, anchor: "middle", box: [sx - w / 2, sy + gap - 2, sx + w / 2, sy + gap + h] };
      const outward = side(name) !== "centre" && x < middle;
      const order = outward ? [left, right, above, below] : [right, left, above, below];
      const spot = order.find((c) => !overlaps(c.box)) || order[0];
      boxes.push(spot.box);
      const t = el("text", {
        x: spot.x * s,
        y: spot.y * s,
        "text-anchor": spot.anchor,
        class: `label ${side(name)}${inactive.has(name) ? " inactive" : ""}`,
        "font-size": size * s,
        "stroke-width": 3.5 * s,
      }, parent);
      t.textContent = text;
    }
  }

  function renderTable() {
    const body = document.querySelector("#joint-table tbody");
    const inactive = new Set(state.inactive);
    const errors = fit && fitIsCurrent() ? fit.fit.per_joint_px : {};
    if (body.children.length !== Object.keys(state.joints).length) {
      body.replaceChildren();
      for (const name of session.skeleton.joints) {
        if (!(name in state.joints)) continue;
        const tr = document.createElement("tr");
        tr.dataset.joint = name;
        tr.innerHTML = `<td><span class="swatch ${side(name)}"></span></td><td class="name"></td>` +
          `<td><input type="checkbox" class="active"></td><td class="err"></td>`;
        tr.querySelector(".name").textContent = label(name);
        const box = tr.querySelector("input");
        box.setAttribute("aria-label", `${label(name)} active`);
        box.addEventListener("change", () => setInactive(name, !box.checked));
        tr.addEventListener("click", (e) => {
          if (e.target !== box) select(name);
        });
        body.appendChild(tr);
      }
    }
    for (const tr of body.children) {
      const name = tr.dataset.joint;
      tr.classList.toggle("selected", name === selected);
      tr.classList.toggle("inactive", inactive.has(name));
      tr.querySelector("input").checked = !inactive.has(name);
      const err = errors[name];
      tr.querySelector(".err").textContent = err === undefined ? "" : err.toFixed(1);
    }
  }

  function renderFit() {
    const box = $("fit-result");
    box.hidden = !fit;
    if (!fit) return;
    const f = fit.fit;
    $("fit-rms").textContent = f.rms_px.toFixed(2);
    $("fit-details").textContent =
      `${fit.motion}: start frame ${f.start_frame} of ${fit.n_frames} · field of view ` +
      `${f.fov_deg.toFixed(1)}° · ${f.joints_used.length} joints` + (f.converged ? "" : " · NOT converged");
    $("fit-stale").hidden = fitIsCurrent();
    const hint = $("swap-hint");
    hint.hidden = !f.swap_suspected;
    if (f.swap_suspected) {
      hint.replaceChildren();
      hint.append(
        `The joints fit much better with left and right swapped (${f.swapped_rms_px.toFixed(1)} px ` +
        `vs ${f.rms_px.toFixed(1)} px): were they labelled from the viewer's side? Left and right ` +
        "are the character's own. "
      );
      const b = document.createElement("button");
      b.textContent = "Swap left and right";
      b.addEventListener("click", swapSides);
      hint.append(b);
    }
    const c = $("caption");
    c.hidden = false;
    c.textContent = `${fit.motion} · frame ${f.start_frame} · RMS ${f.rms_px.toFixed(1)} px · ` +
      `fov ${f.fov_deg.toFixed(0)}°` + (fitIsCurrent() ? "" : " · (old fit)");
    c.classList.toggle("stale", !fitIsCurrent());
  }

  function renderControls() {
    $("undo").disabled = undoStack.length === 0;
    $("redo").disabled = redoStack.length === 0;
    const select = $("motion");
    if (select.value !== state.motion) select.value = state.motion;
    $("fov-fixed").checked = state.fov_deg !== null;
    $("fov").disabled = state.fov_deg === null;
    if (state.fov_deg !== null && document.activeElement !== $("fov")) $("fov").value = state.fov_deg;
    document.title = `${unsaved() ? "• " : ""}${session.picture.name} – charanim edit`;
  }

  function unsaved() {
    return !session.saved;
  }

  function refresh() {
    render();
    renderFit();
    renderControls();
  }

  // -- edits ---------------------------------------------------------------------------------

  function snapshot() {
    return copy({ joints: state.joints, inactive: state.inactive });
  }

  function remember() {
    undoStack.push(snapshot());
    if (undoStack.length > HISTORY) undoStack.shift();
    redoStack = [];
  }

  function changed() {
    session.saved = false;
    $("save-status").textContent = "unsaved changes";
    storeHistory();
    schedulePush();
    refresh();
  }

  function restore(from, to) {
    if (!from.length) return;
    to.push(snapshot());
    const s = from.pop();
    state.joints = s.joints;
    state.inactive = s.inactive;
    changed();
  }

  function setInactive(name, off) {
    const now = state.inactive.includes(name);
    if (now === off) return;
    remember();
    state.inactive = off ? [...state.inactive, name] : state.inactive.filter((n) => n !== name);
    changed();
  }

  function moveJoint(name, x, y) {
    state.joints[name] = clampToPicture(x, y);
  }

  function swapSides() {
    remember();
    const m = session.skeleton.mirror;
    const joints = {};
    for (const [n, p] of Object.entries(state.joints)) joints[m[n]] = p;
    state.joints = joints;
    state.inactive = state.inactive.map((n) => m[n]);
    changed();
    toast("Left and right exchanged: fit again to check.");
  }

  function resetSkeleton() {
    remember();
    state.joints = copy(session.initial);
    state.inactive = [];
    changed();
  }

  async function detectJoints(point) {
    try {
      const found = await api("POST", "/api/detect", Array.isArray(point) ? { point } : {});
      remember();
      state.joints = found.joints;
      state.inactive = found.inactive;
      changed();
      toast(found.notice);
    } catch (error) {
      toast(error.message, "error");
    }
  }

  function select(name) {
    selected = name;
    render();
  }

  function storeHistory() {
    try {
      sessionStorage.setItem(historyKey(), JSON.stringify({ undo: undoStack, redo: redoStack }));
    } catch (_) {
      /* private mode or full: the server still has the state */
    }
  }

  function historyKey() {
    return `charanim-edit:${session.joints_file}`;
  }

  function loadHistory() {
    try {
      const h = JSON.parse(sessionStorage.getItem(historyKey()) || "null");
      if (h && Array.isArray(h.undo) && Array.isArray(h.redo)) {
        undoStack = h.undo;
        redoStack = h.redo;
      }
    } catch (_) {
      undoStack = [];
      redoStack = [];
    }
  }

  // The server keeps the state, so that a reload (or another tab) finds it.
  function schedulePush() {
    clearTimeout(pushTimer);
    pushTimer = setTimeout(pushState, 250);
  }

  function pushState() {
    clearTimeout(pushTimer);
    pushTimer = null;
    const body = copy(state);
    pushing = pushing
      .then(() => api("PUT", "/api/state", body))
      .then((doc) => {
        session.saved = doc.saved;
        renderControls();
      })
      .catch((e) => toast(`The editor could not keep the state: ${e.message}`, "error"));
    return pushing;
  }

  // -- pointer input: drag joints, pan, pinch, wheel -------------------------------------------

  const pointers = new Map();
  let drag = null; // {kind: "joint"|"pan"|"pinch", ...}
  let lastTap = null; // {name, time} of the last press on a joint

  svg.addEventListener("pointerdown", (e) => {
    if (e.button !== undefined && e.button > 1) return;
    svg.setPointerCapture(e.pointerId);
    pointers.set(e.pointerId, { x: e.clientX, y: e.clientY });
    const g = e.target.closest ? e.target.closest("g.joint") : null;
    if (pointers.size === 2) {
      if (drag && drag.kind === "joint" && drag.moved) state.joints[drag.name] = drag.origin;
      const [a, b] = [...pointers.values()];
      drag = { kind: "pinch", distance: Math.hypot(a.x - b.x, a.y - b.y), mid: { x: (a.x + b.x) / 2, y: (a.y + b.y) / 2 } };
      render();
      return;
    }
    if (g && e.button !== 1) {
      const name = g.dataset.joint;
      // A double click or double tap on a joint marks it inactive (or active again). The
      // drawing is redrawn under the pointer, so the browser's own dblclick cannot be used.
      const now = performance.now();
      if (lastTap && lastTap.name === name && now - lastTap.time < 450) {
        lastTap = null;
        drag = null;
        setInactive(name, !state.inactive.includes(name));
        e.preventDefault();
        return;
      }
      lastTap = { name, time: now };
      const [px, py] = toPicture(e.clientX, e.clientY);
      const [jx, jy] = state.joints[name];
      drag = { kind: "joint", name, dx: jx - px, dy: jy - py, origin: [jx, jy], before: snapshot(), moved: false };
      select(name);
    } else if (e.altKey && e.button === 0) {
      // Alt-click on the picture: detect the joints of the person there.
      detectJoints(toPicture(e.clientX, e.clientY));
    } else {
      drag = { kind: "pan", x: e.clientX, y: e.clientY };
      viewport.classList.add("panning");
    }
    e.preventDefault();
  });

  svg.addEventListener("pointermove", (e) => {
    if (!pointers.has(e.pointerId)) return;
    pointers.set(e.pointerId, { x: e.clientX, y: e.clientY });
    if (!drag) return;
    if (drag.kind === "joint") {
      const [px, py] = toPicture(e.clientX, e.clientY);
      moveJoint(drag.name, px + drag.dx, py + drag.dy);
      drag.moved = true;
      lastTap = null;
      requestRender();
    } else if (drag.kind === "pan") {
      view.x -= (e.clientX - drag.x) / view.zoom;
      view.y -= (e.clientY - drag.y) / view.zoom;
      drag.x = e.clientX;
      drag.y = e.clientY;
      view.fitted = false;
      applyView();
    } else if (drag.kind === "pinch" && pointers.size === 2) {
      const [a, b] = [...pointers.values()];
      const distance = Math.hypot(a.x - b.x, a.y - b.y);
      const mid = { x: (a.x + b.x) / 2, y: (a.y + b.y) / 2 };
      view.x -= (mid.x - drag.mid.x) / view.zoom;
      view.y -= (mid.y - drag.mid.y) / view.zoom;
      zoomAt(distance / Math.max(drag.distance, 1), mid.x, mid.y);
      drag.distance = distance;
      drag.mid = mid;
    }
  });

  function endPointer(e) {
    if (!pointers.delete(e.pointerId)) return;
    if (drag && drag.kind === "joint" && drag.moved) {
      undoStack.push(drag.before);
      redoStack = [];
      changed();
    }
    if (pointers.size === 0) {
      drag = null;
      viewport.classList.remove("panning");
    } else if (drag && drag.kind === "pinch") {
      const [p] = [...pointers.values()];
      drag = { kind: "pan", x: p.x, y: p.y };
    }
  }
  svg.addEventListener("pointerup", endPointer);
  svg.addEventListener("pointercancel", endPointer);


  viewport.addEventListener("wheel", (e) => {
    e.preventDefault();
    zoomAt(Math.exp(-e.deltaY * (e.deltaMode === 1 ? 0.05 : 0.0015)), e.clientX, e.clientY);
  }, { passive: false });

  let renderQueued = false;
  function requestRender() {
    if (renderQueued) return;
    renderQueued = true;
    requestAnimationFrame(() => {
      renderQueued = false;
      render();
    });
  }

  window.addEventListener("resize", () => (view.fitted ? fitView() : applyView()));

  // -- keyboard --------------------------------------------------------------------------------

  document.addEventListener("keydown", (e) => {
    if (e.target.matches && e.target.matches("input, select, textarea")) return;
    const mod = e.ctrlKey || e.metaKey;
    if (mod && e.key.toLowerCase() === "z") {
      e.preventDefault();
      e.shiftKey ? restore(redoStack, undoStack) : restore(undoStack, redoStack);
    } else if (mod && e.key.toLowerCase() === "y") {
      e.preventDefault();
      restore(redoStack, undoStack);
    } else if (mod && e.key.toLowerCase() === "s") {
      e.preventDefault();
      save();
    } else if (!mod && (e.key === "+" || e.key === "=")) {
      const r = viewport.getBoundingClientRect();
      zoomAt(1.25, r.left + r.width / 2, r.top + r.height / 2);
    } else if (!mod && e.key === "-") {
      const r = viewport.getBoundingClientRect();
      zoomAt(0.8, r.left + r.width / 2, r.top + r.height / 2);
    } else if (!mod && e.key === "0") {
      fitView();
    } else if (selected && !mod && e.key.toLowerCase() === "i") {
      setInactive(selected, !state.inactive.includes(selected));
    } else if (selected && e.key.startsWith("Arrow")) {
      e.preventDefault();
      const step = e.shiftKey ? 10 : 1;
      const d = { ArrowLeft: [-step, 0], ArrowRight: [step, 0], ArrowUp: [0, -step], ArrowDown: [0, step] }[e.key];
      remember();
      const [x, y] = state.joints[selected];
      moveJoint(selected, x + d[0], y + d[1]);
      changed();
    } else if (e.key === "Escape") {
      select(null);
    }
  });

  // -- fit, preview, save ------------------------------------------------------------------------

  async function runFit() {
    const button = $("fit");
    button.disabled = true;
    button.textContent = "Fitting…";
    try {
      fit = await api("POST", "/api/fit", copy(state));
      refresh();
    } catch (e) {
      toast(`Fit failed: ${e.message}`, "error");
    } finally {
      button.disabled = false;
      button.textContent = "Fit camera and start pose";
    }
  }

  async function runPreview() {
    try {
      const doc = await api("POST", "/api/preview", copy(state));
      showPreview(doc.preview);
    } catch (e) {
      toast(`Preview: ${e.message}`, "error");
    }
  }

  function showPreview(p) {
    clearTimeout(previewTimer);
    const status = $("preview-status"), video = $("preview-video"), button = $("preview");
    if (!p) return;
    const running = p.step !== "done" && p.step !== "error";
    button.disabled = running;
    status.className = `small ${p.step === "error" ? "error" : running ? "busy" : "muted"}`;
    if (running) {
      status.textContent = `${p.message} (${p.seconds.toFixed(0)} s)`;
      previewTimer = setTimeout(pollPreview, 600);
    } else if (p.step === "done") {
      status.textContent = `${p.frames} frames, ${p.size[0]}×${p.size[1]} at ${p.fps.toFixed(0)} fps, made in ${p.seconds.toFixed(1)} s`;
      if (video.dataset.number !== String(p.number)) {
        video.dataset.number = String(p.number);
        video.src = p.video;
      }
      video.hidden = false;
    } else {
      status.textContent = `Preview failed: ${p.message}`;
    }
  }

  async function pollPreview() {
    try {
      const doc = await api("GET", "/api/preview");
      showPreview(doc.preview);
    } catch (e) {
      $("preview-status").textContent = `lost the preview: ${e.message}`;
      $("preview").disabled = false;
    }
  }

  async function save() {
    const button = $("save");
    button.disabled = true;
    const body = copy(state);
    try {
      let doc;
      try {
        doc = await api("POST", "/api/save", body);
      } catch (e) {
        if (e.status !== 409) throw e;
        if (!window.confirm(e.message)) {
          $("save-status").textContent = "not saved";
          return;
        }
        doc = await api("POST", "/api/save", { ...body, overwrite: true });
      }
      session.saved = true;
      $("save-status").textContent = `saved at ${new Date().toLocaleTimeString()}`;
      toast(`Saved ${doc.path}`);
      renderControls();
    } catch (e) {
      toast(`Save failed: ${e.message}`, "error");
    } finally {
      button.disabled = false;
    }
  }

  async function addMotion() {
    const path = $("motion-path").value.trim();
    if (!path) return;
    try {
      const doc = await api("POST", "/api/motions", { path });
      session.motions = doc.motions;
      fillMotions();
      state.motion = doc.key;
      $("motion-path").value = "";
      changed();
    } catch (e) {
      toast(`Cannot use that clip: ${e.message}`, "error");
    }
  }

  function fillMotions() {
    const select = $("motion");
    select.replaceChildren();
    for (const m of session.motions) {
      const o = document.createElement("option");
      o.value = m.key;
      o.textContent = m.bundled ? m.name : `${m.name} (${m.key})`;
      select.appendChild(o);
    }
  }

  // -- start -------------------------------------------------------------------------------------

  async function start() {
    session = await api("GET", "/api/session");
    state = session.state;
    fit = session.fit;
    loadHistory();
    $("picture-name").textContent = `${session.picture.name} (${session.picture.width}×${session.picture.height})`;
    $("joints-file").textContent = session.joints_file;
    $("save-status").textContent = session.saved ? "no unsaved changes" : session.read_from ? `read from ${session.read_from}` : "new joints, not saved yet";
    if (session.notice) {
      $("notice").hidden = false;
      $("notice").textContent = session.notice;
    }
    const img = $("picture");
    img.addEventListener("error", () => toast("The browser cannot show this picture.", "error"));
    img.setAttribute("href", session.picture.url);
    img.setAttribute("x", -0.5);
    img.setAttribute("y", -0.5);
    img.setAttribute("width", session.picture.width);
    img.setAttribute("height", session.picture.height);
    fillMotions();
    fitView();
    refresh();
    if (session.preview) showPreview(session.preview);

    $("undo").addEventListener("click", () => restore(undoStack, redoStack));
    $("redo").addEventListener("click", () => restore(redoStack, undoStack));
    $("zoom-in").addEventListener("click", () => {
      const r = viewport.getBoundingClientRect();
      zoomAt(1.25, r.left + r.width / 2, r.top + r.height / 2);
    });
    $("zoom-out").addEventListener("click", () => {
      const r = viewport.getBoundingClientRect();
      zoomAt(0.8, r.left + r.width / 2, r.top + r.height / 2);
    });
    $("zoom-reset").addEventListener("click", fitView);
    $("reset").addEventListener("click", resetSkeleton);
    $("detect").addEventListener("click", detectJoints);
    $("swap").addEventListener("click", swapSides);
    $("save").addEventListener("click", save);
    $("fit").addEventListener("click", runFit);
    $("preview").addEventListener("click", runPreview);
    $("motion-add").addEventListener("click", addMotion);
    $("motion-path").addEventListener("keydown", (e) => e.key === "Enter" && addMotion());
    $("motion").addEventListener("change", () => {
      state.motion = $("motion").value;
      changed();
    });
    $("fov-fixed").addEventListener("change", () => {
      state.fov_deg = $("fov-fixed").checked ? Number($("fov").value) || 22.5 : null;
      changed();
    });
    $("fov").addEventListener("change", () => {
      const v = Number($("fov").value);
      if (v >= 1 && v <= 170) {
        state.fov_deg = v;
        changed();
      }
    });
    window.addEventListener("pagehide", () => {
      if (pushTimer !== null) {
        fetch("/api/state", { method: "PUT", headers: { "Content-Type": "application/json", "X-Charanim-Token": token }, body: JSON.stringify(state), keepalive: true });
      }
    });
    readyResolve();
  }

  // For scripts and tests: the state, the mapping of picture pixels to the screen, and a way
  // to wait until the state the page shows is on the server.
  window.charanimEditor = {
    ready,
    get state() {
      return copy(state);
    },
    get fit() {
      return fit && copy(fit);
    },
    toScreen,
    toPicture,
    flush: () => (pushTimer !== null ? pushState() : pushing),
  };

  start().catch((e) => {
    document.body.classList.add("failed");
    toast(`The editor could not start: ${e.message}`, "error");
  });
})();

// pccn's point cloud viewer: a software renderer into a 2D canvas (no WebGL, no network), so
// the page opens the same in any browser, headless ones included. The data is the JSON in the
// element #pccn-data, written by src/viz/viewer_page.rs.
"use strict";
(function () {
  const data = JSON.parse(document.getElementById("pccn-data").textContent);
  const IGNORE = 65535;

  function bytes(b64) {
    const s = atob(b64);
    const out = new Uint8Array(s.length);
    for (let i = 0; i < s.length; i++) out[i] = s.charCodeAt(i);
    return out;
  }
  const floats = (b64) => new Float32Array(bytes(b64).buffer);
  const classes16 = (b64) => new Uint16Array(bytes(b64).buffer);

  const clouds = data.clouds.map((c) => ({
    name: c.name,
    total: c.total,
    positions: floats(c.positions),
    predicted: c.predicted ? classes16(c.predicted) : null,
    truth: c.truth ? classes16(c.truth) : null,
    fields: c.fields.map((f) => ({ name: f.name, values: floats(f.values) })),
    rgb: c.rgb ? bytes(c.rgb) : null,
    flow: c.flow ? floats(c.flow) : null,
    second: c.second ? floats(c.second) : null,
    counts: c.counts,
  }));

  const canvas = document.getElementById("view");
  const ctx = canvas.getContext("2d");
  const state = { cloud: 0, colourBy: "", size: 2, hidden: new Set(), yaw: -0.6, pitch: 1.0, zoom: 1, pan: [0, 0] };

  function modes(c) {
    const m = [];
    if (c.predicted) m.push(["predicted", "predicted class"]);
    if (c.truth) m.push(["truth", "true class"]);
    if (c.predicted && c.truth) m.push(["rightwrong", "right / wrong"]);
    if (c.rgb) m.push(["rgb", "the file's colours"]);
    if (c.flow) m.push(["flow", "flow: first frame moved, over the second"]);
    c.fields.forEach((f, i) => m.push(["field" + i, f.name]));
    if (m.length === 0) m.push(["height", "height"]);
    return m;
  }

  // The cloud's bounding box: the camera looks at its centre, and its size sets the scale.
  function bounds(c) {
    const lo = [Infinity, Infinity, Infinity], hi = [-Infinity, -Infinity, -Infinity];
    const p = c.positions;
    for (let i = 0; i < p.length; i += 3) {
      for (let a = 0; a < 3; a++) {
        lo[a] = Math.min(lo[a], p[i + a]);
        hi[a] = Math.max(hi[a], p[i + a]);
      }
    }
    return { centre: [0, 1, 2].map((a) => (lo[a] + hi[a]) / 2), radius: Math.max(1e-6, Math.hypot(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]) / 2), lo, hi };
  }

  function ramp(t) {
    // Dark blue through teal and green to yellow.
    t = Math.min(1, Math.max(0, t));
    const stops = [[68, 1, 84], [59, 82, 139], [33, 145, 140], [94, 201, 98], [253, 231, 37]];
    const x = t * (stops.length - 1), i = Math.min(stops.length - 2, Math.floor(x)), f = x - i;
    return [0, 1, 2].map((k) => stops[i][k] + f * (stops[i + 1][k] - stops[i][k]));
  }

  function render() {
    const started = performance.now();
    const c = clouds[state.cloud];
    const w = canvas.width, h = canvas.height;
    const image = ctx.createImageData(w, h);
    const px = image.data;
    for (let i = 0; i < w * h; i++) {
      px[i * 4] = 24; px[i * 4 + 1] = 24; px[i * 4 + 2] = 28; px[i * 4 + 3] = 255;
    }
    const depth = new Float32Array(w * h).fill(Infinity);
    const b = c.box;
    const cy = Math.cos(state.yaw), sy = Math.sin(state.yaw), cp = Math.cos(state.pitch), sp = Math.sin(state.pitch);
    const scale = (0.45 * Math.min(w, h) * state.zoom) / b.radius;
    const size = state.size, half = Math.floor(size / 2);
    const mode = state.colourBy;
    let field = null, fieldLo = 0, fieldHi = 1;
    if (mode.startsWith("field")) {
      field = c.fields[Number(mode.slice(5))].values;
      fieldLo = Infinity; fieldHi = -Infinity;
      for (const v of field) if (Number.isFinite(v)) { fieldLo = Math.min(fieldLo, v); fieldHi = Math.max(fieldHi, v); }
    }
    const classColour = (k) => (k < data.classes.length ? data.classes[k].colour : [255, 255, 255]);
    const draw = (x, y, z, rgb) => {
      // Orbit about the box centre: yaw about the up axis (z), then pitch.
      const dx = x - b.centre[0], dy = y - b.centre[1], dz = z - b.centre[2];
      const rx = cy * dx - sy * dy, ry = sy * dx + cy * dy;
      const up = cp * dz + sp * ry, away = -sp * dz + cp * ry;
      const u = Math.round(w / 2 + scale * rx + state.pan[0]), v = Math.round(h / 2 - scale * up + state.pan[1]);
      if (u < -half || v < -half || u >= w + half || v >= h + half) return;
      for (let j = v - half; j < v - half + size; j++) {
        if (j < 0 || j >= h) continue;
        for (let i = u - half; i < u - half + size; i++) {
          if (i < 0 || i >= w) continue;
          const at = j * w + i;
          if (away < depth[at]) {
            depth[at] = away;
            px[at * 4] = rgb[0]; px[at * 4 + 1] = rgb[1]; px[at * 4 + 2] = rgb[2];
          }
        }
      }
    };
    const p = c.positions, n = p.length / 3;
    const classOf = (i) => (mode === "truth" ? (c.truth ? c.truth[i] : IGNORE) : c.predicted ? c.predicted[i] : IGNORE);
    for (let i = 0; i < n; i++) {
      const k = classOf(i);
      if (state.hidden.has(k)) continue;
      let rgb;
      if (mode === "predicted" || mode === "truth") rgb = k === IGNORE ? [128, 128, 128] : classColour(k);
      else if (mode === "rightwrong") rgb = c.truth[i] === IGNORE ? [128, 128, 128] : c.truth[i] === c.predicted[i] ? [40, 200, 40] : [230, 30, 30];
      else if (field) rgb = ramp((field[i] - fieldLo) / (fieldHi - fieldLo || 1));
      else if (mode === "rgb") rgb = [c.rgb[i * 3], c.rgb[i * 3 + 1], c.rgb[i * 3 + 2]];
      else if (mode === "flow") rgb = [80, 160, 255];
      else rgb = ramp((p[i * 3 + 2] - b.lo[2]) / (b.hi[2] - b.lo[2] || 1));
      if (mode === "flow") draw(p[i * 3] + c.flow[i * 3], p[i * 3 + 1] + c.flow[i * 3 + 1], p[i * 3 + 2] + c.flow[i * 3 + 2], rgb);
      else draw(p[i * 3], p[i * 3 + 1], p[i * 3 + 2], rgb);
    }
    if (mode === "flow" && c.second) {
      const q = c.second;
      for (let i = 0; i < q.length; i += 3) draw(q[i], q[i + 1], q[i + 2], [255, 150, 40]);
    }
    ctx.putImageData(image, 0, 0);
    document.body.dataset.renderMs = (performance.now() - started).toFixed(1);
  }

  function legend() {
    const c = clouds[state.cloud];
    const box = document.getElementById("legend");
    box.textContent = "";
    const head = document.createElement("div");
    head.className = "head";
    const shown = c.positions.length / 3;
    head.textContent = shown < c.total ? `${c.name}: ${c.total.toLocaleString()} points (${shown.toLocaleString()} shown)` : `${c.name}: ${c.total.toLocaleString()} points`;
    box.appendChild(head);
    if (!c.predicted && !c.truth) return;
    data.classes.forEach((k, i) => {
      const count = c.counts[i];
      if (!count || (count[0] === 0 && count[1] === 0)) return;
      const row = document.createElement("label");
      row.className = "row";
      const check = document.createElement("input");
      check.type = "checkbox";
      check.id = "class-toggle-" + i;
      check.checked = !state.hidden.has(i);
      check.addEventListener("change", () => {
        if (check.checked) state.hidden.delete(i); else state.hidden.add(i);
        render();
      });
      const swatch = document.createElement("span");
      swatch.className = "swatch";
      swatch.style.background = `rgb(${k.colour.join(",")})`;
      const text = document.createElement("span");
      const parts = [];
      if (c.predicted) parts.push(`${count[0].toLocaleString()} predicted`);
      if (c.truth) parts.push(`${count[1].toLocaleString()} true`);
      text.textContent = `${k.name} (${parts.join(", ")})`;
      row.append(check, swatch, text);
      box.appendChild(row);
    });
  }

  function choose(index) {
    state.cloud = index;
    const c = clouds[index];
    c.box = c.box || bounds(c);
    const select = document.getElementById("colour");
    select.textContent = "";
    for (const [value, label] of modes(c)) {
      const o = document.createElement("option");
      o.value = value; o.textContent = label;
      select.appendChild(o);
    }
    state.colourBy = select.value;
    legend();
    render();
  }

  function resize() {
    canvas.width = Math.max(100, window.innerWidth - document.getElementById("side").offsetWidth);
    canvas.height = Math.max(100, window.innerHeight);
    render();
  }

  // One frame per animation frame however many mouse events arrive: a large cloud stays usable.
  let pending = false;
  function later() {
    if (pending) return;
    pending = true;
    requestAnimationFrame(() => { pending = false; render(); });
  }

  // Controls: drag to orbit, shift-drag or right-drag to pan, the wheel to zoom.
  let drag = null;
  canvas.addEventListener("contextmenu", (e) => e.preventDefault());
  canvas.addEventListener("mousedown", (e) => (drag = { x: e.clientX, y: e.clientY, pan: e.shiftKey || e.button === 2 }));
  window.addEventListener("mouseup", () => (drag = null));
  window.addEventListener("mousemove", (e) => {
    if (!drag) return;
    const dx = e.clientX - drag.x, dy = e.clientY - drag.y;
    drag.x = e.clientX; drag.y = e.clientY;
    if (drag.pan) { state.pan[0] += dx; state.pan[1] += dy; }
    else { state.yaw += dx * 0.01; state.pitch = Math.min(Math.PI, Math.max(0, state.pitch + dy * 0.01)); }
    later();
  });
  canvas.addEventListener("wheel", (e) => {
    e.preventDefault();
    state.zoom *= Math.exp(-e.deltaY * 0.001);
    later();
  }, { passive: false });
  document.getElementById("size").addEventListener("input", (e) => { state.size = Number(e.target.value); render(); });
  document.getElementById("colour").addEventListener("change", (e) => { state.colourBy = e.target.value; render(); });
  const files = document.getElementById("cloud");
  clouds.forEach((c, i) => {
    const o = document.createElement("option");
    o.value = i; o.textContent = c.name;
    files.appendChild(o);
  });
  files.addEventListener("change", (e) => choose(Number(e.target.value)));
  if (clouds.length < 2) files.style.display = "none";
  window.addEventListener("resize", resize);

  choose(0);
  resize();
  // `#toggle=3,5`: the legend's own checkboxes clicked, as a person would (for tests).
  const toggled = /toggle=([0-9,]+)/.exec(location.hash);
  if (toggled) for (const k of toggled[1].split(",")) document.getElementById("class-toggle-" + k)?.click();
  document.body.dataset.ready = "yes";
})();

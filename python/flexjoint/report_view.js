// The diagnosis report's 3-D view (flexjoint.report, docs/diagnosis.md "The report page"): a
// hand-written orthographic wire-frame on a 2-D canvas, inlined into the page (no network, no
// library). Reads the JSON in #fj-data (made by python/flexjoint/report.py from the Rust
// report's `view`); computes nothing but screen positions and colours.
(function () {
  "use strict";
  const D = JSON.parse(document.getElementById("fj-data").textContent);
  const cv = document.getElementById("fj-view");
  const ctx = cv.getContext("2d");
  const status = document.getElementById("fj-hover");
  const xyz = new Map(D.nodes.map((n) => [n.id, n.xyz]));
  const row = new Map(D.shape_nodes.map((id, i) => [id, i]));
  const lo = [0, 1, 2].map((k) => Math.min(...D.nodes.map((n) => n.xyz[k])));
  const hi = [0, 1, 2].map((k) => Math.max(...D.nodes.map((n) => n.xyz[k])));
  const centre = lo.map((v, k) => (v + hi[k]) / 2);
  const span = Math.max(...hi.map((v, k) => v - lo[k]), 1e-9);
  const radius = Math.max(Math.hypot(...hi.map((v, k) => v - lo[k])) / 2, 1e-9);
  const view = { yaw: -0.7, pitch: 0.45, zoom: 1, px: 0, py: 0 };
  const hl = new Set(D.highlight.elements);
  const hlNodes = new Set(D.highlight.nodes);

  // Viridis at five stops: the localization statistic T on a log scale, 0 .. max T, the top at
  // least 30 (beyond the 1e-5 tail of chi2(4)), so that members of a test without a gap do not
  // look hot.
  const STOPS = [[68, 1, 84], [59, 82, 139], [33, 145, 140], [94, 201, 98], [253, 231, 37]];
  const tmax = Math.max(30, ...D.elements.map((e) => e.statistic || 0));
  function colour(t) {
    if (t === null || t === undefined) return "#b8b8b8";
    const u = Math.min(Math.max(Math.log1p(t) / Math.log1p(tmax), 0), 1) * (STOPS.length - 1);
    const i = Math.min(Math.floor(u), STOPS.length - 2), f = u - i;
    const c = STOPS[i].map((a, k) => Math.round(a + f * (STOPS[i + 1][k] - a)));
    return `rgb(${c[0]},${c[1]},${c[2]})`;
  }

  function size() {
    const w = cv.clientWidth, h = cv.clientHeight, r = window.devicePixelRatio || 1;
    cv.width = Math.round(w * r); cv.height = Math.round(h * r);
    ctx.setTransform(r, 0, 0, r, 0, 0);
    return [w, h];
  }
  let W = 0, H = 0;
  // z up; yaw about z, then pitch about the screen's horizontal axis.
  function project(p) {
    const x = p[0] - centre[0], y = p[1] - centre[1], z = p[2] - centre[2];
    const cy = Math.cos(view.yaw), sy = Math.sin(view.yaw), cp = Math.cos(view.pitch), sp = Math.sin(view.pitch);
    const x1 = cy * x - sy * y, y1 = sy * x + cy * y;
    const s = view.zoom * 0.46 * Math.min(W, H) / radius;
    return [W / 2 + view.px + s * x1, H / 2 + view.py - s * (z * cp - y1 * sp), z * sp + y1 * cp];
  }

  const caseSel = document.getElementById("fj-case");
  const shapeSel = document.getElementById("fj-shape");
  const exag = document.getElementById("fj-exaggeration");
  function shape() { return D.shapes.find((s) => s.case === caseSel.value); }
  // Display exaggeration: the largest translation of the case drawn at `exag` percent of the span.
  function scaleOf(rows) {
    let m = 0;
    for (const r of rows) m = Math.max(m, Math.hypot(r[0], r[1], r[2]));
    return m > 0 ? (Number(exag.value) / 100) * span / m : 0;
  }
  function displaced(rows, k, id) {
    const p = xyz.get(id), i = row.get(id);
    if (i === undefined || !rows) return p;
    return [p[0] + k * rows[i][0], p[1] + k * rows[i][1], p[2] + k * rows[i][2]];
  }
  function measuredRows(sh) {
    // The model's translations where nothing was read, the readings where they were.
    const rows = sh.before.map((r) => r.slice());
    for (const r of D.readings) {
      if (r.case !== sh.case || r.dof[0] !== "u" || !row.has(r.node)) continue;
      rows[row.get(r.node)]["xyz".indexOf(r.dof[1])] = r.measured;
    }
    return rows;
  }

  function line(a, b, col, w, dash) {
    ctx.beginPath(); ctx.setLineDash(dash || []); ctx.strokeStyle = col; ctx.lineWidth = w;
    ctx.moveTo(a[0], a[1]); ctx.lineTo(b[0], b[1]); ctx.stroke(); ctx.setLineDash([]);
  }
  function marker(p, kind, col) {
    ctx.beginPath(); ctx.strokeStyle = col; ctx.fillStyle = col; ctx.lineWidth = 2;
    if (kind === "joint") { ctx.moveTo(p[0], p[1] - 7); ctx.lineTo(p[0] + 7, p[1]); ctx.lineTo(p[0], p[1] + 7); ctx.lineTo(p[0] - 7, p[1]); ctx.closePath(); ctx.stroke(); }
    else if (kind === "support") { ctx.moveTo(p[0], p[1]); ctx.lineTo(p[0] + 6, p[1] + 10); ctx.lineTo(p[0] - 6, p[1] + 10); ctx.closePath(); ctx.fill(); }
    else if (kind === "sensor") { ctx.rect(p[0] - 3, p[1] - 3, 6, 6); ctx.fill(); }
    else if (kind === "ring") { ctx.lineWidth = 3; ctx.arc(p[0], p[1], 11, 0, 2 * Math.PI); ctx.stroke(); }
    else { ctx.arc(p[0], p[1], 3, 0, 2 * Math.PI); ctx.fill(); }
  }

  function draw() {
    [W, H] = size();
    ctx.clearRect(0, 0, W, H);
    const P = new Map(D.nodes.map((n) => [n.id, project(n.xyz)]));
    const members = D.elements.map((e) => [e, P.get(e.nodes[0]), P.get(e.nodes[1])]);
    members.sort((a, b) => (a[1][2] + a[2][2]) - (b[1][2] + b[2][2]));
    for (const [e, a, b] of members) {
      if (hl.has(e.id)) { line(a, b, "#000", 13); line(a, b, "#ff2da0", 10); }
      line(a, b, colour(e.statistic), 3, e.statistic === null ? [4, 3] : null);
    }
    const sh = shape();
    const mode = shapeSel.value;
    if (sh && mode !== "none") {
      const k = scaleOf(sh.before);
      const sets = [];
      if (mode === "before" || mode === "both") sets.push([sh.before, "#d0501b", "model at the baseline estimate"]);
      if ((mode === "after" || mode === "both") && sh.after) sets.push([sh.after, "#1b6fd0", "adapted model"]);
      if (mode === "measured") { sets.push([sh.before, "#d0501b"]); sets.push([measuredRows(sh), "#111"]); }
      for (const [rows, col] of sets) {
        for (const e of D.elements) {
          line(project(displaced(rows, k, e.nodes[0])), project(displaced(rows, k, e.nodes[1])), col, 1.5, [6, 3]);
        }
      }
    }
    for (const s of D.supports) marker(P.get(s), "support", "#444");
    for (const j of D.joints) marker(P.get(j.node), "joint", "#c00000");
    const sensed = new Set(D.readings.filter((r) => !sh || r.case === sh.case).map((r) => r.node));
    for (const n of sensed) if (P.has(n)) marker(P.get(n), "sensor", "#0a7d2c");
    for (const n of hlNodes) if (P.has(n)) marker(P.get(n), "ring", "#e0007a");
    for (const l of (D.loads[caseSel.value] || [])) {
      const p = P.get(l.node);
      if (!p) continue;
      if (l.dof[0] === "u") {
        const d = [0, 0, 0]; d["xyz".indexOf(l.dof[1])] = Math.sign(l.value) * span * 0.12;
        const q = project([xyz.get(l.node)[0] - d[0], xyz.get(l.node)[1] - d[1], xyz.get(l.node)[2] - d[2]]);
        line(q, p, "#7a3db8", 2);
        ctx.beginPath(); ctx.fillStyle = "#7a3db8"; ctx.arc(p[0], p[1], 3.5, 0, 2 * Math.PI); ctx.fill();
      } else {
        ctx.beginPath(); ctx.strokeStyle = "#7a3db8"; ctx.lineWidth = 2; ctx.arc(p[0], p[1], 9, 0.3, 5.5); ctx.stroke();
      }
    }
    ctx.fillStyle = "#222"; ctx.font = "11px sans-serif";
    for (const n of new Set([...D.joints.map((j) => j.node), ...hlNodes])) {
      if (P.has(n)) ctx.fillText(String(n), P.get(n)[0] + 9, P.get(n)[1] - 9);
    }
    for (const [e, a, b] of members) if (hl.has(e.id)) ctx.fillText(`element ${e.id}`, (a[0] + b[0]) / 2 + 8, (a[1] + b[1]) / 2 + 14);
    cv.dataset.drawnMembers = String(members.length);
  }

  function legend() {
    const lg = document.getElementById("fj-legend"), g = lg.getContext("2d");
    const w = lg.width, grad = g.createLinearGradient(0, 0, w, 0);
    STOPS.forEach((c, i) => grad.addColorStop(i / (STOPS.length - 1), `rgb(${c[0]},${c[1]},${c[2]})`));
    g.fillStyle = grad; g.fillRect(0, 0, w, lg.height);
    const ticks = document.getElementById("fj-legend-ticks");
    ticks.textContent = "";
    for (const f of [0, 0.25, 0.5, 0.75, 1]) {
      const t = Math.expm1(f * Math.log1p(tmax));
      const s = document.createElement("span");
      s.style.left = `${f * 100}%`; s.textContent = t < 10 ? t.toFixed(1) : t.toFixed(0);
      ticks.appendChild(s);
    }
  }

  function nearest(mx, my) {
    let best = null, bd = 8;
    for (const e of D.elements) {
      const a = project(xyz.get(e.nodes[0])), b = project(xyz.get(e.nodes[1]));
      const dx = b[0] - a[0], dy = b[1] - a[1], L = dx * dx + dy * dy || 1;
      const t = Math.min(Math.max(((mx - a[0]) * dx + (my - a[1]) * dy) / L, 0), 1);
      const d = Math.hypot(mx - a[0] - t * dx, my - a[1] - t * dy);
      if (d < bd) { bd = d; best = e; }
    }
    return best;
  }

  // Pointer input (mouse, pen and touch alike): drag rotates, shift-drag pans, two fingers
  // pinch-zoom, the wheel zooms, a double click resets.
  const ptrs = new Map();
  let pinch = 0;
  cv.addEventListener("pointerdown", (ev) => { cv.setPointerCapture(ev.pointerId); ptrs.set(ev.pointerId, [ev.clientX, ev.clientY]); });
  const up = (ev) => { ptrs.delete(ev.pointerId); pinch = 0; };
  cv.addEventListener("pointerup", up); cv.addEventListener("pointercancel", up);
  cv.addEventListener("pointermove", (ev) => {
    const r = cv.getBoundingClientRect();
    if (!ptrs.has(ev.pointerId)) {
      const e = nearest(ev.clientX - r.left, ev.clientY - r.top);
      status.textContent = e ? `element ${e.id} (nodes ${e.nodes[0]}-${e.nodes[1]}): ` +
        (e.statistic === null ? "not screened" : `T = ${e.statistic.toPrecision(4)} on ${e.rank} dof, calibrated p = ${e.p_value === null ? "n/a" : e.p_value.toPrecision(3)}`) : "";
      return;
    }
    const [x0, y0] = ptrs.get(ev.pointerId);
    ptrs.set(ev.pointerId, [ev.clientX, ev.clientY]);
    if (ptrs.size === 2) {
      const [p, q] = [...ptrs.values()], d = Math.hypot(p[0] - q[0], p[1] - q[1]);
      if (pinch > 0) view.zoom = Math.min(Math.max(view.zoom * d / pinch, 0.2), 20);
      pinch = d;
    } else if (ev.shiftKey) { view.px += ev.clientX - x0; view.py += ev.clientY - y0; }
    else {
      view.yaw += (ev.clientX - x0) * 0.01;
      view.pitch = Math.min(Math.max(view.pitch + (ev.clientY - y0) * 0.01, -1.55), 1.55);
    }
    draw();
  });
  cv.addEventListener("wheel", (ev) => { ev.preventDefault(); view.zoom = Math.min(Math.max(view.zoom * Math.exp(-ev.deltaY * 0.001), 0.2), 20); draw(); }, { passive: false });
  cv.addEventListener("dblclick", () => { Object.assign(view, { yaw: -0.7, pitch: 0.45, zoom: 1, px: 0, py: 0 }); draw(); });
  for (const el of [caseSel, shapeSel, exag]) el.addEventListener("input", draw);
  window.addEventListener("resize", draw);
  window.addEventListener("beforeprint", draw);

  // Residual chart: the reading under the pointer named.
  const rl = document.getElementById("fj-residual-label");
  for (const bar of document.querySelectorAll("#fj-residuals [data-reading]")) {
    bar.addEventListener("pointerenter", () => { rl.textContent = bar.dataset.reading; });
  }

  legend();
  draw();
  cv.dataset.highlighted = D.elements.filter((e) => hl.has(e.id)).map((e) => e.id).join(" ");
  document.body.dataset.viewReady = "1";
})();

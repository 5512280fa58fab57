// ugvnet run view: one canvas per run, one shared clock. No dependencies.
// Data: the JSON in #ugvnet-data ({runs: [...]}, layout in docs/view.md).
(function () {
  "use strict";
  const DATA = JSON.parse(document.getElementById("ugvnet-data").textContent);
  const RUNS = DATA.runs;
  const KINDS = ["hello", "rreq", "rrep", "rerr", "rrep-ack", "other"];
  const KIND_COLOUR = {
    hello: "rgba(120,160,200,0.35)", rreq: "#f39c12", rrep: "#27ae60",
    rerr: "#c0392b", "rrep-ack": "#16a085", other: "#7f8c8d",
  };
  // flow colours avoid the mark colours (RREQ orange, RREP green, RERR/break red, local
  // forward purple, estimate brown)
  const FLOW_COLOURS = ["#1f77b4", "#e377c2", "#17becf", "#393b79", "#bcbd22", "#637939",
    "#7f7f7f", "#6baed6"];
  const MARK_S = 0.3;    // a packet hop or control transmission stays drawn this long (sim s) at <= 1x
  const BREAK_S = 1.0;   // link breaks, local forwards and drops stay drawn this long
  const ESTIMATE_COLOUR = "rgba(139,90,43,0.6)";
  const DURATION = Math.min(...RUNS.map((r) => r.meta.duration_s));

  // ------------------------------------------------------------ helpers
  function upper(arr, x) { // first index with arr[i] > x
    let lo = 0, hi = arr.length;
    while (lo < hi) { const m = (lo + hi) >> 1; if (arr[m] <= x) lo = m + 1; else hi = m; }
    return lo;
  }
  function lower(arr, x) { // first index with arr[i] >= x
    let lo = 0, hi = arr.length;
    while (lo < hi) { const m = (lo + hi) >> 1; if (arr[m] < x) lo = m + 1; else hi = m; }
    return lo;
  }
  const ID_TEXT = Array.from({ length: Math.max(...RUNS.map((r) => r.meta.nodes)) }, (_, i) => String(i));
  function clampTime(t) { return Math.min(Math.max(Number.isFinite(t) ? t : 0, 0), DURATION); }
  function markWindow() { return MARK_S * Math.max(1, view.speed); }

  // ------------------------------------------------------------ per-run model
  function Panel(run, index, host) {
    this.run = run;
    this.meta = run.meta;
    this.n = run.meta.nodes;
    const box = document.createElement("div");
    box.className = "panel";
    const title = document.createElement("div");
    title.className = "panel-title";
    title.textContent = run.meta.protocol;
    box.appendChild(title);
    this.canvas = document.createElement("canvas");
    this.canvas.dataset.panel = String(index);
    box.appendChild(this.canvas);
    this.counter = document.createElement("div");
    this.counter.className = "counters";
    box.appendChild(this.counter);
    host.appendChild(box);
    this.ctx = this.canvas.getContext("2d");
    this.pos = new Float64Array(this.n * 2);
    this.cursor = new Int32Array(this.n);
    this.control = run.control || { t: [], from: [], to: [], kind: [], origin: [] };
    this.breaks = run.breaks || { t: [], from: [], to: [] };
    this.local = run.local_forwards || { t: [], from: [], to: [] };
    this.drops = run.drops || { t: [], node: [], uid: [], reason: [] };
    this.routes = run.routes || [];
    this.tables = run.tables || [];
    this.est = indexEstimates(run.estimates, this.n);
    this.state = {};
  }

  function indexEstimates(est, n) {
    if (!est || !est.t.length) return null;
    const per = Array.from({ length: n }, () => ({ t: [], x: [], y: [], s: [] }));
    for (let i = 0; i < est.t.length; i++) {
      const p = per[est.node[i]];
      p.t.push(est.t[i]); p.x.push(est.x[i]); p.y.push(est.y[i]); p.s.push(est.sigma_m[i]);
    }
    return per;
  }

  Panel.prototype.resize = function (width) {
    const m = this.meta;
    const dpr = window.devicePixelRatio || 1;
    const w = Math.max(200, width);
    const h = w * m.height_m / m.width_m;
    this.canvas.style.width = w + "px";
    this.canvas.style.height = h + "px";
    this.canvas.width = Math.round(w * dpr);
    this.canvas.height = Math.round(h * dpr);
    this.scale = w / m.width_m * dpr;
    this.cssScale = w / m.width_m;
    this.dpr = dpr;
  };

  Panel.prototype.positionsAt = function (t) {
    const P = this.run.positions;
    for (let i = 0; i < this.n; i++) {
      const k = P[i];
      const kt = k.t;
      let j = this.cursor[i];
      // the cursor makes playback O(1) per node; seeking falls back to a binary search
      if (j >= kt.length - 1 || kt[j] > t || kt[j + 1] < t) j = Math.max(0, upper(kt, t) - 1);
      this.cursor[i] = j;
      if (j >= kt.length - 1 || t <= kt[0]) {
        const q = t <= kt[0] ? 0 : kt.length - 1;
        this.pos[2 * i] = k.x[q]; this.pos[2 * i + 1] = k.y[q];
      } else {
        const w = (t - kt[j]) / (kt[j + 1] - kt[j] || 1);
        this.pos[2 * i] = k.x[j] + (k.x[j + 1] - k.x[j]) * w;
        this.pos[2 * i + 1] = k.y[j] + (k.y[j + 1] - k.y[j]) * w;
      }
    }
  };

  Panel.prototype.routesAt = function (t) {
    return this.routes.map((h, flow) => {
      const k = upper(h.t, t) - 1;
      return { flow: flow, path: k >= 0 ? h.path[k] : [] };
    });
  };

  Panel.prototype.tableAt = function (node, t) {
    const h = this.tables[node];
    if (!h) return null;
    const k = upper(h.t, t) - 1;
    if (k < 0) return null;
    return { t: h.t[k], rows: h.rows[k], neighbours: h.neighbours[k], buffered: h.buffered[k] };
  };

  function span(cols, t, window) { return [lower(cols.t, t - window), upper(cols.t, t)]; }

  Panel.prototype.draw = function (t) {
    const c = this.ctx, s = this.scale, m = this.meta, P = this.pos, n = this.n;
    const H = this.canvas.height;
    const X = (x) => x * s, Y = (y) => H - y * s;
    const win = markWindow();
    this.positionsAt(t);
    c.setTransform(1, 0, 0, 1, 0, 0);
    c.fillStyle = "#fbfbf8";
    c.fillRect(0, 0, this.canvas.width, H);
    c.strokeStyle = "#ccc"; c.lineWidth = 1;
    c.strokeRect(0.5, 0.5, this.canvas.width - 1, H - 1);
    // base stations
    c.fillStyle = "#555";
    for (const [x, y] of this.run.stations || []) {
      c.fillRect(X(x) - 4 * this.dpr, Y(y) - 4 * this.dpr, 8 * this.dpr, 8 * this.dpr);
    }
    // links in range
    const r2 = m.range_m * m.range_m;
    c.strokeStyle = "#dedede"; c.lineWidth = this.dpr; // opaque: blending 700 lines costs more
    c.beginPath();
    let links = 0;
    for (let i = 0; i < n && view.layers.links; i++) {
      const xi = P[2 * i], yi = P[2 * i + 1];
      for (let j = i + 1; j < n; j++) {
        const dx = P[2 * j] - xi, dy = P[2 * j + 1] - yi;
        if (dx * dx + dy * dy <= r2) { c.moveTo(X(xi), Y(yi)); c.lineTo(X(P[2 * j]), Y(P[2 * j + 1])); links++; }
      }
    }
    c.stroke();
    // flow routes (the routers' next hops from the source)
    const routes = this.routesAt(t);
    if (!view.layers.routes) routes.length = 0;
    c.lineWidth = 5 * this.dpr; c.lineJoin = "round";
    for (const r of routes) {
      if (r.path.length < 2) continue;
      const dst = m.flows[r.flow][1];
      c.strokeStyle = FLOW_COLOURS[r.flow % FLOW_COLOURS.length];
      c.globalAlpha = 0.45;
      c.setLineDash(r.path[r.path.length - 1] === dst ? [] : [8 * this.dpr, 6 * this.dpr]);
      c.beginPath();
      r.path.forEach((v, k) => (k ? c.lineTo : c.moveTo).call(c, X(P[2 * v]), Y(P[2 * v + 1])));
      c.stroke();
    }
    c.setLineDash([]); c.globalAlpha = 1;
    // control transmissions: broadcasts as rings growing to the range, unicasts as lines
    const ctl = this.control;
    const [c0, c1] = span(ctl, t, win);
    const drawnControl = [];
    for (let i = c0; i < c1 && view.layers.control; i++) {
      const kind = KINDS[ctl.kind[i]];
      if (kind === "hello" && !view.showHello) continue;
      const a = ctl.from[i], b = ctl.to[i], age = (t - ctl.t[i]) / win;
      c.strokeStyle = KIND_COLOUR[kind];
      c.lineWidth = (kind === "hello" ? 1 : 2) * this.dpr;
      c.globalAlpha = 1 - 0.7 * age;
      c.beginPath();
      if (b < 0) c.arc(X(P[2 * a]), Y(P[2 * a + 1]), Math.max(1, age * m.range_m * s), 0, 2 * Math.PI);
      else { c.moveTo(X(P[2 * a]), Y(P[2 * a + 1])); c.lineTo(X(P[2 * b]), Y(P[2 * b + 1])); }
      c.stroke();
      drawnControl.push({ t: ctl.t[i], from: a, to: b, kind: kind });
    }
    c.globalAlpha = 1;
    // data packet hops: a dot travelling along the link
    const hp = this.run.hops;
    const [h0, h1] = span(hp, t, win);
    const drawnHops = [];
    c.lineWidth = 2 * this.dpr;
    for (let i = h0; i < h1; i++) {
      const a = hp.from[i], b = hp.to[i], age = (t - hp.t[i]) / win;
      const ax = X(P[2 * a]), ay = Y(P[2 * a + 1]), bx = X(P[2 * b]), by = Y(P[2 * b + 1]);
      c.strokeStyle = FLOW_COLOURS[Math.max(0, hp.flow[i]) % FLOW_COLOURS.length];
      c.beginPath(); c.moveTo(ax, ay); c.lineTo(bx, by); c.stroke();
      c.fillStyle = c.strokeStyle;
      c.beginPath(); c.arc(ax + (bx - ax) * age, ay + (by - ay) * age, 4 * this.dpr, 0, 2 * Math.PI); c.fill();
      drawnHops.push({ t: hp.t[i], from: a, to: b, uid: hp.uid[i], flow: hp.flow[i] });
    }
    // link breaks (red X on the link), local forwards (purple ring), drops (black x)
    const drawnBreaks = [];
    const [b0, b1] = span(this.breaks, t, BREAK_S);
    c.strokeStyle = "#e00"; c.lineWidth = 3 * this.dpr;
    for (let i = b0; i < b1; i++) {
      const a = this.breaks.from[i], b = this.breaks.to[i];
      const mx = X((P[2 * a] + P[2 * b]) / 2), my = Y((P[2 * a + 1] + P[2 * b + 1]) / 2), d = 7 * this.dpr;
      c.beginPath(); c.moveTo(mx - d, my - d); c.lineTo(mx + d, my + d); c.moveTo(mx + d, my - d); c.lineTo(mx - d, my + d); c.stroke();
      drawnBreaks.push({ t: this.breaks.t[i], from: a, to: b });
    }
    const [l0, l1] = span(this.local, t, BREAK_S);
    c.strokeStyle = "#8e44ad"; c.lineWidth = 3 * this.dpr;
    for (let i = l0; i < l1; i++) {
      const a = this.local.from[i];
      c.beginPath(); c.arc(X(P[2 * a]), Y(P[2 * a + 1]), 13 * this.dpr, 0, 2 * Math.PI); c.stroke();
    }
    const [d0, d1] = span(this.drops, t, BREAK_S);
    c.strokeStyle = "#000"; c.lineWidth = 2 * this.dpr;
    for (let i = d0; i < d1; i++) {
      const a = this.drops.node[i], x = X(P[2 * a]), y = Y(P[2 * a + 1]) - 12 * this.dpr, d = 4 * this.dpr;
      c.beginPath(); c.moveTo(x - d, y - d); c.lineTo(x + d, y + d); c.moveTo(x + d, y - d); c.lineTo(x - d, y + d); c.stroke();
    }
    // position estimates (locpred-let Hellos): 2-sigma circle and a line to the true position
    const drawnEstimates = [];
    if (this.est && view.layers.estimates) {
      c.strokeStyle = ESTIMATE_COLOUR; c.lineWidth = this.dpr;
      c.beginPath();
      for (let i = 0; i < n; i++) {
        const e = this.est[i]; const k = upper(e.t, t) - 1;
        if (k < 0) continue;
        const ex = X(e.x[k]), ey = Y(e.y[k]), er = Math.max(2 * this.dpr, 2 * e.s[k] * s);
        c.moveTo(ex + er, ey); c.arc(ex, ey, er, 0, 2 * Math.PI);
        c.moveTo(ex, ey); c.lineTo(X(P[2 * i]), Y(P[2 * i + 1]));
        drawnEstimates.push({ node: i, t: e.t[k], x: e.x[k], y: e.y[k], sigma_m: e.s[k] });
      }
      c.stroke();
    }
    // nodes and ids; flow endpoints ringed in the flow's colour
    const ends = {};
    m.flows.forEach((f, k) => { ends[f[0]] = k; ends[f[1]] = k; });
    const rad = 4.5 * this.dpr;
    c.fillStyle = "#2c3e50";
    c.beginPath();
    for (let i = 0; i < n; i++) {
      const x = X(P[2 * i]), y = Y(P[2 * i + 1]);
      c.moveTo(x + rad, y); c.arc(x, y, rad, 0, 2 * Math.PI);
    }
    c.fill();
    c.lineWidth = 2.5 * this.dpr;
    for (const key in ends) {
      const i = Number(key), x = X(P[2 * i]), y = Y(P[2 * i + 1]);
      c.strokeStyle = FLOW_COLOURS[ends[i] % FLOW_COLOURS.length];
      c.beginPath(); c.arc(x, y, rad + 3 * this.dpr, 0, 2 * Math.PI); c.stroke();
    }
    // ids: one font set per frame, then plain fillText (cheaper than blitting sprites,
    // which forces a canvas-to-canvas copy per call on software-rendered canvases)
    if (view.layers.ids) {
      c.font = `${10 * this.dpr}px sans-serif`; c.textBaseline = "bottom"; c.fillStyle = "#333";
      for (let i = 0; i < n; i++) c.fillText(ID_TEXT[i] || String(i), X(P[2 * i]) + rad, Y(P[2 * i + 1]) - rad * 0.3);
    }
    // counters
    const gen = upper(this.run.generated, t), del = upper(this.run.delivered, t);
    const dropped = upper(this.drops.t, t), ctlSoFar = upper(ctl.t, t);
    const counters = {
      pdr: gen ? del / gen : null, generated: gen, delivered: del, dropped: dropped,
      in_flight: gen - del - dropped, control: ctlSoFar, links: links,
    };
    this.counter.textContent =
      `PDR so far ${counters.pdr === null ? "-" : counters.pdr.toFixed(3)} (${del}/${gen}) · ` +
      `in flight ${counters.in_flight} · dropped ${dropped} · control packets ${ctlSoFar}`;
    const positions = [];
    for (let i = 0; i < n; i++) positions.push([P[2 * i], P[2 * i + 1]]);
    this.state = {
      protocol: m.protocol, positions: positions, routes: routes, hops: drawnHops,
      control: drawnControl, breaks: drawnBreaks, estimates: drawnEstimates, counters: counters,
    };
  };

  // ------------------------------------------------------------ page
  const view = {
    t: 0, duration: DURATION, playing: false, speed: 1, showHello: false,
    layers: { links: true, routes: true, control: true, estimates: true, ids: true },
    frames: 0, frameTimes: [], errors: [], hover: { panel: null, node: -1 }, panels: [],
  };
  window.ugvnetView = view;
  window.addEventListener("error", (e) => view.errors.push(String(e.message)));

  const host = document.getElementById("panels");
  const panels = RUNS.map((run, i) => new Panel(run, i, host));
  const slider = document.getElementById("time");
  const clock = document.getElementById("clock");
  const playBtn = document.getElementById("play");
  const speedIn = document.getElementById("speed");
  const speedOut = document.getElementById("speed-value");
  const tooltip = document.getElementById("tooltip");
  slider.max = String(DURATION);

  function layout() { // panels side by side, as large as the window allows
    const availW = ((host.clientWidth || window.innerWidth) - 16 * (panels.length - 1)) / panels.length;
    const availH = window.innerHeight - host.getBoundingClientRect().top - 40;
    const m = RUNS[0].meta;
    panels.forEach((p) => p.resize(Math.min(availW, availH * m.width_m / m.height_m)));
    render();
  }

  function render() {
    panels.forEach((p) => p.draw(view.t));
    view.panels = panels.map((p) => p.state);
    slider.value = String(view.t);
    clock.textContent = `t = ${view.t.toFixed(2)} s / ${DURATION.toFixed(0)} s`;
  }

  view.seek = function (t) { view.t = clampTime(t); render(); return view.t; };
  view.play = function () { view.playing = true; playBtn.textContent = "Pause"; last = null; };
  view.pause = function () { view.playing = false; playBtn.textContent = "Play"; };
  view.setSpeed = function (x) {
    view.speed = Math.min(20, Math.max(0.1, Number(x) || 1));
    speedIn.value = String(Math.log10(view.speed)); speedOut.textContent = `${view.speed.toFixed(1)}x`;
  };
  // the next event of a kind after the current time, over all panels
  view.nextEvent = function (kind) {
    let best = Infinity;
    const after = view.t + 1e-6;
    for (const p of panels) {
      let cols = null, keep = () => true;
      if (kind === "break") cols = p.breaks;
      else if (kind === "local") cols = p.local;
      else if (kind === "drop") cols = p.drops;
      else if (kind === "discovery") { cols = p.control; keep = (i) => cols.kind[i] === 1 && cols.origin[i] === cols.from[i]; }
      else if (kind === "rerr") { cols = p.control; keep = (i) => cols.kind[i] === 3; }
      if (!cols) continue;
      for (let i = upper(cols.t, after); i < cols.t.length; i++) if (keep(i)) { best = Math.min(best, cols.t[i]); break; }
    }
    if (best === Infinity) return null;
    view.pause();
    view.seek(best + 1e-5);
    return best;
  };

  let last = null;
  function frame(now) {
    if (view.playing) {
      if (last !== null) view.t = clampTime(view.t + (now - last) / 1000 * view.speed);
      if (view.t >= DURATION) view.pause();
      render();
      view.frames++;
      if (view.frameTimes.length < 100000) view.frameTimes.push(now);
    }
    last = now;
    requestAnimationFrame(frame);
  }

  function hashTime() {
    const m = /(?:^|[#&])t=([^&]*)/.exec(window.location.hash);
    return m ? clampTime(parseFloat(m[1])) : 0;
  }

  playBtn.addEventListener("click", () => (view.playing ? view.pause() : view.play()));
  slider.addEventListener("input", () => { view.pause(); view.seek(parseFloat(slider.value)); });
  speedIn.addEventListener("input", () => view.setSpeed(Math.pow(10, parseFloat(speedIn.value))));
  document.getElementById("hello").addEventListener("change", (e) => { view.showHello = e.target.checked; render(); });
  document.querySelectorAll("[data-next]").forEach((b) =>
    b.addEventListener("click", () => view.nextEvent(b.dataset.next)));
  window.addEventListener("hashchange", () => view.seek(hashTime()));
  window.addEventListener("resize", layout);
  host.addEventListener("mousemove", (ev) => {
    const cv = ev.target.closest("canvas");
    if (!cv) { tooltip.hidden = true; return; }
    const p = panels[Number(cv.dataset.panel)], rect = cv.getBoundingClientRect();
    const mx = (ev.clientX - rect.left) * p.dpr, my = (ev.clientY - rect.top) * p.dpr;
    let best = -1, bestD = (10 * p.dpr) ** 2;
    for (let i = 0; i < p.n; i++) {
      const dx = p.pos[2 * i] * p.scale - mx, dy = p.canvas.height - p.pos[2 * i + 1] * p.scale - my;
      if (dx * dx + dy * dy < bestD) { best = i; bestD = dx * dx + dy * dy; }
    }
    view.hover = { panel: best >= 0 ? p : null, node: best };
    if (best < 0) { tooltip.hidden = true; return; }
    tooltip.hidden = false;
    tooltip.style.left = `${ev.pageX + 14}px`; tooltip.style.top = `${ev.pageY + 14}px`;
    tooltip.replaceChildren(tooltipContent(p, best));
  });

  function tooltipContent(p, node) {
    const frag = document.createDocumentFragment();
    const head = document.createElement("b");
    head.textContent = `node ${node} (${p.meta.protocol}) at (${p.pos[2 * node].toFixed(0)}, ${p.pos[2 * node + 1].toFixed(0)}) m`;
    frag.appendChild(head);
    const tab = p.tableAt(node, view.t);
    const info = document.createElement("div");
    if (!tab) { info.textContent = "no table sample yet"; frag.appendChild(info); return frag; }
    const contact = tab.neighbours.some((nb) => nb[1] >= 0);
    info.textContent = `tables sampled at ${tab.t.toFixed(1)} s · discovery buffer ${tab.buffered} packets`;
    frag.appendChild(info);
    const table = document.createElement("table");
    const row = (cells, tag) => {
      const tr = document.createElement("tr");
      cells.forEach((v) => { const td = document.createElement(tag); td.textContent = String(v); tr.appendChild(td); });
      table.appendChild(tr);
    };
    row(["dest", "next hop", "hops", contact ? "contact (Hellos)" : ""], "th");
    tab.neighbours.forEach((nb) => row([nb[0], nb[0], 1, nb[1] >= 0 ? nb[1] : ""], "td"));
    tab.rows.forEach((r) => {
      const nb = tab.neighbours.find((x) => x[0] === r[1]);
      row([r[0], r[1], r[2], nb && nb[1] >= 0 ? nb[1] : ""], "td");
    });
    frag.appendChild(table);
    const nbs = document.createElement("div");
    nbs.textContent = `neighbours: ${tab.neighbours.map((x) => x[0]).join(", ") || "none"}`;
    frag.appendChild(nbs);
    return frag;
  }

  view.setSpeed(1);
  layout();
  view.seek(hashTime());
  requestAnimationFrame(frame);
  view.ready = true;
})();

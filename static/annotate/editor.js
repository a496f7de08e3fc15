/* SeaScope annotation editor — plain JS, no dependencies.
 *
 * The mask lives in raw-frame pixel coordinates as a Uint8Array (SUIM class index, or saliency
 * level 0..255). Three stacked canvases at the image's native size: image (raw or enhanced view),
 * mask (RGBA from a 256-entry palette, only dirty rectangles re-rendered) and UI (cursor, polygon).
 * Zoom / pan are a CSS transform on the stack, so they never repaint pixels.
 * Every operation records {rect, before, after} → undo / redo restore exactly that rectangle.
 * Saves send run-length deltas of the rectangle changed since the last acknowledged version,
 * with If-Match: "v<base>"; a 409 shows the other version and lets the user choose.
 *
 * URL: index.html?item=<id> | ?dataset=<id>  [&token=<annotator token>] [&bearer=<API token>] [&api=<base>]
 */
(() => {
  "use strict";
  const Q = new URLSearchParams(location.search);
  const API = (Q.get("api") || "").replace(/\/$/, "");
  const $ = (id) => document.getElementById(id);
  const headers = (extra) => {
    const h = Object.assign({}, extra || {});
    if (Q.get("token")) h["X-Annotator-Token"] = Q.get("token");
    if (Q.get("bearer")) h["Authorization"] = "Bearer " + Q.get("bearer");
    return h;
  };
  const api = (path, opts) => fetch(API + path, Object.assign({}, opts, { headers: headers((opts || {}).headers) }));

  // ---- state --------------------------------------------------------------------------------
  const S = {
    item: null, W: 0, H: 0, labels: null, shadow: null, classes: [], task: "suim",
    cls: 1, tool: "brush", size: 12, tol: 24, zoom: 1, panX: 0, panY: 0, outline: false,
    base: 0, dirty: null, undo: [], redo: [], toolsUsed: new Set(), pix: null, sp: null, spKey: "",
    poly: [], dragVertex: -1, down: false, last: null, rectStart: null, panning: false, spaceDown: false,
    saving: false, conflict: null, keyframe: null, view: "raw", op: null,
    proposal: null, prelabelDefaults: {}, modelChosen: false,
  };
  const metrics = { stroke: [], frame: [], op: [], save: [], load: [] };
  const imgCv = $("img-layer"), maskCv = $("mask-layer"), uiCv = $("ui-layer");
  const imgCtx = imgCv.getContext("2d", { willReadFrequently: true });
  const maskCtx = maskCv.getContext("2d");
  const uiCtx = uiCv.getContext("2d");
  let mimg = null, m32 = null;
  const lut = new Uint32Array(256);
  const stage = $("stage"), vp = $("viewport");
  const status = (t) => { $("status").textContent = t; };

  // ---- rectangles ---------------------------------------------------------------------------
  const rUnion = (a, b) => !a ? b : !b ? a : { x0: Math.min(a.x0, b.x0), y0: Math.min(a.y0, b.y0), x1: Math.max(a.x1, b.x1), y1: Math.max(a.y1, b.y1) };
  const rClip = (r) => ({ x0: Math.max(0, r.x0 | 0), y0: Math.max(0, r.y0 | 0), x1: Math.min(S.W, Math.ceil(r.x1)), y1: Math.min(S.H, Math.ceil(r.y1)) });
  const rEmpty = (r) => !r || r.x1 <= r.x0 || r.y1 <= r.y0;

  // ---- palette & rendering --------------------------------------------------------------------
  function buildLut() {
    lut.fill(0);
    const le = new Uint8Array(new Uint32Array([1]).buffer)[0] === 1;
    const pack = (r, g, b, a) => le ? ((a << 24) | (b << 16) | (g << 8) | r) >>> 0 : ((r << 24) | (g << 16) | (b << 8) | a) >>> 0;
    if (S.task.startsWith("saliency")) {
      for (let v = 1; v < 256; v++) lut[v] = pack(255, 70, 40, Math.min(255, v));
    } else {
      for (const c of S.classes) lut[c.value] = c.value === 0 ? 0 : pack(c.rgb[0], c.rgb[1], c.rgb[2], 255);
    }
  }
  function render(r) {
    r = rClip(r || { x0: 0, y0: 0, x1: S.W, y1: S.H });
    if (rEmpty(r)) return;
    const L = S.labels, W = S.W, H = S.H;
    if (S.outline) {
      r = rClip({ x0: r.x0 - 1, y0: r.y0 - 1, x1: r.x1 + 1, y1: r.y1 + 1 });
      for (let y = r.y0; y < r.y1; y++) {
        let i = y * W + r.x0;
        for (let x = r.x0; x < r.x1; x++, i++) {
          const v = L[i];
          const edge = v !== 0 && ((x > 0 && L[i - 1] !== v) || (x < W - 1 && L[i + 1] !== v) ||
            (y > 0 && L[i - W] !== v) || (y < H - 1 && L[i + W] !== v));
          m32[i] = edge ? (lut[v] | (0xff << 24)) >>> 0 : 0;
        }
      }
    } else {
      for (let y = r.y0; y < r.y1; y++) {
        let i = y * W + r.x0;
        for (let x = r.x0; x < r.x1; x++, i++) m32[i] = lut[L[i]];
      }
    }
    maskCtx.putImageData(mimg, 0, 0, r.x0, r.y0, r.x1 - r.x0, r.y1 - r.y0);
  }

  // ---- operations (undo unit) -------------------------------------------------------------------
  function beginOp(tool, extra) { S.op = Object.assign({ tool, rect: null }, extra || {}); }
  function touch(r) { if (S.op) S.op.rect = rUnion(S.op.rect, r); }
  function endOp() {
    const op = S.op; S.op = null;
    if (!op || rEmpty(op.rect && rClip(op.rect))) return false;
    const r = rClip(op.rect), w = r.x1 - r.x0, h = r.y1 - r.y0;
    const before = new Uint8Array(w * h), after = new Uint8Array(w * h);
    let changed = false;
    for (let y = 0; y < h; y++) {
      const o = (r.y0 + y) * S.W + r.x0;
      before.set(S.shadow.subarray(o, o + w), y * w);
      after.set(S.labels.subarray(o, o + w), y * w);
    }
    for (let k = 0; k < w * h; k++) if (before[k] !== after[k]) { changed = true; break; }
    if (!changed) return false;
    for (let y = 0; y < h; y++) { const o = (r.y0 + y) * S.W + r.x0; S.shadow.set(after.subarray(y * w, y * w + w), o); }
    S.undo.push({ tool: op.tool, r, w, h, before, after, poly: op.poly });
    if (S.undo.length > 200) S.undo.shift();
    S.redo.length = 0;
    S.toolsUsed.add(op.tool);
    markDirty(r);
    return true;
  }
  function applyPatch(r, w, h, data) {
    for (let y = 0; y < h; y++) {
      const o = (r.y0 + y) * S.W + r.x0;
      S.labels.set(data.subarray(y * w, y * w + w), o);
      S.shadow.set(data.subarray(y * w, y * w + w), o);
    }
    render(r); markDirty(r);
  }
  function undo() {
    const op = S.undo.pop(); if (!op) return;
    applyPatch(op.r, op.w, op.h, op.before); S.redo.push(op); status(`undo ${op.tool}`);
    if (op.poly) {  // an undone polygon comes back as editable vertices: drag them, Enter refills
      selectTool("polygon"); S.poly = op.poly.map((q) => ({ x: q.x, y: q.y })); drawUI(null);
      status("undo polygon — vertices editable, Enter to fill again");
    }
  }
  function redo() {
    const op = S.redo.pop(); if (!op) return;
    if (op.poly) { S.poly = []; drawUI(null); }
    applyPatch(op.r, op.w, op.h, op.after); S.undo.push(op); status(`redo ${op.tool}`);
  }
  function markDirty(r) { S.dirty = rUnion(S.dirty, r); updateSaveLabel(); }
  function updateSaveLabel() { $("save").textContent = S.dirty ? "Save •" : "Save"; }

  // ---- painting primitives ----------------------------------------------------------------------
  function stamp(cx, cy, value) {
    const s = S.size, rad = s / 2, L = S.labels, W = S.W;
    const x0 = Math.max(0, Math.floor(cx - rad + 0.5)), x1 = Math.min(S.W, Math.floor(cx + rad + 0.5));
    const y0 = Math.max(0, Math.floor(cy - rad + 0.5)), y1 = Math.min(S.H, Math.floor(cy + rad + 0.5));
    if (s <= 1) {
      const x = Math.floor(cx), y = Math.floor(cy);
      if (x >= 0 && y >= 0 && x < S.W && y < S.H) L[y * W + x] = value;
      return { x0: x, y0: y, x1: x + 1, y1: y + 1 };
    }
    const r2 = rad * rad;
    for (let y = y0; y < y1; y++) {
      const dy = y + 0.5 - cy;
      for (let x = x0; x < x1; x++) { const dx = x + 0.5 - cx; if (dx * dx + dy * dy <= r2) L[y * W + x] = value; }
    }
    return { x0, y0, x1, y1 };
  }
  function line(a, b, value) {
    const d = Math.hypot(b.x - a.x, b.y - a.y), step = Math.max(0.5, S.size / 4);
    const n = Math.max(1, Math.ceil(d / step));
    let r = null;
    for (let k = 0; k <= n; k++) r = rUnion(r, stamp(a.x + (b.x - a.x) * k / n, a.y + (b.y - a.y) * k / n, value));
    return r;
  }
  function fillRect(a, b, value) {
    const r = rClip({ x0: Math.min(a.x, b.x), y0: Math.min(a.y, b.y), x1: Math.max(a.x, b.x) + 1, y1: Math.max(a.y, b.y) + 1 });
    for (let y = r.y0; y < r.y1; y++) S.labels.fill(value, y * S.W + r.x0, y * S.W + r.x1);
    return r;
  }
  function fillPolygon(pts, value) {
    let r = null;
    for (const p of pts) r = rUnion(r, { x0: Math.floor(p.x), y0: Math.floor(p.y), x1: Math.ceil(p.x) + 1, y1: Math.ceil(p.y) + 1 });
    r = rClip(r);
    if (rEmpty(r)) return null;
    const w = r.x1 - r.x0, h = r.y1 - r.y0;
    const off = document.createElement("canvas"); off.width = w; off.height = h;
    const c = off.getContext("2d", { willReadFrequently: true });
    c.beginPath();
    pts.forEach((p, k) => (k ? c.lineTo : c.moveTo).call(c, p.x - r.x0, p.y - r.y0));
    c.closePath(); c.fillStyle = "#fff"; c.fill();
    const a = c.getImageData(0, 0, w, h).data;
    for (let y = 0; y < h; y++) for (let x = 0; x < w; x++) if (a[(y * w + x) * 4 + 3] >= 128) S.labels[(r.y0 + y) * S.W + r.x0 + x] = value;
    return r;
  }
  function flood(sx, sy, value, test) {
    const W = S.W, H = S.H, L = S.labels, seen = new Uint8Array(W * H), q = new Int32Array(W * H);
    let head = 0, tail = 0, x0 = sx, x1 = sx, y0 = sy, y1 = sy;
    const s = sy * W + sx; seen[s] = 1; q[tail++] = s;
    while (head < tail) {
      const i = q[head++], x = i % W, y = (i - x) / W;
      if (x < x0) x0 = x; if (x > x1) x1 = x; if (y < y0) y0 = y; if (y > y1) y1 = y;
      if (x > 0 && !seen[i - 1] && test(i - 1)) { seen[i - 1] = 1; q[tail++] = i - 1; }
      if (x < W - 1 && !seen[i + 1] && test(i + 1)) { seen[i + 1] = 1; q[tail++] = i + 1; }
      if (y > 0 && !seen[i - W] && test(i - W)) { seen[i - W] = 1; q[tail++] = i - W; }
      if (y < H - 1 && !seen[i + W] && test(i + W)) { seen[i + W] = 1; q[tail++] = i + W; }
    }
    for (let k = 0; k < tail; k++) L[q[k]] = value;
    return { x0, y0, x1: x1 + 1, y1: y1 + 1 };
  }
  function fillRegion(x, y, value) {
    const L = S.labels, v0 = L[y * S.W + x];
    if (v0 === value) return null;
    return flood(x, y, value, (i) => L[i] === v0);
  }
  function wand(x, y, value) {
    const P = S.pix, W = S.W, s = (y * W + x) * 4, t = S.tol;
    const r0 = P[s], g0 = P[s + 1], b0 = P[s + 2];
    return flood(x, y, value, (i) => { const k = i * 4; return Math.abs(P[k] - r0) <= t && Math.abs(P[k + 1] - g0) <= t && Math.abs(P[k + 2] - b0) <= t; });
  }
  function fillSuperpixel(x, y, value) {
    const sp = S.sp, L = S.labels, W = S.W, id = sp[y * W + x];
    let x0 = W, y0 = S.H, x1 = -1, y1 = -1;
    for (let i = 0, n = sp.length; i < n; i++) if (sp[i] === id) {
      L[i] = value; const xx = i % W, yy = (i - xx) / W;
      if (xx < x0) x0 = xx; if (xx > x1) x1 = xx; if (yy < y0) y0 = yy; if (yy > y1) y1 = yy;
    }
    return { x0, y0, x1: x1 + 1, y1: y1 + 1 };
  }
  function fillHoles(value) {
    const W = S.W, H = S.H, L = S.labels, seen = new Uint8Array(W * H), q = new Int32Array(W * H);
    let head = 0, tail = 0;
    const push = (i) => { if (!seen[i] && L[i] !== value) { seen[i] = 1; q[tail++] = i; } };
    for (let x = 0; x < W; x++) { push(x); push((H - 1) * W + x); }
    for (let y = 0; y < H; y++) { push(y * W); push(y * W + W - 1); }
    while (head < tail) {
      const i = q[head++], x = i % W;
      if (x > 0) push(i - 1); if (x < W - 1) push(i + 1); if (i >= W) push(i - W); if (i < W * (H - 1)) push(i + W);
    }
    let r = null;
    for (let i = 0; i < W * H; i++) if (!seen[i] && L[i] !== value) {
      L[i] = value; const x = i % W, y = (i - x) / W; r = rUnion(r, { x0: x, y0: y, x1: x + 1, y1: y + 1 });
    }
    return r;
  }
  function morph(value, grow) {
    const W = S.W, H = S.H, L = S.labels, src = L.slice(), hits = [];
    for (let y = 0; y < H; y++) for (let x = 0; x < W; x++) {
      const i = y * W + x, v = src[i];
      const nb = (j) => src[j] === value;
      if (grow ? v === 0 && ((x > 0 && nb(i - 1)) || (x < W - 1 && nb(i + 1)) || (y > 0 && nb(i - W)) || (y < H - 1 && nb(i + W)))
               : v === value && ((x > 0 && !nb(i - 1)) || (x < W - 1 && !nb(i + 1)) || (y > 0 && !nb(i - W)) || (y < H - 1 && !nb(i + W)))) hits.push(i);
    }
    let r = null;
    for (const i of hits) { L[i] = grow ? value : 0; const x = i % W, y = (i - x) / W; r = rUnion(r, { x0: x, y0: y, x1: x + 1, y1: y + 1 }); }
    return r;
  }
  function action(tool, fn, extra) {
    const t0 = performance.now();
    beginOp(tool, extra); const r = fn(); if (r) { touch(r); render(r); }
    const changed = endOp();
    metrics.op.push(performance.now() - t0);
    return changed;
  }
  function replaceAll(tool, arr) { return action(tool, () => { S.labels.set(arr); return { x0: 0, y0: 0, x1: S.W, y1: S.H }; }); }

  // ---- view transform ---------------------------------------------------------------------------
  function applyTransform() {
    stage.style.transform = `translate(${S.panX}px, ${S.panY}px) scale(${S.zoom})`;
    stage.classList.toggle("pixelated", S.zoom >= 2);
    $("zoom-v").textContent = Math.round(S.zoom * 100) + "%";
  }
  function fit() {
    const w = vp.clientWidth, h = vp.clientHeight;
    S.zoom = Math.min(w / S.W, h / S.H) || 1;
    S.panX = (w - S.W * S.zoom) / 2; S.panY = (h - S.H * S.zoom) / 2; applyTransform();
  }
  function toImage(e) {
    const b = vp.getBoundingClientRect();
    return { x: (e.clientX - b.left - S.panX) / S.zoom, y: (e.clientY - b.top - S.panY) / S.zoom };
  }
  function drawUI(p) {
    uiCtx.clearRect(0, 0, S.W, S.H);
    const lw = Math.max(1, 1.5 / S.zoom);
    if (S.poly.length) {
      uiCtx.strokeStyle = "#ffe14d"; uiCtx.lineWidth = lw; uiCtx.beginPath();
      S.poly.forEach((q, k) => (k ? uiCtx.lineTo : uiCtx.moveTo).call(uiCtx, q.x, q.y));
      if (p) uiCtx.lineTo(p.x, p.y);
      uiCtx.stroke();
      uiCtx.fillStyle = "#ffe14d";
      const vr = 4 / S.zoom;
      for (const q of S.poly) uiCtx.fillRect(q.x - vr, q.y - vr, 2 * vr, 2 * vr);
    }
    if (S.rectStart && p) {
      uiCtx.strokeStyle = "#ffe14d"; uiCtx.lineWidth = lw;
      uiCtx.strokeRect(S.rectStart.x, S.rectStart.y, p.x - S.rectStart.x, p.y - S.rectStart.y);
    }
    if (p && (S.tool === "brush" || S.tool === "eraser")) {
      uiCtx.strokeStyle = "#fff"; uiCtx.lineWidth = lw; uiCtx.beginPath();
      uiCtx.arc(p.x, p.y, Math.max(0.5, S.size / 2), 0, Math.PI * 2); uiCtx.stroke();
    }
  }

  // ---- pointer ----------------------------------------------------------------------------------
  const paintValue = () => (S.tool === "eraser" ? 0 : S.cls);
  const inside = (p) => p.x >= 0 && p.y >= 0 && p.x < S.W && p.y < S.H;
  vp.addEventListener("contextmenu", (e) => e.preventDefault());
  vp.addEventListener("pointerdown", (e) => {
    if (!S.labels) return;
    vp.focus();
    const p = toImage(e);
    if (e.button === 1 || e.button === 2 || S.spaceDown || S.tool === "pan") {
      S.panning = { x: e.clientX - S.panX, y: e.clientY - S.panY }; vp.classList.add("panning");
      vp.setPointerCapture(e.pointerId); return;
    }
    if (e.button !== 0) return;
    const ix = Math.floor(p.x), iy = Math.floor(p.y);
    if (S.tool === "brush" || S.tool === "eraser") {
      const t0 = performance.now();
      S.down = true; S.last = p; beginOp(S.tool); vp.setPointerCapture(e.pointerId);
      const r = stamp(p.x, p.y, paintValue()); touch(r); render(r);
      recordPaint(t0, e);
    } else if (S.tool === "rect") {
      S.rectStart = p; S.down = true; vp.setPointerCapture(e.pointerId);
    } else if (S.tool === "polygon") {
      const vr = 6 / S.zoom;
      S.dragVertex = S.poly.findIndex((q) => Math.hypot(q.x - p.x, q.y - p.y) <= vr);
      if (S.dragVertex === 0 && S.poly.length >= 3) { commitPolygon(); return; }
      if (S.dragVertex < 0) S.poly.push({ x: p.x, y: p.y });
      S.down = true; vp.setPointerCapture(e.pointerId); drawUI(p);
    } else if (!inside(p)) {
      return;
    } else if (S.tool === "fill") {
      action("fill", () => fillRegion(ix, iy, S.cls));
    } else if (S.tool === "wand") {
      action("wand", () => wand(ix, iy, S.cls));
    } else if (S.tool === "superpixel") {
      ensureSuperpixels().then(() => action("superpixel", () => fillSuperpixel(ix, iy, S.cls)));
    }
  });
  function recordPaint(t0, e) {
    metrics.stroke.push(performance.now() - t0);
    const ts = e.timeStamp;
    requestAnimationFrame(() => metrics.frame.push(performance.now() - ts));
  }
  vp.addEventListener("pointermove", (e) => {
    if (!S.labels) return;
    if (S.panning) { S.panX = e.clientX - S.panning.x; S.panY = e.clientY - S.panning.y; applyTransform(); return; }
    const p = toImage(e);
    if (S.down && (S.tool === "brush" || S.tool === "eraser")) {
      const t0 = performance.now();
      const evs = e.getCoalescedEvents ? e.getCoalescedEvents() : [e];
      let r = null;
      for (const ce of (evs.length ? evs : [e])) { const q = toImage(ce); r = rUnion(r, line(S.last, q, paintValue())); S.last = q; }
      if (r) { touch(r); render(r); }
      recordPaint(t0, e);
    } else if (S.down && S.tool === "polygon" && S.dragVertex >= 0) {
      S.poly[S.dragVertex] = { x: p.x, y: p.y };
    }
    drawUI(p);
  });
  const up = (e) => {
    if (S.panning) { S.panning = false; vp.classList.remove("panning"); return; }
    if (!S.down) return;
    S.down = false;
    if (S.tool === "brush" || S.tool === "eraser") endOp();
    else if (S.tool === "rect" && S.rectStart) {
      const a = S.rectStart, b = toImage(e); S.rectStart = null;
      action("rect", () => fillRect({ x: Math.floor(a.x), y: Math.floor(a.y) }, { x: Math.floor(b.x), y: Math.floor(b.y) }, S.cls));
      drawUI(null);
    }
    S.dragVertex = -1;
  };
  vp.addEventListener("pointerup", up);
  vp.addEventListener("pointercancel", up);
  vp.addEventListener("dblclick", () => { if (S.tool === "polygon" && S.poly.length >= 3) commitPolygon(); });
  vp.addEventListener("wheel", (e) => {
    e.preventDefault();
    const b = vp.getBoundingClientRect(), mx = e.clientX - b.left, my = e.clientY - b.top;
    const z = Math.min(64, Math.max(0.05, S.zoom * Math.exp(-e.deltaY * 0.0015)));
    S.panX = mx - (mx - S.panX) * z / S.zoom; S.panY = my - (my - S.panY) * z / S.zoom; S.zoom = z; applyTransform();
  }, { passive: false });
  function commitPolygon() {
    // a double click adds two vertices at the same spot: drop near-duplicates
    const pts = S.poly.filter((q, k, a) => k === 0 || Math.hypot(q.x - a[k - 1].x, q.y - a[k - 1].y) > 0.5);
    S.poly = []; S.down = false; S.dragVertex = -1;
    if (pts.length >= 3) action("polygon", () => fillPolygon(pts, S.cls), { poly: pts });
    drawUI(null);
  }

  // ---- superpixels & image pixels ---------------------------------------------------------------
  async function decodePng(blob) {
    const bmp = await createImageBitmap(blob, { colorSpaceConversion: "none", premultiplyAlpha: "none" });
    const c = document.createElement("canvas"); c.width = bmp.width; c.height = bmp.height;
    const ctx = c.getContext("2d", { willReadFrequently: true }); ctx.drawImage(bmp, 0, 0);
    return ctx.getImageData(0, 0, bmp.width, bmp.height).data;
  }
  async function ensureSuperpixels() {
    const key = `${S.item.id}:${$("spn").value}:${S.view}`;
    if (S.sp && S.spKey === key) return;
    status("computing superpixels…");
    const r = await api(`/v1/items/${S.item.id}/superpixels?n=${$("spn").value}&view=${encodeURIComponent(S.view)}`);
    const d = await decodePng(await r.blob());
    const sp = new Int32Array(S.W * S.H);
    for (let i = 0; i < sp.length; i++) sp[i] = d[i * 4] | (d[i * 4 + 1] << 8) | (d[i * 4 + 2] << 16);
    S.sp = sp; S.spKey = key; status("superpixels ready");
  }
  async function loadView(view) {
    S.view = view;
    const r = await api(`/v1/items/${S.item.id}/image?view=${encodeURIComponent(view)}`);
    if (!r.ok) { status(`view ${view}: ${(await r.json()).detail}`); return; }
    const bmp = await createImageBitmap(await r.blob());
    imgCtx.drawImage(bmp, 0, 0, S.W, S.H);       // the view is stretched onto the raw grid
    S.pix = imgCtx.getImageData(0, 0, S.W, S.H).data;
    S.sp = null;
  }

  // ---- load / save ------------------------------------------------------------------------------
  async function loadMask(version) {
    const r = await api(`/v1/items/${S.item.id}/annotations/${version == null ? "head" : version}`);
    const d = await decodePng(await r.blob());
    const L = new Uint8Array(S.W * S.H);
    for (let i = 0; i < L.length; i++) L[i] = d[i * 4];
    return { labels: L, version: parseInt(r.headers.get("X-Version") || "0", 10) };
  }
  async function openItem(id) {
    const t0 = performance.now();
    if (S.dirty && S.item) await save();
    const r = await api(`/v1/items/${id}`);
    if (!r.ok) { status(`item ${id}: ${r.status}`); return; }
    const it = await r.json();
    S.item = it; S.W = it.width; S.H = it.height; S.task = it.task; S.classes = it.classes;
    for (const c of [imgCv, maskCv, uiCv, $("proposal-layer")]) { c.width = S.W; c.height = S.H; }
    discardProposal(true);
    selectDefaultModel();
    mimg = maskCtx.createImageData(S.W, S.H); m32 = new Uint32Array(mimg.data.buffer);
    buildLut(); buildLegend();
    if (!S.classes.some((c) => c.value === S.cls)) S.cls = S.classes[Math.min(1, S.classes.length - 1)].value;
    selectClass(S.cls);
    const [, m] = await Promise.all([loadView(S.view), loadMask(null)]);
    S.labels = m.labels; S.shadow = m.labels.slice(); S.base = m.version;
    S.undo = []; S.redo = []; S.dirty = null; S.toolsUsed.clear(); S.poly = [];
    render(); fit(); updateSaveLabel();
    $("item-title").textContent = `${it.dataset_name} · ${it.name} (${it.width}×${it.height}) · v${S.base}`;
    $("state").value = it.state;
    $("prev").disabled = !it.prev; $("next").disabled = !it.next;
    renderComments(it.comments);
    refreshVersions();
    history.replaceState(null, "", `?${new URLSearchParams(Object.assign(Object.fromEntries(Q), { item: id, dataset: it.dataset_id }))}`);
    Q.set("item", id);
    metrics.load.push(performance.now() - t0);
    status(`loaded v${S.base}`);
    window.__ann.ready = true;
  }
  function rle(r) {
    const out = [], W = S.W, L = S.labels;
    let cur = -1, n = 0;
    for (let y = r.y0; y < r.y1; y++) {
      for (let i = y * W + r.x0, e = y * W + r.x1; i < e; i++) {
        const v = L[i];
        if (v === cur) n++; else { if (n) out.push(cur, n); cur = v; n = 1; }
      }
    }
    if (n) out.push(cur, n);
    return out;
  }
  async function save(force) {
    if (!S.item || S.saving) return false;
    if (!S.dirty && !force) return true;
    S.saving = true;
    const t0 = performance.now();
    const r = force ? { x0: 0, y0: 0, x1: S.W, y1: S.H } : rClip(S.dirty);
    const sent = S.dirty;
    const tool = [...S.toolsUsed].join("+") || "edit";
    const body = JSON.stringify({ rect: [r.x0, r.y0, r.x1 - r.x0, r.y1 - r.y0], rle: rle(r), tool });
    const base = force && S.conflict ? S.conflict.current_version : S.base;
    try {
      const resp = await api(`/v1/items/${S.item.id}/annotations`, {
        method: "PUT", body, headers: { "Content-Type": "application/json", "If-Match": `"v${base}"` } });
      const dt = performance.now() - t0;
      if (resp.status === 409) {
        S.conflict = await resp.json();
        $("conflict-text").textContent = `Item changed: v${S.conflict.current_version} by ${S.conflict.current_author} (you edited v${S.base}).`;
        $("conflict").hidden = false; status("conflict — choose a version");
        return false;
      }
      if (!resp.ok) { status(`save failed: ${resp.status} ${(await resp.text()).slice(0, 120)}`); return false; }
      const out = await resp.json();
      metrics.save.push(dt);
      S.base = out.version.number; S.conflict = null; $("conflict").hidden = true;
      if (S.dirty === sent) { S.dirty = null; S.toolsUsed.clear(); }
      updateSaveLabel();
      $("item-title").textContent = `${S.item.dataset_name} · ${S.item.name} (${S.W}×${S.H}) · v${S.base}`;
      status(`saved v${S.base} (${dt.toFixed(0)} ms)`);
      refreshVersions();
      return true;
    } catch (err) {
      status(`save failed: ${err}`); return false;
    } finally { S.saving = false; }
  }
  async function refreshVersions() {
    const r = await api(`/v1/items/${S.item.id}/annotations`);
    if (!r.ok) return;
    const v = await r.json(), ol = $("versions"); ol.innerHTML = "";
    for (const x of v.data.slice().reverse()) {
      const li = document.createElement("li");
      li.textContent = `v${x.number} ${x.author} · ${x.tool} · ${(x.created_at || "").slice(11, 19)}`;
      li.title = "click to load this version as an undoable edit";
      li.onclick = async () => { const m = await loadMask(x.number); replaceAll(`restore:v${x.number}`, m.labels); };
      ol.appendChild(li);
    }
  }
  function renderComments(list) {
    const ul = $("comments"); ul.innerHTML = "";
    for (const c of list || []) { const li = document.createElement("li"); li.textContent = `${c.author}: ${c.text}`; ul.appendChild(li); }
  }

  // ---- legend & controls ------------------------------------------------------------------------
  function buildLegend() {
    const ol = $("legend"); ol.innerHTML = "";
    for (const c of S.classes) {
      const li = document.createElement("li"); li.dataset.value = c.value;
      li.innerHTML = `<span class="sw" style="background:rgb(${c.rgb.join(",")})"></span><span>${c.code} · ${c.name}</span><kbd>${c.key}</kbd>`;
      li.onclick = () => selectClass(c.value);
      ol.appendChild(li);
    }
  }
  function selectClass(v) {
    S.cls = v;
    for (const li of $("legend").children) li.classList.toggle("active", +li.dataset.value === v);
  }
  function selectTool(t) {
    if (S.tool === "polygon" && t !== "polygon" && S.poly.length >= 3) commitPolygon();
    S.tool = t; S.poly = t === "polygon" ? S.poly : [];
    for (const b of document.querySelectorAll("#toolbar button")) b.classList.toggle("active", b.dataset.tool === t);
    drawUI(null);
  }
  for (const b of document.querySelectorAll("#toolbar button")) b.onclick = () => selectTool(b.dataset.tool);
  const setSize = (v) => { S.size = Math.max(1, Math.min(200, v | 0)); $("size").value = S.size; $("size-v").textContent = S.size; };
  $("size").oninput = (e) => setSize(+e.target.value);
  $("tol").oninput = (e) => { S.tol = +e.target.value; $("tol-v").textContent = S.tol; };
  $("opacity").oninput = (e) => { maskCv.style.opacity = e.target.value / 100; };
  $("outline").onchange = (e) => { S.outline = e.target.checked; render(); };
  $("thr").oninput = (e) => { $("thr-v").textContent = (e.target.value / 100).toFixed(2); };
  $("fit").onclick = fit;
  $("undo").onclick = undo; $("redo").onclick = redo;
  $("holes").onclick = () => action("fill-holes", () => fillHoles(S.cls));
  $("grow").onclick = () => action("grow", () => morph(S.cls, true));
  $("shrink").onclick = () => action("shrink", () => morph(S.cls, false));
  $("save").onclick = () => save();
  $("view").onchange = (e) => loadView(e.target.value);
  $("prev").onclick = () => S.item.prev && openItem(S.item.prev);
  $("next").onclick = () => S.item.next && openItem(S.item.next);
  $("state").onchange = async (e) => {
    await api(`/v1/items/${S.item.id}`, { method: "PATCH", body: JSON.stringify({ state: e.target.value }), headers: { "Content-Type": "application/json" } });
    status(`state: ${e.target.value}`);
  };
  $("comment-send").onclick = async () => {
    const text = $("comment").value.trim(); if (!text) return;
    await api(`/v1/items/${S.item.id}/comments`, { method: "POST", body: JSON.stringify({ text }), headers: { "Content-Type": "application/json" } });
    $("comment").value = "";
    renderComments((await (await api(`/v1/items/${S.item.id}`)).json()).comments);
  };
  $("conflict-theirs").onclick = async () => {
    const m = await loadMask(S.conflict.current_version);
    S.labels = m.labels; S.shadow = m.labels.slice(); S.base = m.version; S.undo = []; S.redo = []; S.dirty = null;
    S.conflict = null; $("conflict").hidden = true; render(); updateSaveLabel(); status(`loaded their v${S.base}`);
  };
  $("conflict-mine").onclick = () => save(true);
  $("prelabel").onclick = () => prelabel();
  // A pre-label is a proposal layer over the mask: nothing in S.labels changes (and so nothing is
  // autosaved) until Accept, which writes the checked classes and saves exactly one version.
  function selectDefaultModel() {
    const want = S.prelabelDefaults[S.task];
    if (!S.modelChosen && want && [...$("model").options].some((o) => o.value === want)) $("model").value = want;
  }
  $("model").onchange = () => { S.modelChosen = true; };
  async function prelabel() {
    const model = $("model").value;
    if (!model) { status("no pre-label model registered"); return false; }
    status(`pre-label ${model}…`);
    const r = await api(`/v1/items/${S.item.id}/prelabel`, { method: "POST", headers: { "Content-Type": "application/json" },
      body: JSON.stringify({ model, threshold: $("thr").value / 100, class_value: S.cls }) });
    if (!r.ok) { status(`pre-label failed: ${r.status}`); return false; }
    const d = await decodePng(await r.blob()), P = new Uint8Array(S.W * S.H);
    for (let i = 0; i < P.length; i++) P[i] = d[i * 4];
    const counts = new Map();
    for (const v of P) counts.set(v, (counts.get(v) || 0) + 1);
    S.proposal = { model, labels: P, counts };
    showProposal();
    status(`proposal from ${model} — not saved: Accept writes it (one version), Discard drops it`);
    return true;
  }
  function showProposal() {
    const P = S.proposal, cv = $("proposal-layer"), ctx = cv.getContext("2d");
    const img = ctx.createImageData(S.W, S.H), p32 = new Uint32Array(img.data.buffer);
    for (let i = 0; i < P.labels.length; i++) p32[i] = lut[P.labels[i]];
    ctx.putImageData(img, 0, 0);
    cv.hidden = false;
    $("proposal-title").textContent = `proposal: ${P.model} (not saved)`;
    const ul = $("proposal-classes"); ul.innerHTML = "";
    const soft = S.task === "saliency-soft";
    for (const [v, n] of [...P.counts.entries()].sort((a, b) => a[0] - b[0])) {
      if (soft) break;  // a soft map is accepted whole
      const c = S.classes.find((x) => x.value === v);
      const li = document.createElement("li");
      const name = c ? `${c.code} · ${c.name}` : `value ${v}`;
      li.innerHTML = `<input type="checkbox" checked data-value="${v}"><span class="sw" style="background:rgb(${(c ? c.rgb : [128, 128, 128]).join(",")})"></span>` +
        `<span>${name} · ${(100 * n / P.labels.length).toFixed(1)}%</span>`;
      ul.appendChild(li);
    }
    $("proposal").hidden = false;
  }
  function discardProposal(quiet) {
    const had = !!S.proposal;
    S.proposal = null;
    $("proposal").hidden = true; $("proposal-layer").hidden = true;
    if (had && !quiet) status("proposal discarded — the mask is unchanged");
    return had;
  }
  function visibleRect() {
    const w = vp.clientWidth, h = vp.clientHeight;
    return rClip({ x0: Math.floor(-S.panX / S.zoom), y0: Math.floor(-S.panY / S.zoom),
      x1: Math.ceil((w - S.panX) / S.zoom), y1: Math.ceil((h - S.panY) / S.zoom) });
  }
  async function acceptProposal(values, region) {
    const P = S.proposal;
    if (!P) return false;
    const box = region || { x0: 0, y0: 0, x1: S.W, y1: S.H };
    const boxes = [...document.querySelectorAll("#proposal-classes input")];
    const checked = values || boxes.filter((b) => b.checked).map((b) => +b.dataset.value);
    const all = !values && boxes.every((b) => b.checked);
    const take = new Uint8Array(256);
    for (const v of checked) take[v] = 1;
    const onlyEmpty = $("proposal-unlabelled").checked;
    const L = S.labels, Q = P.labels;
    action(region ? `prelabel:${P.model}:region` : `prelabel:${P.model}`, () => {
      for (let y = box.y0; y < box.y1; y++) {
        for (let i = y * S.W + box.x0, e = y * S.W + box.x1; i < e; i++) {
          if ((all || take[Q[i]]) && (!onlyEmpty || L[i] === 0)) L[i] = Q[i];
        }
      }
      return box;
    });
    discardProposal(true);
    const ok = await save(true);
    status(ok ? `accepted ${P.model} → v${S.base}` : "accept: not saved (see above)");
    return ok;
  }
  $("proposal-accept").onclick = () => acceptProposal();
  $("proposal-accept-view").onclick = () => acceptProposal(null, visibleRect());
  $("proposal-discard").onclick = () => discardProposal();
  $("propagate").onclick = async () => {
    if (!S.item.next) { status("last item"); return; }
    if (S.dirty && !(await save())) return;
    status("propagating…");
    const r = await api(`/v1/items/${S.item.id}/propagate`, { method: "POST", headers: { "Content-Type": "application/json" }, body: "{}" });
    if (!r.ok) { status(`propagate failed: ${r.status}`); return; }
    const target = r.headers.get("X-Target-Item"), blob = await r.blob();
    await openItem(target);
    const d = await decodePng(blob), L = new Uint8Array(S.W * S.H);
    for (let i = 0; i < L.length; i++) L[i] = d[i * 4];
    replaceAll("propagate", L);
    status("propagated mask — review, edit and save");
  };
  $("keyframe").onclick = () => { S.keyframe = S.item.id; status(`keyframe: ${S.item.name}`); };
  $("interpolate").onclick = async () => {
    if (!S.keyframe || S.keyframe === S.item.id) { status("mark another item as keyframe first (K)"); return; }
    if (S.dirty && !(await save())) return;
    const r = await api(`/v1/datasets/${S.item.dataset_id}/interpolate`, { method: "POST", headers: { "Content-Type": "application/json" },
      body: JSON.stringify({ from_item: S.keyframe, to_item: S.item.id }) });
    status(r.ok ? `interpolated ${(await r.json()).count} item(s)` : `interpolate failed: ${r.status}`);
  };

  // ---- keyboard ---------------------------------------------------------------------------------
  window.addEventListener("keydown", (e) => {
    if (e.target.tagName === "TEXTAREA" || (e.target.tagName === "INPUT" && e.target.type === "text")) return;
    const k = e.key, ctrl = e.ctrlKey || e.metaKey;
    if (ctrl && (k === "z" || k === "Z")) { e.preventDefault(); e.shiftKey ? redo() : undo(); return; }
    if (ctrl && (k === "y" || k === "Y")) { e.preventDefault(); redo(); return; }
    if (ctrl && (k === "s" || k === "S")) { e.preventDefault(); save(); return; }
    if (ctrl || e.altKey) return;
    const cls = S.classes.find((c) => c.key === k);
    if (cls) { selectClass(cls.value); return; }
    const tools = { b: "brush", e: "eraser", p: "polygon", r: "rect", f: "fill", w: "wand", s: "superpixel" };
    const lk = k.toLowerCase();
    if (tools[lk]) { selectTool(tools[lk]); return; }
    if (k === " ") { S.spaceDown = true; vp.classList.add("panning"); e.preventDefault(); return; }
    if (lk === "h") $("holes").click();
    else if (k === "+" || k === "=") $("grow").click();
    else if (k === "-") $("shrink").click();
    else if (k === "[") setSize(S.size > 10 ? S.size - 5 : S.size - 1);
    else if (k === "]") setSize(S.size >= 10 ? S.size + 5 : S.size + 1);
    else if (lk === "o") { $("outline").checked = !$("outline").checked; $("outline").onchange({ target: $("outline") }); }
    else if (lk === "v") { const sel = $("view"); sel.selectedIndex = (sel.selectedIndex + 1) % sel.options.length; loadView(sel.value); }
    else if (lk === "k") $("keyframe").click();
    else if (k === "0") fit();
    else if (k === ",") $("prev").click();
    else if (k === ".") $("next").click();
    else if (k === "Enter" && S.tool === "polygon") commitPolygon();
    else if (k === "Escape") { S.poly = []; drawUI(null); }
    else if (k === "Backspace" && S.tool === "polygon") { S.poly.pop(); drawUI(null); }
  });
  window.addEventListener("keyup", (e) => { if (e.key === " ") { S.spaceDown = false; vp.classList.remove("panning"); } });
  window.addEventListener("resize", () => S.labels && fit());

  // ---- autosave ---------------------------------------------------------------------------------
  setInterval(() => { if ($("autosave").checked && S.dirty && !S.down && !S.saving && !S.conflict) save(); }, 5000);
  document.addEventListener("visibilitychange", () => { if (document.hidden && S.dirty && !S.conflict) save(); });

  // ---- test / automation hooks ------------------------------------------------------------------
  window.__ann = {
    ready: false, metrics, state: S,
    count: (v) => { let n = 0; for (const x of S.labels) if (x === v) n++; return n; },
    hash: () => { let h = 2166136261; for (const x of S.labels) { h ^= x; h = Math.imul(h, 16777619); } return h >>> 0; },
    save: () => save(), prelabel: () => prelabel(), acceptProposal, discardProposal, visibleRect,
    proposal: () => S.proposal && { model: S.proposal.model, counts: Object.fromEntries(S.proposal.counts) }, openItem, undo, redo, selectTool, selectClass, setSize,
    toScreen: (x, y) => { const b = vp.getBoundingClientRect(); return { x: b.left + S.panX + x * S.zoom, y: b.top + S.panY + y * S.zoom }; },
  };

  // ---- boot -------------------------------------------------------------------------------------
  (async () => {
    try {
      const t = await (await api("/v1/datasets/tasks")).json();
      for (const v of t.views) if (v.id !== "raw") $("view").add(new Option(v.name || v.id, v.id));
      for (const m of t.prelabel_models) $("model").add(new Option(`${m.id} (${m.task})`, m.id));
      S.prelabelDefaults = t.prelabel_defaults || {};
    } catch (err) { status(`API unreachable: ${err}`); }
    let id = Q.get("item");
    if (!id && Q.get("dataset")) {
      const r = await api(`/v1/datasets/${Q.get("dataset")}/items`);
      const items = r.ok ? (await r.json()).data : [];
      id = (items.find((x) => x.state === "todo") || items[0] || {}).id;
    }
    selectTool("brush");
    if (id) await openItem(id); else status("open with ?item=<id> or ?dataset=<id>");
  })();
})();

// plot.js: a small canvas line plot (no dependencies). One LinePlot per <canvas>:
//
//   const plot = new LinePlot(canvas, {xLabel: "t (s)", yLabel: "count"});
//   (options: xLabel, yLabel, yFromZero, empty text, legendAt "top" | "bottom")
//   plot.set({series: [{name, x, y, color, style: "line" | "points", dash}],
//             markers: [{x, color, label}], cursor: 0.12, xDomain: [0, 1], xClip: false});
//   xDomain is the least x range shown (data beyond it widens it unless xClip is true).
//
// Non-finite y values break a line. The canvas is redrawn on set() and when its box is
// resized; its width follows the CSS layout and its height the CSS height.

const FONT = "12px system-ui, -apple-system, 'Segoe UI', Roboto, sans-serif";
const SMALL = "11px system-ui, -apple-system, 'Segoe UI', Roboto, sans-serif";

/** About `count` round tick values covering [lo, hi]. */
export function niceTicks(lo, hi, count = 5) {
  if (!(hi > lo)) return [lo];
  const raw = (hi - lo) / Math.max(1, count);
  const mag = 10 ** Math.floor(Math.log10(raw));
  const step = [1, 2, 2.5, 5, 10].map((m) => m * mag).find((s) => s >= raw) || 10 * mag;
  const ticks = [];
  for (let v = Math.ceil(lo / step - 1e-9) * step; v <= hi + step * 1e-9; v += step) {
    ticks.push(Math.abs(v) < step * 1e-9 ? 0 : v);
  }
  return ticks;
}

/** Short text of a tick value. */
export function formatTick(v) {
  if (v === 0) return "0";
  const a = Math.abs(v);
  if (a >= 1e4 || a < 1e-3) return v.toExponential(1).replace("e+", "e");
  return String(Number(v.toPrecision(4)));
}

function extent(series, key, filter) {
  let lo = Infinity, hi = -Infinity;
  for (const s of series) {
    const values = s[key];
    for (let i = 0; i < values.length; i++) {
      const v = values[i];
      if (v === null || !Number.isFinite(v)) continue;
      if (filter && !filter(s, i)) continue;
      if (v < lo) lo = v;
      if (v > hi) hi = v;
    }
  }
  return [lo, hi];
}

export class LinePlot {
  constructor(canvas, options = {}) {
    this.canvas = canvas;
    this.options = { xLabel: "", yLabel: "", yFromZero: true, empty: "No data yet", legendAt: "top", ...options };
    this.data = { series: [], markers: [], cursor: null, xDomain: null, xClip: false };
    this.ctx = canvas.getContext("2d");
    this.observer = new ResizeObserver(() => this.draw());
    this.observer.observe(canvas);
  }

  set(data) {
    this.data = { ...this.data, ...data };
    this.draw();
  }

  destroy() {
    this.observer.disconnect();
  }

  draw() {
    const { canvas, ctx } = this;
    const dpr = window.devicePixelRatio || 1;
    const w = Math.max(1, canvas.clientWidth), h = Math.max(1, canvas.clientHeight);
    if (canvas.width !== Math.round(w * dpr) || canvas.height !== Math.round(h * dpr)) {
      canvas.width = Math.round(w * dpr);
      canvas.height = Math.round(h * dpr);
    }
    ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    ctx.clearRect(0, 0, w, h);
    const style = getComputedStyle(canvas);
    const ink = style.getPropertyValue("--plot-ink").trim() || "#222";
    const grid = style.getPropertyValue("--plot-grid").trim() || "#e3e5e8";
    const { series, markers, cursor, xDomain } = this.data;
    const { xLabel, yLabel, yFromZero } = this.options;

    const m = { left: 56, right: 12, top: 10, bottom: 40 };
    const pw = w - m.left - m.right, ph = h - m.top - m.bottom;
    if (pw < 20 || ph < 20) return;

    const visible = series.filter((s) => s.x && s.x.length);
    let [x0, x1] = xDomain || extent(visible, "x");
    if (xDomain && !this.data.xClip) {  // a domain the data may widen, unless clipped
      const [dx0, dx1] = extent(visible, "x");
      if (Number.isFinite(dx1) && dx1 > x1) x1 = dx1;
      if (Number.isFinite(dx0) && dx0 < x0) x0 = dx0;
    }
    let [y0, y1] = extent(visible, "y", (s, i) => {
      const x = s.x[i];
      return x >= x0 && x <= x1;
    });
    const hasData = Number.isFinite(y0) && Number.isFinite(x0);
    if (!Number.isFinite(x0) || !Number.isFinite(x1)) { x0 = 0; x1 = 1; }
    if (!(x1 > x0)) x1 = x0 + 1;
    if (!hasData) { y0 = 0; y1 = 1; }
    if (yFromZero) { y0 = Math.min(0, y0); y1 = Math.max(0, y1); }
    if (!(y1 > y0)) { const d = Math.abs(y0) || 1; y0 -= d / 2; y1 += d / 2; }
    const yTicks = niceTicks(y0, y1, Math.max(2, Math.round(ph / 45)));
    y0 = Math.min(y0, yTicks[0]);
    y1 = Math.max(y1, yTicks[yTicks.length - 1]);
    const xTicks = niceTicks(x0, x1, Math.max(2, Math.round(pw / 80)));

    const X = (v) => m.left + ((v - x0) / (x1 - x0)) * pw;
    const Y = (v) => m.top + ph - ((v - y0) / (y1 - y0)) * ph;

    // Grid, axes, ticks.
    ctx.font = SMALL;
    ctx.lineWidth = 1;
    ctx.strokeStyle = grid;
    ctx.fillStyle = ink;
    ctx.textAlign = "right";
    ctx.textBaseline = "middle";
    for (const t of yTicks) {
      const y = Math.round(Y(t)) + 0.5;
      ctx.beginPath(); ctx.moveTo(m.left, y); ctx.lineTo(m.left + pw, y); ctx.stroke();
      ctx.fillText(formatTick(t), m.left - 6, y);
    }
    ctx.textAlign = "center";
    ctx.textBaseline = "top";
    for (const t of xTicks) {
      if (t < x0 - 1e-12 || t > x1 + 1e-12) continue;
      const x = Math.round(X(t)) + 0.5;
      ctx.beginPath(); ctx.moveTo(x, m.top); ctx.lineTo(x, m.top + ph); ctx.stroke();
      ctx.fillText(formatTick(t), x, m.top + ph + 5);
    }
    ctx.strokeStyle = ink;
    ctx.beginPath();
    ctx.moveTo(m.left + 0.5, m.top); ctx.lineTo(m.left + 0.5, m.top + ph + 0.5);
    ctx.lineTo(m.left + pw, m.top + ph + 0.5);
    ctx.stroke();
    ctx.font = FONT;
    ctx.fillText(xLabel, m.left + pw / 2, m.top + ph + 22);
    ctx.save();
    ctx.translate(14, m.top + ph / 2);
    ctx.rotate(-Math.PI / 2);
    ctx.textBaseline = "middle";
    ctx.fillText(yLabel, 0, 0);
    ctx.restore();

    // Data, clipped to the plot area.
    ctx.save();
    ctx.beginPath();
    ctx.rect(m.left, m.top - 2, pw + 2, ph + 4);
    ctx.clip();
    for (const s of visible) {
      ctx.strokeStyle = s.color || ink;
      ctx.fillStyle = s.color || ink;
      if (s.style === "points") {
        ctx.lineWidth = 1.5;
        for (let i = 0; i < s.x.length; i++) {
          if (!Number.isFinite(s.y[i]) || s.y[i] === null) continue;
          ctx.beginPath();
          ctx.arc(X(s.x[i]), Y(s.y[i]), 3.5, 0, 2 * Math.PI);
          ctx.stroke();
        }
        continue;
      }
      ctx.lineWidth = s.width || 1.75;
      ctx.setLineDash(s.dash || []);
      ctx.beginPath();
      let pen = false;
      for (let i = 0; i < s.x.length; i++) {
        const yv = s.y[i];
        if (yv === null || !Number.isFinite(yv) || !Number.isFinite(s.x[i])) { pen = false; continue; }
        const px = X(s.x[i]), py = Y(yv);
        if (pen) ctx.lineTo(px, py); else ctx.moveTo(px, py);
        pen = true;
      }
      ctx.stroke();
      ctx.setLineDash([]);
      if (s.endMark && s.x.length) {  // a cross at the last point (a run that stopped)
        const i = s.x.length - 1;
        if (Number.isFinite(s.y[i])) {
          const px = X(s.x[i]), py = Y(s.y[i]);
          ctx.lineWidth = 2;
          ctx.beginPath();
          ctx.moveTo(px - 4, py - 4); ctx.lineTo(px + 4, py + 4);
          ctx.moveTo(px + 4, py - 4); ctx.lineTo(px - 4, py + 4);
          ctx.stroke();
        }
      }
    }
    // Vertical markers (e.g. where a run went unstable) and the cursor (current frame).
    ctx.font = SMALL;
    for (const mk of markers || []) {
      if (!Number.isFinite(mk.x)) continue;
      const px = Math.round(X(mk.x)) + 0.5;
      ctx.strokeStyle = mk.color || "#c92a2a";
      ctx.lineWidth = 1.5;
      ctx.setLineDash([5, 3]);
      ctx.beginPath(); ctx.moveTo(px, m.top); ctx.lineTo(px, m.top + ph); ctx.stroke();
      ctx.setLineDash([]);
      if (mk.label) {
        ctx.fillStyle = mk.color || "#c92a2a";
        ctx.textAlign = px > m.left + pw - 90 ? "right" : "left";
        ctx.textBaseline = "top";
        ctx.fillText(mk.label, px + (ctx.textAlign === "left" ? 4 : -4), m.top + 2);
      }
    }
    if (cursor !== null && cursor !== undefined && Number.isFinite(cursor)) {
      const px = Math.round(X(cursor)) + 0.5;
      ctx.strokeStyle = "rgba(60, 60, 60, 0.55)";
      ctx.lineWidth = 1;
      ctx.beginPath(); ctx.moveTo(px, m.top); ctx.lineTo(px, m.top + ph); ctx.stroke();
    }
    ctx.restore();

    if (!hasData) {
      ctx.fillStyle = ink;
      ctx.globalAlpha = 0.6;
      ctx.font = FONT;
      ctx.textAlign = "center";
      ctx.textBaseline = "middle";
      ctx.fillText(this.options.empty, m.left + pw / 2, m.top + ph / 2);
      ctx.globalAlpha = 1;
    }

    // Legend (only with more than one named series).
    const named = visible.filter((s) => s.name);
    if (named.length > 1 || (named.length === 1 && this.options.legend)) {
      ctx.font = SMALL;
      const rowH = 15;
      const boxW = Math.max(...named.map((s) => ctx.measureText(s.name).width)) + 34;
      const boxH = rowH * named.length + 6;
      const bx = m.left + pw - boxW - 6;
      const by = this.options.legendAt === "bottom" ? m.top + ph - boxH - 6 : m.top + 6;
      ctx.fillStyle = "rgba(255, 255, 255, 0.85)";
      ctx.fillRect(bx, by, boxW, boxH);
      named.forEach((s, j) => {
        const y = by + 3 + rowH * j + rowH / 2;
        ctx.strokeStyle = s.color || ink;
        ctx.fillStyle = s.color || ink;
        if (s.style === "points") {
          ctx.lineWidth = 1.5;
          ctx.beginPath(); ctx.arc(bx + 14, y, 3.5, 0, 2 * Math.PI); ctx.stroke();
        } else {
          ctx.lineWidth = 2;
          ctx.setLineDash(s.dash || []);
          ctx.beginPath(); ctx.moveTo(bx + 5, y); ctx.lineTo(bx + 23, y); ctx.stroke();
          ctx.setLineDash([]);
        }
        ctx.fillStyle = ink;
        ctx.textAlign = "left";
        ctx.textBaseline = "middle";
        ctx.fillText(s.name, bx + 28, y);
      });
    }
  }
}

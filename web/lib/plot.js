// Plots of the pages, drawn by uPlot (npm package `uplot`, served by the station under /vendor/uplot/ after
// `npm ci`; its ES module build is imported here, so a station without it still serves working pages that say
// plots are unavailable).  A thin adapter that keeps the pages' one call:
//   drawPlot(el, { series: [{ x, y, color, label, mode: "line" | "points" | "bars" | "steps", hollow, dash, width }],
//                  xlabel, ylabel, ymin, legend, vlines: [{ x, color, label }], hlines: [{ y, color, label }] })
//   → { x0, x1, y0, y1 } or null;  plotChart(el) → the uPlot instance living in el (or undefined);
//   setVlines(el, vlines) moves the marker lines alone (a redraw, no new data).
// "bars" fills one bar per x (histograms), "steps" a stepped line; ymin pins the bottom of the y axis (0 for
// counts); legend: false hides the legend row (small live plots); sync: "key" moves the cursors of every chart
// drawn with the same key together (uPlot's cursor sync: the Review page's series and comparison plots).
// el is a container (a <div class="plot" data-height="320">): one uPlot chart lives in it, updated in place
// (setData) while the series keep their labels and styles, rebuilt when they change; it follows el's width.
// Series may have different x (each is merged onto one sorted x column, null elsewhere, lines span the gaps).
// Marker lines are drawn on uPlot's canvas by a draw hook; a horizontal one outside the data range is left out.
export const PLOT_MISSING = "Plots unavailable: the plotting library uPlot is not installed on the station " +
  "(run `npm ci` in the Tankside folder — `make run` does it — then reload the page).";
const plotCharts = new WeakMap();  // element -> { u, key, spec, observer }

// undefined while it loads (the pages start meanwhile: nothing waits for 145 kB of plotting code), null when it
// is not installed on the station (the import fails: 404). A plot asked for meanwhile is drawn once it is there.
let uPlot;
const waiting = new Map();  // element -> the latest spec asked for before uPlot was there
export const plotsReady = import("/vendor/uplot/uPlot.esm.js").then((m) => m.default, () => null).then((u) => {
  uPlot = u;
  if (u === null) sayMissing();
  for (const [el, spec] of waiting) drawPlot(el, spec);
  waiting.clear();
});

export function plotLibraryMissing() { return uPlot === null; }

function plotNum(v) { return typeof v === "number" && isFinite(v) ? v : null; }

function plotAlign(series) {
  const x0 = series[0].x;
  const sorted = x0.every((v, i) => i === 0 || v >= x0[i - 1]);  // uPlot reads an x column's range from its ends
  const shared = sorted && series.every((s) => s.x === x0 || (s.x.length === x0.length && s.x.every((v, i) => v === x0[i])));
  if (shared) return [Array.from(x0, Number), ...series.map((s) => Array.from(s.y, plotNum))];
  const rows = [];
  series.forEach((s, k) => { for (let i = 0; i < s.x.length; i++) if (plotNum(s.x[i]) !== null) rows.push([s.x[i], k, plotNum(s.y[i])]); });
  rows.sort((a, b) => a[0] - b[0]);
  const cols = series.map(() => new Array(rows.length).fill(null));
  rows.forEach((r, i) => { cols[r[1]][i] = r[2]; });
  return [rows.map((r) => r[0]), ...cols];
}

function plotSeriesOpts(s) {
  const color = s.color || "#0b5cad";
  if (s.mode === "bars") {
    return { label: s.label || "", stroke: color, fill: color, width: 0, paths: uPlot.paths.bars({ size: [0.92, Infinity], gap: 0 }),
      points: { show: false } };
  }
  if (s.mode === "steps") {
    return { label: s.label || "", stroke: color, width: s.width || 1.5, paths: uPlot.paths.stepped({ align: 1 }), spanGaps: true,
      points: { show: false } };
  }
  if (s.mode === "points") {
    return { label: s.label || "", stroke: color, width: 0, spanGaps: true, paths: () => null,
      points: { show: true, size: s.hollow ? 9 : 6, width: s.hollow ? 1.5 : 1, stroke: color, fill: s.hollow ? "rgba(255,255,255,0)" : color } };
  }
  return { label: s.label || "", stroke: color, width: s.width || 1.5, dash: s.dash, spanGaps: true, points: { show: false } };
}

function plotMarkers(u, spec) {
  const g = u.ctx, b = u.bbox, px = uPlot.pxRatio;
  g.save();
  g.beginPath(); g.rect(b.left, b.top, b.width, b.height); g.clip();
  g.setLineDash([4 * px, 3 * px]);
  g.font = `${12 * px}px system-ui, sans-serif`;
  for (const v of spec.vlines || []) {
    const X = u.valToPos(v.x, "x", true);
    g.strokeStyle = g.fillStyle = v.color || "#b00020"; g.lineWidth = 2 * px;
    g.beginPath(); g.moveTo(X, b.top); g.lineTo(X, b.top + b.height); g.stroke();
    if (v.label) { g.textAlign = "left"; g.textBaseline = "top"; g.fillText(v.label, X + 4 * px, b.top + 4 * px); }
  }
  const y = u.scales.y;
  for (const h of spec.hlines || []) {
    if (plotNum(h.y) === null || h.y < y.min || h.y > y.max) continue;
    const Y = u.valToPos(h.y, "y", true);
    g.strokeStyle = g.fillStyle = h.color || "#a15c00"; g.lineWidth = px;
    g.beginPath(); g.moveTo(b.left, Y); g.lineTo(b.left + b.width, Y); g.stroke();
    if (h.label) { g.textAlign = "right"; g.textBaseline = "bottom"; g.fillText(h.label, b.left + b.width - 4 * px, Y - 2 * px); }
  }
  g.restore();
}

function plotSize(el) {
  return { width: Math.max(el.clientWidth || 0, 0) || Number(el.dataset.width) || 880, height: Number(el.dataset.height) || 300 };
}

function plotShowMissing(el) {
  if (el.querySelector(".plot-missing")) return;
  const p = document.createElement("p");
  p.className = "plot-missing"; p.setAttribute("role", "alert"); p.textContent = PLOT_MISSING;
  el.replaceChildren(p);
}

export function drawPlot(el, spec) {
  if (uPlot === undefined) { waiting.set(el, spec); return null; }
  if (plotLibraryMissing()) { plotShowMissing(el); return null; }
  const series = (spec.series || []).filter((s) => s.x && s.x.length);
  const key = JSON.stringify([spec.xlabel, spec.ylabel, spec.ymin, spec.legend, spec.sync || "", series.map((s) => [s.label, s.color, s.mode, !!s.hollow, s.dash, s.width])]);
  const data = series.length ? plotAlign(series) : [[]];
  let c = plotCharts.get(el);
  if (c && c.key === key) {
    c.spec = spec;
    c.u.setData(data);
  } else {
    if (c) { c.observer.disconnect(); c.u.destroy(); }
    el.replaceChildren();
    const state = { key, spec };
    const axis = (label) => ({ label: label || "", stroke: "#1b1f24", grid: { stroke: "#e3e7ec", width: 1 },
      ticks: { stroke: "#8a939e", width: 1 } });
    const opts = { ...plotSize(el),
      scales: {
        x: { time: false, range: (u, lo, hi) => (plotNum(lo) === null || plotNum(hi) === null ? [0, 1] : lo === hi ? [lo - 0.5, hi + 0.5] : [lo, hi]) },
        y: { range: (u, lo, hi) => {
          if (plotNum(lo) === null || plotNum(hi) === null) return plotNum(spec.ymin) === null ? [-1, 1] : [spec.ymin, spec.ymin + 1];
          const r = uPlot.rangeNum(lo, hi, 0.1, true);
          return plotNum(spec.ymin) === null ? r : [spec.ymin, Math.max(r[1], spec.ymin + 1e-9)];
        } } },
      axes: [axis(spec.xlabel), { ...axis(spec.ylabel), size: 64 }],
      series: [{ label: spec.xlabel || "x" }, ...series.map(plotSeriesOpts)],
      legend: { show: spec.legend !== false && series.some((s) => s.label), live: false },
      ...(spec.sync ? { cursor: { sync: { key: spec.sync, setSeries: false } } } : {}),
      hooks: { draw: [(u) => plotMarkers(u, state.spec)] } };
    state.u = new uPlot(opts, data, el);
    series.forEach((s, i) => { if (!s.label) { const row = state.u.root.querySelectorAll(".u-legend .u-series")[i]; if (row) row.hidden = true; } });
    state.observer = new ResizeObserver(() => {
      const want = plotSize(el);
      if (el.clientWidth && want.width !== state.u.width) state.u.setSize(want);
    });
    state.observer.observe(el);
    plotCharts.set(el, state);
    c = state;
  }
  const sx = c.u.scales.x, sy = c.u.scales.y;
  return { x0: sx.min, x1: sx.max, y0: sy.min, y1: sy.max };
}

export function plotChart(el) { const c = plotCharts.get(el); return c && c.u; }

// Move the chart's vertical marker lines without touching its data (the Review page's playback time line):
// redraws the canvas only. No chart in el yet: nothing to do.
export function setVlines(el, vlines) {
  const c = plotCharts.get(el);
  if (!c) return;
  c.spec = { ...c.spec, vlines };
  c.u.redraw(false, false);
}

// Say so at once, on every page, when the library did not load (not only when a plot is first drawn).
function sayMissing() {
  const banner = document.getElementById("vendor-banner");
  if (banner) { banner.textContent = PLOT_MISSING; banner.hidden = false; }
  document.querySelectorAll("div.plot").forEach(plotShowMissing);
}

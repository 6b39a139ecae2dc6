// Small SVG plotting for the dashboard pages: 1-2-5 ticks (the rule of
// dashboard/src/ticks.cpp and the synthesiser's plots), scatter plots, step timelines.
'use strict';
const SVGNS = 'http://www.w3.org/2000/svg';

// At most maxTicks multiples of the smallest 1, 2 or 5 x 10^k step inside [lo, hi].
function niceTicks(lo, hi, maxTicks) {
  maxTicks = Math.max(2, maxTicks || 6);
  if (!isFinite(lo) || !isFinite(hi)) return { step: 1, values: [], decimals: 0 };
  if (hi < lo) { const t = lo; lo = hi; hi = t; }
  if (hi === lo) return { step: 1, values: [lo], decimals: 0 };
  const raw = (hi - lo) / (maxTicks - 1);
  for (let k = Math.floor(Math.log10(raw)) - 1; ; ++k) {
    for (const m of [1, 2, 5]) {
      const step = m * Math.pow(10, k);
      const first = Math.ceil(lo / step - 1e-9), last = Math.floor(hi / step + 1e-9);
      if (last - first + 1 <= maxTicks) {
        const values = [];
        for (let i = first; i <= last; ++i) values.push(i * step);
        return { step, values, decimals: k < 0 ? -k : 0 };
      }
    }
  }
}
function formatTick(v, decimals) {
  const s = v.toFixed(decimals);
  return /^-[0.]*$/.test(s) ? s.slice(1) : s;
}
function fmt(v, digits) {
  if (v === null || v === undefined || !isFinite(v)) return '–';
  const a = Math.abs(v);
  if (a !== 0 && (a < 1e-3 || a >= 1e6)) return v.toExponential(2);
  return v.toFixed(digits === undefined ? (a >= 100 ? 1 : a >= 1 ? 2 : 4) : digits);
}

function el(tag, attrs, parent) {
  const e = document.createElementNS(SVGNS, tag);
  for (const k in attrs || {}) e.setAttribute(k, attrs[k]);
  if (parent) parent.appendChild(e);
  return e;
}
function clear(node) { while (node.firstChild) node.removeChild(node.firstChild); }

// Extends [lo, hi] by 5 % on each side (and to a unit interval when empty).
function padded(lo, hi) {
  if (!(hi > lo)) { lo -= 0.5; hi += 0.5; }
  const p = 0.05 * (hi - lo);
  return [lo - p, hi + p];
}

// Axes with rounded ticks; returns {px, py} mapping data to pixels.
function axes(svg, box, xr, yr, xlabel, ylabel) {
  const { x0, y0, w, h } = box;
  const px = v => x0 + (v - xr[0]) / (xr[1] - xr[0]) * w;
  const py = v => y0 + h - (v - yr[0]) / (yr[1] - yr[0]) * h;
  el('rect', { x: x0, y: y0, width: w, height: h, fill: 'none', stroke: '#444' }, svg);
  const xt = niceTicks(xr[0], xr[1], Math.max(2, Math.floor(w / 55)));
  for (const v of xt.values) {
    el('line', { x1: px(v), y1: y0 + h, x2: px(v), y2: y0 + h + 4, stroke: '#444' }, svg);
    el('line', { x1: px(v), y1: y0, x2: px(v), y2: y0 + h, stroke: '#eee' }, svg);
    const t = el('text', { x: px(v), y: y0 + h + 16, 'text-anchor': 'middle', class: 'tick' }, svg);
    t.textContent = formatTick(v, xt.decimals);
  }
  const yt = niceTicks(yr[0], yr[1], Math.max(2, Math.floor(h / 40)));
  for (const v of yt.values) {
    el('line', { x1: x0 - 4, y1: py(v), x2: x0, y2: py(v), stroke: '#444' }, svg);
    el('line', { x1: x0, y1: py(v), x2: x0 + w, y2: py(v), stroke: '#eee' }, svg);
    const t = el('text', { x: x0 - 7, y: py(v) + 4, 'text-anchor': 'end', class: 'tick' }, svg);
    t.textContent = formatTick(v, yt.decimals);
  }
  if (xlabel) el('text', { x: x0 + w / 2, y: y0 + h + 34, 'text-anchor': 'middle', class: 'axis-label' }, svg).textContent = xlabel;
  if (ylabel) el('text', { transform: `translate(${x0 - 48},${y0 + h / 2}) rotate(-90)`, 'text-anchor': 'middle', class: 'axis-label' }, svg).textContent = ylabel;
  return { px, py, xt, yt };
}

// A colour ramp (dark blue -> green -> yellow) for the third objective.
function ramp(f) {
  f = Math.min(1, Math.max(0, f));
  const stops = [[68, 1, 84], [59, 82, 139], [33, 145, 140], [94, 201, 98], [253, 231, 37]];
  const x = f * (stops.length - 1), i = Math.min(stops.length - 2, Math.floor(x)), u = x - i;
  const c = stops[i].map((a, j) => Math.round(a + (stops[i + 1][j] - a) * u));
  return `rgb(${c[0]},${c[1]},${c[2]})`;
}

// Step timeline of categorical levels: series = [{points: [[t, level], ...], cls}], t in s.
// Each level segment is one line (class "seg CLS", data-level, data-t0, data-t1) and each
// change one vertical line (class "step CLS"); a point before t0 starts the first segment.
function levelTimeline(svg, series, t0, t1, names) {
  clear(svg);
  const W = svg.clientWidth || 600, H = svg.clientHeight || 160;
  svg.setAttribute('viewBox', `0 0 ${W} ${H}`);
  const box = { x0: 60, y0: 10, w: W - 75, h: H - 50 };
  const n = names.length;
  const xr = [t0, t1 > t0 ? t1 : t0 + 1];
  const { px } = axes(svg, box, xr, [0, 1], 'journey time (s)', '');
  const py = l => box.y0 + (l + 0.5) / n * box.h;
  names.forEach((nm, i) => {
    el('text', { x: box.x0 - 7, y: py(i) + 4, 'text-anchor': 'end', class: 'tick' }, svg).textContent = nm;
  });
  // Hide the numeric y ticks that axes() drew for the unit range.
  for (const t of svg.querySelectorAll('text.tick')) if (/^[0-9.]+$/.test(t.textContent) && +t.getAttribute('x') < box.x0) t.remove();
  for (const s of series) {
    const pts = s.points;
    for (let i = 0; i < pts.length; ++i) {
      const a = Math.max(pts[i][0], xr[0]), b = Math.min(i + 1 < pts.length ? pts[i + 1][0] : xr[1], xr[1]);
      if (pts[i][0] > xr[1] || (i + 1 < pts.length && pts[i + 1][0] <= xr[0])) continue;
      const l = pts[i][1], y = py(l);
      if (i > 0 && pts[i][0] >= xr[0])
        el('line', { x1: px(a), x2: px(a), y1: py(pts[i - 1][1]), y2: y, class: 'step ' + s.cls }, svg);
      el('line', { x1: px(a), x2: px(Math.max(a, b)), y1: y, y2: y, class: 'seg ' + s.cls,
        'data-level': names[l] || l, 'data-t0': pts[i][0], 'data-t1': i + 1 < pts.length ? pts[i + 1][0] : '' }, svg);
    }
  }
  return { px, box };
}

// Line chart of [t, value] points as steps (set-points hold until the next command).
function stepChart(svg, points, t0, t1, ylabel, yr) {
  clear(svg);
  const W = svg.clientWidth || 600, H = svg.clientHeight || 140;
  svg.setAttribute('viewBox', `0 0 ${W} ${H}`);
  const box = { x0: 60, y0: 10, w: W - 75, h: H - 50 };
  const xr = [t0, t1 > t0 ? t1 : t0 + 1];
  const { px, py } = axes(svg, box, xr, yr, 'journey time (s)', ylabel);
  let d = '';
  for (const [t, v] of points) {
    if (t > xr[1]) break;
    const x = px(Math.max(t, xr[0]));
    d += d === '' ? `M${x},${py(v)}` : `H${x}V${py(v)}`;
  }
  if (d) el('path', { d: d + `H${px(xr[1])}`, class: 'setpoint', fill: 'none' }, svg);
  return { px, py, box, xr };
}

// Lines of [t, value] points (no steps), clipped to [t0, t1].
function linePath(points, px, py, t0, t1) {
  let d = '';
  for (const [t, v] of points) {
    if (t < t0 || t > t1) continue;
    d += (d === '' ? 'M' : 'L') + px(t).toFixed(1) + ',' + py(v).toFixed(1);
  }
  return d;
}

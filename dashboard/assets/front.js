// The front explorer: the three pairwise projections of a synthesised Pareto front, the
// third objective as colour; hover for the objectives, click for the controller table.
'use strict';
const OBJ = ['nuisance', 'progress', 'risk'];
const UNITS = ['nuisance (alert-seconds weighted)', 'progress (km)', 'risk'];
let front = null;
let selectedKey = null;
const $ = id => document.getElementById(id);

function comboLabel(k, dims) {
  const q = dims.speeds, m = dims.alerts;
  const bits = Math.floor(k / q), v = k % q;
  const names = m === 2 ? ['A', 'H'] : Array.from({ length: m }, (_, i) => 'a' + (i + 1));
  const on = names.filter((_, i) => (bits >> (m - 1 - i)) & 1);
  const speeds = q === 2 ? ['60', '30'] : Array.from({ length: q }, (_, i) => 'v' + i);
  return (on.length ? on.join('+') : '–') + ' / ' + speeds[v];
}

function points() {
  const pts = front.members.map(m => ({ key: 'm' + m.index, m, values: OBJ.map(o => m.objectives[o]), marks: m.marks }));
  for (const mk of front.marks)
    if (mk.member === null && mk.objectives)
      pts.push({ key: 'k' + mk.label, m: mk, values: OBJ.map(o => mk.objectives[o]), marks: [mk.label], extra: true });
  return pts;
}

function draw() {
  const pts = points();
  const lo = [0, 1, 2].map(i => Math.min(...pts.map(p => p.values[i])));
  const hi = [0, 1, 2].map(i => Math.max(...pts.map(p => p.values[i])));
  for (const [x, y] of [[0, 1], [0, 2], [1, 2]]) {
    const c = 3 - x - y;
    const svg = $(`plot-${x}-${y}`);
    clear(svg);
    const W = svg.clientWidth || 480, H = svg.clientHeight || 330;
    svg.setAttribute('viewBox', `0 0 ${W} ${H}`);
    const box = { x0: 70, y0: 10, w: W - 150, h: H - 55 };
    const { px, py } = axes(svg, box, padded(lo[x], hi[x]), padded(lo[y], hi[y]), UNITS[x], UNITS[y]);
    // colour bar for the third objective
    const ct = niceTicks(lo[c], hi[c], 5);
    const bx = box.x0 + box.w + 20;
    for (let i = 0; i < 50; ++i)
      el('rect', { x: bx, y: box.y0 + box.h * (1 - (i + 1) / 50), width: 12, height: box.h / 50 + 0.5, fill: ramp(i / 49) }, svg);
    const span = hi[c] > lo[c] ? hi[c] - lo[c] : 1;
    for (const v of ct.values) {
      const yy = box.y0 + box.h * (1 - (v - lo[c]) / span);
      el('text', { x: bx + 16, y: yy + 4, class: 'tick' }, svg).textContent = formatTick(v, ct.decimals);
    }
    el('text', { x: bx, y: box.y0 + box.h + 34, class: 'axis-label' }, svg).textContent = OBJ[c];
    for (const p of pts) {
      const cx = px(p.values[x]), cy = py(p.values[y]);
      let node;
      if (p.marks.length) {
        const def = p.marks.includes('shipped default');
        const d = def ? `M${cx},${cy - 8}L${cx + 8},${cy}L${cx},${cy + 8}L${cx - 8},${cy}Z`
                      : `M${cx - 6},${cy - 6}H${cx + 6}V${cy + 6}H${cx - 6}Z`;
        el('circle', { cx, cy, r: 3.5, fill: ramp((p.values[c] - lo[c]) / span) }, svg);
        node = el('path', { d, class: 'mark' + (def ? ' default' : '') + (p.key === selectedKey ? ' selected' : '') }, svg);
      } else {
        node = el('circle', { cx, cy, r: 4, fill: ramp((p.values[c] - lo[c]) / span),
                              class: 'member' + (p.key === selectedKey ? ' selected' : '') }, svg);
      }
      node.dataset.key = p.key;
      node.addEventListener('mouseenter', ev => hover(p, ev));
      node.addEventListener('mouseleave', () => { $('hover').style.display = 'none'; });
      node.addEventListener('click', () => select(p));
    }
  }
  document.body.dataset.ready = '1';
}

function hover(p, ev) {
  const h = $('hover');
  h.textContent = `${p.m.id}${p.marks.length ? ' (' + p.marks.join(', ') + ')' : ''}: nuisance ${fmt(p.values[0])}, ` +
    `progress ${fmt(p.values[1])} km, risk ${fmt(p.values[2])}`;
  h.style.left = (ev.clientX + 12) + 'px';
  h.style.top = (ev.clientY + 12) + 'px';
  h.style.display = 'block';
}

function select(p) {
  selectedKey = p.key;
  const m = p.m, dims = m.dimensions;
  $('selected-none').hidden = true;
  $('selected').hidden = false;
  $('sel-id').textContent = m.id + ' v' + m.version;
  $('sel-marks').textContent = p.marks.length ? '(' + p.marks.join(', ') + ')' : '';
  $('sel-nuisance').textContent = fmt(p.values[0]);
  $('sel-progress').textContent = fmt(p.values[1]);
  $('sel-risk').textContent = fmt(p.values[2]);
  $('sel-file').textContent = m.file;
  const C = (1 << dims.alerts) * dims.speeds;
  const grid = $('grid');
  grid.replaceChildren();
  const head = grid.createTHead().insertRow();
  head.appendChild(document.createElement('th')).textContent = 'level \\ now';
  for (let k = 0; k < C; ++k) head.appendChild(document.createElement('th')).textContent = comboLabel(k, dims);
  const body = grid.createTBody();
  const levelNames = dims.levels === 3 ? ['A', 'S', 'I'] : Array.from({ length: dims.levels }, (_, i) => 'l' + i);
  for (let l = 1; l < dims.levels; ++l) {
    const r = body.insertRow();
    r.appendChild(document.createElement('th')).textContent = levelNames[l];
    for (let k = 0; k < C; ++k) {
      const o = m.options[(l - 1) * C + k];
      const td = r.insertCell();
      td.className = 'cell';
      td.dataset.level = l;
      td.dataset.combination = k;
      td.dataset.option = o;
      td.textContent = comboLabel(o, dims);
    }
  }
  $('publish').textContent = m.publish;
  draw();
}

async function load() {
  try {
    const r = await fetch('/api/front');
    const j = await r.json();
    if (!r.ok) throw new Error(j.error || r.status);
    front = j;
    $('summary').textContent = `${front.members.length} controllers of ${front.spec_id} from ${front.dir}`;
    draw();
  } catch (e) {
    $('plots').hidden = true;
    $('error').hidden = false;
    $('error').textContent = 'No front to show: ' + e.message;
    document.body.dataset.ready = 'error';
  }
}
window.addEventListener('resize', () => { if (front) draw(); });
load();

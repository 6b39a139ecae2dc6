// The validation report (dashboard/src/report.cpp): safescad-validate's JSON (measured
// against predicted per objective, per-journey values), drawn with plot.js.
'use strict';
const $ = id => document.getElementById(id);
function text(id, v) { const e = $(id); if (e) e.textContent = v === null || v === undefined ? '–' : v; }
const val = JSON.parse(document.getElementById('report-data').textContent).validation;
const OBJ = [['nuisance', 'nuisance', 'nuisance'], ['progress', 'progress_km', 'progress (km)'], ['risk', 'risk', 'risk']];

function tableRows(tbody, list) {
  tbody.replaceChildren(...list.map(r => {
    const tr = document.createElement('tr');
    if (r.cls) tr.className = r.cls;
    for (const c of r.cells) { const td = document.createElement('td'); td.textContent = c; tr.appendChild(td); }
    return tr;
  }));
}

// Per objective: the per-journey values (dots), the measured mean and its interval (bar),
// the prediction with its certified bound (dashed line).
function drawVs(svg) {
  clear(svg);
  const W = svg.clientWidth || 900, H = svg.clientHeight || 360;
  svg.setAttribute('viewBox', `0 0 ${W} ${H}`);
  const pw = W / 3;
  OBJ.forEach(([key, jkey, label], k) => {
    const o = val.objectives[key];
    const per = (val.per_journey || []).map(j => j[jkey]);
    const lo = Math.min(o.measured.lo, o.predicted - o.predicted_bound, ...per);
    const hi = Math.max(o.measured.hi, o.predicted + o.predicted_bound, ...per);
    const box = { x0: k * pw + 65, y0: 10, w: pw - 80, h: H - 50 };
    const { py } = axes(svg, box, [0, 1], padded(lo, hi), '', label);
    for (const t of svg.querySelectorAll('text.tick')) if (+t.getAttribute('y') > box.y0 + box.h + 5 && +t.getAttribute('x') >= box.x0 - 1 && +t.getAttribute('x') <= box.x0 + box.w + 1) t.remove();
    const g = el('g', { class: 'objective', 'data-objective': key }, svg);
    per.forEach((v, i) => {
      // deterministic jitter: the journey's index spread over the left half
      const x = box.x0 + box.w * (0.08 + 0.4 * ((i * 0.6180339887) % 1));
      el('circle', { cx: x, cy: py(v), r: 2.5, class: 'journey', 'data-value': v }, g);
    });
    const cx = box.x0 + box.w * 0.72;
    el('line', { x1: cx, x2: cx, y1: py(o.measured.lo), y2: py(o.measured.hi), class: 'interval' }, g);
    for (const y of [o.measured.lo, o.measured.hi]) el('line', { x1: cx - 10, x2: cx + 10, y1: py(y), y2: py(y), class: 'interval' }, g);
    el('circle', { cx, cy: py(o.measured.mean), r: 4.5, class: 'mean', 'data-value': o.measured.mean }, g);
    el('line', { x1: box.x0, x2: box.x0 + box.w, y1: py(o.predicted), y2: py(o.predicted), class: 'prediction', 'data-value': o.predicted }, g);
    el('text', { x: box.x0 + box.w / 2, y: box.y0 + box.h + 18, 'text-anchor': 'middle', class: 'axis-label' }, svg)
      .textContent = o.inside ? 'prediction inside' : 'prediction OUTSIDE';
  });
}

// Per objective: a histogram of the per-journey values, the prediction and the mean as lines.
function drawDist(svg) {
  clear(svg);
  const W = svg.clientWidth || 900, H = svg.clientHeight || 360;
  svg.setAttribute('viewBox', `0 0 ${W} ${H}`);
  const pw = W / 3;
  OBJ.forEach(([key, jkey, label], k) => {
    const o = val.objectives[key];
    const per = (val.per_journey || []).map(j => j[jkey]);
    const [lo, hi] = padded(Math.min(o.predicted, ...per), Math.max(o.predicted, ...per));
    const bins = Math.max(5, Math.min(30, Math.ceil(Math.sqrt(per.length))));
    const counts = new Array(bins).fill(0);
    for (const v of per) counts[Math.min(bins - 1, Math.floor((v - lo) / (hi - lo) * bins))]++;
    const box = { x0: k * pw + 55, y0: 10, w: pw - 70, h: H - 50 };
    const { px, py } = axes(svg, box, [lo, hi], [0, Math.max(1, ...counts) * 1.1], label, 'journeys');
    const g = el('g', { class: 'histogram', 'data-objective': key }, svg);
    counts.forEach((c, i) => {
      const x0 = px(lo + (hi - lo) * i / bins), x1 = px(lo + (hi - lo) * (i + 1) / bins);
      el('rect', { x: x0, y: py(c), width: Math.max(0, x1 - x0 - 1), height: py(0) - py(c), class: 'bin', 'data-count': c }, g);
    });
    el('line', { x1: px(o.predicted), x2: px(o.predicted), y1: box.y0, y2: box.y0 + box.h, class: 'prediction' }, g);
    el('line', { x1: px(o.measured.mean), x2: px(o.measured.mean), y1: box.y0, y2: box.y0 + box.h, class: 'measured-mean' }, g);
  });
}

function renderValidation() {
  const conf = Math.round(val.confidence * 1000) / 10;
  text('report-meta', `${val.controller} · analyser ${val.analyser} · ${val.mode} · ${val.journeys} journeys of ` +
    `${fmt(val.journey_s, 0)} s from seed ${val.first_seed} · ${conf} % intervals · spec ${val.spec_id}`);
  text('verdict', val.all_inside ? `The prediction lies inside every ${conf} % interval.` :
    `The prediction lies OUTSIDE the ${conf} % interval for at least one objective.`);
  $('verdict').className = val.all_inside ? 'muted' : 'warn';
  tableRows($('objectives').tBodies[0], OBJ.map(([key, , label]) => {
    const o = val.objectives[key];
    return { cls: o.inside ? '' : 'warn', cells: [label, fmt(o.predicted), fmt(o.predicted_bound), fmt(o.measured.mean),
      '[' + fmt(o.measured.lo) + ', ' + fmt(o.measured.hi) + ']', o.measured.n,
      o.relative_difference === null ? '–' : (100 * o.relative_difference).toFixed(2) + ' %', o.inside ? 'yes' : 'NO'] };
  }));
  if (val.paired) {
    $('paired').hidden = false;
    text('paired', 'Paired comparison (' + val.paired.model + '): measured − predicted per journey, interval must contain 0: ' +
      OBJ.map(([key]) => { const d = val.paired.difference_measured_minus_predicted[key];
        return `${key} ${fmt(d.mean)} [${fmt(d.lo)}, ${fmt(d.hi)}]`; }).join('; '));
  }
  if (val.mrm) { $('mrm').hidden = false; text('mrm', 'MRMs per journey: ' + JSON.stringify(val.mrm)); }
  if (val.instance_mismatches && val.instance_mismatches.length) {
    $('mismatches').hidden = false;
    text('mismatches', 'The loop\'s instance differs from the spec: ' + val.instance_mismatches.join('; '));
  }
  tableRows($('journeys').tBodies[0], (val.per_journey || []).map(j => ({ cells: [j.seed, fmt(j.nuisance), fmt(j.progress_km),
    fmt(j.risk), j.level_changes, j.alerts_raised, j.transition_demands, j.mrms] })));
  drawVs($('vs-chart'));
  drawDist($('dist-chart'));
  document.body.dataset.ready = '1';
}
window.addEventListener('resize', renderValidation);
renderValidation();

// The vehicle view, drawn from the observer's JSON (dashboard/src/observer.cpp): the one
// renderer of the live page (live.js, the last 600 s as they arrive) and of the journey
// report (report.js, the whole journey from a finished one). Every string from the loop
// (table ids, signers, analysers) reaches the page as text (textContent), never as markup.
'use strict';
const LEVELS = ['A', 'S', 'I', 'unknown'];

const $ = id => document.getElementById(id);
function text(id, v) { const e = $(id); if (e) e.textContent = v === null || v === undefined ? '–' : v; }
function alertNames(bits) {
  const n = [];
  if (bits & 2) n.push('acoustic');
  if (bits & 1) n.push('haptic');
  return n.length ? n.join(' + ') : 'none';
}

function rows(tbody, list) {
  tbody.replaceChildren(...list.map(r => {
    const tr = document.createElement('tr');
    if (r.cls) tr.className = r.cls;
    for (const c of r.cells) {
      const td = document.createElement('td');
      td.textContent = c;
      tr.appendChild(td);
    }
    return tr;
  }));
}

// Vehicle tabs; returns the selected id (the first when `selected` is not a vehicle).
function renderTabs(vehicles, selected, onSelect) {
  const ids = Object.keys(vehicles).sort();
  if (!selected || !vehicles[selected]) selected = ids[0] || null;
  const tabs = $('vehicles');
  if (tabs.dataset.ids !== ids.join('\n') + '|' + selected) {
    tabs.dataset.ids = ids.join('\n') + '|' + selected;
    tabs.replaceChildren(...ids.map(id => {
      const b = document.createElement('button');
      b.textContent = id;
      b.dataset.vehicle = id;
      if (id === selected) b.className = 'selected';
      b.onclick = () => onSelect(id);
      return b;
    }));
  }
  $('empty').hidden = ids.length > 0;
  $('view').hidden = ids.length === 0;
  return selected;
}

// Marks on the set-point chart: one per alert switched on (as execute counts them: each
// bit that turns on), a transition demand's and an MRM's start; only those in [t0, t1].
function commandMarks(svg, commands, chart) {
  const { px, box, xr } = chart;
  let prev = null;
  for (const [t, , alerts, td, mrm] of commands) {
    const before = prev ? prev[2] : 0;
    const inside = t >= xr[0] && t <= xr[1];
    if (inside) {
      const x = px(t);
      for (let bit = 1; bit <= alerts; bit <<= 1) {
        if (!(alerts & bit) || (before & bit)) continue;
        const y = box.y0 + (bit === 2 ? 2 : 9);
        el('path', { d: `M${x - 4},${y}L${x + 4},${y}L${x},${y + 6}Z`, class: 'alert-mark ' + (bit === 2 ? 'acoustic' : bit === 1 ? 'haptic' : 'other'),
          'data-t': t, 'data-bit': bit }, svg);
      }
      if (td && !(prev && prev[3])) el('line', { x1: x, x2: x, y1: box.y0, y2: box.y0 + box.h, class: 'td-mark', 'data-t': t }, svg);
      if (mrm && !(prev && prev[4])) el('line', { x1: x, x2: x, y1: box.y0, y2: box.y0 + box.h, class: 'mrm-mark', 'data-t': t }, svg);
    }
    prev = [t, 0, alerts, td, mrm];
  }
}

// Objectives accrued (solid) against the active table's promise (dashed: its objective x t / T),
// one panel per objective (their scales differ by orders of magnitude).
function objectivesChart(svg, points, predictedRate, t0, t1) {
  clear(svg);
  const W = svg.clientWidth || 900, H = svg.clientHeight || 170;
  svg.setAttribute('viewBox', `0 0 ${W} ${H}`);
  const names = ['nuisance', 'progress (km)', 'risk'];
  const pw = W / 3;
  const xr = [t0, t1 > t0 ? t1 : t0 + 1];
  names.forEach((name, k) => {
    const vals = points.filter(p => p[0] >= xr[0] && p[0] <= xr[1]).map(p => p[k + 1]);
    const rate = predictedRate ? predictedRate[k] : null;
    let hi = Math.max(0, ...vals);
    if (rate !== null) hi = Math.max(hi, rate * xr[1]);
    const box = { x0: k * pw + 55, y0: 10, w: pw - 70, h: H - 50 };
    const { px, py } = axes(svg, box, xr, [0, hi > 0 ? hi * 1.05 : 1], 'journey time (s)', name);
    const g = el('g', { class: 'objective', 'data-objective': name.split(' ')[0] }, svg);
    if (rate !== null)
      el('path', { d: `M${px(xr[0])},${py(rate * xr[0])}L${px(xr[1])},${py(rate * xr[1])}`, class: 'predicted', fill: 'none' }, g);
    const d = linePath(points.map(p => [p[0], p[k + 1]]), px, py, xr[0], xr[1]);
    if (d) el('path', { d, class: 'accrued', fill: 'none', 'data-points': vals.length }, g);
  });
}

// Intervals on a log axis: shipped rate (cross) against the estimate's interval (bar).
function drawEstimate(e) {
  const svg = $('estimate-chart');
  const cells = e.cells.filter(c => c.upper > 0 && c.shipped > 0);
  svg.toggleAttribute('hidden', cells.length === 0);  // an SVG element has no .hidden property
  if (!cells.length) return;
  clear(svg);
  const W = svg.clientWidth || 800, H = svg.clientHeight || 170;
  svg.setAttribute('viewBox', `0 0 ${W} ${H}`);
  const lo = Math.log10(Math.min(...cells.map(c => Math.max(1e-7, Math.min(c.lower || c.mean, c.shipped)))));
  const hi = Math.log10(Math.max(...cells.map(c => Math.max(c.upper, c.shipped))));
  const box = { x0: 60, y0: 10, w: W - 75, h: H - 50 };
  const { px } = axes(svg, box, padded(lo, hi), [0, cells.length], 'log10 rate (1/s)', '');
  for (const t of svg.querySelectorAll('text.tick')) if (+t.getAttribute('x') < box.x0) t.remove();
  cells.forEach((c, i) => {
    const y = box.y0 + (i + 0.5) / cells.length * box.h;
    const l = Math.log10(Math.max(1e-7, c.lower)), u = Math.log10(c.upper);
    el('line', { x1: px(l), x2: px(u), y1: y, y2: y, stroke: c.deviating ? '#d22' : '#1f77b4', 'stroke-width': 3 }, svg);
    el('circle', { cx: px(Math.log10(Math.max(1e-7, c.mean))), cy: y, r: 3, fill: '#1f77b4' }, svg);
    const s = px(Math.log10(c.shipped));
    el('path', { d: `M${s - 4},${y - 4}L${s + 4},${y + 4}M${s - 4},${y + 4}L${s + 4},${y - 4}`, stroke: '#000' }, svg);
  });
}

// One vehicle `v` (observer JSON with its series), the dashboard's reader health `health`,
// the timelines over journey time [t0, t1].
function renderVehicle(v, health, t0, t1) {
  const lv = v.level ? v.level.value : null;
  text('level', lv);
  $('level').className = 'badge ' + (lv || '');
  text('truth', v.truth);
  $('truth').className = 'badge ' + (v.truth || '');
  text('analyser', v.level ? v.level.analyser : null);
  text('level-since', v.level ? fmt(v.level.since_t, 1) : null);
  text('now', fmt(v.t, 1) + ' s' + (v.ended ? ' (journey ended)' : ''));
  const c = v.command;
  text('acoustic', c ? (c.acoustic ? 'ON' : 'off') : null);
  text('haptic', c ? (c.haptic ? 'ON' : 'off') : null);
  $('acoustic').className = c && c.acoustic ? 'on' : '';
  $('haptic').className = c && c.haptic ? 'on' : '';
  text('optical', c ? c.optical : null);
  text('setpoint', c ? fmt(c.setpoint_kmh, 0) : null);
  text('speed', v.speed_kmh === null ? null : fmt(v.speed_kmh, 1));
  text('alerts-raised', v.counts.alerts_raised);
  const to = v.takeover;
  text('tau', fmt(to.window_s, 0));
  text('countdown', to.remaining_s === null ? 'not inattentive' : fmt(to.remaining_s, 1) + ' s left');
  text('td', to.transition_demand ? 'ISSUED at t = ' + fmt(to.td_since_t, 1) + ' s' : 'no');
  text('mrm', to.mrm ? 'ACTIVE since t = ' + fmt(to.mrm_since_t, 1) + ' s' : 'no');
  $('td').className = to.transition_demand ? 'on' : '';
  $('mrm').className = to.mrm ? 'on' : '';
  text('td-count', v.counts.transition_demands);
  text('mrm-count', v.counts.mrms);
  const at = v.active_table;
  text('table-id', at ? at.id : null);
  text('table-version', at ? at.version : null);
  text('table-signer', at ? (at.key_id || (at.source === 'topic' ? 'unsigned' : 'not on the topic (built-in or file)')) : null);
  text('table-source', at ? at.source : null);
  const p = v.plan;
  text('plan', p ? `t = ${fmt(p.t, 1)} s, ${p.wake}, level ${p.level} → ${alertNames(p.alerts)}, speed level ${p.speed_level}` : null);
  text('plans', v.counts.plans);
  text('commands', v.counts.commands);
  rows($('tables').tBodies[0], v.tables.map(t => ({ cls: t.active ? 'active' : '',
    cells: [t.id, t.version, t.key_id || 'unsigned', fmt(t.seen_t, 1), t.active ? 'active' : 'offered'] })));
  const o = v.objectives;
  text('obj-t', fmt(o.t, 0));
  text('horizon', fmt(o.horizon_s, 0));
  for (const k of ['nuisance', 'progress', 'risk']) {
    text('acc-' + k, fmt(o.accrued[k]));
    text('pred-' + k, o.predicted ? fmt(o.predicted[k]) : 'no objectives for this table');
  }
  const names = Object.keys(v.health);
  rows($('health').tBodies[0], names.map(n => {
    const h = v.health[n], r = health[n] || {};
    const bad = h.lost > 0 || r.deadline_episodes > 0 || r.silent;
    return { cls: bad ? 'warn' : '', cells: [n.replace('safescad_', ''), h.writer, h.received, h.lost, h.duplicates,
      r.deadline_missed, r.deadline_episodes, r.liveliness_changes, r.writers_alive] };
  }));
  const e = v.estimate;
  $('estimate').hidden = !e;
  $('estimate-chart').toggleAttribute('hidden', !e);
  if (e) {
    text('estimate-summary', `t = ${fmt(e.t, 0)} s: ${fmt(e.observed_s, 0)} s observed, ${e.changes} level changes, ` +
      `${Math.round(e.credible_level * 100)} % credible intervals; running ${e.table_id} v${e.table_version}; ` +
      `${e.resyntheses} re-synthesis(es), ${e.swaps} personalised table(s) offered`);
    rows($('estimate').tBodies[0], e.cells.map(r => ({ cls: r.deviating ? 'warn' : '',
      cells: [r.from + '→' + r.to, alertNames(r.alerts), r.speed < 0 ? 'pooled' : r.speed, r.n, fmt(r.exposure_s, 0),
        fmt(r.shipped), fmt(r.mean), '[' + fmt(r.lower) + ', ' + fmt(r.upper) + ']', r.deviating ? 'DEVIATES' : ''] })));
    drawEstimate(e);
  }
  // The true level on top (dashed), so it shows where it and the report agree.
  levelTimeline($('level-chart'), [
    { points: v.series.level.map(([t, l]) => [t, l]), cls: 'reported' },
    { points: v.series.truth.map(([t, l]) => [t, l]), cls: 'truth' }], t0, t1, LEVELS);
  const sp = stepChart($('setpoint-chart'), v.series.command.map(q => [q[0], q[1]]), t0, t1, 'set-point km/h', [0, 65]);
  commandMarks($('setpoint-chart'), v.series.command, sp);
  const ao = at && at.objectives && o.horizon_s > 0 ? at.objectives : null;
  objectivesChart($('objectives-chart'), v.series.objectives || [],
    ao ? [ao.nuisance / o.horizon_s, ao.progress / o.horizon_s, ao.risk / o.horizon_s] : null, t0, t1);
}

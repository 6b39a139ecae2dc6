// The journey report (dashboard/src/report.cpp): the data of a finished journey, embedded
// in the page, drawn by view.js exactly as the live page draws it, over the whole journey.
'use strict';
const report = JSON.parse(document.getElementById('report-data').textContent);
let reportSelected = null;

function journeyEnd(v) {
  const j = report.state.config && report.state.config.journey_s;
  return j > 0 ? j : v.t;
}

function reportHeader(v) {
  const i = report.info || {}, s = report.summary || {};
  const parts = [];
  if (i.journey_s !== undefined) parts.push(`${fmt(i.journey_s, 0)} s journey at ${fmt(i.time_scale, 0)}x`);
  if (i.analyser) parts.push('analyser ' + i.analyser);
  if (i.seed !== undefined) parts.push('seed ' + i.seed);
  if (i.domain !== undefined) parts.push('domain ' + i.domain);
  if (i.written_at) parts.push('written ' + i.written_at);
  text('report-meta', parts.join(' · '));
  const notes = [];
  if (s.interrupted) notes.push('The journey was INTERRUPTED.');
  if (s.failed) notes.push('The loop FAILED: ' + (s.failure || ''));
  if (v) {
    const d = v.series_dropped || {};
    const lost = Object.keys(d).filter(k => d[k] > 0);
    if (lost.length) notes.push('Timelines start late (oldest points not kept): ' + lost.map(k => `${k} ${d[k]}`).join(', '));
  }
  notes.push('Top row: the loop\'s own account (simulator and execute stage); bottom row: what the observer saw on the topics, drawn below.');
  text('report-notes', notes.join(' '));
  const at = s.active_table;
  const loop = { cls: '', cells: ['loop summary', fmt(s.nuisance), fmt(s.progress_km), fmt(s.risk), s.level_changes,
    s.alerts_raised, s.transition_demands, s.mrms, at ? `${at.id} v${at.version}` : '–'] };
  const seen = v ? { cls: '', cells: ['observed', fmt(v.objectives.accrued.nuisance), fmt(v.objectives.accrued.progress),
    fmt(v.objectives.accrued.risk), Math.max(0, v.series.truth.filter(p => p[0] <= journeyEnd(v)).length - 1),
    v.counts.alerts_raised, v.counts.transition_demands, v.counts.mrms,
    v.active_table ? `${v.active_table.id} v${v.active_table.version}` : '–'] } : null;
  rows($('report-summary').tBodies[0], seen ? [loop, seen] : [loop]);
}

function renderReport() {
  reportSelected = renderTabs(report.state.vehicles || {}, reportSelected, id => { reportSelected = id; renderReport(); });
  const v = (report.state.vehicles || {})[reportSelected];
  reportHeader(v);
  if (v) renderVehicle(v, report.state.health || {}, 0, journeyEnd(v));
  document.body.dataset.ready = '1';
}
window.addEventListener('resize', renderReport);
renderReport();

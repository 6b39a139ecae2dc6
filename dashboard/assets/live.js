// The live view: a snapshot on connecting, then deltas (server-sent events, /api/events),
// drawn by view.js (the same renderer as the journey report) over the last 600 s.
'use strict';
const MAX_POINTS = 20000;
let state = { vehicles: {}, health: {}, config: {} };
let selected = new URLSearchParams(location.search).get('vehicle');
window.__latencies = [];         // ms from the newest sample's publication to its arrival here
window.__oldest_latencies = [];  // the same for the oldest sample of each update (the worst case)
window.__updates = 0;

function merge(d) {
  for (const [id, v] of Object.entries(d.vehicles || {})) {
    const cur = state.vehicles[id] || { series: { level: [], truth: [], command: [], plan: [], objectives: [] } };
    const app = v.append || {};
    delete v.append;
    const series = cur.series;
    Object.assign(cur, v);
    cur.series = series;
    for (const k of Object.keys(app)) {
      series[k] = (series[k] || []).concat(app[k]);
      if (series[k].length > MAX_POINTS) series[k] = series[k].slice(-MAX_POINTS);
    }
    state.vehicles[id] = cur;
    if (v.wall_ns) window.__latencies.push(Date.now() - v.wall_ns / 1e6);
    if (v.oldest_wall_ns) window.__oldest_latencies.push(Date.now() - v.oldest_wall_ns / 1e6);
  }
  if (window.__latencies.length > 10000) window.__latencies = window.__latencies.slice(-5000);
  if (window.__oldest_latencies.length > 10000) window.__oldest_latencies = window.__oldest_latencies.slice(-5000);
  if (d.health) state.health = d.health;
}

function render() {
  selected = renderTabs(state.vehicles, selected, id => { selected = id; render(); });
  const v = state.vehicles[selected];
  if (!v) return;
  renderVehicle(v, state.health, Math.max(0, v.t - 600), v.t);
  document.body.dataset.live = '1';
  window.__updates++;
}

let pending = false;
function schedule() {
  if (pending) return;
  pending = true;
  setTimeout(() => { pending = false; render(); }, 0);
}

function connect() {
  const es = new EventSource('/api/events');
  es.addEventListener('snapshot', ev => {
    state = JSON.parse(ev.data);
    $('status').textContent = 'live';
    $('status').className = 'status live';
    schedule();
  });
  es.addEventListener('delta', ev => {
    merge(JSON.parse(ev.data));
    const l = window.__latencies;
    const o = window.__oldest_latencies;
    if (l.length) text('latency', 'update latency ' + Math.round(l[l.length - 1]) + ' ms' +
                       (o.length ? ' (oldest sample ' + Math.round(o[o.length - 1]) + ' ms)' : ''));
    schedule();
  });
  es.onerror = () => { $('status').textContent = 'reconnecting…'; $('status').className = 'status down'; };
}
window.addEventListener('resize', schedule);
connect();

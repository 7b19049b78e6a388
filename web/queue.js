// dexrec control page, the corrective queue card (`queue-panel`): how many of π0's failure
// states are left (`queue-left`), the armed entry's rank and π0's return there (`queue-armed`),
// and Watch π0 (`btn-watch-policy`), which plays π0's rollout from the armed state in the review
// bar before the demonstrator records from it. Shown while the task mode is `corrective` or the
// queue has entries. `GET /api/queue`, `/api/queue/policy`, `/api/queue/{id}/rollout`.

import { TOKEN, api } from './api.js';
import { review, reviewing } from './review.js';
import { stats } from './stats.js';
import { $, num, setText, toast } from './ui.js';

let entries = [];
let policyLoaded = false;
let armedEntry = null; // the entry the armed/last episode answers (state.queue_entry)
const summaries = new Map(); // entry id → π0's rollout summary
let refreshTimer = null;
let lastRender = 0;

stats.queue = { entries: 0, left: 0, armed: null };

export function refreshQueueSoon() {
  clearTimeout(refreshTimer);
  refreshTimer = setTimeout(refreshQueue, 150);
}

export async function refreshQueue() {
  if (!TOKEN) return;
  try {
    const [q, p] = await Promise.all([api('/api/queue'), api('/api/queue/policy')]);
    entries = Array.isArray(q) ? q : [];
    policyLoaded = !!(p && p.loaded);
  } catch (e) {
    toast(e.message);
    return;
  }
  render();
}

async function summaryOf(id) {
  if (summaries.has(id) || !policyLoaded) return;
  summaries.set(id, null); // asked
  try {
    summaries.set(id, await api(`/api/queue/${id}/rollout?summary=true`));
  } catch (e) {
    summaries.delete(id);
    toast(e.message);
  }
  render();
}

function render() {
  lastRender = performance.now();
  const modeCorrective = $('mode').value === 'corrective';
  $('queue-card').hidden = !(modeCorrective || entries.length > 0);
  const left = entries.filter((e) => e.done_demo === null || e.done_demo === undefined).length;
  setText('queue-left', entries.length ? `${left} of ${entries.length} left` : 'empty — POST /api/queue (dexrec failures -o)');
  const s = stats.last_state;
  const armed = s && s.mode === 'corrective' && s.phase !== 'free' ? entries.find((e) => e.id === s.queue_entry) : null;
  armedEntry = armed || null;
  let text = 'not armed — choose "corrective" and Reset';
  if (armed) {
    const sum = summaries.get(armed.id);
    const ret = sum ? `π0 return ${num(sum.total_return, 1)} (${sum.success ? 'succeeded' : 'failed'})` : 'π0 return …';
    text = `entry ${armed.id}: rank ${armed.rank} of ${armed.of} · ${policyLoaded ? ret : 'no π0 given (serve --queue-policy)'}`;
    if (policyLoaded && !summaries.has(armed.id)) summaryOf(armed.id);
  }
  setText('queue-armed', text);
  const watch = $('btn-watch-policy');
  const can = !!armed && policyLoaded && stats.connected && s.phase === 'armed' && !reviewing();
  if (watch.disabled === can) watch.disabled = !can;
  stats.queue = { entries: entries.length, left, armed: armed ? armed.id : null, policy: policyLoaded };
}

// A new state: the armed entry or the phase may have changed (redrawn at most 4 times a second).
export function onQueueState() {
  if (performance.now() - lastRender > 250) render();
}

export function setupQueue() {
  $('mode').addEventListener('change', render);
  $('btn-watch-policy').addEventListener('click', () => {
    if (armedEntry) review(`/api/queue/${armedEntry.id}/rollout`);
  });
  render();
}

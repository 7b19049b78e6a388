// dexrec control page, the corrective queue card (`queue-panel`): how many of π0's failure
// states are left (`queue-left`), the armed entry's rank and π0's return there (`queue-armed`),
// and Watch π0 (`btn-watch-policy`), which plays π0's rollout from the armed state in the review
// bar (through the `onWatch(path)` callback app.js gives setupQueue()) before the demonstrator
// records from it. Shown while the task mode is `corrective` or the queue has entries. Owns the
// entries fetched and the store's `queue` summary. `GET /api/queue`, `/api/queue/policy`,
// `/api/queue/{id}/rollout`.

import { TOKEN, api } from './api.js';
import { MODE, PHASE } from './protocol.js';
import { getState, setState } from './store.js';
import { $, num, setText, toast } from './ui.js';

let entries = [];
let policyLoaded = false;
let armedEntry = null; // the entry the armed/last episode answers (state.queue_entry)
const summaries = new Map(); // entry id → π0's rollout summary
let refreshTimer = null;
let lastRender = 0;
let onWatch = () => {};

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
  const modeCorrective = $('mode').value === MODE.CORRECTIVE;
  $('queue-card').hidden = !(modeCorrective || entries.length > 0);
  const left = entries.filter((e) => e.done_demo === null || e.done_demo === undefined).length;
  setText('queue-left', entries.length ? `${left} of ${entries.length} left` : 'empty — POST /api/queue (dexrec failures -o)');
  const { last_state: s, connected, review } = getState();
  const armed = s && s.mode === MODE.CORRECTIVE && s.phase !== PHASE.FREE ? entries.find((e) => e.id === s.queue_entry) : null;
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
  const can = !!armed && policyLoaded && connected && s.phase === PHASE.ARMED && !review.open;
  if (watch.disabled === can) watch.disabled = !can;
  setState({ queue: { entries: entries.length, left, armed: armed ? armed.id : null, policy: policyLoaded } });
}

// A new state: the armed entry or the phase may have changed (redrawn at most 4 times a second).
export function onQueueState() {
  if (performance.now() - lastRender > 250) render();
}

// `onWatch(path)` opens π0's rollout at the armed entry (a playback) in the review bar.
export function setupQueue(opts) {
  ({ onWatch } = opts);
  $('mode').addEventListener('change', render);
  $('btn-watch-policy').addEventListener('click', () => {
    if (armedEntry) onWatch(`/api/queue/${armedEntry.id}/rollout`);
  });
  render();
}

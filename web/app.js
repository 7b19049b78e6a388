// dexrec control page: episode controls, live status and 3D view, saved demos, training jobs
// (start one from selected demos; watch its live success curve).
//
// Talks to the daemon that serves it: REST under /api/ (Authorization: Bearer <token>) and the
// websocket /ws?token=<token> (protocol v1, see PROTOCOL.md). The token comes from this page's
// URL (/?token=T). Hooks for browser tests: data-testid attributes, window.dexrecReady (scene
// meshes loaded and the first state rendered) and window.dexrecStats (its `view`: 'loading',
// 'ready', or why the 3D view is missing). The 3D view is its own module (view3d.js), imported
// dynamically: the page works without it.

const PROTOCOL_VERSION = 1;
const COMMAND_TIMEOUT_MS = 10000;
const BACKOFF_MIN_MS = 500;
const BACKOFF_MAX_MS = 10000;
const STATUS_EVERY_MS = 100;
const TOKEN = new URLSearchParams(location.search).get('token') || '';

window.dexrecReady = false;
const stats = {
  frames_rendered: 0,
  last_state: null,
  states_received: 0,
  connected: false,
  scene_loaded: false,
  geoms: 0,
  meshes: 0,
};
window.dexrecStats = stats;

const $ = (id) => document.getElementById(id);

// ---------------------------------------------------------------------------------------------
// Small helpers: toasts, local storage, REST.

function toast(message, kind = 'error') {
  const el = document.createElement('div');
  el.className = `toast ${kind}`;
  el.dataset.testid = kind === 'error' ? 'toast-error' : 'toast-info';
  el.setAttribute('role', kind === 'error' ? 'alert' : 'status');
  el.textContent = message;
  el.addEventListener('click', () => el.remove());
  const box = $('toasts');
  box.appendChild(el);
  while (box.children.length > 4) box.firstChild.remove();
  setTimeout(() => el.remove(), kind === 'error' ? 8000 : 3500);
}

function stored(key, fallback) {
  try {
    return localStorage.getItem(key) ?? fallback;
  } catch {
    return fallback;
  }
}

function store(key, value) {
  try {
    localStorage.setItem(key, value);
  } catch {
    // Private mode or storage disabled: the value just is not remembered.
  }
}

class ApiError extends Error {
  constructor(status, message) {
    super(message);
    this.status = status;
  }
}

// Calls the REST API; resolves to the parsed JSON (null for an empty body), rejects with an
// ApiError carrying the daemon's `{"error": ...}` text.
async function api(path, { method = 'GET', body, binary = false } = {}) {
  const headers = { Authorization: `Bearer ${TOKEN}` };
  if (body !== undefined) headers['Content-Type'] = 'application/json';
  let res;
  try {
    res = await fetch(path, { method, headers, body: body === undefined ? undefined : JSON.stringify(body) });
  } catch (e) {
    throw new ApiError(0, `${method} ${path}: network error (${e.message})`);
  }
  if (!res.ok) {
    let text = `${res.status} ${res.statusText}`;
    try {
      const j = await res.json();
      if (j && j.error) text = j.error;
    } catch {
      // Not JSON: keep the status line.
    }
    if (res.status === 401) {
      text = `${text} — open the URL that \`dexrec serve\` printed (it carries the token)`;
      unauthorized();
    }
    throw new ApiError(res.status, `${method} ${path}: ${text}`);
  }
  if (binary) return res.arrayBuffer();
  if (res.status === 204) return null;
  const text = await res.text();
  return text ? JSON.parse(text) : null;
}

// The token is wrong: stop reconnecting (every attempt would fail the same way) and say so.
let tokenRejected = false;
function unauthorized() {
  if (tokenRejected) return;
  tokenRejected = true;
  const banner = $('banner');
  banner.textContent = 'the daemon rejected this page\'s token — open the URL it printed';
  banner.hidden = false;
  if (socket) socket.close();
}

function withToken(path) {
  return `${path}${path.includes('?') ? '&' : '?'}token=${encodeURIComponent(TOKEN)}`;
}

// ---------------------------------------------------------------------------------------------
// The websocket: state in, commands out (with ids matched to replies), reconnect with backoff.

let socket = null;
let backoffMs = BACKOFF_MIN_MS;
let nextCommandId = 1;
const pending = new Map();

function setConnected(ok) {
  stats.connected = ok;
  const conn = $('conn');
  conn.textContent = ok ? 'live' : 'offline';
  conn.className = `conn ${ok ? 'ok' : 'bad'}`;
  $('banner').hidden = ok;
  updateButtons();
}

function connect() {
  const scheme = location.protocol === 'https:' ? 'wss' : 'ws';
  const ws = new WebSocket(`${scheme}://${location.host}${withToken('/ws')}`);
  socket = ws;
  ws.onopen = () => {
    backoffMs = BACKOFF_MIN_MS;
    setConnected(true);
    // Demos may have changed while we were away; the scene may have failed to load.
    refreshDemos();
    refreshJobs();
    if (view && !stats.scene_loaded) view.loadScene();
  };
  ws.onmessage = (ev) => {
    let msg;
    try {
      msg = JSON.parse(ev.data);
    } catch {
      return;
    }
    onMessage(msg);
  };
  ws.onclose = () => {
    if (socket !== ws) return;
    socket = null;
    setConnected(false);
    if (tokenRejected) $('banner').hidden = false;
    for (const [, p] of pending) {
      clearTimeout(p.timer);
      p.reject(new Error('the connection dropped before the daemon replied'));
    }
    pending.clear();
    if (tokenRejected) return;
    setTimeout(connect, backoffMs);
    backoffMs = Math.min(backoffMs * 2, BACKOFF_MAX_MS);
  };
}

function onMessage(msg) {
  switch (msg.type) {
    case 'hello':
      if (msg.v !== PROTOCOL_VERSION) {
        toast(`the daemon speaks protocol v${msg.v}; this page speaks v${PROTOCOL_VERSION}`);
      }
      break;
    case 'state':
      onState(msg);
      break;
    case 'reply':
    case 'error': {
      const p = msg.id !== undefined && msg.id !== null ? pending.get(msg.id) : undefined;
      if (p) {
        pending.delete(msg.id);
        clearTimeout(p.timer);
        if (msg.type === 'reply' && msg.ok) p.resolve(msg.result);
        else p.reject(new Error(msg.error || 'the daemon refused the command'));
      } else if (msg.type === 'error' || !msg.ok) {
        toast(msg.error || 'error from the daemon');
      }
      break;
    }
    case 'demos_changed':
      refreshDemosSoon();
      break;
    case 'job':
      if (msg.job && typeof msg.job.id === 'number') onJob(msg.job);
      break;
    case 'jobs_changed':
      refreshJobsSoon();
      break;
    default:
      break;
  }
}

// Sends a control command: over the websocket when it is open, else `POST /api/control`.
function command(cmd) {
  if (socket && socket.readyState === WebSocket.OPEN) {
    const id = nextCommandId++;
    return new Promise((resolve, reject) => {
      const timer = setTimeout(() => {
        pending.delete(id);
        reject(new Error(`no reply to "${cmd.cmd}" within ${COMMAND_TIMEOUT_MS / 1000} s`));
      }, COMMAND_TIMEOUT_MS);
      pending.set(id, { resolve, reject, timer });
      socket.send(JSON.stringify({ v: PROTOCOL_VERSION, id, ...cmd }));
    });
  }
  return api('/api/control', { method: 'POST', body: cmd });
}

// ---------------------------------------------------------------------------------------------
// Controls.

// Which buttons each phase allows. Start from `free` first resets with the selected mode.
const ENABLED = {
  free: ['reset', 'start'],
  armed: ['reset', 'start', 'discard'],
  recording: ['stop'],
  stopped: ['save', 'discard'],
};
const BUTTONS = ['reset', 'start', 'stop', 'save', 'discard'];
let busy = false;
let phase = null;

function updateButtons() {
  const allowed = (stats.connected && phase && ENABLED[phase]) || [];
  for (const name of BUTTONS) {
    const btn = $(`btn-${name}`);
    const on = !busy && allowed.includes(name);
    if (btn.disabled === on) btn.disabled = !on;
  }
  $('mode').disabled = busy || phase === 'recording';
}

async function run(button, action) {
  if (busy) return;
  busy = true;
  button.classList.add('busy');
  updateButtons();
  try {
    await action();
  } catch (e) {
    toast(e.message);
  } finally {
    busy = false;
    button.classList.remove('busy');
    updateButtons();
  }
}

function operator() {
  const name = $('operator').value.trim();
  return name ? { operator: name } : {};
}

function resetCommand() {
  return { cmd: 'reset', mode: $('mode').value };
}

function setupControls() {
  const op = $('operator');
  op.value = stored('dexrec.operator', '');
  op.addEventListener('input', () => store('dexrec.operator', op.value));
  const mode = $('mode');
  const savedMode = stored('dexrec.mode', 'original');
  if ([...mode.options].some((o) => o.value === savedMode)) mode.value = savedMode;
  mode.addEventListener('change', () => store('dexrec.mode', mode.value));

  $('btn-reset').addEventListener('click', (e) => run(e.currentTarget, () => command(resetCommand())));
  $('btn-start').addEventListener('click', (e) =>
    run(e.currentTarget, async () => {
      if (phase === 'free') await command(resetCommand());
      await command({ cmd: 'start', ...operator() });
    }),
  );
  $('btn-stop').addEventListener('click', (e) => run(e.currentTarget, () => command({ cmd: 'stop' })));
  $('btn-save').addEventListener('click', (e) =>
    run(e.currentTarget, async () => {
      const tags = $('tags')
        .value.split(',')
        .map((t) => t.trim())
        .filter(Boolean);
      const r = await command({ cmd: 'save', tags });
      const demo = r && r.demo;
      toast(demo && demo.id !== undefined ? `saved demo #${demo.id} (${demo.steps} steps)` : 'saved', 'info');
      refreshDemosSoon();
    }),
  );
  $('btn-discard').addEventListener('click', (e) => run(e.currentTarget, () => command({ cmd: 'discard' })));
  $('btn-refresh').addEventListener('click', () => refreshDemos());
  updateButtons();
}

// ---------------------------------------------------------------------------------------------
// Status panel (throttled: the stream is 30 Hz, text does not need to be).

let statusTimer = null;
let lastStatusAt = 0;

function setText(id, text, cls) {
  const el = $(id);
  if (el.textContent !== text) el.textContent = text;
  if (cls !== undefined && el.className !== cls) el.className = cls;
}

const num = (v, digits) => (typeof v === 'number' && Number.isFinite(v) ? v.toFixed(digits) : '—');

function renderStatus() {
  statusTimer = null;
  lastStatusAt = performance.now();
  const s = stats.last_state;
  if (!s) return;
  const p = s.progress || {};
  const t = s.stats || {};
  setText('phase-badge', s.phase || '—', `badge ${s.phase || ''}`);
  setText('st-phase', s.phase || '—');
  setText('st-mode', s.mode || '—');
  setText('st-step', `${p.steps ?? '—'}`);
  setText('st-goal', `${p.goal_steps ?? '—'} (run ${p.consecutive_goal_steps ?? '—'})`);
  setText('st-success', s.success ? 'yes' : 'no', s.success ? 'good' : '');
  setText('st-reward', num(s.reward, 3));
  setText('st-dist', `${num(s.obj_target_m, 3)} m`);
  const rate = t.period_p50_ms > 0 ? `${num(1000 / t.period_p50_ms, 1)} Hz (p50 ${num(t.period_p50_ms, 2)} ms)` : '—';
  setText('st-rate', rate);
  setText('st-p99', `${num(t.period_p99_ms, 2)} ms (max ${num(t.period_max_ms, 1)})`);
  setText('st-overruns', `${t.overruns ?? '—'} of ${t.ticks ?? '—'} ticks`, t.overruns > 0 ? 'bad' : '');
  setText('st-latency', `${num(t.latency_p50_ms, 1)} / ${num(t.latency_p99_ms, 1)} ms`);
  const hand = s.hand_tracked ? 'tracked' : 'not tracked';
  const detail = s.hand_status && s.hand_status !== hand ? ` — ${s.hand_status}` : '';
  setText('st-hand', `${hand}${detail}`, s.hand_tracked ? 'good' : 'bad');
  setText('st-source', `${s.source || '—'}${s.source_ended ? ' (ended)' : ''}`);
  setText('st-frames', `${s.frames ?? '—'}`);
  setText('ov-step', `step ${p.steps ?? 0}`);
  setText('ov-dist', `ball–target ${num(s.obj_target_m, 3)} m`);
  setText('ov-hand', s.hand_tracked ? 'hand tracked' : 'no hand', s.hand_tracked ? 'hand-yes' : 'hand-no');
}

function scheduleStatus() {
  if (statusTimer !== null) return;
  const wait = Math.max(0, STATUS_EVERY_MS - (performance.now() - lastStatusAt));
  statusTimer = setTimeout(renderStatus, wait);
}

function onState(s) {
  stats.last_state = s;
  stats.states_received++;
  if (s.phase !== phase) {
    phase = s.phase;
    updateButtons();
  }
  if (view) view.pushState(s);
  scheduleStatus();
}

// ---------------------------------------------------------------------------------------------
// Saved demos.

let demosTimer = null;
let demos = []; // the last list shown, newest first
const selectedDemos = new Set(); // demo ids ticked for training

function refreshDemosSoon() {
  clearTimeout(demosTimer);
  demosTimer = setTimeout(refreshDemos, 150);
}

async function refreshDemos() {
  if (!TOKEN) return;
  let list;
  try {
    list = await api('/api/demos');
  } catch (e) {
    toast(e.message);
    return;
  }
  renderDemos(Array.isArray(list) ? list : []);
}

function el(tag, props = {}, text) {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(props)) {
    if (k === 'testid') e.dataset.testid = v;
    else if (k === 'className') e.className = v;
    else e.setAttribute(k, v);
  }
  if (text !== undefined) e.textContent = text;
  return e;
}

function sizeText(bytes) {
  if (!(bytes >= 0)) return '';
  if (bytes < 1024) return `${bytes} B`;
  if (bytes < 1024 * 1024) return `${(bytes / 1024).toFixed(0)} kB`;
  return `${(bytes / 1024 / 1024).toFixed(1)} MB`;
}

function renderDemos(list) {
  list.sort((a, b) => b.id - a.id);
  const ul = $('demos');
  ul.replaceChildren();
  for (const d of list) {
    const li = el('li', { className: 'demo', testid: 'demo-item', 'data-demo-id': String(d.id) });
    const head = el('div', { className: 'demo-head' });
    const pick = el('label', { className: 'demo-pick' });
    const box = el('input', { type: 'checkbox', testid: 'demo-select' });
    box.setAttribute('aria-label', `use demo #${d.id} for training`);
    box.checked = selectedDemos.has(d.id);
    box.addEventListener('change', () => {
      if (box.checked) selectedDemos.add(d.id);
      else selectedDemos.delete(d.id);
      li.classList.toggle('picked', box.checked);
      updateSelection();
    });
    li.classList.toggle('picked', box.checked);
    pick.appendChild(box);
    pick.appendChild(el('span', { testid: 'demo-title' }, `#${d.id} · ${d.steps} steps`));
    head.appendChild(pick);
    head.appendChild(
      el(
        'span',
        { className: d.success ? 'demo-ok' : 'demo-fail', testid: 'demo-success' },
        d.success ? 'success' : 'no success',
      ),
    );
    li.appendChild(head);
    const when = new Date(d.created_wall_us / 1000);
    const meta = [
      when.toLocaleString(),
      d.operator || 'unknown operator',
      d.mode,
      sizeText(d.bytes),
      d.complete === false ? 'INCOMPLETE' : '',
      (d.tags || []).length ? `tags: ${d.tags.join(', ')}` : '',
    ].filter(Boolean);
    li.appendChild(el('div', { className: 'demo-meta' }, meta.join(' · ')));
    const actions = el('div', { className: 'demo-actions' });
    for (const [format, label] of [
      ['mcap', 'MCAP'],
      ['dapg', 'DAPG'],
    ]) {
      const href = withToken(`/api/demos/${d.id}/file?format=${format}`);
      actions.appendChild(el('a', { href, download: '', testid: `demo-download-${format}` }, label));
    }
    const del = el('button', { type: 'button', testid: 'demo-delete' }, 'Delete');
    del.addEventListener('click', () => deleteDemo(d.id));
    actions.appendChild(del);
    li.appendChild(actions);
    ul.appendChild(li);
  }
  $('demos-empty').hidden = list.length > 0;
  $('demo-count').textContent = list.length ? `(${list.length})` : '';
  demos = list;
  // A deleted demo cannot stay selected.
  const ids = new Set(list.map((d) => d.id));
  for (const id of [...selectedDemos]) if (!ids.has(id)) selectedDemos.delete(id);
  updateSelection();
}

async function deleteDemo(id) {
  if (!window.confirm(`Delete demo #${id}? Its files are removed from the daemon's store.`)) return;
  try {
    await api(`/api/demos/${id}`, { method: 'DELETE' });
    toast(`deleted demo #${id}`, 'info');
  } catch (e) {
    toast(e.message);
  }
  refreshDemos();
}

// ---------------------------------------------------------------------------------------------
// Demo selection and the Train card: `POST /api/jobs` with the ticked demos and the form's
// hyperparameters (a partial TrainConfig: empty fields take the daemon's defaults).

// Form fields: input id → where the value goes in the request and the label errors use. The page
// only checks for whole numbers ≥ 0; the daemon checks ranges (e.g. traj_per_iter ≥ 1) and its
// error names the config field, which the page then marks.
const TRAIN_NUMBERS = [
  { id: 'train-iterations', path: ['iterations'], label: 'RL iterations', min: 0 },
  { id: 'train-bc-epochs', path: ['bc', 'epochs'], label: 'BC epochs', min: 0 },
  { id: 'train-traj', path: ['traj_per_iter'], label: 'Trajectories / iteration', min: 0 },
  { id: 'train-eval-episodes', path: ['eval', 'episodes'], label: 'Eval episodes', min: 0 },
  { id: 'train-seed', path: ['seed'], label: 'Seed', min: 0 },
];
const TRAIN_SELECTS = [
  { id: 'train-algorithm', path: ['algorithm'] },
  { id: 'train-space', path: ['space'] },
];
const TRAIN_STORE_KEY = 'dexrec.train';

function updateSelection() {
  const ids = [...selectedDemos].sort((a, b) => a - b);
  const ok = ids.filter((id) => demos.some((d) => d.id === id && d.success)).length;
  const count = ids.length ? `${ids.length} selected` : 'none selected';
  setText('demo-selected', count);
  const algo = $('train-algorithm').value;
  let text;
  if (ids.length) {
    const list = ids.length <= 8 ? ids.map((id) => `#${id}`).join(', ') : `#${ids[0]} … #${ids[ids.length - 1]}`;
    const failed = ids.length - ok;
    text = `${ids.length} demo${ids.length > 1 ? 's' : ''}: ${list}${failed ? ` (${failed} without success)` : ''}`;
  } else if (algo === 'npg') {
    text = 'NPG trains without demos.';
  } else {
    text = 'Select demos above (tick the boxes).';
  }
  setText('train-selection', text, `muted train-sel${ids.length ? ' has' : ''}`);
}

function markInvalid(input, on) {
  if (on) input.setAttribute('aria-invalid', 'true');
  else input.removeAttribute('aria-invalid');
}

function setPath(obj, path, value) {
  let o = obj;
  for (const k of path.slice(0, -1)) o = o[k] ??= {};
  o[path[path.length - 1]] = value;
}

// The request the form describes; throws an Error naming the field for a value that is not a
// whole number in range (the daemon checks the rest and names its field too).
function trainRequest() {
  const config = {};
  for (const f of TRAIN_SELECTS) setPath(config, f.path, $(f.id).value);
  for (const f of TRAIN_NUMBERS) {
    const input = $(f.id);
    const raw = input.value.trim();
    markInvalid(input, false);
    if (input.validity.badInput || (raw === '' && input.validity.valid === false)) {
      markInvalid(input, true);
      throw Object.assign(new Error(`${f.label}: not a number; type a whole number ≥ ${f.min} or leave it empty`), {
        input,
      });
    }
    if (raw === '') continue;
    const v = Number(raw);
    if (!Number.isSafeInteger(v) || v < f.min) {
      markInvalid(input, true);
      throw Object.assign(new Error(`${f.label}: "${raw}" is not a whole number ≥ ${f.min}`), { input });
    }
    setPath(config, f.path, v);
  }
  const body = { demos: [...selectedDemos].sort((a, b) => a - b), config };
  const name = $('train-name').value.trim();
  if (name) body.name = name;
  if (config.algorithm !== 'npg' && body.demos.length === 0) {
    throw new Error(
      `Train: ${config.algorithm} learns from demonstrations — tick at least one demo in Saved demos ` +
        '(or pick NPG, which needs none)',
    );
  }
  return body;
}

// Marks the form field a daemon error message names (`config \`traj_per_iter\` = 0: ...`,
// `config.bc: ...`, `demos[1]: ...`).
function markFieldOfError(message) {
  for (const f of [...TRAIN_NUMBERS, ...TRAIN_SELECTS]) {
    const dotted = f.path.join('.');
    const named = [`\`${dotted}\``, `config.${dotted}`, `${dotted}:`].some((p) => message.includes(p));
    markInvalid($(f.id), named);
  }
}

function saveTrainForm() {
  const values = {};
  for (const f of [...TRAIN_NUMBERS, ...TRAIN_SELECTS]) values[f.id] = $(f.id).value;
  store(TRAIN_STORE_KEY, JSON.stringify(values));
}

function restoreTrainForm() {
  let values;
  try {
    values = JSON.parse(stored(TRAIN_STORE_KEY, '{}')) || {};
  } catch {
    return;
  }
  for (const f of TRAIN_NUMBERS) if (typeof values[f.id] === 'string') $(f.id).value = values[f.id];
  for (const f of TRAIN_SELECTS) {
    const sel = $(f.id);
    if ([...sel.options].some((o) => o.value === values[f.id])) sel.value = values[f.id];
  }
}

function setupTraining() {
  restoreTrainForm();
  $('btn-select-ok').addEventListener('click', () => {
    for (const d of demos) if (d.success && d.complete !== false) selectedDemos.add(d.id);
    renderDemos(demos.slice());
  });
  $('btn-select-none').addEventListener('click', () => {
    selectedDemos.clear();
    renderDemos(demos.slice());
  });
  const form = $('train-form');
  form.addEventListener('input', (e) => {
    if (e.target instanceof HTMLElement) markInvalid(e.target, false);
    saveTrainForm();
  });
  $('train-algorithm').addEventListener('change', updateSelection);
  form.addEventListener('submit', async (e) => {
    e.preventDefault();
    const btn = $('btn-train');
    if (btn.disabled) return;
    let body;
    try {
      body = trainRequest();
    } catch (err) {
      toast(err.message);
      if (err.input) err.input.focus();
      return;
    }
    btn.disabled = true;
    btn.classList.add('busy');
    try {
      const job = await api('/api/jobs', { method: 'POST', body });
      markFieldOfError('');
      $('train-name').value = '';
      toast(`queued job #${job.id}: ${job.name}`, 'info');
      onJob(job);
    } catch (err) {
      markFieldOfError(err.message);
      toast(err.message);
    } finally {
      btn.disabled = false;
      btn.classList.remove('busy');
    }
  });
  $('btn-refresh-jobs').addEventListener('click', () => refreshJobs());
  updateSelection();
}

// ---------------------------------------------------------------------------------------------
// Training jobs: `GET /api/jobs` (newest first), kept live by the websocket's `job` messages.

const jobs = new Map(); // id → job object
let jobsTimer = null;
let jobsFetching = 0;
let jobsDuringFetch = []; // `job` messages that arrived while a fetch was in flight, in order

const FINAL_STATES = ['done', 'failed', 'cancelled'];

// Running jobs' clocks ("running for …", an expired lease) move without messages too.
const JOB_CLOCK_MS = 5000;
setInterval(() => {
  for (const j of jobs.values()) if (j.state === 'running') updateJobView(j);
}, JOB_CLOCK_MS);

function refreshJobsSoon() {
  clearTimeout(jobsTimer);
  jobsTimer = setTimeout(refreshJobs, 150);
}

async function refreshJobs() {
  if (!TOKEN) return;
  jobsFetching++;
  if (jobsFetching === 1) jobsDuringFetch = [];
  let list;
  try {
    list = await api('/api/jobs');
  } catch (e) {
    jobsFetching--;
    toast(e.message);
    return;
  }
  jobsFetching--;
  jobs.clear();
  for (const j of Array.isArray(list) ? list : []) jobs.set(j.id, j);
  // A message that arrived during the fetch may be newer than the list's snapshot of its job.
  if (jobsFetching === 0) {
    for (const j of jobsDuringFetch) jobs.set(j.id, j);
    jobsDuringFetch = [];
  }
  renderJobs();
}

function onJob(job) {
  if (jobsFetching > 0) jobsDuringFetch.push(job);
  const isNew = !jobs.has(job.id);
  jobs.set(job.id, job);
  if (isNew) {
    renderJobs();
  } else {
    updateJobView(job);
    updateJobCount();
  }
}

// One view per job, kept across updates: a job message changes texts in place and never
// replaces a button under the user's finger.
const jobViews = new Map(); // id → { li, title, badge, meta, progress, fill, figure, error, actions, actionsKey }

function renderJobs() {
  const list = [...jobs.values()].sort((a, b) => b.id - a.id);
  for (const id of [...jobViews.keys()]) if (!jobs.has(id)) jobViews.delete(id);
  const ul = $('jobs');
  list.forEach((j, i) => {
    const v = updateJobView(j);
    if (ul.children[i] !== v.li) ul.insertBefore(v.li, ul.children[i] || null);
  });
  while (ul.children.length > list.length) ul.lastChild.remove();
  updateJobCount();
}

function updateJobCount() {
  const list = [...jobs.values()];
  $('jobs-empty').hidden = list.length > 0;
  const active = list.filter((j) => !FINAL_STATES.includes(j.state)).length;
  $('job-count').textContent = list.length ? `(${list.length}${active ? `, ${active} active` : ''})` : '';
}

const pct = (r) => (typeof r === 'number' && Number.isFinite(r) ? `${Math.round(100 * r)}%` : '—');

function durationText(us) {
  const s = Math.max(0, us / 1e6);
  if (s < 90) return `${Math.round(s)} s`;
  if (s < 5400) return `${Math.round(s / 60)} min`;
  return `${(s / 3600).toFixed(1)} h`;
}

function jobProgressText(j) {
  const p = j.progress || {};
  const iters = p.iterations ?? (j.config && j.config.iterations) ?? 0;
  const parts = [];
  if (j.state === 'queued') {
    const ck = j.checkpoint_iterations;
    parts.push(j.attempts > 0 && ck ? `waiting for a worker (resumes from iteration ${ck})` : 'waiting for a worker');
  } else if (j.state === 'running' && j.lease_expires_wall_us && j.lease_expires_wall_us < Date.now() * 1000) {
    parts.push(`no word from ${j.worker || 'its worker'} since its lease ran out: waiting for another worker`);
  } else if (j.state === 'running') {
    const phaseText = {
      demos: 'checking demos',
      bc: `behaviour cloning, epoch ${p.bc_epoch ?? 0} of ${p.bc_epochs ?? '?'}`,
      rl: `RL iteration ${p.iteration ?? 0} of ${iters}`,
      upload: 'uploading results',
    }[p.phase];
    parts.push(phaseText || 'starting');
  } else if (j.state === 'done') {
    parts.push(iters ? `${iters} iterations` : 'BC only');
  } else {
    parts.push(`${j.state} at iteration ${p.iteration ?? 0} of ${iters}`);
  }
  const bcEval = j.bc && j.bc.eval;
  if (bcEval) parts.push(`BC eval ${pct(bcEval.success_rate)} (${bcEval.successes}/${bcEval.episodes})`);
  else if (j.bc && j.bc.report) parts.push(`BC loss ${num(j.bc.report.loss_after, 3)}`);
  const last = p.last;
  if (last) {
    parts.push(`sampled ${pct(last.sampled_success_rate)}`);
    if (last.eval_success_rate !== null && last.eval_success_rate !== undefined) {
      parts.push(`eval ${pct(last.eval_success_rate)}`);
    }
  }
  return parts.join(' · ');
}

// Fraction of the job done, for the bar: BC epochs first, then RL iterations.
function jobFraction(j) {
  if (j.state === 'done') return 1;
  const p = j.progress || {};
  const iters = p.iterations ?? (j.config && j.config.iterations) ?? 0;
  const bcShare = iters > 0 ? 0.1 : 1;
  const bc = p.bc_epochs > 0 ? Math.min(1, (p.bc_epoch || 0) / p.bc_epochs) : p.phase === 'rl' ? 1 : 0;
  const rl = iters > 0 ? Math.min(1, (p.iteration || 0) / iters) : 0;
  return bcShare * bc + (1 - bcShare) * rl;
}

const SVG_NS = 'http://www.w3.org/2000/svg';

function svg(tag, attrs = {}, text) {
  const e = document.createElementNS(SVG_NS, tag);
  for (const [k, v] of Object.entries(attrs)) {
    if (k === 'testid') e.dataset.testid = v;
    else e.setAttribute(k, String(v));
  }
  if (text !== undefined) e.textContent = text;
  return e;
}

// The success curve: BC eval at x = 0, then per RL iteration (x = iteration + 1) the sampled
// success rate and, where evaluated, the eval success rate; y from 0 to 100 %.
function curveSvg(j) {
  const curve = j.curve || {};
  const points = Array.isArray(curve.points) ? curve.points : [];
  const planned = (j.progress && j.progress.iterations) ?? (j.config && j.config.iterations) ?? 0;
  const iters = Math.max(1, planned, points.length);
  const W = 340;
  const H = 150;
  const L = 36;
  const R = 10;
  const T = 8;
  const B = 24;
  const x = (it) => L + ((W - L - R) * it) / iters;
  const y = (rate) => T + (H - T - B) * (1 - Math.min(1, Math.max(0, rate)));
  const root = svg('svg', {
    viewBox: `0 0 ${W} ${H}`,
    class: 'curve',
    testid: 'job-curve',
    role: 'img',
    'aria-label': `success curve of job #${j.id}`,
  });
  for (const r of [0, 0.5, 1]) {
    root.appendChild(svg('line', { x1: L, x2: W - R, y1: y(r), y2: y(r), class: r === 0 ? 'axis' : 'grid' }));
    root.appendChild(svg('text', { x: L - 5, y: y(r) + 4, 'text-anchor': 'end', class: 'tick' }, `${100 * r}%`));
  }
  root.appendChild(svg('line', { x1: L, x2: L, y1: T, y2: H - B, class: 'axis' }));
  const xTicks = [...new Set([0, Math.round(iters / 2), iters])];
  for (const it of xTicks) {
    root.appendChild(svg('text', { x: x(it), y: H - B + 16, 'text-anchor': 'middle', class: 'tick' }, String(it)));
  }
  const rate = (v) => typeof v === 'number' && Number.isFinite(v);
  const bcRate = curve.bc_eval_success_rate;
  const sampled = points.filter((p) => rate(p.sampled_success_rate));
  const evals = points.filter((p) => rate(p.eval_success_rate));
  const line = (pts, cls, testid) => {
    if (pts.length < 2) return;
    const d = pts.map(([px, py]) => `${px.toFixed(1)},${py.toFixed(1)}`).join(' ');
    root.appendChild(svg('polyline', { points: d, class: cls, testid }));
  };
  const evalLine = evals.map((p) => [x(p.iteration + 1), y(p.eval_success_rate)]);
  if (rate(bcRate)) evalLine.unshift([x(0), y(bcRate)]);
  line(evalLine, 'line-eval', 'curve-line-eval');
  line(
    sampled.map((p) => [x(p.iteration + 1), y(p.sampled_success_rate)]),
    'line-sampled',
    'curve-line-sampled',
  );
  const dot = (px, py, cls, testid, title, r) => {
    const c = svg('circle', { cx: px.toFixed(1), cy: py.toFixed(1), r, class: cls, testid });
    c.appendChild(svg('title', {}, title));
    root.appendChild(c);
  };
  const r = iters > 60 ? 1.6 : 2.8;
  for (const p of sampled) {
    dot(x(p.iteration + 1), y(p.sampled_success_rate), 'pt-sampled', 'curve-sampled',
      `iteration ${p.iteration + 1}: sampled ${pct(p.sampled_success_rate)}`, r);
  }
  for (const p of evals) {
    dot(x(p.iteration + 1), y(p.eval_success_rate), 'pt-eval', 'curve-eval',
      `iteration ${p.iteration + 1}: eval ${pct(p.eval_success_rate)}`, r);
  }
  if (rate(bcRate)) dot(x(0), y(bcRate), 'pt-bc', 'curve-bc', `BC policy: eval ${pct(bcRate)}`, 4);
  if (!points.length && !rate(bcRate)) {
    const why = j.config && j.config.eval && j.config.eval.episodes === 0 ? 'after the first iteration' : 'after BC';
    const at = { x: (L + W - R) / 2, y: (T + H - B) / 2, 'text-anchor': 'middle', class: 'tick' };
    root.appendChild(svg('text', at, `curve appears ${why}`));
  }
  return root;
}

function jobView(id) {
  let v = jobViews.get(id);
  if (v) return v;
  const li = el('li', { className: 'job', testid: 'job-item', 'data-job-id': String(id) });
  const head = el('div', { className: 'job-head' });
  const title = el('span', { className: 'job-title', testid: 'job-title' });
  const badge = el('span', { className: 'jbadge', testid: 'job-state' });
  head.append(title, badge);
  const meta = el('div', { className: 'job-meta', testid: 'job-meta' });
  const prog = el('div', { className: 'job-progress' });
  const progress = el('div', { testid: 'job-progress' });
  const bar = el('div', { className: 'bar' });
  const fill = el('div', { className: 'fill' });
  bar.appendChild(fill);
  prog.append(progress, bar);
  const figure = el('figure', { className: 'job-figure' });
  const legend = el('figcaption', { className: 'legend' });
  legend.append(
    el('span', { className: 'key sampled' }, 'sampled'),
    el('span', { className: 'key eval' }, 'eval'),
    el('span', { className: 'key bc' }, 'BC (x = 0)'),
    el('span', { className: 'axis-name' }, 'success vs RL iteration'),
  );
  figure.appendChild(legend);
  const error = el('div', { className: 'job-error', testid: 'job-error', role: 'note' });
  const actions = el('div', { className: 'job-actions' });
  li.append(head, meta, prog, figure, error, actions);
  v = { li, title, badge, meta, progress, fill, figure, error, actions, actionsKey: null };
  jobViews.set(id, v);
  return v;
}

function setIfChanged(node, text) {
  if (node.textContent !== text) node.textContent = text;
}

// Brings the view of `j` up to date (creating it if needed) and returns it.
function updateJobView(j) {
  const v = jobView(j.id);
  v.li.className = `job ${j.state}`;
  v.li.dataset.jobState = j.state;
  setIfChanged(v.title, `#${j.id} · ${j.name}`);
  setIfChanged(v.badge, j.state);
  v.badge.className = `jbadge ${j.state}`;

  const meta = [new Date(j.created_wall_us / 1000).toLocaleString()];
  const ids = j.demos || [];
  const idList = ids.length <= 6 ? ids.map((i) => `#${i}`).join(', ') : `#${ids[0]} … #${ids[ids.length - 1]}`;
  meta.push(ids.length ? `${ids.length} demo${ids.length > 1 ? 's' : ''} (${idList})` : 'no demos');
  if (j.attempts > 0) meta.push(`attempt ${j.attempts}${j.worker ? ` on ${j.worker}` : ''}`);
  if (j.lost_leases > 0) meta.push(`${j.lost_leases} lost lease${j.lost_leases > 1 ? 's' : ''}`);
  if (j.resumed_from !== null && j.resumed_from !== undefined) meta.push(`resumed from iteration ${j.resumed_from}`);
  if (j.started_wall_us) {
    const end = j.finished_wall_us || Date.now() * 1000;
    meta.push(`${j.finished_wall_us ? 'took' : 'running for'} ${durationText(end - j.started_wall_us)}`);
  }
  setIfChanged(v.meta, meta.join(' · '));
  setIfChanged(v.progress, jobProgressText(j));
  v.fill.style.width = `${(100 * jobFraction(j)).toFixed(1)}%`;

  const old = v.figure.querySelector('svg');
  const curve = curveSvg(j);
  if (old) old.replaceWith(curve);
  else v.figure.prepend(curve);
  // Axes without data only for a running job (the curve is on its way).
  const hasCurve = j.curve && ((j.curve.points || []).length > 0 || typeof j.curve.bc_eval_success_rate === 'number');
  v.figure.hidden = !hasCurve && j.state !== 'running';

  setIfChanged(v.error, j.error || '');
  v.error.hidden = !j.error;

  // Buttons and links change only when the state ends (and with the result files): the Cancel
  // button of a queued job stays the same node when a worker claims it.
  const cancellable = j.state === 'queued' || j.state === 'running';
  const key = cancellable ? 'cancellable' : `${j.state}|${(j.files || []).join(',')}`;
  if (v.actionsKey !== key) {
    v.actionsKey = key;
    v.actions.replaceChildren();
    if (cancellable) {
      const cancel = el('button', { type: 'button', className: 'cancel', testid: 'job-cancel' }, 'Cancel');
      cancel.addEventListener('click', () => cancelJob(jobs.get(j.id) || j));
      v.actions.appendChild(cancel);
    }
    if (j.state === 'done') {
      for (const name of j.files || []) {
        const href = withToken(`/api/jobs/${j.id}/files/${encodeURIComponent(name)}`);
        const props = { href, testid: 'job-file', 'data-file': name };
        if (name.endsWith('.svg')) {
          props.target = '_blank';
          props.rel = 'noopener';
        } else {
          props.download = `job-${j.id}-${name}`;
        }
        v.actions.appendChild(el('a', props, name));
      }
    }
    v.actions.hidden = v.actions.children.length === 0;
  }
  return v;
}

async function cancelJob(j) {
  const what = j.state === 'running' ? 'Its worker stops at its next report; ' : '';
  if (!window.confirm(`Cancel job #${j.id} (${j.name})? ${what}a cancelled job cannot be resumed.`)) return;
  try {
    const job = await api(`/api/jobs/${j.id}/cancel`, { method: 'POST' });
    toast(`cancelled job #${j.id}`, 'info');
    if (job && typeof job.id === 'number') onJob(job);
  } catch (e) {
    toast(e.message);
    refreshJobs();
  }
}

// ---------------------------------------------------------------------------------------------
// The 3D view (view3d.js), loaded on its own: without three.js, WebGL or the scene the page still
// records, shows the status and lists demos, and the view says why it is empty.

let view = null; // set once view3d.js has loaded
stats.view = 'loading'; // 'ready', or why there is no view

function showViewMessage(text) {
  const m = $('view-msg');
  m.hidden = !text;
  if (text) m.textContent = text;
}

async function startView() {
  let mod;
  try {
    mod = await import('./view3d.js');
  } catch (e) {
    stats.view = `three.js did not load: ${e.message}`;
    showViewMessage(
      `3D view unavailable: three.js did not load (${e.message}). Recording, status and demos still work; ` +
        'if this persists, run `make web` on the daemon\'s machine (it installs web/node_modules).',
    );
    return;
  }
  try {
    view = mod.createView({ stats, api, showViewMessage, toast });
    stats.view = 'ready';
  } catch (e) {
    stats.view = `the 3D view failed to start: ${e.message}`;
    showViewMessage(`3D view unavailable: ${e.message}. Recording, status and demos still work.`);
    return;
  }
  if (stats.last_state) view.pushState(stats.last_state);
  if (TOKEN) view.loadScene();
}

setupControls();
setupTraining();
setConnected(false);
$('banner').hidden = true; // no banner before the first attempt has had a chance
$('conn').textContent = 'connecting';
if (!TOKEN) {
  const msg = 'no token in this URL: open the address `dexrec serve` printed (…/?token=…)';
  showViewMessage(msg);
  toast(msg);
} else {
  refreshDemos();
  refreshJobs();
  connect();
}
startView();

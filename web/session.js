// dexrec control page, the Session card (`session-panel`): one protocol of the paper run from the
// page. Starts a session (`btn-session-new`: the protocol from `select-session-protocol` and the
// form's numbers, `POST /api/sessions`), then tells the demonstrator what to do next in plain words
// (`session-next`, per stage and episode phase), the progress (`session-progress`), the running
// job's progress, time left (estimated from its measured iteration time) and live success curve
// (jobcurve.js), π0's queue of ranked failures with Watch π0 here (`btn-session-watch`: π0's
// rollout from the armed entry in the review bar, through the `onWatch(path)` callback app.js
// gives setupSession()), π0's and the final policy's success on the session's evaluation states
// (`session-pi0-success`, `session-final-success`), the policy download, the error, Retry and
// Cancel. Kept live by the websocket's `session` and `job` messages (app.js passes them to
// onSession() and onSessionJob()). Owns the session shown, its jobs and the store's `session`
// summary, which makes the controls' Reset arm the session's next state while it asks for demos.
// `GET /api/sessions`, `/api/sessions/{id}`, `/api/sessions/{id}/queue/{rank}/rollout`,
// `/api/jobs/{id}`.

import { TOKEN, api, withToken } from './api.js';
import { curveSvg } from './jobcurve.js';
import {
  FINAL_JOB_STATES,
  ENDED_SESSION_STAGES,
  JOB_KIND,
  JOB_PHASE,
  JOB_STATE,
  MODE,
  PHASE,
  RECORDING_SESSION_STAGES,
  SESSION_PROTOCOL,
  SESSION_STAGE,
} from './protocol.js';
import { getState, setState } from './store.js';
import { $, el, markInvalid, pct, setIfChanged, setPath, setText, toast } from './ui.js';

// The form: input id → where the value goes in the request, its label, its least value. Session
// numbers carry the paper's values; empty training fields are left to the daemon (hand_dapg's).
const SESSION_NUMBERS = [
  { id: 'session-originals', path: ['originals'], label: 'Originals', min: 1 },
  { id: 'session-extras', path: ['extras'], label: 'Extras', min: 1 },
  { id: 'session-eval-states', path: ['eval_states'], label: 'Evaluation states', min: 1 },
  { id: 'session-seed', path: ['seed'], label: 'Seed', min: 0 },
  { id: 'session-iterations', path: ['train', 'iterations'], label: 'RL iterations', min: 0 },
  { id: 'session-traj', path: ['train', 'traj_per_iter'], label: 'Trajectories / iteration', min: 1 },
  { id: 'session-bc-epochs', path: ['train', 'bc', 'epochs'], label: 'BC epochs', min: 0 },
  { id: 'session-eval-episodes', path: ['train', 'eval', 'episodes'], label: 'Eval episodes', min: 0 },
];

// What each stage is called on the badge.
const STAGE_NAME = {
  [SESSION_STAGE.ORIGINALS]: 'originals',
  [SESSION_STAGE.TRAINING_PI0]: 'training π0',
  [SESSION_STAGE.RANKING]: 'ranking',
  [SESSION_STAGE.EXTRAS]: 'extras',
  [SESSION_STAGE.TRAINING_FINAL]: 'training final',
  [SESSION_STAGE.DONE]: 'done',
  [SESSION_STAGE.FAILED]: 'failed',
  [SESSION_STAGE.CANCELLED]: 'cancelled',
};

// What the card says with no session running.
const IDLE_TEXT = "Run the paper's loop here: originals, π0, its failures as extras, the final policy.";

// The clock of "about N min left" moves without messages too.
const CLOCK_MS = 5000;

let session = null; // the session shown: the running one, else the newest
const jobs = new Map(); // id → job object, the shown session's jobs
const asked = new Set(); // job ids fetched (or being fetched)
let refreshTimer = null;
let busy = false; // a request of this card is in flight
let onWatch = () => {};

export function refreshSessionSoon() {
  clearTimeout(refreshTimer);
  refreshTimer = setTimeout(refreshSession, 150);
}

// The running session (or the newest) from the daemon, then its jobs.
export async function refreshSession() {
  if (!TOKEN) return;
  let list;
  try {
    list = await api('/api/sessions');
  } catch (e) {
    toast(e.message);
    return;
  }
  const all = Array.isArray(list) ? list : [];
  const running = all.find((s) => !ENDED_SESSION_STAGES.includes(s.stage));
  const newest = all.reduce((a, s) => (a === null || s.id > a.id ? s : a), null);
  show(running || newest || null);
}

// A session as the daemon sent it (a websocket `session` message, the reply to a POST): shown if
// it is the one shown, or newer.
export function onSession(s) {
  if (!s || typeof s.id !== 'number') return;
  if (session && s.id < session.id) return;
  show(s);
}

// A job as the daemon sent it: redrawn if it is one of the session's.
export function onSessionJob(job) {
  if (!session || !sessionJobIds(session).includes(job.id)) return;
  jobs.set(job.id, job);
  render();
}

// `job` messages were dropped (`jobs_changed`: this page fell behind): fetch the session's jobs
// again.
export function onSessionJobsChanged() {
  if (!session) return;
  for (const id of sessionJobIds(session)) fetchJob(id, true);
}

function sessionJobIds(s) {
  const j = s.jobs || {};
  return [j.pi0, j.ranking, j.final, j.final_eval].filter((id) => typeof id === 'number');
}

function show(s) {
  if (!s || !session || s.id !== session.id) {
    jobs.clear();
    asked.clear();
  }
  session = s;
  for (const id of s ? sessionJobIds(s) : []) {
    if (!asked.has(id)) fetchJob(id);
  }
  render();
}

// Fetches job `id` (`again`: replacing the one held, which a newer `job` message may since have
// replaced too — a fetch answered is at least as new as the messages before it).
async function fetchJob(id, again = false) {
  asked.add(id);
  try {
    const job = await api(`/api/jobs/${id}`);
    if (job && typeof job.id === 'number' && (again || !jobs.has(job.id))) jobs.set(job.id, job);
  } catch (e) {
    asked.delete(id);
    toast(e.message);
    return;
  }
  render();
}

// The job running the current stage, if any: π0's, the ranking, the final training and then the
// final policy's evaluation (a ranking job of its own).
function stageJob(s) {
  const j = s.jobs || {};
  let id = {
    [SESSION_STAGE.TRAINING_PI0]: j.pi0,
    [SESSION_STAGE.RANKING]: j.ranking,
    [SESSION_STAGE.TRAINING_FINAL]: j.final,
  }[s.stage];
  const finalJob = typeof j.final === 'number' ? jobs.get(j.final) : null;
  if (s.stage === SESSION_STAGE.TRAINING_FINAL && typeof j.final_eval === 'number' && finalJob && finalJob.state === JOB_STATE.DONE) {
    id = j.final_eval;
  }
  return typeof id === 'number' ? jobs.get(id) || null : null;
}

// Whether `job` is a ranking job (rolls a policy out on the evaluation states; no curve).
const isRanking = (job) => !!job && job.kind === JOB_KIND.RANK;

// Seconds one RL iteration took, as the worker measured the newest one (its record's timings);
// null before the first.
export function iterationSeconds(job) {
  const last = job && job.progress && job.progress.last;
  if (!last) return null;
  const parts = ['time_sampling_s', 'time_advantages_s', 'time_npg_s', 'time_vf_s', 'time_eval_s'];
  const s = parts.reduce((sum, k) => sum + (typeof last[k] === 'number' ? last[k] : 0), 0);
  return s > 0 ? s : null;
}

// A job's units of work done and in all: a training job's RL iterations, a ranking job's
// episodes (one per evaluation state).
function workOf(job) {
  const p = job.progress || {};
  if (isRanking(job)) return { done: p.episodes_done || 0, total: p.episodes ?? 0 };
  return { done: p.iteration || 0, total: p.iterations ?? (job.config && job.config.iterations) ?? 0 };
}

// Seconds of `job` left: a training job's RL iterations to go at its measured iteration time
// (the newest record's timings), a ranking job's episodes to go at the rate it has run them
// since it was claimed. Null while there is nothing to measure yet.
export function secondsLeft(job, nowUs = Date.now() * 1000) {
  const { done, total } = workOf(job);
  if (!isRanking(job)) {
    const perIteration = iterationSeconds(job);
    return perIteration === null ? null : Math.max(0, total - done) * perIteration;
  }
  if (!job.started_wall_us || done <= 0 || total <= 0) return null;
  const elapsedS = Math.max(0, (nowUs - job.started_wall_us) / 1e6);
  return (elapsedS / done) * Math.max(0, total - done);
}

// "about 12 min left", "less than a minute left".
export function timeLeftWords(seconds) {
  if (seconds < 60) return 'less than a minute left';
  if (seconds < 5400) return `about ${Math.ceil(seconds / 60)} min left`;
  return `about ${(seconds / 3600).toFixed(1)} h left`;
}

// "iteration 3 of 100 at 7.1 s each: about 12 min left" — what the running job tells of its time.
function jobTimeText(job) {
  if (!job) return 'starting its job…';
  if (job.state === JOB_STATE.QUEUED) return 'waiting for a worker';
  if (job.state !== JOB_STATE.RUNNING) return job.state;
  const p = job.progress || {};
  const { done, total } = workOf(job);
  if (isRanking(job)) {
    const left = secondsLeft(job);
    const what = `${done} of ${total || '?'} evaluation states rolled out`;
    return left === null ? what : `${what}: ${timeLeftWords(left)}`;
  }
  if (p.phase === JOB_PHASE.BC || (p.phase !== JOB_PHASE.RL && !p.iteration)) {
    const bc = p.phase === JOB_PHASE.BC ? `behaviour cloning, epoch ${p.bc_epoch ?? 0} of ${p.bc_epochs ?? '?'}` : 'starting';
    return `${bc}: the time left is known after the first iteration`;
  }
  const left = secondsLeft(job);
  const per = iterationSeconds(job);
  const at = per !== null ? ` at ${per < 10 ? per.toFixed(1) : Math.round(per)} s each` : '';
  const what = `iteration ${done} of ${total}${at}`;
  return left === null ? what : `${what}: ${timeLeftWords(left)}`;
}

function jobFraction(job) {
  if (!job) return 0;
  if (job.state === JOB_STATE.DONE) return 1;
  const { done, total } = workOf(job);
  return total > 0 ? Math.min(1, done / total) : 0;
}

// "original 3 of 10" / "extra 2 of 20": the state a reset arms now (the session's `next`), or
// null when there is nothing to record.
function nextLabel(s) {
  return s.next && typeof s.next.label === 'string' ? s.next.label : null;
}

// The queue entry the next extra answers (a corrective session's `next.rank`), or null.
function nextEntry(s) {
  if (!s.next || typeof s.next.rank !== 'number') return null;
  return (s.queue || []).find((q) => q.rank === s.next.rank) || null;
}

// Whether π0 succeeded at queue entry `q` (the queue is filled up with successes when π0 failed
// on fewer states than extras are asked for).
const entrySucceeded = (q) => q.pi0_succeeded === true;

// What the demonstrator does next, in plain words.
function nextText(s) {
  const phase = getState().last_state ? getState().last_state.phase : null;
  const label = nextLabel(s);
  const job = stageJob(s);
  switch (s.stage) {
    case SESSION_STAGE.ORIGINALS:
    case SESSION_STAGE.EXTRAS: {
      const entry = nextEntry(s);
      if (label === null) return 'Nothing to record now: waiting for the session';
      if (phase === PHASE.RECORDING) return `Recording ${label}: do the task, then press Stop`;
      if (phase === PHASE.STOPPED) return `Save ${label} (or Discard to do it again)`;
      if (phase === PHASE.ARMED && sessionArmed(s)) {
        if (!entry) return `Press Start: ${label}`;
        return entrySucceeded(entry)
          ? `π0 only just succeeded here: record a demo — press Start (${label})`
          : `π0 failed here: record a correction — press Start (${label})`;
      }
      const where = entry ? (entrySucceeded(entry) ? ' (π0 only just succeeded there)' : ' (π0 failed there)') : '';
      return `Press Reset, then Start: ${label}${where}`;
    }
    case SESSION_STAGE.TRAINING_PI0:
      return job && job.state === JOB_STATE.RUNNING && secondsLeft(job) !== null
        ? `π0 is training — ${timeLeftWords(secondsLeft(job))}`
        : 'π0 is training — nothing to record; the corrections come next';
    case SESSION_STAGE.RANKING:
      return job && job.state === JOB_STATE.RUNNING && secondsLeft(job) !== null
        ? `Finding π0's failures — ${timeLeftWords(secondsLeft(job))}`
        : "Finding π0's failures on the evaluation states";
    case SESSION_STAGE.TRAINING_FINAL: {
      const doing = isRanking(job) ? 'The final policy is being evaluated' : 'The final policy is training';
      return job && job.state === JOB_STATE.RUNNING && secondsLeft(job) !== null
        ? `${doing} — ${timeLeftWords(secondsLeft(job))}`
        : `${doing} on the originals and extras`;
    }
    case SESSION_STAGE.DONE:
      return `Done: π0 ${pct(s.pi0_success)}, final ${pct(s.final_success)} — download the policy`;
    case SESSION_STAGE.FAILED:
      return `Stopped at a failure: ${s.error || 'see the job'} — press Retry`;
    case SESSION_STAGE.CANCELLED:
      return 'Cancelled — start a new session below';
    default:
      return s.stage;
  }
}

// Whether the armed state is the session's (armed by a session reset).
function sessionArmed(s) {
  const st = getState().last_state;
  if (!st || st.phase !== PHASE.ARMED) return false;
  if (st.mode === MODE.SESSION) return true;
  const want = s.next && s.next.init; // armed by a reset in another mode at the same state
  if (!want || !st.init) return false;
  const same = (a, b) => Array.isArray(a) && Array.isArray(b) && a.length === b.length && a.every((v, k) => Math.abs(v - b[k]) < 1e-9);
  return same(st.init.obj_pos, want.obj_pos) && same(st.init.target_pos, want.target_pos);
}

function progressText(s) {
  const o = s.originals || {};
  const x = s.extras || {};
  const where = s.protocol === SESSION_PROTOCOL.CORRECTIVE ? "at π0's failures" : 'at random states';
  return `originals ${o.done ?? 0} of ${o.of ?? '?'} · extras ${x.done ?? 0} of ${x.of ?? '?'} (${where})`;
}

function renderJob(s) {
  const box = $('session-job');
  const job = stageJob(s) || (s.stage === SESSION_STAGE.DONE && s.jobs ? jobs.get(s.jobs.final) : null);
  const training = [SESSION_STAGE.TRAINING_PI0, SESSION_STAGE.RANKING, SESSION_STAGE.TRAINING_FINAL].includes(s.stage);
  box.hidden = !(training || (job && s.stage === SESSION_STAGE.DONE));
  if (box.hidden) return;
  const name = isRanking(job)
    ? s.stage === SESSION_STAGE.RANKING ? "π0's ranking" : 'final evaluation'
    : s.stage === SESSION_STAGE.TRAINING_PI0 ? 'π0' : 'final';
  setIfChanged($('session-job-text'), `${job ? `job #${job.id} (${name})` : name}: ${job && job.state === JOB_STATE.DONE ? 'done' : jobTimeText(job)}`);
  $('session-job-fill').style.width = `${(100 * jobFraction(job)).toFixed(1)}%`;
  $('session-job').className = `session-job ${job ? job.state : ''}`;
  const figure = $('session-job-figure');
  const old = figure.querySelector('svg');
  const showCurve = !!job && !isRanking(job);
  figure.hidden = !showCurve;
  if (!showCurve) return;
  const curve = curveSvg(job);
  curve.dataset.testid = 'session-curve';
  if (old) old.replaceWith(curve);
  else figure.prepend(curve);
}

function renderQueue(s) {
  const box = $('session-queue');
  const queue = Array.isArray(s.queue) ? s.queue : [];
  box.hidden = s.protocol !== SESSION_PROTOCOL.CORRECTIVE || queue.length === 0;
  $('session-queue-next').hidden = box.hidden;
  updateWatch(s);
  if (box.hidden) return;
  const answered = queue.filter((q) => q.answered_by !== null && q.answered_by !== undefined).length;
  const fails = queue.filter((q) => !entrySucceeded(q)).length;
  setText('session-queue-summary', `π0's queue: ${answered} of ${queue.length} answered`);
  const next = nextEntry(s);
  const nextLine = $('session-queue-next');
  nextLine.hidden = !next;
  if (next) setIfChanged(nextLine, `next: ${entryText(next)}`);
  const note = $('session-queue-note');
  const filled = s.queue_filled_with_successes === true;
  note.hidden = !filled;
  if (filled) {
    const of = s.request && s.request.eval_states ? ` of ${s.request.eval_states}` : '';
    setIfChanged(note, `π0 failed on only ${fails}${of} evaluation states: the queue is filled up with its lowest-return successes`);
  }
  const ol = $('session-queue-list');
  const items = queue.map((q) => {
    const answered = q.answered_by !== null && q.answered_by !== undefined;
    const who = answered ? `answered by demo #${q.answered_by}` : q === next ? 'next' : 'to do';
    const cls = `sq${q === next ? ' next' : ''}${answered ? ' answered' : ''}${entrySucceeded(q) ? ' ok' : ''}`;
    return el('li', { className: cls, testid: 'session-queue-item', 'data-rank': String(q.rank) }, `${entryText(q)} · ${who}`);
  });
  const same =
    ol.children.length === items.length &&
    items.every((li, i) => ol.children[i].textContent === li.textContent && ol.children[i].className === li.className);
  if (!same) ol.replaceChildren(...items);
}

// "rank 3: π0 failed, return −11.0".
function entryText(q) {
  const ret = typeof q.pi0_return === 'number' ? q.pi0_return.toFixed(1).replace('-', '−') : '—';
  return `rank ${q.rank}: π0 ${entrySucceeded(q) ? 'succeeded' : 'failed'}, return ${ret}`;
}

function render() {
  const s = session;
  const stage = s ? s.stage : null;
  const active = !!s && !ENDED_SESSION_STAGES.includes(stage); // holds the station
  setText('session-title', s ? `Session #${s.id} · ${s.protocol}` : 'Session');
  setText('session-stage', s ? STAGE_NAME[stage] || stage : 'none', `sbadge ${stage || ''}`);
  $('session-stage').dataset.stage = stage || '';
  setText('session-next', s ? nextText(s) : IDLE_TEXT, `session-next${s ? '' : ' idle'}`);
  setText('session-progress', s ? progressText(s) : '');
  $('session-results').hidden = !s;
  setText('session-pi0-success', s ? pct(s.pi0_success) : '—');
  setText('session-final-success', s ? pct(s.final_success) : '—');
  const finalId = s && s.jobs ? s.jobs.final : null;
  const finalJob = typeof finalId === 'number' ? jobs.get(finalId) : null;
  const canDownload = stage === SESSION_STAGE.DONE && typeof finalId === 'number' && (!finalJob || finalJob.state === JOB_STATE.DONE);
  $('session-download-row').hidden = !canDownload;
  if (canDownload) {
    const a = $('session-download');
    const href = withToken(`/api/jobs/${finalId}/files/policy.json`);
    if (a.getAttribute('href') !== href) a.setAttribute('href', href);
    a.setAttribute('download', `session-${s.id}-policy.json`);
  }
  const err = $('session-error');
  const failedJob = s ? sessionJobIds(s).map((id) => jobs.get(id)).find((j) => j && j.state === JOB_STATE.FAILED) : null;
  const errText = (s && s.error) || (failedJob && failedJob.error ? `job #${failedJob.id}: ${failedJob.error}` : '');
  setIfChanged(err, errText);
  err.hidden = !errText || !active;
  if (s) renderJob(s);
  else $('session-job').hidden = true;
  if (s) renderQueue(s);
  else $('session-queue').hidden = $('session-queue-next').hidden = true;
  $('session-actions').hidden = !active;
  const retry = $('btn-session-retry');
  retry.hidden = stage !== SESSION_STAGE.FAILED;
  retry.disabled = busy;
  $('btn-session-cancel').disabled = busy;
  $('session-form').hidden = active;
  $('btn-session-new').disabled = busy || !getState().connected;
  const arms = active && RECORDING_SESSION_STAGES.includes(stage) && nextLabel(s) !== null;
  const summary = s ? { id: s.id, stage, protocol: s.protocol, arms, next: arms ? nextLabel(s) : null } : null;
  const prev = getState().session;
  if (JSON.stringify(prev) !== JSON.stringify(summary)) setState({ session: summary });
}

// "Watch π0 here": enabled while a corrective extra's state is armed (π0's rollout from it plays
// in the review bar before the demonstrator corrects it).
function updateWatch(s) {
  const entry = s ? nextEntry(s) : null;
  $('session-watch-row').hidden = !entry;
  const { connected, review } = getState();
  const can = !!entry && connected && !review.open && sessionArmed(s);
  const btn = $('btn-session-watch');
  if (btn.disabled === can) btn.disabled = !can;
}

// A new state (or connection change): the phase may change what the demonstrator does next.
export function onSessionState() {
  if (session) updateWatch(session);
  if (session && RECORDING_SESSION_STAGES.includes(session.stage)) {
    setIfChanged($('session-next'), nextText(session));
  }
  const can = !busy && getState().connected;
  if ($('btn-session-new').disabled === can) $('btn-session-new').disabled = !can;
}

// The request the form describes; throws an Error naming the field for a value that is not a
// whole number ≥ its least value (the daemon checks the rest and names its field).
function sessionRequest() {
  const body = { protocol: $('session-protocol').value, train: {} };
  for (const f of SESSION_NUMBERS) {
    const input = $(f.id);
    const raw = input.value.trim();
    markInvalid(input, false);
    if (raw === '' && f.path[0] === 'train') continue;
    const v = Number(raw);
    if (raw === '' || input.validity.badInput || !Number.isSafeInteger(v) || v < f.min) {
      markInvalid(input, true);
      throw Object.assign(new Error(`${f.label}: "${raw}" is not a whole number ≥ ${f.min}`), { input });
    }
    setPath(body, f.path, v);
  }
  return body;
}

// Marks the field a 422 names: the daemon's error opens with it ("extras: 30 is more than …",
// "train.bc.epochs: …").
function markNamed(message) {
  const text = message.replace(/^POST \/api\/sessions: /, '');
  const field = text.split(': ')[0];
  for (const f of SESSION_NUMBERS) {
    if (f.path.join('.') === field) markInvalid($(f.id), true);
  }
}

async function run(action) {
  if (busy) return;
  busy = true;
  render();
  try {
    await action();
  } catch (e) {
    toast(e.message);
  } finally {
    busy = false;
    render();
  }
}

async function newSession(ev) {
  ev.preventDefault();
  let body;
  try {
    body = sessionRequest();
  } catch (e) {
    toast(e.message);
    if (e.input) e.input.focus();
    return;
  }
  await run(async () => {
    try {
      const s = await api('/api/sessions', { method: 'POST', body });
      $('session-form').querySelector('details').open = false;
      toast(`session #${s.id} started${nextLabel(s) ? `: ${nextLabel(s)} first` : ''}`, 'info');
      show(s);
    } catch (e) {
      if (e.status === 422) markNamed(e.message);
      if (e.status === 409) refreshSession();
      throw e;
    }
  });
}

async function cancelSession() {
  const s = session;
  if (!s) return;
  if (!window.confirm(`Cancel session #${s.id}? Its demos stay; its running job is cancelled.`)) return;
  await run(async () => {
    const r = await api(`/api/sessions/${s.id}/cancel`, { method: 'POST' });
    toast(`cancelled session #${s.id}`, 'info');
    if (r && typeof r.id === 'number') show(r);
    else refreshSession();
  });
}

async function retrySession() {
  const s = session;
  if (!s) return;
  await run(async () => {
    const r = await api(`/api/sessions/${s.id}/retry`, { method: 'POST' });
    toast(`session #${s.id}: re-queued`, 'info');
    asked.clear();
    if (r && typeof r.id === 'number') show(r);
    else refreshSession();
  });
}

// Wires the form and the buttons, and the clock of the time left. `onWatch(path)` opens π0's
// rollout at the armed queue entry (a playback) in the review bar.
export function setupSession(opts) {
  ({ onWatch } = opts);
  $('btn-session-watch').addEventListener('click', () => {
    const entry = session ? nextEntry(session) : null;
    if (entry) onWatch(`/api/sessions/${session.id}/queue/${entry.rank}/rollout`);
  });
  $('session-form').addEventListener('submit', newSession);
  $('btn-session-cancel').addEventListener('click', cancelSession);
  $('btn-session-retry').addEventListener('click', retrySession);
  setInterval(() => {
    const job = session ? stageJob(session) : null;
    if (job && !FINAL_JOB_STATES.includes(job.state)) render();
  }, CLOCK_MS);
  render();
}

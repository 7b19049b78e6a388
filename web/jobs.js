// dexrec control page, the training jobs card: `GET /api/jobs` (newest first), kept live by the
// websocket's `job` messages (app.js passes them to onJob()). Owns the jobs shown and one view per
// job, updated in place: state, meta, progress text and bar, the success curve (jobcurve.js),
// the error, Cancel (queued and running jobs) and the result files' links (done jobs). A ranking
// job (kind `rank`) shows its rollouts' progress and its success figures instead of a curve.

import { TOKEN, api, withToken } from './api.js';
import { curveSvg } from './jobcurve.js';
import { FINAL_JOB_STATES, JOB_KIND, JOB_PHASE, JOB_STATE } from './protocol.js';
import { $, el, num, pct, setIfChanged, toast } from './ui.js';

const jobs = new Map(); // id → job object
let jobsTimer = null;
let jobsFetching = 0;
let jobsDuringFetch = []; // `job` messages that arrived while a fetch was in flight, in order

// Running jobs' clocks ("running for …", an expired lease) move without messages too.
const JOB_CLOCK_MS = 5000;

export function refreshJobsSoon() {
  clearTimeout(jobsTimer);
  jobsTimer = setTimeout(refreshJobs, 150);
}

export async function refreshJobs() {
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

// A job as the daemon sent it (a websocket `job` message, the reply to a POST): shown at once.
export function onJob(job) {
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
  const active = list.filter((j) => !FINAL_JOB_STATES.includes(j.state)).length;
  $('job-count').textContent = list.length ? `(${list.length}${active ? `, ${active} active` : ''})` : '';
}

function durationText(us) {
  const s = Math.max(0, us / 1e6);
  if (s < 90) return `${Math.round(s)} s`;
  if (s < 5400) return `${Math.round(s / 60)} min`;
  return `${(s / 3600).toFixed(1)} h`;
}

// A ranking job: how far its rollouts are, or its figures once done.
function rankProgressText(j) {
  const p = j.progress || {};
  const r = j.rank || {};
  const of = p.episodes ?? (r.eval && r.eval.count) ?? '?';
  const what = `job #${r.policy_job ?? '?'}'s policy on ${of} evaluation states`;
  if (j.state === JOB_STATE.QUEUED) return `${what}: waiting for a worker`;
  if (j.state === JOB_STATE.RUNNING) return `${what}: ${p.episodes_done ?? 0} of ${of} rolled out`;
  if (j.state === JOB_STATE.DONE && j.ranking) {
    return `${what}: ${j.ranking.successes} of ${j.ranking.episodes} succeeded (${pct(j.ranking.success_rate)})`;
  }
  return `${what}: ${j.state} after ${p.episodes_done ?? 0} of ${of}`;
}

function jobProgressText(j) {
  if (j.kind === JOB_KIND.RANK) return rankProgressText(j);
  const p = j.progress || {};
  const iters = p.iterations ?? (j.config && j.config.iterations) ?? 0;
  const parts = [];
  if (j.state === JOB_STATE.QUEUED) {
    const ck = j.checkpoint_iterations;
    parts.push(j.attempts > 0 && ck ? `waiting for a worker (resumes from iteration ${ck})` : 'waiting for a worker');
  } else if (j.state === JOB_STATE.RUNNING && j.lease_expires_wall_us && j.lease_expires_wall_us < Date.now() * 1000) {
    parts.push(`no word from ${j.worker || 'its worker'} since its lease ran out: waiting for another worker`);
  } else if (j.state === JOB_STATE.RUNNING) {
    const phaseText = {
      [JOB_PHASE.DEMOS]: 'checking demos',
      [JOB_PHASE.BC]: `behaviour cloning, epoch ${p.bc_epoch ?? 0} of ${p.bc_epochs ?? '?'}`,
      [JOB_PHASE.RL]: `RL iteration ${p.iteration ?? 0} of ${iters}`,
      [JOB_PHASE.UPLOAD]: 'uploading results',
    }[p.phase];
    parts.push(phaseText || 'starting');
  } else if (j.state === JOB_STATE.DONE) {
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
  if (j.state === JOB_STATE.DONE) return 1;
  const p = j.progress || {};
  if (j.kind === JOB_KIND.RANK) return p.episodes > 0 ? Math.min(1, (p.episodes_done || 0) / p.episodes) : 0;
  const iters = p.iterations ?? (j.config && j.config.iterations) ?? 0;
  const bcShare = iters > 0 ? 0.1 : 1;
  const bc = p.bc_epochs > 0 ? Math.min(1, (p.bc_epoch || 0) / p.bc_epochs) : p.phase === JOB_PHASE.RL ? 1 : 0;
  const rl = iters > 0 ? Math.min(1, (p.iteration || 0) / iters) : 0;
  return bcShare * bc + (1 - bcShare) * rl;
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
  if (j.kind === JOB_KIND.RANK) meta.push('ranking');
  else meta.push(ids.length ? `${ids.length} demo${ids.length > 1 ? 's' : ''} (${idList})` : 'no demos');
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
  v.figure.hidden = j.kind === JOB_KIND.RANK || (!hasCurve && j.state !== JOB_STATE.RUNNING);

  setIfChanged(v.error, j.error || '');
  v.error.hidden = !j.error;

  // Buttons and links change only when the state ends (and with the result files): the Cancel
  // button of a queued job stays the same node when a worker claims it.
  const cancellable = j.state === JOB_STATE.QUEUED || j.state === JOB_STATE.RUNNING;
  const key = cancellable ? 'cancellable' : `${j.state}|${(j.files || []).join(',')}`;
  if (v.actionsKey !== key) {
    v.actionsKey = key;
    v.actions.replaceChildren();
    if (cancellable) {
      const cancel = el('button', { type: 'button', className: 'cancel', testid: 'job-cancel' }, 'Cancel');
      cancel.addEventListener('click', () => cancelJob(jobs.get(j.id) || j));
      v.actions.appendChild(cancel);
    }
    if (j.state === JOB_STATE.DONE) {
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
  const what = j.state === JOB_STATE.RUNNING ? 'Its worker stops at its next report; ' : '';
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

// Starts the running jobs' clock and wires the card's Refresh button.
export function setupJobs() {
  setInterval(() => {
    for (const j of jobs.values()) if (j.state === JOB_STATE.RUNNING) updateJobView(j);
  }, JOB_CLOCK_MS);
  $('btn-refresh-jobs').addEventListener('click', () => refreshJobs());
}

// dexrec control page, the Train card: `POST /api/jobs` with the demos ticked in the saved demos
// card (the store's `demos`, which demos.js sets) and the form's hyperparameters (a partial
// TrainConfig: empty fields take the daemon's defaults). Owns the form (remembered in local
// storage), its checks, the marks on the field a refusal names, and the summary of the selection
// (`train-selection`, redrawn by updateTrainSelection(): app.js calls it when `demos` changes).

import { api } from './api.js';
import { ALGORITHM } from './protocol.js';
import { getState } from './store.js';
import { $, markInvalid, setPath, setText, store, stored, toast } from './ui.js';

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

// Shows which demos a job would train on (call it whenever the selection or the list changes).
export function updateTrainSelection() {
  const { list: demos, selected: ids } = getState().demos;
  const ok = ids.filter((id) => demos.some((d) => d.id === id && d.success)).length;
  const algo = $('train-algorithm').value;
  let text;
  if (ids.length) {
    const list = ids.length <= 8 ? ids.map((id) => `#${id}`).join(', ') : `#${ids[0]} … #${ids[ids.length - 1]}`;
    const failed = ids.length - ok;
    text = `${ids.length} demo${ids.length > 1 ? 's' : ''}: ${list}${failed ? ` (${failed} without success)` : ''}`;
  } else if (algo === ALGORITHM.NPG) {
    text = 'NPG trains without demos.';
  } else {
    text = 'Select demos above (tick the boxes).';
  }
  setText('train-selection', text, `muted train-sel${ids.length ? ' has' : ''}`);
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
  const body = { demos: [...getState().demos.selected], config };
  const name = $('train-name').value.trim();
  if (name) body.name = name;
  if (config.algorithm !== ALGORITHM.NPG && body.demos.length === 0) {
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

// `onJobQueued(job)` gets the job the daemon queued (the jobs list shows it).
export function setupTraining({ onJobQueued }) {
  restoreTrainForm();
  const form = $('train-form');
  form.addEventListener('input', (e) => {
    if (e.target instanceof HTMLElement) markInvalid(e.target, false);
    saveTrainForm();
  });
  $('train-algorithm').addEventListener('change', updateTrainSelection);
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
      onJobQueued(job);
    } catch (err) {
      markFieldOfError(err.message);
      toast(err.message);
    } finally {
      btn.disabled = false;
      btn.classList.remove('busy');
    }
  });
  updateTrainSelection();
}

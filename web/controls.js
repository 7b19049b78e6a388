// dexrec control page, the episode controls card: Reset / Start / Stop / Save / Discard (enabled
// by the episode phase and the connection; one command at a time; all off while a review is
// open), the task mode and the operator (both remembered in local storage), the tags Save sends,
// and Calibrate (`btn-calibrate`: a second of the neutral hand; `calibration-status` says when
// the calibration in use was taken). Owns the current episode `phase` (app.js hands it each
// state's phase through setPhase()) and re-arms a saved demo's state (rerecordDemo()).

import { api } from './api.js';

import { command } from './connection.js';
import { stats } from './stats.js';
import { $, setText, store, stored, toast } from './ui.js';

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
let reviewOpen = false;

export function updateButtons() {
  const allowed = (stats.connected && phase && !reviewOpen && ENABLED[phase]) || [];
  for (const name of BUTTONS) {
    const btn = $(`btn-${name}`);
    const on = !busy && allowed.includes(name);
    if (btn.disabled === on) btn.disabled = !on;
  }
  $('mode').disabled = busy || reviewOpen || phase === 'recording';
  const cal = !busy && !reviewOpen && stats.connected && (phase === 'free' || phase === 'armed');
  if ($('btn-calibrate').disabled === cal) $('btn-calibrate').disabled = !cal;
}

// A review opened (the controls go off: nothing is recorded while watching) or closed.
export function setReviewing(open) {
  reviewOpen = open;
  updateButtons();
}

// The phase allows arming a saved demo's initial state again.
export function canRearm() {
  return !busy && !reviewOpen && stats.connected && (phase === 'free' || phase === 'armed');
}

// Arms demo `id`'s initial state again; Start then records it (tagged rerecord:<id>).
export function rerecordDemo(id, button) {
  run(button, async () => {
    await command({ cmd: 'reset', mode: 'explicit', demo: id });
    toast(`armed demo #${id}'s initial state: press Start to record it again`, 'info');
  });
}

function showCalibration(r) {
  let text = 'not calibrated (defaults)';
  if (r && r.source && r.source !== 'default') {
    const when = new Date(r.taken_wall_us / 1000);
    const how = r.source === 'measured' ? `${r.frames} frames` : 'posted';
    text = `calibrated ${when.toLocaleTimeString()} (${how})`;
  }
  setText('calibration-status', text);
  stats.calibration = r || null;
}

// Shows the calibration in use (on load and after a reconnect).
export async function refreshCalibration() {
  try {
    showCalibration(await api('/api/calibration'));
  } catch (e) {
    toast(e.message);
  }
}

// The episode phase of the latest state.
export function setPhase(p) {
  if (p !== phase) {
    phase = p;
    updateButtons();
  }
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

// `onSaved()` runs after a successful Save (the demo list refreshes).
export function setupControls({ onSaved }) {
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
      onSaved();
    }),
  );
  $('btn-discard').addEventListener('click', (e) => run(e.currentTarget, () => command({ cmd: 'discard' })));
  $('btn-calibrate').addEventListener('click', (e) =>
    run(e.currentTarget, async () => {
      setText('calibration-status', 'hold your right hand flat and still over the sensor…');
      try {
        const r = await command({ cmd: 'calibrate' });
        showCalibration(r.calibration);
        toast('calibrated: the neutral hand is the Adroit at rest', 'info');
      } catch (err) {
        refreshCalibration();
        throw err;
      }
    }),
  );
  updateButtons();
}

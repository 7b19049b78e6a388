// dexrec control page, the episode controls card: Reset / Start / Stop / Save / Discard (enabled
// by the episode phase and the connection; one command at a time), the task mode and the operator
// (both remembered in local storage) and the tags Save sends. Owns the current episode `phase`
// (app.js hands it each state's phase through setPhase()).

import { command } from './connection.js';
import { stats } from './stats.js';
import { $, store, stored, toast } from './ui.js';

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

export function updateButtons() {
  const allowed = (stats.connected && phase && ENABLED[phase]) || [];
  for (const name of BUTTONS) {
    const btn = $(`btn-${name}`);
    const on = !busy && allowed.includes(name);
    if (btn.disabled === on) btn.disabled = !on;
  }
  $('mode').disabled = busy || phase === 'recording';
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
  updateButtons();
}

// dexrec control page, the saved demos card: `GET /api/demos` (newest first), per demo Review
// (watch it again), Re-record (arm its initial state), Exclude/Include (the `excluded` tag keeps
// it out of training), Tags, its downloads and Delete; the selection of demos to train on (a
// checkbox per demo, Select successful, Clear, the selected count; excluded demos cannot be
// ticked). Owns the last list shown and the selection; the Train card reads them (listedDemos(),
// selectedDemoIds()) and hears of every change through the `onSelectionChange` callback given to
// setupDemos(); Review and Re-record go through the `onReview(id)` and `onRerecord(id, button)`
// callbacks.

import { TOKEN, api, withToken } from './api.js';
import { $, el, setText, toast } from './ui.js';

let demosTimer = null;
let demos = []; // the last list shown, newest first
const selectedDemos = new Set(); // demo ids ticked for training
let onSelectionChange = () => {};
let onReview = () => {};
let onRerecord = () => {};
const EXCLUDED = 'excluded';

// The demos last shown, newest first (do not modify).
export function listedDemos() {
  return demos;
}

// The ticked demos' ids, in id order.
export function selectedDemoIds() {
  return [...selectedDemos].sort((a, b) => a - b);
}

export function refreshDemosSoon() {
  clearTimeout(demosTimer);
  demosTimer = setTimeout(refreshDemos, 150);
}

export async function refreshDemos() {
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
    const excluded = (d.tags || []).includes(EXCLUDED);
    if (excluded) selectedDemos.delete(d.id);
    li.classList.toggle('excluded', excluded);
    const box = el('input', { type: 'checkbox', testid: 'demo-select' });
    box.setAttribute('aria-label', `use demo #${d.id} for training`);
    box.checked = selectedDemos.has(d.id);
    box.disabled = excluded;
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
        excluded ? 'excluded' : d.success ? 'success' : 'no success',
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
    const watch = el('div', { className: 'demo-actions' });
    const rev = el('button', { type: 'button', className: 'act', testid: 'demo-review' }, 'Review');
    rev.addEventListener('click', () => onReview(d.id));
    const again = el('button', { type: 'button', className: 'act', testid: 'demo-rerecord' }, 'Re-record');
    again.addEventListener('click', (e) => onRerecord(d.id, e.currentTarget));
    const ex = el('button', { type: 'button', className: 'act', testid: 'demo-exclude' }, excluded ? 'Include' : 'Exclude');
    ex.setAttribute('aria-pressed', String(excluded));
    ex.addEventListener('click', () => setTags(d, excluded ? d.tags.filter((t) => t !== EXCLUDED) : [...(d.tags || []), EXCLUDED]));
    watch.append(rev, again, ex);
    li.appendChild(watch);
    const actions = el('div', { className: 'demo-actions' });
    for (const [format, label] of [
      ['mcap', 'MCAP'],
      ['dapg', 'DAPG'],
    ]) {
      const href = withToken(`/api/demos/${d.id}/file?format=${format}`);
      actions.appendChild(el('a', { href, download: '', testid: `demo-download-${format}` }, label));
    }
    const tags = el('button', { type: 'button', className: 'act', testid: 'demo-tags' }, 'Tags');
    tags.addEventListener('click', () => editTags(d));
    actions.appendChild(tags);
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

function updateSelectedCount() {
  setText('demo-selected', selectedDemos.size ? `${selectedDemos.size} selected` : 'none selected');
}

function updateSelection() {
  updateSelectedCount();
  onSelectionChange();
}

async function setTags(d, tags) {
  try {
    await api(`/api/demos/${d.id}`, { method: 'PATCH', body: { tags } });
  } catch (e) {
    toast(e.message);
  }
  refreshDemos();
}

function editTags(d) {
  const text = window.prompt(`Tags of demo #${d.id}, comma-separated ("${EXCLUDED}" keeps it out of training):`, (d.tags || []).join(', '));
  if (text === null) return;
  setTags(
    d,
    text
      .split(',')
      .map((t) => t.trim())
      .filter(Boolean),
  );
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

// `onSelectionChange()` runs after every change of the selection or of the list; `onReview(id)`
// and `onRerecord(id, button)` when a demo's Review or Re-record is tapped.
export function setupDemos(opts) {
  ({ onSelectionChange, onReview, onRerecord } = opts);
  $('btn-select-ok').addEventListener('click', () => {
    for (const d of demos) if (d.success && d.complete !== false && !(d.tags || []).includes(EXCLUDED)) selectedDemos.add(d.id);
    renderDemos(demos.slice());
  });
  $('btn-select-none').addEventListener('click', () => {
    selectedDemos.clear();
    renderDemos(demos.slice());
  });
  $('btn-refresh').addEventListener('click', () => refreshDemos());
  updateSelectedCount();
}

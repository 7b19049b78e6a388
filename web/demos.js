// dexrec control page, the saved demos card: `GET /api/demos` (newest first), per demo Review
// (watch it again), Re-record (arm its initial state), Exclude/Include (the `excluded` tag keeps
// it out of training), Tags, its downloads and Delete; the selection of demos to train on (a
// checkbox per demo, Select successful, Clear, the selected count; excluded demos cannot be
// ticked). Owns the store's `demos`: {list, selected}, the last list shown (newest first) and the
// ticked ids (in id order), which the Train card reads (app.js tells it of every change). Review
// and Re-record go through the `onReview(id)` and `onRerecord(id, button)` callbacks app.js gives
// setupDemos().

import { TOKEN, api, withToken } from './api.js';
import { TAG } from './protocol.js';
import { getState, setState } from './store.js';
import { $, el, setText, toast } from './ui.js';

let demosTimer = null;
let onReview = () => {};
let onRerecord = () => {};

const isExcluded = (d) => (d.tags || []).includes(TAG.EXCLUDED);

// The ticked ids, as a set to change and hand back to setDemos().
const selection = () => new Set(getState().demos.selected);

// Publishes `list` (newest first) and the ticked ids among it (a deleted demo cannot stay
// selected), then redraws the count.
function setDemos(list, selected) {
  const ids = new Set(list.map((d) => d.id));
  const kept = [...selected].filter((id) => ids.has(id)).sort((a, b) => a - b);
  setState({ demos: { list, selected: kept } });
  updateSelectedCount();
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

// Draws `list` (sorted here, newest first) with the demos in `picked` (a set of ids) ticked, and
// publishes both.
function renderDemos(list, picked = selection()) {
  list.sort((a, b) => b.id - a.id);
  const ul = $('demos');
  ul.replaceChildren();
  for (const d of list) {
    const li = el('li', { className: 'demo', testid: 'demo-item', 'data-demo-id': String(d.id) });
    const head = el('div', { className: 'demo-head' });
    const pick = el('label', { className: 'demo-pick' });
    const excluded = isExcluded(d);
    if (excluded) picked.delete(d.id);
    li.classList.toggle('excluded', excluded); // style.css greys it
    const box = el('input', { type: 'checkbox', testid: 'demo-select' });
    box.setAttribute('aria-label', `use demo #${d.id} for training`);
    box.checked = picked.has(d.id);
    box.disabled = excluded;
    box.addEventListener('change', () => {
      const sel = selection();
      if (box.checked) sel.add(d.id);
      else sel.delete(d.id);
      li.classList.toggle('picked', box.checked);
      setDemos(getState().demos.list, sel);
    });
    li.classList.toggle('picked', box.checked);
    pick.appendChild(box);
    pick.appendChild(el('span', { testid: 'demo-title' }, `#${d.id} · ${d.steps} steps`));
    head.appendChild(pick);
    head.appendChild(
      el(
        'span',
        { className: d.success ? 'demo-ok' : 'demo-fail', testid: 'demo-success' },
        excluded ? TAG.EXCLUDED : d.success ? 'success' : 'no success',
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
    ex.addEventListener('click', () =>
      setTags(d, excluded ? d.tags.filter((t) => t !== TAG.EXCLUDED) : [...(d.tags || []), TAG.EXCLUDED]),
    );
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
  setDemos(list, picked);
}

function updateSelectedCount() {
  const n = getState().demos.selected.length;
  setText('demo-selected', n ? `${n} selected` : 'none selected');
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
  const text = window.prompt(`Tags of demo #${d.id}, comma-separated ("${TAG.EXCLUDED}" keeps it out of training):`, (d.tags || []).join(', '));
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

// `onReview(id)` and `onRerecord(id, button)` run when a demo's Review or Re-record is tapped.
export function setupDemos(opts) {
  ({ onReview, onRerecord } = opts);
  $('btn-select-ok').addEventListener('click', () => {
    const { list } = getState().demos;
    const sel = selection();
    for (const d of list) if (d.success && d.complete !== false && !isExcluded(d)) sel.add(d.id);
    renderDemos(list.slice(), sel);
  });
  $('btn-select-none').addEventListener('click', () => {
    renderDemos(getState().demos.list.slice(), new Set());
  });
  $('btn-refresh').addEventListener('click', () => refreshDemos());
  updateSelectedCount();
}

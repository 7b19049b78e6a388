// dexrec control page, small DOM helpers shared by the panels: element lookup and creation, text
// updates that leave unchanged nodes alone, number formats, toasts, remembered values (local
// storage). Owns the toast stack (#toasts); no other state.

export const $ = (id) => document.getElementById(id);

// A message at the bottom of the page: `error` (data-testid toast-error, stays 8 s, role alert)
// or `info` (toast-info, 3.5 s). A click removes it; at most 4 are shown.
export function toast(message, kind = 'error') {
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

export function stored(key, fallback) {
  try {
    return localStorage.getItem(key) ?? fallback;
  } catch {
    return fallback;
  }
}

export function store(key, value) {
  try {
    localStorage.setItem(key, value);
  } catch {
    // Private mode or storage disabled: the value just is not remembered.
  }
}

// Sets the text (and the class, when given) of the element with `id`, touching only what changed.
export function setText(id, text, cls) {
  const el = $(id);
  if (el.textContent !== text) el.textContent = text;
  if (cls !== undefined && el.className !== cls) el.className = cls;
}

export function setIfChanged(node, text) {
  if (node.textContent !== text) node.textContent = text;
}

// A new element: `testid` becomes data-testid, `className` the class, any other prop an attribute.
export function el(tag, props = {}, text) {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(props)) {
    if (k === 'testid') e.dataset.testid = v;
    else if (k === 'className') e.className = v;
    else e.setAttribute(k, v);
  }
  if (text !== undefined) e.textContent = text;
  return e;
}

export const num = (v, digits) => (typeof v === 'number' && Number.isFinite(v) ? v.toFixed(digits) : '—');

export const pct = (r) => (typeof r === 'number' && Number.isFinite(r) ? `${Math.round(100 * r)}%` : '—');

// Marks a form field as refused (or clears the mark): the style and screen readers show it.
export function markInvalid(input, on) {
  if (on) input.setAttribute('aria-invalid', 'true');
  else input.removeAttribute('aria-invalid');
}

// Sets `obj[path[0]][path[1]]… = value`, making the objects on the way (a form field's place in a
// nested request body).
export function setPath(obj, path, value) {
  let o = obj;
  for (const k of path.slice(0, -1)) o = o[k] ??= {};
  o[path[path.length - 1]] = value;
}

// dexrec control page, a training job's success curve as inline SVG (viewBox 340×150, plot box
// x 36–330, y 8–126 for 100 %–0 %; docs/protocol.md, "Page hooks"): the BC eval point at x = 0, then
// per RL iteration the sampled and (where evaluated) the eval success rate. Pure: job in, <svg> out.

import { pct } from './ui.js';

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
export function curveSvg(j) {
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

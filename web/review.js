// dexrec control page, watching an episode again in the 3D view: a saved demo
// (`GET /api/demos/{id}/playback`) or π0's rollout at a corrective-queue entry
// (`GET /api/queue/{id}/rollout`), both in the playback form (docs/protocol.md). Owns the review bar
// over the view (`review-panel`: `review-title`, `review-play`, `review-scrub`, `review-step`,
// `review-close`) and the store's `review`. It draws through the 3D view's functions app.js gives
// setupReview(). While a review is open the live view is paused and the episode controls are
// disabled (app.js follows `review.open`); the daemon keeps its state, so Start works as before
// once the review is closed.

import { api } from './api.js';
import { setState } from './store.js';
import { $, setText, toast } from './ui.js';

let playback = null; // the playback shown, or null
let index = 0;
let playing = false;
let clockStart = 0; // performance.now() at which step `index` began, while playing
// The 3D view (viewloader.js), from setupReview(): a playback frame, back to live, the drawn ball.
let view = { showFrame() {}, endPlayback() {}, renderedBall: () => null };

function publish() {
  if (!playback) {
    setState({ review: { open: false } });
    return;
  }
  const s = playback.steps[index];
  setState({
    review: {
      open: true,
      kind: playback.kind,
      title: playback.title,
      index,
      steps: playback.steps.length,
      step: s.step,
      goal_steps: s.goal_steps,
      obj_pos: s.obj_pos,
      ball: view.renderedBall(),
      playing,
    },
  });
}

function show(i) {
  index = Math.max(0, Math.min(playback.steps.length - 1, i));
  const s = playback.steps[index];
  const last = playback.steps[playback.steps.length - 1];
  view.showFrame(s, playback.init);
  const scrub = $('review-scrub');
  if (Number(scrub.value) !== index) scrub.value = String(index);
  setText('review-step', `step ${s.step} / ${last.step} · goal ${s.goal_steps}`);
  publish();
}

function setPlaying(on) {
  playing = on && !!playback;
  const btn = $('review-play');
  btn.textContent = playing ? 'Pause' : 'Play';
  btn.setAttribute('aria-pressed', String(playing));
  if (playing) {
    if (index >= playback.steps.length - 1) show(0);
    clockStart = performance.now() - 1000 * playback.steps[index].t_s;
    requestAnimationFrame(tick);
  }
  publish();
}

// Plays at the recorded pace: the step whose time has come.
function tick(now) {
  if (!playing || !playback) return;
  const t = (now - clockStart) / 1000;
  const steps = playback.steps;
  let i = index;
  while (i + 1 < steps.length && steps[i + 1].t_s <= t) i++;
  if (i !== index) show(i);
  else publish(); // the rendered ball follows a frame later
  if (index >= steps.length - 1) {
    setPlaying(false);
    return;
  }
  requestAnimationFrame(tick);
}

// Opens `p` (a playback) in the review bar, playing from its first step.
export function openPlayback(p) {
  if (!p || !Array.isArray(p.steps) || p.steps.length === 0) {
    toast('nothing to play: the episode has no steps');
    return;
  }
  playback = p;
  setText('review-title', p.title || p.kind);
  const scrub = $('review-scrub');
  scrub.max = String(p.steps.length - 1);
  scrub.value = '0';
  $('review').hidden = false;
  $('overlay').hidden = true; // the live figures do not describe what is shown
  // On a phone the list is below the view: bring the view up to watch.
  $('view').scrollIntoView({ block: 'start', behavior: 'smooth' });
  show(0);
  setPlaying(true);
}

// Fetches and opens a playback from `path`.
export async function review(path) {
  try {
    openPlayback(await api(path));
  } catch (e) {
    toast(e.message);
  }
}

export function closeReview() {
  if (!playback) return;
  playing = false;
  playback = null;
  $('review').hidden = true;
  $('overlay').hidden = false;
  view.endPlayback();
  publish();
}

// `view` is the 3D view's {showFrame(frame, init), endPlayback(), renderedBall()}.
export function setupReview(opts) {
  ({ view } = opts);
  $('review-play').addEventListener('click', () => setPlaying(!playing));
  $('review-close').addEventListener('click', closeReview);
  $('review-scrub').addEventListener('input', (e) => {
    if (!playback) return;
    show(Number(e.currentTarget.value));
    if (playing) clockStart = performance.now() - 1000 * playback.steps[index].t_s;
  });
  // The rendered ball lags the shown step by a frame: keep the hook current while paused.
  setInterval(() => {
    if (playback && !playing) publish();
  }, 250);
}

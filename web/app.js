// dexrec control page, the entry point: episode controls, live status and 3D view, saved demos,
// training jobs (start one from selected demos; watch its live success curve). It only wires the
// modules below; each owns one panel or concern (see its header):
//
//   ui.js          DOM helpers, toasts, local storage
//   stats.js       window.dexrecStats / window.dexrecReady (the browser tests' hooks)
//   api.js         REST under /api/ (Authorization: Bearer <token>), the token, withToken()
//   connection.js  the websocket /ws?token=<token> (protocol v1, PROTOCOL.md), commands, reconnect
//   controls.js    episode controls card
//   status.js      status card and view overlay
//   demos.js       saved demos card and the demo selection
//   training.js    Train card
//   jobs.js        training jobs card (jobcurve.js: a job's success curve)
//   latency.js     the daemon's clock (ping) and motion-to-photon (stats.motion_to_photon_ms)
//   review.js      the review bar: a saved demo or π0's rollout played in the 3D view
//   queue.js       corrective queue card (entries left, the armed entry, Watch π0)
//   viewloader.js  loads the 3D view (view3d.js) with a dynamic import(): the page works without it
//
// The token comes from this page's URL (/?token=T). Hooks for browser tests: data-testid
// attributes, window.dexrecReady (scene meshes loaded and the first state rendered) and
// window.dexrecStats (its `view`: 'loading', 'ready', or why the 3D view is missing).
// Modules import helpers only (ui, stats, api, connection; training reads the selection from
// demos); panels that must react to one another are connected here, by callbacks.

import { TOKEN } from './api.js';
import { command, connect, initConnection } from './connection.js';
import { refreshCalibration, rerecordDemo, setPhase, setReviewing, setupControls, updateButtons } from './controls.js';
import { refreshDemos, refreshDemosSoon, setupDemos } from './demos.js';
import { onJob, refreshJobs, refreshJobsSoon, setupJobs } from './jobs.js';
import { syncClock } from './latency.js';
import { onQueueState, refreshQueue, refreshQueueSoon, setupQueue } from './queue.js';
import { review, setupReview } from './review.js';
import { stats } from './stats.js';
import { scheduleStatus } from './status.js';
import { setupTraining, updateTrainSelection } from './training.js';
import { toast } from './ui.js';
import { pushViewState, retryScene, showViewMessage, startView } from './viewloader.js';

// Every state message: the statistics, the controls' phase, the 3D view, the status card.
function onState(s) {
  stats.last_state = s;
  stats.states_received++;
  setPhase(s.phase);
  pushViewState(s);
  scheduleStatus();
  onQueueState(s);
}

setupJobs();
setupControls({ onSaved: refreshDemosSoon });
setupDemos({
  onSelectionChange: updateTrainSelection,
  onReview(id) {
    // Nothing is recorded while reviewing: finish the episode first.
    if (stats.last_state && stats.last_state.phase === 'recording') toast('stop recording before reviewing a demo');
    else review(`/api/demos/${id}/playback`);
  },
  onRerecord: rerecordDemo,
});
setupReview({ onChange: setReviewing });
setupQueue();
setupTraining({ onJobQueued: onJob });
initConnection({
  onConnectedChange: updateButtons,
  onOpen() {
    // Demos may have changed while we were away; the scene may have failed to load.
    refreshDemos();
    refreshJobs();
    refreshQueue();
    refreshCalibration();
    retryScene();
    syncClock(command);
  },
  onState,
  onDemosChanged() {
    // A save may have answered a queue entry.
    refreshDemosSoon();
    refreshQueueSoon();
  },
  onJob,
  onJobsChanged: refreshJobsSoon,
});
if (!TOKEN) {
  const msg = 'no token in this URL: open the address `dexrec serve` printed (…/?token=…)';
  showViewMessage(msg);
  toast(msg);
} else {
  refreshDemos();
  refreshJobs();
  connect();
}
startView();

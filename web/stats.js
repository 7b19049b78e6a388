// dexrec control page, the page's statistics and the browser tests' hooks (PROTOCOL.md, "Page
// hooks for browser tests"), the only globals the page sets:
// - window.dexrecStats is `stats`: `connected` (connection.js), `last_state` and
//   `states_received` (app.js, for every state message), `view` ('loading', 'ready', or why there
//   is no 3D view: viewloader.js), `frames_rendered`, `scene_loaded`, `geoms`, `meshes`
//   (view3d.js), `motion_to_photon_ms` {p50, p99, n} and `clock` {offset_ms, rtt_ms}
//   (latency.js);
// - window.dexrecReady becomes true (in view3d.js) once the scene meshes are loaded and the first
//   state has been rendered.

window.dexrecReady = false;

export const stats = {
  frames_rendered: 0,
  last_state: null,
  states_received: 0,
  connected: false,
  scene_loaded: false,
  geoms: 0,
  meshes: 0,
  view: 'loading',
};
window.dexrecStats = stats;

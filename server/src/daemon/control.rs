//! Episode control commands, shared by the websocket and `POST /api/control`: resolve a
//! [`ControlCommand`]'s initial state (sampling happens here, on the request side, never on the
//! loop), forward it to the loop, and return what it did ([`execute`]). Both transports parse
//! with [`protocol::Request::parse`] and call [`execute`]; they differ only in how they send the
//! outcome back.
//!
//! While a session runs ([`super::session`]), a reset in mode `session` arms its next state,
//! `start` is refused from any other, and `save` tags the demo `session:<id>` and `original` or
//! `extra`; reset, start, save and discard hold the session's command lock, so the state a
//! session reset armed is the armed episode's.

use capture::rt::LoopCommand;
use protocol::{CommandResult, ControlCommand, GivenInit, Operator, ResetMode};
use sim::InitState;

use super::response::ControlError;
use super::state::AppState;

/// Runs a command; Ok carries the result the protocol's `reply` sends.
pub async fn execute(state: &AppState, cmd: ControlCommand) -> Result<CommandResult, ControlError> {
    let reply = match cmd {
        ControlCommand::Ping {} => return Ok(CommandResult::Pong { pong: true, host_us: state.clock.now_us() }),
        ControlCommand::Reset { mode: ResetMode::Session, init, demo } => {
            if init.is_some() || demo.is_some() {
                return Err(ControlError::Reset(
                    "mode `session` arms the session's next state: give neither `init` nor `demo`".into(),
                ));
            }
            let _commands = state.sessions.commands.lock().await;
            let sessions = state.sessions.clone();
            let armed = tokio::task::spawn_blocking(move || sessions.next_to_arm())
                .await
                .map_err(|e| ControlError::Internal(format!("the session lookup failed: {e}")))?
                .map_err(ControlError::Reset)?;
            let init = armed.next.init.clone();
            let result = state
                .rt
                .ask(|reply| LoopCommand::Reset {
                    init: init.into(),
                    mode: ResetMode::Session,
                    queue_entry: None,
                    rerecord_of: None,
                    reply,
                })
                .await?;
            state.sessions.set_armed(Some(armed));
            result
        }
        ControlCommand::Reset { mode, init, demo } => {
            let _commands = state.sessions.commands.lock().await;
            let (init, queue_entry, rerecord_of) = match (mode, init, demo) {
                (ResetMode::Explicit, None, Some(id)) => (demo_init(state, id).await?, None, Some(id)),
                (_, _, Some(_)) => {
                    return Err(ControlError::Reset(
                        "`demo` goes with mode `explicit` and no `init`: {\"cmd\": \"reset\", \"mode\": \"explicit\", \"demo\": ID}"
                            .into(),
                    ));
                }
                (mode, init, None) => {
                    let (init, queue_entry) = resolve_init(state, mode, init).await?;
                    (init, queue_entry, None)
                }
            };
            let result = state
                .rt
                .ask(|reply| LoopCommand::Reset { init: init.into(), mode, queue_entry, rerecord_of, reply })
                .await?;
            state.sessions.set_armed(None);
            result
        }
        ControlCommand::Start { operator } => {
            let operator = operator.map_or_else(|| state.operator.clone(), Operator::into_string);
            let _commands = state.sessions.commands.lock().await;
            let sessions = state.sessions.clone();
            tokio::task::spawn_blocking(move || sessions.check_start())
                .await
                .map_err(|e| ControlError::Internal(format!("the session lookup failed: {e}")))?
                .map_err(ControlError::Reset)?;
            state.rt.ask(|reply| LoopCommand::Start { operator, reply }).await?
        }
        ControlCommand::Stop {} => state.rt.ask(|reply| LoopCommand::Stop { reply }).await?,
        // The recorder announces the new demo on `demos_changed` once it is stored.
        ControlCommand::Save { tags } => {
            let _commands = state.sessions.commands.lock().await;
            let mut tags = tags.into_vec();
            if let Some(armed) = state.sessions.armed() {
                tags.extend(armed.tags());
            }
            let result = state.rt.ask(|reply| LoopCommand::Save { tags, reply }).await?;
            state.sessions.set_armed(None);
            result
        }
        ControlCommand::Discard {} => {
            let _commands = state.sessions.commands.lock().await;
            let result = state.rt.ask(|reply| LoopCommand::Discard { reply }).await?;
            state.sessions.set_armed(None);
            result
        }
        ControlCommand::Calibrate { frames } => {
            let calibration = super::calibration_api::measure(state, frames).await?;
            return Ok(CommandResult::Calibrated { calibration });
        }
    };
    Ok(reply)
}

/// The initial state of saved demo `id` (all of it: ball, target, joints and velocities).
async fn demo_init(state: &AppState, id: i64) -> Result<InitState, ControlError> {
    let demos = state.demos.clone();
    let rec = tokio::task::spawn_blocking(move || demos.get(id))
        .await
        .map_err(|e| ControlError::Internal(format!("the demo lookup failed: {e}")))?
        .map_err(|e| ControlError::Internal(e.to_string()))?
        .ok_or_else(|| ControlError::Reset(format!("there is no demo {id} to record again")))?;
    rec.init_state.validate().map_err(|e| ControlError::Reset(format!("demo {id}'s initial state: {e}")))?;
    Ok(rec.init_state)
}

async fn resolve_init(
    state: &AppState,
    mode: ResetMode,
    init: Option<GivenInit>,
) -> Result<(InitState, Option<i64>), ControlError> {
    if let Some(space) = mode.space() {
        let mut rng = state.rng.lock().unwrap_or_else(|p| p.into_inner());
        return Ok((space.sample(&mut rng), None));
    }
    if mode == ResetMode::Session {
        return Err(ControlError::Reset("mode `session` is resolved by the session".into()));
    }
    if mode == ResetMode::Explicit {
        let init = init.ok_or_else(|| {
            ControlError::Reset("mode `explicit` needs an `init` object with obj_pos and target_pos".into())
        })?;
        // Checked as the command was parsed (`GivenInit`).
        return Ok((init.into_state(), None));
    }
    let store = state.store.clone();
    let next = tokio::task::spawn_blocking(move || store.queue_next())
        .await
        .map_err(|e| ControlError::Internal(format!("the corrective-queue lookup failed: {e}")))?
        .map_err(|e| ControlError::Internal(e.to_string()))?;
    let entry = next.ok_or_else(|| {
        ControlError::Reset("the corrective queue is empty: post failures to /api/queue (or serve --queue FILE)".into())
    })?;
    Ok((entry.init_state, Some(entry.id)))
}

//! Episode control commands, shared by the websocket and `POST /api/control`: resolve a
//! [`ControlCommand`]'s initial state (sampling happens here, on the request side, never on the
//! loop), forward it to the loop, and return what it did ([`execute`]). Both transports parse
//! with [`protocol::Request::parse`] and call [`execute`]; they differ only in how they send the
//! outcome back.

use capture::rt::LoopCommand;
use protocol::{CommandResult, ControlCommand, GivenInit, Operator, ResetMode};
use sim::InitState;

use super::response::ControlError;
use super::state::AppState;

/// Runs a command; Ok carries the result the protocol's `reply` sends.
pub async fn execute(state: &AppState, cmd: ControlCommand) -> Result<CommandResult, ControlError> {
    let reply = match cmd {
        ControlCommand::Ping {} => return Ok(CommandResult::Pong { pong: true, host_us: state.clock.now_us() }),
        ControlCommand::Reset { mode, init, demo } => {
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
            state
                .rt
                .ask(|reply| LoopCommand::Reset { init: init.into(), mode, queue_entry, rerecord_of, reply })
                .await?
        }
        ControlCommand::Start { operator } => {
            let operator = operator.map_or_else(|| state.operator.clone(), Operator::into_string);
            state.rt.ask(|reply| LoopCommand::Start { operator, reply }).await?
        }
        ControlCommand::Stop {} => state.rt.ask(|reply| LoopCommand::Stop { reply }).await?,
        // The recorder announces the new demo on `demos_changed` once it is stored.
        ControlCommand::Save { tags } => {
            state.rt.ask(|reply| LoopCommand::Save { tags: tags.into_vec(), reply }).await?
        }
        ControlCommand::Discard {} => state.rt.ask(|reply| LoopCommand::Discard { reply }).await?,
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

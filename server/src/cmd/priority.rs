//! `--nice` carried out: the threads' nice value and, where it touches nothing but this command,
//! its session's autogroup ([`jobs::priority`]), with a log line saying what was done or how to
//! finish it by hand.

use jobs::priority::{Autogroup, lower_own_autogroup, lower_thread_priority};

use crate::cli::priority::NiceArgs;

/// Lowers the calling thread (and so every thread it starts afterwards) and the session's group
/// to `--nice`; `command` names the subcommand in the logs (`"train"`). Call it before any
/// worker thread is started. Nothing happens at `--nice 0`.
pub fn lower_process(args: NiceArgs, command: &str) {
    let Some(nice) = args.lowered() else { return };
    match lower_thread_priority(nice) {
        Ok(()) => tracing::debug!(nice, "dexrec {command}'s threads run at nice {nice}"),
        Err(e) => tracing::warn!("could not lower dexrec {command}'s CPU priority to nice {nice}: {e}"),
    }
    lower_session(args, command);
}

/// Lowers the session's group to `--nice` when this process leads its session. Under the
/// kernel's autogroup scheduling a thread's nice ranks it only within its session, so without
/// this a nice-19 command started in one terminal still takes a full share from a daemon started
/// in another; in a shared session (a shell leads it) the group is left alone, since lowering it
/// would slow the shell and everything started from it, and the log says how to do it by hand.
pub fn lower_session(args: NiceArgs, command: &str) {
    let Some(nice) = args.lowered() else { return };
    match lower_own_autogroup(nice) {
        Ok(Autogroup::Off) => {}
        Ok(Autogroup::Lowered) => tracing::info!(nice, "dexrec {command}'s session runs at autogroup nice {nice}"),
        Ok(Autogroup::Shared) => tracing::warn!(
            "--nice {nice} ranks dexrec {command} only within this terminal's session: the kernel's autogroup \
             scheduling shares the CPU evenly between sessions first, so a daemon started in another one is \
             not preferred. Start it in a session of its own (`setsid dexrec {command} ...`, or as a service), or \
             lower this session with `echo {nice} > /proc/$$/autogroup` in its shell"
        ),
        Err(e) => tracing::warn!("could not lower dexrec {command}'s session to autogroup nice {nice}: {e}"),
    }
}

//! `--nice`, the one flag of every command that trains for a long time (`worker`, `train`,
//! `experiment paper`).

use clap::Args;

/// How much a long command yields the CPU to a capture daemon on the same machine.
#[derive(Debug, Clone, Copy, Args)]
pub struct NiceArgs {
    /// Lower this command's CPU priority to this nice value (Linux; 0 = unchanged, 19 = lowest),
    /// so a capture daemon on the same PC keeps its 100 Hz loop. Under the kernel's autogroup
    /// scheduling nice ranks threads only within a session; a command that leads its own
    /// (`setsid dexrec ...`, a service) lowers that session's group too, so it also yields to a
    /// daemon started in another terminal.
    #[arg(long, default_value_t = 0, value_parser = clap::value_parser!(i32).range(0..=19))]
    pub nice: i32,
}

impl NiceArgs {
    /// The nice value to lower to, or None at `--nice 0` (leave the priority alone).
    pub fn lowered(self) -> Option<i32> {
        (self.nice > 0).then_some(self.nice)
    }
}

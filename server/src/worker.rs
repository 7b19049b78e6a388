//! The training worker: claims jobs from a daemon under a lease, trains them, streams progress and
//! uploads the results. Used by `dexrec worker` and by the daemon's in-process worker.

//! The corrective queue: [`QueueEntry`], an initial state where a policy (π0) failed, waiting for
//! a demo, and [`QueueItem`], an entry as `GET /api/queue` lists it, with its rank.

use serde::{Deserialize, Serialize};
use sim::InitState;

/// One corrective-queue entry.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct QueueEntry {
    /// Entry id (order of the queue).
    pub id: i64,
    /// The initial state to demonstrate from.
    pub init_state: InitState,
    /// When it was queued, µs since the Unix epoch.
    pub created_wall_us: i64,
    /// The demo that answered it, once saved.
    pub done_demo: Option<i64>,
}

/// A queue entry as the API lists it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct QueueItem {
    /// The entry.
    #[serde(flatten)]
    pub entry: QueueEntry,
    /// Its rank among the entries queued with it (1 = π0's worst failure).
    pub rank: usize,
    /// How many were queued with it.
    pub of: usize,
}

impl QueueItem {
    /// Ranks `entries` (in queue order): entries queued together (the same `created_wall_us`)
    /// are ranked 1.. in id order, worst failure first.
    pub fn rank_all(entries: Vec<QueueEntry>) -> Vec<QueueItem> {
        let all: Vec<(i64, i64)> = entries.iter().map(|e| (e.created_wall_us, e.id)).collect();
        entries
            .into_iter()
            .map(|entry| {
                let same = all.iter().filter(|(batch, _)| *batch == entry.created_wall_us);
                let (rank, of) = same.fold((1, 0), |(rank, of), (_, id)| (rank + usize::from(*id < entry.id), of + 1));
                QueueItem { rank, of, entry }
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn entries_are_ranked_within_the_batch_they_were_queued_in() {
        let e = |id, batch| QueueEntry {
            id,
            init_state: InitState::new([0.0, 0.0], [0.0, 0.0, 0.2]),
            created_wall_us: batch,
            done_demo: None,
        };
        let ranked = QueueItem::rank_all(vec![e(1, 10), e(2, 20), e(3, 20), e(4, 20)]);
        let got: Vec<(i64, usize, usize)> = ranked.iter().map(|i| (i.entry.id, i.rank, i.of)).collect();
        assert_eq!(got, [(1, 1, 1), (2, 1, 3), (3, 2, 3), (4, 3, 3)]);
    }
}

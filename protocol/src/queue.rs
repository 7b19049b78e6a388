//! The corrective queue: [`QueueEntry`], an initial state where a policy (π0) failed, waiting for
//! a demo, [`QueueItem`], an entry as `GET /api/queue` lists it, with its rank, and
//! [`QueueRequest`], what `POST /api/queue` takes, parsed in one pass that stops at
//! [`MAX_QUEUE_ENTRIES`] states.

use std::cell::Cell;

use serde::de::{self, DeserializeSeed, MapAccess, SeqAccess, Visitor};
use serde::{Deserialize, Serialize};
use sim::{GaussianMlpPolicy, InitState};

use crate::init::GivenInit;

/// Most states a queue may be given at once. A person answers each with a demo of a few
/// seconds: 20 000 is days of recording, more than any evaluation set `dexrec failures` ranks
/// (the paper's has 1000), and the page lists the whole queue.
pub const MAX_QUEUE_ENTRIES: usize = 20_000;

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
    /// are ranked 1.. in id order, worst failure first. Sorts once: O(n log n).
    pub fn rank_all(entries: Vec<QueueEntry>) -> Vec<QueueItem> {
        let mut order: Vec<usize> = (0..entries.len()).collect();
        order.sort_unstable_by_key(|&i| (entries[i].created_wall_us, entries[i].id));
        let mut ranks = vec![(0, 0); entries.len()];
        for batch in order.chunk_by(|&a, &b| entries[a].created_wall_us == entries[b].created_wall_us) {
            for (k, &i) in batch.iter().enumerate() {
                ranks[i] = (k + 1, batch.len());
            }
        }
        entries.into_iter().zip(ranks).map(|(entry, (rank, of))| QueueItem { rank, of, entry }).collect()
    }
}

/// `POST /api/queue`'s body: a JSON array of initial states (`dexrec failures -o`), a single
/// state, or `{"states": [...], "policy"?: <dapg-gaussian-mlp-v1 policy>}`; each state a
/// [`GivenInit`], at most [`MAX_QUEUE_ENTRIES`] of them.
#[derive(Debug, Clone, PartialEq)]
pub struct QueueRequest {
    /// The states, in queue order.
    pub states: Vec<GivenInit>,
    /// π0, when given.
    pub policy: Option<GaussianMlpPolicy>,
}

/// Why a queue body was refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum QueueRequestError {
    /// More than [`MAX_QUEUE_ENTRIES`] states (the parse stopped there).
    #[error(
        "states: more than {MAX_QUEUE_ENTRIES} states; the corrective queue takes at most {MAX_QUEUE_ENTRIES} \
         (keep the worst failures: dexrec failures --worst N)"
    )]
    TooMany,
    /// Not JSON, not a queue, or a state or the policy fails its checks (the text names it).
    #[error("{0}")]
    Invalid(String),
}

impl QueueRequest {
    /// Parses a body in one pass, without building a JSON tree of it: memory and time grow with
    /// the states kept, and a body with more than [`MAX_QUEUE_ENTRIES`] stops there.
    pub fn parse(body: &[u8]) -> Result<QueueRequest, QueueRequestError> {
        let over = Cell::new(false);
        let mut de = serde_json::Deserializer::from_slice(body);
        let parsed = BodySeed { over: &over }.deserialize(&mut de).and_then(|r| de.end().map(|()| r));
        match parsed {
            Ok(r) => Ok(r),
            Err(_) if over.get() => Err(QueueRequestError::TooMany),
            Err(e) => Err(QueueRequestError::Invalid(e.to_string())),
        }
    }
}

impl<'de> Deserialize<'de> for QueueRequest {
    fn deserialize<D: de::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        BodySeed { over: &Cell::new(false) }.deserialize(d)
    }
}

/// Reads the body; sets `over` when the states run past the maximum.
struct BodySeed<'a> {
    over: &'a Cell<bool>,
}

/// Reads a list of states, naming the entry at fault.
struct StatesSeed<'a> {
    over: &'a Cell<bool>,
}

fn read_states<'de, A: SeqAccess<'de>>(mut seq: A, over: &Cell<bool>) -> Result<Vec<GivenInit>, A::Error> {
    let mut states = Vec::with_capacity(seq.size_hint().unwrap_or(0).min(MAX_QUEUE_ENTRIES));
    loop {
        let index = states.len();
        let next = seq.next_element::<GivenInit>().map_err(|e| de::Error::custom(format!("states[{index}]: {e}")))?;
        let Some(state) = next else { return Ok(states) };
        if index == MAX_QUEUE_ENTRIES {
            over.set(true);
            return Err(de::Error::custom(QueueRequestError::TooMany));
        }
        states.push(state);
    }
}

impl<'de> DeserializeSeed<'de> for StatesSeed<'_> {
    type Value = Vec<GivenInit>;

    fn deserialize<D: de::Deserializer<'de>>(self, d: D) -> Result<Self::Value, D::Error> {
        d.deserialize_seq(self)
    }
}

impl<'de> Visitor<'de> for StatesSeed<'_> {
    type Value = Vec<GivenInit>;

    fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        f.write_str("a list of initial states")
    }

    fn visit_seq<A: SeqAccess<'de>>(self, seq: A) -> Result<Self::Value, A::Error> {
        read_states(seq, self.over)
    }
}

impl<'de> DeserializeSeed<'de> for BodySeed<'_> {
    type Value = QueueRequest;

    fn deserialize<D: de::Deserializer<'de>>(self, d: D) -> Result<Self::Value, D::Error> {
        d.deserialize_any(self)
    }
}

/// The fields of one state, for a body that is a single state.
const STATE_FIELDS: [&str; 4] = ["obj_pos", "target_pos", "qpos", "qvel"];

impl<'de> Visitor<'de> for BodySeed<'_> {
    type Value = QueueRequest;

    fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        f.write_str("a list of initial states, or {\"states\": [...], \"policy\"?: {...}}")
    }

    fn visit_seq<A: SeqAccess<'de>>(self, seq: A) -> Result<Self::Value, A::Error> {
        Ok(QueueRequest { states: read_states(seq, self.over)?, policy: None })
    }

    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Self::Value, A::Error> {
        let (mut states, mut policy, mut single) = (None, None, serde_json::Map::new());
        while let Some(key) = map.next_key::<String>()? {
            match key.as_str() {
                "states" if states.is_none() => states = Some(map.next_value_seed(StatesSeed { over: self.over })?),
                "policy" if policy.is_none() => {
                    let value: Option<serde_json::Value> = map.next_value()?;
                    let parsed = match value {
                        None => None,
                        Some(v) => Some(
                            GaussianMlpPolicy::from_json(&v.to_string())
                                .map_err(|e| de::Error::custom(format!("policy: {e}")))?,
                        ),
                    };
                    policy = Some(parsed);
                }
                k if STATE_FIELDS.contains(&k) && !single.contains_key(k) => {
                    single.insert(key, map.next_value()?);
                }
                k => {
                    return Err(de::Error::custom(format!(
                        "unknown or repeated field `{k}`: a queue is [states...] or {{\"states\": [...], \"policy\"?: {{...}}}}"
                    )));
                }
            }
        }
        match (states, single.is_empty()) {
            (Some(states), true) => Ok(QueueRequest { states, policy: policy.flatten() }),
            (None, false) if policy.is_none() => {
                let state: GivenInit = serde_json::from_value(serde_json::Value::Object(single))
                    .map_err(|e| de::Error::custom(format!("states[0]: {e}")))?;
                Ok(QueueRequest { states: vec![state], policy: None })
            }
            (None, true) => Err(de::Error::missing_field("states")),
            _ => Err(de::Error::custom(
                "a queue is [states...] or {\"states\": [...], \"policy\"?: {...}}, not a state's fields beside them",
            )),
        }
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
        // Out of id order and interleaved: still by batch, then id.
        let ranked = QueueItem::rank_all(vec![e(9, 20), e(2, 10), e(5, 20), e(7, 10)]);
        let got: Vec<(i64, usize, usize)> = ranked.iter().map(|i| (i.entry.id, i.rank, i.of)).collect();
        assert_eq!(got, [(9, 2, 2), (2, 1, 2), (5, 1, 2), (7, 2, 2)]);
    }

    #[test]
    fn ranking_a_full_queue_is_quick() {
        let e = |id: i64| QueueEntry {
            id,
            init_state: InitState::new([0.0, 0.0], [0.0, 0.0, 0.2]),
            created_wall_us: id / 1000,
            done_demo: None,
        };
        // 10^6 entries (the old pairwise ranking needed ~10^12 steps): ranks and sizes right.
        let ranked = QueueItem::rank_all((0..1_000_000).map(e).collect());
        assert!(ranked.iter().all(|i| i.of == 1000 && i.rank as i64 == i.entry.id % 1000 + 1));
    }

    fn state(x: f64) -> serde_json::Value {
        serde_json::json!({"obj_pos": [x, 0.0, 0.035], "target_pos": [0.0, 0.1, 0.2]})
    }

    #[test]
    fn a_queue_body_is_a_list_a_state_or_states_with_a_policy() {
        let list = serde_json::json!([state(0.1), state(0.2)]).to_string();
        let q = QueueRequest::parse(list.as_bytes()).unwrap();
        assert_eq!(q.states.iter().map(|s| s.state().obj_pos[0]).collect::<Vec<_>>(), [0.1, 0.2]);
        assert!(q.policy.is_none());
        let one = QueueRequest::parse(state(0.1).to_string().as_bytes()).unwrap();
        assert_eq!(one.states.len(), 1);
        let policy: serde_json::Value = serde_json::from_str(sim::expert::EXPERT_POLICY_JSON).unwrap();
        let with = serde_json::json!({"states": [state(0.1)], "policy": policy}).to_string();
        let q = QueueRequest::parse(with.as_bytes()).unwrap();
        assert!(q.policy.is_some() && q.states.len() == 1);
        let err = |body: String| match QueueRequest::parse(body.as_bytes()) {
            Err(QueueRequestError::Invalid(m)) => m,
            other => panic!("{other:?}"),
        };
        let bad = err(serde_json::json!([state(0.1), state(9.0)]).to_string());
        assert!(bad.starts_with("states[1]: obj_pos[0] = 9"), "{bad}");
        let typo = serde_json::json!([{"obj_pos": [0.0, 0.0, 0.035], "target_pos": [0.0, 0.0, 0.2], "qpso": []}]);
        assert!(err(typo.to_string()).contains("unknown field `qpso`"));
        assert!(err(serde_json::json!({"states": [], "polcy": {}}).to_string()).contains("`polcy`"));
        assert!(err(serde_json::json!({"states": [], "policy": {"format": 1}}).to_string()).starts_with("policy: "));
        assert!(err(format!("[{},", state(0.1))).contains("EOF"));
        assert!(err("[1]".into()).starts_with("states[0]: invalid type: integer"));
        assert!(err("{}".into()).contains("missing field `states`"));
    }

    #[test]
    fn a_queue_over_the_maximum_stops_at_it() {
        let one = state(0.1).to_string();
        let body = |n: usize| format!("[{}]", vec![one.as_str(); n].join(","));
        assert_eq!(QueueRequest::parse(body(MAX_QUEUE_ENTRIES).as_bytes()).unwrap().states.len(), MAX_QUEUE_ENTRIES);
        assert_eq!(QueueRequest::parse(body(MAX_QUEUE_ENTRIES + 1).as_bytes()), Err(QueueRequestError::TooMany));
        let wrapped = format!("{{\"states\": {}}}", body(MAX_QUEUE_ENTRIES + 1));
        assert_eq!(QueueRequest::parse(wrapped.as_bytes()), Err(QueueRequestError::TooMany));
        assert!(QueueRequestError::TooMany.to_string().starts_with("states: more than 20000 states"));
    }
}

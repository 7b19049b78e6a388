//! The open connections, oldest first, and which one a new connection may push out when the
//! cap is reached.
//!
//! A connection is registered when it is accepted and leaves when its socket closes: the
//! [`Registered`] guard travels with the socket, into a websocket session when the connection
//! is upgraded, so the count is the descriptors connections hold. At the cap, the oldest
//! connection that has not yet completed a request (a half-open or slow client) is evicted;
//! failing that, the oldest idle keep-alive one; a connection with a request in flight or a
//! websocket session is never evicted (then the new connection is shed).

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, AtomicU32, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};

use tokio::sync::Notify;

/// What the registry knows of one connection.
#[derive(Debug, Default)]
pub struct Conn {
    /// Requests being answered now.
    in_flight: AtomicU32,
    /// Requests answered.
    served: AtomicU64,
    /// Upgraded to a websocket session (never evicted).
    upgraded: AtomicBool,
    /// Told to close, to make room.
    evict: Notify,
}

impl Conn {
    /// A request began; the guard ends it.
    pub fn request(self: &Arc<Self>) -> InFlight {
        self.in_flight.fetch_add(1, Ordering::AcqRel);
        InFlight(self.clone())
    }

    /// The connection became a websocket session.
    pub fn mark_upgraded(&self) {
        self.upgraded.store(true, Ordering::Release);
    }

    /// Resolves when the connection is evicted.
    pub async fn evicted(&self) {
        self.evict.notified().await;
    }
}

/// A request in flight on a [`Conn`]; dropped when it is answered.
pub struct InFlight(Arc<Conn>);

impl Drop for InFlight {
    fn drop(&mut self) {
        self.0.served.fetch_add(1, Ordering::AcqRel);
        self.0.in_flight.fetch_sub(1, Ordering::AcqRel);
    }
}

/// The open connections.
#[derive(Debug)]
pub struct Registry {
    conns: Mutex<BTreeMap<u64, Arc<Conn>>>,
    next_id: AtomicU64,
    cap: usize,
}

/// What [`Registry::admit`] decided.
pub enum Admission {
    /// Serve it (an older connection may have been evicted to make room).
    Admitted(Registered),
    /// At the cap with nothing to evict: close it.
    Shed,
}

impl Registry {
    /// An empty registry admitting up to `cap` connections.
    pub fn new(cap: usize) -> Arc<Registry> {
        Arc::new(Registry { conns: Mutex::new(BTreeMap::new()), next_id: AtomicU64::new(0), cap })
    }

    fn lock(&self) -> MutexGuard<'_, BTreeMap<u64, Arc<Conn>>> {
        self.conns.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
    }

    /// Connections open now.
    pub fn open(&self) -> usize {
        self.lock().len()
    }

    /// Registers a new connection, evicting one at the cap; returns `evicted` too (whether one
    /// was pushed out).
    pub fn admit(self: &Arc<Self>) -> (Admission, bool) {
        let mut conns = self.lock();
        let mut evicted = false;
        if conns.len() >= self.cap {
            let victim = pick_victim(&conns);
            match victim {
                Some(id) => {
                    if let Some(c) = conns.remove(&id) {
                        c.evict.notify_one();
                    }
                    evicted = true;
                }
                None => return (Admission::Shed, false),
            }
        }
        let id = self.next_id.fetch_add(1, Ordering::Relaxed);
        let conn = Arc::new(Conn::default());
        conns.insert(id, conn.clone());
        (Admission::Admitted(Registered { registry: self.clone(), id, conn }), evicted)
    }
}

/// The oldest connection that has not completed a request, else the oldest idle keep-alive one.
fn pick_victim(conns: &BTreeMap<u64, Arc<Conn>>) -> Option<u64> {
    let mut idle = None;
    for (id, c) in conns {
        if c.upgraded.load(Ordering::Acquire) || c.in_flight.load(Ordering::Acquire) > 0 {
            continue;
        }
        if c.served.load(Ordering::Acquire) == 0 {
            return Some(*id);
        }
        idle.get_or_insert(*id);
    }
    idle
}

/// A connection's place in the [`Registry`], held by its socket; dropping it (the socket
/// closing) frees the place.
#[derive(Debug)]
pub struct Registered {
    registry: Arc<Registry>,
    id: u64,
    conn: Arc<Conn>,
}

impl Registered {
    /// The connection's state.
    pub fn conn(&self) -> &Arc<Conn> {
        &self.conn
    }
}

impl Drop for Registered {
    fn drop(&mut self) {
        self.registry.lock().remove(&self.id);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn admitted(r: &Arc<Registry>) -> Registered {
        match r.admit().0 {
            Admission::Admitted(reg) => reg,
            Admission::Shed => panic!("shed"),
        }
    }

    #[test]
    fn at_the_cap_the_oldest_connection_without_a_request_goes_first() {
        let r = Registry::new(3);
        let ws = admitted(&r);
        ws.conn().mark_upgraded();
        let keepalive = admitted(&r);
        drop(keepalive.conn().request());
        let half_open = admitted(&r);
        assert_eq!(r.open(), 3);
        let (fourth, evicted) = r.admit();
        assert!(evicted && matches!(fourth, Admission::Admitted(_)));
        assert_eq!(r.open(), 3);
        // The half-open one was removed; the websocket and the keep-alive one stay.
        let ids: Vec<u64> = r.lock().keys().copied().collect();
        assert_eq!(ids, vec![ws.id, keepalive.id, 3]);
        drop(half_open);
        assert_eq!(r.open(), 3, "dropping an evicted connection's guard frees nothing twice");
    }

    #[test]
    fn idle_keepalive_goes_next_and_busy_or_upgraded_ones_never() {
        let r = Registry::new(2);
        let ws = admitted(&r);
        ws.conn().mark_upgraded();
        let busy = admitted(&r);
        let held = busy.conn().request();
        assert!(matches!(r.admit().0, Admission::Shed), "nothing evictable: shed");
        drop(held);
        let (third, evicted) = r.admit();
        assert!(evicted && matches!(third, Admission::Admitted(_)), "the idle keep-alive one made room");
        assert!(r.lock().contains_key(&ws.id));
        assert!(!r.lock().contains_key(&busy.id));
    }
}

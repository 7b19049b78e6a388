//! [`Moment`]: a reading of a clock's monotonic time, in µs, with the `Duration` arithmetic
//! deadlines need. Moments of one clock compare; moments of two clocks mean nothing together.

use std::ops::{Add, AddAssign, Sub};
use std::time::Duration;

/// A monotonic reading of a [`crate::Clock`] (µs on its scale). Arithmetic saturates: a
/// deadline "never" is [`Moment::MAX`], not an overflow.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Moment {
    us: i64,
}

/// A duration in whole µs, saturating at `i64::MAX`.
fn duration_us(d: Duration) -> i64 {
    i64::try_from(d.as_micros()).unwrap_or(i64::MAX)
}

impl Moment {
    /// The latest moment: a deadline that never comes.
    pub const MAX: Moment = Moment { us: i64::MAX };

    /// The moment `us` µs into the clock's scale.
    pub const fn from_us(us: i64) -> Moment {
        Moment { us }
    }

    /// µs into the clock's scale.
    pub const fn as_us(self) -> i64 {
        self.us
    }

    /// How long after `earlier` this is; zero when it is not after.
    pub fn saturating_duration_since(self, earlier: Moment) -> Duration {
        Duration::from_micros(u64::try_from(self.us.saturating_sub(earlier.us)).unwrap_or(0))
    }
}

impl Add<Duration> for Moment {
    type Output = Moment;

    fn add(self, d: Duration) -> Moment {
        Moment { us: self.us.saturating_add(duration_us(d)) }
    }
}

impl AddAssign<Duration> for Moment {
    fn add_assign(&mut self, d: Duration) {
        *self = *self + d;
    }
}

impl Sub<Duration> for Moment {
    type Output = Moment;

    fn sub(self, d: Duration) -> Moment {
        Moment { us: self.us.saturating_sub(duration_us(d)) }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn arithmetic_is_in_microseconds_and_saturates() {
        let t = Moment::from_us(1_000);
        assert_eq!((t + Duration::from_millis(2)).as_us(), 3_000);
        assert_eq!((t - Duration::from_micros(1_500)).as_us(), -500);
        assert_eq!((t + Duration::from_nanos(999)).as_us(), 1_000, "whole µs only");
        assert_eq!(t + Duration::MAX, Moment::MAX);
        assert_eq!(Moment::MAX + Duration::from_secs(1), Moment::MAX);
        assert_eq!((t + Duration::from_secs(3)).saturating_duration_since(t), Duration::from_secs(3));
        assert_eq!(t.saturating_duration_since(t + Duration::from_secs(3)), Duration::ZERO);
        let mut u = t;
        u += Duration::from_micros(5);
        assert!(u > t);
        assert_eq!(u.as_us(), 1_005);
    }
}

//! Opening the LeapMotion device whatever the build: the device source with the `leap` feature,
//! else the error that says how to get it.

use std::sync::Arc;

use clock::Clock;

use super::hand::{HandSource, SourceError};

/// Opens the LeapMotion device (or says why it cannot); frames are stamped with `clock`'s
/// monotonic time as they arrive.
pub fn open_leap(clock: Arc<dyn Clock>) -> Result<Box<dyn HandSource>, SourceError> {
    #[cfg(feature = "leap")]
    {
        Ok(Box::new(super::leap::LeapSource::open(clock)?))
    }
    #[cfg(not(feature = "leap"))]
    {
        let _ = clock;
        Err(SourceError::LeapNotBuilt)
    }
}

//! A point in time after which long work stops early.
//!
//! The server gives each request's CPU job the request's deadline; the loops that can run long
//! (the planner's product search, each level and iteration of the dense flow, each round of the
//! segmentation's mixture fit and cut) poll it and give up with an error of their own once it
//! has passed, so a request that timed out frees its pool slot soon after instead of running to
//! the end. Written here rather than taken from a crate because the libraries need only this
//! `Copy` value (a cancellation token such as tokio-util's would bring an async runtime into
//! crates that have none, and could not sit in the `Copy` parameter structs that carry it).

use std::time::{Duration, Instant};

/// When work must stop; [`Deadline::NEVER`] (the default) never passes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Deadline(Option<Instant>);

impl Deadline {
    /// A deadline that never passes.
    pub const NEVER: Deadline = Deadline(None);

    /// The deadline at `at`.
    pub fn at(at: Instant) -> Self {
        Self(Some(at))
    }

    /// The deadline `after` from now (a `Duration` too large to add never passes).
    pub fn after(after: Duration) -> Self {
        Self(Instant::now().checked_add(after))
    }

    /// Whether the deadline has passed (false for [`Deadline::NEVER`]). One `Instant::now()`:
    /// poll it at the head of a loop whose body takes at least microseconds, or every few
    /// thousand iterations of a tighter one.
    pub fn passed(&self) -> bool {
        self.0.is_some_and(|at| Instant::now() >= at)
    }

    /// The instant, if any.
    pub fn instant(&self) -> Option<Instant> {
        self.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn never_does_not_pass_and_a_past_instant_has() {
        assert!(!Deadline::NEVER.passed());
        assert!(!Deadline::default().passed());
        assert!(Deadline::at(Instant::now()).passed());
        assert!(!Deadline::after(Duration::from_secs(3600)).passed());
        assert!(
            !Deadline::after(Duration::MAX).passed(),
            "an overflow never passes"
        );
        let past = Instant::now();
        std::thread::sleep(Duration::from_millis(2));
        assert!(Deadline::at(past).passed());
    }
}

//! When a waiting node says so (issue 23, "faults named fast"): a start-up stall
//! (discovery, DDS Security authentication, a follower's gains) names the waiting node
//! and what it waits for after [`FIRST`], long before any start-up timeout ends it; then
//! at doubling intervals up to [`LONGEST`], so a long wait stays a few lines. Time is
//! handed in, as everywhere in the protocol code, so the schedule is tested in
//! simulated time.

use std::time::Duration;

/// The first line of a stall: within the 15 s the issue asks for.
pub const FIRST: Duration = Duration::from_secs(10);
/// The interval between lines grows by doubling up to this.
pub const LONGEST: Duration = Duration::from_secs(300);

/// The schedule of one wait's lines: due at `since + FIRST`, then the interval doubles.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct StallReport {
    since: Duration,
    next: Duration,
    interval: Duration,
}

impl StallReport {
    /// A wait that starts at `now`.
    pub fn new(now: Duration) -> Self {
        StallReport { since: now, next: now + FIRST, interval: FIRST }
    }

    /// Progress at `now`: a new wait starts (its first line after [`FIRST`] again).
    pub fn restart(&mut self, now: Duration) {
        *self = Self::new(now);
    }

    /// How long this wait has lasted at `now`, when a line is due then (and the next one
    /// is scheduled); None when not.
    pub fn due(&mut self, now: Duration) -> Option<Duration> {
        if now < self.next {
            return None;
        }
        self.interval = (self.interval * 2).min(LONGEST);
        // From now, not from the missed due time: a node polled late says it once.
        self.next = now + self.interval;
        Some(now.saturating_sub(self.since))
    }

    /// When the next line is due (for the node's next poll).
    pub fn next_due(&self) -> Duration {
        self.next
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn s(x: u64) -> Duration {
        Duration::from_secs(x)
    }

    #[test]
    fn lines_come_at_10_s_then_at_doubling_intervals_up_to_5_min() {
        let mut r = StallReport::new(s(100));
        let mut lines = Vec::new();
        // Polled every 100 ms of simulated time for an hour.
        for k in 0..36_000u64 {
            let now = s(100) + Duration::from_millis(100 * k);
            if let Some(waited) = r.due(now) {
                lines.push(waited.as_secs());
            }
        }
        // 10, +20, +40, +80, +160, then every 300 s.
        let mut expected = vec![10, 30, 70, 150, 310];
        while expected.last().unwrap() + 300 < 3600 {
            expected.push(expected.last().unwrap() + 300);
        }
        assert_eq!(lines, expected);
        assert!(lines[0] <= 15, "the first line within 15 s");
    }

    #[test]
    fn progress_restarts_the_schedule_and_a_late_poll_says_it_once() {
        let mut r = StallReport::new(s(0));
        assert_eq!(r.due(s(9)), None);
        assert_eq!(r.next_due(), s(10));
        r.restart(s(9));
        assert_eq!(r.due(s(18)), None, "progress at 9 s: the first line at 19 s");
        assert_eq!(r.due(s(19)), Some(s(10)));
        // A poll 100 s late gives one line, the next 40 s after it.
        assert_eq!(r.due(s(119)), Some(s(110)));
        assert_eq!(r.due(s(120)), None);
        assert_eq!(r.next_due(), s(159));
    }
}

//! Counts of refused or ignored inputs by cause: one type for the channel's rejected
//! packets ([`crate::lockstep::Reject`]), a vehicle's refused and ignored delivery lists
//! (`formation::validation::Refusal`, [`crate::lockstep::Ignored`]) and a follower's
//! rejected certificate messages ([`crate::gains::Cause`]).

use std::marker::PhantomData;

/// A closed set of causes, each with a fixed position and a description.
pub trait Cause: Copy + Eq + 'static {
    /// Every cause, in report order.
    const ALL: &'static [Self];
    /// The cause in words, for logs and the final report.
    fn describe(self) -> &'static str;
    /// Its position in [`Cause::ALL`].
    fn index(self) -> usize {
        Self::ALL.iter().position(|&c| c == self).expect("every cause is listed in ALL")
    }
}

/// How many inputs were refused for each cause `C`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct CauseCounts<C> {
    counts: Vec<u64>,
    cause: PhantomData<C>,
}

impl<C: Cause> Default for CauseCounts<C> {
    fn default() -> Self {
        CauseCounts { counts: vec![0; C::ALL.len()], cause: PhantomData }
    }
}

impl<C: Cause> CauseCounts<C> {
    /// Counts one; returns true the first time this cause occurs (log it then).
    pub fn count(&mut self, c: C) -> bool {
        let n = &mut self.counts[c.index()];
        *n += 1;
        *n == 1
    }

    pub fn get(&self, c: C) -> u64 {
        self.counts[c.index()]
    }

    pub fn total(&self) -> u64 {
        self.counts.iter().sum()
    }

    /// The causes that occurred, with their counts, in [`Cause::ALL`] order.
    pub fn nonzero(&self) -> impl Iterator<Item = (C, u64)> + '_ {
        C::ALL.iter().map(|&c| (c, self.get(c))).filter(|&(_, n)| n > 0)
    }

    /// "n (cause: k; …)" for a node's final report ("0" when none).
    pub fn summary(&self) -> String {
        let parts: Vec<String> = self.nonzero().map(|(c, n)| format!("{}: {n}", c.describe())).collect();
        if parts.is_empty() {
            "0".into()
        } else {
            format!("{} ({})", self.total(), parts.join("; "))
        }
    }
}

impl Cause for formation::validation::Refusal {
    const ALL: &'static [Self] = &formation::validation::Refusal::ALL;
    fn describe(self) -> &'static str {
        formation::validation::Refusal::describe(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use formation::validation::Refusal;

    #[test]
    fn counts_by_cause_and_reports_the_first_of_each() {
        let mut c = CauseCounts::<Refusal>::default();
        assert_eq!((c.total(), c.summary()), (0, "0".to_string()));
        assert!(c.count(Refusal::NotFinite));
        assert!(!c.count(Refusal::NotFinite));
        assert!(c.count(Refusal::UnknownVehicle));
        assert_eq!((c.get(Refusal::NotFinite), c.get(Refusal::OutOfBounds), c.total()), (2, 0, 3));
        // In ALL order, not arrival order.
        assert_eq!(
            c.summary(),
            "3 (vehicle index not in the formation (or not the expected one): 1; NaN or infinite value: 2)"
        );
    }
}

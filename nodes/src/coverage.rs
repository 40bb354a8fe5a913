//! Which steps of which per-step topic a bag holds: the recorder's check that it has
//! every vehicle's telemetry of every step (it fails the run otherwise) and
//! `formation-bag export`'s check of a bag before it rebuilds the run from it.
//!
//! A step is counted from the message's stamp, t_n = n T; stamps off the run's steps
//! (beyond the last, or from a foreign publisher) are not counted. Memory: one bit per
//! topic and step (the step count comes from the scenario, not the wire).

/// Steps seen on each of a fixed list of topics.
#[derive(Clone, Debug)]
pub struct StepCoverage {
    steps: u64,
    topics: Vec<Topic>,
}

#[derive(Clone, Debug)]
struct Topic {
    name: String,
    seen: Vec<u64>,
    count: u64,
    /// Steps 0..prefix all seen.
    prefix: u64,
}

/// A run of consecutive steps a topic lacks.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Gap {
    pub topic: String,
    pub first: u64,
    pub last: u64,
}

impl StepCoverage {
    pub fn new(steps: u64, topics: impl IntoIterator<Item = String>) -> Self {
        let words = steps.div_ceil(64) as usize;
        let topics = topics.into_iter().map(|name| Topic { name, seen: vec![0; words], count: 0, prefix: 0 }).collect();
        Self { steps, topics }
    }

    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Marks step `step` seen on topic `topic` (its index in the list given to `new`).
    /// Returns false for a step beyond the run (not counted).
    pub fn mark(&mut self, topic: usize, step: u64) -> bool {
        if step >= self.steps {
            return false;
        }
        let t = &mut self.topics[topic];
        let (w, b) = ((step / 64) as usize, step % 64);
        if t.seen[w] & (1 << b) == 0 {
            t.seen[w] |= 1 << b;
            t.count += 1;
            while t.prefix < self.steps && t.seen[(t.prefix / 64) as usize] & (1 << (t.prefix % 64)) != 0 {
                t.prefix += 1;
            }
        }
        true
    }

    /// How many steps from step 0 on every topic holds without a gap (what the recorder
    /// tells the channel it has stored).
    pub fn prefix(&self) -> u64 {
        self.topics.iter().map(|t| t.prefix).min().unwrap_or(self.steps)
    }

    pub fn has(&self, topic: usize, step: u64) -> bool {
        step < self.steps && self.topics[topic].seen[(step / 64) as usize] & (1 << (step % 64)) != 0
    }

    /// Whether topic `topic` holds every step.
    pub fn complete_topic(&self, topic: usize) -> bool {
        self.topics[topic].count == self.steps
    }

    pub fn complete(&self) -> bool {
        (0..self.topics.len()).all(|t| self.complete_topic(t))
    }

    /// Number of steps at least one topic lacks.
    pub fn incomplete_steps(&self) -> u64 {
        (0..self.steps).filter(|&n| (0..self.topics.len()).any(|t| !self.has(t, n))).count() as u64
    }

    /// Every run of missing steps, topic by topic in the order given to `new`.
    pub fn gaps(&self) -> Vec<Gap> {
        let mut gaps = Vec::new();
        for (k, t) in self.topics.iter().enumerate() {
            if t.count == self.steps {
                continue;
            }
            let mut n = 0;
            while n < self.steps {
                if self.has(k, n) {
                    n += 1;
                    continue;
                }
                let first = n;
                while n < self.steps && !self.has(k, n) {
                    n += 1;
                }
                gaps.push(Gap { topic: t.name.clone(), first, last: n - 1 });
            }
        }
        gaps
    }

    /// One line naming what is missing: "N of S steps lack some topic: /auv2/odometry
    /// lacks step 4, steps 598–612 (15); …" with at most `at_most` gaps spelt out.
    pub fn describe_missing(&self, at_most: usize) -> String {
        let gaps = self.gaps();
        let mut parts: Vec<String> = Vec::new();
        let mut by_topic: Vec<(&str, Vec<&Gap>)> = Vec::new();
        for g in &gaps {
            match by_topic.last_mut() {
                Some((t, v)) if *t == g.topic => v.push(g),
                _ => by_topic.push((&g.topic, vec![g])),
            }
        }
        let mut shown = 0;
        for (topic, gs) in &by_topic {
            let missing: u64 = gs.iter().map(|g| g.last - g.first + 1).sum();
            let mut runs: Vec<String> = Vec::new();
            for g in gs {
                if shown == at_most {
                    runs.push("…".into());
                    break;
                }
                shown += 1;
                runs.push(if g.first == g.last {
                    format!("step {}", g.first)
                } else {
                    format!("steps {}–{} ({})", g.first, g.last, g.last - g.first + 1)
                });
            }
            parts.push(format!("{topic} lacks {missing} ({})", runs.join(", ")));
        }
        format!(
            "{} of {} steps lack some vehicle's telemetry: {}",
            self.incomplete_steps(),
            self.steps,
            parts.join("; ")
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gaps_are_the_runs_of_missing_steps() {
        let mut c = StepCoverage::new(130, ["/a".to_string(), "/b".to_string()]);
        for n in 0..130 {
            if !(n == 4 || (64..=70).contains(&n) || n == 129) {
                c.mark(0, n);
            }
            c.mark(1, n);
        }
        assert!(!c.mark(1, 130), "beyond the run: not counted");
        assert!(c.complete_topic(1) && !c.complete_topic(0) && !c.complete());
        assert_eq!(
            c.gaps(),
            vec![
                Gap { topic: "/a".into(), first: 4, last: 4 },
                Gap { topic: "/a".into(), first: 64, last: 70 },
                Gap { topic: "/a".into(), first: 129, last: 129 },
            ]
        );
        assert_eq!(c.incomplete_steps(), 9);
        assert_eq!(c.prefix(), 4, "/a holds 0..4 without a gap");
        assert_eq!(
            c.describe_missing(2),
            "9 of 130 steps lack some vehicle's telemetry: /a lacks 9 (step 4, steps 64–70 (7), …)"
        );
        c.mark(0, 4);
        c.mark(0, 4);
        assert_eq!(c.incomplete_steps(), 8, "a step seen twice counts once");
        assert_eq!(c.prefix(), 64, "step 4 filled: the gap at 64 bounds it");
    }

    #[test]
    fn a_complete_coverage_has_no_gap() {
        let mut c = StepCoverage::new(64, ["/a".to_string()]);
        for n in (0..64).rev() {
            c.mark(0, n);
        }
        assert!(c.complete() && c.gaps().is_empty() && c.incomplete_steps() == 0);
        assert_eq!(c.prefix(), 64);
        assert!(StepCoverage::new(0, ["/a".to_string()]).complete());
    }
}

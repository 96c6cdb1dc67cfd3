//! Knots of the generated trajectory: how close they may come, and the knots the states' auxiliary
//! outputs give (the modified HMM's fourth task, generation: the states in order, each emitting
//! its time and angle).

use super::auxiliary::StateOutput;
use super::config::{LearnConfig, StateValue};
use super::limits::JointRange;
use super::pool::{self, Block};
use super::trim::Rests;

/// Knots closer in time than this many (mean) sample periods are merged.
const MIN_KNOT_SAMPLES: f64 = 2.0;

/// Registered knots are at least this many (mean) sample periods, and [`END_KNOT_SECONDS`], from
/// either end.
const END_KNOT_SAMPLES: f64 = 8.0;

/// See [`END_KNOT_SAMPLES`] (s).
const END_KNOT_SECONDS: f64 = 0.03;

/// How close knots may come (normalised time).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KnotGaps {
    /// Between two knots.
    pub min: f64,
    /// Between an interior knot and either end (registered generation).
    pub end: f64,
}

impl KnotGaps {
    /// The gaps for demonstrations of `samples` kept samples over `duration` seconds (means).
    pub fn new(samples: f64, duration: f64) -> KnotGaps {
        KnotGaps {
            min: MIN_KNOT_SAMPLES / samples,
            end: (END_KNOT_SAMPLES / samples).max(END_KNOT_SECONDS / duration),
        }
    }
}

/// Knots (0, start), (tau_j, value_j) of the states visited enough, in state order, (1, end),
/// clamped to `range`; state times that go backwards, or closer than `min_gap`, are pooled by
/// occupancy (pool-adjacent-violators), and a knot within `min_gap` of an end is dropped.
pub fn state_knots(
    states: &[StateOutput],
    rests: Rests,
    min_gap: f64,
    config: &LearnConfig,
    range: Option<&JointRange>,
) -> Vec<[f64; 2]> {
    let clamp = |q: f64| range.map_or(q, |r| r.clamp(q));
    let mut blocks: Vec<Block> = Vec::with_capacity(states.len());
    for s in states
        .iter()
        .filter(|s| s.occupancy >= config.min_occupancy)
    {
        let value = match config.state_value {
            StateValue::Mean => s.mu,
            StateValue::Codeword => s.codeword,
        };
        pool::push(
            &mut blocks,
            Block::point(s.occupancy, s.tau, value),
            min_gap,
        );
    }
    let mut knots = vec![[0.0, clamp(rests.start)]];
    for block in blocks {
        let tau = block.key();
        if tau >= min_gap && tau <= 1.0 - min_gap {
            knots.push([tau, clamp(block.value())]);
        }
    }
    knots.push([1.0, clamp(rests.end)]);
    knots
}

#[cfg(test)]
mod tests {
    use super::*;

    fn state(tau: f64, mu: f64, occupancy: f64) -> StateOutput {
        StateOutput {
            mu,
            tau,
            dwell: 0.0,
            variance: 0.0,
            occupancy,
            codeword: mu,
        }
    }

    const RESTS: Rests = Rests {
        start: 0.0,
        end: 7.0,
    };

    #[test]
    fn close_knots_are_merged_and_ends_kept_clear() {
        let states = [
            state(0.001, 0.5, 1.0), // too close to the start
            state(0.3, 1.0, 1.0),
            state(0.305, 3.0, 3.0), // merged with the previous
            state(0.6, 4.0, 1.0),
        ];
        let k = state_knots(&states, RESTS, 0.01, &LearnConfig::default(), None);
        assert_eq!(k.len(), 4);
        assert!((k[1][0] - 0.30375).abs() < 1e-12 && (k[1][1] - 2.5).abs() < 1e-12);
        assert_eq!(k[2], [0.6, 4.0]);
    }

    #[test]
    fn backward_state_times_are_pooled_not_cascaded() {
        let states = [
            state(0.1, 1.0, 1.0),
            state(0.5, 2.0, 1.0), // out of order
            state(0.3, 3.0, 1.0),
            state(0.6, 4.0, 1.0),
            state(0.7, 5.0, 0.01), // negligible
            state(0.8, 6.0, 1.0),
        ];
        let k = state_knots(&states, RESTS, 1e-4, &LearnConfig::default(), None);
        assert_eq!(
            k,
            vec![
                [0.0, 0.0],
                [0.1, 1.0],
                [0.4, 2.5],
                [0.6, 4.0],
                [0.8, 6.0],
                [1.0, 7.0]
            ]
        );
    }

    #[test]
    fn gaps_follow_the_sampling_and_the_end_time() {
        // 1,000 samples over 2 s: two samples apart, and 8 samples (8e-3) against 30 ms (0.015).
        let gaps = KnotGaps::new(1000.0, 2.0);
        assert_eq!(gaps.min, 2e-3);
        assert_eq!(gaps.end, 0.015);
        // 100 samples over 10 s: 8 samples (0.08) are more than 30 ms (0.003).
        assert_eq!(KnotGaps::new(100.0, 10.0).end, 0.08);
    }
}

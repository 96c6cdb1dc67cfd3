//! The training pipeline (METHOD.md steps 1-6): validate, trim, per joint a Lloyd codebook, symbol
//! sequences with hysteresis, a left-right HMM with N_s = median regions, Baum-Welch, posteriors
//! per key-point, auxiliary outputs per state, knots.

use std::ops::Range;

use super::caps::{MAX_HMM_ENTRIES, MAX_STATES};
use super::codebook::{self, CodebookError, Samples};
use super::config::{ConfigError, Generation, LearnConfig, StateValue};
use super::demo::{Demo, Location, MIN_SAMPLES};
use super::hmm::{self, FitOptions, Hmm};
use super::keypoints::{self, Hysteresis, KeyPoint};
use super::limits::JointRange;
use super::noise;
use super::register;
use super::skill::{DemoRecord, FORMAT_VERSION, JointModel, Skill, StateOutput};
use super::trim;

/// Knots closer in time than this many (mean) sample periods are merged: closer knots carry no
/// information of their own, and a short segment between two noisy knots makes an acceleration
/// spike.
const MIN_KNOT_SAMPLES: f64 = 2.0;

/// The first and last interior knots of registered generation are at least this many (mean)
/// sample periods, and [`END_KNOT_SECONDS`], from the ends. The end knots are the rest postures,
/// and the trimmed range starts up to the onset band (`trim_onset` of the threshold, at least 2.5
/// times the noise) into the motion: an interior knot two samples in would make the trajectory
/// cover that band in two samples. Measured: a 500 Hz circle (daemon/cli/tests/it/learn_cli.rs) starts
/// with 180 rad/s^2 with two samples, 35 rad/s^2 with eight (the same as from the first kept
/// sample); the exo4 10x 1 kHz IMU-grade set of daemon/learn/tests/it/learn_human.rs 450 -> 44 rad/s^2 at
/// the ends with 30 ms; the distances of daemon/learn/tests/it/learn_human.rs change by under 0.5 %.
const END_KNOT_SAMPLES: f64 = 8.0;

/// See [`END_KNOT_SAMPLES`] (s).
const END_KNOT_SECONDS: f64 = 0.03;

/// Per demonstration, (key-point time, its state's mean time, weight) triples: the registration
/// landmarks (`register::warp`).
type Landmarks = Vec<Vec<[f64; 3]>>;

/// Registration uses the landmarks of joints whose range is at least this fraction of the largest.
const LANDMARK_RANGE_FRACTION: f64 = 0.2;

/// Registered generation uses at least this many bins.
const MIN_REGISTERED_BINS: usize = 8;

/// A demonstration with fewer regions than this fraction of the median, on any joint, is refused.
const MIN_REGION_RATIO: f64 = 1.0 / 3.0;

/// What training reports as it goes.
#[derive(Debug, Clone, PartialEq)]
pub enum Progress {
    /// A demonstration was trimmed to `kept` (sample indices, end exclusive).
    Trimmed {
        /// The demonstration's source.
        demo: String,
        /// Samples kept.
        kept: Range<usize>,
        /// Samples in the file.
        samples: usize,
        /// Trimmed duration (s).
        duration: f64,
    },
    /// A joint's codebook is trained.
    Codebook {
        /// The joint.
        joint: String,
        /// Codewords.
        size: usize,
        /// Mean squared quantisation error (rad^2).
        distortion: f64,
        /// Lloyd iterations.
        iterations: usize,
        /// The joint never moves (constant trajectory).
        is_static: bool,
    },
    /// A joint's regions per demonstration.
    Regions {
        /// The joint.
        joint: String,
        /// Regions (key-points) per demonstration.
        per_demo: Vec<usize>,
        /// White sensor noise estimated from the samples (rad).
        noise: f64,
    },
    /// A joint's HMM is trained.
    Hmm {
        /// The joint.
        joint: String,
        /// States (median regions).
        states: usize,
        /// Baum-Welch iterations.
        iterations: usize,
        /// Final total log-likelihood.
        log_likelihood: f64,
        /// Whether the tolerance was reached.
        converged: bool,
    },
}

/// Why training failed. Each names the file, line or joint and the rule.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TrainError {
    /// A setting is out of range.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// Fewer than 2 demonstrations.
    #[error("{found} demonstration(s): training needs at least 2")]
    TooFewDemos {
        /// Demonstrations given.
        found: usize,
    },
    /// The joints' models together exceed what a skill file may hold.
    #[error(
        "the joints' HMMs would hold {entries} matrix entries, more than the {max} a skill may have (caps::MAX_HMM_ENTRIES): fewer joints, or a smaller codebook_size"
    )]
    TooLarge {
        /// Matrix entries of all the joints' models.
        entries: usize,
        /// [`MAX_HMM_ENTRIES`].
        max: usize,
    },
    /// A demonstration's joints differ from the first's (names or order).
    #[error("{file}: joints [{found}] differ from [{expected}] of {first} (same joints, same order)", found = .found.join(", "), expected = .expected.join(", "))]
    JointsDiffer {
        /// The demonstration.
        file: String,
        /// The first demonstration.
        first: String,
        /// Its joints.
        expected: Vec<String>,
        /// This one's joints.
        found: Vec<String>,
    },
    /// The robot has no joint of that name.
    #[error("joint `{joint}` of the demonstrations is not a joint of the robot")]
    UnknownJoint {
        /// The joint.
        joint: String,
    },
    /// An angle outside the robot's limits.
    #[error(
        "{file}: {location}joint `{joint}` = {value} rad is outside the robot's limits [{lower}, {upper}]{}",
        if *.degrees { " (every angle of this joint would be within the limits in degrees: angles must be in radians)" } else { "" }
    )]
    OutsideLimits {
        /// The demonstration.
        file: String,
        /// The line (or sample).
        location: Location,
        /// The joint.
        joint: String,
        /// The angle.
        value: f64,
        /// Lower limit.
        lower: f64,
        /// Upper limit.
        upper: f64,
        /// Every angle of this joint in this demonstration, read as degrees, is within the limits.
        degrees: bool,
    },
    /// A demonstration in which no joint leaves its start posture.
    #[error(
        "{file}: no joint moves more than the trimming threshold (trim_fraction of the joint's range over all demonstrations, at least trim_noise times its noise) from the start posture: nothing to learn"
    )]
    NeverMoves {
        /// The demonstration.
        file: String,
    },
    /// Too few samples left after trimming the rests.
    #[error(
        "{file}: {kept} samples left after trimming the rests: a demonstration needs at least {min}"
    )]
    TooShortAfterTrim {
        /// The demonstration.
        file: String,
        /// Samples kept.
        kept: usize,
        /// [`MIN_SAMPLES`].
        min: usize,
    },
    /// A codebook that cannot be trained (e.g. larger than the number of distinct samples).
    #[error("joint `{joint}`: {error}")]
    Codebook {
        /// The joint.
        joint: String,
        /// The rule.
        error: CodebookError,
    },
    /// The model gives a demonstration's sequence zero probability.
    #[error(
        "{file}: joint `{joint}`: the model gives its symbol sequence ({regions} regions) zero probability ({reason})"
    )]
    ZeroProbability {
        /// The demonstration.
        file: String,
        /// The joint.
        joint: String,
        /// Regions of this demonstration.
        regions: usize,
        /// Why.
        reason: String,
    },
    /// Baum-Welch failed.
    #[error("joint `{joint}`: HMM training failed: {reason}")]
    Hmm {
        /// The joint.
        joint: String,
        /// The HMM's error.
        reason: String,
    },
}

/// Trains a skill from demonstrations; `limits` (from a robot) are checked and kept for clamping.
pub fn train(
    demos: &[Demo],
    config: &LearnConfig,
    limits: Option<&[JointRange]>,
    progress: &mut dyn FnMut(&Progress),
) -> Result<Skill, TrainError> {
    config.validate()?;
    if demos.len() < 2 {
        return Err(TrainError::TooFewDemos { found: demos.len() });
    }
    let first = &demos[0];
    let joints = first.joints().to_vec();
    for demo in &demos[1..] {
        if demo.joints() != joints.as_slice() {
            return Err(TrainError::JointsDiffer {
                file: demo.source().to_string(),
                first: first.source().to_string(),
                expected: joints.clone(),
                found: demo.joints().to_vec(),
            });
        }
    }
    let ranges = joint_ranges(&joints, limits)?;
    if let Some(ranges) = &ranges {
        check_limits(demos, ranges)?;
    }

    // Trimming, with thresholds from the pooled range of each joint and its sensor noise.
    let n = joints.len();
    let pooled_range: Vec<f64> = (0..n)
        .map(|i| {
            let (lo, hi) = demos
                .iter()
                .flat_map(|d| d.q(i))
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &x| {
                    (lo.min(x), hi.max(x))
                });
            hi - lo
        })
        .collect();
    let noise: Vec<f64> = (0..n).map(|i| joint_noise(demos, i)).collect();
    let is_static: Vec<bool> = (0..n)
        .map(|i| {
            smoothed_pooled_range(demos, i)
                <= config.static_range.max(config.static_noise * noise[i])
        })
        .collect();
    let thresholds = trim::thresholds(
        &pooled_range,
        &noise,
        &is_static,
        config.trim_fraction,
        config.trim_noise,
    );
    let mut kept = Vec::with_capacity(demos.len());
    let mut records = Vec::with_capacity(demos.len());
    for demo in demos {
        // (When every joint is static there is no threshold to leave: a constant skill.)
        if thresholds.iter().any(|t| t.is_finite()) && !trim::moves(demo, &thresholds) {
            return Err(TrainError::NeverMoves {
                file: demo.source().to_string(),
            });
        }
        let range = trim::trim_range(demo, &thresholds, config.trim_onset, &noise);
        if range.len() < MIN_SAMPLES {
            return Err(TrainError::TooShortAfterTrim {
                file: demo.source().to_string(),
                kept: range.len(),
                min: MIN_SAMPLES,
            });
        }
        let duration = demo.t()[range.end - 1] - demo.t()[range.start];
        progress(&Progress::Trimmed {
            demo: demo.source().to_string(),
            kept: range.clone(),
            samples: demo.len(),
            duration,
        });
        records.push(DemoRecord {
            source: demo.source().to_string(),
            sha256: demo.sha256(),
            samples: demo.len(),
            trimmed: [range.start, range.end - 1],
            duration,
        });
        kept.push(range);
    }
    let duration = records.iter().map(|r| r.duration).sum::<f64>() / records.len() as f64;

    let mut models = Vec::with_capacity(n);
    let mut landmarks: Landmarks = vec![Vec::new(); demos.len()];
    let max_range = pooled_range.iter().copied().fold(0.0, f64::max);
    // The joints train independently, on as many threads as the machine has (a joint's model is
    // the same whichever thread trains it); their progress is reported in joint order.
    let one = |i: usize, events: &mut dyn FnMut(&Progress)| {
        let range = ranges.as_ref().map(|r| &r[i]);
        train_joint(
            demos,
            &kept,
            i,
            &joints[i],
            is_static[i],
            noise[i],
            config,
            range,
            events,
        )
    };
    let threads = std::thread::available_parallelism()
        .map_or(1, |t| t.get())
        .min(n);
    let here = |i: usize| {
        let mut events = Vec::new();
        let result = one(i, &mut |p| events.push(p.clone()));
        (result, events)
    };
    // Each joint's outcome, in joint order; its progress is reported as soon as it and every
    // joint before it are done.
    let mut trained: Vec<JointOutcome> = Vec::with_capacity(n);
    let mut report = |outcome: JointOutcome, trained: &mut Vec<JointOutcome>| {
        for event in &outcome.1 {
            progress(event);
        }
        trained.push(outcome);
    };
    if threads <= 1 {
        for i in 0..n {
            report(here(i), &mut trained);
        }
    } else {
        let next = std::sync::atomic::AtomicUsize::new(0);
        std::thread::scope(|scope| {
            let (done, finished) = std::sync::mpsc::channel();
            for _ in 0..threads {
                let done = done.clone();
                let (next, here) = (&next, &here);
                scope.spawn(move || {
                    loop {
                        let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                        if i >= n || done.send((i, here(i))).is_err() {
                            break;
                        }
                    }
                });
            }
            drop(done);
            // (A worker that panicked ends the loop early; the scope then re-raises its panic.)
            let mut waiting: Vec<Option<JointOutcome>> = (0..n).map(|_| None).collect();
            for (i, outcome) in finished {
                waiting[i] = Some(outcome);
                while let Some(outcome) = waiting.get_mut(trained.len()).and_then(Option::take) {
                    report(outcome, &mut trained);
                }
            }
        });
    }
    for (i, (result, _)) in trained.into_iter().enumerate() {
        let (model, joint_landmarks) = result?;
        // Landmarks only from joints that move a good part of the most moving joint's range: the
        // key-points of a joint that barely moves are placed by its noise, not by the motion.
        if pooled_range[i] >= LANDMARK_RANGE_FRACTION * max_range {
            for (all, mine) in landmarks.iter_mut().zip(joint_landmarks) {
                all.extend(mine);
            }
        }
        models.push(model);
    }
    if config.generation == Generation::Registered {
        let warps: Vec<Vec<[f64; 2]>> = landmarks.iter().map(|l| register::warp(l)).collect();
        // As many bins as the most detailed joint has knots.
        let bins = models
            .iter()
            .map(|m| m.knots.len())
            .max()
            .unwrap_or(2)
            .max(MIN_REGISTERED_BINS);
        let samples = kept.iter().map(|r| r.len() as f64).sum::<f64>() / kept.len() as f64;
        for (i, model) in models.iter_mut().enumerate() {
            if is_static[i] {
                continue;
            }
            let ends = (model.knots[0][1], model.knots[model.knots.len() - 1][1]);
            let range = ranges.as_ref().map(|r| &r[i]);
            model.knots = register::knots(
                demos,
                &kept,
                &warps,
                i,
                noise_bins(bins, pooled_range[i], noise[i], config.noise_bins),
                ends,
                (
                    MIN_KNOT_SAMPLES / samples,
                    (END_KNOT_SAMPLES / samples).max(END_KNOT_SECONDS / duration),
                ),
            )
            .into_iter()
            .map(|[u, q]| [u, range.map_or(q, |r| r.clamp(q))])
            .collect();
        }
    }
    let entries: usize = models.iter().map(|m| m.hmm.matrix_entries()).sum();
    if entries > MAX_HMM_ENTRIES {
        return Err(TrainError::TooLarge {
            entries,
            max: MAX_HMM_ENTRIES,
        });
    }
    Ok(Skill {
        format_version: FORMAT_VERSION,
        joints,
        duration,
        interpolation: config.interpolation,
        demos: records,
        joint: models,
    })
}

/// The bins of registered generation for a joint that moves `range` (rad) under white noise
/// `sigma` (rad): at most sqrt(`c` range / sigma), at least [`MIN_REGISTERED_BINS`], never more
/// than `bins` (the detail of the most detailed joint). A knot's registered time is uncertain by
/// about sigma / speed, which moves its angle by about sigma whatever the speed; knots h apart in
/// time with errors of sigma make an acceleration of order sigma / h^2 against the motion's range /
/// T^2, so with B = T / h bins the ratio is of order B^2 sigma / range. `c` = 0 turns the cap off.
fn noise_bins(bins: usize, range: f64, sigma: f64, c: f64) -> usize {
    let cap = (c * range / sigma).sqrt();
    if c > 0.0 && cap < bins as f64 {
        (cap as usize).max(MIN_REGISTERED_BINS)
    } else {
        bins
    }
}

/// The robot's range of every demonstrated joint, in the demonstrations' order.
fn joint_ranges(
    joints: &[String],
    limits: Option<&[JointRange]>,
) -> Result<Option<Vec<JointRange>>, TrainError> {
    let Some(limits) = limits else {
        return Ok(None);
    };
    joints
        .iter()
        .map(|name| {
            limits
                .iter()
                .find(|r| &r.name == name)
                .cloned()
                .ok_or_else(|| TrainError::UnknownJoint {
                    joint: name.clone(),
                })
        })
        .collect::<Result<Vec<_>, _>>()
        .map(Some)
}

fn check_limits(demos: &[Demo], ranges: &[JointRange]) -> Result<(), TrainError> {
    for demo in demos {
        for (i, range) in ranges.iter().enumerate() {
            if let Some(l) = demo.q(i).iter().position(|&x| !range.contains(x)) {
                return Err(TrainError::OutsideLimits {
                    file: demo.source().to_string(),
                    location: demo.location(l),
                    joint: range.name.clone(),
                    value: demo.q(i)[l],
                    lower: range.lower,
                    upper: range.upper,
                    degrees: demo.q(i).iter().all(|&x| range.contains(x.to_radians())),
                });
            }
        }
    }
    Ok(())
}

/// Posterior-weighted sums of one state.
#[derive(Default, Clone)]
struct Accumulator {
    w: f64,
    angle: f64,
    angle2: f64,
    time: f64,
    dwell: f64,
}

/// One joint's training: its model and landmarks (or why not), and its progress reports.
type JointOutcome = (Result<(JointModel, Landmarks), TrainError>, Vec<Progress>);

#[allow(clippy::too_many_arguments)]
fn train_joint(
    demos: &[Demo],
    kept: &[Range<usize>],
    i: usize,
    name: &str,
    is_static: bool,
    noise: f64,
    config: &LearnConfig,
    range: Option<&JointRange>,
    progress: &mut dyn FnMut(&Progress),
) -> Result<(JointModel, Landmarks), TrainError> {
    let codebook_error = |error| TrainError::Codebook {
        joint: name.to_string(),
        error,
    };
    let pooled: Vec<f64> = demos
        .iter()
        .zip(kept)
        .flat_map(|(d, r)| d.q(i)[r.clone()].iter().copied())
        .collect();
    let samples = Samples::new(pooled);
    let (codebook, report) = if is_static {
        codebook::lloyd(&samples, 1, config.lloyd_tolerance, 1)
    } else if let Some(size) = config.codebook_size {
        codebook::lloyd(
            &samples,
            size,
            config.lloyd_tolerance,
            config.lloyd_max_iterations,
        )
    } else {
        codebook::choose_size(
            &samples,
            config.codebook_rms_fraction,
            config.codebook_max_size,
            config.lloyd_tolerance,
            config.lloyd_max_iterations,
        )
    }
    .map_err(codebook_error)?;
    progress(&Progress::Codebook {
        joint: name.to_string(),
        size: codebook.len(),
        distortion: report.distortion,
        iterations: report.iterations,
        is_static,
    });

    let hysteresis = Hysteresis {
        fraction: config.hysteresis,
        margin: config.hysteresis_noise * noise,
    };
    let points: Vec<Vec<KeyPoint>> = demos
        .iter()
        .zip(kept)
        .map(|(d, r)| {
            keypoints::key_points(
                &codebook,
                &d.t()[r.clone()],
                &d.q(i)[r.clone()],
                rest_postures(d, r, i),
                hysteresis,
                config,
            )
        })
        .collect();
    let regions: Vec<usize> = points.iter().map(Vec::len).collect();
    progress(&Progress::Regions {
        joint: name.to_string(),
        per_demo: regions.clone(),
        noise,
    });
    let sequences: Vec<Vec<usize>> = points
        .iter()
        .map(|p| p.iter().map(|k| k.symbol).collect())
        .collect();

    // N_s = median regions (METHOD.md). A left-right model with band b needs 1 + ceil((N - 1) / b)
    // observations. Real demonstrations of a joint that moves little disagree widely in their
    // region counts (55 against a median of 121 on a 10-demonstration exo4 set): then N_s is
    // capped at what the demonstration with the fewest regions can traverse. A demonstration with
    // fewer than [`MIN_REGION_RATIO`] of the median over the same span is refused.
    let median_regions = median(&regions);
    let fewest = regions.iter().copied().min().unwrap_or(1).max(1);
    // At most MAX_STATES, which a skill file may hold (a left-right model with fewer states
    // than regions is still well defined: regions share states).
    let n_states = median_regions
        .min(1 + config.band * (fewest - 1))
        .min(MAX_STATES);
    // The span of a demonstration's key-point angles: covering the same span as the others with
    // far fewer regions is a different motion (fewer swings); a demonstration in which this joint
    // barely moves has few regions and a small span, and is fine.
    let spans: Vec<f64> = points
        .iter()
        .map(|p| {
            let (lo, hi) = p
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), k| {
                    (lo.min(k.angle), hi.max(k.angle))
                });
            (hi - lo).max(0.0)
        })
        .collect();
    let median_span = {
        let mut v = spans.clone();
        v.sort_unstable_by(f64::total_cmp);
        0.5 * (v[(v.len() - 1) / 2] + v[v.len() / 2])
    };
    for (r, seq) in sequences.iter().enumerate() {
        if (seq.len() as f64) < MIN_REGION_RATIO * median_regions as f64
            && spans[r] >= 0.5 * median_span
        {
            return Err(TrainError::ZeroProbability {
                file: demos[r].source().to_string(),
                joint: name.to_string(),
                regions: seq.len(),
                reason: format!(
                    "fewer than {MIN_REGION_RATIO:.2} of the median {median_regions} regions over the same range of angles: a different motion"
                ),
            });
        }
    }
    let seed = sequences
        .iter()
        .min_by_key(|s| s.len().abs_diff(n_states))
        .map(Vec::as_slice)
        .unwrap_or(&[]);
    let hmm_error = |reason: String| TrainError::Hmm {
        joint: name.to_string(),
        reason,
    };
    let mut model = Hmm::left_right(n_states, codebook.len(), config.band, seed)
        .map_err(|e| hmm_error(e.to_string()))?;
    let options = FitOptions {
        max_iterations: config.hmm_max_iterations,
        tolerance: Some(config.hmm_tolerance),
        b_floor: Some(config.hmm_b_floor),
    };
    let fit = hmm::fit(&mut model, &sequences, &options).map_err(|e| match e {
        hmm::FitError::Sequence { index, source } => TrainError::ZeroProbability {
            file: demos[index].source().to_string(),
            joint: name.to_string(),
            regions: sequences[index].len(),
            reason: source.to_string(),
        },
        other => hmm_error(other.to_string()),
    })?;
    progress(&Progress::Hmm {
        joint: name.to_string(),
        states: n_states,
        iterations: fit.iterations,
        log_likelihood: fit.log_likelihoods.last().copied().unwrap_or(f64::NAN),
        converged: fit.converged,
    });

    let mut acc = vec![Accumulator::default(); n_states];
    // Per demonstration: (key-point time, most likely state, timing weight) for registration.
    let mut decoded: Vec<Vec<(f64, usize, f64)>> = Vec::with_capacity(demos.len());
    for (r, (seq, pts)) in sequences.iter().zip(&points).enumerate() {
        let post = hmm::posteriors(&model, seq).map_err(|e| TrainError::ZeroProbability {
            file: demos[r].source().to_string(),
            joint: name.to_string(),
            regions: seq.len(),
            reason: e.to_string(),
        })?;
        let period = 1.0 / (kept[r].len().max(2) - 1) as f64;
        decoded.push(
            pts.iter()
                .enumerate()
                .map(|(k, point)| {
                    let best = (0..n_states)
                        .max_by(|&u, &v| post.gamma[k][u].total_cmp(&post.gamma[k][v]))
                        .unwrap_or(0);
                    (point.time, best, timing_weight(pts, k, noise, period))
                })
                .collect(),
        );
        for (k, point) in pts.iter().enumerate() {
            for (j, a) in acc.iter_mut().enumerate() {
                let g = post.gamma[k][j];
                a.w += g;
                a.angle += g * point.angle;
                a.angle2 += g * point.angle * point.angle;
                a.time += g * point.time;
                a.dwell += g * point.dwell;
            }
        }
    }
    let m = demos.len() as f64;
    let states: Vec<StateOutput> = acc
        .iter()
        .enumerate()
        .map(|(j, a)| {
            let w = a.w.max(f64::MIN_POSITIVE);
            let mu = a.angle / w;
            let best = (0..codebook.len())
                .max_by(|&u, &v| model.b(j, u).total_cmp(&model.b(j, v)))
                .unwrap_or(0);
            StateOutput {
                mu,
                tau: a.time / w,
                dwell: a.dwell / w,
                variance: (a.angle2 / w - mu * mu).max(0.0),
                occupancy: a.w / m,
                codeword: codebook.codewords()[best],
            }
        })
        .collect();

    let start = mean(
        demos
            .iter()
            .zip(kept)
            .map(|(d, r)| rest_postures(d, r, i).0),
    );
    let end = mean(
        demos
            .iter()
            .zip(kept)
            .map(|(d, r)| rest_postures(d, r, i).1),
    );
    let knots = if is_static {
        // Exactly constant: the one codeword at both ends, nothing in between.
        let c = codebook.codewords()[0];
        vec![[0.0, c], [1.0, c]]
    } else {
        let samples = kept.iter().map(|r| r.len() as f64).sum::<f64>() / kept.len() as f64;
        knots(
            &states,
            start,
            end,
            MIN_KNOT_SAMPLES / samples,
            config,
            range,
        )
    };
    let landmarks = if is_static {
        vec![Vec::new(); demos.len()]
    } else {
        decoded
            .iter()
            .map(|d| {
                d.iter()
                    .filter(|&&(_, j, _)| states[j].occupancy >= config.min_occupancy)
                    .map(|&(x, j, w)| [x, states[j].tau, w])
                    .collect()
            })
            .collect()
    };
    let model = JointModel {
        name: name.to_string(),
        lower: range.map(|r| r.lower),
        upper: range.map(|r| r.upper),
        distortion: report.distortion,
        codebook,
        regions,
        hysteresis_margin: hysteresis.margin,
        hmm: model,
        states,
        knots,
    };
    Ok((model, landmarks))
}

/// How precisely key-point `k` of `points` is placed in time, as an inverse variance (1 /
/// normalised time^2): the noise `sigma` shifts a crossing by about sigma / |speed|, and the
/// sampling `period` (normalised) by up to a period. The speed is the slope of the key-point
/// angles around `k`. A joint moving slowly, or barely, gives landmarks that its noise places,
/// which would otherwise pull the shared warp of the fast joints apart.
fn timing_weight(points: &[KeyPoint], k: usize, sigma: f64, period: f64) -> f64 {
    let (a, b) = (k.saturating_sub(1), (k + 1).min(points.len() - 1));
    let dt = points[b].time - points[a].time;
    let dq = (points[b].angle - points[a].angle).abs();
    let speed = if dt > 0.0 { dq / dt } else { f64::INFINITY };
    let spread = sigma / speed;
    1.0 / (spread * spread + period * period / 12.0)
}

/// Knots: (0, start), (tau_j, value_j) of the states with non-negligible occupancy in state order,
/// (1, end). State times that go backwards (a state whose key-points disagree) are pooled with
/// their neighbours (pool-adjacent-violators, weighted by occupancy: each pooled block becomes
/// one knot at its weighted mean time and angle), so one bad state costs one knot, not all the
/// knots it overtakes. Knots closer than `min_gap` (normalised time) are merged the same way, and
/// one within `min_gap` of either end is dropped.
fn knots(
    states: &[StateOutput],
    start: f64,
    end: f64,
    min_gap: f64,
    config: &LearnConfig,
    range: Option<&JointRange>,
) -> Vec<[f64; 2]> {
    let clamp = |q: f64| range.map_or(q, |r| r.clamp(q));
    // Blocks of (weight, weighted time, weighted angle).
    let mut blocks: Vec<(f64, f64, f64)> = Vec::with_capacity(states.len());
    for s in states
        .iter()
        .filter(|s| s.occupancy >= config.min_occupancy)
    {
        let value = match config.state_value {
            StateValue::Mean => s.mu,
            StateValue::Codeword => s.codeword,
        };
        let w = s.occupancy;
        blocks.push((w, w * s.tau, w * value));
        while blocks.len() > 1 {
            let (w1, t1, v1) = blocks[blocks.len() - 1];
            let (w0, t0, v0) = blocks[blocks.len() - 2];
            if t1 / w1 >= t0 / w0 + min_gap {
                break;
            }
            blocks.pop();
            let merged = blocks.len() - 1;
            blocks[merged] = (w0 + w1, t0 + t1, v0 + v1);
        }
    }
    let mut knots = vec![[0.0, clamp(start)]];
    for (w, t, v) in blocks {
        let tau = t / w;
        if tau >= min_gap && tau <= 1.0 - min_gap {
            knots.push([tau, clamp(v / w)]);
        }
    }
    knots.push([1.0, clamp(end)]);
    knots
}

/// Samples averaged for a rest posture.
const REST_SAMPLES: usize = 50;

/// The postures joint `i` of `demo` starts and ends in: the means of the first and of the last
/// (up to [`REST_SAMPLES`]) samples of the resting head and tail that trimming removed (the first
/// and last sample when there is no rest). `kept` is the trimmed range.
pub fn rest_postures(demo: &Demo, kept: &Range<usize>, i: usize) -> (f64, f64) {
    let q = demo.q(i);
    let n = q.len();
    let head = kept.start.clamp(1, REST_SAMPLES);
    let tail = (n - kept.end).clamp(1, REST_SAMPLES);
    (
        mean(q[..head].iter().copied()),
        mean(q[n - tail..].iter().copied()),
    )
}

/// The sensor's white noise on joint `i` (rad): the median over the demonstrations of
/// [`noise::white_noise`] (robust to one demonstration recorded differently).
fn joint_noise(demos: &[Demo], i: usize) -> f64 {
    let mut v: Vec<f64> = demos.iter().map(|d| noise::white_noise(d.q(i))).collect();
    v.sort_unstable_by(f64::total_cmp);
    let m = v.len();
    0.5 * (v[(m - 1) / 2] + v[m / 2])
}

/// The range of joint `i` over all demonstrations after a moving mean of
/// [`noise::SMOOTHING_SECONDS`]: what the joint moves, not what its noise spreads.
fn smoothed_pooled_range(demos: &[Demo], i: usize) -> f64 {
    let (lo, hi) = demos
        .iter()
        .map(|d| noise::smoothed_range(d.q(i), noise::window(d.t(), noise::SMOOTHING_SECONDS)))
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), (a, b)| {
            (lo.min(a), hi.max(b))
        });
    hi - lo
}

fn mean(values: impl Iterator<Item = f64>) -> f64 {
    let (sum, count) = values.fold((0.0, 0usize), |(s, c), x| (s + x, c + 1));
    sum / count.max(1) as f64
}

/// Median of counts (the mean of the two middle ones, rounded up, for an even number).
fn median(values: &[usize]) -> usize {
    let mut v = values.to_vec();
    v.sort_unstable();
    let m = v.len();
    (v[(m - 1) / 2] + v[m / 2]).div_ceil(2).max(1)
}

impl std::fmt::Display for Progress {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Progress::Trimmed {
                demo,
                kept,
                samples,
                duration,
            } => write!(
                f,
                "{demo}: kept samples {}..={} of {samples} ({duration:.3} s)",
                kept.start,
                kept.end - 1
            ),
            Progress::Codebook {
                joint,
                size,
                distortion,
                iterations,
                is_static,
            } => {
                write!(
                    f,
                    "joint {joint}: codebook of {size}, distortion {distortion:.3e} rad^2 (RMS {:.2e} rad), {iterations} Lloyd iterations",
                    distortion.sqrt()
                )?;
                if *is_static {
                    write!(f, " (never moves: constant trajectory)")?;
                }
                Ok(())
            }
            Progress::Regions {
                joint,
                per_demo,
                noise,
            } => write!(
                f,
                "joint {joint}: regions per demonstration {per_demo:?} (noise {noise:.1e} rad)"
            ),
            Progress::Hmm {
                joint,
                states,
                iterations,
                log_likelihood,
                converged,
            } => write!(
                f,
                "joint {joint}: {states} states, {iterations} Baum-Welch iterations, log-likelihood {log_likelihood:.6} ({})",
                if *converged {
                    "converged"
                } else {
                    "iteration limit"
                }
            ),
        }
    }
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

    #[test]
    fn states_are_capped_where_a_skill_file_can_hold_them() {
        // 24 swings over a 64-codeword codebook: about 3000 regions a demonstration, more than
        // MAX_STATES. The models are capped there, and the skill written reads back.
        let demo = |name: &str, cycles: f64, samples: usize| {
            let t: Vec<f64> = (0..samples).map(|l| l as f64 * 1e-3).collect();
            let q: Vec<f64> = (0..samples)
                .map(|l| (std::f64::consts::TAU * cycles * l as f64 / (samples - 1) as f64).sin())
                .collect();
            Demo::new(name, vec!["j".to_string()], t, vec![q]).unwrap()
        };
        let demos = [demo("a", 24.0, 12_000), demo("b", 24.0, 13_000)];
        let config = LearnConfig {
            codebook_size: Some(64),
            hmm_max_iterations: 3,
            ..LearnConfig::default()
        };
        let skill = train(&demos, &config, None, &mut |_| {}).unwrap();
        let n = skill.joint[0].hmm.n_states();
        assert_eq!(n, MAX_STATES);
        let text = skill.to_toml_string().unwrap();
        assert_eq!(Skill::from_toml_str(&text, "capped").unwrap(), skill);

        // As many copies of the joint as pass MAX_HMM_ENTRIES: refused at the copy that
        // passes it, before any further matrix is built.
        let per_joint = skill.joint[0].hmm.matrix_entries();
        let copies = MAX_HMM_ENTRIES / per_joint + 1;
        let at = text.find("[[joint]]").unwrap();
        let names: Vec<String> = (0..copies).map(|k| format!("\"j{k}\"")).collect();
        let mut many = text[..at].replace(
            "joints = [\"j\"]",
            &format!("joints = [{}]", names.join(", ")),
        );
        for k in 0..copies {
            many.push_str(&text[at..].replace("name = \"j\"", &format!("name = \"j{k}\"")));
        }
        let e = Skill::from_toml_str(&many, "many").unwrap_err().to_string();
        let last = copies - 1;
        assert!(
            e.contains(&format!(
                "joint[{last}] (`j{last}`): the HMMs up to it hold {} matrix entries, more than the {} a skill may have",
                copies * per_joint,
                MAX_HMM_ENTRIES
            )),
            "{e}"
        );
    }

    #[test]
    fn noise_caps_the_registered_bins() {
        // 1 rad under 5 mrad: sqrt(5 * 200) = 31.6 bins; under 0.1 mrad sqrt(50 000) = 223.
        assert_eq!(noise_bins(100, 1.0, 5e-3, 5.0), 31);
        assert_eq!(noise_bins(100, 1.0, 1e-4, 5.0), 100);
        // Never below the floor, never capped without noise or with the cap off.
        assert_eq!(noise_bins(100, 1e-3, 5e-3, 5.0), MIN_REGISTERED_BINS);
        assert_eq!(noise_bins(100, 1.0, 0.0, 5.0), 100);
        assert_eq!(noise_bins(100, 1.0, 5e-3, 0.0), 100);
    }

    #[test]
    fn close_knots_are_merged_and_ends_kept_clear() {
        let states = [
            state(0.001, 0.5, 1.0), // too close to the start
            state(0.3, 1.0, 1.0),
            state(0.305, 3.0, 3.0), // merged with the previous
            state(0.6, 4.0, 1.0),
        ];
        let k = knots(&states, 0.0, 7.0, 0.01, &LearnConfig::default(), None);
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
        let k = knots(&states, 0.0, 7.0, 1e-4, &LearnConfig::default(), None);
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
}

//! Training, the learner's recipe (docs/method.md): check, measure, trim; per joint quantise, find
//! the key-points, fit the HMM, compute the auxiliary outputs and their knots; then register, for
//! the knots of one time warp per demonstration shared by all joints.

use std::ops::Range;

use super::auxiliary;
use super::caps::{MAX_HMM_ENTRIES, MAX_STATES};
use super::codebook::{self, Codebook, CodebookError, LloydReport, Samples};
use super::config::{ConfigError, Generation, LearnConfig};
use super::demo::{Demo, Location, MIN_SAMPLES};
use super::hmm::{self, FitOptions, FitReport, Hmm, Posteriors};
use super::keypoints::{self, Hysteresis, KeyPoint};
use super::knots::{self, KnotGaps};
use super::limits::JointRange;
use super::noise::JointSignal;
use super::phase::PhaseTable;
use super::register::{self, Aligned, LANDMARK_RANGE_FRACTION, Landmark};
use super::skill::{DemoRecord, FORMAT_VERSION, JointModel, Skill};
use super::stats::{mean, median, median_count};
use super::trim::{self, Rests};

/// A demonstration with fewer regions than this fraction of the median, on any joint, is refused.
const MIN_REGION_RATIO: f64 = 1.0 / 3.0;

/// Steps of training per joint: its codebook, its regions, its HMM.
const STEPS_PER_JOINT: usize = 3;

/// What training reports as it goes: the step just done, and how many of how many are done.
#[derive(Debug, Clone, PartialEq)]
pub struct Progress {
    /// Steps done, this one included.
    pub done: usize,
    /// The steps of a training that succeeds: one per demonstration and three per joint.
    pub total: usize,
    /// The step just done.
    pub step: Step,
}

impl Progress {
    /// The fraction of the steps done, in (0, 1].
    pub fn fraction(&self) -> f64 {
        self.done as f64 / self.total as f64
    }
}

/// One step of training.
#[derive(Debug, Clone, PartialEq)]
pub enum Step {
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
#[non_exhaustive]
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
/// The joints train on up to `threads` threads (1: all on the calling thread); the skill is the
/// same whatever the number.
pub fn train(
    demos: &[Demo],
    config: &LearnConfig,
    limits: Option<&[JointRange]>,
    threads: usize,
    progress: &mut dyn FnMut(&Progress),
) -> Result<Skill, TrainError> {
    config.validate()?;
    let joints = same_joints(demos)?;
    let ranges = joint_ranges(&joints, limits)?;
    if let Some(ranges) = &ranges {
        check_limits(demos, ranges)?;
    }
    let mut signals: Vec<JointSignal> = Vec::with_capacity(joints.len());
    in_order(
        joints.len(),
        threads,
        |i| JointSignal::measure(demos, i, config.static_range, config.static_noise),
        |signal| signals.push(signal),
    );
    let total = demos.len() + STEPS_PER_JOINT * joints.len();
    let mut done = 0;
    let mut report = |step: Step| {
        done += 1;
        progress(&Progress { done, total, step });
    };
    let mut trimmed = trim_rests(demos, &signals, config, &mut report)?;
    let duration = trimmed.mean_duration();
    let cx = Context {
        demos,
        gaps: KnotGaps::new(trimmed.mean_samples(), duration),
        kept: trimmed.kept,
        config,
    };
    let jobs: Vec<JointJob> = joints
        .iter()
        .enumerate()
        .map(|(index, name)| JointJob {
            cx: &cx,
            index,
            name,
            signal: signals[index],
            range: ranges.as_ref().map(|r| &r[index]),
        })
        .collect();
    let (trained, hashes) = train_joints(&jobs, demos, threads, &mut report)?;
    for (record, sha256) in trimmed.records.iter_mut().zip(hashes) {
        record.sha256 = sha256;
    }
    let phase = PhaseTable::measure(demos, &cx.kept);
    let models = match config.generation {
        Generation::States => trained.into_iter().map(|joint| joint.model).collect(),
        Generation::Registered => register(&cx, &jobs, trained, threads),
    };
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
        demos: trimmed.records,
        joint: models,
        phase: Some(phase),
        // The caller that times the training records it (the result stays reproducible).
        training: None,
    })
}

/// Stage 0, checking: at least two demonstrations, all with the first's joints in its order
/// (their names, returned).
fn same_joints(demos: &[Demo]) -> Result<Vec<String>, TrainError> {
    let [first, rest @ ..] = demos else {
        return Err(TrainError::TooFewDemos { found: 0 });
    };
    if rest.is_empty() {
        return Err(TrainError::TooFewDemos { found: 1 });
    }
    let joints = first.joints().to_vec();
    for demo in rest {
        if demo.joints() != joints.as_slice() {
            return Err(TrainError::JointsDiffer {
                file: demo.source().to_string(),
                first: first.source().to_string(),
                expected: joints.clone(),
                found: demo.joints().to_vec(),
            });
        }
    }
    Ok(joints)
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

/// Every angle of every demonstration within its joint's range.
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

/// The demonstrations with their rests trimmed: the samples kept and what the skill records.
struct Trimmed {
    kept: Vec<Range<usize>>,
    records: Vec<DemoRecord>,
}

impl Trimmed {
    /// The mean number of kept samples.
    fn mean_samples(&self) -> f64 {
        self.kept.iter().map(|r| r.len() as f64).sum::<f64>() / self.kept.len() as f64
    }

    /// The mean trimmed duration (s).
    fn mean_duration(&self) -> f64 {
        self.records.iter().map(|r| r.duration).sum::<f64>() / self.records.len() as f64
    }
}

/// Stage 2, trimming: each demonstration's resting head and tail, with thresholds from the pooled
/// range of each joint and its sensor noise.
fn trim_rests(
    demos: &[Demo],
    signals: &[JointSignal],
    config: &LearnConfig,
    progress: &mut dyn FnMut(Step),
) -> Result<Trimmed, TrainError> {
    let thresholds = trim::thresholds(signals, config.trim_fraction, config.trim_noise);
    let mut trimmed = Trimmed {
        kept: Vec::with_capacity(demos.len()),
        records: Vec::with_capacity(demos.len()),
    };
    for demo in demos {
        // (When every joint is static there is no threshold to leave: a constant skill.)
        if thresholds.iter().any(|t| t.is_finite()) && !trim::moves(demo, &thresholds) {
            return Err(TrainError::NeverMoves {
                file: demo.source().to_string(),
            });
        }
        let range = trim::trim_range(demo, &thresholds, config.trim_onset, signals);
        if range.len() < MIN_SAMPLES {
            return Err(TrainError::TooShortAfterTrim {
                file: demo.source().to_string(),
                kept: range.len(),
                min: MIN_SAMPLES,
            });
        }
        let duration = demo.t()[range.end - 1] - demo.t()[range.start];
        progress(Step::Trimmed {
            demo: demo.source().to_string(),
            kept: range.clone(),
            samples: demo.len(),
            duration,
        });
        trimmed.records.push(DemoRecord {
            source: demo.source().to_string(),
            // Hashed beside the joints' training (train_joints).
            sha256: String::new(),
            samples: demo.len(),
            trimmed: [range.start, range.end - 1],
            duration,
        });
        trimmed.kept.push(range);
    }
    Ok(trimmed)
}

/// What every stage after trimming reads.
struct Context<'a> {
    demos: &'a [Demo],
    /// Each demonstration's kept samples.
    kept: Vec<Range<usize>>,
    config: &'a LearnConfig,
    gaps: KnotGaps,
}

/// One joint's training.
struct JointJob<'a> {
    cx: &'a Context<'a>,
    index: usize,
    name: &'a str,
    signal: JointSignal,
    /// The robot's range of the joint, when a robot was given.
    range: Option<&'a JointRange>,
}

impl JointJob<'_> {
    /// A demonstration's symbol sequence (`regions` long) has probability zero, for `reason`.
    fn zero_probability(&self, demo: usize, regions: usize, reason: String) -> TrainError {
        TrainError::ZeroProbability {
            file: self.cx.demos[demo].source().to_string(),
            joint: self.name.to_string(),
            regions,
            reason,
        }
    }
}

/// A joint trained: its model, and per demonstration the landmarks it gives registration.
struct TrainedJoint {
    model: JointModel,
    landmarks: Vec<Vec<Landmark>>,
}

/// One job of [`train_joints`]: a joint's training and the progress it reported (to be passed
/// on in joint order), or a demonstration's SHA-256.
enum Outcome {
    Joint {
        result: Box<Result<TrainedJoint, TrainError>>,
        steps: Vec<Step>,
    },
    Hash(String),
}

/// Trains the joints independently on up to `threads` threads (a joint's model is the same
/// whichever thread trains it), their progress reported in joint order; the same threads then
/// hash each demonstration (`Demo::sha256`, returned in their order).
fn train_joints(
    jobs: &[JointJob],
    demos: &[Demo],
    threads: usize,
    progress: &mut dyn FnMut(Step),
) -> Result<(Vec<TrainedJoint>, Vec<String>), TrainError> {
    let mut trained = Vec::with_capacity(jobs.len());
    let mut hashes = Vec::with_capacity(demos.len());
    in_order(
        jobs.len() + demos.len(),
        threads,
        |i| match jobs.get(i) {
            Some(job) => {
                let mut steps = Vec::new();
                let result = train_joint(job, &mut |step| steps.push(step));
                Outcome::Joint {
                    result: Box::new(result),
                    steps,
                }
            }
            None => Outcome::Hash(demos[i - jobs.len()].sha256()),
        },
        |outcome| match outcome {
            Outcome::Joint { result, steps } => {
                steps.into_iter().for_each(&mut *progress);
                trained.push(*result);
            }
            Outcome::Hash(sha256) => hashes.push(sha256),
        },
    );
    Ok((trained.into_iter().collect::<Result<_, _>>()?, hashes))
}

/// Runs `work(i)` for every i below `count` on up to `threads` threads, and hands the results to
/// `deliver` in the order of i, each as soon as it and every one before it are done.
fn in_order<T: Send>(
    count: usize,
    threads: usize,
    work: impl Fn(usize) -> T + Sync,
    mut deliver: impl FnMut(T),
) {
    if threads.min(count) <= 1 {
        (0..count).for_each(|i| deliver(work(i)));
        return;
    }
    let next = std::sync::atomic::AtomicUsize::new(0);
    std::thread::scope(|scope| {
        let (done, finished) = std::sync::mpsc::channel();
        for _ in 0..threads.min(count) {
            let done = done.clone();
            let (next, work) = (&next, &work);
            scope.spawn(move || {
                loop {
                    let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                    if i >= count || done.send((i, work(i))).is_err() {
                        break;
                    }
                }
            });
        }
        drop(done);
        // (A worker that panicked ends the loop early; the scope then re-raises its panic.)
        let mut waiting: Vec<Option<T>> = (0..count).map(|_| None).collect();
        let mut delivered = 0;
        for (i, result) in finished {
            waiting[i] = Some(result);
            while let Some(result) = waiting.get_mut(delivered).and_then(Option::take) {
                deliver(result);
                delivered += 1;
            }
        }
    });
}

/// One joint, stage by stage: quantise, key-points, HMM, auxiliary outputs (6), knots (7) and the
/// landmarks registration needs.
fn train_joint(job: &JointJob, progress: &mut dyn FnMut(Step)) -> Result<TrainedJoint, TrainError> {
    let config = job.cx.config;
    let (codebook, lloyd) = quantise(job)?;
    progress(Step::Codebook {
        joint: job.name.to_string(),
        size: codebook.len(),
        distortion: lloyd.distortion,
        iterations: lloyd.iterations,
        is_static: job.signal.is_static,
    });

    let rests: Vec<Rests> = (job.cx.demos.iter().zip(&job.cx.kept))
        .map(|(d, r)| trim::rest_postures(d, r, job.index))
        .collect();
    let hysteresis = Hysteresis {
        fraction: config.hysteresis,
        margin: config.hysteresis_noise * job.signal.noise,
    };
    let points = find_key_points(job, &codebook, &rests, hysteresis);
    let regions: Vec<usize> = points.iter().map(Vec::len).collect();
    progress(Step::Regions {
        joint: job.name.to_string(),
        per_demo: regions.clone(),
        noise: job.signal.noise,
    });

    let sequences: Vec<Vec<usize>> = points
        .iter()
        .map(|p| p.iter().map(|k| k.symbol).collect())
        .collect();
    let n_states = state_count(job, &points)?;
    let fitted = fit_hmm(job, n_states, codebook.len(), &sequences)?;
    progress(Step::Hmm {
        joint: job.name.to_string(),
        states: n_states,
        iterations: fitted.report.iterations,
        log_likelihood: fitted
            .report
            .log_likelihoods
            .last()
            .copied()
            .unwrap_or(f64::NAN),
        converged: fitted.report.converged,
    });

    let posteriors = posteriors(job, &fitted.hmm, &sequences)?;
    let states = auxiliary::state_outputs(&fitted.hmm, &codebook, &points, &posteriors);
    let demos = job.cx.demos.len();
    let (knots, landmarks) = if job.signal.is_static {
        // Exactly constant: the one codeword at both ends, nothing in between.
        let c = codebook.codewords()[0];
        (vec![[0.0, c], [1.0, c]], vec![Vec::new(); demos])
    } else {
        let mean_rests = Rests {
            start: mean(rests.iter().map(|r| r.start)),
            end: mean(rests.iter().map(|r| r.end)),
        };
        let knots = knots::state_knots(&states, mean_rests, job.cx.gaps.min, config, job.range);
        let landmarks = (points.iter().zip(&posteriors).zip(&job.cx.kept))
            .map(|((pts, post), kept)| {
                let period = 1.0 / (kept.len().max(2) - 1) as f64;
                let sigma = job.signal.noise;
                register::landmarks(pts, post, &states, config.min_occupancy, sigma, period)
            })
            .collect();
        (knots, landmarks)
    };
    // A continuous joint's range is unbounded: its skill has no limits to clamp to.
    let bounded = job.range.filter(|r| r.is_bounded());
    let model = JointModel {
        name: job.name.to_string(),
        lower: bounded.map(|r| r.lower),
        upper: bounded.map(|r| r.upper),
        distortion: lloyd.distortion,
        codebook,
        regions,
        hysteresis_margin: hysteresis.margin,
        hmm: fitted.hmm,
        states,
        knots,
    };
    Ok(TrainedJoint { model, landmarks })
}

/// Stage 3, quantisation: the joint's codebook over its kept samples of all demonstrations (one
/// codeword for a joint that never moves; else the configured size or the RMS-fraction rule).
fn quantise(job: &JointJob) -> Result<(Codebook, LloydReport), TrainError> {
    let config = job.cx.config;
    let pooled: Vec<f64> = (job.cx.demos.iter().zip(&job.cx.kept))
        .flat_map(|(d, r)| d.q(job.index)[r.clone()].iter().copied())
        .collect();
    let samples = Samples::new(pooled);
    if job.signal.is_static {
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
    .map_err(|error| TrainError::Codebook {
        joint: job.name.to_string(),
        error,
    })
}

/// Stage 4, key-points: every demonstration's regions of the joint, between its rests.
fn find_key_points(
    job: &JointJob,
    codebook: &Codebook,
    rests: &[Rests],
    hysteresis: Hysteresis,
) -> Vec<Vec<KeyPoint>> {
    (job.cx.demos.iter().zip(&job.cx.kept).zip(rests))
        .map(|((d, r), &rests)| {
            keypoints::key_points(
                codebook,
                &d.t()[r.clone()],
                &d.q(job.index)[r.clone()],
                rests,
                hysteresis,
                job.cx.config,
            )
        })
        .collect()
}

/// The number of states: the median number of regions, capped at what the demonstration with the
/// fewest can traverse and at [`MAX_STATES`]; a demonstration with fewer than [`MIN_REGION_RATIO`]
/// of the median regions over the same span of angles is a different motion, refused.
fn state_count(job: &JointJob, points: &[Vec<KeyPoint>]) -> Result<usize, TrainError> {
    let regions: Vec<usize> = points.iter().map(Vec::len).collect();
    let median_regions = median_count(&regions);
    let fewest = regions.iter().copied().min().unwrap_or(1).max(1);
    // (A left-right model with fewer states than regions is still well defined: regions share
    // states.)
    let n_states = median_regions
        .min(1 + job.cx.config.band * (fewest - 1))
        .min(MAX_STATES);
    // Covering the same span as the others with far fewer regions is a different motion (fewer
    // swings); a demonstration in which this joint barely moves has few regions and a small span,
    // and is fine.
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
    let median_span = median(&mut spans.clone());
    for (r, &count) in regions.iter().enumerate() {
        if (count as f64) < MIN_REGION_RATIO * median_regions as f64
            && spans[r] >= 0.5 * median_span
        {
            return Err(job.zero_probability(
                r,
                count,
                format!(
                    "fewer than {MIN_REGION_RATIO:.2} of the median {median_regions} regions over the same range of angles: a different motion"
                ),
            ));
        }
    }
    Ok(n_states)
}

/// A fitted HMM and how the fit went.
struct Fitted {
    hmm: Hmm,
    report: FitReport,
}

/// Stage 5, the HMM: a left-right model of `n_states`, B seeded from the sequence whose length is
/// closest, fitted to every demonstration's sequence by Baum-Welch.
fn fit_hmm(
    job: &JointJob,
    n_states: usize,
    n_symbols: usize,
    sequences: &[Vec<usize>],
) -> Result<Fitted, TrainError> {
    let config = job.cx.config;
    let hmm_error = |reason: String| TrainError::Hmm {
        joint: job.name.to_string(),
        reason,
    };
    let seed = sequences
        .iter()
        .min_by_key(|s| s.len().abs_diff(n_states))
        .map(Vec::as_slice)
        .unwrap_or(&[]);
    let mut hmm = Hmm::left_right(n_states, n_symbols, config.band, seed)
        .map_err(|e| hmm_error(e.to_string()))?;
    let options = FitOptions {
        max_iterations: config.hmm_max_iterations,
        tolerance: Some(config.hmm_tolerance),
        b_floor: Some(config.hmm_b_floor),
    };
    let report = hmm::fit(&mut hmm, sequences, &options).map_err(|e| match e {
        hmm::FitError::Sequence { index, source } => {
            job.zero_probability(index, sequences[index].len(), source.to_string())
        }
        other => hmm_error(other.to_string()),
    })?;
    Ok(Fitted { hmm, report })
}

/// The state posteriors of every demonstration's sequence under the fitted model.
fn posteriors(
    job: &JointJob,
    hmm: &Hmm,
    sequences: &[Vec<usize>],
) -> Result<Vec<Posteriors>, TrainError> {
    (sequences.iter().enumerate())
        .map(|(r, seq)| {
            hmm::posteriors(hmm, seq).map_err(|e| job.zero_probability(r, seq.len(), e.to_string()))
        })
        .collect()
}

/// Stage 8, registration: one time warp per demonstration through the landmarks of the joints
/// moving at least [`LANDMARK_RANGE_FRACTION`] of the largest range, and every moving joint's
/// knots from the warped demonstrations; demonstrations and joints on up to `threads` threads.
fn register(
    cx: &Context,
    jobs: &[JointJob],
    trained: Vec<TrainedJoint>,
    threads: usize,
) -> Vec<JointModel> {
    let max_range = jobs.iter().map(|j| j.signal.range).fold(0.0, f64::max);
    let mut landmarks: Vec<Vec<Landmark>> = vec![Vec::new(); cx.demos.len()];
    let mut models = Vec::with_capacity(trained.len());
    for (job, joint) in jobs.iter().zip(trained) {
        if job.signal.range >= LANDMARK_RANGE_FRACTION * max_range {
            for (all, mine) in landmarks.iter_mut().zip(joint.landmarks) {
                all.extend(mine);
            }
        }
        models.push(joint.model);
    }
    let mut times = Vec::with_capacity(cx.demos.len());
    in_order(
        cx.demos.len(),
        threads,
        |r| register::registered_times(&cx.demos[r], &cx.kept[r], &landmarks[r]),
        |t| times.push(t),
    );
    let aligned = Aligned::new(cx.demos, &cx.kept, times);
    // As many bins as the most detailed joint has knots.
    let most = (models.iter().map(|m| m.knots.len()).max())
        .unwrap_or(2)
        .max(register::MIN_BINS);
    let mut knots = Vec::with_capacity(models.len());
    in_order(
        models.len(),
        threads,
        |i| {
            let (job, model) = (&jobs[i], &models[i]);
            // A static joint keeps its constant knots.
            (!job.signal.is_static).then(|| {
                let rests = Rests {
                    start: model.knots[0][1],
                    end: model.knots[model.knots.len() - 1][1],
                };
                let signal = job.signal;
                let bins =
                    register::noise_bins(most, signal.range, signal.noise, cx.config.noise_bins);
                (aligned.knots(job.index, bins, rests, cx.gaps).into_iter())
                    .map(|[u, q]| [u, job.range.map_or(q, |r| r.clamp(q))])
                    .collect()
            })
        },
        |k| knots.push(k),
    );
    for (model, registered) in models.iter_mut().zip(knots) {
        if let Some(registered) = registered {
            model.knots = registered;
        }
    }
    models
}

impl std::fmt::Display for Progress {
    /// The step (the counts are the caller's to show).
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        self.step.fmt(f)
    }
}

impl std::fmt::Display for Step {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Step::Trimmed {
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
            Step::Codebook {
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
            Step::Regions {
                joint,
                per_demo,
                noise,
            } => write!(
                f,
                "joint {joint}: regions per demonstration {per_demo:?} (noise {noise:.1e} rad)"
            ),
            Step::Hmm {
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

    /// Two joints swinging `cycles` times over `samples` samples at 1 kHz, with rests.
    fn swing(name: &str, cycles: f64, samples: usize) -> Demo {
        let t: Vec<f64> = (0..samples).map(|l| l as f64 * 1e-3).collect();
        let phase = |l: usize| {
            let x = (l as f64 / (samples - 1) as f64 - 0.1).clamp(0.0, 0.8) / 0.8;
            std::f64::consts::TAU * cycles * x
        };
        let q = vec![
            (0..samples).map(|l| 0.4 * phase(l).sin()).collect(),
            (0..samples).map(|l| 0.2 * (1.0 - phase(l).cos())).collect(),
        ];
        Demo::new(name, vec!["a".into(), "b".into()], t, q).unwrap()
    }

    #[test]
    fn progress_counts_every_step_and_threads_change_nothing() {
        let demos = [
            swing("d0", 1.0, 900),
            swing("d1", 1.0, 1100),
            swing("d2", 1.0, 1000),
        ];
        let config = LearnConfig::default();
        let run = |threads: usize| {
            let mut seen = Vec::new();
            let skill = train(&demos, &config, None, threads, &mut |p| {
                seen.push(p.clone())
            });
            (skill.unwrap(), seen)
        };
        let (skill, seen) = run(1);
        // One step per demonstration, then codebook, regions and HMM of each joint in order.
        assert_eq!(seen.len(), 3 + 3 * 2);
        for (k, p) in seen.iter().enumerate() {
            assert_eq!((p.done, p.total), (k + 1, 9), "{p}");
        }
        assert_eq!(seen[8].fraction(), 1.0);
        assert!(matches!(&seen[2].step, Step::Trimmed { demo, .. } if demo == "d2"));
        assert!(matches!(&seen[3].step, Step::Codebook { joint, .. } if joint == "a"));
        assert!(matches!(&seen[8].step, Step::Hmm { joint, .. } if joint == "b"));
        assert_eq!(seen[4].to_string(), seen[4].step.to_string());
        // The same skill and the same reports on two threads.
        assert_eq!(run(2), (skill, seen));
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
        let skill = train(&demos, &config, None, 1, &mut |_| {}).unwrap();
        let n = skill.joint[0].hmm.n_states();
        assert_eq!(n, MAX_STATES);
        let text = skill.to_toml_string().unwrap();
        assert_eq!(Skill::from_toml_str(&text, "capped").unwrap(), skill);

        // As many copies of the joint as pass MAX_HMM_ENTRIES: refused at the copy that
        // passes it, before any further matrix is built.
        let per_joint = skill.joint[0].hmm.matrix_entries();
        let copies = MAX_HMM_ENTRIES / per_joint + 1;
        let at = text.find("[[joint]]").unwrap();
        // The joints' tables only (the [phase] table after them is the skill's, once).
        let end = text.find("\n[phase]").map_or(text.len(), |i| i + 1);
        let names: Vec<String> = (0..copies).map(|k| format!("\"j{k}\"")).collect();
        let mut many = text[..at].replace(
            "joints = [\"j\"]",
            &format!("joints = [{}]", names.join(", ")),
        );
        for k in 0..copies {
            many.push_str(&text[at..end].replace("name = \"j\"", &format!("name = \"j{k}\"")));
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
}

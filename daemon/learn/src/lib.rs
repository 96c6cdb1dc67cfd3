//! The exoteach learner: a motion demonstrated a few times becomes a skill (a Lloyd codebook and a
//! modified discrete HMM per joint) and a trajectory q*(t) to track (docs/method.md).
//!
//! [`train()`] runs the stages in order: [`trim`], [`codebook`], [`keypoints`], [`hmm`],
//! [`auxiliary`], [`knots`] and [`register`]; [`Trajectory`] interpolates the [`Skill`]'s knots.
//!
//! ```
//! use exoteach_learn::{Demo, LearnConfig, Trajectory, train};
//!
//! // One joint swings from 0 to 1 rad and back, in 3 s and in 2 s, sampled at 100 Hz.
//! let swing = |name: &str, seconds: f64| {
//!     let t: Vec<f64> = (0..=(seconds * 100.0) as usize).map(|l| l as f64 / 100.0).collect();
//!     let q = t.iter().map(|t| (std::f64::consts::PI * t / seconds).sin().powi(2)).collect();
//!     Demo::new(name, vec!["elbow".into()], t, vec![q])
//! };
//! let demos = [swing("slow", 3.0)?, swing("fast", 2.0)?];
//! let skill = train(&demos, &LearnConfig::default(), None, 1, &mut |p| println!("{p}"))?;
//!
//! // Halfway through the learned motion the elbow is at the far end of the swing.
//! let trajectory = Trajectory::from_skill(&skill, None)?;
//! let (mut q, mut dq, mut ddq) = ([0.0], [0.0], [0.0]);
//! trajectory.evaluate(trajectory.duration() / 2.0, &mut q, &mut dq, &mut ddq);
//! assert!((q[0] - 1.0).abs() < 0.01 && dq[0].abs() < 0.1, "{q:?} {dq:?}");
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
#![forbid(unsafe_code)]

pub mod auxiliary;
pub mod caps;
pub mod codebook;
pub mod config;
pub mod demo;
pub mod hmm;
pub mod interp;
pub mod keypoints;
pub mod knots;
pub mod limits;
pub mod noise;
pub mod phase;
mod pool;
pub mod quote;
pub mod register;
pub mod skill;
mod stats;
pub mod train;
pub mod trajectory;
pub mod trim;

pub use auxiliary::StateOutput;
pub use codebook::{Codebook, CodebookError};
pub use config::{ConfigError, Generation, LearnConfig, RegionValue, StateValue, TurningPoints};
pub use demo::{Demo, DemoError, DemoRule, Location};
pub use hmm::Hmm;
pub use interp::Interpolation;
pub use limits::JointRange;
pub use phase::PhaseTable;
pub use skill::{DemoRecord, JointModel, Skill, SkillError};
pub use train::{Progress, Step, TrainError, train};
pub use trajectory::{Extreme, Extremes, Trajectory, TrajectoryError};

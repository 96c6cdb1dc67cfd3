//! The learner: demonstrations, trimming, Lloyd codebooks, key-points, the discrete HMM, the
//! modified HMM's auxiliary outputs, trajectory generation and the skill file.
//!
//! The pipeline (`train::train`, described in docs/method.md):
//! [`demo`] (validated CSV) -> [`trim`] (resting head and tail) -> [`codebook`] (1-D Lloyd per joint,
//! pooled over demonstrations) -> [`keypoints`] (regions with hysteresis) -> [`hmm`] (left-right
//! discrete HMM per joint) -> auxiliary outputs per state -> [`skill::Skill`] -> [`trajectory`]
//! (knots on one normalised time axis, PCHIP or clamped cubic spline, [`interp`]). By default the
//! knots come from [`register`]: the states as landmarks of one time warp per demonstration shared
//! by all joints; [`noise`] scales every moved/static decision to the sensor's noise.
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
mod pool;
pub mod register;
pub mod skill;
mod stats;
pub mod train;
pub mod trajectory;
pub mod trim;

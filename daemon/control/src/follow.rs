//! Following the wearer: a forward filter over a grid of phases that estimates where the person is
//! in the skill from the measured joint angles and velocities, a pace that follows that estimate
//! (bounded, smooth, waiting when they stop), a stiffness schedule from the demonstrations' spread,
//! and the yield when the machine would fight the person (docs/method.md, "Following the wearer").
//!
//! [`PhaseModel`] is built outside the loop (it allocates); [`Follower`] is the loop's
//! preallocated state and its [`Follower::step`] allocates nothing and does a bounded window of
//! work.

use shared_types::{MAX_JOINTS, MAX_PHASE_CELLS};

use crate::JointVec;
use crate::control_loop::Reference;

/// How the loop follows the wearer: the `[play]` table of the daemon's configuration.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FollowConfig {
    /// Slowest pace while the wearer moves, times the skill's speed.
    pub pace_min: f64,
    /// Fastest pace, times the skill's speed.
    pub pace_max: f64,
    /// Time constant of the pace's critically damped smoothing, s.
    pub pace_time_s: f64,
    /// How fast the reference closes a phase gap to the wearer, 1/s.
    pub catch_up_per_s: f64,
    /// While the reference lags the wearer by more than `wait_tolerance`, its pace may reach
    /// `pace_max x (1 + catch_up_margin)` where the velocity limits allow (a wearer at `pace_max` is
    /// caught up after all).
    pub catch_up_margin: f64,
    /// The wearer counts as stopped below this pace (times the skill's speed).
    pub stop_pace: f64,
    /// Phase lead over the wearer's estimate at which the reference waits (fraction of the skill).
    pub wait_tolerance: f64,
    /// The filter's window ahead of the estimate, grid cells.
    pub window_cells: usize,
    /// The filter's window behind the estimate, grid cells: belief further back is dropped, so
    /// the estimate cannot slide back onto an earlier part of the skill that looks the same (a
    /// reach's way back looks like its way out).
    pub window_behind_cells: usize,
    /// Time over which the measured angles count as one independent observation, s.
    pub observation_time_s: f64,
    /// Floor of the emission's standard deviation, rad (sensor noise and the wearer's tremor).
    pub spread_floor_rad: f64,
    /// Time constant of the low-pass on the wearer's measured phase rate, s.
    pub rate_time_s: f64,
    /// Where the rate is observed, the estimate's move beyond its prediction corrects the rate
    /// by that move over this time, s (the projection's bias when the estimate lags).
    pub innovation_time_s: f64,
    /// Stiffness where the demonstrations vary most, a fraction of the controller's kp.
    pub stiffness_min: f64,
    /// Stiffness where they agree most, a fraction of the controller's kp.
    pub stiffness_max: f64,
    /// Damping ratio of each joint from the stiffness and the joint's inertia.
    pub damping_ratio: f64,
    /// Time constant of the gains' low-pass, s.
    pub gain_time_s: f64,
    /// Yield when a joint's tracking torque stays beyond this, N m...
    pub yield_torque_nm: f64,
    /// ... or a joint's tracking error beyond this, rad ...
    pub yield_error_rad: f64,
    /// ... for longer than this, s.
    pub yield_time_s: f64,
    /// The spring that holds while yielded, a fraction of the controller's kp.
    pub yield_stiffness: f64,
}

impl Default for FollowConfig {
    fn default() -> Self {
        FollowConfig {
            pace_min: 0.5,
            pace_max: 1.5,
            pace_time_s: 0.05,
            catch_up_per_s: 4.0,
            catch_up_margin: 0.5,
            stop_pace: 0.1,
            wait_tolerance: 0.01,
            window_cells: 24,
            window_behind_cells: 10,
            observation_time_s: 0.02,
            spread_floor_rad: 0.02,
            rate_time_s: 0.02,
            innovation_time_s: 0.05,
            stiffness_min: 0.15,
            stiffness_max: 0.6,
            damping_ratio: 0.9,
            gain_time_s: 0.1,
            yield_torque_nm: 15.0,
            yield_error_rad: 0.35,
            yield_time_s: 0.5,
            yield_stiffness: 0.05,
        }
    }
}

/// A `[play]` value that breaks its rule.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum FollowConfigError {
    /// A value outside its range.
    #[error("play.{key} = {value}: {rule}")]
    Bad {
        /// The key.
        key: &'static str,
        /// The value found.
        value: f64,
        /// The rule.
        rule: &'static str,
    },
}

impl FollowConfig {
    /// Checks every key: finite, positive where it must be, and the bounds ordered.
    pub fn validate(&self) -> Result<(), FollowConfigError> {
        let bad = |key, value, rule| Err(FollowConfigError::Bad { key, value, rule });
        let positive: [(&'static str, f64); 13] = [
            ("pace_min", self.pace_min),
            ("pace_time_s", self.pace_time_s),
            ("catch_up_per_s", self.catch_up_per_s),
            ("stop_pace", self.stop_pace),
            ("wait_tolerance", self.wait_tolerance),
            ("observation_time_s", self.observation_time_s),
            ("spread_floor_rad", self.spread_floor_rad),
            ("rate_time_s", self.rate_time_s),
            ("innovation_time_s", self.innovation_time_s),
            ("damping_ratio", self.damping_ratio),
            ("gain_time_s", self.gain_time_s),
            ("yield_torque_nm", self.yield_torque_nm),
            ("yield_error_rad", self.yield_error_rad),
        ];
        for (key, value) in positive {
            if !(value.is_finite() && value > 0.0) {
                return bad(key, value, "must be finite and > 0");
            }
        }
        if !(self.pace_max.is_finite()
            && self.pace_max >= self.pace_min
            && self.pace_max <= shared_types::PLAY_SPEED_MAX)
        {
            return bad(
                "pace_max",
                self.pace_max,
                "must lie in pace_min..=4 (PLAY_SPEED_MAX)",
            );
        }
        if !(self.catch_up_margin.is_finite() && (0.0..=1.0).contains(&self.catch_up_margin)) {
            return bad("catch_up_margin", self.catch_up_margin, "must lie in 0..=1");
        }
        if self.fastest_pace() > shared_types::PLAY_SPEED_MAX {
            return bad(
                "catch_up_margin",
                self.catch_up_margin,
                "pace_max x (1 + catch_up_margin) must not pass 4 (PLAY_SPEED_MAX)",
            );
        }
        if self.stop_pace >= self.pace_min {
            return bad("stop_pace", self.stop_pace, "must be below pace_min");
        }
        if self.wait_tolerance >= 0.5 {
            return bad("wait_tolerance", self.wait_tolerance, "must be below 0.5");
        }
        for (key, value) in [
            ("stiffness_min", self.stiffness_min),
            ("stiffness_max", self.stiffness_max),
            ("yield_stiffness", self.yield_stiffness),
        ] {
            if !(value.is_finite() && (0.0..=1.0).contains(&value)) {
                return bad(key, value, "must lie in 0..=1 (a fraction of kp)");
            }
        }
        if self.stiffness_max < self.stiffness_min {
            return bad(
                "stiffness_max",
                self.stiffness_max,
                "must be at least stiffness_min",
            );
        }
        if !(self.yield_time_s.is_finite() && self.yield_time_s >= 0.0) {
            return bad("yield_time_s", self.yield_time_s, "must be finite and >= 0");
        }
        if !(1..=MAX_PHASE_CELLS / 2).contains(&self.window_cells) {
            return bad(
                "window_cells",
                self.window_cells as f64,
                "must lie in 1..=MAX_PHASE_CELLS / 2",
            );
        }
        if !(1..=self.window_cells).contains(&self.window_behind_cells) {
            return bad(
                "window_behind_cells",
                self.window_behind_cells as f64,
                "must lie in 1..=window_cells",
            );
        }
        Ok(())
    }

    /// The fastest pace following may reach: `pace_max` with the catch-up.
    pub fn fastest_pace(&self) -> f64 {
        self.pace_max * (1.0 + self.catch_up_margin)
    }
}

/// A phase model that cannot be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum PhaseModelError {
    /// The grid or the rows do not fit.
    #[error("phase model: {0}")]
    Shape(String),
}

/// What the estimator compares the wearer with, on a grid of `cells` phases: the reference's
/// angle and its slope along the phase, and the demonstrations' spread, per joint.
#[derive(Debug, Clone, PartialEq)]
pub struct PhaseModel {
    cells: usize,
    joints: usize,
    duration: f64,
    /// q*(s_k).
    mean: Vec<JointVec>,
    /// dq*/ds at s_k, rad per unit of phase.
    slope: Vec<JointVec>,
    /// 1 / (2 sigma^2) of the emission at s_k (spread and floor), 1/rad^2.
    precision: Vec<JointVec>,
    /// Agreement of the demonstrations at s_k in 0..=1 (1 = least spread of that joint).
    agreement: Vec<JointVec>,
    /// The squared slope below which the phase rate is not observed, (rad per unit of phase)^2.
    slope_floor: f64,
    /// The squared slope above which the observed rate is the wearer's cruising rate, the least
    /// a rest carries (30 % of the top speed: away from the rest, where a lag biases it little).
    cruise_floor: f64,
    /// Per cell, the fastest pace that keeps every joint within [`VELOCITY_MARGIN`] of its
    /// velocity limit here and [`LIMIT_LOOK_AHEAD`] cells ahead (infinite until limits are given).
    pace_limit: Vec<f64>,
}

/// The fraction of a joint's velocity limit the catch-up may use.
pub const VELOCITY_MARGIN: f64 = 0.9;

/// How far ahead a cell's pace limit looks (0.12 of the skill: the pace settles well within).
pub const LIMIT_LOOK_AHEAD: usize = 24;

impl PhaseModel {
    /// The model of `reference` with `spread[j][k]` the demonstrations' standard deviation of
    /// joint j at phase k / (cells - 1) and `floor` the emission's smallest deviation (rad).
    pub fn new(
        reference: &dyn Reference,
        spread: &[Vec<f64>],
        floor: f64,
    ) -> Result<PhaseModel, PhaseModelError> {
        let joints = reference.n_joints();
        let cells = spread.first().map_or(0, Vec::len);
        if !(2..=MAX_PHASE_CELLS).contains(&cells) {
            return Err(PhaseModelError::Shape(format!(
                "{cells} phases: must lie in 2..={MAX_PHASE_CELLS}"
            )));
        }
        if spread.len() != joints || joints > MAX_JOINTS || spread.iter().any(|r| r.len() != cells)
        {
            return Err(PhaseModelError::Shape(format!(
                "{} rows of spread for {joints} joints, each needs {cells} phases",
                spread.len()
            )));
        }
        if !(floor.is_finite() && floor > 0.0) {
            return Err(PhaseModelError::Shape(format!(
                "spread floor {floor}: must be finite and > 0"
            )));
        }
        let duration = reference.duration();
        let mut model = PhaseModel {
            cells,
            joints,
            duration,
            mean: vec![[0.0; MAX_JOINTS]; cells],
            slope: vec![[0.0; MAX_JOINTS]; cells],
            precision: vec![[0.0; MAX_JOINTS]; cells],
            agreement: vec![[1.0; MAX_JOINTS]; cells],
            slope_floor: 0.0,
            cruise_floor: 0.0,
            pace_limit: vec![f64::INFINITY; cells],
        };
        let mut ddq = [0.0; MAX_JOINTS];
        let mut peak: f64 = 0.0;
        for k in 0..cells {
            let s = k as f64 / (cells - 1) as f64;
            let mut dq = [0.0; MAX_JOINTS];
            reference.evaluate(
                s * duration,
                &mut model.mean[k][..joints],
                &mut dq[..joints],
                &mut ddq[..joints],
            );
            let mut norm = 0.0;
            for (slope, v) in model.slope[k].iter_mut().zip(&dq).take(joints) {
                *slope = v * duration;
                norm += *slope * *slope;
            }
            peak = peak.max(norm);
        }
        for (j, row) in spread.iter().enumerate() {
            let (lo, hi) = row.iter().fold((f64::INFINITY, 0.0_f64), |(lo, hi), &v| {
                (lo.min(v), hi.max(v))
            });
            if !(lo.is_finite() && hi.is_finite()) {
                return Err(PhaseModelError::Shape(format!(
                    "spread of joint {j}: must be finite"
                )));
            }
            for (k, &sigma) in row.iter().enumerate() {
                model.precision[k][j] = 0.5 / (sigma * sigma + floor * floor);
                model.agreement[k][j] = if hi > lo {
                    (hi - sigma) / (hi - lo)
                } else {
                    1.0
                };
            }
        }
        // Where the skill itself (nearly) rests, below 10 % of its top speed, the wearer's velocity
        // says nothing of their rate: the rate so far carries through (a reach's pause at its top).
        model.slope_floor = (0.01 * peak).max(1e-12);
        model.cruise_floor = 9.0 * model.slope_floor;
        Ok(model)
    }

    /// Bounds the catch-up's pace, cell by cell, by the joints' velocity limits `velocity`
    /// (rad/s, one per joint): the reference never asks a joint for more than
    /// [`VELOCITY_MARGIN`] of its limit, here or [`LIMIT_LOOK_AHEAD`] cells ahead.
    pub fn limit_velocity(&mut self, velocity: &[f64]) {
        let joints = self.joints.min(velocity.len());
        for k in 0..self.cells {
            let ahead = (k + LIMIT_LOOK_AHEAD).min(self.cells - 1);
            let mut limit = f64::INFINITY;
            for slope in &self.slope[k..=ahead] {
                for (m, v) in slope.iter().zip(velocity).take(joints) {
                    limit = limit.min(VELOCITY_MARGIN * v * self.duration / m.abs());
                }
            }
            self.pace_limit[k] = limit;
        }
    }

    /// The catch-up's fastest pace at phase `s` (see [`PhaseModel::limit_velocity`]).
    pub fn pace_limit(&self, s: f64) -> f64 {
        self.pace_limit[cell_of(self, s)]
    }

    /// Grid phases.
    pub fn cells(&self) -> usize {
        self.cells
    }

    /// The reference's duration at speed 1, s.
    pub fn duration(&self) -> f64 {
        self.duration
    }

    /// The agreement of joint `j` at phase `s`, linearly interpolated.
    fn agreement_at(&self, s: f64, j: usize) -> f64 {
        let x = s.clamp(0.0, 1.0) * (self.cells - 1) as f64;
        let k = (x as usize).min(self.cells - 2);
        let w = x - k as f64;
        self.agreement[k][j] * (1.0 - w) + self.agreement[k + 1][j] * w
    }
}

/// What following is doing.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FollowState {
    /// The reference moves at the wearer's pace.
    Following,
    /// The wearer stopped: the reference waits for them.
    Waiting,
    /// The machine would fight the wearer: the reference is paused and the arm held softly.
    Yielded(YieldCause),
}

impl FollowState {
    /// The status code of `state` (`None`: not following).
    pub fn status(state: Option<FollowState>) -> shared_types::FollowStatus {
        use shared_types::FollowStatus;
        match state {
            None => FollowStatus::Off,
            Some(FollowState::Following) => FollowStatus::Following,
            Some(FollowState::Waiting) => FollowStatus::Waiting,
            Some(FollowState::Yielded(YieldCause::Torque)) => FollowStatus::YieldedTorque,
            Some(FollowState::Yielded(YieldCause::TrackingError)) => FollowStatus::YieldedError,
        }
    }
}

/// Why following yielded.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum YieldCause {
    /// A joint's tracking torque stayed beyond `yield_torque_nm`.
    Torque,
    /// A joint's tracking error stayed beyond `yield_error_rad`.
    TrackingError,
}

/// The forward filter over the grid: the belief over phases within a window around the
/// estimate, its posterior-mean phase and the wearer's phase rate.
#[derive(Debug, Clone)]
pub struct PhaseFilter {
    alpha: [f64; MAX_PHASE_CELLS],
    scratch: [f64; MAX_PHASE_CELLS],
    lo: usize,
    hi: usize,
    estimate: f64,
    rate: f64,
    cruise: f64,
}

impl Default for PhaseFilter {
    fn default() -> Self {
        PhaseFilter {
            alpha: [0.0; MAX_PHASE_CELLS],
            scratch: [0.0; MAX_PHASE_CELLS],
            lo: 0,
            hi: 0,
            estimate: 0.0,
            rate: 0.0,
            cruise: 0.0,
        }
    }
}

impl PhaseFilter {
    /// Starts with all belief on the cell of phase `s` and phase rate `rate` (1/s).
    pub fn start(&mut self, model: &PhaseModel, s: f64, rate: f64) {
        self.alpha = [0.0; MAX_PHASE_CELLS];
        let k = cell_of(model, s);
        self.alpha[k] = 1.0;
        self.lo = k;
        self.hi = k;
        self.estimate = s.clamp(0.0, 1.0);
        self.rate = rate;
        self.cruise = rate;
    }

    /// The estimated phase in 0..=1.
    pub fn estimate(&self) -> f64 {
        self.estimate
    }

    /// The wearer's estimated phase rate, 1/s (the skill's pace over its duration).
    pub fn rate(&self) -> f64 {
        self.rate
    }

    /// One step over `dt` s with the measured angles `q` and velocities `dq`: the left-right
    /// prediction (advance by the measured rate), the tempered Gaussian emission, the scaling to
    /// sum 1 as the HMM's scaled forward step does; returns the estimate. Allocation-free.
    pub fn step(
        &mut self,
        model: &PhaseModel,
        config: &FollowConfig,
        q: &JointVec,
        dq: &JointVec,
        dt: f64,
    ) -> f64 {
        let n = model.joints;
        let last = model.cells - 1;
        // The wearer's phase rate: their velocity projected on the skill's tangent here, where the
        // skill moves enough for it to be observed; elsewhere the rate so far carries through, at
        // least the rate last observed where the skill cruises (going into a rest behind the
        // wearer, the projection reads them slow).
        let k = cell_of(model, self.estimate);
        let slope = &model.slope[k];
        let (mut dot, mut norm) = (0.0, 0.0);
        for j in 0..n {
            dot += dq[j] * slope[j];
            norm += slope[j] * slope[j];
        }
        let measured = dot / norm;
        let a = (dt / config.rate_time_s).min(1.0);
        let observed = norm > model.slope_floor && measured.is_finite();
        if observed {
            self.rate += a * (measured - self.rate);
            if norm > model.cruise_floor {
                self.cruise = self.rate;
            }
        } else {
            self.rate = self.rate.max(self.cruise);
        }
        let predicted = self.estimate + self.rate.max(0.0) * dt;
        // Left-right prediction: a cell advances with the expected cells per step.
        let advance = (self.rate.max(0.0) * dt * last as f64).min(1.0);
        let lo = k.saturating_sub(config.window_behind_cells);
        let hi = (k + config.window_cells).min(last);
        // Cells that leave the window lose their belief (bounded work).
        for cell in self.lo..=self.hi {
            if cell < lo || cell > hi {
                self.alpha[cell] = 0.0;
            }
        }
        let weight = dt / config.observation_time_s;
        let mut least = f64::INFINITY;
        // The prediction in place, from the top cell down (each cell reads its left neighbour's
        // belief before that one is updated); the emission's energies beside it.
        for cell in (lo..=hi).rev() {
            let previous = if cell > lo { self.alpha[cell - 1] } else { 0.0 };
            let stay = if cell == last { 1.0 } else { 1.0 - advance };
            self.alpha[cell] = self.alpha[cell] * stay + previous * advance;
            let (mean, precision) = (&model.mean[cell], &model.precision[cell]);
            let mut energy = 0.0;
            for j in 0..n {
                let e = q[j] - mean[j];
                energy += precision[j] * e * e;
            }
            self.scratch[cell] = energy;
            least = least.min(energy);
        }
        // Scaled: the emission relative to the best cell's (at most 1, no underflow of the best)
        // times the prediction, normalised to sum 1.
        let mut sum = 0.0;
        for cell in lo..=hi {
            let v = self.alpha[cell] * (-weight * (self.scratch[cell] - least)).exp();
            self.alpha[cell] = v;
            sum += v;
        }
        if !(sum.is_finite() && sum > 0.0) {
            // Nothing left in the window (only a non-finite input gets here): start again here.
            let rate = if self.rate.is_finite() {
                self.rate
            } else {
                0.0
            };
            self.start(model, self.estimate, rate);
            return self.estimate;
        }
        let mut mean = 0.0;
        for cell in lo..=hi {
            self.alpha[cell] /= sum;
            mean += self.alpha[cell] * cell as f64;
        }
        self.lo = lo;
        self.hi = hi;
        self.estimate = (mean / last as f64).clamp(0.0, 1.0);
        if observed {
            // The emission moved the estimate beyond the prediction: the rate was off by that.
            self.rate += (self.estimate - predicted) / config.innovation_time_s;
        }
        self.estimate
    }
}

/// The grid cell nearest phase `s`.
fn cell_of(model: &PhaseModel, s: f64) -> usize {
    let last = model.cells - 1;
    ((s.clamp(0.0, 1.0) * last as f64).round() as usize).min(last)
}

/// The reference's phase, pace and its rate: a critically damped pace towards the target, so that
/// the phase's first and second derivatives are continuous.
#[derive(Debug, Clone, Copy, Default)]
pub struct Pacer {
    /// The reference's phase in 0..=1.
    pub phase: f64,
    /// Its pace, times the skill's speed.
    pub pace: f64,
    /// d pace / dt, 1/s.
    pub pace_rate: f64,
}

impl Pacer {
    /// Advances the pace towards `target` and the phase by it over `dt` s (duration `duration`).
    pub fn step(&mut self, target: f64, time_s: f64, duration: f64, dt: f64) {
        let w = 1.0 / time_s;
        let accel = w * w * (target - self.pace) - 2.0 * w * self.pace_rate;
        self.pace_rate += accel * dt;
        self.pace += self.pace_rate * dt;
        self.phase = (self.phase + self.pace.max(0.0) * dt / duration).min(1.0);
    }
}

/// The loop's following state: the filter, the pace, the smoothed gains and the yield.
#[derive(Debug, Clone)]
pub struct Follower {
    /// The estimator.
    pub filter: PhaseFilter,
    /// The reference's pace.
    pub pacer: Pacer,
    /// What it does now.
    pub state: FollowState,
    /// 0..=1: transparent to full tracking.
    pub assist: f64,
    /// Smoothed stiffness, N m/rad.
    pub kp: JointVec,
    /// Smoothed damping, N m s/rad.
    pub kd: JointVec,
    /// Each joint's inertia about its axis at the start, kg m^2.
    pub inertia: JointVec,
    torque_over: f64,
    error_over: f64,
}

impl Default for Follower {
    fn default() -> Self {
        Follower {
            filter: PhaseFilter::default(),
            pacer: Pacer::default(),
            state: FollowState::Following,
            assist: 1.0,
            kp: [0.0; MAX_JOINTS],
            kd: [0.0; MAX_JOINTS],
            inertia: [0.0; MAX_JOINTS],
            torque_over: 0.0,
            error_over: 0.0,
        }
    }
}

impl Follower {
    /// Starts following at phase 0 with pace `pace`, assist `assist` and the gains `kp`, `kd`
    /// in use (the joints' [`Follower::inertia`] is set apart, when the playback starts).
    pub fn start(
        &mut self,
        model: &PhaseModel,
        pace: f64,
        assist: f64,
        gains: (&JointVec, &JointVec),
    ) {
        self.filter.start(model, 0.0, pace / model.duration);
        self.pacer = Pacer {
            phase: 0.0,
            pace,
            pace_rate: 0.0,
        };
        self.state = FollowState::Following;
        self.assist = assist;
        self.kp = *gains.0;
        self.kd = *gains.1;
        self.torque_over = 0.0;
        self.error_over = 0.0;
    }

    /// One cycle: estimates the wearer's phase from `q`, `dq`, decides the target pace (follow,
    /// wait, or stay paused while yielded) and advances the reference's phase.
    pub fn advance(
        &mut self,
        model: &PhaseModel,
        config: &FollowConfig,
        q: &JointVec,
        dq: &JointVec,
        dt: f64,
    ) {
        let estimate = self.filter.step(model, config, q, dq, dt);
        let duration = model.duration;
        let wearer_pace = self.filter.rate() * duration;
        let lead = self.pacer.phase - estimate;
        let moving = wearer_pace > config.stop_pace;
        if let FollowState::Yielded(_) = self.state {
            // Resume once the wearer moves on along the skill from where it paused.
            if moving && lead < config.wait_tolerance {
                self.state = FollowState::Following;
                self.torque_over = 0.0;
                self.error_over = 0.0;
            }
        }
        let target = match self.state {
            FollowState::Yielded(_) => 0.0,
            _ if lead > config.wait_tolerance || (!moving && lead > -config.wait_tolerance) => {
                self.state = FollowState::Waiting;
                0.0
            }
            _ => {
                self.state = FollowState::Following;
                // Behind the wearer the pace may pass pace_max by the catch-up, as far as the
                // joints' velocity limits allow here.
                let fastest = if lead < -config.wait_tolerance {
                    let limit = model.pace_limit(self.pacer.phase).max(config.pace_max);
                    config.fastest_pace().min(limit)
                } else {
                    config.pace_max
                };
                (wearer_pace - config.catch_up_per_s * lead * duration)
                    .clamp(config.pace_min, fastest)
            }
        };
        self.pacer.step(target, config.pace_time_s, duration, dt);
    }

    /// The gains for phase `s` (smoothed towards the schedule): `base_kp` scaled by the assist
    /// and by the demonstrations' agreement between the stiffness bounds (or the yield spring),
    /// damping `2 zeta sqrt(kp I)` per joint.
    pub fn schedule(
        &mut self,
        model: &PhaseModel,
        config: &FollowConfig,
        base_kp: &JointVec,
        dt: f64,
    ) {
        let a = (dt / config.gain_time_s).min(1.0);
        let yielded = matches!(self.state, FollowState::Yielded(_));
        let s = self.pacer.phase;
        for (j, &base) in base_kp.iter().enumerate().take(model.joints) {
            let fraction = if yielded {
                config.yield_stiffness
            } else {
                let span = config.stiffness_max - config.stiffness_min;
                self.assist * (config.stiffness_min + span * model.agreement_at(s, j))
            };
            let kp = base * fraction;
            let kd = 2.0 * config.damping_ratio * (kp * self.inertia[j].max(0.0)).sqrt();
            self.kp[j] += a * (kp - self.kp[j]);
            self.kd[j] += a * (kd - self.kd[j]);
        }
    }

    /// Watches the tracking torque and error of each joint; yields when one stays beyond its
    /// bound for longer than `yield_time_s`.
    pub fn watch(
        &mut self,
        config: &FollowConfig,
        torque: &JointVec,
        error: &JointVec,
        n: usize,
        dt: f64,
    ) {
        if matches!(self.state, FollowState::Yielded(_)) {
            return;
        }
        let over = |v: &JointVec, bound: f64| v[..n].iter().any(|x| x.is_nan() || x.abs() > bound);
        self.torque_over = if over(torque, config.yield_torque_nm) {
            self.torque_over + dt
        } else {
            0.0
        };
        self.error_over = if over(error, config.yield_error_rad) {
            self.error_over + dt
        } else {
            0.0
        };
        if self.torque_over > config.yield_time_s {
            self.state = FollowState::Yielded(YieldCause::Torque);
        } else if self.error_over > config.yield_time_s {
            self.state = FollowState::Yielded(YieldCause::TrackingError);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::minjerk::MinJerk;

    const DT: f64 = 0.001;
    const Q0: [f64; 4] = [0.0, 0.2, 0.0, 0.5];
    const Q1: [f64; 4] = [0.8, 0.4, 0.2, 1.2];

    fn reference() -> MinJerk {
        MinJerk::new(&Q0, &Q1, 2.0).expect("segment")
    }

    fn model(reference: &MinJerk) -> PhaseModel {
        let spread = vec![vec![0.02; 201]; 4];
        PhaseModel::new(reference, &spread, 0.02).expect("model")
    }

    /// The wearer exactly on the skill at phase `s` moving at phase rate `rate`.
    fn wearer(reference: &MinJerk, s: f64, rate: f64) -> (JointVec, JointVec) {
        let (mut q, mut dq, mut ddq) = ([0.0; MAX_JOINTS], [0.0; MAX_JOINTS], [0.0; 4]);
        let t = s.clamp(0.0, 1.0) * reference.duration();
        Reference::evaluate(reference, t, &mut q[..4], &mut dq[..4], &mut ddq);
        for v in &mut dq[..4] {
            *v *= rate * reference.duration();
        }
        (q, dq)
    }

    #[test]
    fn a_wearer_at_constant_pace_is_estimated_at_that_phase_and_pace() {
        let r = reference();
        let m = model(&r);
        let config = FollowConfig::default();
        for pace in [0.6, 0.8, 1.0, 1.25, 1.5] {
            let mut filter = PhaseFilter::default();
            filter.start(&m, 0.0, 1.0 / r.duration());
            let rate = pace / r.duration();
            let mut t = 0.0;
            let mut worst: f64 = 0.0;
            while rate * t < 0.9 {
                t += DT;
                let (q, dq) = wearer(&r, rate * t, rate);
                let s = filter.step(&m, &config, &q, &dq, DT);
                // Past the skill's resting start (where its phase is unobservable, a guess).
                if rate * t > 0.2 {
                    worst = worst.max((s - rate * t).abs());
                    // Mid-motion, where the skill moves, the pace is observed exactly.
                    if (0.3..0.7).contains(&(rate * t)) {
                        let p = filter.rate() * r.duration();
                        assert!((p - pace).abs() < 0.02 * pace, "pace {pace}: {p}");
                    }
                }
            }
            assert!(worst < 0.01, "pace {pace}: phase error {worst}");
        }
    }

    #[test]
    fn a_lag_on_a_slowing_motion_is_closed_by_the_innovation() {
        // Behind the wearer where the skill slows down, their velocity projected on the tangent
        // at the estimate reads a lower rate than theirs (the tangent is steeper there); the
        // estimate's move beyond its prediction corrects it.
        let r = reference();
        let m = model(&r);
        let rate = 1.0 / r.duration();
        let lag_after = |config: &FollowConfig| {
            let mut filter = PhaseFilter::default();
            filter.start(&m, 0.60, rate);
            let mut s = 0.64;
            for _ in 0..300 {
                s += rate * DT;
                let (q, dq) = wearer(&r, s, rate);
                filter.step(&m, config, &q, &dq, DT);
            }
            s - filter.estimate()
        };
        let corrected = lag_after(&FollowConfig::default());
        let uncorrected = lag_after(&FollowConfig {
            innovation_time_s: 1e12,
            ..Default::default()
        });
        assert!(corrected.abs() < 0.01, "{corrected}");
        assert!(
            corrected.abs() < 0.5 * uncorrected.abs(),
            "{corrected} vs {uncorrected}"
        );
    }

    #[test]
    fn a_rest_carries_at_least_the_rate_the_wearer_cruised_at() {
        // The min-jerk's last 8 % move below 10 % of its top speed: a rest. A wearer at constant
        // pace whose velocity reads 0.3 of theirs on the way into it (what a lagging estimate's
        // tangent makes of them) is carried through it at the pace they cruised at, where the
        // skill moved at 30 % of its top speed or more (the innovation left out, to see the
        // rule alone).
        let r = reference();
        let m = model(&r);
        let config = FollowConfig {
            innovation_time_s: 1e12,
            ..Default::default()
        };
        for pace in [0.8, 1.5] {
            let rate = pace / r.duration();
            let mut filter = PhaseFilter::default();
            filter.start(&m, 0.5, rate);
            let mut s: f64 = 0.5;
            // Until the wearer ends (or the estimate is well inside the rest).
            while filter.estimate() < 0.95 && s < 1.0 {
                s += rate * DT;
                let read = if s < 0.88 { rate } else { 0.3 * rate };
                let (q, dq) = wearer(&r, s, read);
                filter.step(&m, &config, &q, &dq, DT);
            }
            // Inside the rest (below 10 % of the top speed from phase 0.92).
            assert!(filter.estimate() > 0.93, "{}", filter.estimate());
            let carried = filter.rate() * r.duration();
            assert!(
                (carried - pace).abs() < 0.02 * pace,
                "pace {pace}: {carried}"
            );
        }
    }

    #[test]
    fn a_wearer_standing_still_keeps_the_phase() {
        let r = reference();
        let m = model(&r);
        let config = FollowConfig::default();
        for s0 in [0.2, 0.5, 0.8] {
            let mut filter = PhaseFilter::default();
            filter.start(&m, s0, 1.0 / r.duration());
            let (q, _) = wearer(&r, s0, 0.0);
            let mut s = s0;
            for _ in 0..3000 {
                s = filter.step(&m, &config, &q, &[0.0; MAX_JOINTS], DT);
            }
            assert!(s - s0 < 0.01, "from {s0}: {s}");
            // Counted as stopped, far below stop_pace (the emission's settling corrects it a hair).
            let pace = filter.rate() * r.duration();
            assert!(pace.abs() < 0.1 * config.stop_pace, "{pace}");
        }
    }

    #[test]
    fn the_reference_waits_for_a_stopped_wearer_and_follows_again() {
        let r = reference();
        let m = model(&r);
        let config = FollowConfig::default();
        let mut follower = Follower::default();
        let (kp, kd) = ([100.0; MAX_JOINTS], [2.0; MAX_JOINTS]);
        follower.start(&m, 1.0, 1.0, (&kp, &kd));
        let rate = 0.8 / r.duration();
        let (mut s, mut t) = (0.0, 0.0);
        let mut stopped_at: Option<f64> = None;
        while follower.pacer.phase < 1.0 && t < 20.0 {
            t += DT;
            // The wearer moves at 0.8, stands still at phase 0.5 for 1 s, then moves on.
            let standing = match stopped_at {
                None if s >= 0.5 => {
                    stopped_at = Some(t);
                    true
                }
                None => false,
                Some(t0) => t - t0 < 1.0,
            };
            let moving = !standing;
            if moving {
                s = (s + rate * DT).min(1.0);
            }
            let (q, dq) = wearer(&r, s, if moving { rate } else { 0.0 });
            follower.advance(&m, &config, &q, &dq, DT);
            let p = follower.pacer.phase;
            assert!((0.0..=config.pace_max + 1e-9).contains(&follower.pacer.pace.max(0.0)));
            if let Some(t0) = stopped_at
                && t - t0 > 0.3
                && t - t0 < 1.0
            {
                assert!(p - 0.5 < 0.05, "the reference waits: {p} at {t}");
                assert_eq!(follower.state, FollowState::Waiting);
            }
            if s > 0.6 && s < 0.9 {
                assert!((p - s).abs() < 0.05, "it follows again: {p} vs {s}");
            }
        }
        assert!(follower.pacer.phase >= 1.0, "the playback ends ({t} s)");
    }

    #[test]
    fn a_wearer_at_pace_max_is_caught_up_within_the_velocity_limits() {
        let r = reference();
        let mut m = model(&r);
        // Joint 0 peaks at 0.75 rad/s at speed 1: a limit of 1.5 rad/s allows the catch-up
        // (2.25x) only where it moves slowly, 1.8x at its peak (0.9 of the limit).
        let limits = [1.5, 3.0, 3.0, 3.0];
        m.limit_velocity(&limits);
        let config = FollowConfig::default();
        let mut follower = Follower::default();
        let (kp, kd) = ([100.0; MAX_JOINTS], [2.0; MAX_JOINTS]);
        // The playback starts at 1x: the wearer, at pace_max, runs ahead of it at once.
        follower.start(&m, 1.0, 1.0, (&kp, &kd));
        let rate = config.pace_max / r.duration();
        let (mut s, mut fastest): (f64, f64) = (0.0, 0.0);
        let (mut q, mut dq, mut ddq) = ([0.0; MAX_JOINTS], [0.0; MAX_JOINTS], [0.0; 4]);
        while s < 0.95 {
            s = (s + rate * DT).min(1.0);
            let (qw, dqw) = wearer(&r, s, rate);
            follower.advance(&m, &config, &qw, &dqw, DT);
            let pace = follower.pacer.pace;
            fastest = fastest.max(pace);
            assert!(pace <= config.fastest_pace() + 1e-9, "{pace}");
            // The reference's velocity never passes a joint's limit.
            let t = follower.pacer.phase * r.duration();
            Reference::evaluate(&r, t, &mut q[..4], &mut dq[..4], &mut ddq);
            for (v, limit) in dq.iter().zip(&limits) {
                assert!((v * pace).abs() <= *limit, "{} at {s}", v * pace);
            }
            // Past the start it has caught up and stays with the wearer.
            if s > 0.5 {
                let gap = (follower.pacer.phase - s).abs();
                assert!(gap < 0.015, "{gap} at {s}");
            }
        }
        assert!(
            fastest > config.pace_max + 0.1,
            "it caught up faster: {fastest}"
        );
    }

    #[test]
    fn stiffness_follows_the_agreement_between_the_bounds() {
        let r = reference();
        // Joint 0 agrees at the start (spread 0) and varies at the end (spread 0.2).
        let mut spread = vec![vec![0.05; 201]; 4];
        spread[0] = (0..201).map(|k| 0.2 * k as f64 / 200.0).collect();
        let m = PhaseModel::new(&r, &spread, 0.02).expect("model");
        let config = FollowConfig::default();
        let mut follower = Follower::default();
        let base = [100.0; MAX_JOINTS];
        let inertia = [0.04; MAX_JOINTS];
        for (s, fraction) in [(0.0, config.stiffness_max), (1.0, config.stiffness_min)] {
            follower.inertia = inertia;
            follower.start(&m, 1.0, 0.5, (&[0.0; MAX_JOINTS], &[0.0; MAX_JOINTS]));
            follower.pacer.phase = s;
            for _ in 0..5000 {
                follower.schedule(&m, &config, &base, DT);
            }
            let kp = 100.0 * 0.5 * fraction;
            assert!(
                (follower.kp[0] - kp).abs() < 1e-6,
                "{s}: {}",
                follower.kp[0]
            );
            let kd = 2.0 * config.damping_ratio * (kp * 0.04_f64).sqrt();
            assert!(
                (follower.kd[0] - kd).abs() < 1e-6,
                "{s}: {}",
                follower.kd[0]
            );
            // A joint whose spread never changes is as stiff as the bounds allow.
            let kp3 = 100.0 * 0.5 * config.stiffness_max;
            assert!((follower.kp[3] - kp3).abs() < 1e-6);
        }
        // The gains move smoothly: one step changes them by at most dt / gain_time of the gap.
        follower.pacer.phase = 0.0;
        let before = follower.kp[0];
        follower.schedule(&m, &config, &base, DT);
        let gap = 100.0 * 0.5 * config.stiffness_max - before;
        assert!((follower.kp[0] - before - gap * DT / config.gain_time_s).abs() < 1e-9);
    }

    #[test]
    fn a_persistent_fight_yields_and_a_moving_wearer_resumes() {
        let r = reference();
        let m = model(&r);
        let config = FollowConfig::default();
        let mut follower = Follower::default();
        follower.start(&m, 1.0, 1.0, (&[0.0; 8], &[0.0; 8]));
        // Mid-skill, the wearer standing still where the reference is.
        follower.pacer.phase = 0.4;
        follower.filter.start(&m, 0.4, 0.0);
        let mut torque = [0.0; MAX_JOINTS];
        torque[2] = config.yield_torque_nm * 1.1;
        let steps = (config.yield_time_s / DT) as usize;
        for _ in 0..steps - 1 {
            follower.watch(&config, &torque, &[0.0; 8], 4, DT);
        }
        assert_eq!(
            follower.state,
            FollowState::Following,
            "not before the time"
        );
        for _ in 0..3 {
            follower.watch(&config, &torque, &[0.0; 8], 4, DT);
        }
        assert_eq!(follower.state, FollowState::Yielded(YieldCause::Torque));
        // While yielded the reference does not advance further than its pace's smooth stop.
        let (q, _) = wearer(&r, 0.4, 0.0);
        for _ in 0..500 {
            follower.advance(&m, &config, &q, &[0.0; 8], DT);
        }
        let paused = follower.pacer.phase;
        assert!(paused - 0.4 < 0.05, "{paused}");
        for _ in 0..500 {
            follower.advance(&m, &config, &q, &[0.0; 8], DT);
        }
        assert!(
            follower.pacer.phase - paused < 1e-3,
            "{}",
            follower.pacer.phase
        );
        assert_eq!(follower.state, FollowState::Yielded(YieldCause::Torque));
        // An error beyond its bound yields too, naming it.
        let mut other = Follower::default();
        other.start(&m, 1.0, 1.0, (&[0.0; 8], &[0.0; 8]));
        let mut error = [0.0; MAX_JOINTS];
        error[0] = -config.yield_error_rad * 2.0;
        for _ in 0..=steps + 1 {
            other.watch(&config, &[0.0; 8], &error, 4, DT);
        }
        assert_eq!(other.state, FollowState::Yielded(YieldCause::TrackingError));
        // The wearer moves on along the skill: following resumes.
        let rate = 1.0 / r.duration();
        let mut s = 0.4;
        for _ in 0..300 {
            s += rate * DT;
            let (q, dq) = wearer(&r, s, rate);
            follower.advance(&m, &config, &q, &dq, DT);
        }
        assert_eq!(follower.state, FollowState::Following);
        assert!(follower.pacer.phase > paused, "it moves on");
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(24))]

        /// A wearer whose phase never goes back (segments of random paces, stops among them) is
        /// estimated with a phase that does not go back either (beyond a grid cell's rounding)
        /// and stays near theirs.
        #[test]
        fn monotone_motion_gives_a_monotone_phase(
            paces in proptest::collection::vec(0.0f64..1.6, 4..10),
        ) {
            let r = reference();
            let m = model(&r);
            let config = FollowConfig::default();
            let mut filter = PhaseFilter::default();
            filter.start(&m, 0.0, 1.0 / r.duration());
            let (mut s, mut last) = (0.0, 0.0);
            let segment = 0.4; // s of each pace
            for (k, &pace) in paces.iter().cycle().take(40).enumerate() {
                let rate = pace / r.duration();
                for _ in 0..(segment / DT) as usize {
                    s = (s + rate * DT).min(1.0);
                    let moving = if s < 1.0 { rate } else { 0.0 };
                    let (q, dq) = wearer(&r, s, moving);
                    let estimate = filter.step(&m, &config, &q, &dq, DT);
                    // Where the skill moves (its ends rest, and there the phase is a guess).
                    if (0.15..0.85).contains(&s) {
                        proptest::prop_assert!(
                            estimate >= last - 5e-3,
                            "{estimate} after {last} (segment {k})"
                        );
                        if s > 0.3 {
                            proptest::prop_assert!((estimate - s).abs() < 0.03, "{estimate} vs {s}");
                        }
                        last = last.max(estimate);
                    } else {
                        last = estimate;
                    }
                }
            }
        }
    }

    #[test]
    fn bad_configuration_names_the_key() {
        assert!(FollowConfig::default().validate().is_ok());
        let cases: [(FollowConfig, &str); 8] = [
            (
                FollowConfig {
                    catch_up_margin: -0.1,
                    ..Default::default()
                },
                "play.catch_up_margin",
            ),
            (
                FollowConfig {
                    pace_max: 3.0,
                    catch_up_margin: 0.5,
                    ..Default::default()
                },
                "play.catch_up_margin",
            ),
            (
                FollowConfig {
                    pace_min: 0.0,
                    ..Default::default()
                },
                "play.pace_min",
            ),
            (
                FollowConfig {
                    pace_max: 0.4,
                    ..Default::default()
                },
                "play.pace_max",
            ),
            (
                FollowConfig {
                    pace_max: 5.0,
                    ..Default::default()
                },
                "play.pace_max",
            ),
            (
                FollowConfig {
                    stiffness_max: 1.5,
                    ..Default::default()
                },
                "play.stiffness_max",
            ),
            (
                FollowConfig {
                    stiffness_min: 0.9,
                    ..Default::default()
                },
                "play.stiffness_max",
            ),
            (
                FollowConfig {
                    window_cells: 0,
                    ..Default::default()
                },
                "play.window_cells",
            ),
        ];
        for (config, key) in cases {
            let err = config.validate().unwrap_err().to_string();
            assert!(err.starts_with(key), "{key}: {err}");
        }
    }
}

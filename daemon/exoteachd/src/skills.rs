//! The daemon's demonstrations and skills: the storage (with the learner's file formats plugged
//! in) and a playable trajectory per trained skill, built once when the skill is loaded or trained.

use std::collections::{BTreeMap, BTreeSet};
use std::io::{self, Write};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use super::storage::{Codec, LoadProblem, ReadError, Storage, StorageError, StorageLimits};
use exoteach_control::control_loop::{Reference, SharedReference};
use exoteach_control::follow::{PhaseModel, PhaseModelError};
use exoteach_control::safety::SafetyLimits;
use exoteach_learn::demo::{Demo, DemoError};
use exoteach_learn::phase::PhaseTable;

// A phase table the learner accepts always fits the loop's filter.
const _: () = assert!(exoteach_learn::phase::MAX_PHASE_CELLS == shared_types::MAX_PHASE_CELLS);
use exoteach_learn::skill::{Skill, SkillError};
use exoteach_learn::trajectory::{Extreme, Trajectory, TrajectoryError};

/// A learned trajectory as the control loop plays it, with the phase model following needs
/// when the skill has one.
#[derive(Debug)]
pub struct Playable {
    trajectory: Trajectory,
    phase: Option<PhaseModel>,
}

impl Playable {
    /// `trajectory`, followable when the skill's `phase` table is given (`floor`: the
    /// emission's smallest deviation, rad; `velocity`: the joints' limits, rad/s, that bound
    /// following's catch-up).
    pub fn new(
        trajectory: Trajectory,
        phase: Option<&PhaseTable>,
        floor: f64,
        velocity: &[f64],
    ) -> Result<Playable, PhaseModelError> {
        let mut playable = Playable {
            trajectory,
            phase: None,
        };
        if let Some(table) = phase {
            let mut model = PhaseModel::new(&playable, &table.spread, floor)?;
            model.limit_velocity(velocity);
            playable.phase = Some(model);
        }
        Ok(playable)
    }
}

impl Reference for Playable {
    fn duration(&self) -> f64 {
        self.trajectory.duration()
    }
    fn n_joints(&self) -> usize {
        self.trajectory.n_joints()
    }
    fn evaluate(&self, t: f64, q: &mut [f64], dq: &mut [f64], ddq: &mut [f64]) {
        self.trajectory.evaluate(t, q, dq, ddq)
    }
    fn phase_model(&self) -> Option<&PhaseModel> {
        self.phase.as_ref()
    }
}

/// Demonstrations as CSV (`t,<joints>`).
#[derive(Debug, Clone, Copy)]
pub struct DemoCsv;

impl Codec for DemoCsv {
    type Value = Demo;
    type Error = DemoError;
    fn parse(&self, text: &str, path: &Path) -> Result<Demo, DemoError> {
        Demo::parse_csv(text, &path.display().to_string())
    }
    fn render(&self, demo: &Demo, out: &mut dyn Write) -> io::Result<()> {
        demo.write_csv_to(out)
    }
}

/// Skills as TOML.
#[derive(Debug, Clone, Copy)]
pub struct SkillToml;

impl Codec for SkillToml {
    type Value = Skill;
    type Error = SkillError;
    fn parse(&self, text: &str, path: &Path) -> Result<Skill, SkillError> {
        Skill::from_toml_str(text, &path.display().to_string())
    }
    fn render(&self, skill: &Skill, out: &mut dyn Write) -> io::Result<()> {
        let text = skill.to_toml_string().map_err(io::Error::other)?;
        out.write_all(text.as_bytes())
    }
}

/// A demonstration or skill the book cannot take, or a stored skill it cannot play.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum BookError {
    /// The skill has no file.
    #[error("{}: no such skill", path.display())]
    NoSuchSkill {
        /// Where its file would be.
        path: PathBuf,
    },
    /// A stored skill was trained for other joints.
    #[error("{}: joints {skill:?} are not the robot's {robot:?}; the skill cannot be played", path.display())]
    SkillJoints {
        /// The skill file.
        path: PathBuf,
        /// The skill's joints.
        skill: Vec<String>,
        /// The robot's.
        robot: Vec<String>,
    },
    /// A stored skill gives no trajectory.
    #[error("{}: cannot be played: {source}", path.display())]
    Unplayable {
        /// The skill file.
        path: PathBuf,
        /// Why.
        source: TrajectoryError,
    },
    /// A stored skill's trajectory leaves this robot's soft limits or velocity limits.
    #[error(
        "{}: joint {joint} at t = {time:.3} s: {what} {value:.4} beyond this robot's limit \
         {limit:.4}; the skill cannot be played",
        path.display()
    )]
    OutsideLimits {
        /// The skill file.
        path: PathBuf,
        /// The joint's name.
        joint: String,
        /// When, s of the skill's own time.
        time: f64,
        /// Which quantity: "position (rad)" or "speed (rad/s)".
        what: &'static str,
        /// Its value.
        value: f64,
        /// The limit it passes.
        limit: f64,
    },
    /// A skill played faster than this robot's velocity limits allow.
    #[error(
        "skill {name:?} at speed {speed}: joint {joint} reaches {value:.4} rad/s at t = {time:.3} s, \
         above its limit {limit:.4} rad/s"
    )]
    TooFast {
        /// The skill.
        name: String,
        /// The speed asked for.
        speed: f64,
        /// The joint's name.
        joint: String,
        /// When, s of the played time.
        time: f64,
        /// The speed reached, rad/s.
        value: f64,
        /// The joint's velocity limit, rad/s.
        limit: f64,
    },
    /// A skill whose phase table does not fit its trajectory.
    #[error("{}: {source}", path.display())]
    PhaseModel {
        /// The skill file.
        path: PathBuf,
        /// What does not fit.
        source: PhaseModelError,
    },
    /// `play --follow` of a skill that has no phase model.
    #[error(
        "skill {name:?} lacks the [phase] table --follow needs (trained by an older version): \
         retrain it"
    )]
    NotFollowable {
        /// The skill.
        name: String,
    },
    /// A demonstration of other joints.
    #[error("joints {demo:?} are not the robot's {robot:?}")]
    DemoJoints {
        /// The demonstration's joints.
        demo: Vec<String>,
        /// The robot's.
        robot: Vec<String>,
    },
    /// A trained skill that cannot be written.
    #[error("skill {name:?} cannot be written as TOML: {source}")]
    Toml {
        /// The skill.
        name: String,
        /// The serialiser's error.
        source: toml::ser::Error,
    },
    /// Reading or writing the data folder failed.
    #[error(transparent)]
    Storage(#[from] StorageError),
}

/// A file or skill found at open that is not available.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum OpenProblem {
    /// A file that could not be loaded.
    #[error(transparent)]
    File(LoadProblem),
    /// A skill that cannot be played on this robot.
    #[error(transparent)]
    Skill(BookError),
}

/// A playable skill: its trajectory (clamped to the robot's soft limits), duration and the
/// fastest point of each joint (for the speed a play may ask).
#[derive(Debug)]
struct Entry {
    playable: Arc<Playable>,
    duration: f64,
    fastest: Vec<Extreme>,
}

/// The stored demonstrations and skills, and the trajectories of the playable skills.
#[derive(Debug)]
pub struct SkillBook {
    store: Storage<DemoCsv, SkillToml>,
    trajectories: BTreeMap<String, Entry>,
    joints: Vec<String>,
    limits: SafetyLimits,
    spread_floor: f64,
}

impl SkillBook {
    /// Opens (and locks) the data folder for a robot with these joints and safety limits (a
    /// skill is checked against them), holding what `storage` allows; `spread_floor` (rad) is
    /// the phase models' smallest emission deviation. Returns the problems found (corrupt or
    /// oversized files moved aside, skills that do not fit the robot).
    pub fn open(
        data: &Path,
        joints: &[String],
        limits: SafetyLimits,
        storage: StorageLimits,
        spread_floor: f64,
    ) -> Result<(SkillBook, Vec<OpenProblem>), StorageError> {
        let (store, problems) = Storage::open(data, DemoCsv, SkillToml, storage)?;
        let mut messages: Vec<OpenProblem> = problems.into_iter().map(OpenProblem::File).collect();
        let mut book = SkillBook {
            store,
            trajectories: BTreeMap::new(),
            joints: joints.to_vec(),
            limits,
            spread_floor,
        };
        let names: Vec<String> = book.store.skill_names().map(str::to_owned).collect();
        for name in names {
            if let Err(problem) = book.build(&name) {
                messages.push(OpenProblem::Skill(problem));
            }
        }
        Ok((book, messages))
    }

    fn build(&mut self, name: &str) -> Result<(), BookError> {
        let path = self.store.skill_path(name);
        let Some(skill) = self.store.skill(name) else {
            return Err(BookError::NoSuchSkill { path });
        };
        // Whatever happens below, the skill's previous trajectory is no longer played.
        self.trajectories.remove(name);
        if skill.joints != self.joints {
            return Err(BookError::SkillJoints {
                path,
                skill: skill.joints.clone(),
                robot: self.joints.clone(),
            });
        }
        // The skill's curve as written (no clamp): it must stay inside this robot's soft limits
        // and velocity limits; the limits written in the skill count for nothing.
        let free = Trajectory::from_skill_within(skill, None, &[]).map_err(|source| {
            BookError::Unplayable {
                path: path.clone(),
                source,
            }
        })?;
        let limits = &self.limits;
        let mut fastest = Vec::with_capacity(self.joints.len());
        for (i, joint) in self.joints.iter().enumerate() {
            let e = free.extremes(i);
            let (lower, upper, velocity) =
                (limits.lower()[i], limits.upper()[i], limits.velocity()[i]);
            let outside = if e.lowest.value < lower {
                Some((e.lowest, "position (rad)", lower))
            } else if e.highest.value > upper {
                Some((e.highest, "position (rad)", upper))
            } else if e.fastest.value.abs() > velocity {
                Some((e.fastest, "speed (rad/s)", velocity))
            } else {
                None
            };
            if let Some((at, what, limit)) = outside {
                return Err(BookError::OutsideLimits {
                    path,
                    joint: joint.clone(),
                    time: at.time,
                    what,
                    value: at.value,
                    limit,
                });
            }
            fastest.push(e.fastest);
        }
        let robot: Vec<Option<(f64, f64)>> = (0..self.joints.len())
            .map(|i| Some((limits.lower()[i], limits.upper()[i])))
            .collect();
        let trajectory = Trajectory::from_skill_within(skill, None, &robot).map_err(|source| {
            BookError::Unplayable {
                path: path.clone(),
                source,
            }
        })?;
        let duration = trajectory.duration();
        let velocity = &limits.velocity()[..self.joints.len()];
        let playable = Playable::new(
            trajectory,
            skill.phase.as_ref(),
            self.spread_floor,
            velocity,
        )
        .map_err(|source| BookError::PhaseModel { path, source })?;
        self.trajectories.insert(
            name.to_owned(),
            Entry {
                playable: Arc::new(playable),
                duration,
                fastest,
            },
        );
        Ok(())
    }

    /// Checks that `skill` played at `speed` stays inside this robot's velocity limits (a
    /// speed that is not positive is the loop's refusal).
    pub fn check_speed(&self, skill: &str, speed: f64) -> Result<(), BookError> {
        let Some(entry) = self.trajectories.get(skill) else {
            return Ok(());
        };
        for (i, fastest) in entry.fastest.iter().enumerate() {
            let (value, limit) = (fastest.value * speed, self.limits.velocity()[i]);
            if value.abs() > limit {
                return Err(BookError::TooFast {
                    name: skill.to_owned(),
                    speed,
                    joint: self.joints[i].clone(),
                    time: fastest.time / speed,
                    value,
                    limit,
                });
            }
        }
        Ok(())
    }

    /// Checks that `skill` can be followed: it has a phase model and its fastest pace stays inside
    /// the velocity limits.
    pub fn check_follow(&self, skill: &str, pace_max: f64) -> Result<(), BookError> {
        let Some(entry) = self.trajectories.get(skill) else {
            return Ok(());
        };
        if entry.playable.phase_model().is_none() {
            return Err(BookError::NotFollowable {
                name: skill.to_owned(),
            });
        }
        self.check_speed(skill, pace_max)
    }

    /// Every skill with demonstrations or a trained model, sorted by name (bytes).
    pub fn names(&self) -> Vec<String> {
        let all: BTreeSet<&str> = self
            .store
            .demo_skills()
            .chain(self.store.skill_names())
            .collect();
        all.into_iter().map(str::to_owned).collect()
    }

    /// Number of stored demonstrations of `skill`.
    pub fn demo_count(&self, skill: &str) -> usize {
        self.store.demos(skill).count()
    }

    /// The numbers and files of the demonstrations of `skill`, in their numbers' order (read them
    /// with [`read_demo`]).
    pub fn demo_files(&self, skill: &str) -> Vec<(u32, PathBuf)> {
        self.store.demos(skill).collect()
    }

    /// Moves demonstration `n` of `skill`, found corrupt when read, to `corrupt/`; returns where
    /// it is now.
    pub fn set_aside_demo(&mut self, skill: &str, n: u32) -> Result<PathBuf, StorageError> {
        self.store.set_aside_demo(skill, n)
    }

    /// The storage's limits.
    pub fn limits(&self) -> StorageLimits {
        self.store.limits()
    }

    /// The playable trajectory of `skill` and its duration (s), if trained for this robot.
    pub fn trajectory(&self, skill: &str) -> Option<(SharedReference, f64)> {
        self.trajectories
            .get(skill)
            .map(|e| (Arc::clone(&e.playable) as SharedReference, e.duration))
    }

    /// How long the stored training of `skill` took, s, when its file records it.
    pub fn training_seconds(&self, skill: &str) -> Option<f64> {
        Some(self.store.skill(skill)?.training.as_ref()?.seconds)
    }

    /// Stores a new demonstration; returns its number.
    pub fn add_demo(&mut self, skill: &str, demo: &Demo) -> Result<u32, BookError> {
        if demo.joints() != self.joints.as_slice() {
            return Err(BookError::DemoJoints {
                demo: demo.joints().to_vec(),
                robot: self.joints.clone(),
            });
        }
        Ok(self.store.add_demo(skill, demo)?)
    }

    /// Stores (replaces) a trained skill and makes it playable.
    pub fn put_skill(&mut self, name: &str, skill: Skill) -> Result<(), BookError> {
        skill.to_toml_string().map_err(|source| BookError::Toml {
            name: name.to_owned(),
            source,
        })?;
        self.store.put_skill(name, skill)?;
        self.build(name)
    }
}

/// Reads a stored demonstration file (see [`SkillBook::demo_files`]), at most `max_bytes` of it.
pub fn read_demo(path: &Path, max_bytes: u64) -> Result<Demo, ReadError> {
    super::storage::read_file(&DemoCsv, path, max_bytes)
}

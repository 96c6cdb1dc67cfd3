//! Storage of demonstrations and skills: atomic writes, loading, moving corrupt files aside.
//!
//! Layout under the data folder:
//!
//! ```text
//! <data>/demos/<skill>/<n>.csv    one demonstration (n = 1, 2, ...; never overwritten)
//! <data>/skills/<skill>.toml      a trained skill (replaced atomically on retraining)
//! <data>/corrupt/<stamp>-<name>   files found unreadable at open, moved aside, never deleted
//! ```
//!
//! Every write goes through [`AtomicFile`]: a temporary file in the destination's folder, write,
//! fsync, rename over the destination, fsync of the folder. A crash at any point leaves either the
//! previous file or the new one, plus at worst a temporary file, which the next [`Storage::open`]
//! reports and moves aside.
//!
//! What the files contain is not this module's business: [`Storage`] is generic over two
//! [`Codec`]s, one for demonstrations and one for skills, which parse (validate) and render the
//! contents. The runtime plugs in the learner's formats like this:
//!
//! ```text
//! struct DemoCsv;
//! impl Codec for DemoCsv {
//!     type Value = exoteach::learn::demo::Demo;
//!     type Error = exoteach::learn::demo::DemoError;
//!     fn parse(&self, text: &str, path: &Path) -> Result<Demo, DemoError> {
//!         Demo::parse_csv(text, &path.display().to_string())
//!     }
//!     fn render(&self, demo: &Demo) -> String { demo.to_csv() }
//! }
//! // and SkillToml with Skill::from_toml_str / Skill::to_toml_string, then
//! let (storage, problems) = Storage::open(data_dir, DemoCsv, SkillToml)?;
//! for p in &problems { tracing::warn!("{p}"); }
//! ```

use std::collections::BTreeMap;
use std::fmt;
use std::fs::{self, File, OpenOptions};
use std::io::{self, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{SystemTime, UNIX_EPOCH};

/// Longest skill name, bytes (it must fit the wire's fixed-size, NUL-padded skill field).
pub const MAX_SKILL_NAME_LEN: usize = 63;

/// How a kind of file is parsed (validated) and rendered.
pub trait Codec {
    /// What a file holds once parsed.
    type Value;
    /// Why a file's text is not a valid value; names the line or field.
    type Error: fmt::Display;
    /// Parses the text of the file at `path` (the path is for error messages).
    fn parse(&self, text: &str, path: &Path) -> Result<Self::Value, Self::Error>;
    /// Renders a value as the text of its file; `parse(render(v))` must give `v` back.
    fn render(&self, value: &Self::Value) -> String;
}

/// A failed storage operation, naming the path.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum StorageError {
    /// A file system operation failed.
    #[error("{}: cannot {op}: {source}", path.display())]
    Io {
        /// The path.
        path: PathBuf,
        /// What was being done.
        op: &'static str,
        /// The operating system's error.
        source: io::Error,
    },
    /// A skill name breaks the naming rule.
    #[error(transparent)]
    Name(#[from] NameError),
}

/// A skill name that cannot be used, with the rule broken.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("skill name {name:?}: {rule}")]
pub struct NameError {
    /// The name.
    pub name: String,
    /// The rule.
    pub rule: &'static str,
}

/// Checks a skill name: 1 to [`MAX_SKILL_NAME_LEN`] ASCII letters, digits, `_` or `-`, starting
/// with a letter or a digit (so a name is always a plain, visible file name).
pub fn validate_skill_name(name: &str) -> Result<(), NameError> {
    let rule = if name.is_empty() {
        Some("must not be empty")
    } else if name.len() > MAX_SKILL_NAME_LEN {
        Some("must be at most 63 bytes")
    } else if !name
        .bytes()
        .all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-')
    {
        Some("may contain only ASCII letters, digits, '_' and '-'")
    } else if !name.as_bytes()[0].is_ascii_alphanumeric() {
        Some("must start with a letter or a digit")
    } else {
        None
    };
    match rule {
        Some(rule) => Err(NameError {
            name: name.to_owned(),
            rule,
        }),
        None => Ok(()),
    }
}

fn io_err<'a>(path: &'a Path, op: &'static str) -> impl FnOnce(io::Error) -> StorageError + 'a {
    move |source| StorageError::Io {
        path: path.to_path_buf(),
        op,
        source,
    }
}

/// Marks the temporary files of [`AtomicFile`]: `.<name>.tmp-<pid>-<n>`.
const TMP_MARK: &str = ".tmp-";

/// A file written atomically: created as a temporary file next to its destination, renamed
/// over it by [`AtomicFile::commit`]. Dropped without a commit, it removes its temporary file.
#[derive(Debug)]
pub struct AtomicFile {
    file: File,
    tmp: PathBuf,
    dest: PathBuf,
    committed: bool,
}

impl AtomicFile {
    /// Starts writing `dest` (whose folder must exist).
    pub fn create(dest: &Path) -> Result<AtomicFile, StorageError> {
        static COUNTER: AtomicU64 = AtomicU64::new(0);
        let name = dest
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let n = COUNTER.fetch_add(1, Ordering::Relaxed);
        let tmp = dest.with_file_name(format!(".{name}{TMP_MARK}{}-{n}", std::process::id()));
        let file = OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&tmp)
            .map_err(io_err(&tmp, "create"))?;
        Ok(AtomicFile {
            file,
            tmp,
            dest: dest.to_path_buf(),
            committed: false,
        })
    }

    /// The temporary file's path.
    pub fn temp_path(&self) -> &Path {
        &self.tmp
    }

    /// Appends bytes to the temporary file.
    pub fn write_all(&mut self, bytes: &[u8]) -> Result<(), StorageError> {
        self.file
            .write_all(bytes)
            .map_err(io_err(&self.tmp, "write"))
    }

    /// Flushes the temporary file to the disk (fsync).
    pub fn sync(&mut self) -> Result<(), StorageError> {
        self.file.sync_all().map_err(io_err(&self.tmp, "fsync"))
    }

    /// fsync, rename over the destination, fsync of the folder: after it returns, the new
    /// contents survive a crash.
    pub fn commit(mut self) -> Result<(), StorageError> {
        self.sync()?;
        fs::rename(&self.tmp, &self.dest).map_err(io_err(&self.dest, "rename into place"))?;
        self.committed = true;
        sync_parent(&self.dest)
    }
}

impl Drop for AtomicFile {
    fn drop(&mut self) {
        if !self.committed {
            // Our own uncommitted temporary file, never user data; a failure leaves it for the
            // next open to move aside.
            let _ = fs::remove_file(&self.tmp);
        }
    }
}

/// Writes `bytes` to `dest` atomically (see [`AtomicFile`]).
pub fn write_atomic(dest: &Path, bytes: &[u8]) -> Result<(), StorageError> {
    let mut f = AtomicFile::create(dest)?;
    f.write_all(bytes)?;
    f.commit()
}

fn sync_dir(dir: &Path) -> Result<(), StorageError> {
    File::open(dir)
        .and_then(|d| d.sync_all())
        .map_err(io_err(dir, "fsync the folder"))
}

/// fsync of the folder holding `path` (`.` for a bare file name, whose parent is empty).
fn sync_parent(path: &Path) -> Result<(), StorageError> {
    match path.parent() {
        Some(dir) if dir.as_os_str().is_empty() => sync_dir(Path::new(".")),
        Some(dir) => sync_dir(dir),
        None => Ok(()),
    }
}

fn create_dir(dir: &Path) -> Result<(), StorageError> {
    if dir.is_dir() {
        return Ok(());
    }
    fs::create_dir_all(dir).map_err(io_err(dir, "create the folder"))?;
    sync_parent(dir)
}

/// What is wrong with a file found at open.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ProblemKind {
    /// Its contents are not valid (the codec's error, or not UTF-8).
    Corrupt(String),
    /// A temporary file left by a write that was interrupted before its rename; the file it
    /// was to replace, if any, is intact.
    IncompleteWrite,
    /// A name that does not belong in the layout; left where it is.
    Unrecognised,
    /// It could not be read; left where it is.
    Unreadable(String),
}

/// Where a problem file is now.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Disposition {
    /// Moved aside to this path.
    MovedTo(PathBuf),
    /// Left in place.
    LeftInPlace,
    /// Moving it aside failed (it is still in place).
    MoveFailed(String),
}

/// A file found at open that was not loaded.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LoadProblem {
    /// The file, as found.
    pub path: PathBuf,
    /// What is wrong with it.
    pub kind: ProblemKind,
    /// Where it is now.
    pub disposition: Disposition,
}

impl fmt::Display for LoadProblem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: ", self.path.display())?;
        match &self.kind {
            ProblemKind::Corrupt(why) => write!(f, "corrupt: {why}")?,
            ProblemKind::IncompleteWrite => write!(f, "left by an interrupted write")?,
            ProblemKind::Unrecognised => write!(f, "not part of the data layout, ignored")?,
            ProblemKind::Unreadable(why) => write!(f, "unreadable: {why}")?,
        }
        match &self.disposition {
            Disposition::MovedTo(p) => write!(f, "; moved to {}", p.display()),
            Disposition::LeftInPlace => Ok(()),
            Disposition::MoveFailed(why) => write!(f, "; could not move it aside: {why}"),
        }
    }
}

impl std::error::Error for LoadProblem {}

/// The demonstrations and skills of a data folder, loaded, and the way to add to them.
#[derive(Debug)]
pub struct Storage<D: Codec, S: Codec> {
    root: PathBuf,
    demo_codec: D,
    skill_codec: S,
    demos: BTreeMap<String, BTreeMap<u32, D::Value>>,
    skills: BTreeMap<String, S::Value>,
}

/// The number of a demonstration file name `<n>.csv` (n >= 1, no leading zero), if it is one.
fn demo_number(name: &str) -> Option<u32> {
    let digits = name.strip_suffix(".csv")?;
    if digits.is_empty() || digits.starts_with('0') || !digits.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    digits.parse().ok()
}

/// UTC `YYYYMMDDTHHMMSSZ` of a time.
fn utc_stamp(time: SystemTime) -> String {
    let secs = time.duration_since(UNIX_EPOCH).map_or(0, |d| d.as_secs());
    let t = shared_types::time::UtcTime::from_unix_seconds(secs);
    format!(
        "{:04}{:02}{:02}T{:02}{:02}{:02}Z",
        t.year, t.month, t.day, t.hour, t.minute, t.second
    )
}

/// Accumulates the problems of one open and moves files aside.
struct Scan {
    corrupt_dir: PathBuf,
    stamp: String,
    root: PathBuf,
    problems: Vec<LoadProblem>,
}

impl Scan {
    fn leave(&mut self, path: PathBuf, kind: ProblemKind) {
        self.problems.push(LoadProblem {
            path,
            kind,
            disposition: Disposition::LeftInPlace,
        });
    }

    fn move_aside(&mut self, path: PathBuf, kind: ProblemKind) {
        let disposition = match self.try_move(&path) {
            Ok(dest) => Disposition::MovedTo(dest),
            Err(e) => Disposition::MoveFailed(e.to_string()),
        };
        self.problems.push(LoadProblem {
            path,
            kind,
            disposition,
        });
    }

    fn try_move(&self, path: &Path) -> Result<PathBuf, StorageError> {
        create_dir(&self.corrupt_dir)?;
        let rel = path.strip_prefix(&self.root).unwrap_or(path);
        let flat: Vec<String> = rel
            .components()
            .map(|c| c.as_os_str().to_string_lossy().into_owned())
            .collect();
        let base = format!("{}-{}", self.stamp, flat.join("_"));
        let mut dest = self.corrupt_dir.join(&base);
        let mut k = 1;
        while dest.exists() {
            dest = self.corrupt_dir.join(format!("{base}.{k}"));
            k += 1;
        }
        fs::rename(path, &dest).map_err(io_err(path, "move aside"))?;
        sync_parent(path)?;
        sync_dir(&self.corrupt_dir)?;
        Ok(dest)
    }

    /// Reads and parses one file; a problem is recorded and `None` returned.
    fn load<C: Codec>(&mut self, codec: &C, path: PathBuf) -> Option<C::Value> {
        let bytes = match fs::read(&path) {
            Ok(b) => b,
            Err(e) => {
                self.leave(path, ProblemKind::Unreadable(e.to_string()));
                return None;
            }
        };
        let text = match String::from_utf8(bytes) {
            Ok(t) => t,
            Err(e) => {
                let why = format!("not UTF-8 text (byte {})", e.utf8_error().valid_up_to());
                self.move_aside(path, ProblemKind::Corrupt(why));
                return None;
            }
        };
        match codec.parse(&text, &path) {
            Ok(v) => Some(v),
            Err(e) => {
                self.move_aside(path, ProblemKind::Corrupt(e.to_string()));
                None
            }
        }
    }

    /// The entries of a folder, sorted by name; a folder that cannot be listed is a problem.
    fn entries(&mut self, dir: &Path) -> Vec<(String, PathBuf, bool)> {
        let read = match fs::read_dir(dir) {
            Ok(r) => r,
            Err(e) => {
                self.leave(dir.to_path_buf(), ProblemKind::Unreadable(e.to_string()));
                return Vec::new();
            }
        };
        let mut out = Vec::new();
        for entry in read.flatten() {
            let path = entry.path();
            let is_dir = entry.file_type().is_ok_and(|t| t.is_dir());
            match entry.file_name().into_string() {
                Ok(name) => out.push((name, path, is_dir)),
                Err(_) => self.leave(path, ProblemKind::Unrecognised),
            }
        }
        out.sort();
        out
    }

    /// Handles a name that is not a valid entry: interrupted writes are moved aside, anything
    /// else is reported and left alone.
    fn stray(&mut self, name: &str, path: PathBuf) {
        if name.starts_with('.') && name.contains(TMP_MARK) {
            self.move_aside(path, ProblemKind::IncompleteWrite);
        } else {
            self.leave(path, ProblemKind::Unrecognised);
        }
    }
}

impl<D: Codec, S: Codec> Storage<D, S> {
    /// Opens the data folder `root` (creating its folders) and loads every demonstration and
    /// skill. What cannot be loaded is returned as problems, corrupt files and interrupted writes
    /// moved to `<root>/corrupt/`; nothing is deleted. Fails only when a folder cannot be made.
    pub fn open(
        root: impl Into<PathBuf>,
        demo_codec: D,
        skill_codec: S,
    ) -> Result<(Storage<D, S>, Vec<LoadProblem>), StorageError> {
        let root = root.into();
        create_dir(&root.join("demos"))?;
        create_dir(&root.join("skills"))?;
        let mut scan = Scan {
            corrupt_dir: root.join("corrupt"),
            stamp: utc_stamp(SystemTime::now()),
            root: root.clone(),
            problems: Vec::new(),
        };
        let mut storage = Storage {
            root,
            demo_codec,
            skill_codec,
            demos: BTreeMap::new(),
            skills: BTreeMap::new(),
        };
        for (skill, dir, is_dir) in scan.entries(&storage.root.join("demos")) {
            if !is_dir || validate_skill_name(&skill).is_err() {
                scan.stray(&skill, dir);
                continue;
            }
            let mut loaded = BTreeMap::new();
            for (name, path, is_dir) in scan.entries(&dir) {
                match demo_number(&name) {
                    Some(n) if !is_dir => {
                        if let Some(v) = scan.load(&storage.demo_codec, path) {
                            loaded.insert(n, v);
                        }
                    }
                    _ => scan.stray(&name, path),
                }
            }
            if !loaded.is_empty() {
                storage.demos.insert(skill, loaded);
            }
        }
        for (name, path, is_dir) in scan.entries(&storage.root.join("skills")) {
            match name.strip_suffix(".toml") {
                Some(skill) if !is_dir && validate_skill_name(skill).is_ok() => {
                    let skill = skill.to_owned();
                    if let Some(v) = scan.load(&storage.skill_codec, path) {
                        storage.skills.insert(skill, v);
                    }
                }
                _ => scan.stray(&name, path),
            }
        }
        Ok((storage, scan.problems))
    }

    /// The data folder.
    pub fn root(&self) -> &Path {
        &self.root
    }

    /// The path of demonstration `n` of `skill`.
    pub fn demo_path(&self, skill: &str, n: u32) -> PathBuf {
        self.root.join("demos").join(skill).join(format!("{n}.csv"))
    }

    /// The path of the skill file of `skill`.
    pub fn skill_path(&self, skill: &str) -> PathBuf {
        self.root.join("skills").join(format!("{skill}.toml"))
    }

    /// Stores a new demonstration of `skill` as the next free `<n>.csv` (never overwriting a
    /// file) and returns `n`.
    pub fn add_demo(&mut self, skill: &str, demo: D::Value) -> Result<u32, StorageError> {
        validate_skill_name(skill)?;
        let dir = self.root.join("demos").join(skill);
        create_dir(&dir)?;
        let mut n = self
            .demos
            .get(skill)
            .and_then(|d| d.keys().next_back())
            .map_or(1, |n| n + 1);
        while self.demo_path(skill, n).exists() {
            n += 1;
        }
        let text = self.demo_codec.render(&demo);
        write_atomic(&self.demo_path(skill, n), text.as_bytes())?;
        self.demos
            .entry(skill.to_owned())
            .or_default()
            .insert(n, demo);
        Ok(n)
    }

    /// Stores (or atomically replaces) the skill file of `skill`.
    pub fn put_skill(&mut self, skill: &str, value: S::Value) -> Result<(), StorageError> {
        validate_skill_name(skill)?;
        let text = self.skill_codec.render(&value);
        write_atomic(&self.skill_path(skill), text.as_bytes())?;
        self.skills.insert(skill.to_owned(), value);
        Ok(())
    }

    /// The demonstrations of `skill`, by number.
    pub fn demos(&self, skill: &str) -> impl Iterator<Item = (u32, &D::Value)> {
        self.demos
            .get(skill)
            .into_iter()
            .flat_map(|d| d.iter().map(|(n, v)| (*n, v)))
    }

    /// The names of the skills that have demonstrations, sorted.
    pub fn demo_skills(&self) -> impl Iterator<Item = &str> {
        self.demos.keys().map(String::as_str)
    }

    /// The trained skill `skill`, if stored.
    pub fn skill(&self, skill: &str) -> Option<&S::Value> {
        self.skills.get(skill)
    }

    /// The names of the trained skills, sorted.
    pub fn skill_names(&self) -> impl Iterator<Item = &str> {
        self.skills.keys().map(String::as_str)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn utc_stamp_matches_known_dates() {
        let at = |s: u64| utc_stamp(UNIX_EPOCH + std::time::Duration::from_secs(s));
        assert_eq!(at(0), "19700101T000000Z");
        // 2000-02-29 12:34:56 UTC (a leap day of a century leap year).
        assert_eq!(at(951_827_696), "20000229T123456Z");
        // 2026-12-12 06:07:18 UTC.
        assert_eq!(at(1_797_055_638), "20261212T060718Z");
    }

    #[test]
    fn demo_numbers_are_plain_positive_integers() {
        assert_eq!(demo_number("1.csv"), Some(1));
        assert_eq!(demo_number("42.csv"), Some(42));
        for bad in [
            "0.csv",
            "01.csv",
            "-1.csv",
            "+1.csv",
            ".csv",
            "1.CSV",
            "1.csv.bak",
            "a.csv",
        ] {
            assert_eq!(demo_number(bad), None, "{bad}");
        }
        assert_eq!(demo_number("99999999999.csv"), None);
    }
}

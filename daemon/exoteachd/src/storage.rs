//! Storage of demonstrations and skills: atomic writes, loading, moving corrupt files aside.
//!
//! Layout under the data folder:
//!
//! ```text
//! <data>/demos/<skill>/<n>.csv    one demonstration (n = 1, 2, ...; never overwritten)
//! <data>/skills/<skill>.toml      a trained skill (replaced atomically on retraining)
//! <data>/corrupt/<stamp>-<name>   files found unreadable at open, moved aside, never deleted
//! <data>/rejected/<stamp>-<name>  files larger than [`StorageLimits::max_file_bytes`], moved
//!                                 aside unread
//! <data>/exoteachd.lock           locked (flock) by the one daemon that uses the folder
//! ```
//!
//! Every write goes through [`AtomicFile`]: a temporary file in the destination's folder, write,
//! fsync, then a rename over the destination (skills) or a link that never replaces a file
//! (demonstrations), fsync of the folder. A crash at any point leaves either the previous file or
//! the new one, plus at worst a temporary file, which the next [`Storage::open`] reports and moves
//! aside. Demonstrations stay on disk, unread at open: the storage keeps their numbers and
//! sizes, and [`read_file`] reads (and checks) one when it is needed (for training).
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
//!     fn render(&self, demo: &Demo, out: &mut dyn Write) -> io::Result<()> {
//!         demo.write_csv_to(out)
//!     }
//! }
//! // and SkillToml with Skill::from_toml_str / Skill::to_toml_string, then
//! let (storage, problems) = Storage::open(data_dir, DemoCsv, SkillToml, limits)?;
//! for p in &problems { tracing::warn!("{p}"); }
//! ```

use std::collections::BTreeMap;
use std::fmt;
use std::fs::{self, File, OpenOptions, TryLockError};
use std::io::{self, BufWriter, Read, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{SystemTime, UNIX_EPOCH};

use serde::{Deserialize, Serialize};
use shared_types::text::check_skill_name;
use shared_types::{SKILL_NAME_CAP, ValidationError};

/// How a kind of file is parsed (validated) and rendered.
pub trait Codec {
    /// What a file holds once parsed.
    type Value;
    /// Why a file's text is not a valid value; names the line or field.
    type Error: fmt::Display;
    /// Parses the text of the file at `path` (the path is for error messages).
    fn parse(&self, text: &str, path: &Path) -> Result<Self::Value, Self::Error>;
    /// Writes a value as the text of its file; parsing that text must give the value back.
    fn render(&self, value: &Self::Value, out: &mut dyn Write) -> io::Result<()>;
}

/// What a data folder may hold (configuration `[storage]`); a write beyond them is refused with
/// [`StorageError::Limit`] and changes nothing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StorageLimits {
    /// Demonstrations per skill at most.
    #[serde(default = "defaults::max_demos_per_skill")]
    pub max_demos_per_skill: u32,
    /// Bytes of demonstrations and skills in total at most.
    #[serde(default = "defaults::max_total_bytes")]
    pub max_total_bytes: u64,
    /// Bytes of one file at most: larger ones are never written, and found at open they are
    /// moved to `rejected/` without being read.
    #[serde(default = "defaults::max_file_bytes")]
    pub max_file_bytes: u64,
}

mod defaults {
    pub fn max_demos_per_skill() -> u32 {
        100
    }
    pub fn max_total_bytes() -> u64 {
        1 << 30
    }
    pub fn max_file_bytes() -> u64 {
        // A demonstration of 600,000 samples of 8 joints takes about 110 MB.
        256 << 20
    }
}

impl Default for StorageLimits {
    fn default() -> Self {
        StorageLimits {
            max_demos_per_skill: defaults::max_demos_per_skill(),
            max_total_bytes: defaults::max_total_bytes(),
            max_file_bytes: defaults::max_file_bytes(),
        }
    }
}

/// The limit a refused write would have broken.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum Limit {
    /// The skill has its most demonstrations.
    #[error(
        "skill {skill:?} has {max} demonstrations, the most `storage.max_demos_per_skill` allows"
    )]
    DemosPerSkill {
        /// The skill.
        skill: String,
        /// The limit.
        max: u32,
    },
    /// The data folder would hold too many bytes.
    #[error(
        "storing {bytes} more bytes would bring the data folder to {total}, over \
         `storage.max_total_bytes` = {max}"
    )]
    TotalBytes {
        /// The file's size.
        bytes: u64,
        /// The total it would give.
        total: u64,
        /// The limit.
        max: u64,
    },
    /// The file would be too large.
    #[error("the file would take {bytes} bytes, over `storage.max_file_bytes` = {max}")]
    FileBytes {
        /// The file's size (at least).
        bytes: u64,
        /// The limit.
        max: u64,
    },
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
    /// A skill name breaks the naming rule (the wire's: [`check_skill_name`]).
    #[error("skill name {name:?}: {source}")]
    Name {
        /// The name.
        name: String,
        /// The rule broken.
        source: ValidationError,
    },
    /// Another process uses the data folder.
    #[error(
        "{}: the data folder is in use by another exoteachd ({}); stop it first or give this one \
         another data folder",
        path.display(),
        holder.map_or("pid unknown".to_owned(), |pid| format!("pid {pid}"))
    )]
    Locked {
        /// The lock file.
        path: PathBuf,
        /// The process that holds it, as it wrote in the file.
        holder: Option<u32>,
    },
    /// A configured limit would be exceeded; nothing was written.
    #[error(transparent)]
    Limit(#[from] Limit),
}

/// Checks a skill name against the one rule of the wire and the storage.
fn check_name(name: &str) -> Result<(), StorageError> {
    check_skill_name(name, SKILL_NAME_CAP, "skill").map_err(|source| StorageError::Name {
        name: name.to_owned(),
        source,
    })
}

/// The name of the lock file in a data folder.
pub const LOCK_FILE: &str = "exoteachd.lock";

/// An exclusive lock (flock) on a data folder, held for the life of the value; the lock file
/// says which process holds it.
#[derive(Debug)]
pub struct DataLock {
    _file: File,
}

impl DataLock {
    /// Takes the lock of the data folder `root` (which must exist), or says who holds it.
    pub fn acquire(root: &Path) -> Result<DataLock, StorageError> {
        let path = root.join(LOCK_FILE);
        let mut file = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&path)
            .map_err(io_err(&path, "open the lock file"))?;
        match file.try_lock() {
            Ok(()) => {}
            Err(TryLockError::WouldBlock) => {
                let mut text = String::new();
                let _ = (&mut file).take(32).read_to_string(&mut text);
                return Err(StorageError::Locked {
                    holder: text.trim().parse().ok(),
                    path,
                });
            }
            Err(TryLockError::Error(source)) => {
                return Err(StorageError::Io {
                    path,
                    op: "lock",
                    source,
                });
            }
        }
        file.set_len(0)
            .and_then(|()| file.write_all(format!("{}\n", std::process::id()).as_bytes()))
            .map_err(io_err(&path, "write the lock file"))?;
        Ok(DataLock { _file: file })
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

    /// Writes `value` with `codec` (buffered) and returns the file's size; stops with
    /// [`Limit::FileBytes`] as soon as it grows past `max_bytes`.
    fn render<C: Codec>(
        &mut self,
        codec: &C,
        value: &C::Value,
        max_bytes: u64,
    ) -> Result<u64, StorageError> {
        let mut out = BufWriter::new(Capped {
            file: &mut self.file,
            written: 0,
            max: max_bytes,
        });
        let written = codec
            .render(value, &mut out)
            .and_then(|()| out.flush())
            .map(|()| out.get_ref().written);
        match written {
            Ok(bytes) => Ok(bytes),
            Err(_) if out.get_ref().written > max_bytes => Err(Limit::FileBytes {
                bytes: out.get_ref().written,
                max: max_bytes,
            }
            .into()),
            Err(source) => Err(StorageError::Io {
                path: self.tmp.clone(),
                op: "write",
                source,
            }),
        }
    }

    /// fsync, rename over the destination, fsync of the folder: after it returns, the new
    /// contents survive a crash.
    pub fn commit(mut self) -> Result<(), StorageError> {
        self.sync()?;
        fs::rename(&self.tmp, &self.dest).map_err(io_err(&self.dest, "rename into place"))?;
        self.committed = true;
        sync_parent(&self.dest)
    }

    /// fsync, then puts the file at `dest` unless a file is there already (a hard link, which
    /// never replaces: `Ok(false)` and the temporary file is kept for another try), fsync of the
    /// folder.
    pub fn commit_new(&mut self, dest: &Path) -> Result<bool, StorageError> {
        self.sync()?;
        match fs::hard_link(&self.tmp, dest) {
            Ok(()) => {}
            Err(e) if e.kind() == io::ErrorKind::AlreadyExists => return Ok(false),
            Err(source) => {
                return Err(StorageError::Io {
                    path: dest.to_path_buf(),
                    op: "link into place",
                    source,
                });
            }
        }
        self.committed = true;
        // The file is in place; a temporary name that cannot be removed is a second link to it,
        // which the next open moves aside.
        let _ = fs::remove_file(&self.tmp);
        sync_parent(dest)?;
        Ok(true)
    }
}

/// A writer that counts its bytes and fails once they exceed `max`.
struct Capped<'a> {
    file: &'a mut File,
    written: u64,
    max: u64,
}

impl Write for Capped<'_> {
    fn write(&mut self, bytes: &[u8]) -> io::Result<usize> {
        self.written += bytes.len() as u64;
        if self.written > self.max {
            return Err(io::Error::other("over the file size limit"));
        }
        self.file.write_all(bytes)?;
        Ok(bytes.len())
    }
    fn flush(&mut self) -> io::Result<()> {
        self.file.flush()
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
    /// It is larger than any file the storage writes: moved to `rejected/` without being read.
    TooLarge {
        /// Its size.
        bytes: u64,
        /// [`StorageLimits::max_file_bytes`].
        max: u64,
    },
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
            ProblemKind::TooLarge { bytes, max } => write!(
                f,
                "{bytes} bytes, more than any demonstration or skill (`storage.max_file_bytes` = \
                 {max}); not read"
            )?,
        }
        match &self.disposition {
            Disposition::MovedTo(p) => write!(f, "; moved to {}", p.display()),
            Disposition::LeftInPlace => Ok(()),
            Disposition::MoveFailed(why) => write!(f, "; could not move it aside: {why}"),
        }
    }
}

impl std::error::Error for LoadProblem {}

/// Why a file could not be read as a value; names the file.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ReadError {
    /// Opening or reading failed.
    #[error("{}: cannot read: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The operating system's error.
        source: io::Error,
    },
    /// Larger than any file the storage writes; not read.
    #[error("{}: {bytes} bytes, over `storage.max_file_bytes` = {max}; not read", path.display())]
    TooLarge {
        /// The file.
        path: PathBuf,
        /// Its size (at least).
        bytes: u64,
        /// The limit.
        max: u64,
    },
    /// Not UTF-8 text.
    #[error("{}: not UTF-8 text (byte {at})", path.display())]
    NotUtf8 {
        /// The file.
        path: PathBuf,
        /// The first byte that is not.
        at: usize,
    },
    /// The codec refused the text (its message names the file and the line or field).
    #[error("{0}")]
    Invalid(String),
}

/// Reads the file at `path` with `codec`, reading nothing of a file larger than `max_bytes` (and
/// no more than `max_bytes + 1` bytes of one that grows while it is read).
pub fn read_file<C: Codec>(codec: &C, path: &Path, max_bytes: u64) -> Result<C::Value, ReadError> {
    let io = |source| ReadError::Io {
        path: path.to_path_buf(),
        source,
    };
    let too_large = |bytes| ReadError::TooLarge {
        path: path.to_path_buf(),
        bytes,
        max: max_bytes,
    };
    let file = File::open(path).map_err(io)?;
    let size = file.metadata().map_err(io)?.len();
    if size > max_bytes {
        return Err(too_large(size));
    }
    let mut bytes = Vec::with_capacity(size as usize);
    file.take(max_bytes + 1)
        .read_to_end(&mut bytes)
        .map_err(io)?;
    if bytes.len() as u64 > max_bytes {
        return Err(too_large(bytes.len() as u64));
    }
    let text = String::from_utf8(bytes).map_err(|e| ReadError::NotUtf8 {
        path: path.to_path_buf(),
        at: e.utf8_error().valid_up_to(),
    })?;
    codec
        .parse(&text, path)
        .map_err(|e| ReadError::Invalid(e.to_string()))
}

/// The demonstrations and skills of a data folder, and the way to add to them. Demonstrations
/// are known by number and size and stay on disk; skills are loaded.
#[derive(Debug)]
pub struct Storage<D: Codec, S: Codec> {
    root: PathBuf,
    demo_codec: D,
    skill_codec: S,
    limits: StorageLimits,
    demos: BTreeMap<String, BTreeMap<u32, u64>>,
    skills: BTreeMap<String, (S::Value, u64)>,
    _lock: DataLock,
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

/// What a folder entry is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
enum EntryKind {
    /// A regular file.
    File,
    /// A folder.
    Folder,
    /// Anything else (symbolic link, device, FIFO, socket): never opened.
    Other,
}

/// One entry of a folder.
#[derive(Debug, PartialEq, Eq, PartialOrd, Ord)]
struct Entry {
    name: String,
    path: PathBuf,
    kind: EntryKind,
}

/// Moves `path` (under `root`) into `dir` as `<stamp>-<its path under root, '/' as '_'>`, with a
/// `.<k>` suffix if that is taken; never replaces a file.
fn move_into(root: &Path, path: &Path, dir: &Path, stamp: &str) -> Result<PathBuf, StorageError> {
    create_dir(dir)?;
    let rel = path.strip_prefix(root).unwrap_or(path);
    let flat: Vec<String> = rel
        .components()
        .map(|c| c.as_os_str().to_string_lossy().into_owned())
        .collect();
    let base = format!("{stamp}-{}", flat.join("_"));
    let mut dest = dir.join(&base);
    let mut k = 1;
    while dest.exists() {
        dest = dir.join(format!("{base}.{k}"));
        k += 1;
    }
    fs::rename(path, &dest).map_err(io_err(path, "move aside"))?;
    sync_parent(path)?;
    sync_dir(dir)?;
    Ok(dest)
}

/// Accumulates the problems of one open and moves files aside.
struct Scan {
    corrupt_dir: PathBuf,
    rejected_dir: PathBuf,
    stamp: String,
    root: PathBuf,
    max_file_bytes: u64,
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
        let dir = match kind {
            ProblemKind::TooLarge { .. } => self.rejected_dir.clone(),
            _ => self.corrupt_dir.clone(),
        };
        let disposition = match self.try_move(&path, &dir) {
            Ok(dest) => Disposition::MovedTo(dest),
            Err(e) => Disposition::MoveFailed(e.to_string()),
        };
        self.problems.push(LoadProblem {
            path,
            kind,
            disposition,
        });
    }

    fn try_move(&self, path: &Path, dir: &Path) -> Result<PathBuf, StorageError> {
        move_into(&self.root, path, dir, &self.stamp)
    }

    /// The size of a demonstration file, which is not read here (the training worker reads and
    /// checks it): one larger than any legal file is moved aside, one that cannot be examined
    /// is left where it is.
    fn demo_size(&mut self, path: PathBuf) -> Option<u64> {
        match fs::symlink_metadata(&path) {
            Ok(meta) if meta.len() > self.max_file_bytes => {
                let kind = ProblemKind::TooLarge {
                    bytes: meta.len(),
                    max: self.max_file_bytes,
                };
                self.move_aside(path, kind);
                None
            }
            Ok(meta) => Some(meta.len()),
            Err(e) => {
                self.leave(path, ProblemKind::Unreadable(e.to_string()));
                None
            }
        }
    }

    /// Reads and parses one file (see [`read_file`]); a problem is recorded and `None` returned.
    /// Returns the value and the file's size.
    fn load<C: Codec>(&mut self, codec: &C, path: PathBuf) -> Option<(C::Value, u64)> {
        match read_file(codec, &path, self.max_file_bytes) {
            Ok(value) => {
                let bytes = fs::metadata(&path).map_or(0, |m| m.len());
                Some((value, bytes))
            }
            Err(ReadError::Io { source, .. }) => {
                self.leave(path, ProblemKind::Unreadable(source.to_string()));
                None
            }
            Err(ReadError::TooLarge { bytes, max, .. }) => {
                self.move_aside(path, ProblemKind::TooLarge { bytes, max });
                None
            }
            Err(ReadError::NotUtf8 { at, .. }) => {
                let why = format!("not UTF-8 text (byte {at})");
                self.move_aside(path, ProblemKind::Corrupt(why));
                None
            }
            Err(ReadError::Invalid(why)) => {
                self.move_aside(path, ProblemKind::Corrupt(why));
                None
            }
        }
    }

    /// The entries of a folder, sorted by name; a folder that cannot be listed is a problem.
    fn entries(&mut self, dir: &Path) -> Vec<Entry> {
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
            // The entry's own type: a symbolic link is not followed.
            let kind = match entry.file_type() {
                Ok(t) if t.is_file() => EntryKind::File,
                Ok(t) if t.is_dir() => EntryKind::Folder,
                _ => EntryKind::Other,
            };
            match entry.file_name().into_string() {
                Ok(name) => out.push(Entry { name, path, kind }),
                Err(_) => self.leave(path, ProblemKind::Unrecognised),
            }
        }
        out.sort();
        out
    }

    /// Handles a name that is not a valid entry: interrupted writes are moved aside, anything
    /// else is reported and left alone.
    fn stray(&mut self, entry: Entry) {
        if entry.name.starts_with('.') && entry.name.contains(TMP_MARK) {
            self.move_aside(entry.path, ProblemKind::IncompleteWrite);
        } else {
            self.leave(entry.path, ProblemKind::Unrecognised);
        }
    }
}

impl<D: Codec, S: Codec> Storage<D, S> {
    /// Opens the data folder `root` (creating its folders), takes its lock ([`DataLock`]), lists
    /// the demonstrations (by number and size, unread: however much is stored, opening takes
    /// no longer than listing it) and loads every skill. What cannot be loaded is returned as
    /// problems: corrupt skills and interrupted writes moved to `<root>/corrupt/`, files too
    /// large to be legal moved unread to `<root>/rejected/`; nothing is deleted. A corrupt
    /// demonstration is found when it is read ([`Storage::set_aside_demo`]). Fails only when a
    /// folder cannot be made or another process holds the lock.
    pub fn open(
        root: impl Into<PathBuf>,
        demo_codec: D,
        skill_codec: S,
        limits: StorageLimits,
    ) -> Result<(Storage<D, S>, Vec<LoadProblem>), StorageError> {
        let root = root.into();
        create_dir(&root)?;
        let lock = DataLock::acquire(&root)?;
        create_dir(&root.join("demos"))?;
        create_dir(&root.join("skills"))?;
        let mut scan = Scan {
            corrupt_dir: root.join("corrupt"),
            rejected_dir: root.join("rejected"),
            stamp: utc_stamp(SystemTime::now()),
            root: root.clone(),
            max_file_bytes: limits.max_file_bytes,
            problems: Vec::new(),
        };
        let mut storage = Storage {
            root,
            demo_codec,
            skill_codec,
            limits,
            demos: BTreeMap::new(),
            skills: BTreeMap::new(),
            _lock: lock,
        };
        for folder in scan.entries(&storage.root.join("demos")) {
            if folder.kind != EntryKind::Folder || check_name(&folder.name).is_err() {
                scan.stray(folder);
                continue;
            }
            let mut sizes = BTreeMap::new();
            for entry in scan.entries(&folder.path) {
                match demo_number(&entry.name) {
                    Some(n) if entry.kind == EntryKind::File => {
                        if let Some(bytes) = scan.demo_size(entry.path) {
                            sizes.insert(n, bytes);
                        }
                    }
                    _ => scan.stray(entry),
                }
            }
            if !sizes.is_empty() {
                storage.demos.insert(folder.name, sizes);
            }
        }
        for entry in scan.entries(&storage.root.join("skills")) {
            match entry.name.strip_suffix(".toml") {
                Some(skill) if entry.kind == EntryKind::File && check_name(skill).is_ok() => {
                    let skill = skill.to_owned();
                    if let Some(loaded) = scan.load(&storage.skill_codec, entry.path) {
                        storage.skills.insert(skill, loaded);
                    }
                }
                _ => scan.stray(entry),
            }
        }
        Ok((storage, scan.problems))
    }

    /// The data folder.
    pub fn root(&self) -> &Path {
        &self.root
    }

    /// The limits it keeps.
    pub fn limits(&self) -> StorageLimits {
        self.limits
    }

    /// Bytes of the demonstrations and skills stored.
    pub fn total_bytes(&self) -> u64 {
        let demos: u64 = self.demos.values().flat_map(|d| d.values()).sum();
        let skills: u64 = self.skills.values().map(|(_, bytes)| bytes).sum();
        demos + skills
    }

    /// The path of demonstration `n` of `skill`.
    pub fn demo_path(&self, skill: &str, n: u32) -> PathBuf {
        self.root.join("demos").join(skill).join(format!("{n}.csv"))
    }

    /// The path of the skill file of `skill`.
    pub fn skill_path(&self, skill: &str) -> PathBuf {
        self.root.join("skills").join(format!("{skill}.toml"))
    }

    /// Refuses a file of `bytes` that would bring the total over the limit (`replaced`: the
    /// size of the file it replaces).
    fn check_total(&self, bytes: u64, replaced: u64) -> Result<(), Limit> {
        let total = self.total_bytes() - replaced + bytes;
        if total > self.limits.max_total_bytes {
            return Err(Limit::TotalBytes {
                bytes,
                total,
                max: self.limits.max_total_bytes,
            });
        }
        Ok(())
    }

    /// Stores a new demonstration of `skill` as the next free `<n>.csv` and returns `n`. It never
    /// replaces a file: when another writer took `n` meanwhile, it moves on to the next number.
    /// Refused with [`StorageError::Limit`] (nothing written) beyond the limits.
    pub fn add_demo(&mut self, skill: &str, demo: &D::Value) -> Result<u32, StorageError> {
        check_name(skill)?;
        let count = self.demos.get(skill).map_or(0, BTreeMap::len);
        if count >= self.limits.max_demos_per_skill as usize {
            return Err(Limit::DemosPerSkill {
                skill: skill.to_owned(),
                max: self.limits.max_demos_per_skill,
            }
            .into());
        }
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
        let mut file = AtomicFile::create(&self.demo_path(skill, n))?;
        let bytes = file.render(&self.demo_codec, demo, self.limits.max_file_bytes)?;
        self.check_total(bytes, 0)?;
        while !file.commit_new(&self.demo_path(skill, n))? {
            n += 1;
        }
        self.demos
            .entry(skill.to_owned())
            .or_default()
            .insert(n, bytes);
        Ok(n)
    }

    /// Stores (or atomically replaces) the skill file of `skill`; refused with
    /// [`StorageError::Limit`] (nothing written) beyond the limits.
    pub fn put_skill(&mut self, skill: &str, value: S::Value) -> Result<(), StorageError> {
        check_name(skill)?;
        let mut file = AtomicFile::create(&self.skill_path(skill))?;
        let bytes = file.render(&self.skill_codec, &value, self.limits.max_file_bytes)?;
        let replaced = self.skills.get(skill).map_or(0, |(_, bytes)| *bytes);
        self.check_total(bytes, replaced)?;
        file.commit()?;
        self.skills.insert(skill.to_owned(), (value, bytes));
        Ok(())
    }

    /// The demonstration files of `skill`, by number (read them with [`Storage::read_demo`] or
    /// [`read_file`]).
    pub fn demos<'a>(&'a self, skill: &'a str) -> impl Iterator<Item = (u32, PathBuf)> + 'a {
        self.demos
            .get(skill)
            .into_iter()
            .flat_map(move |d| d.keys().map(move |&n| (n, self.demo_path(skill, n))))
    }

    /// Reads demonstration `n` of `skill` from disk.
    pub fn read_demo(&self, skill: &str, n: u32) -> Result<D::Value, ReadError> {
        read_file(
            &self.demo_codec,
            &self.demo_path(skill, n),
            self.limits.max_file_bytes,
        )
    }

    /// Moves demonstration `n` of `skill`, found corrupt when read, to `<root>/corrupt/` (it is
    /// no longer one of the skill's); returns where it is now.
    pub fn set_aside_demo(&mut self, skill: &str, n: u32) -> Result<PathBuf, StorageError> {
        let stamp = utc_stamp(SystemTime::now());
        let dest = move_into(
            &self.root,
            &self.demo_path(skill, n),
            &self.root.join("corrupt"),
            &stamp,
        )?;
        if let Some(demos) = self.demos.get_mut(skill) {
            demos.remove(&n);
            if demos.is_empty() {
                self.demos.remove(skill);
            }
        }
        Ok(dest)
    }

    /// The names of the skills that have demonstrations, sorted.
    pub fn demo_skills(&self) -> impl Iterator<Item = &str> {
        self.demos.keys().map(String::as_str)
    }

    /// The trained skill `skill`, if stored.
    pub fn skill(&self, skill: &str) -> Option<&S::Value> {
        self.skills.get(skill).map(|(value, _)| value)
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

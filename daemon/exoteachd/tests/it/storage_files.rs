//! Storage: layout, reload, numbering, skill names, the data folder's lock and limits, and what
//! happens to corrupt, stray, oversized and half-written files at open (reported by name, moved
//! aside, never deleted).

use std::cell::Cell;
use std::fs;
use std::io::{self, BufRead, BufReader, Write};
use std::os::unix::process::ExitStatusExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use exoteachd::storage::{
    AtomicFile, Codec, Disposition, LOCK_FILE, Limit, LoadProblem, ProblemKind, ReadError, Storage,
    StorageError, StorageLimits,
};
use shared_types::SKILL_NAME_CAP;

/// A folder of its own under the system's temporary folder, removed when dropped.
struct Scratch(PathBuf);

impl Scratch {
    fn new(name: &str) -> Scratch {
        let dir = std::env::temp_dir().join(format!("exoteach-{name}-{}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        fs::create_dir_all(&dir).unwrap();
        Scratch(dir)
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = fs::remove_dir_all(&self.0);
    }
}

/// A test format: `v1 <payload>` then `len <payload length>`; anything else is corrupt.
struct Checked;

impl Codec for Checked {
    type Value = String;
    type Error = String;

    fn parse(&self, text: &str, path: &Path) -> Result<String, String> {
        let mut lines = text.lines();
        let payload = lines
            .next()
            .and_then(|l| l.strip_prefix("v1 "))
            .ok_or_else(|| format!("{}: line 1: expected `v1 <payload>`", path.display()))?;
        let len: usize = lines
            .next()
            .and_then(|l| l.strip_prefix("len "))
            .and_then(|n| n.parse().ok())
            .ok_or_else(|| format!("{}: line 2: expected `len <n>`", path.display()))?;
        if len != payload.len() || lines.next().is_some() {
            return Err(format!("{}: length {len} does not match", path.display()));
        }
        Ok(payload.to_owned())
    }

    fn render(&self, value: &String, out: &mut dyn Write) -> io::Result<()> {
        write!(out, "v1 {value}\nlen {}\n", value.len())
    }
}

/// Every file under `dir` (recursively, but the lock file) with its contents, sorted by contents.
fn all_contents(dir: &Path) -> Vec<Vec<u8>> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.file_name() == Some(LOCK_FILE.as_ref()) {
                continue;
            }
            if p.is_dir() {
                stack.push(p);
            } else {
                out.push(fs::read(&p).unwrap());
            }
        }
    }
    out.sort();
    out
}

type TestStorage = Storage<Checked, Checked>;

fn open(dir: &Path) -> (TestStorage, Vec<LoadProblem>) {
    Storage::open(dir, Checked, Checked, StorageLimits::default()).unwrap()
}

/// The numbers and contents of the stored demonstrations of `skill`, read from disk.
fn demos_of(s: &TestStorage, skill: &str) -> Vec<(u32, String)> {
    s.demos(skill)
        .map(|(n, _)| (n, s.read_demo(skill, n).unwrap()))
        .collect()
}

#[test]
fn stored_demos_and_skills_come_back_at_the_documented_paths() {
    let scratch = Scratch::new("storage-roundtrip");
    let root = scratch.0.join("data");
    let (mut s, problems) = open(&root);
    assert!(problems.is_empty());
    assert!(root.join("demos").is_dir() && root.join("skills").is_dir());
    assert_eq!(s.add_demo("wave", &"first".into()).unwrap(), 1);
    assert_eq!(s.add_demo("wave", &"second".into()).unwrap(), 2);
    assert_eq!(s.add_demo("reach_2", &"other".into()).unwrap(), 1);
    s.put_skill("wave", "model-a".into()).unwrap();
    s.put_skill("wave", "model-b".into()).unwrap();
    assert_eq!(
        fs::read_to_string(root.join("demos/wave/2.csv")).unwrap(),
        "v1 second\nlen 6\n"
    );
    assert_eq!(
        fs::read_to_string(root.join("skills/wave.toml")).unwrap(),
        "v1 model-b\nlen 7\n"
    );
    // No temporary file is left behind.
    let names: Vec<_> = fs::read_dir(root.join("skills"))
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names, ["wave.toml"]);
    // Sizes are counted: three demonstrations and one skill.
    assert_eq!(s.total_bytes(), 15 + 16 + 15 + 17);
    drop(s);

    let (s, problems) = open(&root);
    assert!(problems.is_empty(), "{problems:?}");
    assert_eq!(
        demos_of(&s, "wave"),
        [(1, "first".to_owned()), (2, "second".to_owned())]
    );
    assert_eq!(s.total_bytes(), 15 + 16 + 15 + 17);
    // Demonstrations are read from disk when asked for, not kept.
    fs::write(root.join("demos/wave/2.csv"), "v1 edited\nlen 9\n").unwrap();
    assert_eq!(s.read_demo("wave", 1).unwrap(), "first");
    assert!(matches!(
        s.read_demo("wave", 2),
        Err(ReadError::Invalid(why)) if why.contains("length 9 does not match")
    ));
    assert_eq!(s.demo_skills().collect::<Vec<_>>(), ["reach_2", "wave"]);
    assert_eq!(s.skill("wave").map(String::as_str), Some("model-b"));
    assert_eq!(s.skill_names().collect::<Vec<_>>(), ["wave"]);
    assert_eq!(s.skill("reach_2"), None);
}

#[test]
fn a_new_demo_never_overwrites_a_file_already_on_disk() {
    let scratch = Scratch::new("storage-nooverwrite");
    let (mut s, _) = open(&scratch.0);
    assert_eq!(s.add_demo("wave", &"a".into()).unwrap(), 1);
    // Another program puts 2.csv there after the open.
    fs::write(scratch.0.join("demos/wave/2.csv"), "theirs").unwrap();
    assert_eq!(s.add_demo("wave", &"b".into()).unwrap(), 3);
    assert_eq!(
        fs::read_to_string(scratch.0.join("demos/wave/2.csv")).unwrap(),
        "theirs"
    );
}

#[test]
fn corrupt_files_are_reported_by_name_and_moved_aside_and_nothing_is_deleted() {
    let scratch = Scratch::new("storage-corrupt");
    let root = &scratch.0;
    {
        let (mut s, _) = open(root);
        s.add_demo("wave", &"good".into()).unwrap();
        s.put_skill("wave", "model".into()).unwrap();
    }
    fs::write(root.join("demos/wave/2.csv"), "v1 truncated\nlen 99\n").unwrap();
    fs::write(root.join("demos/wave/3.csv"), [0xff, 0xfe, 0x00]).unwrap();
    fs::write(root.join("skills/reach.toml"), "garbage").unwrap();
    fs::write(root.join("demos/wave/notes.txt"), "my notes").unwrap();
    fs::create_dir(root.join("demos/bad name")).unwrap();
    let before = all_contents(root);

    let (mut s, problems) = open(root);
    // The good skill loads, the corrupt one does not. Demonstrations are listed unread.
    assert_eq!(s.skill_names().collect::<Vec<_>>(), ["wave"]);
    assert_eq!(
        s.demos("wave").map(|(n, _)| n).collect::<Vec<_>>(),
        [1, 2, 3]
    );
    let find = |suffix: &str| {
        problems
            .iter()
            .find(|p| p.path.ends_with(suffix))
            .unwrap_or_else(|| panic!("no problem reported for {suffix}: {problems:?}"))
    };
    let p = find("skills/reach.toml");
    assert!(
        matches!(&p.kind, ProblemKind::Corrupt(r) if r.contains("line 1")),
        "{p}"
    );
    let Disposition::MovedTo(dest) = &p.disposition else {
        panic!("{p}")
    };
    assert!(dest.starts_with(root.join("corrupt")), "{p}");
    assert!(dest.is_file() && !p.path.exists());
    let message = p.to_string();
    assert!(
        message.contains("skills/reach.toml") && message.contains("corrupt"),
        "{message}"
    );
    for suffix in ["demos/wave/notes.txt", "demos/bad name"] {
        let p = find(suffix);
        assert_eq!(
            (&p.kind, &p.disposition),
            (&ProblemKind::Unrecognised, &Disposition::LeftInPlace)
        );
        assert!(p.path.exists());
    }
    assert_eq!(problems.len(), 3);
    // A corrupt demonstration is found when it is read, named with the rule, and set aside.
    assert_eq!(s.read_demo("wave", 1).unwrap(), "good");
    for (n, why) in [(2, "length 99 does not match"), (3, "not UTF-8")] {
        let error = s.read_demo("wave", n).unwrap_err().to_string();
        assert!(
            error.contains(&format!("{n}.csv")) && error.contains(why),
            "{error}"
        );
        let dest = s.set_aside_demo("wave", n).unwrap();
        assert!(dest.starts_with(root.join("corrupt")) && dest.is_file());
        assert!(!s.demo_path("wave", n).exists());
    }
    assert_eq!(s.demos("wave").map(|(n, _)| n).collect::<Vec<_>>(), [1]);
    drop(s);
    // Every byte that was there is still somewhere under the data folder.
    assert_eq!(all_contents(root), before);
    // Once moved aside, the next open is clean apart from the stray files.
    let (s, again) = open(root);
    assert_eq!(again.len(), 2, "{again:?}");
    assert_eq!(s.demos("wave").map(|(n, _)| n).collect::<Vec<_>>(), [1]);
}

#[test]
fn skill_names_follow_the_wire_rule_and_a_bad_one_writes_nothing() {
    let scratch = Scratch::new("storage-names");
    let (mut s, _) = open(&scratch.0);
    let longest = "a".repeat(SKILL_NAME_CAP - 1);
    for ok in ["wave", "Reach_2", "0-start", longest.as_str()] {
        assert!(s.add_demo(ok, &"v".into()).is_ok(), "{ok}");
    }
    let too_long = "a".repeat(SKILL_NAME_CAP);
    for (bad, rule) in [
        ("", "empty"),
        (too_long.as_str(), "longer than"),
        ("..", "only A-Z"),
        ("../etc", "only A-Z"),
        ("a/b", "only A-Z"),
        ("a b", "only A-Z"),
        ("wave.toml", "only A-Z"),
        ("é", "only A-Z"),
        ("-wave", "start with"),
        ("_wave", "start with"),
    ] {
        let demo = s.add_demo(bad, &"v".into()).unwrap_err();
        let skill = s.put_skill(bad, "v".into()).unwrap_err();
        for e in [demo, skill] {
            assert!(
                matches!(&e, StorageError::Name { name, .. } if name == bad)
                    && e.to_string().contains(rule),
                "{bad:?}: {e}"
            );
        }
    }
    let stored: Vec<_> = fs::read_dir(scratch.0.join("demos"))
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    assert_eq!(stored.len(), 4, "{stored:?}");
    assert_eq!(fs::read_dir(scratch.0.join("skills")).unwrap().count(), 0);
}

#[test]
fn a_second_open_of_a_locked_data_folder_is_refused_naming_the_holder() {
    let scratch = Scratch::new("storage-lock");
    let (mut first, _) = open(&scratch.0);
    first.add_demo("wave", &"mine".into()).unwrap();
    let error = Storage::open(&scratch.0, Checked, Checked, StorageLimits::default())
        .map(|_| ())
        .unwrap_err();
    match &error {
        StorageError::Locked { path, holder } => {
            assert_eq!(path, &scratch.0.join(LOCK_FILE));
            assert_eq!(*holder, Some(std::process::id()));
        }
        other => panic!("{other}"),
    }
    let message = error.to_string();
    assert!(
        message.contains(&format!("pid {}", std::process::id())) && message.contains(LOCK_FILE),
        "{message}"
    );
    // The refused open changed nothing; once the first is closed the folder opens again.
    drop(first);
    let (again, problems) = open(&scratch.0);
    assert!(problems.is_empty(), "{problems:?}");
    assert_eq!(demos_of(&again, "wave"), [(1, "mine".to_owned())]);
}

/// A test format that, while it renders, has "another writer" store its own file under the
/// number being written: the race between choosing a number and committing it.
struct Racing {
    dir: PathBuf,
    next: Cell<u32>,
}

impl Codec for Racing {
    type Value = String;
    type Error = String;

    fn parse(&self, text: &str, path: &Path) -> Result<String, String> {
        Checked.parse(text, path)
    }

    fn render(&self, value: &String, out: &mut dyn Write) -> io::Result<()> {
        let n = self.next.get();
        if n > 0 {
            fs::write(self.dir.join(format!("{n}.csv")), format!("theirs {n}"))?;
        }
        Checked.render(value, out)
    }
}

#[test]
fn a_number_taken_while_a_demo_is_written_is_never_replaced() {
    let scratch = Scratch::new("storage-race");
    let dir = scratch.0.join("demos/wave");
    let racing = Racing {
        dir: dir.clone(),
        next: Cell::new(0),
    };
    let (mut s, _) = Storage::open(&scratch.0, racing, Checked, StorageLimits::default()).unwrap();
    assert_eq!(s.add_demo("wave", &"a".into()).unwrap(), 1);
    // The other writer takes 2 between our choice of 2 and our commit.
    // (The codec is inside the storage: reach it through a fresh open of the same folder.)
    drop(s);
    let racing = Racing {
        dir: dir.clone(),
        next: Cell::new(2),
    };
    let (mut s, _) = Storage::open(&scratch.0, racing, Checked, StorageLimits::default()).unwrap();
    assert_eq!(s.add_demo("wave", &"b".into()).unwrap(), 3);
    assert_eq!(fs::read_to_string(dir.join("2.csv")).unwrap(), "theirs 2");
    assert_eq!(
        fs::read_to_string(dir.join("3.csv")).unwrap(),
        "v1 b\nlen 1\n"
    );
    // No temporary file is left.
    let mut names: Vec<_> = fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    names.sort();
    assert_eq!(names, ["1.csv", "2.csv", "3.csv"]);
}

#[test]
fn writes_beyond_the_limits_are_refused_with_the_rule_and_change_nothing() {
    let scratch = Scratch::new("storage-limits");
    let limits = StorageLimits {
        max_demos_per_skill: 2,
        max_total_bytes: 60,
        max_file_bytes: 30,
    };
    let (mut s, _) = Storage::open(&scratch.0, Checked, Checked, limits).unwrap();
    // "v1 <payload>\nlen <n>\n": 10 bytes around a payload of up to 9 bytes.
    assert_eq!(s.add_demo("wave", &"aaaa".into()).unwrap(), 1); // 14 bytes
    assert_eq!(s.add_demo("wave", &"bbbb".into()).unwrap(), 2); // 14 bytes
    let before = all_contents(&scratch.0);
    let third = s.add_demo("wave", &"cccc".into()).unwrap_err();
    assert!(
        matches!(
            &third,
            StorageError::Limit(Limit::DemosPerSkill { skill, max: 2 }) if skill == "wave"
        ),
        "{third}"
    );
    assert!(
        third.to_string().contains("storage.max_demos_per_skill"),
        "{third}"
    );
    let big = s.add_demo("other", &"x".repeat(40)).unwrap_err();
    assert!(
        matches!(big, StorageError::Limit(Limit::FileBytes { max: 30, .. })),
        "{big}"
    );
    assert_eq!(s.add_demo("other", &"x".repeat(15)).unwrap(), 1); // 26 bytes: 54 in total
    let before_total = all_contents(&scratch.0);
    let total = s.put_skill("wave", "model".into()).unwrap_err(); // 15 bytes: 69 > 60
    match &total {
        StorageError::Limit(Limit::TotalBytes { bytes, total, max }) => {
            assert_eq!((*bytes, *total, *max), (15, 69, 60));
        }
        other => panic!("{other}"),
    }
    assert!(
        total.to_string().contains("storage.max_total_bytes"),
        "{total}"
    );
    // Nothing of a refused write is left, not even a temporary file.
    assert_eq!(all_contents(&scratch.0), before_total);
    assert_ne!(before, before_total);
    assert_eq!(s.total_bytes(), 54);
}

/// A test format that counts the files it parses.
struct Counting<'a>(&'a Cell<usize>);

impl Codec for Counting<'_> {
    type Value = String;
    type Error = String;

    fn parse(&self, text: &str, path: &Path) -> Result<String, String> {
        self.0.set(self.0.get() + 1);
        Checked.parse(text, path)
    }

    fn render(&self, value: &String, out: &mut dyn Write) -> io::Result<()> {
        Checked.render(value, out)
    }
}

#[test]
fn a_file_larger_than_any_legal_one_is_moved_to_rejected_without_being_read() {
    let scratch = Scratch::new("storage-huge");
    let root = &scratch.0;
    {
        let (mut s, _) = open(root);
        s.add_demo("wave", &"good".into()).unwrap();
    }
    // 4 GiB that cost no disk (a sparse file), and one byte over a small limit.
    let huge = root.join("demos/wave/2.csv");
    fs::File::create(&huge).unwrap().set_len(4 << 30).unwrap();
    let over = root.join("skills/wave.toml");
    fs::write(&over, "v1 0123456789\nlen 10\n").unwrap(); // 21 bytes
    fs::write(root.join("skills/lift.toml"), "v1 ok\nlen 2\n").unwrap(); // 12 bytes
    let parsed = Cell::new(0);
    let limits = StorageLimits {
        max_file_bytes: 20,
        ..StorageLimits::default()
    };
    let (s, problems) = Storage::open(root, Counting(&parsed), Counting(&parsed), limits).unwrap();
    // Only the small skill was parsed (demonstrations are listed unread).
    assert_eq!(parsed.get(), 1);
    assert_eq!(s.skill("lift").map(String::as_str), Some("ok"));
    assert_eq!(s.demos("wave").map(|(n, _)| n).collect::<Vec<_>>(), [1]);
    assert_eq!(s.skill("wave"), None);
    assert_eq!(problems.len(), 2, "{problems:?}");
    for (path, bytes) in [(&huge, 4u64 << 30), (&over, 21)] {
        let p = problems.iter().find(|p| &p.path == path).expect("reported");
        assert_eq!(p.kind, ProblemKind::TooLarge { bytes, max: 20 }, "{p}");
        let Disposition::MovedTo(dest) = &p.disposition else {
            panic!("{p}")
        };
        assert!(dest.starts_with(root.join("rejected")), "{p}");
        assert_eq!(fs::metadata(dest).unwrap().len(), bytes, "moved whole");
        assert!(!path.exists());
        // The message is one short line: it names the file and the limit, it quotes nothing.
        let message = p.to_string();
        assert!(
            message.len() < 300 && message.contains("storage.max_file_bytes"),
            "{message}"
        );
    }
    drop(s);
    // Moved aside, they are reported once: the next open is clean.
    let (_, again) = open(root);
    assert!(again.is_empty(), "{again:?}");
}

/// Set in the child process of [`a_writer_killed_between_write_and_rename_loses_nothing`].
const CHILD_ENV: &str = "EXOTEACH_STORAGE_KILLED_WRITER_DIR";
const READY: &str = "killed-writer-ready";

/// The child: starts replacing `skills/wave.toml`, writes and fsyncs half of the new contents,
/// says so, and waits to be killed before the rename.
fn killed_writer_child(root: &Path) -> ! {
    let mut f = AtomicFile::create(&root.join("skills/wave.toml")).unwrap();
    f.write_all(b"v1 new-model-that-is-lon").unwrap();
    f.sync().unwrap();
    println!("{READY} {}", f.temp_path().display());
    std::io::stdout().flush().unwrap();
    std::thread::sleep(std::time::Duration::from_secs(60));
    std::process::exit(3)
}

#[test]
fn a_writer_killed_between_write_and_rename_loses_nothing() {
    if let Some(dir) = std::env::var_os(CHILD_ENV) {
        killed_writer_child(Path::new(&dir));
    }
    let scratch = Scratch::new("storage-killed");
    let root = &scratch.0;
    {
        let (mut s, _) = open(root);
        s.put_skill("wave", "old-model".into()).unwrap();
    }
    // Re-run this very test in a child process, in its child role.
    let mut child = Command::new(std::env::current_exe().unwrap())
        .args([
            "--exact",
            "storage_files::a_writer_killed_between_write_and_rename_loses_nothing",
            "--nocapture",
            "--test-threads=1",
        ])
        .env(CHILD_ENV, root)
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let stdout = BufReader::new(child.stdout.take().unwrap());
    let tmp = stdout
        .lines()
        .map_while(Result::ok)
        // libtest prints the test's name on the same line, before the marker.
        .find_map(|l| l.split_once(READY).map(|(_, p)| PathBuf::from(p.trim())))
        .expect("the child exited before writing");
    child.kill().unwrap(); // SIGKILL: no destructor, no cleanup runs in the child
    let status = child.wait().unwrap();
    assert_eq!(status.signal(), Some(libc::SIGKILL));

    // The previous file is intact; the half-written temporary file is next to it.
    assert_eq!(
        fs::read_to_string(root.join("skills/wave.toml")).unwrap(),
        "v1 old-model\nlen 9\n"
    );
    assert_eq!(fs::read(&tmp).unwrap(), b"v1 new-model-that-is-lon");
    assert_eq!(tmp.parent(), Some(root.join("skills").as_path()));

    // The next open loads the previous skill and moves the temporary file aside.
    let (s, problems) = open(root);
    assert_eq!(s.skill("wave").map(String::as_str), Some("old-model"));
    assert_eq!(problems.len(), 1, "{problems:?}");
    assert_eq!(
        (&problems[0].path, &problems[0].kind),
        (&tmp, &ProblemKind::IncompleteWrite)
    );
    assert!(!tmp.exists());
    let Disposition::MovedTo(dest) = &problems[0].disposition else {
        panic!("{}", problems[0])
    };
    assert_eq!(fs::read(dest).unwrap(), b"v1 new-model-that-is-lon");
    drop(s);
    let (_, again) = open(root);
    assert!(again.is_empty(), "{again:?}");
}

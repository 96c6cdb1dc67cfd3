//! Storage: layout, reload, numbering, skill names, and what happens to corrupt, stray and
//! half-written files at open (reported by name, moved aside, never deleted).

use std::fs;
use std::io::{BufRead, BufReader, Write};
use std::os::unix::process::ExitStatusExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use exoteachd::storage::{
    AtomicFile, Codec, Disposition, LoadProblem, MAX_SKILL_NAME_LEN, ProblemKind, Storage,
    StorageError, validate_skill_name,
};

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

    fn render(&self, value: &String) -> String {
        format!("v1 {value}\nlen {}\n", value.len())
    }
}

/// Every file under `dir` (recursively) with its contents, sorted by contents.
fn all_contents(dir: &Path) -> Vec<Vec<u8>> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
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
    Storage::open(dir, Checked, Checked).unwrap()
}

#[test]
fn stored_demos_and_skills_come_back_at_the_documented_paths() {
    let scratch = Scratch::new("storage-roundtrip");
    let root = scratch.0.join("data");
    let (mut s, problems) = open(&root);
    assert!(problems.is_empty());
    assert!(root.join("demos").is_dir() && root.join("skills").is_dir());
    assert_eq!(s.add_demo("wave", "first".into()).unwrap(), 1);
    assert_eq!(s.add_demo("wave", "second".into()).unwrap(), 2);
    assert_eq!(s.add_demo("reach_2", "other".into()).unwrap(), 1);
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

    let (s, problems) = open(&root);
    assert!(problems.is_empty(), "{problems:?}");
    let wave: Vec<_> = s.demos("wave").map(|(n, v)| (n, v.clone())).collect();
    assert_eq!(wave, [(1, "first".to_owned()), (2, "second".to_owned())]);
    assert_eq!(s.demo_skills().collect::<Vec<_>>(), ["reach_2", "wave"]);
    assert_eq!(s.skill("wave").map(String::as_str), Some("model-b"));
    assert_eq!(s.skill_names().collect::<Vec<_>>(), ["wave"]);
    assert_eq!(s.skill("reach_2"), None);
}

#[test]
fn a_new_demo_never_overwrites_a_file_already_on_disk() {
    let scratch = Scratch::new("storage-nooverwrite");
    let (mut s, _) = open(&scratch.0);
    assert_eq!(s.add_demo("wave", "a".into()).unwrap(), 1);
    // Another program puts 2.csv there after the open.
    fs::write(scratch.0.join("demos/wave/2.csv"), "theirs").unwrap();
    assert_eq!(s.add_demo("wave", "b".into()).unwrap(), 3);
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
        s.add_demo("wave", "good".into()).unwrap();
        s.put_skill("wave", "model".into()).unwrap();
    }
    fs::write(root.join("demos/wave/2.csv"), "v1 truncated\nlen 99\n").unwrap();
    fs::write(root.join("demos/wave/3.csv"), [0xff, 0xfe, 0x00]).unwrap();
    fs::write(root.join("skills/reach.toml"), "garbage").unwrap();
    fs::write(root.join("demos/wave/notes.txt"), "my notes").unwrap();
    fs::create_dir(root.join("demos/bad name")).unwrap();
    let before = all_contents(root);

    let (s, problems) = open(root);
    // The good files load; the corrupt ones are not loaded.
    assert_eq!(s.demos("wave").map(|(n, _)| n).collect::<Vec<_>>(), [1]);
    assert_eq!(s.skill_names().collect::<Vec<_>>(), ["wave"]);
    let find = |suffix: &str| {
        problems
            .iter()
            .find(|p| p.path.ends_with(suffix))
            .unwrap_or_else(|| panic!("no problem reported for {suffix}: {problems:?}"))
    };
    for (suffix, why) in [
        ("demos/wave/2.csv", "length 99 does not match"),
        ("demos/wave/3.csv", "not UTF-8"),
        ("skills/reach.toml", "line 1"),
    ] {
        let p = find(suffix);
        assert!(
            matches!(&p.kind, ProblemKind::Corrupt(r) if r.contains(why)),
            "{p}"
        );
        let Disposition::MovedTo(dest) = &p.disposition else {
            panic!("{p}")
        };
        assert!(dest.starts_with(root.join("corrupt")), "{p}");
        assert!(dest.is_file() && !p.path.exists());
        let message = p.to_string();
        assert!(
            message.contains(suffix) && message.contains("corrupt"),
            "{message}"
        );
    }
    for suffix in ["demos/wave/notes.txt", "demos/bad name"] {
        let p = find(suffix);
        assert_eq!(
            (&p.kind, &p.disposition),
            (&ProblemKind::Unrecognised, &Disposition::LeftInPlace)
        );
        assert!(p.path.exists());
    }
    assert_eq!(problems.len(), 5);
    // Every byte that was there is still somewhere under the data folder.
    assert_eq!(all_contents(root), before);
    // Once moved aside, the next open is clean apart from the stray files.
    let (_, again) = open(root);
    assert_eq!(again.len(), 2, "{again:?}");
}

#[test]
fn skill_names_are_plain_visible_file_names() {
    let longest = "a".repeat(MAX_SKILL_NAME_LEN);
    for ok in ["wave", "Reach_2", "0-start", longest.as_str()] {
        assert_eq!(validate_skill_name(ok), Ok(()), "{ok}");
    }
    let too_long = "a".repeat(MAX_SKILL_NAME_LEN + 1);
    for (bad, rule) in [
        ("", "empty"),
        (too_long.as_str(), "at most 63"),
        ("..", "only ASCII"),
        ("../etc", "only ASCII"),
        ("a/b", "only ASCII"),
        ("a b", "only ASCII"),
        ("wave.toml", "only ASCII"),
        ("é", "only ASCII"),
        ("-wave", "start with"),
        ("_wave", "start with"),
    ] {
        let e = validate_skill_name(bad).unwrap_err();
        assert!(e.rule.contains(rule), "{bad:?}: {e}");
    }
    let scratch = Scratch::new("storage-names");
    let (mut s, _) = open(&scratch.0);
    assert!(matches!(
        s.add_demo("../x", "v".into()),
        Err(StorageError::Name(_))
    ));
    assert!(matches!(
        s.put_skill("", "v".into()),
        Err(StorageError::Name(_))
    ));
    assert_eq!(all_contents(&scratch.0), Vec::<Vec<u8>>::new());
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
    let (_, again) = open(root);
    assert!(again.is_empty(), "{again:?}");
}

//! Where an instance's files live and whom they may belong to. iceoryx2 0.10 has no access control
//! of its own: who may open a service is decided only by the owner and mode of its files, so the
//! daemon and the plant check them before they trust them (docs/safety.md, "Trust boundary").
//!
//! - [`runtime_dir`]: the user's runtime folder of exoteach; [`default_root_path`] is its
//!   `iceoryx2` folder and [`estop_socket`] the emergency stop's socket in the root path.
//! - [`prepare_private_dir`] creates a folder 0700 and checks it and every folder above it
//!   ([`check_private_dir`]); [`check_files`] checks the files of an instance.

use std::os::unix::fs::{DirBuilderExt, MetadataExt, PermissionsExt};
use std::path::{Path, PathBuf};

/// The folder systemd's `RuntimeDirectory=exoteach` creates for the service user.
pub const SYSTEM_RUNTIME_DIR: &str = "/run/exoteach";
/// The variable in which systemd passes the `RuntimeDirectory=` of a service.
pub const SYSTEMD_RUNTIME_VARIABLE: &str = "RUNTIME_DIRECTORY";
/// Mode bits that let the group or others write.
const GROUP_OTHER_WRITE: u32 = 0o022;
/// The sticky bit: in such a folder, only an entry's owner can rename or remove it.
const STICKY: u32 = 0o1000;

/// The effective user id of this process.
pub fn effective_uid() -> u32 {
    // SAFETY: geteuid has no preconditions, cannot fail and touches no memory of ours.
    unsafe { libc::geteuid() }
}

/// A folder or file that another user could change, or that cannot be checked.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum TrustError {
    /// It belongs to another user than this process's or root.
    #[error(
        "{}: owned by uid {owner} (mode {mode:04o}); it must belong to uid {expected} (this process) or root, \
         else another user could command the arm",
        path.display()
    )]
    Owner {
        /// The path.
        path: PathBuf,
        /// Its owner's uid.
        owner: u32,
        /// Its mode bits.
        mode: u32,
        /// This process's effective uid.
        expected: u32,
    },
    /// Its group or others may write it.
    #[error(
        "{}: mode {mode:04o} (owner uid {owner}) lets group or others write it; it must not \
         (chmod go-w, or remove it)",
        path.display()
    )]
    Writable {
        /// The path.
        path: PathBuf,
        /// Its owner's uid.
        owner: u32,
        /// Its mode bits.
        mode: u32,
    },
    /// It should be a folder and is not (a file or a symbolic link).
    #[error("{}: must be a folder, not a file or a symbolic link (mode {mode:06o})", path.display())]
    NotDir {
        /// The path.
        path: PathBuf,
        /// Its full mode (with the file type).
        mode: u32,
    },
    /// It cannot be created, read or changed.
    #[error("{}: cannot {operation}: {detail}", path.display())]
    Io {
        /// The path.
        path: PathBuf,
        /// What was attempted.
        operation: &'static str,
        /// The system's error.
        detail: String,
    },
}

fn io_error(path: &Path, operation: &'static str, error: &std::io::Error) -> TrustError {
    TrustError::Io {
        path: path.to_path_buf(),
        operation,
        detail: error.to_string(),
    }
}

/// The runtime folder of exoteach for this process: `$RUNTIME_DIRECTORY` under systemd; else
/// [`SYSTEM_RUNTIME_DIR`] if it exists and is this user's (or this process is root's); else
/// `$XDG_RUNTIME_DIR/exoteach`; else `/tmp/exoteach-<uid>`. The daemon, the plant and every
/// client find the same folder this way.
pub fn runtime_dir() -> PathBuf {
    let absolute = |name: &str| {
        std::env::var_os(name)
            .map(PathBuf::from)
            .filter(|p| p.is_absolute())
    };
    if let Some(dir) = absolute(SYSTEMD_RUNTIME_VARIABLE) {
        return dir;
    }
    let uid = effective_uid();
    let system = Path::new(SYSTEM_RUNTIME_DIR);
    if let Ok(meta) = std::fs::symlink_metadata(system)
        && meta.is_dir()
        && (meta.uid() == uid || uid == 0)
    {
        return system.to_path_buf();
    }
    if let Some(dir) = absolute("XDG_RUNTIME_DIR") {
        return dir.join("exoteach");
    }
    PathBuf::from(format!("/tmp/exoteach-{uid}"))
}

/// The iceoryx2 root path when none is configured: `<runtime folder>/iceoryx2`.
pub fn default_root_path() -> PathBuf {
    runtime_dir().join("iceoryx2")
}

/// The emergency stop's Unix socket of `instance`: `<root path>/<instance>.estop`, in the
/// instance's private folder (so removing the instance's files removes it too).
pub fn estop_socket(root_path: &Path, instance: &str) -> PathBuf {
    root_path.join(format!("{instance}.estop"))
}

/// Creates `dir` and its missing parents with mode 0700, then checks it ([`check_private_dir`]).
pub fn prepare_private_dir(dir: &Path) -> Result<(), TrustError> {
    if std::fs::symlink_metadata(dir).is_err() {
        std::fs::DirBuilder::new()
            .recursive(true)
            .mode(0o700)
            .create(dir)
            .map_err(|e| io_error(dir, "create the folder", &e))?;
    }
    check_private_dir(dir)
}

/// Checks that no other user can change `dir`: it is a folder (not a link) of this user or root
/// that group and others cannot write, and so is every folder above it, written or resolved
/// (a root-owned sticky folder such as /tmp is accepted above it).
pub fn check_private_dir(dir: &Path) -> Result<(), TrustError> {
    let uid = effective_uid();
    let meta = std::fs::symlink_metadata(dir).map_err(|e| io_error(dir, "read", &e))?;
    if !meta.is_dir() {
        return Err(TrustError::NotDir {
            path: dir.to_path_buf(),
            mode: meta.mode(),
        });
    }
    check_entry(dir, &meta, uid, false)?;
    let resolved = std::fs::canonicalize(dir).map_err(|e| io_error(dir, "resolve", &e))?;
    for start in [dir, resolved.as_path()] {
        for parent in start.ancestors().skip(1) {
            if parent.as_os_str().is_empty() {
                continue;
            }
            let meta =
                std::fs::symlink_metadata(parent).map_err(|e| io_error(parent, "read", &e))?;
            check_entry(parent, &meta, uid, true)?;
        }
    }
    Ok(())
}

/// Owner `uid` or root; no write for group or others (unless `sticky_ok` and the sticky bit).
fn check_entry(
    path: &Path,
    meta: &std::fs::Metadata,
    uid: u32,
    sticky_ok: bool,
) -> Result<(), TrustError> {
    let (owner, mode) = (meta.uid(), meta.mode() & 0o7777);
    if owner != uid && owner != 0 {
        return Err(TrustError::Owner {
            path: path.to_path_buf(),
            owner,
            mode,
            expected: uid,
        });
    }
    let symlink = meta.file_type().is_symlink();
    if !symlink && mode & GROUP_OTHER_WRITE != 0 && !(sticky_ok && mode & STICKY != 0) {
        return Err(TrustError::Writable {
            path: path.to_path_buf(),
            owner,
            mode,
        });
    }
    Ok(())
}

/// Checks `files` (an instance's): each belongs to this user or root and group and others
/// cannot write it. A file of this user that others can write (iceoryx2 creates its global
/// segment 0666) is first made 0600; a file that is gone meanwhile is skipped.
pub fn check_files(files: &[PathBuf]) -> Result<(), TrustError> {
    let uid = effective_uid();
    for path in files {
        let meta = match std::fs::symlink_metadata(path) {
            Ok(meta) => meta,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => continue,
            Err(e) => return Err(io_error(path, "read", &e)),
        };
        let mode = meta.mode() & 0o7777;
        if meta.uid() == uid && !meta.is_dir() && mode & 0o077 != 0 {
            std::fs::set_permissions(path, std::fs::Permissions::from_mode(mode & 0o700))
                .map_err(|e| io_error(path, "make private (chmod go-rwx)", &e))?;
            continue;
        }
        check_entry(path, &meta, uid, false)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::os::unix::fs::PermissionsExt;

    /// A scratch folder (mode 0700) removed at the end.
    struct Scratch(PathBuf);

    impl Scratch {
        fn new(name: &str) -> Scratch {
            let dir = std::env::temp_dir().join(format!("runtime-{name}-{}", std::process::id()));
            let _ = std::fs::remove_dir_all(&dir);
            prepare_private_dir(&dir).expect("scratch folder");
            Scratch(dir)
        }
    }

    impl Drop for Scratch {
        fn drop(&mut self) {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }

    fn chmod(path: &Path, mode: u32) {
        std::fs::set_permissions(path, std::fs::Permissions::from_mode(mode)).unwrap();
    }

    fn mode(path: &Path) -> u32 {
        std::fs::metadata(path).unwrap().mode() & 0o7777
    }

    /// Missing folders are created owner-only; the checked chain passes.
    #[test]
    fn a_missing_root_path_is_created_0700() {
        let scratch = Scratch::new("create");
        let deep = scratch.0.join("a/b/iceoryx2");
        prepare_private_dir(&deep).unwrap();
        assert_eq!(mode(&deep), 0o700);
        assert_eq!(mode(&scratch.0.join("a")), 0o700);
        assert_eq!(mode(&scratch.0), 0o700);
    }

    /// A folder that group or others can write, here or above, is refused with path, owner, mode.
    #[test]
    fn a_folder_others_can_write_is_refused_naming_path_owner_and_mode() {
        let scratch = Scratch::new("writable");
        let root = scratch.0.join("iceoryx2");
        prepare_private_dir(&root).unwrap();
        chmod(&root, 0o777);
        let error = check_private_dir(&root).unwrap_err();
        assert_eq!(
            error,
            TrustError::Writable {
                path: root.clone(),
                owner: effective_uid(),
                mode: 0o777
            }
        );
        let text = error.to_string();
        assert!(
            text.contains(&root.display().to_string()) && text.contains("0777"),
            "{text}"
        );
        // A parent writable by its group is refused as well; a sticky parent of root's is not.
        chmod(&root, 0o700);
        chmod(&scratch.0, 0o770);
        assert!(matches!(
            check_private_dir(&root),
            Err(TrustError::Writable { path, mode: 0o770, .. }) if path == scratch.0
        ));
        chmod(&scratch.0, 0o1777);
        check_private_dir(&root).unwrap();
        // Even sticky, the root path itself must not be writable by others.
        chmod(&root, 0o1777);
        assert!(matches!(
            check_private_dir(&root),
            Err(TrustError::Writable { .. })
        ));
    }

    /// A folder or file of another user is refused (needs root to give it away: skipped, with
    /// the reason, for other users).
    #[test]
    fn files_of_another_user_are_refused() {
        if effective_uid() != 0 {
            eprintln!("SKIPPED: only root can chown a file to another user");
            return;
        }
        let scratch = Scratch::new("owner");
        let root = scratch.0.join("iceoryx2");
        prepare_private_dir(&root).unwrap();
        let other = 4242;
        std::os::unix::fs::chown(&root, Some(other), Some(other)).unwrap();
        assert_eq!(
            check_private_dir(&root),
            Err(TrustError::Owner {
                path: root.clone(),
                owner: other,
                mode: 0o700,
                expected: 0
            })
        );
        let file = scratch.0.join("inst.service");
        std::fs::write(&file, b"squatted").unwrap();
        chmod(&file, 0o600);
        std::os::unix::fs::chown(&file, Some(other), None).unwrap();
        let error = check_files(std::slice::from_ref(&file)).unwrap_err();
        assert!(
            matches!(&error, TrustError::Owner { owner: 4242, .. }),
            "{error}"
        );
        assert!(
            error.to_string().contains("owned by uid 4242 (mode 0600)"),
            "{error}"
        );
    }

    /// A file of this user that others may write (iceoryx2's 0666 global segment) is made 0600.
    #[test]
    fn own_files_that_others_can_write_are_made_private() {
        let scratch = Scratch::new("repair");
        let file = scratch.0.join("inst.global_mgmt");
        std::fs::write(&file, b"x").unwrap();
        chmod(&file, 0o666);
        check_files(&[file.clone(), scratch.0.join("gone")]).unwrap();
        assert_eq!(mode(&file), 0o600);
    }

    /// A symbolic link is not a private folder, whatever it points to.
    #[test]
    fn a_link_is_not_a_private_folder() {
        let scratch = Scratch::new("link");
        let target = scratch.0.join("target");
        prepare_private_dir(&target).unwrap();
        let link = scratch.0.join("link");
        std::os::unix::fs::symlink(&target, &link).unwrap();
        assert!(matches!(
            check_private_dir(&link),
            Err(TrustError::NotDir { .. })
        ));
    }

    #[test]
    fn the_estop_socket_is_in_the_root_path() {
        assert_eq!(
            estop_socket(Path::new("/run/exoteach/iceoryx2"), "exoteach"),
            Path::new("/run/exoteach/iceoryx2/exoteach.estop")
        );
        assert!(default_root_path().ends_with("iceoryx2"));
        assert!(default_root_path().is_absolute());
    }
}

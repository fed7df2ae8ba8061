//! Every file the tools read goes through [`read_bounded`], every file they write through
//! [`write_output`] / [`write_output_via`] (both binaries: the runner's config, table, URDF and
//! metrics; the host tools' URDFs, path files, anchor instances, tables and plots).
//!
//! * **Reads** accept regular files only (a FIFO, a device such as `/dev/zero`, a directory is
//!   refused before a byte is read; a FIFO is opened non-blocking, so it never hangs), of at
//!   most the size limit of their [`InputKind`], which the error states.
//! * **Writes** refuse outputs that are not regular files (device nodes, FIFOs, directories);
//!   a symlink to a regular file is written *through* (the link stays, its target gets the new
//!   bytes); an output that is one of the command's inputs (same file, by device and inode) is
//!   refused; a file the user did not name exactly is not replaced unless forced
//!   ([`Replace`]); and every write is atomic: a temporary file in the target's directory,
//!   `fsync`, `rename` over the target, so on any error the old file is untouched.

use std::fmt;
use std::fs::{self, File, OpenOptions};
use std::io::{self, Read, Write};
use std::os::unix::fs::{FileTypeExt, MetadataExt, OpenOptionsExt, PermissionsExt};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// What kind of input a file is: it sets the size limit and names the file in messages.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InputKind {
    /// A `.topt` table (`toptrack plan` output).
    Table,
    /// A robot URDF.
    Urdf,
    /// The runner's `runner.toml`.
    RunnerConfig,
    /// A path file (TOML).
    PathFile,
    /// A grasp file (TOML: a suction cup and the object it holds).
    GraspFile,
    /// An anchor instance or reference answer (JSON).
    Anchor,
    /// A dynamics samples file (`toptrack rnea --samples`, JSON).
    Samples,
}

/// One mebibyte.
const MIB: u64 = 1 << 20;

impl InputKind {
    /// The largest file of this kind that is read \[bytes\]. Each is far above any real file
    /// (a table of 2²⁰ stages for 8 joints is ≈ 60 MiB; the shipped URDFs are ≈ 5 kB).
    #[must_use]
    pub const fn limit_bytes(self) -> u64 {
        match self {
            InputKind::Table => 128 * MIB,
            InputKind::Urdf | InputKind::Anchor | InputKind::Samples => 16 * MIB,
            InputKind::RunnerConfig | InputKind::PathFile | InputKind::GraspFile => MIB,
        }
    }

    /// Its name in messages.
    #[must_use]
    pub const fn name(self) -> &'static str {
        match self {
            InputKind::Table => "table",
            InputKind::Urdf => "URDF",
            InputKind::RunnerConfig => "runner config",
            InputKind::PathFile => "path file",
            InputKind::GraspFile => "grasp file",
            InputKind::Anchor => "anchor instance",
            InputKind::Samples => "samples file",
        }
    }
}

/// A size in bytes as people read it (`128 MiB`, `4096 bytes`).
#[must_use]
pub fn size_text(bytes: u64) -> String {
    if bytes >= MIB && bytes.is_multiple_of(MIB) {
        format!("{} MiB", bytes / MIB)
    } else {
        format!("{bytes} bytes")
    }
}

/// Why a file could not be read or written.
#[derive(Debug)]
pub enum FileProblem {
    /// The operating system's error while reading (opening, listing) the file.
    Read(io::Error),
    /// The operating system's error while writing the file (or its temporary file).
    Write(io::Error),
    /// Not a regular file (`what` it is instead: "a FIFO", "a directory", …).
    NotRegular(&'static str),
    /// Larger than the kind's limit.
    TooLarge {
        /// Its size \[bytes\].
        len: u64,
        /// The limit \[bytes\].
        limit: u64,
    },
    /// Not UTF-8 text.
    NotText,
    /// An output that is one of the command's inputs.
    IsInput {
        /// The input it is (as the user gave it).
        input: PathBuf,
    },
    /// An output that exists and that the user did not name exactly.
    Exists,
    /// A symlink whose target does not exist.
    DanglingSymlink,
}

/// A file error: the file, its role and the problem.
#[derive(Debug)]
pub struct FileError {
    /// The file as given.
    pub path: PathBuf,
    /// `"table"`, `"URDF"`, `"output"`, …
    pub role: String,
    /// What is wrong.
    pub problem: FileProblem,
}

impl fmt::Display for FileError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let (p, role) = (self.path.display(), &self.role);
        match &self.problem {
            FileProblem::Read(e) => write!(f, "cannot read {role} {p}: {e}"),
            FileProblem::Write(e) => write!(f, "cannot write {role} {p}: {e}"),
            FileProblem::NotRegular(what) => write!(
                f,
                "{role} {p} is {what}, not a regular file: give the path of a regular file"
            ),
            FileProblem::TooLarge { len, limit } => write!(
                f,
                "{role} {p} is {len} bytes, larger than the limit for a {role} ({}): is it the \
                 right file?",
                size_text(*limit)
            ),
            FileProblem::NotText => write!(f, "{role} {p} is not UTF-8 text"),
            FileProblem::IsInput { input } => write!(
                f,
                "{role} {p} is the input {} of this command: writing it would destroy it; \
                 give another output path",
                input.display()
            ),
            FileProblem::Exists => write!(
                f,
                "{role} {p} exists and was not named on the command line: pass --force to \
                 replace it, or choose an empty directory"
            ),
            FileProblem::DanglingSymlink => write!(
                f,
                "{role} {p} is a symlink to a missing file: fix or remove the link"
            ),
        }
    }
}

impl std::error::Error for FileError {}

fn file_error(path: &Path, role: &str, problem: FileProblem) -> FileError {
    FileError {
        path: path.to_path_buf(),
        role: role.to_string(),
        problem,
    }
}

/// What a non-regular file is, for messages.
fn type_text(t: fs::FileType) -> &'static str {
    if t.is_dir() {
        "a directory"
    } else if t.is_fifo() {
        "a FIFO"
    } else if t.is_char_device() {
        "a character device"
    } else if t.is_block_device() {
        "a block device"
    } else if t.is_socket() {
        "a socket"
    } else {
        "not a regular file"
    }
}

/// Read the whole of a regular file of at most `kind`'s size limit.
///
/// # Errors
/// The file cannot be opened, is not a regular file, or exceeds the limit (checked from its
/// metadata before anything is read, and again while reading).
pub fn read_bounded(path: &Path, kind: InputKind) -> Result<Vec<u8>, FileError> {
    let role = format!("{} file", kind.name());
    let fail = |problem| file_error(path, &role, problem);
    // Non-blocking: opening a FIFO for reading would otherwise wait for a writer.
    let mut file = OpenOptions::new()
        .read(true)
        .custom_flags(libc::O_NONBLOCK | libc::O_NOCTTY)
        .open(path)
        .map_err(|e| fail(FileProblem::Read(e)))?;
    let meta = file.metadata().map_err(|e| fail(FileProblem::Read(e)))?;
    if !meta.is_file() {
        return Err(fail(FileProblem::NotRegular(type_text(meta.file_type()))));
    }
    let limit = kind.limit_bytes();
    if meta.len() > limit {
        return Err(fail(FileProblem::TooLarge {
            len: meta.len(),
            limit,
        }));
    }
    let mut bytes = Vec::with_capacity(usize::try_from(meta.len()).unwrap_or(0));
    // One byte more than the limit tells a file that grew while being read.
    (&mut file)
        .take(limit + 1)
        .read_to_end(&mut bytes)
        .map_err(|e| fail(FileProblem::Read(e)))?;
    if bytes.len() as u64 > limit {
        return Err(fail(FileProblem::TooLarge {
            len: bytes.len() as u64,
            limit,
        }));
    }
    Ok(bytes)
}

/// [`read_bounded`] as UTF-8 text.
///
/// # Errors
/// As [`read_bounded`], and text that is not UTF-8.
pub fn read_text(path: &Path, kind: InputKind) -> Result<String, FileError> {
    let bytes = read_bounded(path, kind)?;
    String::from_utf8(bytes)
        .map_err(|_| file_error(path, &format!("{} file", kind.name()), FileProblem::NotText))
}

/// Whether an output that exists may be replaced.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Replace {
    /// The user named this exact file (`--out t.topt`): replace it.
    Named,
    /// A file the command chose (`demo --keep dir/` → `dir/table.topt`): replace it only with
    /// `--force` (`true`).
    Forced(bool),
}

/// The rules of one output: its role in messages, the command's inputs (none of which it may
/// be) and whether an existing file is replaced.
#[derive(Debug, Clone, Copy)]
pub struct OutputRules<'a> {
    /// `"table"`, `"plot"`, `"metrics"`, …
    pub role: &'a str,
    /// The command's input files.
    pub inputs: &'a [&'a Path],
    /// Whether an existing file is replaced.
    pub replace: Replace,
}

/// Identity of a file: device and inode (hard links and symlinks to one file are one file).
fn identity(meta: &fs::Metadata) -> (u64, u64) {
    (meta.dev(), meta.ino())
}

/// The file an output path will replace: `path` itself or, for a symlink, its final target,
/// and that file's metadata when it exists. Checks every rule of [`OutputRules`].
///
/// # Errors
/// A non-regular output, a dangling symlink, an input, or an existing file that may not be
/// replaced.
pub fn check_output(
    path: &Path,
    rules: &OutputRules<'_>,
) -> Result<(PathBuf, Option<fs::Metadata>), FileError> {
    let fail = |problem| file_error(path, rules.role, problem);
    let target = match fs::symlink_metadata(path) {
        Ok(m) if m.file_type().is_symlink() => match fs::canonicalize(path) {
            Ok(t) => t,
            Err(e) if e.kind() == io::ErrorKind::NotFound => {
                return Err(fail(FileProblem::DanglingSymlink));
            }
            Err(e) => return Err(fail(FileProblem::Write(e))),
        },
        Ok(_) => path.to_path_buf(),
        Err(e) if e.kind() == io::ErrorKind::NotFound => {
            return Ok((path.to_path_buf(), None));
        }
        Err(e) => return Err(fail(FileProblem::Write(e))),
    };
    let meta = fs::metadata(&target).map_err(|e| fail(FileProblem::Write(e)))?;
    if !meta.is_file() {
        return Err(fail(FileProblem::NotRegular(type_text(meta.file_type()))));
    }
    for input in rules.inputs {
        if let Ok(m) = fs::metadata(input)
            && identity(&m) == identity(&meta)
        {
            return Err(fail(FileProblem::IsInput {
                input: input.to_path_buf(),
            }));
        }
    }
    if rules.replace == Replace::Forced(false) {
        return Err(fail(FileProblem::Exists));
    }
    Ok((target, Some(meta)))
}

/// Write `bytes` to `path` under `rules` ([`check_output`]), atomically.
///
/// # Errors
/// A rule is broken, or the temporary file cannot be written, synced or renamed (the old
/// file is then untouched and the temporary file removed).
pub fn write_output(path: &Path, bytes: &[u8], rules: &OutputRules<'_>) -> Result<(), FileError> {
    write_output_via(path, rules, |tmp| {
        let mut f = OpenOptions::new().write(true).truncate(true).open(tmp)?;
        f.write_all(bytes)
    })
}

/// Distinguishes the temporary files of several writes in one process.
static TMP_COUNTER: AtomicU64 = AtomicU64::new(0);

/// Like [`write_output`], for writers that want a path (plot backends): `make` writes the
/// whole file at the temporary path it is given (in the target's directory, ending in the
/// target's file name), which then replaces the target atomically.
///
/// # Errors
/// As [`write_output`], and `make`'s error.
pub fn write_output_via(
    path: &Path,
    rules: &OutputRules<'_>,
    make: impl FnOnce(&Path) -> io::Result<()>,
) -> Result<(), FileError> {
    let (target, old) = check_output(path, rules)?;
    let fail = |problem| file_error(path, rules.role, problem);
    let dir = match target.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let Some(name) = target.file_name() else {
        return Err(fail(FileProblem::Write(io::Error::new(
            io::ErrorKind::InvalidInput,
            "not a file name",
        ))));
    };
    // Hidden, and ending in the target's name, so writers that pick the format by the
    // extension (plot backends) see the target's.
    let tmp = dir.join(format!(
        ".tmp-{}-{}-{}",
        std::process::id(),
        TMP_COUNTER.fetch_add(1, Ordering::Relaxed),
        name.to_string_lossy()
    ));
    let result = (|| -> io::Result<()> {
        let f = OpenOptions::new().write(true).create_new(true).open(&tmp)?;
        if let Some(old) = &old {
            f.set_permissions(fs::Permissions::from_mode(old.permissions().mode()))?;
        }
        drop(f);
        make(&tmp)?;
        File::open(&tmp)?.sync_all()?;
        fs::rename(&tmp, &target)?;
        // Make the rename itself durable (best effort: not every filesystem allows it).
        if let Ok(d) = File::open(&dir) {
            let _ = d.sync_all();
        }
        Ok(())
    })();
    if let Err(e) = result {
        let _ = fs::remove_file(&tmp);
        return Err(fail(FileProblem::Write(e)));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Dir(PathBuf);

    impl Dir {
        fn new(tag: &str) -> Self {
            let d =
                std::env::temp_dir().join(format!("toptrack-files-{tag}-{}", std::process::id()));
            let _ = fs::remove_dir_all(&d);
            fs::create_dir_all(&d).unwrap();
            Dir(d)
        }
        fn names(&self) -> Vec<String> {
            let mut v: Vec<String> = fs::read_dir(&self.0)
                .unwrap()
                .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
                .collect();
            v.sort();
            v
        }
    }

    impl Drop for Dir {
        fn drop(&mut self) {
            let _ = fs::remove_dir_all(&self.0);
        }
    }

    fn mkfifo(p: &Path) {
        let ok = std::process::Command::new("mkfifo")
            .arg(p)
            .status()
            .unwrap()
            .success();
        assert!(ok, "mkfifo {}", p.display());
    }

    const NAMED: OutputRules<'static> = OutputRules {
        role: "output",
        inputs: &[],
        replace: Replace::Named,
    };

    #[test]
    fn reads_refuse_devices_fifos_directories_and_oversized_files() {
        let d = Dir::new("read");
        let e = read_bounded(Path::new("/dev/zero"), InputKind::RunnerConfig).unwrap_err();
        assert!(e.to_string().contains("character device"), "{e}");
        let fifo = d.0.join("fifo");
        mkfifo(&fifo);
        // Would block forever if the FIFO were opened for a blocking read.
        let e = read_bounded(&fifo, InputKind::Table).unwrap_err();
        assert!(e.to_string().contains("a FIFO"), "{e}");
        let e = read_bounded(&d.0, InputKind::Urdf).unwrap_err();
        assert!(e.to_string().contains("a directory"), "{e}");
        // A sparse file beyond the limit is refused from its size, not read.
        let big = d.0.join("big.topt");
        File::create(&big)
            .unwrap()
            .set_len(InputKind::Table.limit_bytes() + 1)
            .unwrap();
        let e = read_bounded(&big, InputKind::Table)
            .unwrap_err()
            .to_string();
        assert!(e.contains("128 MiB") && e.contains("table"), "{e}");
        let ok = d.0.join("ok.toml");
        fs::write(&ok, "a = 1\n").unwrap();
        assert_eq!(read_text(&ok, InputKind::PathFile).unwrap(), "a = 1\n");
        fs::write(&ok, [0xff, 0xfe]).unwrap();
        let e = read_text(&ok, InputKind::PathFile).unwrap_err();
        assert!(e.to_string().contains("UTF-8"), "{e}");
    }

    #[test]
    fn writes_are_atomic_and_refuse_devices_fifos_and_inputs() {
        let d = Dir::new("write");
        let p = d.0.join("a.topt");
        write_output(&p, b"one", &NAMED).unwrap();
        write_output(&p, b"two", &NAMED).unwrap();
        assert_eq!(fs::read(&p).unwrap(), b"two");
        assert_eq!(d.names(), ["a.topt"]);
        // A device node stays a device node: a node of the test's own (made as root; else a
        // symlink to /dev/null, which a regression would replace instead of the device).
        let null = d.0.join("null");
        let made = std::process::Command::new("mknod")
            .arg(&null)
            .args(["c", "1", "3"])
            .stderr(std::process::Stdio::null())
            .status()
            .is_ok_and(|s| s.success());
        if !made {
            std::os::unix::fs::symlink("/dev/null", &null).unwrap();
        }
        let e = write_output(&null, b"x", &NAMED).unwrap_err();
        assert!(e.to_string().contains("character device"), "{e}");
        assert!(fs::metadata(&null).unwrap().file_type().is_char_device());
        let fifo = d.0.join("fifo");
        mkfifo(&fifo);
        let e = write_output(&fifo, b"x", &NAMED).unwrap_err();
        assert!(e.to_string().contains("FIFO"), "{e}");
        assert!(fs::symlink_metadata(&fifo).unwrap().file_type().is_fifo());
        // The output is an input (also through a symlink and a hard link).
        let input = d.0.join("in.toml");
        fs::write(&input, "x").unwrap();
        let inputs = [input.as_path()];
        let rules = OutputRules {
            inputs: &inputs,
            ..NAMED
        };
        let hard = d.0.join("hard.toml");
        fs::hard_link(&input, &hard).unwrap();
        for out in [&input, &hard] {
            let e = write_output(out, b"table", &rules).unwrap_err();
            assert!(e.to_string().contains("is the input"), "{e}");
        }
        assert_eq!(fs::read(&input).unwrap(), b"x");
        // A file the user did not name needs --force.
        let forced = OutputRules {
            replace: Replace::Forced(false),
            ..NAMED
        };
        let e = write_output(&p, b"three", &forced).unwrap_err();
        assert!(e.to_string().contains("--force"), "{e}");
        assert_eq!(fs::read(&p).unwrap(), b"two");
        let new = d.0.join("new.json");
        write_output(&new, b"{}", &forced).unwrap();
        // A failing writer leaves the old file and no temporary file.
        let e = write_output_via(&p, &NAMED, |_| Err(io::Error::other("disk full"))).unwrap_err();
        assert!(e.to_string().contains("disk full"), "{e}");
        assert_eq!(fs::read(&p).unwrap(), b"two");
        assert!(
            !d.names().iter().any(|n| n.contains(".tmp-")),
            "{:?}",
            d.names()
        );
        // A missing directory is an error, not a panic.
        assert!(write_output(&d.0.join("missing/a.topt"), b"x", &NAMED).is_err());
    }

    #[test]
    fn a_symlink_is_written_through() {
        let d = Dir::new("link");
        let target = d.0.join("target.topt");
        fs::write(&target, b"old").unwrap();
        fs::set_permissions(&target, fs::Permissions::from_mode(0o640)).unwrap();
        let link = d.0.join("link.topt");
        std::os::unix::fs::symlink(&target, &link).unwrap();
        write_output(&link, b"new", &NAMED).unwrap();
        assert!(
            fs::symlink_metadata(&link)
                .unwrap()
                .file_type()
                .is_symlink()
        );
        assert_eq!(fs::read(&target).unwrap(), b"new");
        let mode = fs::metadata(&target).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode, 0o640);
        let dangling = d.0.join("dangling");
        std::os::unix::fs::symlink(d.0.join("nowhere"), &dangling).unwrap();
        let e = write_output(&dangling, b"x", &NAMED).unwrap_err();
        assert!(e.to_string().contains("missing file"), "{e}");
    }
}

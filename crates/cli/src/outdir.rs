//! Output folders (INTERFACE.md "Commands") that appear whole or not at all, and never at the cost of a user's
//! files (the guide's "Errors and limits", `--out` safety):
//!
//! * `--out` is first normalised lexically ([`normalise`]: `.` dropped, `a/..` removed,
//!   as a shell's `cd` does), and every rule below applies to the normalised path; a path
//!   that cannot be normalised (empty, or `..` above the filesystem root) is refused;
//! * everything is written into a hidden temporary sibling folder, renamed into place
//!   when the command succeeds;
//! * an `--out` that is the current folder, one of its ancestors, the filesystem root or
//!   the home folder, an input file, or a folder that is or contains an input, is refused;
//! * `--force` replaces only a folder that hillfit wrote (it holds [`MARKER`]) or an empty
//!   one, never a file, a device or a symbolic link;
//! * each temporary folder holds an owner file (host, boot id, process id); a later run
//!   into the same parent removes the temporary folders of this host whose process is
//!   gone, never another host's and never one kept for `--resume`;
//! * concurrent `--force` writers into one folder each leave a whole output in place.

use std::fs;
use std::io::ErrorKind;
use std::path::{Component, Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicU64, Ordering};

use thiserror::Error;

/// Why an output folder could not be written.
#[derive(Debug, Error)]
pub enum OutError {
    /// The `--out` asked for would put a user's files at risk, or exists and may not be
    /// replaced: the caller's fault (the CLI exits 2).
    #[error("{0}")]
    Refused(String),
    /// The file system failed (a full disk, no permission).
    #[error("{what}: {source}")]
    Io { what: String, source: std::io::Error },
}

impl OutError {
    fn io(what: impl Into<String>) -> impl FnOnce(std::io::Error) -> OutError {
        let what = what.into();
        move |source| OutError::Io { what, source }
    }
}

type Result<T> = std::result::Result<T, OutError>;

/// The file every hillfit output folder carries: `--force` replaces only such folders.
pub const MARKER: &str = ".hillfit-output";
/// Prefix of temporary folders (kept short: an `--out` name may be near the name limit).
const TMP_PREFIX: &str = ".hillfit-tmp-";
/// Prefix of a replaced output on its way out.
const OLD_PREFIX: &str = ".hillfit-old-";
/// The owner file inside a temporary folder.
const OWNER: &str = ".hillfit-owner";

/// Temporary folders of this process not yet committed, and whether one is kept on an
/// interrupt (`--resume`): the others are removed then.
static ACTIVE: Mutex<Vec<(PathBuf, bool)>> = Mutex::new(Vec::new());
/// Distinguishes the temporary folders of one process.
static SERIAL: AtomicU64 = AtomicU64::new(0);

fn register(p: &Path, keep: bool) {
    if let Ok(mut a) = ACTIVE.lock() {
        a.push((p.to_path_buf(), keep));
    }
}

fn unregister(p: &Path) {
    if let Ok(mut a) = ACTIVE.lock() {
        a.retain(|q| q.0 != p);
    }
}

/// Remove every uncommitted temporary folder (on SIGINT/SIGTERM). Workers may still be
/// writing into them, so removal is retried.
pub fn remove_active() {
    let dirs = ACTIVE.lock().map(|a| a.clone()).unwrap_or_default();
    for (d, _) in dirs.into_iter().filter(|(_, keep)| !keep) {
        for _ in 0..20 {
            if fs::remove_dir_all(&d).is_ok() || !d.exists() {
                break;
            }
            std::thread::sleep(std::time::Duration::from_millis(10));
        }
    }
}

/// Who made a temporary folder: enough to tell, later, whether its process is gone.
#[derive(Debug, Clone, PartialEq, Eq)]
struct Owner {
    host: String,
    boot_id: String,
    pid: u32,
    /// Kept for `sweep --resume`: never removed as stale.
    resume: bool,
    /// What a resumable folder holds (the output's name and the config's hash): taken
    /// over only by a run with the same key.
    key: String,
}

impl Owner {
    fn me() -> Self {
        Owner { host: host_name(), boot_id: boot_id(), pid: std::process::id(), resume: false, key: String::new() }
    }

    fn text(&self) -> String {
        let (h, b, p, r, k) = (&self.host, &self.boot_id, self.pid, self.resume as u8, &self.key);
        format!("host={h}\nboot_id={b}\npid={p}\nresume={r}\nkey={k}\n")
    }

    fn parse(text: &str) -> Option<Self> {
        let field = |k: &str| text.lines().find_map(|l| l.strip_prefix(k)?.strip_prefix('=')).map(str::to_owned);
        Some(Owner {
            host: field("host")?,
            boot_id: field("boot_id")?,
            pid: field("pid")?.parse().ok()?,
            resume: field("resume").is_some_and(|v| v == "1"),
            key: field("key").unwrap_or_default(),
        })
    }

    /// Whether this owner's process is certainly gone: same host, and either another boot
    /// or no such process now. Anything uncertain (another host, no way to look up
    /// processes) counts as alive; so does a folder kept for `--resume`.
    fn is_gone(&self, me: &Owner) -> bool {
        !self.resume && self.process_gone(me)
    }

    fn process_gone(&self, me: &Owner) -> bool {
        if self.host != me.host || self.host.is_empty() {
            return false;
        }
        if !self.boot_id.is_empty() && !me.boot_id.is_empty() && self.boot_id != me.boot_id {
            return true;
        }
        process_is_gone(self.pid)
    }
}

fn host_name() -> String {
    for p in ["/proc/sys/kernel/hostname", "/etc/hostname"] {
        if let Ok(s) = fs::read_to_string(p)
            && !s.trim().is_empty()
        {
            return s.trim().to_owned();
        }
    }
    std::env::var("HOSTNAME").or_else(|_| std::env::var("COMPUTERNAME")).unwrap_or_default()
}

fn boot_id() -> String {
    fs::read_to_string("/proc/sys/kernel/random/boot_id").map(|s| s.trim().to_owned()).unwrap_or_default()
}

/// On Linux a live process has `/proc/PID`; elsewhere liveness cannot be told without
/// system calls, so nothing is taken as gone.
fn process_is_gone(pid: u32) -> bool {
    let proc = Path::new("/proc");
    proc.join("self").exists() && !proc.join(pid.to_string()).exists()
}

/// `p` with its `.` components dropped and each `name/..` pair removed, lexically (without
/// looking at the file system, as a shell's `cd` does): a relative path stays relative
/// (its leading `..` kept), an absolute one stays absolute. Refused (bad input): an
/// empty path, and `..` above the filesystem root. The result names the same folder as
/// the user meant whatever already exists on disk, so that `--out X/.` is `X` and
/// `--out new/x/..` is `new`.
pub fn normalise(p: &Path) -> Result<PathBuf> {
    let shown = p.display();
    if p.as_os_str().is_empty() {
        return Err(OutError::Refused("--out is empty: name a folder".into()));
    }
    let mut out = PathBuf::new();
    // Named components in `out` that a `..` may remove.
    let mut named = 0usize;
    for c in p.components() {
        match c {
            Component::Prefix(_) | Component::RootDir => out.push(c.as_os_str()),
            Component::CurDir => {}
            Component::ParentDir if named > 0 => {
                out.pop();
                named -= 1;
            }
            Component::ParentDir if p.has_root() => {
                return Err(OutError::Refused(format!(
                    "--out {shown} goes above the filesystem root (too many `..`): name a folder"
                )));
            }
            Component::ParentDir => out.push(".."),
            Component::Normal(n) => {
                out.push(n);
                named += 1;
            }
        }
    }
    if out.as_os_str().is_empty() {
        out.push(".");
    }
    Ok(out)
}

/// `p` made absolute with `.` and `..` resolved, following symbolic links where the path
/// exists (the longest existing prefix is canonicalised, the rest appended lexically).
pub fn resolve(p: &Path) -> std::io::Result<PathBuf> {
    let abs = if p.is_absolute() { p.to_path_buf() } else { std::env::current_dir()?.join(p) };
    let mut existing = abs.clone();
    let mut rest: Vec<std::ffi::OsString> = Vec::new();
    loop {
        if let Ok(c) = existing.canonicalize() {
            let mut out = c;
            for part in rest.iter().rev() {
                match Path::new(part).components().next() {
                    Some(Component::ParentDir) => {
                        out.pop();
                    }
                    Some(Component::CurDir) | None => {}
                    _ => out.push(part),
                }
            }
            return Ok(out);
        }
        match (existing.file_name(), existing.parent()) {
            (Some(name), Some(parent)) => {
                rest.push(name.to_owned());
                existing = parent.to_path_buf();
            }
            _ => {
                // Only `..` components left unresolvable: strip them lexically.
                let last = existing.components().next_back();
                if matches!(last, Some(Component::ParentDir | Component::CurDir)) {
                    if matches!(last, Some(Component::ParentDir)) {
                        rest.push("..".into());
                    }
                    existing.pop();
                    continue;
                }
                return Ok(abs);
            }
        }
    }
}

/// Refuse an `--out` that would put a user's files at risk (see the module docs).
/// `inputs` are the files and folders the command reads.
pub fn check_target(target: &Path, inputs: &[PathBuf]) -> Result<()> {
    let shown = target.display();
    let target = &normalise(target)?;
    let t = resolve(target).map_err(OutError::io(format!("resolving --out {shown}")))?;
    check_ancestors(target, &t)?;
    if t.parent().is_none() {
        return Err(OutError::Refused(format!("--out {shown} is the filesystem root: choose a folder of its own")));
    }
    if let Some(home) = std::env::var_os("HOME").filter(|h| !h.is_empty())
        && resolve(Path::new(&home)).is_ok_and(|h| h == t)
    {
        return Err(OutError::Refused(format!("--out {shown} is your home folder: choose a folder of its own")));
    }
    let cwd = resolve(Path::new(".")).map_err(OutError::io("finding the current folder"))?;
    if cwd.starts_with(&t) {
        let what = if cwd == t { "the current folder" } else { "an ancestor of the current folder" };
        return Err(OutError::Refused(format!("--out {shown} is {what}: choose a folder of its own")));
    }
    for input in inputs {
        let Ok(i) = resolve(input) else { continue };
        if i == t {
            return Err(OutError::Refused(format!(
                "--out {shown} is an input of this run ({}); choose another",
                input.display()
            )));
        }
        if i.starts_with(&t) {
            return Err(OutError::Refused(format!(
                "--out {shown} contains an input of this run ({}); choose another",
                input.display()
            )));
        }
    }
    Ok(())
}

/// Refuse an `--out` below something that is not a folder (`--out notes.txt/sub`): the
/// nearest existing ancestor of the resolved path `t` must be a folder.
fn check_ancestors(target: &Path, t: &Path) -> Result<()> {
    for a in t.ancestors().skip(1) {
        match fs::metadata(a) {
            Ok(m) if m.is_dir() => return Ok(()),
            Ok(_) => {
                return Err(OutError::Refused(format!(
                    "--out {}: {} is a file, not a folder; choose an --out whose parents are folders",
                    target.display(),
                    a.display()
                )));
            }
            Err(_) => continue,
        }
    }
    Ok(())
}

/// What may stand at `target` for `--force` to replace it: a folder hillfit wrote, or an
/// empty folder. Errors are bad input naming the path.
fn check_replaceable(target: &Path, force: bool) -> Result<()> {
    let shown = target.display();
    let meta = match fs::symlink_metadata(target) {
        Ok(m) => m,
        Err(e) if e.kind() == ErrorKind::NotFound => return Ok(()),
        Err(e) => return Err(OutError::io(format!("inspecting --out {shown}"))(e)),
    };
    if !force {
        return Err(OutError::Refused(format!(
            "output folder {shown} exists; pass --force to overwrite it or --out to choose another"
        )));
    }
    if meta.file_type().is_symlink() {
        return Err(OutError::Refused(format!(
            "--out {shown} is a symbolic link; hillfit replaces only folders it wrote"
        )));
    }
    if !meta.is_dir() {
        return Err(OutError::Refused(format!(
            "--out {shown} is a file, not a folder; hillfit replaces only folders it wrote, even with --force"
        )));
    }
    // Another run writing the same --out may move its folder aside (or put its own in
    // place) between these looks: the folder is judged as it is on a look that sees it
    // whole, and one that is gone has nothing to replace.
    for look in 0..3 {
        if look > 0 {
            std::thread::sleep(std::time::Duration::from_millis(2));
        }
        if fs::symlink_metadata(target).is_err_and(|e| e.kind() == ErrorKind::NotFound) {
            return Ok(());
        }
        let marked = target.join(MARKER).is_file();
        let empty = fs::read_dir(target).map(|mut d| d.next().is_none()).unwrap_or(false);
        if marked || empty {
            return Ok(());
        }
    }
    Err(OutError::Refused(format!(
        "--out {shown} is a folder hillfit did not write (it has no {MARKER} file); \
         --force replaces only hillfit's own output folders: choose another --out"
    )))
}

/// Remove the temporary folders in `parent` left by runs of this host that have ended
/// (killed, say): only those whose owner file says so, never another host's, never one
/// kept for `--resume`.
fn sweep_stale(parent: &Path, me: &Owner) {
    let Ok(entries) = fs::read_dir(parent) else { return };
    for e in entries.flatten() {
        let name = e.file_name();
        let name = name.to_string_lossy();
        if !(name.starts_with(TMP_PREFIX) || name.starts_with(OLD_PREFIX)) {
            continue;
        }
        let dir = e.path();
        let Ok(meta) = fs::symlink_metadata(&dir) else { continue };
        if !meta.is_dir() {
            continue;
        }
        let owner = fs::read_to_string(dir.join(OWNER)).ok().and_then(|t| Owner::parse(&t));
        if let Some(o) = owner
            && o.is_gone(me)
        {
            let _ = fs::remove_dir_all(&dir);
        }
    }
}

/// A kept temporary folder in `parent` that `me` may take over: resumable, the same key,
/// of this host, its process gone.
fn find_resumable(parent: &Path, me: &Owner) -> Option<PathBuf> {
    let entries = fs::read_dir(parent).ok()?;
    entries.flatten().map(|e| e.path()).find(|dir| {
        let name = dir.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        let owner = fs::read_to_string(dir.join(OWNER)).ok().and_then(|t| Owner::parse(&t));
        name.starts_with(TMP_PREFIX) && owner.is_some_and(|o| o.resume && o.key == me.key && o.process_gone(me))
    })
}

/// A temporary output folder, removed on drop unless committed.
pub struct Staging {
    tmp: PathBuf,
    target: PathBuf,
    force: bool,
    committed: bool,
    /// Folders created to hold the output (outermost last), removed again if empty when
    /// the run fails: a failed run leaves nothing behind.
    created: Vec<PathBuf>,
}

/// Create `dir` and its missing ancestors; returns the folders created, innermost first.
fn create_dirs(dir: &Path) -> Result<Vec<PathBuf>> {
    let mut missing = Vec::new();
    let mut d = dir;
    while !d.as_os_str().is_empty() && fs::symlink_metadata(d).is_err() {
        missing.push(d.to_path_buf());
        match d.parent() {
            Some(p) => d = p,
            None => break,
        }
    }
    fs::create_dir_all(dir).map_err(OutError::io(format!("creating {}", dir.display())))?;
    Ok(missing)
}

impl Staging {
    /// Prepare to write `target`, reading `inputs`. Fails (bad input) if `target` is not
    /// safe to write (see [`check_target`]), or exists and `force` is off or it is not
    /// a folder hillfit wrote.
    pub fn new(target: &Path, force: bool, inputs: &[PathBuf]) -> Result<Self> {
        Ok(Self::open(target, force, inputs, None)?.0)
    }

    /// [`Staging::new`] for a run that may be resumed: its temporary folder is kept on an
    /// interrupt, and a later run with the same `key` (e.g. the config's hash) takes over
    /// a kept folder of this host whose process is gone. Returns whether it resumed.
    pub fn resumable(target: &Path, force: bool, inputs: &[PathBuf], key: &str) -> Result<(Self, bool)> {
        Self::open(target, force, inputs, Some(key))
    }

    fn open(target: &Path, force: bool, inputs: &[PathBuf], key: Option<&str>) -> Result<(Self, bool)> {
        check_target(target, inputs)?;
        let target = &normalise(target)?;
        check_replaceable(target, force)?;
        let parent = target.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
        let created = create_dirs(parent)?;
        let mut me = Owner::me();
        sweep_stale(parent, &me);
        let name = target.file_name().map_or(String::new(), |n| n.to_string_lossy().into_owned());
        let resumed = key.and_then(|k| {
            me.resume = true;
            me.key = format!("{name}|{k}");
            find_resumable(parent, &me)
        });
        let was_resumed = resumed.is_some();
        let tmp = match resumed {
            Some(t) => t,
            None => loop {
                let n = SERIAL.fetch_add(1, Ordering::Relaxed);
                let tmp = parent.join(format!("{TMP_PREFIX}{}-{n}", me.pid));
                match fs::create_dir(&tmp) {
                    Ok(()) => break tmp,
                    Err(e) if e.kind() == ErrorKind::AlreadyExists => continue,
                    Err(e) => return Err(OutError::io(format!("creating {}", tmp.display()))(e)),
                }
            },
        };
        register(&tmp, key.is_some());
        let stage = Self { tmp, target: target.to_path_buf(), force, committed: false, created };
        fs::write(stage.tmp.join(OWNER), me.text())
            .map_err(OutError::io(format!("writing {}", stage.tmp.display())))?;
        fs::write(stage.tmp.join(MARKER), "written by hillfit; `--force` may replace this folder\n")
            .map_err(OutError::io(format!("writing {}", stage.tmp.display())))?;
        Ok((stage, was_resumed))
    }

    /// Path of `file` inside the temporary folder.
    pub fn path(&self, file: &str) -> PathBuf {
        self.tmp.join(file)
    }

    /// The temporary folder itself (to write a whole sub-output into).
    pub fn dir(&self) -> &Path {
        &self.tmp
    }

    /// Move the finished folder into place, replacing an old hillfit output only with
    /// `--force`. A concurrent writer into the same folder may win a race: then this
    /// run replaces its output in turn (a few tries), so some whole output is in place.
    pub fn commit(mut self) -> Result<PathBuf> {
        let shown = self.target.display().to_string();
        let me = Owner::me();
        for _ in 0..20 {
            let mut old = None;
            if fs::symlink_metadata(&self.target).is_ok() {
                if !self.force {
                    return Err(OutError::Refused(format!(
                        "output folder {shown} appeared while running; not replaced"
                    )));
                }
                check_replaceable(&self.target, true)?;
                // Move the old output aside in one step (others may be doing the same),
                // then remove it once the new one is in place.
                let parent = self.tmp.parent().unwrap_or(Path::new("."));
                let aside = parent.join(format!("{OLD_PREFIX}{}-{}", me.pid, SERIAL.fetch_add(1, Ordering::Relaxed)));
                let _ = fs::write(self.target.join(OWNER), me.text());
                match fs::rename(&self.target, &aside) {
                    Ok(()) => old = Some(aside),
                    Err(e) if e.kind() == ErrorKind::NotFound => {}
                    Err(e) => return Err(OutError::io(format!("moving the old {shown} aside"))(e)),
                }
            }
            match fs::rename(&self.tmp, &self.target) {
                Ok(()) => {
                    self.committed = true;
                    unregister(&self.tmp);
                    let _ = fs::remove_file(self.target.join(OWNER));
                    if let Some(old) = old {
                        let _ = fs::remove_dir_all(old);
                    }
                    return Ok(self.target.clone());
                }
                Err(e) if matches!(e.kind(), ErrorKind::DirectoryNotEmpty | ErrorKind::AlreadyExists) => {
                    // Another run put its output there first.
                    if let Some(old) = old {
                        let _ = fs::remove_dir_all(old);
                    }
                    std::thread::sleep(std::time::Duration::from_millis(5));
                }
                Err(e) => return Err(OutError::io(format!("moving the output into {shown}"))(e)),
            }
        }
        Err(OutError::Refused(format!(
            "output folder {shown}: other hillfit runs kept replacing it at the same time; \
             their output is in place, this run's was not written"
        )))
    }
}

impl Drop for Staging {
    fn drop(&mut self) {
        if !self.committed {
            let _ = fs::remove_dir_all(&self.tmp);
            unregister(&self.tmp);
            for d in &self.created {
                // Only empty folders go (another run may have put its output beside).
                let _ = fs::remove_dir(d);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn owner_files_round_trip_and_judge_liveness() {
        let me = Owner::me();
        assert_eq!(Owner::parse(&me.text()), Some(me.clone()));
        assert!(!me.is_gone(&me), "this process is alive");
        let other_host = Owner { host: format!("{}-elsewhere", me.host), pid: u32::MAX, ..me.clone() };
        assert!(!other_host.is_gone(&me), "another host's folder is never taken as stale");
        let resumable = Owner { pid: u32::MAX, resume: true, key: "k".into(), ..me.clone() };
        assert!(!resumable.is_gone(&me), "a folder kept for --resume is never stale");
        if Path::new("/proc/self").exists() {
            let dead = Owner { pid: u32::MAX, ..me.clone() };
            assert!(dead.is_gone(&me));
        }
    }

    #[test]
    fn resolve_handles_missing_tails_and_dot_dot() {
        let cwd = std::env::current_dir().unwrap().canonicalize().unwrap();
        assert_eq!(resolve(Path::new(".")).unwrap(), cwd);
        assert_eq!(resolve(Path::new("no-such/../x")).unwrap(), cwd.join("x"));
        assert_eq!(resolve(Path::new("a/b/c")).unwrap(), cwd.join("a/b/c"));
        let up = cwd.parent().map(Path::to_path_buf).unwrap_or(cwd.clone());
        assert_eq!(resolve(Path::new("..")).unwrap(), up);
    }
}

//! Outputs are written to a temporary file next to the target and renamed when complete, so a
//! failed or interrupted run never leaves a partial file under the real name, and no temporary
//! file either: temporaries in progress are removed on error and on SIGINT/SIGTERM. An output is
//! refused when it would replace an input, another output of the same command, or an existing
//! file that is not a regular file (a directory, a device); through a symbolic link, the file it
//! points to is written and the link kept.

use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use anyhow::{bail, Context};

/// Temporary files being written now (removed by the signal handler).
static IN_PROGRESS: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());

fn in_progress() -> std::sync::MutexGuard<'static, Vec<PathBuf>> {
    IN_PROGRESS.lock().unwrap_or_else(|p| p.into_inner())
}

/// Removes the temporaries in progress and exits with 128 + signal on SIGINT or SIGTERM.
pub fn clean_up_on_signals() -> anyhow::Result<()> {
    use signal_hook::consts::{SIGINT, SIGTERM};
    let mut signals = signal_hook::iterator::Signals::new([SIGINT, SIGTERM])
        .context("cannot install the signal handler")?;
    std::thread::spawn(move || {
        if let Some(sig) = signals.forever().next() {
            for p in in_progress().drain(..) {
                let _ = std::fs::remove_file(p);
            }
            std::process::exit(128 + sig);
        }
    });
    Ok(())
}

fn temp_path(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().to_string())
        .unwrap_or_default();
    path.with_file_name(format!(".{name}.{}.tmp", std::process::id()))
}

/// Where an output really goes: the file a symbolic link points to, checked to be a regular
/// file if it exists.
pub fn resolve_output(path: &Path) -> anyhow::Result<PathBuf> {
    let target = match std::fs::symlink_metadata(path) {
        Ok(m) if m.file_type().is_symlink() => std::fs::canonicalize(path).unwrap_or_else(|_| {
            // A dangling link: write where it points.
            std::fs::read_link(path)
                .map(|t| path.parent().unwrap_or(Path::new(".")).join(t))
                .unwrap_or_else(|_| path.to_path_buf())
        }),
        _ => path.to_path_buf(),
    };
    match std::fs::metadata(&target) {
        Ok(m) if !m.is_file() => bail!(
            "{}: exists and is not a regular file ({}); refusing to replace it",
            path.display(),
            if m.is_dir() {
                "a directory"
            } else {
                "a device, FIFO or socket"
            }
        ),
        _ => Ok(target),
    }
}

/// The path an output or input names, made absolute with its links resolved as far as it exists.
fn identity(path: &Path) -> PathBuf {
    if let Ok(p) = std::fs::canonicalize(path) {
        return p;
    }
    let parent = path.parent().filter(|d| !d.as_os_str().is_empty());
    let dir = parent
        .and_then(|d| std::fs::canonicalize(d).ok())
        .or_else(|| {
            std::env::current_dir()
                .ok()
                .map(|c| c.join(parent.unwrap_or(Path::new(""))))
        })
        .unwrap_or_default();
    dir.join(path.file_name().unwrap_or_default())
}

/// Refuses outputs that resolve to one of the inputs or to each other, and outputs that exist
/// and are not regular files. Names the user's paths.
pub fn check_outputs(inputs: &[&Path], outputs: &[(&str, &Path)]) -> anyhow::Result<()> {
    let ins: Vec<PathBuf> = inputs.iter().map(|p| identity(p)).collect();
    let mut seen: Vec<(&str, &Path, PathBuf)> = Vec::new();
    for &(flag, out) in outputs {
        let target = identity(&resolve_output(out)?);
        if let Some(i) = ins.iter().position(|p| *p == target) {
            bail!(
                "{flag} {}: is the input {}; refusing to overwrite an input",
                out.display(),
                inputs[i].display()
            );
        }
        if let Some((other, p, _)) = seen.iter().find(|(_, _, t)| *t == target) {
            bail!(
                "{flag} {} and {other} {}: the same file; give each output its own",
                out.display(),
                p.display()
            );
        }
        seen.push((flag, out, target));
    }
    Ok(())
}

/// An output being written under a temporary name: [`AtomicFile::commit`] renames it into
/// place; dropped without a commit (an error, a panic), the temporary is removed.
pub struct AtomicFile {
    /// The user's name for the output (for messages).
    path: PathBuf,
    target: PathBuf,
    tmp: PathBuf,
    committed: bool,
}

impl AtomicFile {
    /// Creates the temporary next to `path`'s target (and the target's directory); returns the
    /// guard and the writer to fill.
    pub fn create(path: &Path) -> anyhow::Result<(Self, BufWriter<File>)> {
        let target = resolve_output(path)?;
        if let Some(dir) = target.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).with_context(|| {
                format!(
                    "{}: cannot create directory {}",
                    path.display(),
                    dir.display()
                )
            })?;
        }
        let tmp = temp_path(&target);
        let file = File::create(&tmp)
            .with_context(|| format!("{}: cannot create the file", path.display()))?;
        in_progress().push(tmp.clone());
        let guard = AtomicFile {
            path: path.to_path_buf(),
            target,
            tmp,
            committed: false,
        };
        Ok((guard, BufWriter::new(file)))
    }

    /// Flushes `w` (the writer [`Self::create`] gave) and renames the file into place.
    pub fn commit(mut self, mut w: BufWriter<File>) -> anyhow::Result<()> {
        use std::io::Write;
        w.flush()
            .with_context(|| format!("{}: cannot write", self.path.display()))?;
        drop(w);
        std::fs::rename(&self.tmp, &self.target).with_context(|| {
            format!(
                "{}: cannot put the finished file in place",
                self.path.display()
            )
        })?;
        self.committed = true;
        in_progress().retain(|p| *p != self.tmp);
        Ok(())
    }
}

impl Drop for AtomicFile {
    fn drop(&mut self) {
        if !self.committed {
            let _ = std::fs::remove_file(&self.tmp);
            in_progress().retain(|p| *p != self.tmp);
        }
    }
}

/// Writes `path` through `f` atomically.
pub fn write_atomic<T>(
    path: &Path,
    f: impl FnOnce(&mut BufWriter<File>) -> anyhow::Result<T>,
) -> anyhow::Result<T> {
    let (file, mut w) = AtomicFile::create(path)?;
    let value = f(&mut w)?;
    file.commit(w)?;
    Ok(value)
}

/// Writes a text file atomically.
pub fn write_text(path: &Path, text: &str) -> anyhow::Result<()> {
    write_atomic(path, |w| {
        use std::io::Write;
        w.write_all(text.as_bytes())
            .with_context(|| format!("{}: cannot write", path.display()))
    })
}

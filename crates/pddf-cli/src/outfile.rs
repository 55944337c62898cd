//! Output files that never destroy an input and are never left half-written.
//!
//! Three rules, for every command:
//! - **Inputs are sacred.** [`check_outputs`] refuses, before anything is opened for
//!   writing, an output that is the same file as an input (the same path once resolved,
//!   or the same inode through a link) or the same file as another output.
//! - **Whole files appear whole.** [`AtomicFile`] writes to a hidden temporary file beside
//!   the destination and renames it over the destination only on [`AtomicFile::commit`];
//!   a failed or killed run leaves the previous file as it was. Destinations that are not
//!   regular files (`/dev/stdout`, a pipe, a device) are written directly.
//! - **Streams are whole lines.** [`LineFile`] (bearings, `--follow` estimates, which other
//!   programs read while they grow) is written in place, only ever up to the end of a line,
//!   flushed at least once a second and on request; after a failed write (a full disk) the
//!   file is cut back to its last whole line.
//!
//! Every error names the file.

use anyhow::{Context, Result, bail};
use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// The identity of an existing file: device and inode.
fn inode(p: &Path) -> Option<(u64, u64)> {
    use std::os::unix::fs::MetadataExt;
    std::fs::metadata(p).ok().map(|m| (m.dev(), m.ino()))
}

/// `p` made absolute with its directory resolved (the file itself need not exist).
fn resolved(p: &Path) -> PathBuf {
    if let Ok(c) = std::fs::canonicalize(p) {
        return c;
    }
    let dir = p.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new("."));
    match (std::fs::canonicalize(dir), p.file_name()) {
        (Ok(d), Some(n)) => d.join(n),
        _ => p.to_path_buf(),
    }
}

/// True for paths that are not files on disk: `-` (standard input or output).
fn is_stdio(p: &Path) -> bool {
    p == Path::new("-")
}

/// Refuses any output that is the same file as an input, or as another output (by
/// resolved path or by inode), before anything is written. `inputs` and `outputs` pair a
/// path with the option or role that named it, for the message.
pub fn check_outputs(inputs: &[(&Path, &str)], outputs: &[(&Path, &str)]) -> Result<()> {
    let same = |a: &Path, b: &Path| -> bool {
        if is_stdio(a) || is_stdio(b) {
            return false;
        }
        if resolved(a) == resolved(b) {
            return true;
        }
        matches!((inode(a), inode(b)), (Some(x), Some(y)) if x == y)
    };
    for (i, (o, what)) in outputs.iter().enumerate() {
        for (inp, role) in inputs {
            if same(o, inp) {
                bail!(
                    "{what} {} is the same file as the {role} {}: refusing to overwrite an input; name another output",
                    o.display(),
                    inp.display()
                );
            }
        }
        for (o2, what2) in &outputs[..i] {
            if same(o, o2) {
                bail!("{what} and {what2} both name {}: give each output a file of its own", o.display());
            }
        }
    }
    Ok(())
}

/// Checks that an output's folder exists and can be written to, so that a long run does
/// not fail at its very end.
pub fn check_writable(p: &Path, what: &str) -> Result<()> {
    if is_stdio(p) {
        return Ok(());
    }
    if let Ok(m) = std::fs::metadata(p)
        && m.is_dir()
    {
        bail!("{what} {} is a folder, not a file", p.display());
    }
    let dir = p.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new("."));
    match std::fs::metadata(dir) {
        Ok(m) if m.is_dir() => {}
        Ok(_) => bail!("{what} {}: {} is not a folder", p.display(), dir.display()),
        Err(_) => bail!("{what} {}: the folder {} does not exist", p.display(), dir.display()),
    }
    if inode(p).is_some_and(|_| !std::fs::metadata(p).map(|m| m.is_file()).unwrap_or(true)) {
        return Ok(()); // a device or pipe: written directly
    }
    tempfile::Builder::new()
        .prefix(".pddf-probe-")
        .tempfile_in(dir)
        .map(drop)
        .with_context(|| format!("{what} {}: cannot write in the folder {}", p.display(), dir.display()))
}

/// A file written beside its destination and renamed over it when complete.
pub struct AtomicFile {
    dest: PathBuf,
    inner: Inner,
}

enum Inner {
    Temp(std::io::BufWriter<tempfile::NamedTempFile>),
    Direct(std::io::BufWriter<File>),
    Stdout(std::io::BufWriter<std::io::Stdout>),
}

impl AtomicFile {
    /// Starts writing `dest` (`-` is standard output).
    pub fn create(dest: &Path) -> Result<AtomicFile> {
        let inner = if is_stdio(dest) {
            Inner::Stdout(std::io::BufWriter::new(std::io::stdout()))
        } else if std::fs::metadata(dest).is_ok_and(|m| !m.is_file() && !m.is_dir()) {
            let f = std::fs::OpenOptions::new()
                .write(true)
                .open(dest)
                .with_context(|| format!("cannot open {} for writing", dest.display()))?;
            Inner::Direct(std::io::BufWriter::new(f))
        } else {
            let dir = dest.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new("."));
            let name = dest.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
            let t =
                tempfile::Builder::new().prefix(&format!(".{name}.")).suffix(".part").tempfile_in(dir).with_context(
                    || format!("cannot create {} (a temporary file in {})", dest.display(), dir.display()),
                )?;
            Inner::Temp(std::io::BufWriter::with_capacity(1 << 16, t))
        };
        Ok(AtomicFile { dest: dest.to_path_buf(), inner })
    }

    /// Finishes the file: flushed to disk, then renamed over the destination.
    pub fn commit(self) -> Result<()> {
        let dest = self.dest;
        let ctx = || format!("writing {}", dest.display());
        match self.inner {
            Inner::Temp(w) => {
                let t = w.into_inner().map_err(|e| e.into_error()).with_context(ctx)?;
                t.as_file().sync_all().with_context(ctx)?;
                // Keep the permissions an ordinary `create` would give (not 0600).
                let _ = std::fs::set_permissions(t.path(), default_permissions());
                t.persist(&dest).map_err(|e| e.error).with_context(ctx)?;
            }
            Inner::Direct(mut w) => w.flush().with_context(ctx)?,
            Inner::Stdout(mut w) => w.flush().with_context(ctx)?,
        }
        Ok(())
    }
}

fn default_permissions() -> std::fs::Permissions {
    use std::os::unix::fs::PermissionsExt;
    std::fs::Permissions::from_mode(0o644)
}

impl Write for AtomicFile {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let r = match &mut self.inner {
            Inner::Temp(w) => w.write(buf),
            Inner::Direct(w) => w.write(buf),
            Inner::Stdout(w) => w.write(buf),
        };
        r.map_err(|e| named(&self.dest, e))
    }
    fn flush(&mut self) -> std::io::Result<()> {
        let r = match &mut self.inner {
            Inner::Temp(w) => w.flush(),
            Inner::Direct(w) => w.flush(),
            Inner::Stdout(w) => w.flush(),
        };
        r.map_err(|e| named(&self.dest, e))
    }
}

/// An I/O error that names its file (kept of the same kind, so a broken pipe stays one).
fn named(p: &Path, e: std::io::Error) -> std::io::Error {
    std::io::Error::new(e.kind(), format!("{}: {e}", p.display()))
}

/// Writes `dest` whole, or not at all, through `f`.
pub fn write_with(dest: &Path, f: &dyn Fn(&mut dyn Write) -> std::io::Result<()>) -> Result<()> {
    let mut w = AtomicFile::create(dest)?;
    f(&mut w)?; // (its errors name the file)
    w.commit()
}

/// Writes `bytes` to `dest` whole, or not at all.
pub fn write_atomic(dest: &Path, bytes: &[u8]) -> Result<()> {
    write_with(dest, &|w| w.write_all(bytes))
}

/// Makes `dest` by a writer that needs a path of its own (an image encoder): `make` writes
/// a temporary file beside `dest` (with `dest`'s extension, which picks the format), which
/// is then renamed over `dest`; on failure `dest` is left as it was.
pub fn replace_with(dest: &Path, make: impl FnOnce(&Path) -> Result<()>) -> Result<()> {
    let dir = dest.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let name = dest.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let ext = dest.extension().map(|e| format!(".{}", e.to_string_lossy())).unwrap_or_default();
    let tmp = tempfile::Builder::new()
        .prefix(&format!(".{name}."))
        .suffix(&ext)
        .tempfile_in(dir)
        .with_context(|| format!("cannot create {} (a temporary file in {})", dest.display(), dir.display()))?
        .into_temp_path();
    make(&tmp)?;
    let _ = std::fs::set_permissions(&tmp, default_permissions());
    tmp.persist(dest).map_err(|e| e.error).with_context(|| format!("writing {}", dest.display()))
}

/// A streaming text output written in place, whole lines only: bytes wait in memory up to
/// the last newline, go out at [`flush`](Write::flush), when a second has passed, or when
/// 256 KiB are waiting; a failed write cuts the file back to its last whole line.
pub struct LineFile {
    path: PathBuf,
    out: Sink,
    buf: Vec<u8>,
    good_len: u64,
    last_flush: Instant,
}

enum Sink {
    File(File),
    Stdout(std::io::Stdout),
}

impl LineFile {
    /// Creates (truncates) `path`, or standard output for `None` or `-`.
    pub fn create(path: Option<&Path>) -> Result<LineFile> {
        let (path, out) = match path {
            Some(p) if !is_stdio(p) => (
                p.to_path_buf(),
                Sink::File(File::create(p).with_context(|| format!("cannot create {}", p.display()))?),
            ),
            _ => (PathBuf::from("standard output"), Sink::Stdout(std::io::stdout())),
        };
        Ok(LineFile { path, out, buf: Vec::with_capacity(1 << 16), good_len: 0, last_flush: Instant::now() })
    }

    fn flush_lines(&mut self) -> std::io::Result<()> {
        let Some(end) = self.buf.iter().rposition(|&b| b == b'\n').map(|i| i + 1) else { return Ok(()) };
        let r = match &mut self.out {
            Sink::File(f) => f.write_all(&self.buf[..end]),
            Sink::Stdout(s) => s.write_all(&self.buf[..end]).and_then(|_| s.flush()),
        };
        self.last_flush = Instant::now();
        match r {
            Ok(()) => {
                self.good_len += end as u64;
                self.buf.drain(..end);
                Ok(())
            }
            Err(e) => {
                if let Sink::File(f) = &self.out {
                    let _ = f.set_len(self.good_len);
                }
                Err(named(&self.path, e))
            }
        }
    }
}

impl Write for LineFile {
    fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
        self.buf.extend_from_slice(b);
        if self.buf.len() >= 1 << 18 || self.last_flush.elapsed() >= Duration::from_secs(1) {
            self.flush_lines()?;
        }
        Ok(b.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.flush_lines()
    }
}

impl Drop for LineFile {
    fn drop(&mut self) {
        let _ = self.flush_lines();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_file_by_path_and_by_link() {
        let d = tempfile::tempdir().unwrap();
        let a = d.path().join("a.csv");
        std::fs::write(&a, "x").unwrap();
        let link = d.path().join("l.csv");
        std::fs::hard_link(&a, &link).unwrap();
        let dotted = d.path().join(".").join("a.csv");
        for o in [&a, &link, &dotted] {
            let e = check_outputs(&[(&a, "bearings")], &[(o, "--output")]).unwrap_err().to_string();
            assert!(e.contains("same file") && e.contains("a.csv"), "{e}");
        }
        let b = d.path().join("b.csv");
        assert!(check_outputs(&[(&a, "bearings")], &[(&b, "--output")]).is_ok());
        let e = check_outputs(&[], &[(&b, "--output"), (&b, "--pulses")]).unwrap_err().to_string();
        assert!(e.contains("--pulses") && e.contains("--output"), "{e}");
        assert!(check_outputs(&[(Path::new("-"), "input")], &[(Path::new("-"), "--output")]).is_ok());
    }

    #[test]
    fn atomic_file_keeps_the_old_one_until_commit() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("e.csv");
        std::fs::write(&p, "good\n").unwrap();
        {
            let mut f = AtomicFile::create(&p).unwrap();
            f.write_all(b"half").unwrap();
            // dropped without commit: a failed run
        }
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "good\n");
        let mut f = AtomicFile::create(&p).unwrap();
        f.write_all(b"new\n").unwrap();
        f.commit().unwrap();
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "new\n");
        // No temporary file is left behind either way.
        assert_eq!(std::fs::read_dir(d.path()).unwrap().count(), 1);
    }

    #[test]
    fn full_disk_names_the_file_and_leaves_whole_lines() {
        // /dev/full refuses every write with ENOSPC.
        let p = Path::new("/dev/full");
        if !p.exists() {
            return;
        }
        let mut f = LineFile::create(Some(p)).unwrap();
        f.write_all(b"a,b\n1,2").unwrap();
        let e = f.flush().unwrap_err().to_string();
        assert!(e.contains("/dev/full"), "{e}");
        let e = write_atomic(p, b"x").unwrap_err();
        assert!(format!("{e:#}").contains("/dev/full"), "{e:#}");
    }

    #[test]
    fn line_file_writes_only_whole_lines() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("s.csv");
        let mut f = LineFile::create(Some(&p)).unwrap();
        f.write_all(b"h\n1,2\n3,").unwrap();
        f.flush().unwrap();
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "h\n1,2\n");
        f.write_all(b"4\n").unwrap();
        drop(f);
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "h\n1,2\n3,4\n");
    }

    #[test]
    fn writable_folders() {
        let d = tempfile::tempdir().unwrap();
        assert!(check_writable(&d.path().join("m.png"), "--map").is_ok());
        let e = check_writable(&d.path().join("nope/m.png"), "--map").unwrap_err().to_string();
        assert!(e.contains("--map") && e.contains("does not exist"), "{e}");
        let e = check_writable(d.path(), "--map").unwrap_err().to_string();
        assert!(e.contains("folder"), "{e}");
    }
}

//! Reading input files safely: only regular files, and never more bytes
//! than a limit, so that a FIFO, a device such as `/dev/zero` or a folder
//! gets a clear error instead of a hang or an exhausted allocator.

use std::io::Read;
use std::path::Path;

/// The largest strand or mesh file read (16 GiB): beyond any real groom.
pub const MAX_FILE_BYTES: u64 = 16 << 30;

/// Why an input file was not read.
#[derive(Debug)]
#[non_exhaustive]
pub enum FileError {
    /// It is not a regular file: what it is instead.
    NotRegular(&'static str),
    /// It is larger than the reader takes.
    TooLarge {
        /// Its size, bytes.
        bytes: u64,
        /// The limit, bytes.
        limit: u64,
    },
    /// The system could not read it.
    Io(std::io::Error),
    /// There was no memory for its bytes.
    NoMemory(u64),
}

impl std::fmt::Display for FileError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            FileError::NotRegular(what) => write!(f, "cannot read: it is {what}, and only regular files are read"),
            FileError::TooLarge { bytes, limit } => write!(
                f,
                "cannot read: the file has {bytes} bytes, more than the {limit} this reader takes"
            ),
            FileError::Io(e) => write!(f, "cannot read: {e}"),
            FileError::NoMemory(bytes) => write!(f, "cannot read: no memory for its {bytes} bytes"),
        }
    }
}

impl std::error::Error for FileError {}

/// Checks that `path` is a regular file of at most `limit` bytes, for a
/// reader that hands the path on instead of reading it.
pub fn check_regular(path: &Path, limit: u64) -> Result<std::fs::Metadata, FileError> {
    let meta = std::fs::metadata(path).map_err(FileError::Io)?;
    let kind = meta.file_type();
    if !kind.is_file() {
        return Err(FileError::NotRegular(if kind.is_dir() {
            "a folder"
        } else if is_fifo(&kind) {
            "a FIFO (named pipe)"
        } else {
            "not a regular file (a device or socket)"
        }));
    }
    if meta.len() > limit {
        return Err(FileError::TooLarge {
            bytes: meta.len(),
            limit,
        });
    }
    Ok(meta)
}

/// Reads `path` whole, if it is a regular file of at most `limit` bytes.
pub fn read_regular(path: &Path, limit: u64) -> Result<Vec<u8>, FileError> {
    let meta = check_regular(path, limit)?;
    let file = std::fs::File::open(path).map_err(FileError::Io)?;
    let mut bytes = Vec::new();
    bytes
        .try_reserve_exact(meta.len() as usize)
        .map_err(|_| FileError::NoMemory(meta.len()))?;
    // A file that grows while it is read is still cut at the limit.
    file.take(limit + 1).read_to_end(&mut bytes).map_err(FileError::Io)?;
    if bytes.len() as u64 > limit {
        return Err(FileError::TooLarge {
            bytes: bytes.len() as u64,
            limit,
        });
    }
    Ok(bytes)
}

/// Reads `file`, `len` bytes long, in pieces of about `size` bytes, each
/// cut just after a line end (`\n`; the last piece ends where the file
/// does), several at once, and hands each piece to `f` as soon as it is
/// read, with where in the file it starts: the results, in file order.
/// The pieces are the file's bytes in order, every byte in exactly one: a
/// line longer than `size` lies whole in the piece where it starts, which
/// leaves the pieces it runs over empty. The whole file is never held at
/// once.
///
/// Each piece is read from its own offset (`pread`), so the reads, their
/// copies out of the page cache and the work of `f` run in parallel.
pub fn map_line_pieces<T: Send>(
    file: &std::fs::File,
    len: u64,
    size: usize,
    f: impl Fn(u64, &[u8]) -> T + Sync,
) -> std::io::Result<Vec<T>> {
    use rayon::prelude::*;
    let size = size.max(1) as u64;
    let count = len.div_ceil(size).max(1);
    (0..count)
        .into_par_iter()
        .map(|k| {
            let (start, end) = (k * size, ((k + 1) * size).min(len));
            // From the byte before the nominal start, which says whether a
            // line starts there; the piece owns the lines that start in
            // [start, end).
            let from = start.saturating_sub(1);
            let mut bytes = read_at(file, from, end - from)?;
            let first = if k == 0 {
                0
            } else {
                match bytes.iter().position(|&b| b == b'\n') {
                    Some(i) => i + 1,
                    None => return Ok(f(end, &[])), // one line runs over the whole piece
                }
            };
            // On to the end of the line the window's last byte is in.
            let mut at = end;
            while bytes.last().is_some_and(|&b| b != b'\n') && at < len {
                let more = read_at(file, at, (64 << 10).min(len - at))?;
                if more.is_empty() {
                    break;
                }
                at += more.len() as u64;
                let cut = more.iter().position(|&b| b == b'\n').map_or(more.len(), |i| i + 1);
                // A line can be as long as the file: without the memory
                // for it, an error, not an abort.
                bytes.try_reserve(cut).map_err(|_| no_memory())?;
                bytes.extend_from_slice(&more[..cut]);
                if cut < more.len() {
                    break;
                }
            }
            let first = first.min(bytes.len());
            Ok(f(from + first as u64, &bytes[first..]))
        })
        .collect()
}

/// What a piece of a file that does not fit in memory gets.
fn no_memory() -> std::io::Error {
    std::io::Error::new(std::io::ErrorKind::OutOfMemory, "no memory for a piece of it")
}

/// Up to `n` bytes of `file` from `offset` on: fewer only where the file
/// ends first.
fn read_at(file: &std::fs::File, offset: u64, n: u64) -> std::io::Result<Vec<u8>> {
    #[cfg(unix)]
    use std::os::unix::fs::FileExt;
    #[cfg(windows)]
    use std::os::windows::fs::FileExt;
    let read = |buf: &mut [u8], at: u64| {
        #[cfg(unix)]
        return file.read_at(buf, at);
        #[cfg(windows)]
        return file.seek_read(buf, at);
    };
    let mut buf = Vec::new();
    buf.try_reserve_exact(n as usize).map_err(|_| no_memory())?;
    buf.resize(n as usize, 0);
    let mut got = 0;
    while got < buf.len() {
        match read(&mut buf[got..], offset + got as u64) {
            Ok(0) => break,
            Ok(r) => got += r,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    buf.truncate(got);
    Ok(buf)
}

#[cfg(unix)]
fn is_fifo(kind: &std::fs::FileType) -> bool {
    use std::os::unix::fs::FileTypeExt;
    kind.is_fifo()
}

#[cfg(not(unix))]
fn is_fifo(_: &std::fs::FileType) -> bool {
    false
}

/// A path's extension, lower-cased ("" when it has none): what picks a
/// reader when the bytes do not.
pub fn extension(path: &Path) -> String {
    path.extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase()
}

/// `bytes` without a leading UTF-8 byte-order mark, which some Windows
/// tools write before text.
pub fn strip_bom(bytes: &[u8]) -> &[u8] {
    bytes.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn line_pieces_are_the_file_cut_after_line_ends() {
        // Random text with lines from empty to longer than several pieces,
        // with and without a last line end: the pieces, in order, are the
        // file; each starts where a line does and each but the last ends
        // with one's end; and each is handed over with its place.
        let dir = std::env::temp_dir().join(format!("pelt-pieces-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("text");
        let mut seed = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            seed
        };
        for case in 0..40 {
            let len = next() as usize % 400;
            let text: Vec<u8> = (0..len)
                .map(|_| {
                    if next() % (1 + case % 9) as u64 == 0 {
                        b'\n'
                    } else {
                        b'a'
                    }
                })
                .collect();
            std::fs::write(&path, &text).unwrap();
            let file = std::fs::File::open(&path).unwrap();
            for size in [1, 2, 5, 16, 50, 1000] {
                let pieces = map_line_pieces(&file, text.len() as u64, size, |at, b| (at, b.to_vec())).unwrap();
                assert_eq!(
                    pieces.iter().flat_map(|p| p.1.clone()).collect::<Vec<_>>(),
                    text,
                    "{case} {size}"
                );
                let mut at = 0;
                let last = pieces.iter().rposition(|p| !p.1.is_empty());
                for (k, (start, bytes)) in pieces.iter().enumerate() {
                    if bytes.is_empty() {
                        continue;
                    }
                    assert_eq!(*start, at as u64);
                    assert!(
                        at == 0 || text[at - 1] == b'\n',
                        "{case} {size}: a piece starts mid-line"
                    );
                    at += bytes.len();
                    assert!(
                        Some(k) == last || bytes.ends_with(b"\n"),
                        "{case} {size}: a piece ends mid-line"
                    );
                }
            }
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn only_regular_files_within_the_limit_are_read() {
        let dir = std::env::temp_dir().join(format!("pelt-files-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let f = dir.join("a.txt");
        std::fs::write(&f, b"hello").unwrap();
        assert_eq!(read_regular(&f, 5).unwrap(), b"hello");
        assert!(read_regular(&f, 4).unwrap_err().to_string().contains("5 bytes"));
        assert!(read_regular(&dir, 100).unwrap_err().to_string().contains("a folder"));
        #[cfg(unix)]
        {
            let e = read_regular(Path::new("/dev/zero"), 100).unwrap_err().to_string();
            assert!(e.contains("not a regular file"), "{e}");
            let fifo = dir.join("fifo");
            let _ = std::fs::remove_file(&fifo);
            if std::process::Command::new("mkfifo")
                .arg(&fifo)
                .status()
                .is_ok_and(|s| s.success())
            {
                let e = read_regular(&fifo, 100).unwrap_err().to_string();
                assert!(e.contains("FIFO"), "{e}");
            }
        }
        assert!(read_regular(&dir.join("missing"), 100)
            .unwrap_err()
            .to_string()
            .starts_with("cannot read: "));
        std::fs::remove_dir_all(&dir).unwrap();
        assert_eq!(strip_bom(b"\xEF\xBB\xBFv 1"), b"v 1");
        assert_eq!(strip_bom(b"v 1"), b"v 1");
    }
}

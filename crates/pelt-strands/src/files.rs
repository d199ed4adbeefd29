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

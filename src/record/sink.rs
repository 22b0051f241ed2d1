//! The data section's way into the file: past the page cache, where the file system allows it.
//!
//! Recording every step writes gigabytes. Through the page cache each byte costs the kernel a
//! page allocation, a memory-cgroup charge, a copy and later a write-back, all on the cores the
//! engine runs on (docs/recording.md, "Past the page cache"). With direct I/O (`O_DIRECT`,
//! Linux) the device reads the bytes from the writer's own buffer instead.
//!
//! Direct I/O writes whole blocks at block-aligned offsets from block-aligned memory, so the
//! writer stages the bytes in an aligned buffer and keeps the file's last, partial block in
//! it. At the end of each chunk ([`Sink::end_chunk`]) it writes that block padded with zeros,
//! so that what a killed run leaves still holds every complete chunk (followed by fewer than
//! [`BLOCK`] zero bytes, which every stream reader takes for a truncated record), and the next
//! write starts again at that block with its real bytes. [`Sink::finish`] cuts the file to its
//! length.
//!
//! Where direct I/O cannot be had (another operating system, a file system without it, tmpfs,
//! whose pages are the page cache anyway, or a device whose blocks are larger than [`BLOCK`])
//! the sink writes through the page cache ([`Sink::is_direct`] says which it does).

use std::fs::File;
use std::io::{self, BufWriter, Write};

/// The alignment and the unit of a direct write: 4 KiB, the logical block of any common disk
/// and the page of the machines this runs on.
pub(crate) const BLOCK: usize = 4096;

/// The staging buffer: 4 MiB, a few chunks of the default size.
const STAGING_BLOCKS: usize = 1024;

/// A block of the staging buffer: the alignment direct I/O needs, as a type.
#[derive(Clone, Copy)]
#[repr(C, align(4096))]
struct Block([u8; BLOCK]);

// SAFETY: `Block` is a byte array and nothing else: every bit pattern is a valid value, and its
// size equals its alignment, so it has no padding.
unsafe impl bytemuck::Zeroable for Block {}
// SAFETY: as above; `Block` is `Copy` and `repr(C)`.
unsafe impl bytemuck::Pod for Block {}

/// Creates (or truncates) the file at `path` for a [`Sink`]: readable as well as writable, since
/// the sink reads back the file's last partial block before it goes on past the page cache.
pub(crate) fn create(path: &std::path::Path) -> io::Result<File> {
    std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .create(true)
        .truncate(true)
        .open(path)
}

/// The data section's writer.
pub(crate) enum Sink {
    Buffered(BufWriter<File>),
    Direct(Direct),
}

impl Sink {
    /// A sink that goes on writing `file` at `position`, which is its length now: past the page
    /// cache if `direct` and the file system allows it, else through it.
    pub fn open(file: File, position: u64, direct: bool) -> io::Result<Sink> {
        if direct {
            Direct::resume(file, position)
        } else {
            Ok(Sink::buffered(file))
        }
    }

    fn buffered(file: File) -> Sink {
        Sink::Buffered(BufWriter::with_capacity(1 << 16, file))
    }

    /// Whether the bytes bypass the page cache.
    pub fn is_direct(&self) -> bool {
        matches!(self, Sink::Direct(d) if !d.fell_back)
    }

    pub fn write_all(&mut self, bytes: &[u8]) -> io::Result<()> {
        match self {
            Sink::Buffered(out) => out.write_all(bytes),
            Sink::Direct(out) => out.write_all(bytes),
        }
    }

    /// Hands everything written so far to the operating system (the end of a chunk).
    pub fn end_chunk(&mut self) -> io::Result<()> {
        match self {
            Sink::Buffered(out) => out.flush(),
            Sink::Direct(out) => out.write_staged(),
        }
    }

    /// [`end_chunk`](Self::end_chunk), and waits for the bytes to reach the disk.
    pub fn sync(&mut self) -> io::Result<()> {
        self.end_chunk()?;
        self.file().sync_data()
    }

    /// The last bytes are written: cuts the file to its length and syncs it.
    pub fn finish(&mut self) -> io::Result<()> {
        self.end_chunk()?;
        if let Sink::Direct(out) = self {
            out.file.set_len(out.base + out.filled as u64)?;
        }
        self.file().sync_data()
    }

    fn file(&self) -> &File {
        match self {
            Sink::Buffered(out) => out.get_ref(),
            Sink::Direct(out) => &out.file,
        }
    }
}

/// Writes whole aligned blocks from an aligned buffer, the file's last partial block kept in
/// it.
pub(crate) struct Direct {
    file: File,
    staging: Vec<Block>,
    /// The file offset of `staging[0]`, a multiple of [`BLOCK`].
    base: u64,
    /// Bytes staged, from `base` on.
    filled: usize,
    /// Whether staged bytes have not been written yet.
    dirty: bool,
    /// The device refused a direct write: the file descriptor now goes through the page cache.
    fell_back: bool,
}

impl Direct {
    /// Stages the partial block at the end of `file` and switches the file to direct I/O; or a
    /// buffered sink, where that cannot be done.
    fn resume(file: File, position: u64) -> io::Result<Sink> {
        if !direct::worthwhile(&file) {
            return Ok(Sink::buffered(file));
        }
        let out = Direct::staging(file, position, false)?;
        if direct::enable(&out.file).is_err() {
            return Ok(Sink::buffered(out.file));
        }
        Ok(Sink::Direct(out))
    }

    /// The staging state for a file of length `position`, its partial last block read back
    /// through the page cache, where it was just written (a direct read would need a whole
    /// aligned block). `fell_back`: the descriptor goes through the page cache.
    fn staging(file: File, position: u64, fell_back: bool) -> io::Result<Direct> {
        let base = position - position % BLOCK as u64;
        let mut out = Direct {
            file,
            staging: vec![Block([0; BLOCK]); STAGING_BLOCKS],
            base,
            filled: (position - base) as usize,
            dirty: false,
            fell_back,
        };
        let filled = out.filled;
        let bytes: &mut [u8] = bytemuck::cast_slice_mut(&mut out.staging);
        read_exact_at(&out.file, &mut bytes[..filled], base)?;
        Ok(out)
    }

    fn bytes_mut(&mut self) -> &mut [u8] {
        bytemuck::cast_slice_mut(&mut self.staging)
    }

    fn write_all(&mut self, mut bytes: &[u8]) -> io::Result<()> {
        let capacity = STAGING_BLOCKS * BLOCK;
        while !bytes.is_empty() {
            let n = bytes.len().min(capacity - self.filled);
            let at = self.filled;
            self.bytes_mut()[at..at + n].copy_from_slice(&bytes[..n]);
            self.filled += n;
            self.dirty = true;
            bytes = &bytes[n..];
            if self.filled == capacity {
                self.write_staged()?;
            }
        }
        Ok(())
    }

    /// Writes the staged bytes, the last block padded with zeros, and keeps that block (if it
    /// is partial) at the start of the buffer, to be written again with what follows.
    fn write_staged(&mut self) -> io::Result<()> {
        if !self.dirty {
            return Ok(());
        }
        let whole = self.filled / BLOCK;
        let tail = self.filled % BLOCK;
        let blocks = whole + usize::from(tail > 0);
        let filled = self.filled;
        self.bytes_mut()[filled..blocks * BLOCK].fill(0);
        let base = self.base;
        let bytes: &[u8] = bytemuck::cast_slice(&self.staging[..blocks]);
        if let Err(err) = write_all_at(&self.file, bytes, base) {
            // A device whose direct writes need more than 4 KiB alignment: on through the page
            // cache (the padding and the final cut stay, harmless).
            if self.fell_back || err.raw_os_error() != Some(direct::EINVAL) {
                return Err(err);
            }
            direct::disable(&self.file)?;
            self.fell_back = true;
            write_all_at(&self.file, bytes, base)?;
        }
        if tail > 0 {
            self.staging[0] = self.staging[whole];
        }
        self.base += (whole * BLOCK) as u64;
        self.filled = tail;
        self.dirty = false;
        Ok(())
    }
}

#[cfg(unix)]
fn write_all_at(file: &File, bytes: &[u8], offset: u64) -> io::Result<()> {
    std::os::unix::fs::FileExt::write_all_at(file, bytes, offset)
}

#[cfg(unix)]
fn read_exact_at(file: &File, bytes: &mut [u8], offset: u64) -> io::Result<()> {
    std::os::unix::fs::FileExt::read_exact_at(file, bytes, offset)
}

#[cfg(not(unix))]
fn write_all_at(_: &File, _: &[u8], _: u64) -> io::Result<()> {
    unreachable!("direct I/O is only enabled on Linux")
}

#[cfg(not(unix))]
fn read_exact_at(_: &File, _: &mut [u8], _: u64) -> io::Result<()> {
    unreachable!("direct I/O is only enabled on Linux")
}

/// Switching a file descriptor's `O_DIRECT` flag (Linux).
#[cfg(target_os = "linux")]
mod direct {
    use std::fs::File;
    use std::io;
    use std::os::fd::AsRawFd;

    pub const EINVAL: i32 = libc::EINVAL;

    /// tmpfs and ramfs keep the file in the page cache whatever the flag says: direct I/O
    /// would only add the staging copy.
    pub fn worthwhile(file: &File) -> bool {
        // SAFETY: fstatfs writes into the `statfs` it is given and reads the descriptor, which
        // `file` keeps open; a zeroed `statfs` is a valid value of that plain C struct.
        let mut stat: libc::statfs = unsafe { std::mem::zeroed() };
        // SAFETY: as above.
        if unsafe { libc::fstatfs(file.as_raw_fd(), &mut stat) } != 0 {
            return false;
        }
        const RAMFS_MAGIC: i64 = 0x858458f6;
        #[allow(clippy::unnecessary_cast)] // `f_type`'s type differs between libc's targets
        let kind = stat.f_type as i64;
        #[allow(clippy::unnecessary_cast)] // as above
        let tmpfs = libc::TMPFS_MAGIC as i64;
        kind != tmpfs && kind != RAMFS_MAGIC
    }

    pub fn enable(file: &File) -> io::Result<()> {
        set(file, true)
    }

    pub fn disable(file: &File) -> io::Result<()> {
        set(file, false)
    }

    fn set(file: &File, on: bool) -> io::Result<()> {
        let fd = file.as_raw_fd();
        // SAFETY: F_GETFL and F_SETFL read and set the flags of a descriptor `file` keeps open.
        let flags = unsafe { libc::fcntl(fd, libc::F_GETFL) };
        if flags < 0 {
            return Err(io::Error::last_os_error());
        }
        let flags = if on {
            flags | libc::O_DIRECT
        } else {
            flags & !libc::O_DIRECT
        };
        // SAFETY: as above.
        if unsafe { libc::fcntl(fd, libc::F_SETFL, flags) } < 0 {
            return Err(io::Error::last_os_error());
        }
        Ok(())
    }
}

#[cfg(not(target_os = "linux"))]
mod direct {
    use std::fs::File;
    use std::io;

    pub const EINVAL: i32 = 22;

    pub fn worthwhile(_: &File) -> bool {
        false
    }

    pub fn enable(_: &File) -> io::Result<()> {
        Err(io::Error::from(io::ErrorKind::Unsupported))
    }

    pub fn disable(_: &File) -> io::Result<()> {
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write;

    /// Bytes that tell their offsets apart.
    fn pattern(len: usize, seed: u64) -> Vec<u8> {
        let mut x = seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) | 1;
        (0..len)
            .map(|_| {
                x ^= x << 13;
                x ^= x >> 7;
                x ^= x << 17;
                (x >> 24) as u8
            })
            .collect()
    }

    /// Writes a file's start through the page cache, then a sequence of writes and chunk ends
    /// through the sink made by `make`; checks after every chunk end that the file holds what
    /// was written followed by zeros up to its block, and after `finish` exactly what was
    /// written. Returns whether the sink went past the page cache.
    fn write_and_check(start: usize, make: impl Fn(File, u64) -> Sink) -> bool {
        let dir = tempfile::tempdir().expect("temp dir");
        let path = dir.path().join("sink.bin");
        let mut expected = pattern(start, 1);
        let mut file = create(&path).expect("create");
        file.write_all(&expected).expect("header");
        let mut sink = make(file, start as u64);
        let direct = sink.is_direct();
        let staged = matches!(sink, Sink::Direct(_));
        // Small writes, writes across blocks, one that fills the staging buffer more than once,
        // empty chunk ends and two chunk ends in a row.
        let writes: [(usize, bool); 12] = [
            (1, true),
            (4095, false),
            (10, true),
            (0, true),
            (3 * BLOCK, true),
            (STAGING_BLOCKS * BLOCK * 2 + 777, false),
            (5, true),
            (BLOCK - 5, true),
            (1 << 20, false),
            (123, true),
            (9000, false),
            (1, false),
        ];
        for (k, &(len, end)) in writes.iter().enumerate() {
            let bytes = pattern(len, k as u64 + 2);
            sink.write_all(&bytes).expect("write");
            expected.extend_from_slice(&bytes);
            if end {
                sink.end_chunk().expect("end of chunk");
                let on_disk = std::fs::read(&path).expect("read back");
                let blocks = expected.len().div_ceil(BLOCK) * BLOCK;
                assert_eq!(on_disk.len(), if staged { blocks } else { expected.len() });
                assert!(on_disk[..expected.len()] == expected[..], "after write {k}");
                assert!(on_disk[expected.len()..].iter().all(|&b| b == 0));
            }
        }
        sink.finish().expect("finish");
        assert!(std::fs::read(&path).expect("read back") == expected);
        direct
    }

    #[test]
    fn staged_blocks_hold_every_complete_chunk_and_the_file_ends_exact() {
        for start in [0, 1, 100, BLOCK - 1, BLOCK, BLOCK + 1, 3 * BLOCK + 17] {
            // The staging and its padding, whatever the file system.
            write_and_check(start, |file, position| {
                Sink::Direct(Direct::staging(file, position, true).expect("staged"))
            });
            // Through the page cache, and past it where the temporary directory allows.
            assert!(!write_and_check(start, |file, position| {
                Sink::open(file, position, false).expect("open")
            }));
            let direct = write_and_check(start, |file, position| {
                Sink::open(file, position, true).expect("open")
            });
            if start == 0 && !direct {
                eprintln!(
                    "note: {} does not take direct I/O; only the staging was tested",
                    std::env::temp_dir().display()
                );
            }
        }
    }
}

//! A recording written past the page cache (direct I/O, record::sink) is the same file, to the
//! byte, as one written through it, and the recorder says which way it wrote: past the page
//! cache exactly where the file system takes direct writes (probed here with `O_DIRECT` itself,
//! not with polypack's code) and is not tmpfs, whose pages are the page cache.

use polypack::record::synthetic::{Synthetic, write_run};
use polypack::record::{Compression, Recorder, Recording, RecordingInfo, WriterOptions, topic};

/// A finished recording of 9 stages in chunks of at most 16 KiB (so the chunk ends fall at
/// every offset within a block), its bytes and whether it went past the page cache.
fn record(
    dir: &std::path::Path,
    direct_io: bool,
    compression: Compression,
) -> (Vec<u8>, bool, usize) {
    let path = dir.join(format!("direct-{direct_io}.mcap"));
    let info = RecordingInfo {
        scene_name: "direct.toml".to_owned(),
        ..RecordingInfo::default()
    };
    let options = WriterOptions {
        compression,
        chunk_size: 16 << 10,
        workers: 2,
        // Chunks end by size and at stage ends only: the file's bytes are then the same run
        // after run.
        flush_interval: None,
        // A sync every 64 KiB: the direct path's syncs are exercised too.
        sync_interval: Some(64 << 10),
        direct_io,
        ..WriterOptions::default()
    };
    let mut recorder = Recorder::create(&path, &info, options).expect("create");
    let logged = write_run(&mut recorder, &mut Synthetic::new(6, 5, 11), 9, 4).expect("log");
    let stats = recorder.finish().expect("finish");
    let bytes = std::fs::read(&path).expect("read back");
    assert_eq!(stats.file_bytes, bytes.len() as u64, "the file's length");
    let particles = logged.iter().filter(|m| m.0 == topic::PARTICLES).count();
    (bytes, stats.direct_io, particles)
}

/// Whether `dir` takes a 4 KiB `O_DIRECT` write, and is not tmpfs or ramfs (Linux).
#[cfg(target_os = "linux")]
fn takes_direct_writes(dir: &std::path::Path) -> bool {
    use std::os::fd::AsRawFd;
    use std::os::unix::fs::{FileExt, OpenOptionsExt};
    #[repr(C, align(4096))]
    struct Aligned([u8; 4096]);
    let Ok(file) = std::fs::OpenOptions::new()
        .write(true)
        .create(true)
        .truncate(true)
        .custom_flags(libc::O_DIRECT)
        .open(dir.join("probe"))
    else {
        return false;
    };
    let block = Box::new(Aligned([7; 4096]));
    if file.write_all_at(&block.0, 0).is_err() {
        return false;
    }
    // SAFETY: fstatfs fills the zeroed plain C struct it is given from a descriptor `file`
    // keeps open.
    let mut stat: libc::statfs = unsafe { std::mem::zeroed() };
    // SAFETY: as above.
    assert_eq!(unsafe { libc::fstatfs(file.as_raw_fd(), &mut stat) }, 0);
    // `f_type`'s type differs between libc's targets.
    #[allow(clippy::unnecessary_cast)]
    let (kind, tmpfs) = (stat.f_type as i64, libc::TMPFS_MAGIC as i64);
    kind != tmpfs && kind != 0x858458f6
}

#[cfg(not(target_os = "linux"))]
fn takes_direct_writes(_: &std::path::Path) -> bool {
    false
}

#[test]
fn past_the_page_cache_the_file_is_the_same_to_the_byte() {
    let dir = tempfile::tempdir().expect("temp dir");
    let expect_direct = takes_direct_writes(dir.path());
    if !expect_direct {
        eprintln!(
            "note: {} takes no direct writes: both files went through the page cache",
            dir.path().display()
        );
    }
    for compression in [Compression::None, Compression::Zstd { level: -3 }] {
        let (direct, was_direct, logged) = record(dir.path(), true, compression);
        let (buffered, was_buffered_direct, _) = record(dir.path(), false, compression);
        assert!(
            !was_buffered_direct,
            "direct_io = false went past the cache"
        );
        assert_eq!(was_direct, expect_direct, "direct I/O where the probe says");
        assert_eq!(direct.len(), buffered.len(), "{compression:?}: lengths");
        assert!(direct == buffered, "{compression:?}: the same bytes");
        // And it reads back whole.
        let recording = Recording::open(dir.path().join("direct-true.mcap")).expect("open");
        let mut read = 0;
        for frame in recording.frames(&[topic::PARTICLES]) {
            frame.expect("a frame");
            read += 1;
        }
        assert_eq!(read, logged, "particle frames read back");
    }
}

//! The CLI never loses or destroys data: a full disk is an error that publishes nothing, an
//! output folder that overlaps an input is refused, and interrupted or killed runs leave no
//! hidden partial folders behind.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use common::fluxtrack;
use image::{GrayImage, Luma};

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// `n` frames of a noisy square moving right (noise keeps the PNGs from compressing away).
fn write_frames(dir: &Path, n: u32, w: u32, h: u32) {
    fs::create_dir_all(dir).unwrap();
    for i in 0..n {
        let img = GrayImage::from_fn(w, h, |x, y| {
            let inside = (5 * i..5 * i + 24).contains(&x) && (h / 3..h / 3 + 30).contains(&y);
            let noise = (x.wrapping_mul(7919) ^ y.wrapping_mul(104_729) ^ i.wrapping_mul(31)) % 9;
            Luma([if inside { 200 } else { 40 } + noise as u8])
        });
        img.save(dir.join(format!("{:06}.png", i + 1))).unwrap();
    }
}

fn all_files(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    if let Ok(entries) = fs::read_dir(dir) {
        for e in entries {
            let p = e.unwrap().path();
            if p.is_dir() {
                out.extend(all_files(&p));
            } else {
                out.push(p);
            }
        }
    }
    out
}

fn contents(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut v: Vec<_> = all_files(dir)
        .into_iter()
        .map(|p| (p.clone(), fs::read(&p).unwrap()))
        .collect();
    v.sort();
    v
}

/// A tmpfs of `kib` KiB mounted on a fresh folder, unmounted when dropped.
struct SmallDisk {
    dir: tempfile::TempDir,
}

impl SmallDisk {
    fn mount(kib: u32) -> Result<Self, String> {
        let dir = tempfile::tempdir().map_err(|e| e.to_string())?;
        let status = Command::new("mount")
            .args([
                "-t",
                "tmpfs",
                "-o",
                &format!("size={kib}k"),
                "tmpfs",
                s(dir.path()),
            ])
            .stderr(Stdio::null())
            .status()
            .map_err(|e| format!("cannot run mount: {e}"))?;
        if !status.success() {
            return Err("mounting a tmpfs failed (needs root)".into());
        }
        Ok(SmallDisk { dir })
    }

    fn path(&self) -> &Path {
        self.dir.path()
    }
}

impl Drop for SmallDisk {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg(self.dir.path()).status();
    }
}

#[test]
fn a_full_disk_is_an_error_and_publishes_nothing() {
    let disk = match SmallDisk::mount(48) {
        Ok(d) => d,
        Err(why) => {
            eprintln!("skipped: {why}");
            return;
        }
    };
    let tmp = tempfile::tempdir().unwrap();
    let input = tmp.path().join("in");
    write_frames(&input, 40, 320, 240);
    for cmd in ["motion", "track"] {
        let out = disk.path().join(format!("{cmd}-out"));
        let flag = if cmd == "motion" { "--input" } else { "--ir" };
        let r = fluxtrack(&[cmd, flag, s(&input), "--out", s(&out)]);
        let stderr = String::from_utf8_lossy(&r.stderr);
        assert!(
            !r.status.success(),
            "{cmd} on a full disk exited 0: {stderr}"
        );
        assert!(
            stderr.contains(s(disk.path())),
            "{cmd}: the error names no file: {stderr}"
        );
        let left = all_files(&out);
        assert!(
            left.is_empty(),
            "{cmd} left files on the full disk: {left:?}"
        );
        assert!(!out.exists(), "{cmd} left the OUT folder it created");
    }
}

#[test]
fn an_output_folder_that_overlaps_an_input_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let input = tmp.path().join("frames");
    write_frames(&input, 12, 64, 48);
    let nested = tmp.path().join("outer");
    write_frames(&nested.join("ir"), 12, 64, 48);
    let link = tmp.path().join("link");
    std::os::unix::fs::symlink(&input, &link).unwrap();
    let before = contents(tmp.path());
    let cases: Vec<Vec<String>> = vec![
        vec![
            "motion".into(),
            "--input".into(),
            s(&input).into(),
            "--out".into(),
            s(&input).into(),
        ],
        vec![
            "motion".into(),
            "--input".into(),
            s(&input).into(),
            "--out".into(),
            s(&input.join("out")).into(),
        ],
        vec![
            "motion".into(),
            "--input".into(),
            s(&nested.join("ir")).into(),
            "--out".into(),
            s(&nested).into(),
        ],
        vec![
            "motion".into(),
            "--input".into(),
            s(&input).into(),
            "--out".into(),
            s(&link).into(),
        ],
        vec![
            "track".into(),
            "--ir".into(),
            s(&input).into(),
            "--out".into(),
            s(&link.join("x")).into(),
        ],
        vec![
            "track".into(),
            "--ir".into(),
            s(&nested.join("ir")).into(),
            "--rgb".into(),
            s(&input).into(),
            "--out".into(),
            s(&input).into(),
        ],
    ];
    for args in &cases {
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let r = fluxtrack(&args);
        let stderr = String::from_utf8_lossy(&r.stderr);
        assert!(!r.status.success(), "{args:?} was accepted");
        assert!(
            stderr.contains("overlaps the input"),
            "{args:?}: unclear error: {stderr}"
        );
    }
    assert_eq!(contents(tmp.path()), before, "a refused run changed files");
}

fn partial_entries(out: &Path) -> Vec<String> {
    fs::read_dir(out)
        .map(|d| {
            d.map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
                .filter(|n| n.contains(".partial-") || n.contains(".old-"))
                .collect()
        })
        .unwrap_or_default()
}

#[test]
fn stale_partial_folders_of_dead_processes_are_removed() {
    let tmp = tempfile::tempdir().unwrap();
    let input = tmp.path().join("in");
    write_frames(&input, 12, 64, 48);
    let out = tmp.path().join("out");
    // A pid that is certainly dead: a child that has exited and been reaped.
    let dead = Command::new("true").spawn().unwrap();
    let dead_pid = dead.id();
    let mut dead = dead;
    dead.wait().unwrap();
    let stale = out.join(format!(".masks.partial-{dead_pid}"));
    fs::create_dir_all(&stale).unwrap();
    fs::write(stale.join("000001.png"), b"half").unwrap();
    let stale_file = out.join(format!(".tracks.txt.partial-{dead_pid}"));
    fs::write(&stale_file, b"half").unwrap();
    // One of a live process (this test) must be left alone.
    let live = out.join(format!(".motion.partial-{}", std::process::id()));
    fs::create_dir_all(&live).unwrap();
    let r = fluxtrack(&["motion", "--input", s(&input), "--out", s(&out)]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    assert!(!stale.exists(), "the stale partial folder is still there");
    assert!(
        !stale_file.exists(),
        "the stale partial file is still there"
    );
    assert!(live.exists(), "a live process's partial folder was removed");
}

#[test]
fn an_interrupted_run_cleans_up() {
    for signal in ["INT", "TERM"] {
        let tmp = tempfile::tempdir().unwrap();
        let input = tmp.path().join("in");
        write_frames(&input, 400, 320, 240);
        let out = tmp.path().join("out");
        let mut child = Command::new(env!("CARGO_BIN_EXE_fluxtrack"))
            .args([
                "track",
                "--ir",
                s(&input),
                "--out",
                s(&out),
                "--overlays",
                "--threads",
                "1",
            ])
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let start = Instant::now();
        while partial_entries(&out).is_empty() && start.elapsed() < Duration::from_secs(60) {
            std::thread::sleep(Duration::from_millis(20));
        }
        std::thread::sleep(Duration::from_millis(300));
        assert!(
            child.try_wait().unwrap().is_none(),
            "the run ended before it could be interrupted"
        );
        Command::new("kill")
            .args([&format!("-{signal}"), &child.id().to_string()])
            .status()
            .unwrap();
        let r = child.wait_with_output().unwrap();
        assert!(!r.status.success(), "SIG{signal}: the run reported success");
        assert!(
            String::from_utf8_lossy(&r.stderr).contains("interrupted"),
            "SIG{signal}: stderr does not say it was interrupted: {}",
            String::from_utf8_lossy(&r.stderr)
        );
        assert!(
            !out.exists(),
            "SIG{signal}: the OUT folder it created is left: {:?}",
            all_files(&out)
        );
    }
}

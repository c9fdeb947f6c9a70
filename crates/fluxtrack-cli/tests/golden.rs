//! Bit-identity of everything the tool writes: the generator's scenes, and the masks,
//! motion masks, overlays, `tracks.txt` and `events.json` of `fluxtrack track` (and the
//! masks of `fluxtrack motion`) on every generated scene and on the shared recordings.
//! Recorded before the stage-folder restructure; any change of results shows here.
//!
//! Images are compared by their decoded pixels (not the PNG bytes, whose compression may
//! change). The values hold for x86_64 CPUs with FMA; elsewhere the test says so and checks
//! nothing. The shared recordings (`../shared/data`) are skipped, with a message, when absent.
//! To see the current values after an intended change of results, run with
//! `FLUXTRACK_GOLDEN=print`.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::fs;
use std::path::{Path, PathBuf};

use common::{assert_ok, fluxtrack};

const EXPECTED: &[(&str, u64)] = &[
    ("crossing-320x240 synth ir", 0xef11643901c0d1fd),
    ("crossing-320x240 synth rgb", 0x8e23a3f74f6827ed),
    ("crossing-320x240 synth gt_masks", 0xd9a3d63f4a7ffee2),
    ("crossing-320x240 synth gt.txt", 0xdf7672e0ca027d6b),
    ("crossing-320x240 synth seqinfo.ini", 0xf6e97c3b30a41213),
    ("crossing-320x240 track masks", 0x1e525888ca5a6240),
    ("crossing-320x240 track motion", 0x24f98a77e0c93ac2),
    ("crossing-320x240 track overlays", 0x9346b72bd31404cb),
    ("crossing-320x240 track tracks.txt", 0x93603dda4e125f38),
    ("crossing-320x240 track events.json", 0xdc386e22617f49a3),
    ("crossing-320x240 motion", 0x24f98a77e0c93ac2),
    ("side_by_side-320x240 synth ir", 0xbe8f263281eff8c9),
    ("side_by_side-320x240 synth rgb", 0x278b21f875ab0347),
    ("side_by_side-320x240 synth gt_masks", 0x3009788c5b3d0030),
    ("side_by_side-320x240 synth gt.txt", 0x26b106c210dc18d0),
    ("side_by_side-320x240 synth seqinfo.ini", 0x2a1808535d16d51a),
    ("side_by_side-320x240 track masks", 0xc132f5558c0874e1),
    ("side_by_side-320x240 track motion", 0xaf8fac07ca51d38b),
    ("side_by_side-320x240 track overlays", 0xb6cc2fb285e436f2),
    ("side_by_side-320x240 track tracks.txt", 0xbf3c3e02b6641444),
    ("side_by_side-320x240 track events.json", 0x25f78d7a51069b3a),
    ("side_by_side-320x240 motion", 0xaf8fac07ca51d38b),
    ("shadows-320x240 synth ir", 0xefe269674b73a177),
    ("shadows-320x240 synth rgb", 0xad48ecfb3079e46e),
    ("shadows-320x240 synth gt_masks", 0xa19e57c4b8385307),
    ("shadows-320x240 synth gt.txt", 0x279471b48f76cee3),
    ("shadows-320x240 synth seqinfo.ini", 0x367dad59ed331e76),
    ("shadows-320x240 track masks", 0xc03f1d688291aea7),
    ("shadows-320x240 track motion", 0xe15566754b57cd66),
    ("shadows-320x240 track overlays", 0x5d3bad66cbc999ef),
    ("shadows-320x240 track tracks.txt", 0x2488a23dd04e8e36),
    ("shadows-320x240 track events.json", 0x810140e0f18f3d61),
    ("shadows-320x240 motion", 0xe15566754b57cd66),
    ("camouflage-320x240 synth ir", 0x980b81e44774dded),
    ("camouflage-320x240 synth rgb", 0xb24ea5052c6c133d),
    ("camouflage-320x240 synth gt_masks", 0xfe730917a2d54d1b),
    ("camouflage-320x240 synth gt.txt", 0xdcd60d45dc2c6297),
    ("camouflage-320x240 synth seqinfo.ini", 0xdcd2596aa7676bb3),
    ("camouflage-320x240 track masks", 0xe63f19402e8043e0),
    ("camouflage-320x240 track motion", 0x5a3bf890d64ab82c),
    ("camouflage-320x240 track overlays", 0x16f4b75da76aa02a),
    ("camouflage-320x240 track tracks.txt", 0x3631c14c6654fedf),
    ("camouflage-320x240 track events.json", 0x25f78d7a51069b3a),
    ("camouflage-320x240 motion", 0x5a3bf890d64ab82c),
    ("traffic-320x240 synth ir", 0xdf767022820476cf),
    ("traffic-320x240 synth rgb", 0x9a79be3aa7dafd96),
    ("traffic-320x240 synth gt_masks", 0xc64c0880c0c8e327),
    ("traffic-320x240 synth gt.txt", 0x2c5128e239136acb),
    ("traffic-320x240 synth seqinfo.ini", 0xc83941690cacf14a),
    ("traffic-320x240 track masks", 0x1bec9013199c06d2),
    ("traffic-320x240 track motion", 0x0d717c71689ca437),
    ("traffic-320x240 track overlays", 0x11652e9bc1b6321e),
    ("traffic-320x240 track tracks.txt", 0xf19d5aa4e0e6680e),
    ("traffic-320x240 track events.json", 0xf5b06890f6c46f97),
    ("traffic-320x240 motion", 0x0d717c71689ca437),
    ("crossing-640x480 synth ir", 0xaadf7fe17720b819),
    ("crossing-640x480 synth rgb", 0xce2c7c11abd1714c),
    ("crossing-640x480 synth gt_masks", 0x14b948ef0e42380b),
    ("crossing-640x480 synth gt.txt", 0x8143681d1f8135ae),
    ("crossing-640x480 synth seqinfo.ini", 0x84f4369ee67d44cb),
    ("crossing-640x480 track masks", 0x2471b0c864905af1),
    ("crossing-640x480 track motion", 0x99ce7d64cb73742f),
    ("crossing-640x480 track overlays", 0xc50b5bea37da8d06),
    ("crossing-640x480 track tracks.txt", 0xedc23e3227f683a4),
    ("crossing-640x480 track events.json", 0x0e28bc4d1aec79c7),
    ("crossing-640x480 motion", 0x99ce7d64cb73742f),
    ("otcbvs03 track masks", 0x5fba95da70f618ba),
    ("otcbvs03 track motion", 0x2d090c649badf86f),
    ("otcbvs03 track overlays", 0x32147afd53cd44ad),
    ("otcbvs03 track tracks.txt", 0x3dbb0b756e413f65),
    ("otcbvs03 track events.json", 0x25f78d7a51069b3a),
    ("otcbvs03 motion", 0x2d090c649badf86f),
    ("highway track masks", 0x297aa67787b00a70),
    ("highway track motion", 0xe41ba4b641e22b7b),
    ("highway track overlays", 0xe695354cc7fc4e60),
    ("highway track tracks.txt", 0xb598a93966ca09fd),
    ("highway track events.json", 0x63e24ff865e82d58),
    ("highway motion", 0xe41ba4b641e22b7b),
];

const FNV_OFFSET: u64 = 0xcbf2_9ce4_8422_2325;

fn fnv1a(hash: &mut u64, bytes: &[u8]) {
    for &b in bytes {
        *hash ^= u64::from(b);
        *hash = hash.wrapping_mul(0x0000_0100_0000_01b3);
    }
}

fn sorted_files(dir: &Path) -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .collect();
    files.sort();
    files
}

/// Names, sizes, colour types and pixels of every image in `dir`.
fn hash_images(dir: &Path) -> u64 {
    let mut h = FNV_OFFSET;
    for f in sorted_files(dir) {
        let img = image::open(&f).unwrap_or_else(|e| panic!("{}: {e}", f.display()));
        fnv1a(&mut h, f.file_name().unwrap().as_encoded_bytes());
        fnv1a(
            &mut h,
            format!("{}x{} {:?}", img.width(), img.height(), img.color()).as_bytes(),
        );
        fnv1a(&mut h, img.as_bytes());
    }
    h
}

fn hash_file(path: &Path) -> u64 {
    let mut h = FNV_OFFSET;
    fnv1a(
        &mut h,
        &fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display())),
    );
    h
}

/// Runs the binary and requires success.
fn run_ok(args: &[&str]) {
    assert_ok(&fluxtrack(args));
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Tracks `ir` (+ `rgb`) into a fresh folder and records every output.
fn record_track(
    name: &str,
    ir: &Path,
    rgb: Option<&Path>,
    tmp: &Path,
    rows: &mut Vec<(String, u64)>,
) {
    let out = tmp.join(format!("{name}-out"));
    let mut args = vec![
        "track",
        "--ir",
        s(ir),
        "--out",
        s(&out),
        "--overlays",
        "--preset",
        "paper",
    ];
    if let Some(rgb) = rgb {
        args.extend(["--rgb", s(rgb)]);
    }
    run_ok(&args);
    for sub in ["masks", "motion", "overlays"] {
        rows.push((format!("{name} track {sub}"), hash_images(&out.join(sub))));
    }
    for file in ["tracks.txt", "events.json"] {
        rows.push((format!("{name} track {file}"), hash_file(&out.join(file))));
    }
    let mout = tmp.join(format!("{name}-motion"));
    run_ok(&[
        "motion",
        "--input",
        s(ir),
        "--out",
        s(&mout),
        "--preset",
        "paper",
    ]);
    rows.push((format!("{name} motion"), hash_images(&mout.join("motion"))));
}

fn has_fma() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("fma")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

fn shared_data() -> Option<PathBuf> {
    let d = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data");
    d.is_dir().then_some(d)
}

#[test]
fn every_output_is_unchanged() {
    if !has_fma() {
        eprintln!("skipped: the recorded checksums are for x86_64 with FMA");
        return;
    }
    let tmp = tempfile::tempdir().unwrap();
    let tmp = tmp.path();
    let mut rows = Vec::new();
    let scenes = [
        ("crossing", "320x240", "80"),
        ("side_by_side", "320x240", "80"),
        ("shadows", "320x240", "80"),
        ("camouflage", "320x240", "80"),
        ("traffic", "320x240", "80"),
        ("crossing", "640x480", "30"),
    ];
    for (scene, size, frames) in scenes {
        let name = format!("{scene}-{size}");
        let dir = tmp.join(&name);
        run_ok(&[
            "synth",
            scene,
            "--out",
            s(&dir),
            "--frames",
            frames,
            "--size",
            size,
        ]);
        for sub in ["ir", "rgb", "gt_masks"] {
            rows.push((format!("{name} synth {sub}"), hash_images(&dir.join(sub))));
        }
        rows.push((
            format!("{name} synth gt.txt"),
            hash_file(&dir.join("gt/gt.txt")),
        ));
        rows.push((
            format!("{name} synth seqinfo.ini"),
            hash_file(&dir.join("seqinfo.ini")),
        ));
        record_track(
            &name,
            &dir.join("ir"),
            Some(&dir.join("rgb")),
            tmp,
            &mut rows,
        );
    }
    match shared_data() {
        None => eprintln!("shared recordings skipped: ../shared/data is absent"),
        Some(data) => {
            let otcbvs = data.join("otcbvs03_person1");
            record_track(
                "otcbvs03",
                &otcbvs.join("ir"),
                Some(&otcbvs.join("rgb")),
                tmp,
                &mut rows,
            );
            // The first 250 frames of the highway (colour as IR and RGB), through links.
            let highway = tmp.join("highway");
            fs::create_dir(&highway).unwrap();
            for f in sorted_files(&data.join("cdnet_highway_1_900/input"))
                .iter()
                .take(250)
            {
                std::os::unix::fs::symlink(f, highway.join(f.file_name().unwrap())).unwrap();
            }
            record_track("highway", &highway, Some(&highway), tmp, &mut rows);
        }
    }
    let table: String = rows
        .iter()
        .map(|(name, v)| format!("    (\"{name}\", 0x{v:016x}),\n"))
        .collect();
    if std::env::var("FLUXTRACK_GOLDEN").as_deref() == Ok("print") {
        println!("const EXPECTED: &[(&str, u64)] = &[\n{table}];");
    }
    for (name, v) in &rows {
        let want = EXPECTED.iter().find(|(n, _)| n == name);
        assert_eq!(
            want.map(|w| w.1),
            Some(*v),
            "{name} changed; all now:\n{table}"
        );
    }
}

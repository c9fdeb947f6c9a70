//! End-to-end tests of `fluxtrack demo`.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test helpers outside #[test] fns

mod common;

use std::fs;

use common::*;

#[test]
fn demo_writes_report_and_contact_sheet() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("demo");
    let o = fluxtrack(&[
        "demo",
        "--out",
        out.to_str().unwrap(),
        "--frames",
        "20",
        "--size",
        "96x64",
    ]);
    assert_ok(&o);
    let report = out.join("report.html");
    assert!(
        stdout(&o).contains(&report.display().to_string()),
        "{}",
        stdout(&o)
    );
    let html = fs::read_to_string(&report).unwrap();
    for needle in [
        "src=\"contact_sheet.png\"",
        "Recall",
        "Precision",
        "F-measure",
        "TP",
        "n_at",
    ] {
        assert!(html.contains(needle), "{needle} not in the report");
    }
    let sheet = image::open(out.join("contact_sheet.png")).unwrap();
    // 5 columns (IR, trace, FGM, FGR, ground truth) and 6 rows of 96x64 cells with 4 px
    // gaps.
    assert_eq!(sheet.width(), 5 * 96 + 6 * 4);
    assert_eq!(sheet.height(), 6 * 64 + 7 * 4);
    for sub in ["ir", "rgb", "motion", "masks", "overlays", "gt_masks"] {
        let files = names(&out.join(sub));
        assert_eq!(files.len(), 20, "{sub}");
        assert_eq!(files[0], "000000.png");
        assert_eq!(files[19], "000019.png");
    }
    let gt = read_mask(&out.join("gt_masks/000010.png"));
    assert!(gt.pixels().any(|p| p[0] == 255));
    // The demo's ground truth is the generator's CDnet-coded mask.
    assert!(gt.pixels().all(|p| [0, 50, 170, 255].contains(&p[0])));
}

/// The value after `key` in the demo's summary line, e.g. `"FGR "` in "... FGR 0.987; ...".
fn summary_value(stdout: &str, key: &str) -> f64 {
    let rest = &stdout[stdout
        .find(key)
        .unwrap_or_else(|| panic!("{key} not in {stdout}"))
        + key.len()..];
    let end = rest
        .find(|c: char| !(c.is_ascii_digit() || c == '.' || c == '-'))
        .unwrap_or(rest.len());
    rest[..end]
        .parse()
        .unwrap_or_else(|e| panic!("{key}: {e} in {stdout}"))
}

/// The cells of every table of an HTML page (one list per table, header cells excluded).
fn table_cells(html: &str) -> Vec<Vec<String>> {
    html.split("<table>")
        .skip(1)
        .map(|t| {
            let t = &t[..t.find("</table>").unwrap()];
            t.split("<td")
                .skip(1)
                .map(|c| {
                    let c = &c[c.find('>').unwrap() + 1..];
                    c[..c.find("</td>").unwrap()].trim().to_string()
                })
                .collect()
        })
        .collect()
}

#[test]
fn demo_runs_the_whole_system_and_scores_it() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("demo");
    let o = fluxtrack(&[
        "demo",
        "--out",
        out.to_str().unwrap(),
        "--scene",
        "crossing",
        "--frames",
        "90",
        "--size",
        "320x240",
    ]);
    assert_ok(&o);
    let text = stdout(&o);
    // Measured: FGM 0.36 (the flux tensor's blobs are much larger than the objects), FGR
    // 0.99, MOTA 0.98.
    let (fgm, fgr, mota) = (
        summary_value(&text, "FGM "),
        summary_value(&text, "FGR "),
        summary_value(&text, "MOTA "),
    );
    assert!(fgr > 0.9, "{text}");
    assert!(fgm > 0.2 && fgm < fgr, "{text}");
    assert!(mota > 0.9, "{text}");

    let html = fs::read_to_string(out.join("report.html")).unwrap();
    let tables = table_cells(&html);
    // Parameters, mask scores, tracking scores, events, stage times.
    assert_eq!(tables.len(), 5, "{html}");
    for (k, cells) in tables.iter().enumerate() {
        assert!(!cells.is_empty(), "table {k} is empty");
        for c in cells {
            assert!(!c.is_empty() && c != "n/a", "table {k}: cell {c:?}");
        }
    }
    for needle in [
        "FGM",
        "FGR",
        "Recall",
        "Precision",
        "F-measure",
        "MOTA",
        "MOTP",
        "ID switches",
        "greedily",
        "merges",
        "src=\"overlays/",
    ] {
        assert!(html.contains(needle), "{needle} not in the report");
    }
    // The mask table: TP, FP, FN, recall, precision, F of FGM then FGR; the report's F of
    // FGR is the summary's.
    let masks = &tables[1];
    assert_eq!(masks.len(), 14);
    let f_fgr: f64 = masks[13].parse().unwrap();
    assert!((f_fgr - fgr).abs() < 1e-3, "{f_fgr} vs {fgr}");
    // The tracking table: three people, each found; the crossing merges and splits.
    let track = &tables[2];
    let (gt_objects, tracks): (usize, usize) =
        (track[9].parse().unwrap(), track[10].parse().unwrap());
    assert_eq!(gt_objects, 3, "{track:?}");
    assert!((3..=5).contains(&tracks), "{track:?}");
    let events = &tables[3];
    assert!(
        events[3].parse::<usize>().unwrap() >= 1,
        "no merge: {events:?}"
    );
    assert!(
        events[4].parse::<usize>().unwrap() >= 1,
        "no split: {events:?}"
    );

    for sub in ["ir", "rgb", "motion", "masks", "overlays", "gt_masks"] {
        assert_eq!(names(&out.join(sub)).len(), 90, "{sub}");
    }
    let overlay = image::open(out.join("overlays/000045.png")).unwrap();
    assert_eq!((overlay.width(), overlay.height()), (320, 240));
    let rows = mot_rows(&out.join("tracks.txt"));
    assert!(rows.len() > 200, "{} rows", rows.len());
    assert!(rows.iter().all(|r| (1..=90).contains(&r.0)));
    assert!(out.join("events.json").is_file());
}

#[test]
fn demo_rejects_bad_sizes() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("demo");
    let o = fluxtrack(&["demo", "--out", out.to_str().unwrap(), "--size", "0x10"]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("WIDTHxHEIGHT"), "{}", stderr(&o));
    let o = fluxtrack(&["demo", "--out", out.to_str().unwrap(), "--frames", "0"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("--frames"), "{}", stderr(&o));
    assert!(!out.exists());
}

//! Where objects of a generated scene break up: `fragment_diag [scene] [WxH] [config.toml|-]`.
//!
//! Runs the whole pipeline and, for every ground-truth object in every frame where it is
//! mostly visible, counts the pieces it falls into at each stage: 8-connected components of
//! the motion mask `FGM`, regions of `FGR` (after the contour and the shape split) and
//! online track ids. A piece counts when it holds at least DIAG_FRAC (default 0.1) of the object's pixels;
//! DIAG_VERBOSE prints every frame with pieces.
//! Prints, per object, the frames seen and how many of them had more than one piece at each
//! stage, then the ids each object's frames were given.

use std::collections::BTreeMap;

use fluxcore::{ColorView, FrameView, Pipeline, PipelineConfig};
use fluxsynth::{scene, SceneName};
use ndarray::{Array2, ArrayView2, Axis};

/// 8-connected components of `mask`, labels from 1.
fn components(mask: ArrayView2<'_, bool>) -> Array2<u32> {
    let (h, w) = mask.dim();
    let mut lab = Array2::<u32>::zeros((h, w));
    let mut next = 0;
    let mut stack = Vec::new();
    for y in 0..h {
        for x in 0..w {
            if !mask[[y, x]] || lab[[y, x]] != 0 {
                continue;
            }
            next += 1;
            lab[[y, x]] = next;
            stack.push((y, x));
            while let Some((cy, cx)) = stack.pop() {
                for dy in -1i64..=1 {
                    for dx in -1i64..=1 {
                        let (ny, nx) = (cy as i64 + dy, cx as i64 + dx);
                        if ny < 0 || nx < 0 || ny >= h as i64 || nx >= w as i64 {
                            continue;
                        }
                        let (ny, nx) = (ny as usize, nx as usize);
                        if mask[[ny, nx]] && lab[[ny, nx]] == 0 {
                            lab[[ny, nx]] = next;
                            stack.push((ny, nx));
                        }
                    }
                }
            }
        }
    }
    lab
}

/// Labels of `labels` holding at least 10 % of the object's pixels, and the covered fraction.
fn pieces(obj: &[(usize, usize)], labels: ArrayView2<'_, u32>, frac: f64) -> (Vec<u32>, f64) {
    let mut count: BTreeMap<u32, usize> = BTreeMap::new();
    let mut covered = 0;
    for &(y, x) in obj {
        let l = labels[[y, x]];
        if l != 0 {
            *count.entry(l).or_default() += 1;
            covered += 1;
        }
    }
    let n = obj.len().max(1);
    let big = count
        .iter()
        .filter(|(_, &c)| c as f64 >= frac * n as f64)
        .map(|(&l, _)| l)
        .collect();
    (big, covered as f64 / n as f64)
}

#[derive(Default)]
struct Stats {
    class: &'static str,
    frames: usize,
    fgm_split: usize,
    fgr_split: usize,
    id_split: usize,
    fgm_cover: f64,
    ids: BTreeMap<u32, usize>,
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let name: SceneName = args.first().map_or("traffic", |s| s.as_str()).parse()?;
    let size = args.get(1).map_or("320x240", |s| s.as_str());
    let (w, h) = size
        .split_once('x')
        .and_then(|(a, b)| Some((a.parse::<usize>().ok()?, b.parse::<usize>().ok()?)))
        .ok_or("size WxH")?;
    let cfg = match args.get(2).filter(|p| p.as_str() != "-") {
        Some(path) => PipelineConfig::from_toml_str(&std::fs::read_to_string(path)?)?,
        None => PipelineConfig::default(),
    };
    let verbose = std::env::var("DIAG_VERBOSE").is_ok();
    let frac: f64 = std::env::var("DIAG_FRAC")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(0.1);
    let s = scene(name, 120, h, w, 0)?;
    let mut p = Pipeline::new(cfg)?;
    let mut outs = Vec::new();
    for t in 0..s.ir.dim().0 {
        let ir = s.ir.index_axis(Axis(0), t);
        let rgb = s.rgb.index_axis(Axis(0), t);
        if let Some(o) = p.update(FrameView::U8(ir), Some(ColorView::U8(rgb)))? {
            outs.push(o.to_owned());
        }
    }
    let (rest, summary) = p.finish()?;
    outs.extend(rest);
    let mut stats: BTreeMap<u32, Stats> = BTreeMap::new();
    let dump: Vec<usize> = std::env::var("DIAG_DUMP")
        .ok()
        .map(|v| v.split(',').filter_map(|x| x.parse().ok()).collect())
        .unwrap_or_default();
    for o in &outs {
        let t = o.index as usize;
        if let [dt, y0, y1, x0, x1] = dump[..] {
            if dt == t {
                let sym = |v: u32| char::from(if v == 0 { b'.' } else { b'a' + (v % 26) as u8 });
                for y in (y0..y1).step_by(2) {
                    let m: String = (x0..x1)
                        .map(|x| if o.motion[[y, x]] { '#' } else { '.' })
                        .collect();
                    let r: String = (x0..x1).map(|x| sym(o.regions[[y, x]])).collect();
                    let i: String = (x0..x1).map(|x| sym(o.ids[[y, x]])).collect();
                    println!("{m} {r} {i}");
                }
            }
        }
        let fgm = components(o.motion.view());
        let labels = s.labels.index_axis(Axis(0), t);
        for b in s
            .boxes
            .iter()
            .filter(|b| b.frame == t && b.visibility > 0.8)
        {
            let mut obj = Vec::new();
            for y in b.y..b.y + b.h {
                for x in b.x..b.x + b.w {
                    if labels[[y, x]] == b.id {
                        obj.push((y, x));
                    }
                }
            }
            if obj.len() < 20 {
                continue;
            }
            let st = stats.entry(b.id).or_default();
            st.class = b.class.as_str();
            st.frames += 1;
            let (m, cover) = pieces(&obj, fgm.view(), frac);
            let (r, _) = pieces(&obj, o.regions.view(), frac);
            let (i, _) = pieces(&obj, o.ids.view(), frac);
            st.fgm_cover += cover;
            st.fgm_split += usize::from(m.len() > 1);
            st.fgr_split += usize::from(r.len() > 1);
            st.id_split += usize::from(i.len() > 1);
            for id in &i {
                *st.ids.entry(*id).or_default() += 1;
            }
            if verbose && (m.len() > 1 || r.len() > 1 || i.len() > 1) {
                println!(
                    "  t={t} obj {} box {}x{}: fgm {} fgr {} ids {:?} splits {}",
                    b.id,
                    b.w,
                    b.h,
                    m.len(),
                    r.len(),
                    i,
                    o.segment_stats.splits
                );
            }
        }
    }
    println!("{name} {size}");
    println!("obj class       frames fgm>1 fgr>1 ids>1 fgm_cover  online ids (frames)");
    for (id, st) in &stats {
        println!(
            "{id:3} {:10} {:6} {:5} {:5} {:5} {:9.2}  {:?}",
            st.class,
            st.frames,
            st.fgm_split,
            st.fgr_split,
            st.id_split,
            st.fgm_cover / st.frames.max(1) as f64,
            st.ids
        );
    }
    println!(
        "kept trajectories: {:?}",
        summary
            .trajectories
            .iter()
            .map(|t| (t.id, t.observations.len()))
            .collect::<Vec<_>>()
    );
    Ok(())
}

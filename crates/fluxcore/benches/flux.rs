//! Criterion benchmark of the streaming flux tensor at the sizes the issues name.
#![allow(missing_docs)] // criterion_group! generates undocumented items

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use fluxcore::{FluxConfig, FluxTensor, FrameView};
use ndarray::Array3;

/// A textured background with a few moving squares and mild noise: realistic mask density.
fn frames(n: usize, h: usize, w: usize) -> Array3<u8> {
    let mut state = 0x9e3779b97f4a7c15u64;
    Array3::from_shape_fn((n, h, w), |(t, y, x)| {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        let noise = (state % 5) as i32 - 2;
        let bg = 80 + ((x / 7 + y / 5) % 9) as i32 * 6;
        let mut v = bg + noise;
        for k in 0..3 {
            let x0 = (20 + k * w / 3 + 2 * t) % w;
            let y0 = h / 4 + k * h / 6;
            if (x0..x0 + w / 20).contains(&x) && (y0..y0 + h / 8).contains(&y) {
                v += 60;
            }
        }
        v.clamp(0, 255) as u8
    })
}

fn bench_flux(c: &mut Criterion) {
    let mut group = c.benchmark_group("flux_push");
    for &(w, h) in &[(320usize, 240usize), (640, 480), (1920, 1080)] {
        let video = frames(16, h, w);
        let mut ft = match FluxTensor::new(FluxConfig::default()) {
            Ok(ft) => ft,
            Err(e) => panic!("{e}"),
        };
        group.throughput(Throughput::Elements(1));
        group.bench_with_input(
            BenchmarkId::from_parameter(format!("{w}x{h}")),
            &video,
            |b, v| {
                let mut i = 0;
                b.iter(|| {
                    let f = FrameView::U8(v.index_axis(ndarray::Axis(0), i % 16));
                    i += 1;
                    ft.push(f).map(|r| r.map(|r| r.index))
                })
            },
        );
    }
    group.finish();
}

criterion_group!(benches, bench_flux);
criterion_main!(benches);

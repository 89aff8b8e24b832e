//! ARAIM MHSS on one epoch: ten GPS satellites and the clock-prior row, single faults
//! (the default ADD parameters). `cargo bench --bench araim`.

use coastnav_core::integrity::araim::{mhss, AraimConfig, AraimRow, RowKind};
use criterion::{black_box, criterion_group, criterion_main, Criterion};
use nalgebra::Vector4;

/// Azimuth and elevation, deg, of ten satellites, and a post-fit residual, m.
const SKY: [(f64, f64, f64); 10] = [
    (10.0, 80.0, 0.3),
    (45.0, 35.0, -0.8),
    (95.0, 55.0, 0.1),
    (140.0, 15.0, 1.9),
    (185.0, 40.0, -0.4),
    (230.0, 65.0, 0.6),
    (270.0, 20.0, -1.2),
    (310.0, 45.0, 0.2),
    (350.0, 12.0, -0.5),
    (120.0, 30.0, 0.7),
];

fn epoch() -> Vec<AraimRow> {
    let cfg = AraimConfig::default();
    let mut rows: Vec<AraimRow> = SKY
        .iter()
        .enumerate()
        .map(|(i, &(az_deg, el_deg, residual_m))| {
            let (az, el) = (az_deg.to_radians(), el_deg.to_radians());
            // a DO-229-like sigma growing towards the horizon
            let sigma_m = 0.8 + 2.0 * (-el_deg / 15.0).exp();
            AraimRow {
                g_enu: Vector4::new(-el.cos() * az.sin(), -el.cos() * az.cos(), -el.sin(), 1.0),
                sigma_w_m: sigma_m,
                sigma_int_m: sigma_m,
                sigma_acc_m: 2.0 / 3.0 * sigma_m,
                b_nom_m: cfg.b_nom_m,
                residual_m,
                kind: RowKind::Satellite(i as u8 + 1),
            }
        })
        .collect();
    rows.push(AraimRow {
        g_enu: Vector4::new(0.0, 0.0, 0.0, 1.0),
        sigma_w_m: 1.5,
        sigma_int_m: 1.5,
        sigma_acc_m: 1.5,
        b_nom_m: 0.0,
        residual_m: -0.3,
        kind: RowKind::Clock,
    });
    rows
}

fn araim(c: &mut Criterion) {
    let rows = epoch();
    let cfg = AraimConfig::default();
    let out = mhss(&rows, &cfg).unwrap();
    println!("{out:?}");
    c.bench_function("mhss_10sv_clock", |b| {
        b.iter(|| mhss(black_box(&rows), black_box(&cfg)).unwrap())
    });
}

criterion_group!(benches, araim);
criterion_main!(benches);

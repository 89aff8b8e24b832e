//! Replay throughput on the ZIMM day (2880 epochs, RINEX 2.11 + broadcast nav),
//! parsing included, and the engine step alone. `cargo bench`.

use std::path::{Path, PathBuf};

use coastnav_core::config::SolverConfig;
use coastnav_core::engine::Engine;
use coastnav_core::gnss::ephemeris::NavStore;
use coastnav_core::ingest::rinex::nav::read_nav;
use coastnav_core::ingest::rinex::obs::ObsReader;
use coastnav_core::nav::filter::FilterConfig;
use coastnav_core::replay::{Replay, ReplayOptions};
use coastnav_core::schema;
use criterion::{criterion_group, criterion_main, Criterion, Throughput};

fn data(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data").join(rel)
}

/// The ZIMM observations as plain RINEX (the repository keeps them gzipped):
/// decompressed once into target/, so the benchmark times parsing, not gunzip.
fn zimm_obs() -> PathBuf {
    let plain = Path::new(env!("CARGO_MANIFEST_DIR")).join("target/bench-data/zimm0010.21o");
    if !plain.exists() {
        let gz = std::fs::read(data("goGPS_MATLAB/zimm0010.21o.gz")).expect("ZIMM observations");
        std::fs::create_dir_all(plain.parent().unwrap()).unwrap();
        std::fs::write(&plain, coastnav_core::ingest::gzip::gunzip(&gz).unwrap()).unwrap();
    }
    plain
}

fn zimm_replay(c: &mut Criterion) {
    let obs = zimm_obs();
    let nav = vec![data("nav-solutions_data/cbw10010.21n")];
    let opts = ReplayOptions::default();
    let mut g = c.benchmark_group("zimm");
    g.throughput(Throughput::Elements(2880));
    g.sample_size(20);
    g.bench_function("replay_parse_and_solve", |b| {
        b.iter(|| {
            let mut r = Replay::open(&obs, &nav, &opts).unwrap();
            r.run(|_| Ok(())).unwrap().fixes
        })
    });
    g.bench_function("parse_obs_only", |b| b.iter(|| ObsReader::open(&obs).unwrap().count()));
    let epochs: Vec<_> = ObsReader::open(&obs).unwrap().map(Result::unwrap).collect();
    let mut store = NavStore::new();
    let navdata = read_nav(&nav[0]).unwrap();
    for e in navdata.ephemerides {
        store.insert(e);
    }
    store.iono = navdata.iono;
    g.bench_function("engine_step_only", |b| {
        b.iter(|| {
            let mut engine = Engine::default();
            epochs.iter().filter(|o| engine.step(o, &store).fix.is_ok()).count()
        })
    });
    let filter = FilterConfig {
        oscillator: "csac".into(),
        ..Default::default()
    };
    g.bench_function("engine_step_clock_aided", |b| {
        b.iter(|| {
            let mut engine = Engine::from_config(SolverConfig::default(), &filter).unwrap();
            epochs.iter().filter(|o| engine.step(o, &store).fix.is_ok()).count()
        })
    });
    // the ionospheric residual as a field: the low-rank covariance term's cost
    let mut field = SolverConfig::default();
    field.model.error.iono_field = true;
    g.bench_function("engine_step_iono_field", |b| {
        b.iter(|| {
            let mut engine = Engine::new(field);
            epochs.iter().filter(|o| engine.step(o, &store).fix.is_ok()).count()
        })
    });
    g.finish();
    // the filter alone: predict over 1 s and the scalar Joseph updates of one fix
    let mut probe = Engine::new(SolverConfig::default());
    let fix = epochs
        .iter()
        .rev()
        .find_map(|o| probe.step(o, &store).fix.ok())
        .unwrap();
    let osc = coastnav_core::nav::oscillator::Oscillator::preset("csac").unwrap();
    let model = coastnav_core::nav::clock::ClockModel::from_oscillator(&osc);
    let mut f = coastnav_core::nav::filter::ClockFilter::new(model, FilterConfig::default());
    let t0 = epochs[2000].time;
    f.init(&fix, t0);
    let mut k = 0u32;
    c.bench_function(&format!("filter_predict_update_{}_sats", fix.rows.len()), |b| {
        b.iter(|| {
            k += 1;
            let pred = f.predict(&t0.add_s(k as f64)).unwrap();
            f.update(&pred, &fix, None);
        })
    });
}

/// The engine step on epochs with Dopplers (ZIMM's RINEX has no D1, so there the
/// velocity solve stops at once): the first 600 epochs of the shipped static-tcxo
/// session, its ephemerides loaded beforehand.
fn tcxo_steps(c: &mut Criterion) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("replay/static-tcxo.ubx.gz");
    let mut store = NavStore::new();
    let mut epochs = Vec::new();
    for ev in coastnav_core::ingest::recording::UbxFile::open(&path).unwrap() {
        match ev.unwrap() {
            coastnav_core::obs::IngestEvent::Observations(o) if epochs.len() < 600 => epochs.push(*o),
            coastnav_core::obs::IngestEvent::Ephemeris(e) => {
                store.insert(e);
            }
            coastnav_core::obs::IngestEvent::Iono(k) => store.iono = Some(k),
            _ => {}
        }
    }
    let mut g = c.benchmark_group("tcxo");
    g.throughput(Throughput::Elements(epochs.len() as u64));
    g.sample_size(20);
    g.bench_function("engine_step_only", |b| {
        b.iter(|| {
            let mut engine = Engine::default();
            epochs.iter().filter(|o| engine.step(o, &store).fix.is_ok()).count()
        })
    });
    // the velocity solve alone, on the last epoch's fix (its share of the step)
    let mut engine = Engine::default();
    let last = epochs.iter().map(|o| engine.step(o, &store)).last().unwrap();
    let fix = last.fix.unwrap();
    let o = epochs.last().unwrap();
    let prepared: Vec<_> = o
        .sats
        .iter()
        .filter_map(|s| coastnav_core::nav::measurement::prepare(s, &o.time, &store).ok())
        .collect();
    let mut tables = coastnav_core::integrity::raim::RaimTables::new(&SolverConfig::default().raim);
    let model = SolverConfig::default().model.error;
    g.bench_function(format!("velocity_solve_only_{}_sats", fix.rows.len()), |b| {
        b.iter(|| {
            let mut threshold = |dof| tables.threshold(dof);
            coastnav_core::nav::velocity::solve_epoch(Some(&fix), &prepared, &o.sats, &model, None, &mut threshold)
                .is_ok()
        })
    });
    g.finish();
}

/// The JSON writer alone on the ZIMM day's solutions (2880 lines, 1.7 kB each):
/// a fresh `String` per line against the replay's reused buffer.
fn json_lines(c: &mut Criterion) {
    let (obs, nav) = (zimm_obs(), vec![data("nav-solutions_data/cbw10010.21n")]);
    let mut sols = Vec::new();
    Replay::open(&obs, &nav, &ReplayOptions::default())
        .unwrap()
        .run(|s| {
            sols.push(s.clone());
            Ok(())
        })
        .unwrap();
    let mut g = c.benchmark_group("json");
    g.throughput(Throughput::Elements(sols.len() as u64));
    g.sample_size(20);
    g.bench_function("zimm_to_string", |b| {
        b.iter(|| {
            sols.iter()
                .map(|s| schema::to_string(&s.outcome, s.leap_s, s.receiver_fix.as_ref()).len())
                .sum::<usize>()
        })
    });
    let mut buf = Vec::with_capacity(1 << 16);
    g.bench_function("zimm_write_line", |b| {
        b.iter(|| {
            let mut n = 0;
            for s in &sols {
                schema::write_line(&mut buf, &s.outcome, s.leap_s, s.receiver_fix.as_ref());
                n += buf.len();
                buf.clear();
            }
            n
        })
    });
    g.finish();
}

criterion_group!(benches, zimm_replay, tcxo_steps, json_lines);
criterion_main!(benches);

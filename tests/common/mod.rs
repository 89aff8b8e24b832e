//! Helpers shared by the integration tests: data paths and error statistics.
#![allow(dead_code)]

pub mod sp3;

use std::io::Write;
use std::path::PathBuf;
use std::process::{Command, Output};

use coastnav_core::gnss::geodesy::{EnuFrame, Lla};
use nalgebra::Vector3;

/// `tests/data/<rel>`: the recordings shipped with the tests (`tests/data/PROVENANCE.md`).
/// Large text and UBX files are stored gzipped (`NAME.gz`); the readers accept gzip,
/// and [`data_bytes`] gives their plain bytes.
pub fn data(rel: &str) -> PathBuf {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data").join(rel);
    assert!(p.exists(), "test data {} missing from the checkout", p.display());
    p
}

/// The plain bytes of `tests/data/<rel>`: gunzipped when the file name ends in `.gz`
/// (a file stored gzipped here, not one gzipped upstream such as the `.crx.gz`).
pub fn data_bytes(rel: &str) -> Vec<u8> {
    let raw = std::fs::read(data(rel)).unwrap_or_else(|e| panic!("read {rel}: {e}"));
    if rel.ends_with(".gz") && !rel.ends_with(".crx.gz") {
        coastnav_core::ingest::gzip::gunzip(&raw).unwrap_or_else(|e| panic!("gunzip {rel}: {e}"))
    } else {
        raw
    }
}

/// A program the test needs, from PATH. Missing in CI (`CI` set: `.ci/run` installs
/// it) the test fails naming the tool and its Debian package; elsewhere it prints a
/// visible `SKIPPED:` line and the caller skips the part that needs the tool.
pub fn require_tool(test: &str, name: &str, apt_package: &str) -> Option<PathBuf> {
    let found =
        std::env::var_os("PATH").and_then(|p| std::env::split_paths(&p).map(|d| d.join(name)).find(|f| f.is_file()));
    if found.is_none() {
        missing(test, name, apt_package);
    }
    found
}

/// A Python module for the system interpreter (`/usr/bin/python3`), as [`require_tool`]:
/// the interpreter's path when `import module` works there.
pub fn require_python_module(test: &str, module: &str, apt_package: &str) -> Option<PathBuf> {
    let python = PathBuf::from("/usr/bin/python3");
    let ok = Command::new(&python)
        .args(["-c", &format!("import {module}")])
        .output()
        .is_ok_and(|o| o.status.success());
    if !ok {
        missing(test, &format!("python3 module {module}"), apt_package);
    }
    ok.then_some(python)
}

fn missing(test: &str, what: &str, apt_package: &str) {
    assert!(
        std::env::var_os("CI").is_none(),
        "{test}: {what} missing in CI (apt-get install {apt_package}; .ci/run installs it)"
    );
    // straight to the process's stderr: libtest captures `eprintln!` of a passing test
    let _ = writeln!(
        std::io::stderr(),
        "SKIPPED: {test}: {what} not installed (apt-get install {apt_package})"
    );
}

/// Runs the `coastnav` binary with the defaults a user gets: no RUST_LOG from
/// the environment running the tests.
pub fn coastnav(args: &[&dyn AsRef<std::ffi::OsStr>]) -> Output {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_coastnav"));
    for a in args {
        cmd.arg(a);
    }
    cmd.env_remove("RUST_LOG");
    cmd.output().expect("run coastnav")
}

/// The q-quantile (0..1) of `v` (nearest rank, the report's definition).
pub fn quantile(v: &[f64], q: f64) -> f64 {
    coastnav::report::quantile(v, q).expect("no values")
}

/// Horizontal and vertical errors of ECEF points against a reference.
pub fn hv_errors(points: &[Vector3<f64>], reference: Vector3<f64>) -> (Vec<f64>, Vec<f64>) {
    let frame = EnuFrame::at(reference);
    points
        .iter()
        .map(|p| {
            let enu = frame.enu_of_point(p);
            (enu.x.hypot(enu.y), enu.z.abs())
        })
        .unzip()
}

pub fn ecef_of(lat_deg: f64, lon_deg: f64, h_m: f64) -> Vector3<f64> {
    Lla::from_deg(lat_deg, lon_deg, h_m).to_ecef()
}

/// The solver's error model set to the simulator's budget (the shipped scenarios'
/// defaults: SIS 0.5 m, ionospheric residual 1 m vertical, code noise 0.3 m), on
/// raw code: the weights and gains of a receiver tuned to its errors.
pub fn sim_budget_solver() -> coastnav_core::config::SolverConfig {
    let mut s = coastnav_core::config::SolverConfig::default();
    s.model.error.sigma_ura_m = Some(0.5);
    // the simulator's orbit/clock error is the whole 0.5 m: the accuracy model too
    s.model.error.ure_over_ura = 1.0;
    s.model.error.sigma_noise_m = 0.3;
    s.model.error.cno_scaling = false;
    s.model.sigma_iono_vert_m = Some(1.0);
    s.smoothing_window_s = 0.0;
    s
}

/// A shipped scenario's TOML made white: every error source's correlation time one
/// epoch, so that a filter told "white" (error_correlation_s = 0) is exactly right.
pub fn whiten(scenario_toml: &str) -> String {
    scenario_toml
        .replace("sis_tau_s = 600.0", "sis_tau_s = 1.0")
        .replace("iono_tau_s = 300.0", "iono_tau_s = 1.0")
        .replace("tropo_tau_s = 600.0", "tropo_tau_s = 1.0\nmultipath_tau_s = 1.0")
}

/// A UBX byte stream through a session with the given configuration: every
/// epoch's solution.
pub fn run_ubx(
    ubx: &[u8],
    solver: coastnav_core::config::SolverConfig,
    filter: &coastnav_core::nav::filter::FilterConfig,
) -> Vec<coastnav_core::session::Solution> {
    use coastnav_core::engine::Engine;
    use coastnav_core::gnss::ephemeris::NavStore;
    use coastnav_core::ingest::recording::UbxFile;
    use coastnav_core::session::Session;
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("s.ubx");
    std::fs::write(&path, ubx).unwrap();
    let mut session = Session::new(Engine::from_config(solver, filter).unwrap(), NavStore::new());
    let mut out = Vec::new();
    for ev in UbxFile::open(&path).unwrap() {
        out.extend(session.push(ev.unwrap()));
    }
    out.extend(session.finish());
    out
}

/// A recording (UBX, or RINEX with its navigation files) replayed with `opts`:
/// every epoch's solution.
pub fn replay_all(
    obs: &std::path::Path,
    nav: &[PathBuf],
    opts: &coastnav_core::replay::ReplayOptions,
) -> Vec<coastnav_core::session::Solution> {
    let mut r = coastnav_core::replay::Replay::open(obs, nav, opts).unwrap();
    let mut sols = Vec::new();
    r.run(|s| {
        sols.push(s.clone());
        Ok(())
    })
    .unwrap();
    sols
}

/// ETRF2014 -> ITRF2014 at `epoch_yr`: EUREF's transformation (Altamimi, EUREF
/// Technical Note 1, "Relationship and transformation between the International
/// and the European Terrestrial Reference Systems", 2018: ETRF2014 has no
/// translation or scale from ITRF2014, rotation rates 0.085, 0.531, -0.770 mas/yr
/// since 1989.0), X_E = X_I + R_dot (t - 1989) x X_I, inverted to first order.
fn etrf2014_to_itrf2014(x_etrf_m: Vector3<f64>, epoch_yr: f64) -> Vector3<f64> {
    let mas = std::f64::consts::PI / 180.0 / 3600.0 / 1000.0;
    let rate = Vector3::new(0.085, 0.531, -0.770) * mas;
    x_etrf_m - (rate * (epoch_yr - 1989.0)).cross(&x_etrf_m)
}

/// ESBC's antenna reference point in ITRF2014 on its day (2020-06-25, 2020.48):
/// the header's marker is the Danish agency's ETRS89 (ETRF2014) coordinate,
/// 0.75 m from ITRF by then (E +0.56, N +0.50 m), as the day's mean iono-free
/// fix shows with both coastnav and RTKLIB (E +0.45/+0.50, N +0.59/+0.64 m
/// from the header); the antenna reference point is 0.216 m above the marker.
#[allow(dead_code)]
pub fn esbc_arp_m() -> Vector3<f64> {
    let marker_etrf = Vector3::new(3582105.291, 532589.7313, 5232754.8054);
    let marker = etrf2014_to_itrf2014(marker_etrf, 2020.48);
    marker + EnuFrame::at(marker).rot.row(2).transpose() * 0.216
}

/// The real stations with a reference coordinate: (name, observations, navigation,
/// reference ECEF in m). ZIMM: its IGS (CODE) coordinate; ESBC: [`esbc_arp_m`]
/// (tests/data/PROVENANCE.md).
#[allow(dead_code)]
pub fn real_stations() -> [(&'static str, &'static str, &'static str, Vector3<f64>); 2] {
    [
        (
            "ZIMM",
            "goGPS_MATLAB/zimm0010.21o.gz",
            "nav-solutions_data/cbw10010.21n",
            Vector3::new(4_331_296.838, 567_556.163, 4_633_134.116),
        ),
        (
            "ESBC",
            "nav-solutions_data/ESBC00DNK_R_20201770000_01D_30S_MO.crx.gz",
            "nav-solutions_data/ESBC00DNK_R_20201770000_01D_MN.rnx.gz",
            esbc_arp_m(),
        ),
    ]
}

/// RTKLIB's epoch-by-epoch ECEF output (`out-solformat=xyz`) in `rtklib/anchor_pos/`.
pub fn rtklib_pos(name: &str) -> Vec<Vector3<f64>> {
    std::fs::read_to_string(data(&format!("rtklib/anchor_pos/{name}")))
        .unwrap()
        .lines()
        .filter(|l| !l.starts_with('%') && !l.trim().is_empty())
        .map(|l| {
            let v: Vec<f64> = l
                .split_whitespace()
                .skip(2)
                .take(3)
                .map(|x| x.parse().unwrap())
                .collect();
            Vector3::new(v[0], v[1], v[2])
        })
        .collect()
}

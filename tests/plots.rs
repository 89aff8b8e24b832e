//! The pictures of `coastnav::plot` read back: the availability map's coastlines,
//! colour bands and contour levels, the Allan plot's fitted terms and error bars.
//! (The Stanford diagrams' counts are checked against the report in `tests/report.rs`.)

use coastnav::availability::{grid, Point, Tally};
use coastnav::calibrate::{CalibrateOptions, Calibration, ClockSample};
use coastnav::plot;
use coastnav_core::nav::oscillator::Oscillator;
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};

#[path = "common/svg.rs"]
mod svg;

fn tally(samples: usize, available: usize) -> Tally {
    Tally {
        samples,
        available,
        with_pl: samples,
        ..Default::default()
    }
}

#[test]
fn the_map_has_coastlines_bands_and_contours() {
    // 100% everywhere but 90% along 60 S and 99.7% at 50 N 0 E: every contour
    // level crosses the map, and one cell a panel is in the 99.5-99.9% band
    let points: Vec<Point> = grid(10.0)
        .into_iter()
        .map(|(lat_deg, lon_deg)| {
            let t = match (lat_deg, lon_deg) {
                (-60.0, _) => tally(1000, 900),
                (50.0, 0.0) => tally(1000, 997),
                _ => tally(1000, 1000),
            };
            Point {
                lat_deg,
                lon_deg,
                snapshot: t,
                aided: t,
            }
        })
        .collect();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("availability.svg");
    plot::map::world_map(&path, &points, "csac", "lpv-200").unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    let texts = svg::texts(&text);

    // every coastline polyline, in both panels, in its own grey
    let coast = plot::coastline::polylines().len();
    assert!(coast > 100, "{coast}");
    assert_eq!(svg::count(&text, "polyline", r##"stroke="#303030""##), 2 * coast);
    // the contour levels are labelled on the map and named in the legend
    for level in ["95", "99", "99.5", "99.9"] {
        assert!(
            texts.iter().any(|t| t == level),
            "contour {level} unlabelled: {texts:?}"
        );
    }
    assert!(texts.contains(&"at 95, 99, 99.5, 99.9 %".to_string()), "{texts:?}");
    // the colour scale, each band labelled; the 99.5-99.9 band colour only at 50 N 0 E
    // (twice: both panels) and in the bar
    for band in [
        "< 50 %",
        "95 - 99 %",
        "99 - 99.5 %",
        "99.5 - 99.9 %",
        "99.9 - <100 %",
        "100 %",
    ] {
        assert!(texts.contains(&band.to_string()), "{band}: {texts:?}");
    }
    assert_eq!(svg::count(&text, "rect", r##"fill="#ABD9E9""##), 3);
    // degree labels on both axes
    for label in ["0°", "30°E", "60°W", "30°N", "60°S"] {
        assert!(texts.contains(&label.to_string()), "{label}: {texts:?}");
    }
    assert!(texts.contains(&"lpv-200 availability, clock-aided (csac)".to_string()));
}

#[test]
fn the_allan_plot_draws_each_fitted_term_and_the_error_bars() {
    // white FM (sigma_y(1 s) 1e-9) on 1 ns of white phase noise, two hours at 1 s
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let (fm, pm) = (Normal::new(0.0, 1e-9).unwrap(), Normal::new(0.0, 1e-9).unwrap());
    let mut phase_s = 0.0;
    let samples: Vec<ClockSample> = (0..7200)
        .map(|k| {
            phase_s += fm.sample(&mut rng);
            ClockSample {
                time_s: k as f64,
                bias_s: phase_s + pm.sample(&mut rng),
            }
        })
        .collect();
    let cal = Calibration::from_samples(&samples, &CalibrateOptions::default()).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("allan.svg");
    let preset = Oscillator::preset("tcxo-low").unwrap();
    plot::allan::allan(&path, std::path::Path::new("white-fm.ubx"), &cal, Some(&preset)).unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    let texts = svg::texts(&text);

    // h0 = 2 sigma_y(1 s)^2 = 2e-18: resolved, within 15%
    let [_, wfm, _, _] = plot::allan::terms(&cal.fit);
    assert!(wfm.coefficient.resolved(), "{:?}", cal.fit);
    assert!((wfm.coefficient.value / 2e-18 - 1.0).abs() < 0.15, "{:?}", cal.fit);
    // the legend names every term with the fitted value (or its bound) and the sum
    for t in plot::allan::terms(&cal.fit) {
        assert!(
            texts.iter().any(|s| s.starts_with(&format!("{}: ", t.name))),
            "{}: {texts:?}",
            t.name
        );
    }
    let h0 = format!(
        "white FM, h0: {:.2e} +- {:.1e}",
        wfm.coefficient.value, wfm.coefficient.std_err
    );
    assert!(texts.contains(&h0), "{h0}: {texts:?}");
    assert!(texts.contains(&"sum of the fitted terms".to_string()));
    assert!(
        texts.contains(&"preset tcxo-low (h0 2.0e-19, h-1 7.0e-21, h-2 2.0e-20)".to_string()),
        "{texts:?}"
    );
    // one error bar (its dot) a point, and the legend's dot
    assert_eq!(svg::count(&text, "circle", "fill=\"#000000\""), cal.adev.len() + 1);
    assert!(cal.adev.len() >= 8, "{}", cal.adev.len());
}

//! Snapshot weighted least squares: position and receiver clock from one epoch's
//! pseudoranges, by Gauss-Newton on static-size normal equations (no allocation).

use arrayvec::ArrayVec;
use nalgebra::{Matrix3, Matrix4, Vector3, Vector4};

use super::measurement::{atmosphere, linearise, Atmosphere, ModelConfig, Prepared, Receiver, Row, Unused};
use crate::gnss::corrections::KlobucharParams;
use crate::gnss::time::GpsTime;
use crate::obs::MAX_SV;

/// Convergence: stop when the position/clock step is below this, m (docs/measurement-model.md).
const CONVERGED_M: f64 = 1e-4;
/// Gauss-Newton from the geocentre needs 5-7 steps; more means it is not converging.
const MAX_ITER: usize = 20;
/// The elevation mask applies once a Gauss-Newton step is below this, m.
const MASK_AFTER_M: f64 = 1000.0;
/// Unknowns: x, y, z, c*dt_r.
pub const NUNK: usize = 4;

/// Why an epoch has no fix.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum NoFix {
    #[error("too few satellites: {0} usable, 4 needed")]
    TooFewSatellites(usize),
    #[error("singular geometry")]
    Singular,
    #[error("no convergence after {MAX_ITER} iterations")]
    NotConverged,
    #[error("poor geometry: GDOP {0:.1} above {1:.1}")]
    PoorGeometry(f64, f64),
}

/// Dilutions of precision in the local frame.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct Dop {
    pub gdop: f64,
    pub pdop: f64,
    pub hdop: f64,
    pub vdop: f64,
    pub tdop: f64,
}

/// One converged snapshot solution.
#[derive(Debug, Clone)]
pub struct WlsFix {
    pub ecef_m: Vector3<f64>,
    pub clock_bias_m: f64,
    /// Weighted covariance of [x, y, z, c dt] (ECEF, m^2).
    pub cov: Matrix4<f64>,
    /// Position covariance rotated to east-north-up, m^2.
    pub cov_enu: Matrix3<f64>,
    pub dop: Dop,
    pub iterations: usize,
    /// Final linearisation rows of the used satellites, with post-fit residuals.
    pub rows: ArrayVec<Row, MAX_SV>,
    pub residuals_m: ArrayVec<f64, MAX_SV>,
    pub receiver: Receiver,
    /// Solved with a prior (the filter's predicted clock).
    pub clock_aided: bool,
    /// The satellites' own information about [x, y, z, c dt] at the answer, and its
    /// information vector (the prior left out): what the filter's update uses.
    pub sat_info: Matrix4<f64>,
    pub sat_info_vec: Vector4<f64>,
}

/// The satellites of one epoch: each used row, or why a satellite was left out.
pub type Rejections = ArrayVec<(u8, Unused), MAX_SV>;

/// What the snapshot solve needs of the configuration: the measurement model and
/// the geometry limit (a view of [`crate::config::SolverConfig`]).
#[derive(Debug, Clone, Copy)]
pub struct WlsConfig<'a> {
    pub model: &'a ModelConfig,
    /// Fixes with a larger GDOP are refused.
    pub max_gdop: f64,
}

/// What is known of [x, y, z, c dt] before the satellites speak, as information
/// (inverse covariance, zero where nothing is known) about a mean: with the
/// filter's predicted clock it is the one extra row of clock-aided positioning.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Prior {
    pub mean: Vector4<f64>,
    pub info: Matrix4<f64>,
    /// How many independent rows it adds (1 for the clock alone, 4 with position).
    pub rows: usize,
}

impl Prior {
    /// The clock alone: value (m) and variance (m^2).
    pub fn clock(clock_m: f64, variance_m2: f64) -> Prior {
        let mut info = Matrix4::zeros();
        info[(3, 3)] = 1.0 / variance_m2;
        Prior {
            mean: Vector4::new(0.0, 0.0, 0.0, clock_m),
            info,
            rows: 1,
        }
    }
}

/// Gauss-Newton iteration from `start` = [x, y, z, c dt] (geocentre when unknown),
/// with an optional prior (clock-aided solve).
pub fn solve(
    sats: &[Prepared],
    t_rx: &GpsTime,
    start: Vector4<f64>,
    iono: Option<&KlobucharParams>,
    cfg: WlsConfig<'_>,
    prior: Option<&Prior>,
    rejected: &mut Rejections,
) -> Result<WlsFix, NoFix> {
    let mut x = start;
    let mut atmos = AtmosCache::new(t_rx, iono, cfg);
    // The mask waits until the position is within MASK_AFTER_M: judged from a
    // rough first step, a rising satellite can look below it and cost the fix.
    let mut step_m = if start.xyz().norm() > 0.0 { 0.0 } else { f64::INFINITY };
    let mut reuse_m = ATMOS_REUSE_M;
    for iter in 1..=MAX_ITER {
        let masked = step_m < MASK_AFTER_M;
        atmos.update(sats, &x.xyz(), masked, reuse_m);
        let rows = linearise_all(sats, &x.xyz(), &atmos, rejected);
        if rows.len() + prior.map_or(0, |p| p.rows) < NUNK {
            return Err(NoFix::TooFewSatellites(rows.len()));
        }
        let (mut n, mut b) = normal_equations(&rows, x[3]);
        if let Some(p) = prior {
            n += p.info;
            b += p.info * (p.mean - x);
        }
        let chol = n.cholesky().ok_or(NoFix::Singular)?;
        let dx = chol.solve(&b);
        x += dx;
        step_m = dx.norm();
        if step_m < CONVERGED_M && masked {
            if atmos.distance_m(&(x - dx).xyz()) <= ATMOS_FINAL_M {
                return finish(
                    Converged {
                        x,
                        dx,
                        n,
                        rows,
                        iterations: iter,
                    },
                    &atmos,
                    cfg,
                    prior,
                );
            }
            // converged on an atmosphere from further away: once more, evaluated here,
            // so that the fix does not depend on where the iteration started
            reuse_m = ATMOS_FINAL_M;
        }
    }
    Err(NoFix::NotConverged)
}

/// While iterating, the atmosphere, direction and sigma of every satellite are
/// reused below this change of position (10 m of height moves a low satellite's
/// troposphere by ~3 cm: enough to steer the iteration, not for the answer) ...
const ATMOS_REUSE_M: f64 = 10.0;
/// ... and the converged fix must have them from within this distance, so that
/// it does not depend on where the iteration started (by < 0.2 mm).
const ATMOS_FINAL_M: f64 = 0.05;

/// Per-satellite [`Atmosphere`] of one epoch and where it was computed.
struct AtmosCache<'a> {
    t: &'a GpsTime,
    iono: Option<&'a KlobucharParams>,
    cfg: WlsConfig<'a>,
    at: Option<(Vector3<f64>, bool)>,
    items: ArrayVec<Result<Atmosphere, Unused>, MAX_SV>,
    receiver: Option<Receiver>,
}

impl<'a> AtmosCache<'a> {
    fn new(t: &'a GpsTime, iono: Option<&'a KlobucharParams>, cfg: WlsConfig<'a>) -> Self {
        AtmosCache {
            t,
            iono,
            cfg,
            at: None,
            items: ArrayVec::new(),
            receiver: None,
        }
    }

    /// Recompute at `x` unless the cache is from within `reuse_m` (and the same mask stage).
    fn update(&mut self, sats: &[Prepared], x: &Vector3<f64>, masked: bool, reuse_m: f64) {
        if self.at.is_some_and(|(p, m)| m == masked && (p - x).norm() <= reuse_m) {
            return;
        }
        let rx = Receiver::new(*x, self.t);
        let mask_deg = if masked {
            self.cfg.model.elevation_mask_deg
        } else {
            -90.0
        };
        let model = ModelConfig {
            elevation_mask_deg: mask_deg,
            ..*self.cfg.model
        };
        self.items = sats.iter().map(|p| atmosphere(p, &rx, self.iono, &model)).collect();
        self.at = Some((*x, masked));
        self.receiver = Some(rx);
    }

    /// How far from `x` the cached values were computed, m.
    fn distance_m(&self, x: &Vector3<f64>) -> f64 {
        self.at.map_or(f64::INFINITY, |(p, _)| (p - x).norm())
    }
}

fn linearise_all(
    sats: &[Prepared],
    x: &Vector3<f64>,
    atmos: &AtmosCache,
    rejected: &mut Rejections,
) -> ArrayVec<Row, MAX_SV> {
    rejected.clear();
    let mut rows = ArrayVec::new();
    for (p, a) in sats.iter().zip(&atmos.items) {
        match a {
            Ok(a) => rows.push(linearise(p, x, a)),
            Err(why) => rejected.push((p.prn, *why)),
        }
    }
    rows
}

/// Design row of a pseudorange: d(rho + c dt)/d[x, y, z, c dt].
fn design_row(r: &Row) -> Vector4<f64> {
    Vector4::new(-r.los.x, -r.los.y, -r.los.z, 1.0)
}

/// G^T W G and G^T W (y - c dt), accumulated row by row.
fn normal_equations(rows: &[Row], clock_m: f64) -> (Matrix4<f64>, Vector4<f64>) {
    let mut n = Matrix4::zeros();
    let mut b = Vector4::zeros();
    for r in rows {
        let g = design_row(r);
        let w = 1.0 / (r.sigma_m * r.sigma_m);
        n += g * g.transpose() * w;
        b += g * (w * (r.prefit_m - clock_m));
    }
    (n, b)
}

/// The state of a converged iteration.
struct Converged {
    x: Vector4<f64>,
    /// The last step: the rows were linearised at x - dx.
    dx: Vector4<f64>,
    /// Normal matrix, prior included.
    n: Matrix4<f64>,
    rows: ArrayVec<Row, MAX_SV>,
    iterations: usize,
}

/// Covariances, DOPs and residuals at the converged state: the last rows were
/// linearised a step `dx` (< 0.1 mm) away, so the post-fit residuals are y - G dx.
fn finish(c: Converged, atmos: &AtmosCache, cfg: WlsConfig<'_>, prior: Option<&Prior>) -> Result<WlsFix, NoFix> {
    let Converged {
        x,
        dx,
        n,
        rows,
        iterations,
    } = c;
    let receiver = atmos.receiver.ok_or(NoFix::Singular)?;
    let clock_before = x[3] - dx[3];
    let residuals_m: ArrayVec<f64, MAX_SV> = rows
        .iter()
        .map(|r| r.prefit_m - clock_before - design_row(r).xyz().dot(&dx.xyz()) - dx[3])
        .collect();
    let solved = Solved {
        x,
        n,
        rows,
        residuals_m,
        receiver,
        iterations,
    };
    solved.into_fix(cfg, prior)
}

/// A solution with its rows and post-fit residuals, before the covariances.
struct Solved {
    x: Vector4<f64>,
    /// Normal matrix, prior included.
    n: Matrix4<f64>,
    rows: ArrayVec<Row, MAX_SV>,
    residuals_m: ArrayVec<f64, MAX_SV>,
    receiver: Receiver,
    iterations: usize,
}

impl Solved {
    fn into_fix(self, cfg: WlsConfig<'_>, prior: Option<&Prior>) -> Result<WlsFix, NoFix> {
        let Solved {
            x,
            n,
            rows,
            residuals_m,
            receiver,
            iterations,
        } = self;
        let cov = n.try_inverse().ok_or(NoFix::Singular)?;
        let dop = dops(&rows, &cov, &receiver, prior.is_some()).ok_or(NoFix::Singular)?;
        if dop.gdop.is_nan() || dop.gdop > cfg.max_gdop {
            return Err(NoFix::PoorGeometry(dop.gdop, cfg.max_gdop));
        }
        // what the satellites alone say, in information form, linearised at the answer
        let mut sat_info = Matrix4::zeros();
        let mut sat_info_vec = Vector4::zeros();
        for (r, v) in rows.iter().zip(&residuals_m) {
            let g = design_row(r);
            let w = 1.0 / (r.sigma_m * r.sigma_m);
            sat_info += g * g.transpose() * w;
            sat_info_vec += g * (w * v);
        }
        sat_info_vec += sat_info * x;
        let rot = receiver.enu.rot;
        Ok(WlsFix {
            ecef_m: x.xyz(),
            clock_bias_m: x[3],
            cov,
            cov_enu: rot * cov.fixed_view::<3, 3>(0, 0) * rot.transpose(),
            dop,
            iterations,
            rows,
            residuals_m,
            receiver,
            clock_aided: prior.is_some(),
            sat_info,
            sat_info_vec,
        })
    }
}

impl WlsFix {
    /// The same epoch's fix from the rows `keep` accepts, with or without a prior,
    /// by one linear step from this one: the rows stay linearised here (the step is
    /// metres, so the error of not re-linearising is micrometres). This is how RAIM
    /// tries exclusions and how the snapshot fix is had beside a clock-aided one.
    pub fn refit(
        &self,
        keep: impl Fn(&Row) -> bool,
        prior: Option<&Prior>,
        cfg: WlsConfig<'_>,
    ) -> Result<WlsFix, NoFix> {
        let x0 = Vector4::new(self.ecef_m.x, self.ecef_m.y, self.ecef_m.z, self.clock_bias_m);
        let mut rows = ArrayVec::<Row, MAX_SV>::new();
        let mut resid = ArrayVec::<f64, MAX_SV>::new();
        for (r, v) in self.rows.iter().zip(&self.residuals_m).filter(|(r, _)| keep(r)) {
            rows.push(*r);
            resid.push(*v);
        }
        if rows.len() + prior.map_or(0, |p| p.rows) < NUNK {
            return Err(NoFix::TooFewSatellites(rows.len()));
        }
        let (mut n, mut b) = (Matrix4::zeros(), Vector4::zeros());
        for (r, v) in rows.iter().zip(&resid) {
            let g = design_row(r);
            let w = 1.0 / (r.sigma_m * r.sigma_m);
            n += g * g.transpose() * w;
            b += g * (w * v);
        }
        if let Some(p) = prior {
            n += p.info;
            b += p.info * (p.mean - x0);
        }
        let dx = n.cholesky().ok_or(NoFix::Singular)?.solve(&b);
        let residuals_m = rows
            .iter()
            .zip(&resid)
            .map(|(r, v)| v - design_row(r).dot(&dx))
            .collect();
        let solved = Solved {
            x: x0 + dx,
            n,
            rows,
            residuals_m,
            receiver: self.receiver,
            iterations: self.iterations,
        };
        solved.into_fix(cfg, prior)
    }
}

/// Geometric DOPs of the satellites; with a prior (a clock-aided fix may have only
/// three satellites) the weighted DOPs: the covariance in units of the mean
/// satellite variance.
fn dops(rows: &[Row], cov: &Matrix4<f64>, receiver: &Receiver, aided: bool) -> Option<Dop> {
    let q = if aided {
        let mean_var = rows.iter().map(|r| r.sigma_m * r.sigma_m).sum::<f64>() / rows.len().max(1) as f64;
        cov / mean_var
    } else {
        let mut g = Matrix4::zeros();
        for r in rows {
            let d = design_row(r);
            g += d * d.transpose();
        }
        g.try_inverse()?
    };
    let rot = receiver.enu.rot;
    let q_enu = rot * q.fixed_view::<3, 3>(0, 0) * rot.transpose();
    Some(Dop {
        gdop: q.trace().sqrt(),
        pdop: q_enu.trace().sqrt(),
        hdop: (q_enu[(0, 0)] + q_enu[(1, 1)]).sqrt(),
        vdop: q_enu[(2, 2)].sqrt(),
        tdop: q[(3, 3)].sqrt(),
    })
}

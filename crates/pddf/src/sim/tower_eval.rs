//! Monte Carlo of the tower estimators on simulated networks ([`super::towers`]): for
//! Lenth's MLE and Andrews and pddf's series fit ([`crate::localize::series`]), the
//! median and 90th-percentile error of the fixes, how often a fix's 95 % ellipse holds
//! the animal, and how many groups got no fix.

use super::towers::{TowerScenario, simulate_towers};
use crate::localize::lenth::LenthLoss;
use crate::localize::series::{SeriesConfig, series_fit};
use crate::localize::stations::{FixRow, FixWindow, fix_series};
use crate::localize::{CHI2_2DOF_95, mahalanobis2};

/// A tower estimator by name.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TowerMethod {
    /// Lenth's maximum likelihood, fix by fix.
    LenthMle,
    /// Lenth's Andrews (1.5), fix by fix.
    LenthAndrews,
    /// pddf's series fit (a bias per tower, one σ for the network).
    Series,
}

impl TowerMethod {
    /// Its name in tables.
    pub fn name(self) -> &'static str {
        match self {
            TowerMethod::LenthMle => "mle",
            TowerMethod::LenthAndrews => "andrews",
            TowerMethod::Series => "pddf",
        }
    }
}

/// The fixes of one method over many networks.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TowerSummary {
    /// The method.
    pub method: TowerMethod,
    /// Fixes located.
    pub fixes: usize,
    /// Groups without a fix.
    pub no_fix: usize,
    /// Median error, m.
    pub median_m: f64,
    /// 90th-percentile error, m.
    pub p90_m: f64,
    /// Share of fixes whose 95 % ellipse holds the animal.
    pub coverage: f64,
    /// Median error over the fixes every method located (the fair comparison), m.
    pub common_median_m: f64,
    /// 90th percentile over those, m.
    pub common_p90_m: f64,
}

/// The tower cases `pddf evaluate --towers` and the probe example run: three and four
/// towers, each with 10 % gross errors, five towers without compass biases, and three
/// with half the bearings missing.
pub fn standard_tower_cases() -> Vec<(&'static str, TowerScenario)> {
    vec![
        ("3 towers", TowerScenario::default()),
        ("4 towers", TowerScenario { towers: 4, ..Default::default() }),
        ("3 towers, 10 % gross", TowerScenario { gross_rate: 0.1, ..Default::default() }),
        ("4 towers, 10 % gross", TowerScenario { towers: 4, gross_rate: 0.1, ..Default::default() }),
        ("5 towers, no bias", TowerScenario { towers: 5, bias_sd_deg: 0.0, ..Default::default() }),
        ("3 towers, half missing", TowerScenario { missing_rate: 0.5, ..Default::default() }),
    ]
}

/// The methods, in table order.
pub const TOWER_METHODS: [TowerMethod; 3] = [TowerMethod::LenthMle, TowerMethod::LenthAndrews, TowerMethod::Series];

/// The table of [`evaluate_towers`] over the standard cases, one line per case and method.
pub fn tower_table(seeds: std::ops::Range<u64>) -> crate::Result<String> {
    let mut out = String::from(
        "case                   method   fixes  none  median      p90  coverage  fixes all locate: median / p90\n",
    );
    for (name, sc) in standard_tower_cases() {
        for s in evaluate_towers(&sc, seeds.clone(), &TOWER_METHODS)? {
            out.push_str(&format!(
                "{name:22} {:7} {:5} {:5} {:6.1} m {:6.1} m {:7.1} %  {:6.1} / {:6.1} m\n",
                s.method.name(),
                s.fixes,
                s.no_fix,
                s.median_m,
                s.p90_m,
                100.0 * s.coverage,
                s.common_median_m,
                s.common_p90_m
            ));
        }
    }
    Ok(out)
}

/// Runs `methods` on the networks of `sc` with seeds `seeds`.
pub fn evaluate_towers(
    sc: &TowerScenario,
    seeds: std::ops::Range<u64>,
    methods: &[TowerMethod],
) -> crate::Result<Vec<TowerSummary>> {
    // Per method, per group: the error and whether the ellipse holds the truth.
    let mut all: Vec<Vec<Option<(f64, bool)>>> = vec![Vec::new(); methods.len()];
    for seed in seeds {
        let sv = simulate_towers(&TowerScenario { seed, ..sc.clone() });
        for (m, a) in methods.iter().zip(all.iter_mut()) {
            let (frame, rows): (_, Vec<FixRow>) = match m {
                TowerMethod::LenthMle => fix_series(&sv.stations, &sv.bearings, FixWindow::Auto, LenthLoss::Mle)?,
                TowerMethod::LenthAndrews => {
                    fix_series(&sv.stations, &sv.bearings, FixWindow::Auto, LenthLoss::Andrews(1.5))?
                }
                TowerMethod::Series => {
                    let (f, fit) = series_fit(&sv.stations, &sv.bearings, FixWindow::Auto, &SeriesConfig::default())?;
                    (f, fit.rows)
                }
            };
            // Groups are the fixes that have bearings: matched to the truth by name.
            for r in &rows {
                let t = sv.truth.iter().find(|t| t.fix.to_string() == r.fix);
                a.push(match (&r.result, t) {
                    (Ok(f), Some(t)) => {
                        let (lat, lon) = sv.frame.latlon(t.east_m, t.north_m);
                        let (te, tn) = frame.en(lat, lon);
                        let (dx, dy) = (f.x - te, f.y - tn);
                        Some((dx.hypot(dy), mahalanobis2(&f.cov, dx, dy) <= CHI2_2DOF_95))
                    }
                    _ => None,
                });
            }
        }
    }
    let groups = all.iter().map(Vec::len).min().unwrap_or(0);
    let common: Vec<bool> = (0..groups).map(|i| all.iter().all(|v| v[i].is_some())).collect();
    let quantiles = |mut e: Vec<f64>| {
        e.sort_by(f64::total_cmp);
        let q = |p: f64| e.get(((e.len() as f64 * p) as usize).min(e.len().saturating_sub(1))).copied();
        (q(0.5).unwrap_or(f64::NAN), q(0.9).unwrap_or(f64::NAN))
    };
    Ok(methods
        .iter()
        .zip(&all)
        .map(|(&method, v)| {
            let located: Vec<(f64, bool)> = v.iter().flatten().copied().collect();
            let (median_m, p90_m) = quantiles(located.iter().map(|x| x.0).collect());
            let shared = v.iter().zip(&common).filter(|(_, c)| **c).filter_map(|(x, _)| x.map(|x| x.0)).collect();
            let (common_median_m, common_p90_m) = quantiles(shared);
            TowerSummary {
                method,
                fixes: located.len(),
                no_fix: v.len() - located.len(),
                median_m,
                p90_m,
                coverage: located.iter().filter(|x| x.1).count() as f64 / located.len().max(1) as f64,
                common_median_m,
                common_p90_m,
            }
        })
        .collect())
}

//! Lenth's (1981) worked example, as published: eight bearings, the sixth a gross error,
//! and the MLE, Huber (1.5) and Andrews (1.5) estimates with their standard errors and
//! correlation, with all eight and with the seven others. Estimates to 0.01 in the
//! data's units, standard errors to 10 %; Andrews on all eight resists the gross error.

use pddf::localize::lenth::{LenthLoss, lenth_fix};
use std::path::Path;

fn data(name: &str) -> String {
    std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/lenth-1981").join(name)).unwrap()
}

#[test]
fn lenths_published_answers() {
    let obs: Vec<(f64, f64, f64)> = data("lenth.dat")
        .lines()
        .skip(1)
        .map(|l| {
            let f: Vec<f64> = l.split_whitespace().skip(1).map(|v| v.parse().unwrap()).collect();
            (f[0], f[1], f[2])
        })
        .collect();
    assert_eq!(obs.len(), 8);
    let seven: Vec<(f64, f64, f64)> = obs.iter().enumerate().filter(|(i, _)| *i != 5).map(|(_, o)| *o).collect();
    let mut checked = 0;
    for l in data("lenthresults.dat").lines().skip(1) {
        let f: Vec<&str> = l.split_whitespace().collect();
        let (n, est) = (f[1], f[2]);
        let v: Vec<f64> = f[3..].iter().map(|x| x.parse().unwrap()).collect();
        let (x, y, sex, sey, corr) = (v[0], v[1], v[3], v[4], v[5]);
        let loss = match est {
            "MLE" => LenthLoss::Mle,
            "H-1.5" => LenthLoss::Huber(1.5),
            "A-1.5" => LenthLoss::Andrews(1.5),
            _ => continue, // RMR, JRMR: not Lenth's M-estimators
        };
        let o = if n == "7" { &seven } else { &obs };
        let fix = lenth_fix(o, loss).unwrap();
        let (sx, sy, r) = fix.se_corr();
        eprintln!(
            "{n} {est}: ({:.3}, {:.3}) published ({x}, {y}); se ({sx:.3}, {sy:.3}) published ({sex}, {sey}); corr {r:.3} ({corr})",
            fix.x, fix.y
        );
        assert!((fix.x - x).abs() <= 0.01 && (fix.y - y).abs() <= 0.01, "{n} {est}: ({}, {})", fix.x, fix.y);
        // The issue asks 10 %; they agree to the published digits (under 1 %).
        assert!((sx / sex - 1.0).abs() <= 0.02 && (sy / sey - 1.0).abs() <= 0.02, "{n} {est}: se ({sx}, {sy})");
        assert!((r - corr).abs() <= 0.005, "{n} {est}: corr {r}");
        checked += 1;
    }
    assert_eq!(checked, 6);
    // Andrews on eight lands where the seven good bearings point.
    let a8 = lenth_fix(&obs, LenthLoss::Andrews(1.5)).unwrap();
    let m7 = lenth_fix(&seven, LenthLoss::Mle).unwrap();
    assert!((a8.x - m7.x).hypot(a8.y - m7.y) < 0.05);
}

/// Two parallel bearings do not cross, one bearing is not a fix: said, not a number.
#[test]
fn no_fix_is_said() {
    use pddf::localize::lenth::NoFix;
    assert_eq!(lenth_fix(&[(0.0, 0.0, 45.0)], LenthLoss::Mle), Err(NoFix::TooFew));
    assert_eq!(lenth_fix(&[(0.0, 0.0, 45.0), (1.0, 0.0, 45.0)], LenthLoss::Mle), Err(NoFix::Parallel));
    // Three towers around a point: found exactly.
    let f = lenth_fix(&[(0.0, -10.0, 0.0), (-10.0, 0.0, 90.0), (10.0, 10.0, 225.0)], LenthLoss::Mle).unwrap();
    assert!(f.x.abs() < 1e-9 && f.y.abs() < 1e-9, "{f:?}");
}

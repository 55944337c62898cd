//! Fixed stations (towers) end to end: `pddf simulate survey --towers`, `pddf locate
//! --stations` with its fix series, and `pddf evaluate --towers`.

use assert_cmd::Command;

mod common;

fn pddf() -> Command {
    Command::cargo_bin("pddf").unwrap()
}

/// Towers: `pddf locate --stations S --bearings B` gives one row per fix, located by
/// Lenth's estimators, with a status where there is none (one station only); the track
/// is not needed. Every estimator lands near the truth on good bearings, and a fix with
/// a gross error says so in its ellipse.
#[test]
fn towers_give_a_series_of_fixes() {
    let dir = tempfile::tempdir().unwrap();
    let st = dir.path().join("towers.csv");
    std::fs::write(&st, "station,lat_deg,lon_deg,heading_deg\nT1,52.000,5.000,\nT2,52.010,5.000,\nT3,52.000,5.015,\n")
        .unwrap();
    // The animal at (500 m E, 400 m N) of T1 for fix 1, then (520, 380) for fix 2; a
    // fix 3 from T1 alone. Bearings computed in a flat frame, good to a few metres here.
    let (m_lat, m_lon) = (111_320.0, 111_320.0 * 52f64.to_radians().cos());
    let towers = [(0.0, 0.0), (0.0, 0.010 * m_lat), (0.015 * m_lon, 0.0)];
    let brg = |t: (f64, f64), p: (f64, f64)| (p.0 - t.0).atan2(p.1 - t.1).to_degrees().rem_euclid(360.0);
    let mut b = String::from("timestamp_us,station,bearing_deg,fix\n");
    for (fix, p, noise) in [("1", (500.0, 400.0), [0.5, -0.3, 0.2]), ("2", (520.0, 380.0), [-0.4, 0.6, 40.0])] {
        for (k, t) in towers.iter().enumerate() {
            b.push_str(&format!(
                "{},T{},{:.3},{fix}\n",
                1_765_000_000_000_000i64 + k as i64,
                k + 1,
                brg(*t, p) + noise[k]
            ));
        }
    }
    b.push_str("1765000100000000,T1,40.0,3\n");
    let bp = dir.path().join("b.csv");
    std::fs::write(&bp, b).unwrap();
    let run = |loss: &str| {
        let out = dir.path().join(format!("fix-{loss}.csv"));
        let o = pddf()
            .args(["locate", "--stations"])
            .arg(&st)
            .arg("--bearings")
            .arg(&bp)
            .args(["--loss", loss, "-o"])
            .arg(&out)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        std::fs::read_to_string(out).unwrap()
    };
    for loss in ["mle", "huber", "andrews"] {
        let text = run(loss);
        let rows: Vec<Vec<&str>> = text.lines().skip(1).map(|l| l.split(',').collect()).collect();
        assert!(text.lines().next().unwrap().ends_with(",fix,n_bearings,status"));
        assert_eq!(rows.len(), 3, "{text}");
        assert_eq!((rows[2][9], rows[2][10], rows[2][11]), ("3", "1", "one_station"));
        let (e, n): (f64, f64) = (rows[0][3].parse().unwrap(), rows[0][4].parse().unwrap());
        assert!((e - 500.0).hypot(n - 400.0) < 15.0, "{loss}: fix 1 at ({e}, {n})");
        // Fix 2 has a 40° error at T3: with three lines no estimator can tell which is
        // wrong (Lenth's eight-bearing example, in the library's tests, shows Andrews
        // resisting one); it is still a fix, with a wide ellipse.
        assert_eq!(rows[1][11], "ok", "{loss}: {text}");
        let sd: f64 = rows[1][5].parse().unwrap();
        assert!(sd > 2.0 * rows[0][5].parse::<f64>().unwrap(), "{loss}: {text}");
    }
    // The series as GeoJSON and KML: the towers, fixes 1 and 2 with ellipses, fix 3
    // without a position, the path through the two fixes.
    let (gj, kml) = (dir.path().join("fixes.geojson"), dir.path().join("fixes.kml"));
    let o = pddf()
        .args(["locate", "--stations"])
        .arg(&st)
        .arg("--bearings")
        .arg(&bp)
        .arg("--geojson")
        .arg(&gj)
        .arg("--kml")
        .arg(&kml)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let g: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&gj).unwrap()).unwrap();
    let feats = g["features"].as_array().unwrap();
    let named = |n: &str| feats.iter().filter(|f| f["properties"]["name"] == n).collect::<Vec<_>>();
    assert_eq!(named("station").len(), 3);
    let fixes = named("fix");
    assert_eq!(fixes.len(), 3);
    assert!(fixes[2]["geometry"].is_null() && fixes[2]["properties"]["status"] == "one_station");
    let c = &fixes[0]["geometry"]["coordinates"];
    let (e, n) = ((c[0].as_f64().unwrap() - 5.0) * m_lon, (c[1].as_f64().unwrap() - 52.0) * m_lat);
    assert!((e - 500.0).hypot(n - 400.0) < 15.0, "fix 1 at ({e}, {n})");
    assert_eq!(named("ellipse95").len(), 2);
    assert_eq!(named("path")[0]["geometry"]["coordinates"].as_array().unwrap().len(), 2);
    let k = std::fs::read_to_string(&kml).unwrap();
    assert!(k.contains("<name>fix 3</name>") && k.contains("no fix: one_station"), "{k}");
    // --loss mle needs towers.
    let o =
        pddf().args(["locate", "--bearings"]).arg(&bp).args(["--track", "x.csv", "--loss", "mle"]).output().unwrap();
    assert_eq!(o.status.code(), Some(1));
}

/// A simulated tower network through the CLI: `simulate survey --towers 4` writes the
/// stations, bearings and truth; `locate --stations --loss pddf` gives one row per fix,
/// close to the truth, with ellipses that mostly hold it. Checked on the files and the
/// exit codes only.
#[test]
fn a_simulated_tower_network_located_by_the_series_fit() {
    let dir = tempfile::tempdir().unwrap();
    let prefix = dir.path().join("net");
    let o = pddf()
        .args(["simulate", "survey", "--towers", "4", "--fixes", "60", "--seed", "77", "--out"])
        .arg(&prefix)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let file = |ext: &str| dir.path().join(format!("net.{ext}"));
    let out = dir.path().join("fixes.csv");
    let o = pddf()
        .args(["locate", "--stations"])
        .arg(file("stations.csv"))
        .arg("--bearings")
        .arg(file("bearings.csv"))
        .args(["--loss", "pddf", "-o"])
        .arg(&out)
        .arg("--truth")
        .arg(file("truth.csv"))
        .arg("--summary")
        .arg(file("summary.json"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // The run summary is written with --stations too, and says what the messages say.
    let sm: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(file("summary.json")).unwrap()).unwrap();
    assert_eq!(sm["kind"], "stations");
    assert_eq!(sm["stations"], 4);
    assert_eq!(sm["compass_biases"].as_array().unwrap().len(), 4);
    let fixes = std::fs::read_to_string(&out).unwrap().lines().count() as u64 - 1;
    assert_eq!(sm["fixes"].as_u64(), Some(fixes));
    assert!(sm["truth"]["error_median_m"].as_f64().is_some_and(|e| e < 80.0), "{sm}");
    let truth = std::fs::read_to_string(file("truth.csv")).unwrap();
    let truth: Vec<(f64, f64)> = truth
        .lines()
        .skip(1)
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (f[2].parse().unwrap(), f[3].parse().unwrap())
        })
        .collect();
    let text = std::fs::read_to_string(&out).unwrap();
    let rows: Vec<Vec<&str>> = text.lines().skip(1).map(|l| l.split(',').collect()).collect();
    assert!(rows.len() <= 60 && rows.len() >= 55, "{text}");
    let m_lat = 111_320.0;
    let m_lon = m_lat * 45f64.to_radians().cos();
    let (mut errs, mut inside) = (Vec::new(), 0);
    for r in rows.iter().filter(|r| r[11] == "ok") {
        let fix: usize = r[9].parse().unwrap();
        let (lat, lon): (f64, f64) = (r[1].parse().unwrap(), r[2].parse().unwrap());
        let (tl, tn) = truth[fix - 1];
        let (de, dn) = ((lon - tn) * m_lon, (lat - tl) * m_lat);
        let (se, sn, c): (f64, f64, f64) = (r[5].parse().unwrap(), r[6].parse().unwrap(), r[7].parse().unwrap());
        let det = se * se * sn * sn - c * c;
        let m2 = (sn * sn * de * de - 2.0 * c * de * dn + se * se * dn * dn) / det;
        inside += (m2 <= 5.991) as usize;
        errs.push(de.hypot(dn));
    }
    errs.sort_by(f64::total_cmp);
    assert!(errs.len() >= 50 && errs[errs.len() / 2] < 80.0, "{errs:?}");
    assert!(inside as f64 >= 0.8 * errs.len() as f64, "{inside} of {}", errs.len());
    // A tower count outside 2–64 is a usage error.
    let o = pddf().args(["simulate", "survey", "--towers", "1", "--out"]).arg(&prefix).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
}

/// `pddf evaluate --towers`: a row per tower case and method, on its standard output.
#[test]
fn evaluate_towers_prints_every_case_and_method() {
    let o = pddf().args(["evaluate", "--towers", "--runs", "2", "--first-seed", "9"]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8_lossy(&o.stdout);
    for m in ["mle", "andrews", "pddf"] {
        assert_eq!(text.lines().filter(|l| l.split_whitespace().any(|w| w == m)).count(), 6, "{text}");
    }
}

/// A small generator of tower readings of its own (not pddf's simulator): three towers
/// in UTM zone 13N beside the central meridian (where grid north is true north to
/// 0.01°), an animal at rest at a random place among them, each tower read `per_tower`
/// times, 1–4 minutes apart, the towers visited in turn 2–10 minutes apart, with ISO 8601
/// times; each reading its tower's compass bias (1-σ `bias_deg`) plus white noise (1-σ
/// `noise_deg`), less `declination` (a magnetic compass). Writes PREFIX.stations.csv,
/// PREFIX.bearings.csv and PREFIX.truth.csv (in UTM); returns the animal (E, N).
struct Readings {
    seed: u64,
    per_tower: usize,
    noise_deg: f64,
    bias_deg: f64,
    declination: f64,
    /// Rounds of readings (each a visit to every tower), this many seconds apart.
    rounds: usize,
    round_gap_s: f64,
}

impl Readings {
    fn write(&self, prefix: &std::path::Path) -> (f64, f64) {
        let mut state = self.seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) ^ 0xd1b5_4a32_d192_ed03;
        let mut unif = move || {
            // splitmix64
            state = state.wrapping_add(0x9e37_79b9_7f4a_7c15);
            let mut z = state;
            z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
            ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
        };
        let gauss = move |u: &mut dyn FnMut() -> f64| {
            let (a, b) = (u().max(1e-300), u());
            (-2.0 * a.ln()).sqrt() * (std::f64::consts::TAU * b).cos()
        };
        let (e0, n0) = (500_000.0, 4_500_000.0);
        let towers = [("T1", e0, n0), ("T2", e0 + 1200.0, n0 + 300.0), ("T3", e0 + 500.0, n0 + 1150.0)];
        let animal = (e0 + 450.0 + 500.0 * (unif() - 0.5), n0 + 500.0 + 500.0 * (unif() - 0.5));
        let bias: Vec<f64> = towers.iter().map(|_| self.bias_deg * gauss(&mut unif)).collect();
        let mut t = 1_780_300_800.0; // 2026-06-01T08:00:00Z
        let mut rows = String::from("timestamp_us,station,bearing_deg\n");
        for round in 0..self.rounds {
            if round > 0 {
                t += self.round_gap_s;
            }
            for (k, (name, e, n)) in towers.iter().enumerate() {
                t += 120.0 + 480.0 * unif();
                for _ in 0..self.per_tower {
                    t += 60.0 + 180.0 * unif();
                    let az = (animal.0 - e).atan2(animal.1 - n).to_degrees();
                    let b = az + bias[k] + self.noise_deg * gauss(&mut unif) - self.declination;
                    let iso = iso8601(t as i64);
                    rows.push_str(&format!("{iso},{name},{:.1}\n", b.rem_euclid(360.0)));
                }
            }
        }
        let p = |ext: &str| format!("{}.{ext}", prefix.display());
        let st: String = towers.iter().map(|(s, e, n)| format!("{s},{e:.1},{n:.1}\n")).collect();
        std::fs::write(p("stations.csv"), format!("station,easting_m,northing_m\n{st}")).unwrap();
        std::fs::write(p("bearings.csv"), rows).unwrap();
        std::fs::write(p("truth.csv"), format!("tag_easting_m,tag_northing_m\n{:.2},{:.2}\n", animal.0, animal.1))
            .unwrap();
        animal
    }
}

/// UNIX seconds as ISO 8601 UTC (`2026-06-01T08:00:00Z`), by the civil calendar
/// ([`common::civil_date`]), written here rather than by a crate pddf uses.
fn iso8601(t: i64) -> String {
    let (days, secs) = (t.div_euclid(86_400), t.rem_euclid(86_400));
    let (y, m, d) = common::civil_date(days);
    format!("{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}Z", secs / 3600, secs / 60 % 60, secs % 60)
}

/// The fixes CSV's rows: (UTM E, UTM N, sd east, sd north, cov) of the located ones, and
/// how many rows in all.
fn utm_fixes(csv: &str) -> (Vec<[f64; 5]>, usize) {
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |n: &str| header.iter().position(|c| *c == n).unwrap_or_else(|| panic!("no {n} in {header:?}"));
    let cols = ["utm_easting_m", "utm_northing_m", "sd_east_m", "sd_north_m", "cov_en_m2"].map(col);
    let (st, mut n) = (col("status"), 0);
    let mut out = Vec::new();
    for l in lines {
        n += 1;
        let f: Vec<&str> = l.split(',').collect();
        if f[st] == "ok" {
            out.push(cols.map(|k| f[k].parse::<f64>().unwrap()));
        }
    }
    (out, n)
}

/// The squared Mahalanobis distance of `truth` from a fix (its covariance).
fn md2(f: &[f64; 5], truth: (f64, f64)) -> f64 {
    let (de, dn) = (truth.0 - f[0], truth.1 - f[1]);
    let (a, d, b) = (f[2] * f[2], f[3] * f[3], f[4]);
    (d * de * de - 2.0 * b * de * dn + a * dn * dn) / (a * d - b * b)
}

/// Towers as a biologist runs them (issue 37): three towers in UTM, five readings each
/// a few minutes apart of a resting animal, ISO 8601 times. One fix, found from the
/// bearings' times (no `--fix-window`); it comes out in UTM too; `--truth` is used and
/// said. Over 30 animals, pddf's series fit with the compasses' spread known
/// (`--compass-sd 2`) has ellipses the size of its errors (mean squared Mahalanobis
/// distance over 2 within 0.6–1.5, 1 when exact) and holds the animal in 90 % or more;
/// Lenth's Huber, taking every compass as true, in about half.
#[test]
fn three_towers_read_minutes_apart_in_utm_give_one_honest_fix() {
    assert_eq!(iso8601(1_780_300_800), "2026-06-01T08:00:00Z");
    let dir = tempfile::tempdir().unwrap();
    let (mut m_pddf, mut held_pddf, mut held_lenth, n) = (0.0, 0, 0, 30);
    for seed in 0..n {
        let base = dir.path().join(format!("r{seed}"));
        let r = Readings {
            seed,
            per_tower: 5,
            noise_deg: 3.0,
            bias_deg: 2.0,
            declination: 0.0,
            rounds: 1,
            round_gap_s: 0.0,
        };
        let animal = r.write(&base);
        let f = |ext: &str| format!("{}.{ext}", base.display());
        for (loss, extra) in [("pddf", vec!["--compass-sd", "2"]), ("huber", vec![])] {
            let out = f(&format!("{loss}.csv"));
            let o = pddf()
                .args([
                    "locate",
                    "--stations",
                    &f("stations.csv"),
                    "--utm-zone",
                    "13N",
                    "--bearings",
                    &f("bearings.csv"),
                ])
                .args(["--truth", &f("truth.csv"), "--loss", loss, "-o", &out])
                .args(extra)
                .output()
                .unwrap();
            let err = String::from_utf8_lossy(&o.stderr);
            assert!(o.status.success(), "{err}");
            assert!(err.contains("1 fix ") && err.contains("against the truth: 1 fix"), "{err}");
            let (fixes, rows) = utm_fixes(&std::fs::read_to_string(&out).unwrap());
            assert_eq!((fixes.len(), rows), (1, 1), "seed {seed} {loss}: {err}");
            let d2 = md2(&fixes[0], animal);
            let err_m = (fixes[0][0] - animal.0).hypot(fixes[0][1] - animal.1);
            assert!(err_m < 300.0, "seed {seed} {loss}: {err_m:.0} m off");
            if loss == "pddf" {
                m_pddf += d2 / 2.0 / n as f64;
                held_pddf += usize::from(d2 < 5.991);
            } else {
                held_lenth += usize::from(d2 < 5.991);
            }
        }
    }
    assert!((0.6..=1.5).contains(&m_pddf), "pddf's mean Mahalanobis²/2 {m_pddf:.2}");
    assert!(held_pddf * 10 >= n as usize * 9, "pddf held {held_pddf} of {n}");
    assert!(held_lenth * 10 <= n as usize * 8, "Lenth's held {held_lenth} of {n}: not the contrast documented");
}

/// Fixes found from the data: four rounds of readings two hours apart give four fixes
/// with the default (`auto`), `--fix-window all` gives one, a short window many; a
/// magnetic compass's readings with `--declination` land where true ones do; a file
/// whose times cannot be read is an error, not "0 fixes".
#[test]
fn fix_windows_declination_and_unreadable_times() {
    let dir = tempfile::tempdir().unwrap();
    let base = dir.path().join("rounds");
    let r = Readings {
        seed: 7,
        per_tower: 2,
        noise_deg: 1.0,
        bias_deg: 0.0,
        declination: 0.0,
        rounds: 4,
        round_gap_s: 7200.0,
    };
    r.write(&base);
    let f = |b: &std::path::Path, ext: &str| format!("{}.{ext}", b.display());
    let run = |b: &std::path::Path, extra: &[&str]| {
        let o = pddf()
            .args([
                "locate",
                "--stations",
                &f(b, "stations.csv"),
                "--utm-zone",
                "13N",
                "--bearings",
                &f(b, "bearings.csv"),
            ])
            .args(["-o", "-"])
            .args(extra)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr).to_string();
        assert!(o.status.success(), "{extra:?}: {err}");
        (utm_fixes(&String::from_utf8_lossy(&o.stdout)), err)
    };
    let ((fixes, rows), err) = run(&base, &[]);
    assert_eq!((fixes.len(), rows), (4, 4), "{err}");
    assert!(err.contains("a new fix after more than"), "{err}");
    assert_eq!(run(&base, &["--fix-window", "all"]).0.1, 1);
    assert_eq!(run(&base, &["--fix-window", "1h"]).0.1, 4);
    assert!(run(&base, &["--fix-window", "60"]).0.1 > 4);
    // A magnetic compass 8° east: off without the declination, where true ones are with it.
    let (t, m) = (dir.path().join("true"), dir.path().join("mag"));
    let mk = |declination| Readings {
        seed: 3,
        per_tower: 3,
        noise_deg: 0.5,
        bias_deg: 0.0,
        declination,
        rounds: 1,
        round_gap_s: 0.0,
    };
    let animal = mk(0.0).write(&t);
    mk(8.0).write(&m);
    let at = |b: &std::path::Path, extra: &[&str]| {
        let ((fx, _), _) = run(b, extra);
        (fx[0][0] - animal.0).hypot(fx[0][1] - animal.1)
    };
    let (plain, magnetic, corrected) = (at(&t, &[]), at(&m, &[]), at(&m, &["--declination", "8"]));
    assert!(magnetic > 5.0 * plain.max(5.0), "{plain:.1} / {magnetic:.1} m");
    assert!(corrected < 2.0 * plain.max(5.0), "{plain:.1} / {corrected:.1} m");
    // Times that are neither µs nor ISO 8601: an error naming the file, not 0 fixes.
    let bad = dir.path().join("bad.csv");
    std::fs::write(&bad, "timestamp_us,station,bearing_deg\nyesterday,T1,20\nnoon,T2,300\n").unwrap();
    let o = pddf()
        .args(["locate", "--stations", &f(&base, "stations.csv"), "--utm-zone", "13N", "--bearings"])
        .arg(&bad)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("bad.csv") && err.contains("no usable bearing") && err.contains("ISO 8601"), "{err}");
}

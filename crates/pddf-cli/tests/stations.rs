//! Fixed stations (towers) end to end: `pddf simulate survey --towers`, `pddf locate
//! --stations` with its fix series, and `pddf evaluate --towers`.

use assert_cmd::Command;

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
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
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

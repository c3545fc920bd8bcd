//! `hillfit fit` end to end on the synthetic dogfish set.

use std::collections::BTreeMap;
use std::fs;

use hillfit_data::DataOptions;
use hillfit_data::read_csv;
use hillfit_inverse::fit::{Loss, ModelParams, Trial, trial_cost};
use hillfit_model::params::Config;

use crate::{csv_records, hillfit, scratch, stderr, workspace};

/// table.csv as rows of column → text.
fn table(path: &std::path::Path) -> Vec<BTreeMap<String, String>> {
    let text = fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let head: Vec<String> = lines.next().unwrap().split(',').map(String::from).collect();
    lines.map(|l| head.iter().cloned().zip(l.split(',').map(String::from)).collect()).collect()
}

fn num(row: &BTreeMap<String, String>, key: &str) -> f64 {
    row[key].parse().unwrap_or_else(|_| panic!("{key} = {:?}", row[key]))
}

/// (τ1, τ2, K, n) of L&W Table 1's dogfish rows.
fn truth(group: &str) -> [f64; 4] {
    match group {
        "0.71" => [0.035, 0.1, 0.16, 2.2],
        "1.25" => [0.035, 0.1, 0.19, 2.8],
        _ => [0.035, 0.1, 0.25, 6.0],
    }
}

const NAMES: [&str; 4] = ["tau1", "tau2", "k", "n"];

#[test]
fn noisy_dogfish_set_fits_within_its_errors_at_or_below_the_true_cost() {
    let dir = scratch("fit-noisy");
    let o = hillfit(&dir, &["fit", &workspace("configs/fit_dogfish.toml"), "--quiet", "--out", "a"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let rows = table(&dir.join("a/table.csv"));
    assert_eq!(rows.len(), 3);
    let head = fs::read_to_string(dir.join("a/table.csv")).unwrap();
    assert!(head.starts_with(
        "group,frequency,p0,l0,vmax,g,s_l,s_h,x0,tau1,tau2,k,n,rmse,r2,cost,evaluations,converged,tau1_se,tau2_se,k_se,n_se\n"
    ));
    for row in &rows {
        let g = row["group"].clone();
        assert_eq!(row["converged"], "true", "{g}");
        for (name, t) in NAMES.iter().zip(truth(&g)) {
            let (v, se) = (num(row, name), num(row, &format!("{name}_se")));
            assert!((v - t).abs() <= 3.0 * se, "{g} {name}: {v} ± {se} vs truth {t}");
        }
        // The optimum of the noisy data is at or below the cost of the truth.
        let mut cost_truth = 0.0;
        for c in 1..=3 {
            let file = workspace(&format!("fixtures/synth/fit_dogfish/dogfish_{g}_c{c}.csv"));
            let cfg = Config::default();
            let m = read_csv(std::path::Path::new(&file))
                .unwrap()
                .normalise(&DataOptions::default(), &cfg.muscle, 0.0075)
                .unwrap();
            let trial = Trial::new("t", &g, 1.0, &m).unwrap();
            let mut p = ModelParams::of(&cfg);
            let [t1, t2, k, n] = truth(&g);
            (p.activation.tau1, p.activation.tau2, p.activation.k, p.activation.n) = (t1, t2, k, n);
            cost_truth += trial_cost(&p, &trial, Loss::Sse);
        }
        assert!(num(row, "cost") <= cost_truth, "{g}: cost {} vs truth {cost_truth}", num(row, "cost"));
        assert!((num(row, "rmse") - 0.01).abs() < 5e-4, "{g}: residuals are the 0.01 P0 noise");
    }
    // Every constant is pinned by these trials (MODEL.md §9.5's `identifiable`).
    let json: serde_json::Value = serde_json::from_str(&fs::read_to_string(dir.join("a/fit.json")).unwrap()).unwrap();
    for g in json["groups"].as_array().unwrap() {
        let id = g["identifiable"].as_object().unwrap();
        assert_eq!(id.len(), 4);
        assert!(id.values().all(|v| v.as_bool() == Some(true)), "{id:?}");
    }
    // The guide shows this very table (scripts/readme-figures.sh prints it anew).
    let guide = fs::read_to_string(workspace("docs/guide/src/fitting.md")).unwrap();
    for row in fs::read_to_string(dir.join("a/table.md")).unwrap().lines() {
        assert!(guide.contains(&format!("{row}\n")), "the guide's fitting page lacks the fit table row {row:?}");
    }
    for f in ["table.md", "fit.json", "trial_dogfish_1.25_c2.svg", "trial_dogfish_1.25_c2.png"] {
        assert!(fs::metadata(dir.join("a").join(f)).unwrap().len() > 100, "{f}");
    }
    // Identical whatever the thread count.
    let o = hillfit(&dir, &["fit", &workspace("configs/fit_dogfish.toml"), "--quiet", "--threads", "1", "--out", "b"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(fs::read(dir.join("a/table.csv")).unwrap(), fs::read(dir.join("b/table.csv")).unwrap());
}

#[test]
fn noise_free_dogfish_set_gives_back_the_truth() {
    let dir = scratch("fit-clean");
    let o = hillfit(&dir, &["fit", &workspace("configs/fit_dogfish_clean.toml"), "--quiet"]);
    assert!(o.status.success(), "{}", stderr(&o));
    for row in table(&dir.join("hillfit-out/fit/table.csv")) {
        let g = row["group"].clone();
        for (name, t) in NAMES.iter().zip(truth(&g)) {
            let v = num(&row, name);
            assert!(((v - t) / t).abs() < 1e-3, "{g} {name}: {v} vs truth {t}");
        }
    }
}

#[test]
fn two_stage_protocol_holds_the_first_stage_constants() {
    let dir = scratch("fit-two");
    let o = hillfit(&dir, &["fit", &workspace("configs/fit_dogfish_two_stage.toml"), "--quiet"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let rows = table(&dir.join("hillfit-out/fit/table.csv"));
    let tau1: Vec<f64> = rows.iter().map(|r| num(r, "tau1")).collect();
    assert!(tau1.iter().all(|t| *t == tau1[0]), "τ1 held across groups: {tau1:?}");
    assert!(rows.iter().all(|r| r.contains_key("k_se") && !r.contains_key("tau1_se")));
    let k: Vec<f64> = rows.iter().map(|r| num(r, "k")).collect();
    assert!(k[0] < k[1] && k[1] < k[2], "K rises with frequency as in Table 1: {k:?}");
}

#[test]
fn per_trial_average_mode_and_bad_fit_files() {
    let dir = scratch("fit-bad");
    let base = fs::read_to_string(workspace("configs/fit_dogfish_clean.toml")).unwrap();
    let fix = workspace("fixtures");
    let base = base.replace("../fixtures", &fix);
    // L&W's mode: fit each 5 Hz trial alone, average per group.
    let mut text = String::from(
        "[fit]\nmode = \"per_trial_average\"\nstarts = 1\n\n[fit.start.\"5\"]\ntau1 = 0.0455\ntau2 = 0.07\nk = 0.325\nn = 4.2\n",
    );
    for c in 1..=3 {
        text += &format!("\n[[trial]]\ndata = \"{fix}/synth/fit_dogfish_clean/dogfish_5_c{c}.csv\"\nfrequency = 5\n");
    }
    fs::write(dir.join("avg.toml"), &text).unwrap();
    let o = hillfit(&dir, &["fit", "avg.toml", "--quiet", "--out", "avg"]);
    assert!(o.status.success(), "{}\n{text}", stderr(&o));
    let rows = table(&dir.join("avg/table.csv"));
    assert_eq!(rows.len(), 1);
    assert!(((num(&rows[0], "k") - 0.25) / 0.25).abs() < 1e-3);
    for (edit, needle) in [
        (base.replace("free = [\"tau1\", \"tau2\", \"k\", \"n\"]", "free = [\"tau1\", \"kappa\"]"), "kappa"),
        (base.replace("loss = \"sse\"", "loss = \"l1\""), "fit.loss"),
        (base.replace("free = [\"tau1\", \"tau2\", \"k\", \"n\"]", "free = [\"k_pe\"]"), "[passive]"),
        (base.replace("seed = 1", "seed = 1\nsede = 2"), "sede"),
        (base.replace("dogfish_5_c1.csv", "missing.csv"), "missing.csv"),
        (base.replace("[fit.start.\"5\"]", "[fit.start.\"7\"]"), "\"7\""),
        (base.replace("starts = 2", "starts = 0"), "fit.starts"),
        (base.replace("frequency = 5\n", "frequency = 5\n[trial.data]\npath = \"x.csv\"\n"), "not both"),
    ] {
        fs::write(dir.join("bad.toml"), edit).unwrap();
        let o = hillfit(&dir, &["fit", "bad.toml", "--quiet"]);
        let msg = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{needle}: {msg}");
        assert!(msg.contains(needle) && !msg.contains("panicked"), "{needle}: {msg}");
        assert!(!dir.join("hillfit-out").exists());
    }
}

#[test]
fn trial_data_tables_carry_path_and_units() {
    let dir = scratch("fit-table");
    let fix = workspace("fixtures");
    let text = format!(
        "[fit]\nfree = [\"k\"]\nstarts = 1\nmax_iters = 60\n\n[[trial]]\nfrequency = 5\n[trial.data]\npath = \"{fix}/synth/fit_dogfish_clean/dogfish_5_c2.csv\"\nlength_unit = \"L0\"\nforce_unit = \"P0\"\ngear_ratio = 1.0\n\n[[predict]]\nfrequency = 5\n[predict.data]\npath = \"{fix}/synth/fit_dogfish_clean/dogfish_5_c3.csv\"\n"
    );
    fs::write(dir.join("t.toml"), text).unwrap();
    let o = hillfit(&dir, &["fit", "t.toml", "--quiet"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let rows = table(&dir.join("hillfit-out/fit/table.csv"));
    assert!(rows[0].contains_key("k_se") && !rows[0].contains_key("n_se"));
    let pred = fs::read_to_string(dir.join("hillfit-out/fit/predictions.csv")).unwrap();
    assert!(
        pred.starts_with("trial,group,rmse,r2,cycle,measured_work_j,predicted_work_j,work_rel_error\ndogfish_5_c3,5,"),
        "{pred}"
    );
}

/// A `[[trial]]` (or `[[predict]]`) of the clean 5 Hz set; `name` and `group` as given.
fn trial_entry(kind: &str, name: Option<&str>, group: &str, data: &str) -> String {
    let name = name.map_or(String::new(), |n| format!("name = {n:?}\n"));
    format!("\n[[{kind}]]\n{name}group = {group:?}\nfrequency = 5\ndata = {data:?}\n")
}

#[test]
fn names_with_commas_quotes_or_newlines_stay_one_csv_field() {
    let dir = scratch("fit-names");
    let fix = workspace("fixtures/synth/fit_dogfish_clean");
    let mut text = String::from("[fit]\nfree = [\"k\"]\nstarts = 1\nmax_iters = 30\nprofile = [\"k\"]\n");
    text += &trial_entry("trial", Some("tr,1 \"a\""), "g,1", &format!("{fix}/dogfish_5_c1.csv"));
    text += &trial_entry("trial", Some("tr;2\nb"), "g,1", &format!("{fix}/dogfish_5_c2.csv"));
    text += &trial_entry("predict", Some("p,\"q\""), "g,1", &format!("{fix}/dogfish_5_c3.csv"));
    fs::write(dir.join("n.toml"), &text).unwrap();
    let o = hillfit(&dir, &["fit", "n.toml", "--quiet", "--out", "out"]);
    assert!(o.status.success(), "{}", stderr(&o));
    for (file, column, value) in [
        ("table.csv", "group", "g,1"),
        ("profile.csv", "group", "g,1"),
        ("predictions.csv", "trial", "p,\"q\""),
        ("predictions.csv", "group", "g,1"),
    ] {
        let rows = csv_records(&dir.join("out").join(file));
        let at = rows[0].iter().position(|c| c == column).unwrap();
        assert!(rows.len() > 1, "{file}");
        for r in &rows[1..] {
            assert_eq!(r.len(), rows[0].len(), "{file}: {r:?}");
            assert_eq!(r[at], value, "{file}: {r:?}");
        }
    }
    let json: serde_json::Value = serde_json::from_slice(&fs::read(dir.join("out/fit.json")).unwrap()).unwrap();
    assert_eq!(json["groups"][0]["trials"], serde_json::json!(["tr,1 \"a\"", "tr;2\nb"]));
    for f in ["trial_tr_1__a_.csv", "trial_tr_2_b.csv", "predict_p__q_.csv"] {
        assert_eq!(csv_records(&dir.join("out").join(f))[0], ["time_s", "length_l0", "measured_p0", "model_p0"]);
    }
}

#[test]
fn trials_whose_output_names_collide_and_repeated_free_parameters_are_refused() {
    let dir = scratch("fit-collide");
    let fix = workspace("fixtures/synth/fit_dogfish_clean");
    for sub in ["fa", "fb"] {
        fs::create_dir_all(dir.join(sub)).unwrap();
        fs::copy(format!("{fix}/dogfish_5_c1.csv"), dir.join(sub).join("c.csv")).unwrap();
    }
    let head = "[fit]\nfree = [\"k\"]\nstarts = 1\nmax_iters = 30\n";
    let c1 = format!("{fix}/dogfish_5_c1.csv");
    let c2 = format!("{fix}/dogfish_5_c2.csv");
    let pair = |a: Option<&str>, b: Option<&str>, kind_b: &str, da: &str, db: &str| {
        format!("{head}{}{}", trial_entry("trial", a, "5", da), trial_entry(kind_b, b, "5", db))
    };
    for (text, needles) in [
        (pair(None, None, "trial", "fa/c.csv", "fb/c.csv"), vec!["fa/c.csv", "fb/c.csv", "\"c\""]),
        (pair(Some("tr,1"), Some("tr_1"), "trial", &c1, &c2), vec!["\"tr,1\"", "\"tr_1\"", "(tr_1)"]),
        (pair(Some("Twitch"), Some("twitch"), "trial", &c1, &c2), vec!["\"Twitch\"", "\"twitch\"", "case"]),
        (pair(Some("x"), Some("x"), "predict", &c1, &c2), vec!["\"x\"", "dogfish_5_c2.csv"]),
        (
            pair(None, None, "trial", &c1, &c2).replace("[\"k\"]", "[\"tau1\", \"k\", \"tau1\"]"),
            vec!["fit.free: tau1 is given twice"],
        ),
        (
            format!("{head}profile = [\"k\", \"k\"]\n{}", trial_entry("trial", None, "5", &c1)),
            vec!["fit.profile: k is given twice"],
        ),
        (
            format!(
                "[fit]\nstarts = 1\n[[fit.stage]]\nfree = [\"n\", \"n\"]\n{}",
                trial_entry("trial", None, "5", &c1)
            ),
            vec!["fit.stage[1].free: n is given twice"],
        ),
        (
            format!(
                "[fit]\nstarts = 1\n[[fit.stage]]\nfree = [\"n\"]\ngroups = [\"5\", \"5\"]\n{}",
                trial_entry("trial", None, "5", &c1)
            ),
            vec!["fit.stage[1].groups: \"5\" is given twice"],
        ),
    ] {
        fs::write(dir.join("bad.toml"), &text).unwrap();
        let o = hillfit(&dir, &["fit", "bad.toml", "--quiet"]);
        let msg = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{text}\n{msg}");
        for n in needles {
            assert!(msg.contains(n) && msg.contains("bad.toml"), "{n}: {msg}");
        }
        assert!(!dir.join("hillfit-out").exists());
    }
}

/// `fit.json` of a fit run in `dir` (default output folder).
fn fit_json(dir: &std::path::Path) -> serde_json::Value {
    serde_json::from_str(&fs::read_to_string(dir.join("hillfit-out/fit/fit.json")).unwrap()).unwrap()
}

/// The clean 5 Hz trial `c` (1–3) of the synthetic dogfish set.
fn clean(c: u32) -> String {
    workspace(&format!("fixtures/synth/fit_dogfish_clean/dogfish_5_c{c}.csv"))
}

#[test]
fn rundown_reads_times_from_tables_and_mtimes_and_predicts_at_each_trials_own_time() {
    let dir = scratch("fit-rundown");
    // The files hold no drift: δ comes back near 0, with an SE, in fit.json and table.csv.
    fs::write(dir.join("mt.csv"), ",File_ID,mtime\n1,dogfish_5_c1.csv,1000\n").unwrap();
    let text = format!(
        "[activation]\ntau1 = 0.035\ntau2 = 0.1\nk = 0.26\nn = 6\n\n[fit]\nfree = [\"k\"]\nstarts = 1\nmax_iters = 80\nrundown = true\nmtimes = \"mt.csv\"\n\
         \n[[trial]]\nfrequency = 5\ndata = {:?}\n\
         \n[[trial]]\nfrequency = 5\ndata = {:?}\nrecorded_at = 1600\n\
         \n[[trial]]\nfrequency = 5\ndata = {:?}\nrundown = false\n\
         \n[[predict]]\nname = \"later\"\nfrequency = 5\ndata = {:?}\nrecorded_at = 2200\n",
        clean(1),
        clean(2),
        clean(3),
        clean(3)
    );
    fs::write(dir.join("r.toml"), &text).unwrap();
    let o = hillfit(&dir, &["fit", "r.toml", "--quiet"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let j = fit_json(&dir);
    let g = &j["groups"][0];
    let (d, se) = (g["rundown"]["value"].as_f64().unwrap(), g["rundown"]["se"].as_f64().unwrap());
    assert!(d.abs() < 1e-3 && se > 0.0, "δ {d} ± {se}");
    let (k, n) = (g["values"]["k"].as_f64().unwrap(), 6.0);
    let full = g["act_at_full_activator"].as_f64().unwrap();
    assert!((full - 1.0 / (1.0 + k.powf(n))).abs() < 1e-12, "{full} with k {k}, n {n}");
    let rows = table(&dir.join("hillfit-out/fit/table.csv"));
    assert!((num(&rows[0], "rundown") - d).abs() < 1e-12 && num(&rows[0], "rundown_se") > 0.0);
    assert!(g.get("trial_values").is_none());
    let pred = fs::read_to_string(dir.join("hillfit-out/fit/predictions.csv")).unwrap();
    assert!(pred.starts_with("trial,group,rmse,r2,cycle,measured_work_j,predicted_work_j,work_rel_error\nlater,"));
    // A trial with neither recorded_at nor an mtimes row is refused by name.
    fs::write(dir.join("bad.toml"), text.replace("recorded_at = 1600\n", "")).unwrap();
    let o = hillfit(&dir, &["fit", "bad.toml", "--quiet"]);
    let msg = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{msg}");
    assert!(msg.contains("bad.toml") && msg.contains("trial 2 (dogfish_5_c2)") && msg.contains("recorded_at"), "{msg}");
    assert!(msg.contains("\"dogfish_5_c2.csv\" in fit.mtimes"), "{msg}");
}

#[test]
fn per_trial_values_are_reported_per_trial_and_predictions_say_where_theirs_came_from() {
    let dir = scratch("fit-per-trial");
    let text = format!(
        "[activation]\ntau1 = 0.035\ntau2 = 0.1\nk = 0.26\nn = 6\n\n[fit]\nfree = [\"k\"]\nper_trial = [\"act_scale\"]\nstarts = 1\nmax_iters = 120\n\
         \n[[trial]]\nfrequency = 5\ndata = {:?}\n\
         \n[[trial]]\nfrequency = 5\ndata = {:?}\n\
         \n[[predict]]\nfrequency = 5\ndata = {:?}\n\
         \n[[predict]]\nname = \"own\"\nfrequency = 5\ndata = {:?}\n[predict.values]\nact_scale = 0.9\n",
        clean(1),
        clean(2),
        clean(3),
        clean(3)
    );
    fs::write(dir.join("p.toml"), &text).unwrap();
    let o = hillfit(&dir, &["fit", "p.toml", "--quiet"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let j = fit_json(&dir);
    let tv = &j["groups"][0]["trial_values"];
    // The first trial's scale is held at 1; the second's is fitted, near 1 on these files.
    assert_eq!(tv["dogfish_5_c1"]["act_scale"]["value"].as_f64(), Some(1.0));
    assert!(tv["dogfish_5_c1"]["act_scale"]["se"].is_null());
    let s2 = tv["dogfish_5_c2"]["act_scale"]["value"].as_f64().unwrap();
    assert!((s2 - 1.0).abs() < 0.02 && tv["dogfish_5_c2"]["act_scale"]["se"].as_f64().unwrap() > 0.0, "{tv}");
    let rows = table(&dir.join("hillfit-out/fit/table.csv"));
    assert!(!rows[0].contains_key("act_scale") && !rows[0].contains_key("rundown"));
    let pred = table(&dir.join("hillfit-out/fit/predictions.csv"));
    let from: Vec<(&str, &str)> = pred
        .iter()
        .filter(|r| !r["rmse"].is_empty())
        .map(|r| (r["trial"].as_str(), r["per_trial_from"].as_str()))
        .collect();
    assert_eq!(from, [("dogfish_5_c3", "mean"), ("own", "own")]);
    let preds = j["predictions"].as_array().unwrap();
    let rmse = |i: usize| preds[i]["rmse"].as_f64().unwrap();
    assert!(rmse(1) > rmse(0) + 1e-3, "act_scale 0.9 predicts worse: {} vs {}", rmse(1), rmse(0));
}

#[test]
fn rundown_and_per_trial_refusals_name_the_file_and_key() {
    let dir = scratch("fit-extras-bad");
    let trials = format!(
        "\n[[trial]]\nfrequency = 5\ndata = {:?}\nrecorded_at = 0\n\n[[trial]]\nfrequency = 5\ndata = {:?}\nrecorded_at = 600\n",
        clean(1),
        clean(2)
    );
    let predict = format!("\n[[predict]]\nfrequency = 5\ndata = {:?}\n", clean(3));
    for (fit, extra, needle) in [
        ("free = [\"k\"]\nper_trial = [\"k\"]", "", "fit.per_trial: k is also free"),
        ("free = [\"k\"]\nper_trial = [\"act_scale\"]\nmode = \"per_trial_average\"", "", "per_trial_average"),
        ("free = [\"k\"]\nrundown = true\nmode = \"per_trial_average\"", "", "per_trial_average"),
        ("free = [\"k\"]\nrundown = true\nper_trial = [\"act_scale\"]", "", "choose one"),
        ("free = [\"k\"]\nper_trial = [\"k_pe\"]", "", "[passive]"),
        ("free = [\"k\"]", "own = [\"nope\"]\n", "trial 2 (dogfish_5_c2): own: "),
        ("free = [\"k\"]\nper_trial = [\"act_scale\"]", "[predict.values]\nn = 3\n", "values.n: n is not a per-trial"),
        ("free = [\"k\"]\nrundown = true", "", "predict 1 (dogfish_5_c3): fit.rundown = true needs"),
    ] {
        // `extra` goes into the last [[trial]] (own) or after [[predict]] (its values).
        let text = if extra.starts_with("[predict") {
            format!("[fit]\n{fit}\nstarts = 1\nmax_iters = 5\n{trials}{predict}{extra}")
        } else {
            format!("[fit]\n{fit}\nstarts = 1\nmax_iters = 5\n{trials}{extra}{predict}")
        };
        fs::write(dir.join("bad.toml"), &text).unwrap();
        let o = hillfit(&dir, &["fit", "bad.toml", "--quiet"]);
        let msg = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{needle}: {msg}\n{text}");
        assert!(msg.contains("bad.toml") && msg.contains(needle) && !msg.contains("panicked"), "{needle}: {msg}");
    }
}

#[test]
fn a_calcium_fit_frees_its_own_activation_constants_by_default() {
    let dir = scratch("fit-calcium");
    let text = format!(
        "[activation]\nmodel = \"calcium\"\nk = 0.3\n\n[fit]\nstarts = 1\nmax_iters = 30\n\n[[trial]]\nfrequency = 5\ndata = {:?}\n",
        clean(1)
    );
    fs::write(dir.join("c.toml"), &text).unwrap();
    let o = hillfit(&dir, &["fit", "c.toml", "--quiet"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let g = &fit_json(&dir)["groups"][0];
    let free: Vec<&str> = g["values"].as_object().unwrap().keys().map(String::as_str).collect();
    assert_eq!(free, ["k", "n", "tau_d", "tau_r"]);
    assert!(g.get("act_at_full_activator").is_none(), "no gate, no cap: {g}");
}

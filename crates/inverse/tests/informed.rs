//! A design refuses what carries no information: free parameters the model does not
//! use, trials with fewer samples than free parameters, and parameters no candidate's
//! force depends on.

use hillfit_inverse::design::{DesignError, DesignPlan, check_informed};
use nalgebra::DMatrix;

const PLAN: &str = r#"
[activation]
model = "twitch"
[protocol]
frequency = 1.25
cycles = 2
[design]
free = ["tau1", "tau2", "k", "n"]
sigma = 0.01
sample_rate = 1000.0
n_trials = 2
[design.grid]
frequency = [1.25, 5.0]
duty = [0.121, 0.4]
phase = [5.0]
"#;

fn refused(text: &str) -> DesignError {
    DesignPlan::parse(text).err().unwrap_or_else(|| panic!("accepted:\n{text}"))
}

#[test]
fn unused_free_parameters_are_refused_by_name() {
    let text = PLAN.replace(r#"free = ["tau1", "tau2", "k", "n"]"#, r#"free = ["tau1", "fl_gamma", "c_pe", "p0"]"#);
    let DesignError::NoInformation(msg) = refused(&text) else { panic!("another error") };
    assert!(msg.starts_with("fl_gamma, c_pe, p0 carry no information"), "{msg}");
    let e = refused(&text).to_string();
    assert!(e.starts_with("design.free: "), "{e}");
    // With the force–length curve on, fl_gamma is designed for.
    let on = text
        .replace(", \"c_pe\", \"p0\"", "")
        .replace("[activation]", "[muscle]\nforce_length = \"gaussian\"\n[activation]");
    DesignPlan::parse(&on).unwrap();
}

#[test]
fn a_trial_with_fewer_samples_than_free_parameters_is_refused_with_the_count() {
    // The shortest candidate is two 5 Hz cycles, 0.4 s: samples at 0, 1/r, … ≤ 0.4 s.
    // At 7.5 Hz that is 4 samples (0, 0.133, 0.267, 0.4): enough for four parameters.
    DesignPlan::parse(&PLAN.replace("sample_rate = 1000.0", "sample_rate = 7.5")).unwrap();
    let e = refused(&PLAN.replace("sample_rate = 1000.0", "sample_rate = 7.4"));
    let DesignError::TooFewSamples { samples, free, ref candidate, need, .. } = e else { panic!("{e}") };
    assert_eq!((samples, free), (3, 4));
    assert!(candidate.contains("f=5"), "{candidate}");
    assert_eq!(need, 7.5);
    let msg = e.to_string();
    assert!(msg.contains("design.sample_rate = 7.4") && msg.contains("3 sample(s), fewer than the 4 free"), "{msg}");
}

#[test]
fn a_parameter_no_candidate_informs_is_refused() {
    let plan = DesignPlan::parse(PLAN).unwrap();
    // Two candidates whose information leaves the third parameter (k) at zero.
    let mut a = DMatrix::<f64>::zeros(4, 4);
    let mut b = DMatrix::<f64>::zeros(4, 4);
    for i in [0, 1, 3] {
        a[(i, i)] = 1.0 + i as f64;
        b[(i, i)] = 0.5;
    }
    let e = check_informed(&plan, &[a.clone(), b.clone()]).unwrap_err().to_string();
    assert!(e.contains("k carries no information") && !e.contains("tau1"), "{e}");
    b[(2, 2)] = 1e-30;
    check_informed(&plan, &[a, b]).unwrap();
}

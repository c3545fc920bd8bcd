//! Accuracy over random conditions: each run at the default tolerances against the same
//! run at `rtol = 1e-11`, `atol = 1e-13`.
//!
//!     cargo run --release -p hillfit-model --example accuracy -- [N] [muscles] [rodas5p]
//!
//! `N` conditions (default 1000) drawn from a fixed seed: protocols across their ranges
//! with the bundled muscle and a Table 1 activation, or with `muscles` also the muscle
//! and activation constants across their documented ranges. Work and heat errors are
//! relative to `|W| + |H|`, peak force to itself. Prints the error distribution and
//! every condition above 1e-6.

use hillfit_model::params::{Config, GateModel, Method, StimulatedCycles};
use hillfit_model::simulate_summary;

/// xorshift64: a fixed, dependency-free sequence of uniform numbers in [0, 1).
struct Uniform(u64);

impl Uniform {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next()
    }
}

fn condition(u: &mut Uniform, muscles: bool) -> Config {
    let mut c = Config::default();
    if muscles {
        c.muscle.vmax = u.range(0.5, 20.0);
        c.muscle.g = u.range(1.0, 10.0);
        c.muscle.s_l = u.range(5.0, 50.0);
        c.muscle.s_h = c.muscle.s_l * u.range(1.0, 3.0);
        c.muscle.x0 = u.range(0.0, 0.5);
        c.activation.tau1 = u.range(0.005, 0.3);
        c.activation.tau2 = u.range(0.005, 0.3);
        c.activation.k = u.range(0.05, 0.8);
        c.activation.n = u.range(0.5, 8.0);
        c.protocol.stim_frequency = u.range(5.0, 100.0);
    } else {
        let row = (u.next() * 4.0) as usize;
        (c.activation.k, c.activation.n) = [(0.16, 2.2), (0.19, 2.8), (0.25, 6.0), (0.22, 2.69)][row.min(3)];
    }
    if u.next() < 0.5 {
        c.activation.model = GateModel::Block;
    }
    c.protocol.frequency = u.range(0.3, 8.0);
    c.protocol.amplitude_pp = u.range(0.0, if muscles { 0.3 } else { 0.2 });
    c.protocol.phase = u.range(-50.0, 50.0);
    c.protocol.duty = u.range(0.02, 1.0);
    c.protocol.cycles = 1 + (u.next() * 3.0) as u32;
    if u.next() < 0.5 {
        c.protocol.stimulated_cycles = StimulatedCycles::Keyword("all".into());
    }
    c.energetics.lengthening_adds_labile = u.next() < 0.5;
    c
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let n: usize = args.iter().find_map(|a| a.parse().ok()).unwrap_or(1000);
    let muscles = args.iter().any(|a| a == "muscles");
    let method = if args.iter().any(|a| a == "rodas5p") { Method::Rodas5p } else { Method::Radau5 };
    let mut u = Uniform(0x9E37_79B9_7F4A_7C15);
    let (mut errors, mut failed) = (Vec::with_capacity(n), 0);
    for case in 0..n {
        let mut c = condition(&mut u, muscles);
        c.solver.method = method;
        let mut tight = c.clone();
        tight.solver.rtol = 1e-11;
        tight.solver.atol = 1e-13;
        match (simulate_summary(&c), simulate_summary(&tight)) {
            (Ok(s), Ok(r)) => {
                let turnover = r.work.abs() + r.heat.abs();
                let e = ((s.work - r.work).abs() / turnover)
                    .max((s.heat - r.heat).abs() / turnover)
                    .max((s.peak_force - r.peak_force).abs() / r.peak_force.max(1e-12));
                if e > 1e-6 {
                    println!("condition {case}: {e:.2e}: {:?} {:?}", c.activation, c.protocol);
                }
                errors.push(e);
            }
            (s, r) => {
                failed += 1;
                println!("condition {case}: default {:?}, tight {:?}", s.err(), r.err());
            }
        }
    }
    errors.sort_by(f64::total_cmp);
    let q = |p: f64| errors.get(((errors.len() as f64 - 1.0) * p) as usize).copied().unwrap_or(f64::NAN);
    println!(
        "{} conditions ({}, {}): median {:.1e}, p90 {:.1e}, p99 {:.1e}, worst {:.1e}; above 1e-6: {}; failed solves: {failed}",
        errors.len(),
        if muscles { "muscles and protocols" } else { "protocols" },
        method.name(),
        q(0.5),
        q(0.9),
        q(0.99),
        q(1.0),
        errors.iter().filter(|&&e| e > 1e-6).count(),
    );
}

//! The registry of the model's numeric parameters (MODEL.md §9.5): one entry per
//! parameter with its config key and section, unit, search bounds, search scale and
//! accessors, and [`ModelParams`], everything the forward model needs besides the drive.
//! `fit.free`, `fit.start`, `design.free`, a sweep's per-frequency overrides, the fit
//! tables and messages all read it; adding a parameter is one entry here plus its config
//! field ([`crate::params`]) and its physics.

use serde::Serialize;
use thiserror::Error;

use crate::params::{Activation, Config, Energetics, Muscle, Passive, SolverOptions};

/// Everything the forward model needs besides the drive.
#[derive(Clone, Debug, PartialEq)]
pub struct ModelParams {
    pub muscle: Muscle,
    pub activation: Activation,
    pub energetics: Energetics,
    pub solver: SolverOptions,
    /// The passive parallel element (MODEL.md §9.2), if the muscle has one: the model's
    /// force compared with the data is then `P + P_PE`.
    pub passive: Option<Passive>,
}

impl ModelParams {
    /// The model parameters of a config.
    pub fn of(cfg: &Config) -> Self {
        ModelParams {
            muscle: cfg.muscle.clone(),
            activation: cfg.activation.clone(),
            energetics: cfg.energetics.clone(),
            solver: cfg.solver.clone(),
            passive: cfg.passive.clone(),
        }
    }

    /// These parameters with `free[i]` set to `values[i]`.
    pub fn with(&self, free: &[Param], values: &[f64]) -> ModelParams {
        let mut p = self.clone();
        for (q, &v) in free.iter().zip(values) {
            q.set(&mut p, v);
        }
        p
    }
}

impl Default for ModelParams {
    /// The parameters of the default config.
    fn default() -> Self {
        ModelParams::of(&Config::default())
    }
}

/// Check every registry parameter of config section `section` in `p` against its
/// validity rule, in registry order; the error names `section.key`.
pub fn check_section(section: &str, p: &ModelParams) -> Result<(), crate::ConfigError> {
    for e in REGISTRY.iter().filter(|e| e.section == section) {
        let v = (e.get)(p);
        crate::error::check(&format!("{section}.{}", e.name), v, (e.valid.0)(v), e.valid.1)?;
    }
    Ok(())
}

/// A name that is not a parameter of the registry.
#[derive(Debug, Error, Clone, PartialEq)]
#[error("unknown parameter {0:?} (known: {known})", known = Param::ALL.map(|p| p.name()).join(", "))]
pub struct UnknownParam(pub String);

/// A parameter that can be fitted.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Param {
    Tau1,
    Tau2,
    K,
    N,
    Delay,
    GateWidth,
    KVelocity,
    Vmax,
    G,
    SL,
    SH,
    X0,
    SeeK,
    EccForceMax,
    EccCurvature,
    FlGamma,
    LceOffset,
    KPe,
    SPe,
    LSlack,
    CPe,
    P0,
    TauR,
    TauD,
    Rho,
    TauOn,
    TauOff,
    ReleaseUse,
    ReleaseRecovery,
    ActScale,
}

/// How a parameter is searched: in log space (positive parameters: a step is a ratio)
/// or linearly in its own unit (parameters whose range includes values ≤ 0).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Scale {
    Log,
    Linear,
}

/// One registry entry.
pub struct Info {
    pub param: Param,
    /// The config key.
    pub name: &'static str,
    /// The config section it belongs to.
    pub section: &'static str,
    pub unit: &'static str,
    /// Default search bounds: wide enough for vertebrate skeletal muscle, narrow enough
    /// that the forward solve stays fast and finite.
    pub bounds: (f64, f64),
    pub scale: Scale,
    /// The config's validity rule: whether a value is allowed, and the rule as the
    /// message says it (checked at load by the section's `validate`).
    pub valid: (fn(f64) -> bool, &'static str),
    get: fn(&ModelParams) -> f64,
    set: fn(&mut ModelParams, f64),
}

macro_rules! entry {
    ($p:ident, $name:literal, $section:literal, $unit:literal, $lo:expr, $hi:expr, $scale:ident, $valid:expr, $($field:tt)+) => {
        Info {
            param: Param::$p,
            name: $name,
            section: $section,
            unit: $unit,
            bounds: ($lo, $hi),
            scale: Scale::$scale,
            valid: $valid,
            get: |m| m.$($field)+,
            set: |m, v| m.$($field)+ = v,
        }
    };
}

macro_rules! passive {
    ($p:ident, $name:literal, $unit:literal, $lo:expr, $hi:expr, $scale:ident, $valid:expr, $field:ident) => {
        Info {
            param: Param::$p,
            name: $name,
            section: "passive",
            unit: $unit,
            bounds: ($lo, $hi),
            scale: Scale::$scale,
            valid: $valid,
            get: |m| m.passive.as_ref().map_or(Passive::default().$field, |p| p.$field),
            set: |m, v| m.passive.get_or_insert_with(Default::default).$field = v,
        }
    };
}

const POSITIVE: (fn(f64) -> bool, &str) = (|v| v > 0.0, "must be > 0");
const NON_NEGATIVE: (fn(f64) -> bool, &str) = (|v| v >= 0.0, "must be >= 0");

/// Every fittable parameter.
pub const REGISTRY: [Info; 30] = [
    entry!(Tau1, "tau1", "activation", "s", 1e-3, 1.0, Log, POSITIVE, activation.tau1),
    entry!(Tau2, "tau2", "activation", "s", 1e-3, 1.0, Log, POSITIVE, activation.tau2),
    entry!(K, "k", "activation", "", 1e-3, 1.0, Log, POSITIVE, activation.k),
    entry!(N, "n", "activation", "", 0.5, 15.0, Log, POSITIVE, activation.n),
    entry!(Delay, "delay", "activation", "s", 1e-4, 0.1, Log, NON_NEGATIVE, activation.delay),
    entry!(GateWidth, "gate_width", "activation", "s", 1e-4, 0.2, Log, POSITIVE, activation.gate_width),
    entry!(
        KVelocity,
        "k_velocity",
        "activation",
        "",
        0.0,
        20.0,
        Linear,
        (|v| (0.0..=100.0).contains(&v), "must be in [0, 100]"),
        activation.k_velocity
    ),
    entry!(Vmax, "vmax", "muscle", "L0/s", 0.1, 100.0, Log, POSITIVE, muscle.vmax),
    entry!(G, "g", "muscle", "", 0.2, 50.0, Log, POSITIVE, muscle.g),
    entry!(SL, "s_l", "muscle", "P0/L0", 0.5, 1000.0, Log, POSITIVE, muscle.s_l),
    entry!(SH, "s_h", "muscle", "P0/L0", 0.5, 1000.0, Log, POSITIVE, muscle.s_h),
    entry!(X0, "x0", "muscle", "P0", 1e-3, 2.0, Log, NON_NEGATIVE, muscle.x0),
    entry!(SeeK, "see_k", "muscle", "1/P0", 1.0, 500.0, Log, POSITIVE, muscle.see_k),
    entry!(
        EccForceMax,
        "ecc_force_max",
        "muscle",
        "P0",
        1.01,
        3.0,
        Log,
        (|v| v > 1.0, "must be > 1"),
        muscle.ecc_force_max
    ),
    entry!(EccCurvature, "ecc_curvature", "muscle", "", 0.1, 100.0, Log, POSITIVE, muscle.ecc_curvature),
    entry!(
        FlGamma,
        "fl_gamma",
        "muscle",
        "L0²",
        0.01,
        10.0,
        Log,
        (|v| v > 0.0 && v <= 10.0, "must be in (0, 10]"),
        muscle.fl_gamma
    ),
    entry!(
        LceOffset,
        "lce_offset",
        "muscle",
        "L0",
        -0.5,
        0.5,
        Linear,
        (|v| (-1.0..=1.0).contains(&v), "must be in [-1, 1] (L0)"),
        muscle.lce_offset
    ),
    passive!(KPe, "k_pe", "P0", 0.0, 10.0, Linear, (|v| (0.0..=100.0).contains(&v), "must be in [0, 100] (P0)"), k_pe),
    passive!(SPe, "s_pe", "1/L0", 0.1, 200.0, Log, (|v| v > 0.0 && v <= 1000.0, "must be in (0, 1000] (1/L0)"), s_pe),
    passive!(
        LSlack,
        "l_slack",
        "L0",
        -0.5,
        0.5,
        Linear,
        (|v| (-1.0..=1.0).contains(&v), "must be in [-1, 1] (L0)"),
        l_slack
    ),
    passive!(
        CPe,
        "c_pe",
        "P0·s/L0",
        0.0,
        10.0,
        Linear,
        (|v| (0.0..=100.0).contains(&v), "must be in [0, 100] (P0·s/L0)"),
        c_pe
    ),
    // A force scale only (the model is normalised by P0), so freeing it needs data in
    // physical units: the model's force is then `p0 · (P + P_PE)` against the recorded
    // force (MODEL.md §9.5; `Trial::p0_ref`).
    entry!(P0, "p0", "muscle", "N", 1e-4, 1e5, Log, POSITIVE, muscle.p0),
    // The calcium model (MODEL.md §11.1–11.2): search bounds are the documented ranges.
    entry!(
        TauR,
        "tau_r",
        "activation",
        "s",
        1e-4,
        0.1,
        Log,
        (|v| (1e-4..=0.1).contains(&v), "must be in [1e-4, 0.1] (s)"),
        activation.tau_r
    ),
    entry!(
        TauD,
        "tau_d",
        "activation",
        "s",
        1e-3,
        1.0,
        Log,
        (|v| (1e-3..=1.0).contains(&v), "must be in [1e-3, 1] (s)"),
        activation.tau_d
    ),
    entry!(
        Rho,
        "rho",
        "activation",
        "",
        0.0,
        100.0,
        Linear,
        (|v| (0.0..=100.0).contains(&v), "must be in [0, 100]"),
        activation.rho
    ),
    entry!(
        TauOn,
        "tau_on",
        "activation",
        "s",
        1e-3,
        10.0,
        Log,
        (|v| (1e-3..=10.0).contains(&v), "must be in [1e-3, 10] (s)"),
        activation.tau_on
    ),
    entry!(
        TauOff,
        "tau_off",
        "activation",
        "s",
        1e-2,
        1e4,
        Log,
        (|v| (1e-2..=1e4).contains(&v), "must be in [1e-2, 1e4] (s)"),
        activation.tau_off
    ),
    entry!(
        ReleaseUse,
        "release_use",
        "activation",
        "",
        0.0,
        0.99,
        Linear,
        (|v| (0.0..=0.99).contains(&v), "must be in [0, 0.99]"),
        activation.release_use
    ),
    entry!(
        ReleaseRecovery,
        "release_recovery",
        "activation",
        "s",
        1e-3,
        100.0,
        Log,
        (|v| (1e-3..=100.0).contains(&v), "must be in [1e-3, 100] (s)"),
        activation.release_recovery
    ),
    // Not a config key: the per-trial scale on Act of MODEL.md §11.4–11.5, set by a fit.
    entry!(ActScale, "act_scale", "activation", "", 0.05, 20.0, Log, POSITIVE, activation.act_scale),
];

/// Values keyed by parameter, in the order of the parameters' names: a fit's values,
/// SEs and per-trial values, written (`fit.json`) and iterated as the names sort.
#[derive(Clone, Debug, PartialEq)]
pub struct ByParam<V>(std::collections::BTreeMap<&'static str, (Param, V)>);

impl<V> Default for ByParam<V> {
    fn default() -> Self {
        ByParam(std::collections::BTreeMap::new())
    }
}

impl<V> ByParam<V> {
    /// The value of `q`.
    pub fn get(&self, q: Param) -> Option<&V> {
        self.0.get(q.name()).map(|(_, v)| v)
    }

    /// Whether `q` has a value.
    pub fn contains(&self, q: Param) -> bool {
        self.0.contains_key(q.name())
    }

    /// The value of the parameter named `name` (a table's or a file's key).
    pub fn get_named(&self, name: &str) -> Option<&V> {
        self.0.get(name).map(|(_, v)| v)
    }

    /// Set the value of `q`.
    pub fn insert(&mut self, q: Param, v: V) {
        self.0.insert(q.name(), (q, v));
    }

    /// The parameters and their values, by name.
    pub fn iter(&self) -> impl Iterator<Item = (Param, &V)> {
        self.0.values().map(|(q, v)| (*q, v))
    }

    pub fn len(&self) -> usize {
        self.0.len()
    }

    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }
}

impl<V> FromIterator<(Param, V)> for ByParam<V> {
    fn from_iter<I: IntoIterator<Item = (Param, V)>>(it: I) -> Self {
        let mut m = ByParam::default();
        for (q, v) in it {
            m.insert(q, v);
        }
        m
    }
}

/// A map from each parameter's name to its value.
impl<V: Serialize> Serialize for ByParam<V> {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_map(self.0.iter().map(|(k, (_, v))| (k, v)))
    }
}

impl Param {
    /// Every fittable parameter, in registry order.
    pub const ALL: [Param; 30] = {
        let mut out = [Param::Tau1; 30];
        let mut i = 0;
        while i < 30 {
            out[i] = REGISTRY[i].param;
            i += 1;
        }
        out
    };

    /// The registry entry.
    pub fn info(self) -> &'static Info {
        &REGISTRY[self as usize]
    }

    /// The config key (`tau1`, `k`, `s_l`, …).
    pub fn name(self) -> &'static str {
        self.info().name
    }

    /// The parameter of a config key.
    pub fn parse(name: &str) -> Result<Param, UnknownParam> {
        Param::ALL.into_iter().find(|p| p.name() == name).ok_or_else(|| UnknownParam(name.to_owned()))
    }

    /// Search bounds in the parameter's unit. A fit that ends on a bound says so.
    pub fn bounds(self) -> (f64, f64) {
        self.info().bounds
    }

    pub fn scale(self) -> Scale {
        self.info().scale
    }

    pub fn get(self, p: &ModelParams) -> f64 {
        (self.info().get)(p)
    }

    pub fn set(self, p: &mut ModelParams, v: f64) {
        (self.info().set)(p, v)
    }

    /// The search coordinate of value `v`: `ln v` on a log scale, `v` on a linear one.
    pub fn to_search(self, v: f64) -> f64 {
        match self.scale() {
            Scale::Log => v.ln(),
            Scale::Linear => v,
        }
    }

    /// The value at search coordinate `x` (inverse of [`Param::to_search`]).
    pub fn from_search(self, x: f64) -> f64 {
        match self.scale() {
            Scale::Log => x.exp(),
            Scale::Linear => x,
        }
    }

    /// `dv/dx` at value `v`: `v` on a log scale, 1 on a linear one.
    pub fn search_slope(self, v: f64) -> f64 {
        match self.scale() {
            Scale::Log => v,
            Scale::Linear => 1.0,
        }
    }

    /// Whether the parameter belongs to the passive element (a `[passive]` table).
    pub fn is_passive(self) -> bool {
        self.info().section == "passive"
    }
}

/// Why free parameter `q` cannot change the force of model `p` (so a fit or a design
/// would get no information about it from any trial), or `None` where it can; `free` is
/// the whole free set, since freeing `k_pe` brings `s_pe` and `l_slack` into play (and
/// `rho` brings `tau_on` and `tau_off`, `release_use` brings `release_recovery`). The
/// rules follow from the model's switches: the force–length curve (MODEL.md §9.1) is
/// the only user of `fl_gamma` and `lce_offset`, the passive element (§9.2) of its four
/// constants, the twitch gate (§4) of `gate_width`, L&W's gates of `tau1` and `tau2`,
/// the calcium model (§11.1) of its keys, its buffer (`rho > 0`) of `tau_on` and
/// `tau_off`, and release depletion (§11.2, `release_use > 0`) of `release_recovery`.
/// `act_scale` is refused whatever the model ([`not_free`]): it is a per-trial value
/// (`[fit] per_trial`), never a shared free parameter.
pub fn unused_by_model(q: Param, p: &ModelParams, free: &[Param]) -> Option<&'static str> {
    use crate::params::{ForceLength, GateModel};
    let calcium = p.activation.model == GateModel::Calcium;
    match q {
        Param::ActScale => not_free(q),
        Param::FlGamma | Param::LceOffset if p.muscle.force_length == ForceLength::None => {
            Some("used only by the force–length curve, and muscle.force_length is \"none\" (MODEL.md §9.1)")
        }
        Param::GateWidth if p.activation.model == GateModel::Block => Some(
            "used only by the twitch gate, and activation.model is \"block\" (the gate is open for the whole train)",
        ),
        Param::Tau1 | Param::Tau2 | Param::GateWidth if calcium => {
            Some("constants of L&W's gates, and activation.model is \"calcium\" (MODEL.md §11.1: it has no gate)")
        }
        Param::TauR
        | Param::TauD
        | Param::Rho
        | Param::TauOn
        | Param::TauOff
        | Param::ReleaseUse
        | Param::ReleaseRecovery
            if !calcium =>
        {
            Some("constants of the calcium model, and activation.model is an L&W gate (MODEL.md §11.1)")
        }
        Param::TauOn | Param::TauOff if p.activation.rho == 0.0 && !free.contains(&Param::Rho) => {
            Some("used only by the slow buffer, which is off: activation.rho = 0 and rho is not free (MODEL.md §11.1)")
        }
        Param::ReleaseRecovery if p.activation.release_use == 0.0 && !free.contains(&Param::ReleaseUse) => Some(
            "used only by release depletion, which is off: activation.release_use = 0 and release_use is not free \
             (MODEL.md §11.2)",
        ),
        _ if q.is_passive() && p.passive.is_none() => {
            Some("a constant of the passive element, and there is no [passive] table (MODEL.md §9.2)")
        }
        Param::SPe | Param::LSlack
            if p.passive.as_ref().is_some_and(|e| e.k_pe == 0.0) && !free.contains(&Param::KPe) =>
        {
            Some("used only by the passive element's elastic part, which is off: passive.k_pe = 0 and k_pe is not free")
        }
        _ => None,
    }
}

/// Why `q` is never a free parameter of a fit or a design, whatever the model: `act_scale`
/// is a per-trial value (MODEL.md §11.5; a common scale trades off against `K`).
pub fn not_free(q: Param) -> Option<&'static str> {
    (q == Param::ActScale).then_some(NOT_FREE)
}

/// [`not_free`]'s reason (the message says it apart from the unused parameters).
const NOT_FREE: &str = "a per-trial scale on Act, not a shared constant (MODEL.md §11.5): list it in [fit] per_trial";

/// The parameters of `free` that model `p` does not use or that are never free, each
/// with the reason ([`unused_by_model`]), in `free`'s order.
pub fn unused_free(p: &ModelParams, free: &[Param]) -> Vec<(Param, &'static str)> {
    free.iter().filter_map(|&q| unused_by_model(q, p, free).map(|why| (q, why))).collect()
}

/// A message naming the parameters of [`unused_free`] and why they carry no
/// information, grouped by reason: `fl_gamma, lce_offset carry no information (the
/// model does not use them): fl_gamma, lce_offset: used only by the force–length curve, …`.
/// A name that is never free ([`not_free`]) is said apart: `act_scale is not a free
/// parameter: a per-trial scale on Act, … list it in [fit] per_trial`.
pub fn unused_message(unused: &[(Param, &'static str)]) -> String {
    let (never, unused): (Vec<_>, Vec<_>) = unused.iter().copied().partition(|(_, why)| *why == NOT_FREE);
    let never = never.first().map(|(q, why)| format!("{} is not a free parameter: {why}", q.name()));
    if unused.is_empty() {
        return never.unwrap_or_default();
    }
    let names: Vec<&str> = unused.iter().map(|(q, _)| q.name()).collect();
    let mut reasons: Vec<(&str, Vec<&str>)> = Vec::new();
    for (q, why) in &unused {
        match reasons.iter_mut().find(|(w, _)| w == why) {
            Some((_, v)) => v.push(q.name()),
            None => reasons.push((why, vec![q.name()])),
        }
    }
    let reasons: Vec<String> = reasons.iter().map(|(w, v)| format!("{}: {w}", v.join(", "))).collect();
    let (verb, them) = if names.len() == 1 { ("carries", "it") } else { ("carry", "them") };
    let msg = format!(
        "{} {verb} no information (the model does not use {them}): {}; free only parameters the model uses",
        names.join(", "),
        reasons.join("; ")
    );
    match never {
        Some(n) => format!("{n}; {msg}"),
        None => msg,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_registry_is_in_enum_order_and_names_are_config_keys() {
        for (i, e) in REGISTRY.iter().enumerate() {
            assert_eq!(e.param as usize, i, "{}", e.name);
            assert_eq!(Param::parse(e.name), Ok(e.param));
            assert!(e.bounds.0 < e.bounds.1, "{}", e.name);
            if e.scale == Scale::Log {
                assert!(e.bounds.0 > 0.0, "{}: a log-scale parameter must be positive", e.name);
            }
        }
    }

    #[test]
    fn defaults_and_search_bounds_are_valid_config_values() {
        let p = ModelParams::default();
        for e in &REGISTRY {
            let (ok, rule) = e.valid;
            let v = (e.get)(&p);
            assert!(ok(v), "{}: default {v} breaks {rule}", e.name);
            assert!(ok(e.bounds.0) && ok(e.bounds.1), "{}: search bounds {:?} outside {rule}", e.name, e.bounds);
        }
        // A value outside the rule is refused, naming section.key and the rule.
        let mut a = p.activation.clone();
        a.tau1 = -1.0;
        let e = a.validate().unwrap_err().to_string();
        assert!(e.contains("activation.tau1") && e.contains("must be > 0"), "{e}");
    }

    #[test]
    fn parameters_the_model_does_not_use_are_named_with_the_switch_that_drops_them() {
        use crate::params::{ForceLength, GateModel};
        let p = ModelParams::default();
        let all = Param::ALL;
        let unused: Vec<&str> = unused_free(&p, &all).iter().map(|(q, _)| q.name()).collect();
        let calcium_keys = ["tau_r", "tau_d", "rho", "tau_on", "tau_off", "release_use", "release_recovery"];
        let expected: Vec<&str> = ["fl_gamma", "lce_offset", "k_pe", "s_pe", "l_slack", "c_pe"]
            .into_iter()
            .chain(calcium_keys)
            .chain(["act_scale"])
            .collect();
        assert_eq!(unused, expected);
        // Each switch brings its parameters into play.
        let mut on = p.clone();
        on.muscle.force_length = ForceLength::Gaussian;
        on.passive = Some(Passive { k_pe: 0.1, ..Passive::default() });
        let names = |v: Vec<(Param, &str)>| v.into_iter().map(|(q, _)| q.name()).collect::<Vec<_>>();
        let lw: Vec<Param> = all.into_iter().filter(|q| !calcium_keys.contains(&q.name())).collect();
        assert_eq!(names(unused_free(&on, &lw)), ["act_scale"]);
        // The elastic part off: its shape constants do nothing unless k_pe is free.
        on.passive = Some(Passive::default());
        assert_eq!(names(unused_free(&on, &[Param::SPe, Param::LSlack, Param::CPe])), ["s_pe", "l_slack"]);
        assert_eq!(names(unused_free(&on, &[Param::SPe, Param::LSlack, Param::KPe])), Vec::<&str>::new());
        // The block gate is open for the whole train: no gate width.
        on.activation.model = GateModel::Block;
        assert_eq!(names(unused_free(&on, &[Param::GateWidth, Param::Delay])), ["gate_width"]);
        // The calcium keys with an L&W gate, each named with the switch.
        for model in [GateModel::Twitch, GateModel::Block] {
            on.activation.model = model;
            let free: Vec<Param> = calcium_keys.iter().map(|n| Param::parse(n).unwrap()).collect();
            let why = unused_free(&on, &free);
            assert_eq!(names(why.clone()), calcium_keys);
            assert!(why.iter().all(|(_, w)| w.contains("activation.model is an L&W gate")), "{why:?}");
        }
        // The calcium model has no gate: tau1, tau2, gate_width do nothing; with its
        // buffer on and depletion on, every calcium key is used.
        let mut ca = on.clone();
        ca.activation.model = GateModel::Calcium;
        ca.activation.rho = 2.0;
        ca.activation.release_use = 0.3;
        let free = [Param::Tau1, Param::K, Param::Tau2, Param::GateWidth, Param::TauR, Param::TauOn];
        assert_eq!(names(unused_free(&ca, &free)), ["tau1", "tau2", "gate_width"]);
        assert!(unused_message(&unused_free(&ca, &free)).contains("activation.model is \"calcium\""));
        let every: Vec<Param> = calcium_keys.iter().map(|n| Param::parse(n).unwrap()).collect();
        assert_eq!(unused_free(&ca, &every), []);
        // The buffer off (rho = 0): tau_on and tau_off do nothing unless rho is free.
        ca.activation.rho = 0.0;
        let why = unused_free(&ca, &[Param::TauOn, Param::TauOff, Param::K]);
        assert_eq!(names(why.clone()), ["tau_on", "tau_off"]);
        assert!(why[0].1.contains("activation.rho = 0"), "{why:?}");
        assert_eq!(unused_free(&ca, &[Param::TauOn, Param::TauOff, Param::Rho]), []);
        // Depletion off (release_use = 0): release_recovery does nothing unless
        // release_use is free; release_use itself is a switch, always used.
        ca.activation.release_use = 0.0;
        let why = unused_free(&ca, &[Param::ReleaseRecovery, Param::ReleaseUse, Param::Rho]);
        assert_eq!(why, []);
        let why = unused_free(&ca, &[Param::ReleaseRecovery, Param::Rho]);
        assert_eq!(names(why.clone()), ["release_recovery"]);
        assert!(why[0].1.contains("activation.release_use = 0"), "{why:?}");
        // act_scale is never free, whatever the model: the message says to use per_trial.
        for model in [GateModel::Twitch, GateModel::Calcium] {
            ca.activation.model = model;
            let msg = unused_message(&unused_free(&ca, &[Param::K, Param::ActScale]));
            assert!(msg.starts_with("act_scale is not a free parameter"), "{msg}");
            assert!(msg.contains("[fit] per_trial") && !msg.contains("carries no information"), "{msg}");
        }
        ca.activation.model = GateModel::Twitch;
        let both = unused_message(&unused_free(&ca, &[Param::ActScale, Param::TauR]));
        assert!(both.starts_with("act_scale is not a free parameter") && both.contains("; tau_r carries no"), "{both}");
        let msg = unused_message(&unused_free(&p, &[Param::Tau1, Param::FlGamma, Param::KPe, Param::LceOffset]));
        assert!(msg.starts_with("fl_gamma, k_pe, lce_offset carry no information"), "{msg}");
        assert!(msg.contains("fl_gamma, lce_offset: used only by the force–length curve"), "{msg}");
        assert!(msg.contains("k_pe: a constant of the passive element"), "{msg}");
        let one = unused_message(&unused_free(&p, &[Param::CPe]));
        assert!(one.starts_with("c_pe carries no information (the model does not use it)"), "{one}");
    }

    #[test]
    fn get_set_round_trip_every_parameter() {
        let mut p = ModelParams::of(&Config::default());
        for q in Param::ALL {
            let (lo, hi) = q.bounds();
            let v = 0.5 * (lo + hi);
            q.set(&mut p, v);
            assert_eq!(q.get(&p), v, "{}", q.name());
            assert!((q.from_search(q.to_search(v)) - v).abs() <= 1e-15 * v.abs().max(1.0));
        }
        assert!(p.passive.is_some(), "setting a passive parameter adds the element");
    }
}

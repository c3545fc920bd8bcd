//! Model parameters and the TOML config of INTERFACE.md.
//!
//! Every key has the default shown in MODEL.md / INTERFACE.md (the L&W dogfish 1.25 Hz
//! row), so a config names only what it changes. Unknown keys are an error. Every value
//! has a documented range, checked by [`Config::validate`] with a message naming the key.

use serde::{Deserialize, Serialize};

use crate::error::{ConfigError, check};
pub use crate::protocol_keys::{Protocol, StimulatedCycles};
pub use crate::ramp::{ProtocolKind, RAMP_STIM_FREQUENCY, RampKeys};

/// Muscle properties (`[muscle]`): one row of L&W Table 1, plus the numerical
/// regularisations of MODEL.md §3. All normalised (`P0`, `L0`, s) except `p0`, `l0`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Muscle {
    /// Free text, e.g. `"dogfish 1.25 Hz"`.
    pub name: String,
    /// Maximum isometric force `P0` in N (SI output only). Range: > 0.
    pub p0: f64,
    /// Optimal fibre length `L0` in mm (SI output only). Range: > 0.
    pub l0: f64,
    /// Maximum shortening velocity `Vmax` in `L0/s`. Range: > 0.
    pub vmax: f64,
    /// Hill's curvature `G = P0/a = Vmax/b` (dimensionless). Range: > 0.
    pub g: f64,
    /// SEE stiffness at low force `SL`, `P0/L0` (MODEL.md §2). Range: > 0.
    pub s_l: f64,
    /// SEE stiffness at high force `SH`, `P0/L0`. Range: ≥ `s_l`.
    pub s_h: f64,
    /// Force `X0` (in `P0`) at the middle of the SEE stiffness transition. Range: ≥ 0.
    pub x0: f64,
    /// Sharpness `k` of the stiffness transition, `1/P0`. Range: > 0.
    pub see_k: f64,
    /// Plateau `E` of the lengthening branch, `P0` (MODEL.md §3). Range: > 1.
    pub ecc_force_max: f64,
    /// Curvature `c` of the lengthening branch. Range: > 0.
    pub ecc_curvature: f64,
    /// Floor `act_min` on activation when inverting force–velocity. Range: (0, 1).
    pub act_min: f64,
    /// Cap on lengthening speed `v_cap` in `Vmax` units. Range: > 0.
    pub v_ecc_cap: f64,
    /// The CE force–length relation (MODEL.md §9.1): `"none"` (default, L&W's plateau)
    /// or `"gaussian"`, `f_L(l) = exp(−(l − 1)²/fl_gamma)`.
    pub force_length: ForceLength,
    /// Width `γ` of the Gaussian force–length curve. Range: (0, 10].
    pub fl_gamma: f64,
    /// CE length at the mean MTU length with a slack SEE, minus 1, `L0`
    /// (`l_CE = 1 + lce_offset + L_MTU − x(P)`, MODEL.md §9.1). Range: [−1, 1].
    pub lce_offset: f64,
}

/// The CE force–length relation (MODEL.md §9.1).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ForceLength {
    /// No length dependence (L&W).
    #[default]
    None,
    /// `f_L(l) = exp(−(l − 1)²/γ)` (Thelen 2003 / OpenSim).
    Gaussian,
}

impl Default for Muscle {
    fn default() -> Self {
        Self {
            name: String::new(),
            p0: 60.0,
            l0: 7.3,
            vmax: 3.8,
            g: 4.0,
            s_l: 16.0,
            s_h: 22.0,
            x0: 0.15,
            see_k: 50.0,
            ecc_force_max: 1.5,
            ecc_curvature: 7.56,
            act_min: 1e-4,
            v_ecc_cap: 10.0,
            force_length: ForceLength::None,
            fl_gamma: 0.45,
            lce_offset: 0.0,
        }
    }
}

/// Which activation model drives `Act` (MODEL.md §4, §11.1).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum GateModel {
    /// L&W: each pulse opens the gate for `gate_width` after `delay`.
    Twitch,
    /// Curtin et al. (1998): the gate is open for the whole train.
    Block,
    /// A release compartment, the activator and a slow buffer (MODEL.md §11.1), with
    /// optional release depletion (§11.2). It has no gate.
    Calcium,
}

impl GateModel {
    /// The config value (`"twitch"`, `"block"`, `"calcium"`).
    pub fn name(self) -> &'static str {
        match self {
            GateModel::Twitch => "twitch",
            GateModel::Block => "block",
            GateModel::Calcium => "calcium",
        }
    }

    /// Whether this is one of L&W's gate models (§4), with `tau1`, `tau2`, `gate_width`.
    pub fn is_gate(self) -> bool {
        self != GateModel::Calcium
    }
}

/// Activation constants (`[activation]`, MODEL.md §4 and §11).
///
/// The keys of L&W's gates (`tau1`, `tau2`, `gate_width`) and those of the calcium
/// model (`tau_r`, `tau_d`, `rho`, `tau_on`, `tau_off`, `release_use`,
/// `release_recovery`) exclude each other: a table that writes a key of the other model
/// is refused with a message naming the model, and a written table carries only the
/// chosen model's keys (§11.1), so it reads back.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "ActivationToml", into = "ActivationToml")]
pub struct Activation {
    pub model: GateModel,
    /// Activator rise time constant `τ1`, s. Range: > 0.
    pub tau1: f64,
    /// Activator decay time constant `τ2`, s. Range: > 0.
    pub tau2: f64,
    /// Half-activation activator level `K`. Range: > 0.
    pub k: f64,
    /// Hill exponent `n`. Range: > 0.
    pub n: f64,
    /// Delay `d` from pulse to gate opening (or to release, §11.1), s. Range: ≥ 0.
    pub delay: f64,
    /// Gate width `w` (Ca²⁺ influx duration per pulse), s. Range: > 0.
    pub gate_width: f64,
    /// Shortening deactivation `kv` (MODEL.md §9.3): `K_eff = K·(1 + kv·max(V_CE, 0)/Vmax)`.
    /// Range: [0, 100]; 0 (default) is L&W's constant `K`.
    pub k_velocity: f64,
    /// Release time constant `τ_r` of the calcium model, s (§11.1). Range: [1e-4, 0.1].
    pub tau_r: f64,
    /// Removal time constant `τ_d` of the activator, s (§11.1). Range: [1e-3, 1].
    pub tau_d: f64,
    /// Strength `ρ` of the slow buffer's removal (§11.1); 0 turns the buffer off.
    /// Range: [0, 100].
    pub rho: f64,
    /// Buffer binding time constant `τ_on`, s (§11.1). Range: [1e-3, 10].
    pub tau_on: f64,
    /// Buffer unbinding time constant `τ_off`, s (§11.1). Range: [1e-2, 1e4].
    pub tau_off: f64,
    /// Fraction `u` of the available release used per pulse (§11.2); 0 (default) is no
    /// depletion. Range: [0, 0.99].
    pub release_use: f64,
    /// Recovery time constant `τ_rec` of the available release, s (§11.2).
    /// Range: [1e-3, 100].
    pub release_recovery: f64,
    /// Scale `s` on the crossbridge activation, `Act → s·Act` (rundown and per-trial
    /// scale of MODEL.md §11.4–11.5). Not a config key: a fit sets it per trial; 1 is
    /// the model as written.
    pub act_scale: f64,
}

impl Default for Activation {
    fn default() -> Self {
        Self {
            model: GateModel::Twitch,
            tau1: 0.035,
            tau2: 0.1,
            k: 0.19,
            n: 2.8,
            delay: 0.015,
            gate_width: 0.0075,
            k_velocity: 0.0,
            tau_r: 0.002,
            tau_d: 0.02,
            rho: 0.0,
            tau_on: 0.05,
            tau_off: 2.0,
            release_use: 0.0,
            release_recovery: 0.5,
            act_scale: 1.0,
        }
    }
}

/// `[activation]` as written: each key present or not, so that keys of the other
/// model can be refused and only the chosen model's keys are written.
#[derive(Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
struct ActivationToml {
    #[serde(skip_serializing_if = "Option::is_none")]
    model: Option<GateModel>,
    #[serde(skip_serializing_if = "Option::is_none")]
    tau1: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    tau2: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    tau_r: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    tau_d: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    rho: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    tau_on: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    tau_off: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    k: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    n: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    delay: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    gate_width: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    k_velocity: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    release_use: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    release_recovery: Option<f64>,
}

/// The keys only L&W's gate models (§4) use.
pub const GATE_KEYS: [&str; 3] = ["tau1", "tau2", "gate_width"];
/// The keys only the calcium model (§11.1–11.2) uses.
pub const CALCIUM_KEYS: [&str; 7] = ["tau_r", "tau_d", "rho", "tau_on", "tau_off", "release_use", "release_recovery"];

/// `[activation]` keys written that the chosen model does not use (MODEL.md §11.1).
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error(
    "activation.{} {} with activation.model = \"{model}\" ({keys}; MODEL.md §11.1): that model uses {uses}",
    written.join(", activation."),
    if written.len() == 1 { "does not apply" } else { "do not apply" }
)]
pub struct KeysOfOtherModel {
    /// The keys written, in the section's order.
    pub written: Vec<&'static str>,
    /// The chosen model's name.
    pub model: &'static str,
    /// Whose keys they are.
    pub keys: &'static str,
    /// The keys the chosen model uses.
    pub uses: &'static str,
}

impl TryFrom<ActivationToml> for Activation {
    type Error = KeysOfOtherModel;
    fn try_from(raw: ActivationToml) -> Result<Self, KeysOfOtherModel> {
        let d = Activation::default();
        let model = raw.model.unwrap_or(d.model);
        let gate = [raw.tau1, raw.tau2, raw.gate_width];
        let calcium = [raw.tau_r, raw.tau_d, raw.rho, raw.tau_on, raw.tau_off, raw.release_use, raw.release_recovery];
        let (written, keys, uses): (Vec<&str>, _, _) = if model.is_gate() {
            (
                CALCIUM_KEYS.iter().zip(calcium).filter(|(_, v)| v.is_some()).map(|(k, _)| *k).collect(),
                "the calcium model's keys",
                "tau1, tau2, k, n, delay, gate_width, k_velocity",
            )
        } else {
            (
                GATE_KEYS.iter().zip(gate).filter(|(_, v)| v.is_some()).map(|(k, _)| *k).collect(),
                "keys of L&W's gates",
                "tau_r, tau_d, rho, tau_on, tau_off, k, n, delay, k_velocity, release_use, release_recovery",
            )
        };
        if !written.is_empty() {
            return Err(KeysOfOtherModel { written, model: model.name(), keys, uses });
        }
        Ok(Activation {
            model,
            tau1: raw.tau1.unwrap_or(d.tau1),
            tau2: raw.tau2.unwrap_or(d.tau2),
            k: raw.k.unwrap_or(d.k),
            n: raw.n.unwrap_or(d.n),
            delay: raw.delay.unwrap_or(d.delay),
            gate_width: raw.gate_width.unwrap_or(d.gate_width),
            k_velocity: raw.k_velocity.unwrap_or(d.k_velocity),
            tau_r: raw.tau_r.unwrap_or(d.tau_r),
            tau_d: raw.tau_d.unwrap_or(d.tau_d),
            rho: raw.rho.unwrap_or(d.rho),
            tau_on: raw.tau_on.unwrap_or(d.tau_on),
            tau_off: raw.tau_off.unwrap_or(d.tau_off),
            release_use: raw.release_use.unwrap_or(d.release_use),
            release_recovery: raw.release_recovery.unwrap_or(d.release_recovery),
            act_scale: 1.0,
        })
    }
}

impl From<Activation> for ActivationToml {
    /// Every key of the chosen model, none of the other's (L&W's in their old order).
    fn from(a: Activation) -> Self {
        let gate = a.model.is_gate();
        let (g, c) = (|v: f64| gate.then_some(v), |v: f64| (!gate).then_some(v));
        ActivationToml {
            model: Some(a.model),
            tau1: g(a.tau1),
            tau2: g(a.tau2),
            tau_r: c(a.tau_r),
            tau_d: c(a.tau_d),
            rho: c(a.rho),
            tau_on: c(a.tau_on),
            tau_off: c(a.tau_off),
            k: Some(a.k),
            n: Some(a.n),
            delay: Some(a.delay),
            gate_width: g(a.gate_width),
            k_velocity: Some(a.k_velocity),
            release_use: c(a.release_use),
            release_recovery: c(a.release_recovery),
        }
    }
}

/// Where the thermoelastic heat `hT = −0.014·dP/dt` applies (MODEL.md §7, Decision c).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Thermoelastic {
    /// In both branches (default): `hT` is reversible and integrates to `−0.014·ΔP`, so
    /// a run from rest to rest has `E = W + H ≥ 0`.
    #[default]
    Always,
    /// Only while `V_CE ≥ 0` (the earlier reading of the contract, kept to compare).
    Shortening,
}

/// Options of the heat model (`[energetics]`, MODEL.md §7).
///
/// The earlier key `lengthening_adds_labile_thermoelastic` is refused with
/// a message naming its two replacements (INTERFACE.md, "Additions (second round)").
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "EnergeticsToml")]
pub struct Energetics {
    /// Decision (c): `"always"` (default) or `"shortening"`.
    pub thermoelastic: Thermoelastic,
    /// Decision (d): add the labile heat `hL` to Eq. 10 while lengthening (then `dH/dt`
    /// is continuous at `V_CE = 0`). Default `false`.
    pub lengthening_adds_labile: bool,
}

/// `[energetics]` as written, before the removed key is refused.
#[derive(Deserialize)]
#[serde(deny_unknown_fields, default)]
#[derive(Default)]
struct EnergeticsToml {
    thermoelastic: Thermoelastic,
    lengthening_adds_labile: bool,
    lengthening_adds_labile_thermoelastic: Option<serde::de::IgnoredAny>,
}

/// The message for the removed energetics key.
pub const REMOVED_ENERGETICS_KEY: &str = "energetics.lengthening_adds_labile_thermoelastic was removed \
(MODEL.md §7, Decisions c and d): use `thermoelastic = \"always\" | \"shortening\"` (where -0.014·dP/dt \
applies) and `lengthening_adds_labile = true | false` (whether hL is added while lengthening)";

impl TryFrom<EnergeticsToml> for Energetics {
    type Error = &'static str;
    fn try_from(raw: EnergeticsToml) -> Result<Self, Self::Error> {
        if raw.lengthening_adds_labile_thermoelastic.is_some() {
            return Err(REMOVED_ENERGETICS_KEY);
        }
        Ok(Energetics { thermoelastic: raw.thermoelastic, lengthening_adds_labile: raw.lengthening_adds_labile })
    }
}

/// The passive parallel element (`[passive]`, MODEL.md §9.2), in parallel with the
/// whole MTU: `P_PE = k_pe·(exp(s_pe·(L − l_slack)) − 1)` for `L > l_slack` (else 0)
/// `− c_pe·V_MTU`, `L = L_MTU` relative to the mean length. On whenever the table is
/// present (with `k_pe = 0` it only adds the outputs); the defaults are the element off.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Passive {
    /// Elastic scale `k_pe`, `P0`. Range: [0, 100].
    pub k_pe: f64,
    /// Exponential stiffness `s_pe`, `1/L0`. Range: (0, 1000].
    pub s_pe: f64,
    /// Slack length `l_slack`, `L0`, relative to the mean MTU length. Range: [−1, 1].
    pub l_slack: f64,
    /// Viscous coefficient `c_pe`, `P0·s/L0`. Range: [0, 100].
    pub c_pe: f64,
}

impl Default for Passive {
    fn default() -> Self {
        Self { k_pe: 0.0, s_pe: 10.0, l_slack: 0.0, c_pe: 0.0 }
    }
}

/// The stiff integrator (`[solver] method`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum Method {
    /// Radau IIA, 5 stages, order 9 ([`crate::solver::radau`]): the default, fastest at the
    /// default tolerances.
    #[default]
    #[serde(rename = "radau5")]
    Radau5,
    /// Rodas5P, a Rosenbrock method of order 5 ([`crate::solver::rodas`]): an independent
    /// second method, to cross-check results.
    #[serde(rename = "rodas5p")]
    Rodas5p,
}

impl Method {
    pub fn name(self) -> &'static str {
        match self {
            Method::Radau5 => "radau5",
            Method::Rodas5p => "rodas5p",
        }
    }
}

/// Solver tolerances and method (`[solver]`, MODEL.md §6).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SolverOptions {
    /// Relative tolerance. Range: [1e-14, 1e-2].
    pub rtol: f64,
    /// Absolute tolerance (in `P0`, `P0·L0`). Range: [1e-16, 1e-2].
    pub atol: f64,
    /// `"radau5"` (default) or `"rodas5p"`.
    pub method: Method,
}

impl Default for SolverOptions {
    fn default() -> Self {
        Self { rtol: 1e-8, atol: 1e-10, method: Method::Radau5 }
    }
}

/// Output options (`[output]`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OutputOptions {
    /// Trace sampling step, s. Range: > 0, and at most 10⁷ samples per run.
    pub dt: f64,
}

impl Default for OutputOptions {
    fn default() -> Self {
        Self { dt: 0.0005 }
    }
}

/// Declares a file's schema: the forward model's config sections, each declared here
/// once and defaulted when absent (`[muscle]`, `[activation]`, `[protocol]`,
/// `[energetics]`, `[passive]` — on when present —, `[solver]`, `[output]`), followed by
/// the file's own fields as given; unknown keys are refused (with the TOML reader's line
/// and column). Every file kind (config, FIT, SWEEP, DESIGN) is declared with it, so a
/// section added here reaches all of them. By default a file takes every section;
/// `sections [a, b, …]` after the name takes only those (a fit's protocol comes from its
/// trials, so FIT takes no `[protocol]`). The macro derives `Debug` and `Deserialize`;
/// the caller adds other derives. The caller depends on `serde`.
#[macro_export]
macro_rules! config_sections {
    ($(#[$attr:meta])* $vis:vis struct $name:ident { $($own:tt)* }) => {
        $crate::config_sections! {
            $(#[$attr])* $vis struct $name
            sections [muscle, activation, protocol, energetics, passive, solver, output]
            { $($own)* }
        }
    };
    ($(#[$attr:meta])* $vis:vis struct $name:ident sections [$($sec:ident),* $(,)?] { $($own:tt)* }) => {
        $crate::config_sections! { @munch [$(#[$attr])*] [$vis] [$name] [$($sec)*] [] { $($own)* } }
    };
    (@munch $attrs:tt $vis:tt $name:tt [muscle $($rest:ident)*] [$($acc:tt)*] $own:tt) => {
        $crate::config_sections! { @munch $attrs $vis $name [$($rest)*] [$($acc)*
            #[serde(default)]
            pub muscle: $crate::params::Muscle,
        ] $own }
    };
    (@munch $attrs:tt $vis:tt $name:tt [activation $($rest:ident)*] [$($acc:tt)*] $own:tt) => {
        $crate::config_sections! { @munch $attrs $vis $name [$($rest)*] [$($acc)*
            #[serde(default)]
            pub activation: $crate::params::Activation,
        ] $own }
    };
    (@munch $attrs:tt $vis:tt $name:tt [protocol $($rest:ident)*] [$($acc:tt)*] $own:tt) => {
        $crate::config_sections! { @munch $attrs $vis $name [$($rest)*] [$($acc)*
            #[serde(default)]
            pub protocol: $crate::params::Protocol,
        ] $own }
    };
    (@munch $attrs:tt $vis:tt $name:tt [energetics $($rest:ident)*] [$($acc:tt)*] $own:tt) => {
        $crate::config_sections! { @munch $attrs $vis $name [$($rest)*] [$($acc)*
            #[serde(default)]
            pub energetics: $crate::params::Energetics,
        ] $own }
    };
    (@munch $attrs:tt $vis:tt $name:tt [passive $($rest:ident)*] [$($acc:tt)*] $own:tt) => {
        $crate::config_sections! { @munch $attrs $vis $name [$($rest)*] [$($acc)*
            /// The passive parallel element (MODEL.md §9.2): on when the table is present.
            #[serde(default, skip_serializing_if = "Option::is_none")]
            pub passive: Option<$crate::params::Passive>,
        ] $own }
    };
    (@munch $attrs:tt $vis:tt $name:tt [solver $($rest:ident)*] [$($acc:tt)*] $own:tt) => {
        $crate::config_sections! { @munch $attrs $vis $name [$($rest)*] [$($acc)*
            #[serde(default)]
            pub solver: $crate::params::SolverOptions,
        ] $own }
    };
    (@munch $attrs:tt $vis:tt $name:tt [output $($rest:ident)*] [$($acc:tt)*] $own:tt) => {
        $crate::config_sections! { @munch $attrs $vis $name [$($rest)*] [$($acc)*
            #[serde(default)]
            pub output: $crate::params::OutputOptions,
        ] $own }
    };
    (@munch [$($attr:tt)*] [$vis:vis] [$name:ident] [] [$($acc:tt)*] { $($own:tt)* }) => {
        $($attr)*
        #[derive(Debug, ::serde::Deserialize)]
        #[serde(deny_unknown_fields)]
        $vis struct $name {
            $($acc)*
            $($own)*
        }
    };
}

config_sections! {
    /// The forward model's config (INTERFACE.md "Config", its model sections).
    #[derive(Clone, Default, PartialEq, ::serde::Serialize)]
    pub struct Config {}
}

impl Config {
    /// Check every value against its documented range.
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.muscle.validate()?;
        self.activation.validate()?;
        self.protocol.validate()?;
        if self.activation.model == GateModel::Calcium {
            // The calcium model keeps its activator's Taylor steps for the whole run
            // (a few per release, about 0.5 kB each, MODEL.md §11.3).
            let pr = &self.protocol;
            let pulses = pr.max_pulses();
            check(
                "protocol.stim_frequency",
                pr.stim_frequency,
                pulses <= MAX_CALCIUM_PULSES,
                "gives more than 10^6 pulses in the run, the most the calcium model takes",
            )?;
        }
        self.solver.validate()?;
        if let Some(p) = &self.passive {
            p.validate()?;
        }
        self.output.validate(&self.protocol)
    }
}

/// The most stimulus pulses a calcium-model run takes from a config (its activator track
/// holds a few Taylor steps per release).
pub const MAX_CALCIUM_PULSES: f64 = 1e6;

impl OutputOptions {
    /// Check the trace step against its range, for a run of `protocol`.
    pub fn validate(&self, protocol: &Protocol) -> Result<(), ConfigError> {
        let dt = self.dt;
        check(
            "output.dt",
            dt,
            dt > 0.0 && protocol.run_duration() / dt <= 1e7,
            "must be > 0 and give at most 10^7 trace samples",
        )
    }
}

impl SolverOptions {
    /// Check every value against its documented range.
    pub fn validate(&self) -> Result<(), ConfigError> {
        check("solver.rtol", self.rtol, (1e-14..=1e-2).contains(&self.rtol), "must be in [1e-14, 1e-2]")?;
        check("solver.atol", self.atol, (1e-16..=1e-2).contains(&self.atol), "must be in [1e-16, 1e-2]")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_calcium_run_of_more_than_a_million_pulses_is_refused_before_it_allocates() {
        let mut c = Config::default();
        c.activation.model = GateModel::Calcium;
        (c.protocol.cycles, c.protocol.stim_frequency, c.protocol.duty) = (100_000, 100.0, 0.5);
        c.output.dt = 0.01;
        let e = c.validate().unwrap_err().to_string();
        assert!(e.contains("protocol.stim_frequency") && e.contains("10^6 pulses"), "{e}");
        // The same protocol is L&W's to run (its limit is 10^7 pulses), and a smaller one
        // the calcium model's.
        c.activation.model = GateModel::Twitch;
        assert!(c.validate().is_ok());
        (c.activation.model, c.protocol.cycles) = (GateModel::Calcium, 1000);
        assert!(c.validate().is_ok());
    }
}

//! The protocol array of an Aurora Scientific `.ddf` file (INTERFACE.md "Measured
//! data"): the actions the rig ran, with their parameters.

/// One protocol action with its parameters.
#[derive(Clone, Debug, PartialEq)]
pub enum Action {
    /// Offset s, pulse Hz, width ms, pulses per train, train Hz.
    StimulusTrain {
        offset_s: f64,
        pulse_hz: f64,
        width_ms: f64,
        pulses: u32,
        train_hz: f64,
    },
    /// Cycle Hz, amplitude (zero to peak, file units), cycles.
    SineWave {
        frequency_hz: f64,
        amplitude: f64,
        cycles: f64,
    },
    /// Offset s, width ms.
    StimulusTwitch {
        offset_s: f64,
        width_ms: f64,
    },
    /// Offset s, pulse Hz, width ms, duration s.
    StimulusTetanus {
        offset_s: f64,
        pulse_hz: f64,
        width_ms: f64,
        duration_s: f64,
    },
    Stop,
}

/// A row of the protocol array.
#[derive(Clone, Debug, PartialEq)]
pub struct ProtocolStep {
    /// Wait before the action, s.
    pub wait_s: f64,
    pub action: Action,
    pub port: String,
}

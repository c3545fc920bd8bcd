//! Grouping stimulus pulses into trains, MODEL.md §8.

use hillfit_model::activation::Train;

/// Group ascending pulse times into trains. With a protocol train frequency `f`, a pulse
/// at least `0.95/f` after its train's onset starts the next train (pulse times are
/// quantised to samples, so a whole period may read a sample short); otherwise a
/// pulse more than `gap` after the previous one starts a new train, `gap` defaulting to
/// 2.5 × the shortest inter-pulse interval. A train lasts from its first pulse to one
/// pulse interval after its last (`fallback_s` for a single pulse), the span the
/// `block` gate stays open. The loop runs over the pulses, whatever their values: NaN
/// or infinite times give odd trains, never a hang or a panic.
pub fn group_trains(pulses: &[f64], gap: Option<f64>, train_frequency: Option<f64>, fallback_s: f64) -> Vec<Train> {
    if pulses.is_empty() {
        return Vec::new();
    }
    let min_interval = pulses.windows(2).map(|w| w[1] - w[0]).filter(|d| *d > 0.0).fold(f64::INFINITY, f64::min);
    let gap = gap.unwrap_or(2.5 * min_interval);
    let mut groups: Vec<Vec<f64>> = Vec::new();
    for (i, &t) in pulses.iter().enumerate() {
        let new_train = match (groups.last(), train_frequency) {
            (None, _) => true,
            (Some(g), Some(f)) => t - g[0] >= 0.95 / f,
            (Some(_), None) => t - pulses[i - 1] > gap,
        };
        if new_train {
            groups.push(vec![t]);
        } else if let Some(g) = groups.last_mut() {
            g.push(t);
        }
    }
    groups
        .into_iter()
        .map(|p| {
            let interval = if p.len() > 1 { (p[p.len() - 1] - p[0]) / (p.len() - 1) as f64 } else { fallback_s };
            Train { onset: p[0], duration: p[p.len() - 1] - p[0] + interval, pulses: p }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn trains_split_at_gaps_and_by_protocol_period() {
        let p = [0.0, 0.01, 0.02, 0.1, 0.11, 0.5];
        let t = group_trains(&p, None, None, 0.005);
        assert_eq!(t.len(), 3);
        assert_eq!(t[0].pulses, vec![0.0, 0.01, 0.02]);
        assert!((t[0].duration - 0.03).abs() < 1e-15);
        assert_eq!(t[2].pulses, vec![0.5]);
        assert_eq!(t[2].duration, 0.005);
        // A train frequency of 5 Hz: a new train 0.19 s or more after the last onset.
        let t = group_trains(&p, None, Some(5.0), 0.005);
        assert_eq!(t.iter().map(|t| t.pulses.len()).collect::<Vec<_>>(), vec![5, 1]);
        let t = group_trains(&[0.0, 0.1, 0.1999, 0.3], None, Some(5.0), 0.005);
        assert_eq!(t.iter().map(|t| t.pulses.len()).collect::<Vec<_>>(), vec![2, 2]);
        assert!(group_trains(&[], None, None, 0.0).is_empty());
    }
}

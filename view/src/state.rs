//! A zone's state and its colour, as the paper's operators saw it in green,
//! yellow and red panels (Seraji & Bon, the operator display).

/// Where a zone's nearest obstacle stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ZoneState {
    /// Farther than the detection threshold: the loop does not act.
    Clear,
    /// Within the threshold but outside the stand-off distance d_r.
    Within,
    /// At or inside d_r: the perturbation acts (paper eq. 2, docs/method.md §3).
    Inside,
}

impl ZoneState {
    /// The state of an obstacle at surface distance `distance` with
    /// stand-off `stand_off` under detection threshold `threshold` (m).
    /// A non-finite distance counts as inside (nothing shown as safe that
    /// was not measured).
    pub fn of(distance: f64, stand_off: f64, threshold: f64) -> Self {
        if !(distance > stand_off) {
            ZoneState::Inside
        } else if distance <= threshold {
            ZoneState::Within
        } else {
            ZoneState::Clear
        }
    }

    /// Its colour (RGBA): green, amber, red.
    pub fn rgba(self) -> [u8; 4] {
        match self {
            ZoneState::Clear => [40, 170, 70, 255],
            ZoneState::Within => [235, 170, 20, 255],
            ZoneState::Inside => [215, 35, 35, 255],
        }
    }

    /// Its name in displays.
    pub fn name(self) -> &'static str {
        match self {
            ZoneState::Clear => "clear",
            ZoneState::Within => "within threshold",
            ZoneState::Inside => "inside stand-off",
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn states_switch_at_the_stand_off_and_at_the_threshold() {
        let (d_r, th) = (0.1, 0.3);
        assert_eq!(ZoneState::of(0.0999, d_r, th), ZoneState::Inside);
        assert_eq!(ZoneState::of(0.1, d_r, th), ZoneState::Inside);
        assert_eq!(ZoneState::of(0.1001, d_r, th), ZoneState::Within);
        assert_eq!(ZoneState::of(0.3, d_r, th), ZoneState::Within);
        assert_eq!(ZoneState::of(0.3001, d_r, th), ZoneState::Clear);
        assert_eq!(ZoneState::of(f64::NAN, d_r, th), ZoneState::Inside);
        assert_ne!(ZoneState::Clear.rgba(), ZoneState::Within.rgba());
        assert_ne!(ZoneState::Within.rgba(), ZoneState::Inside.rgba());
    }
}

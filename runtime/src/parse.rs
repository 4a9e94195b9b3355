//! Parsing of command-line numbers: comma-separated lists of finite floats.

/// A bad command-line value.
#[derive(Debug, thiserror::Error)]
pub enum ParseError {
    #[error("expected {expected} comma-separated numbers, found {found}")]
    /// The wrong number of values.
    Count {
        /// How many were wanted.
        expected: usize,
        /// How many were given.
        found: usize,
    },
    #[error("`{0}` is not a number")]
    /// A value that is not a number.
    NotNumber(String),
    #[error("`{0}` is not finite")]
    /// A value that is NaN or infinite.
    NotFinite(String),
}

/// Parse exactly `N` finite comma-separated numbers.
pub fn floats<const N: usize>(s: &str) -> Result<[f64; N], ParseError> {
    let parts: Vec<&str> = s.split(',').map(str::trim).filter(|p| !p.is_empty()).collect();
    if parts.len() != N {
        return Err(ParseError::Count { expected: N, found: parts.len() });
    }
    let mut out = [0.0; N];
    for (o, p) in out.iter_mut().zip(parts) {
        let x: f64 = p.parse().map_err(|_| ParseError::NotNumber(p.to_owned()))?;
        if !x.is_finite() {
            return Err(ParseError::NotFinite(p.to_owned()));
        }
        *o = x;
    }
    Ok(out)
}

/// A clap value parser for `N` numbers.
pub fn floats_arg<const N: usize>(s: &str) -> Result<[f64; N], String> {
    floats::<N>(s).map_err(|e| e.to_string())
}

/// The longest `--duration` any binary takes (s): about 115 days.
pub const MAX_SECONDS: f64 = 1e7;

/// A clap value parser for `--duration`: finite seconds in (0, 1e7].
pub fn seconds_arg(s: &str) -> Result<f64, String> {
    let x: f64 = s.trim().parse().map_err(|_| format!("`{s}` is not a number of seconds"))?;
    if !(x > 0.0 && x <= MAX_SECONDS) {
        return Err(format!("`{s}` s is not in (0, {MAX_SECONDS:e}] s"));
    }
    Ok(x)
}

/// A clap value parser for a unit's status rate: [1, 10000] Hz.
pub fn unit_rate_arg(s: &str) -> Result<f64, String> {
    hz(s, 10_000.0)
}

/// A clap value parser for a command rate: [1, 1000] Hz.
pub fn command_rate_arg(s: &str) -> Result<f64, String> {
    hz(s, 1_000.0)
}

fn hz(s: &str, max: f64) -> Result<f64, String> {
    let x: f64 = s.trim().parse().map_err(|_| format!("`{s}` is not a rate in Hz"))?;
    if !(x >= 1.0 && x <= max) {
        return Err(format!("`{s}` Hz is not in [1, {max}] Hz"));
    }
    Ok(x)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn durations_and_rates_out_of_range_are_refused() {
        for bad in ["1e300", "1e19", "0", "-1", "NaN", "inf", "x"] {
            assert!(seconds_arg(bad).is_err(), "{bad}");
        }
        assert_eq!(seconds_arg("8.5"), Ok(8.5));
        for bad in ["1e-300", "0.5", "20000", "NaN"] {
            assert!(unit_rate_arg(bad).is_err(), "{bad}");
        }
        assert_eq!(unit_rate_arg("400"), Ok(400.0));
        assert!(command_rate_arg("2000").is_err() && command_rate_arg("50").is_ok());
    }

    #[test]
    fn rejects_wrong_count_nan_and_words() {
        assert!(floats::<3>("1,2").is_err());
        assert!(floats::<2>("1,NaN").is_err());
        assert!(floats::<2>("1,inf").is_err());
        assert!(floats::<2>("1,x").is_err());
        assert_eq!(floats::<3>(" 1, -2.5,3e-1 ").ok(), Some([1.0, -2.5, 0.3]));
    }
}

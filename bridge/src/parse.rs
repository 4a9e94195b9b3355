//! Parsing of command-line numbers: comma-separated lists of finite floats.

/// A bad command-line value.
#[derive(Debug, thiserror::Error)]
pub enum ParseError {
    #[error("expected {expected} comma-separated numbers, found {found}")]
    Count { expected: usize, found: usize },
    #[error("`{0}` is not a number")]
    NotNumber(String),
    #[error("`{0}` is not finite")]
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rejects_wrong_count_nan_and_words() {
        assert!(floats::<3>("1,2").is_err());
        assert!(floats::<2>("1,NaN").is_err());
        assert!(floats::<2>("1,inf").is_err());
        assert!(floats::<2>("1,x").is_err());
        assert_eq!(floats::<3>(" 1, -2.5,3e-1 ").ok(), Some([1.0, -2.5, 0.3]));
    }
}

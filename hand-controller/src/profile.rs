//! Scripted teleoperation profiles: a list of segments, each a constant
//! rate in the 7 task coordinates `[vx, vy, vz, wx, wy, wz, φ̇]`
//! (m/s, rad/s; rotations as a world rotation vector) held for a duration,
//! with the dead-man pressed or released.
//!
//! Script files (TOML):
//! ```toml
//! [[segment]]
//! rate = [0.0, 0.05, 0.0, 0.0, 0.0, 0.0, 0.0]
//! duration = 2.0
//! enable = true          # default true
//! ```

use serde::Deserialize;

/// One constant-rate stretch.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Segment {
    /// Tool x, y, z (m/s), roll, pitch, yaw rates (rad/s), arm angle rate (rad/s).
    pub rate: [f64; 7],
    /// How long (s).
    pub duration: f64,
    /// The dead-man (default pressed).
    #[serde(default = "yes")]
    pub enable: bool,
}

fn yes() -> bool {
    true
}

/// The most segments a profile may have.
pub const MAX_SEGMENTS: usize = 10_000;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Script {
    segment: Vec<Segment>,
}

/// Why a profile is refused.
#[derive(Debug, thiserror::Error)]
pub enum ProfileError {
    /// The file is not a profile.
    #[error("{file}: {message}")]
    Parse {
        /// The file.
        file: String,
        /// Why.
        message: String,
    },
    /// A segment is out of range.
    #[error("{file}: segment {index}: {reason}")]
    Segment {
        /// The file.
        file: String,
        /// The segment, from 1.
        index: usize,
        /// Why.
        reason: String,
    },
    /// A built-in profile's settings are out of range.
    #[error("{0}")]
    Bad(String),
}

/// A profile: segments in order.
#[derive(Debug, Clone, PartialEq)]
pub struct Profile {
    /// The segments.
    pub segments: Vec<Segment>,
}

impl Profile {
    fn checked(segments: Vec<Segment>, file: &str) -> Result<Self, ProfileError> {
        for (i, s) in segments.iter().enumerate() {
            if !(s.duration.is_finite() && s.duration > 0.0) {
                return Err(ProfileError::Segment {
                    file: file.into(),
                    index: i,
                    reason: "duration must be > 0".into(),
                });
            }
            if !s.rate.iter().all(|x| x.is_finite()) {
                return Err(ProfileError::Segment {
                    file: file.into(),
                    index: i,
                    reason: "rate must be finite".into(),
                });
            }
        }
        if segments.is_empty() {
            return Err(ProfileError::Bad(format!("{file}: no segments")));
        }
        if segments.len() > MAX_SEGMENTS {
            return Err(ProfileError::Bad(format!(
                "{file}: {} segments, at most {MAX_SEGMENTS}",
                segments.len()
            )));
        }
        Ok(Profile { segments })
    }

    /// A TOML script.
    pub fn from_toml(text: &str, file: &str) -> Result<Self, ProfileError> {
        let s: Script = toml::from_str(text)
            .map_err(|e| ProfileError::Parse { file: file.into(), message: e.to_string() })?;
        Self::checked(s.segment, file)
    }

    /// The Experiment 1 diamond in the y–z plane: from the centre out to
    /// +y, round the four corners, back to the centre, at `speed` (m/s),
    /// half-diagonal `size` (m).
    pub fn diamond(size: f64, speed: f64) -> Result<Self, ProfileError> {
        if !(size > 0.0 && speed > 0.0 && size.is_finite() && speed.is_finite()) {
            return Err(ProfileError::Bad("diamond needs size and speed > 0".into()));
        }
        let corners =
            [(0.0, 0.0), (size, 0.0), (0.0, size), (-size, 0.0), (0.0, -size), (size, 0.0), (0.0, 0.0)];
        let mut segs = Vec::new();
        for w in corners.windows(2) {
            let (dy, dz): (f64, f64) = (w[1].0 - w[0].0, w[1].1 - w[0].1);
            let len = dy.hypot(dz);
            let t = len / speed;
            segs.push(Segment { rate: [0.0, dy / t, dz / t, 0.0, 0.0, 0.0, 0.0], duration: t, enable: true });
        }
        Self::checked(segs, "diamond")
    }

    /// Out and back along one coordinate (0–6: x y z wx wy wz φ).
    pub fn sweep(axis: usize, amplitude: f64, speed: f64) -> Result<Self, ProfileError> {
        if axis > 6 || !(amplitude > 0.0 && speed > 0.0 && amplitude.is_finite() && speed.is_finite()) {
            return Err(ProfileError::Bad("sweep needs an axis 0..6 and amplitude, speed > 0".into()));
        }
        let mut r = [0.0; 7];
        r[axis] = speed;
        let out = Segment { rate: r, duration: amplitude / speed, enable: true };
        r[axis] = -speed;
        let back = Segment { rate: r, duration: amplitude / speed, enable: true };
        Self::checked(vec![out, back], "sweep")
    }

    /// The whole profile's length (s).
    pub fn duration(&self) -> f64 {
        self.segments.iter().map(|s| s.duration).sum()
    }

    /// The segment in force at time `t` (`None` past the end).
    pub fn at(&self, t: f64) -> Option<&Segment> {
        let mut acc = 0.0;
        for s in &self.segments {
            acc += s.duration;
            if t < acc {
                return Some(s);
            }
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_diamond_closes() {
        let p = Profile::diamond(0.2, 0.05).unwrap_or_else(|e| panic!("{e}"));
        let (mut y, mut z) = (0.0, 0.0);
        for s in &p.segments {
            y += s.rate[1] * s.duration;
            z += s.rate[2] * s.duration;
        }
        assert!(y.abs() < 1e-12 && z.abs() < 1e-12);
        // Six legs: out, four sides, back; 0.2 + 4·0.2√2 + 0.2 m at 5 cm/s.
        assert_eq!(p.segments.len(), 6);
        assert!((p.duration() - (0.4 + 0.8 * 2f64.sqrt()) / 0.05).abs() < 1e-9);
    }

    #[test]
    fn bad_scripts_name_the_file_and_segment() {
        let e = Profile::from_toml("[[segment]]\nrate = [0,0,0,0,0,0,0]\nduration = -1\n", "s.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("s.toml") && e.contains("segment 0") && e.contains("duration"), "{e}");
        let e = Profile::from_toml("[[segment]]\nrate = [0,0,0]\nduration = 1\n", "s.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("s.toml"), "{e}");
        assert!(Profile::sweep(7, 0.1, 0.1).is_err());
    }
}

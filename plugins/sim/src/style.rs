//! Hairstyles: named direction fields on the scalp along which the rest shape of every strand is
//! laid out from its root.

use crate::head::ROOT_AZIMUTH_MAX;
use std::fmt;

/// A hairstyle the simulator can lay out.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Style {
    /// Brushed straight down (the paper's initial state).
    Natural,
    /// A parting at `fraction` of the hairline's width from its image-left end; hair on each side
    /// is combed away from it (0.5 = centre parting, `part-5-5`).
    Part { fraction: f64 },
    /// All hair combed towards image-left (`left = true`) or image-right, curving down.
    Swept { left: bool },
}

/// Names accepted by [`Style::parse`], for messages.
pub const STYLE_HELP: &str = "natural, part-5-5, part-7-3, part-A-B (A:B = hair image-left : \
image-right of the parting, e.g. part-6-4), part:F (parting at fraction F in (0, 1) of the \
hairline from image-left), swept-left, swept-right";

impl Style {
    /// Parses a style name (see [`STYLE_HELP`]).
    pub fn parse(name: &str) -> Result<Style, String> {
        let bad = || format!("unknown hairstyle `{name}`; known: {STYLE_HELP}");
        match name {
            "natural" => return Ok(Style::Natural),
            "swept-left" => return Ok(Style::Swept { left: true }),
            "swept-right" => return Ok(Style::Swept { left: false }),
            _ => {}
        }
        let fraction = if let Some(rest) = name.strip_prefix("part-") {
            let (a, b) = rest.split_once('-').ok_or_else(bad)?;
            let a: f64 = a.parse().map_err(|_| bad())?;
            let b: f64 = b.parse().map_err(|_| bad())?;
            if !(a > 0.0 && b > 0.0 && a.is_finite() && b.is_finite()) {
                return Err(format!(
                    "hairstyle `{name}`: both parts of A-B must be positive"
                ));
            }
            a / (a + b)
        } else if let Some(rest) = name.strip_prefix("part:") {
            rest.parse::<f64>().map_err(|_| bad())?
        } else {
            return Err(bad());
        };
        if !(0.05..=0.95).contains(&fraction) {
            return Err(format!(
                "hairstyle `{name}`: the parting must lie between 5% and 95% of the hairline, got {:.0}%",
                fraction * 100.0
            ));
        }
        Ok(Style::Part { fraction })
    }

    /// Azimuth of the parting, if the style has one.
    pub fn parting_azimuth(&self) -> Option<f64> {
        match self {
            Style::Part { fraction } => Some(ROOT_AZIMUTH_MAX * (2.0 * fraction - 1.0) * 0.8),
            _ => None,
        }
    }

    /// The combing angle from "straight down the head" towards image-right (radians) of a strand
    /// rooted at azimuth `root_phi`, at azimuth `phi` after `arc` metres along it.
    pub fn angle(&self, root_phi: f64, phi: f64, arc: f64) -> f64 {
        // away from the middle a little, as hair falls round a head
        let spread = 0.22 * phi;
        match *self {
            Style::Natural => spread,
            Style::Part { .. } => {
                let part = self.parting_azimuth().unwrap_or(0.0);
                let side = if root_phi >= part { 1.0 } else { -1.0 };
                let near = (-(phi - part).abs() / 0.9).exp();
                let sweep = 1.25 * near * (0.55 + 0.45 * (-arc / 0.05).exp());
                side * sweep + spread * (1.0 - near)
            }
            Style::Swept { left } => {
                let side = if left { -1.0 } else { 1.0 };
                // stronger sweep where the hair starts, curving down towards the far side
                let far = (side * phi / ROOT_AZIMUTH_MAX).clamp(-1.0, 1.0);
                let sweep = 1.05 * (0.6 + 0.4 * (-arc / 0.05).exp()) * (1.0 - 0.45 * far.max(0.0));
                side * sweep + 0.5 * spread
            }
        }
    }
}

impl fmt::Display for Style {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Style::Natural => f.write_str("natural"),
            Style::Part { fraction } => write!(f, "part:{fraction}"),
            Style::Swept { left: true } => f.write_str("swept-left"),
            Style::Swept { left: false } => f.write_str("swept-right"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_parse() {
        assert_eq!(Style::parse("natural"), Ok(Style::Natural));
        assert_eq!(Style::parse("part-5-5"), Ok(Style::Part { fraction: 0.5 }));
        assert_eq!(Style::parse("part-7-3"), Ok(Style::Part { fraction: 0.7 }));
        assert_eq!(
            Style::parse("part:0.25"),
            Ok(Style::Part { fraction: 0.25 })
        );
        assert_eq!(Style::parse("swept-left"), Ok(Style::Swept { left: true }));
        assert!(Style::parse("mohawk").unwrap_err().contains("part-5-5"));
        assert!(Style::parse("part-0-5").is_err());
        assert!(Style::parse("part:1.5").is_err());
    }

    #[test]
    fn centre_parting_combs_each_side_away() {
        let s = Style::parse("part-5-5").unwrap();
        assert!(s.angle(0.1, 0.1, 0.0) > 0.8);
        assert!(s.angle(-0.1, -0.1, 0.0) < -0.8);
        assert!(Style::Natural.angle(0.0, 0.0, 0.0).abs() < 1e-12);
    }
}

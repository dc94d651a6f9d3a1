//! Units of length carried by a mesh.

use std::fmt;
use std::str::FromStr;

/// The unit of length of a mesh's model-space coordinates.
///
/// Mesh formats rarely record a unit (OBJ and PLY never do; glTF is metres by
/// specification). movemap keeps the unit beside the coordinates so that maps
/// and rigs can convert between subjects measured in different units
/// (ICT-FaceKit and MediaPipe are in centimetres, MakeHuman in decimetres).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum LengthUnit {
    /// Millimetres.
    Millimetre,
    /// Centimetres.
    Centimetre,
    /// Decimetres.
    Decimetre,
    /// Metres.
    Metre,
    /// Not known: the file did not say and the user did not tell.
    #[default]
    Unknown,
}

impl LengthUnit {
    /// All units, known ones first.
    pub const ALL: [LengthUnit; 5] = [
        LengthUnit::Millimetre,
        LengthUnit::Centimetre,
        LengthUnit::Decimetre,
        LengthUnit::Metre,
        LengthUnit::Unknown,
    ];

    /// The short symbol: `mm`, `cm`, `dm`, `m`, or `unknown`.
    pub fn symbol(self) -> &'static str {
        match self {
            LengthUnit::Millimetre => "mm",
            LengthUnit::Centimetre => "cm",
            LengthUnit::Decimetre => "dm",
            LengthUnit::Metre => "m",
            LengthUnit::Unknown => "unknown",
        }
    }

    /// How many metres one unit is, or `None` when the unit is unknown.
    ///
    /// ```
    /// use movemap_core::LengthUnit;
    /// assert_eq!(LengthUnit::Centimetre.metres_per_unit(), Some(0.01));
    /// assert_eq!(LengthUnit::Unknown.metres_per_unit(), None);
    /// ```
    pub fn metres_per_unit(self) -> Option<f64> {
        match self {
            LengthUnit::Millimetre => Some(0.001),
            LengthUnit::Centimetre => Some(0.01),
            LengthUnit::Decimetre => Some(0.1),
            LengthUnit::Metre => Some(1.0),
            LengthUnit::Unknown => None,
        }
    }

    /// The factor that converts a length in `self` into a length in `to`,
    /// or `None` when either unit is unknown.
    ///
    /// ```
    /// use movemap_core::LengthUnit;
    /// let mm_per_cm = LengthUnit::Centimetre.scale_to(LengthUnit::Millimetre);
    /// assert!((mm_per_cm.unwrap() - 10.0).abs() < 1e-12);
    /// ```
    pub fn scale_to(self, to: LengthUnit) -> Option<f64> {
        Some(self.metres_per_unit()? / to.metres_per_unit()?)
    }
}

/// A vector of lengths multiplied by a change-of-unit `factor` (as
/// [`LengthUnit::scale_to`] gives it), in double precision and rounded once
/// to `f32`: how a mesh's positions and deltas change unit everywhere.
pub fn rescaled(v: glam::Vec3, factor: f64) -> glam::Vec3 {
    (v.as_dvec3() * factor).as_vec3()
}

impl fmt::Display for LengthUnit {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.symbol())
    }
}

/// The error for a unit name that is not one of `mm`, `cm`, `dm`, `m`, `unknown`.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown unit of length {0:?}: expected one of mm, cm, dm, m, unknown")]
pub struct ParseLengthUnitError(pub String);

impl FromStr for LengthUnit {
    type Err = ParseLengthUnitError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.trim().to_ascii_lowercase().as_str() {
            "mm" | "millimetre" | "millimeter" | "millimetres" | "millimeters" => {
                Ok(LengthUnit::Millimetre)
            }
            "cm" | "centimetre" | "centimeter" | "centimetres" | "centimeters" => {
                Ok(LengthUnit::Centimetre)
            }
            "dm" | "decimetre" | "decimeter" | "decimetres" | "decimeters" => {
                Ok(LengthUnit::Decimetre)
            }
            "m" | "metre" | "meter" | "metres" | "meters" => Ok(LengthUnit::Metre),
            "unknown" | "" => Ok(LengthUnit::Unknown),
            _ => Err(ParseLengthUnitError(s.to_string())),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn symbols_parse_back() {
        for unit in LengthUnit::ALL {
            assert_eq!(unit.symbol().parse::<LengthUnit>(), Ok(unit));
        }
        assert!("furlong".parse::<LengthUnit>().is_err());
    }

    #[test]
    fn scale_between_units() {
        let dm_to_cm = LengthUnit::Decimetre.scale_to(LengthUnit::Centimetre);
        assert!((dm_to_cm.unwrap_or(0.0) - 10.0).abs() < 1e-12);
        assert_eq!(LengthUnit::Unknown.scale_to(LengthUnit::Metre), None);
    }
}

//! Checked values of command-line flags: every size has one bound, every
//! number is finite and within a range that makes sense, and large buffers
//! are estimated against the memory the machine has before they are made.

use anyhow::{bail, Result};

/// A map or frame size in pixels (`--size`), within
/// [`movemap_core::MIN_SIZE_PX`]..=[`movemap_core::MAX_SIZE_PX`].
pub fn size_px(text: &str) -> Result<u32, String> {
    let size: u32 = text
        .parse()
        .map_err(|_| format!("{text:?} is not a whole number of pixels"))?;
    movemap_core::check_size_px([size; 2])?;
    Ok(size)
}

fn number(text: &str) -> Result<f64, String> {
    let value: f64 = text
        .trim()
        .parse()
        .map_err(|_| format!("{text:?} is not a number"))?;
    if !value.is_finite() {
        return Err(format!("{text:?} is not finite"));
    }
    Ok(value)
}

fn within(text: &str, lo: f64, hi: f64) -> Result<f64, String> {
    let value = number(text)?;
    if !(lo..=hi).contains(&value) {
        return Err(format!("{} is out of range ({lo} to {hi})", text.trim()));
    }
    Ok(value)
}

/// A length or smoothing ≥ 0 (`--smoothing`, `--fade-px`): finite, at most 10⁶.
pub fn non_negative(text: &str) -> Result<f64, String> {
    within(text, 0.0, 1e6)
}

/// A positive width (`--kernel-width`, pixels): finite, above 0, at most 10⁶.
pub fn positive(text: &str) -> Result<f64, String> {
    let value = within(text, 0.0, 1e6)?;
    if value <= 0.0 {
        return Err(format!("{value} must be above 0"));
    }
    Ok(value)
}

/// A margin as a fraction of the frame (`--margin`): 0 to 0.45.
pub fn margin(text: &str) -> Result<f64, String> {
    within(text, 0.0, 0.45)
}

/// A fraction 0 to 1 (`--min-confidence`).
pub fn fraction(text: &str) -> Result<f32, String> {
    within(text, 0.0, 1.0).map(|v| v as f32)
}

/// An expression intensity or weight (`--intensity`, `--weights`): −10 to 10
/// (1 is the full expression; beyond a few times that a face tears).
pub fn intensity(text: &str) -> Result<f32, String> {
    within(text, -10.0, 10.0).map(|v| v as f32)
}

/// A frame rate (`--fps`): above 0, at most 1000.
pub fn fps(text: &str) -> Result<f64, String> {
    let value = within(text, 0.0, 1000.0)?;
    if value <= 0.0 {
        return Err(format!("{value} must be above 0"));
    }
    Ok(value)
}

/// The memory this machine has available, in bytes (`MemAvailable` of
/// `/proc/meminfo`; `None` where it cannot be read).
pub fn available_memory_bytes() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
}

/// Refuses work whose buffers would take `bytes_at(size)` bytes at
/// `size_px` when that is more than the machine has available, naming the
/// largest size that fits. `what` names the work (`--size 8192: 57 maps`).
pub fn check_memory(what: &str, size_px: u32, bytes_at: impl Fn(u32) -> u64) -> Result<()> {
    let Some(available) = available_memory_bytes() else {
        return Ok(());
    };
    let needed = bytes_at(size_px);
    if needed <= available {
        return Ok(());
    }
    let fits = (movemap_core::MIN_SIZE_PX..=size_px)
        .rev()
        .step_by(16)
        .find(|s| bytes_at(*s) <= available);
    let gb = |b: u64| b as f64 / 1e9;
    match fits {
        Some(s) => bail!(
            "{what} would need about {:.1} GB at {size_px} px; this machine has {:.1} GB available: at most --size {s} fits",
            gb(needed),
            gb(available)
        ),
        None => bail!(
            "{what} would need about {:.1} GB; this machine has {:.1} GB available",
            gb(needed),
            gb(available)
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_are_finite_and_in_range() {
        assert_eq!(size_px("512"), Ok(512));
        for bad in ["0", "8", "8193", "100000", "-1", "x"] {
            assert!(size_px(bad).is_err(), "{bad}");
        }
        for bad in ["NaN", "nan", "inf", "-inf", "1e30", "-0.5"] {
            assert!(non_negative(bad).is_err(), "{bad}");
        }
        assert_eq!(non_negative("0"), Ok(0.0));
        assert!(positive("0").is_err());
        assert!(margin("0.5").is_err() && margin("0.05").is_ok());
        assert!(intensity("1e30").is_err() && intensity("-1").is_ok());
        assert!(fraction("1.5").is_err() && fraction("0.75").is_ok());
        assert!(fps("0").is_err() && fps("60").is_ok());
    }

    #[test]
    fn memory_beyond_the_machine_names_what_fits() {
        let err =
            check_memory("test", 8192, |s| u64::from(s).pow(2) * 1_000_000).expect_err("too much");
        let text = err.to_string();
        assert!(
            text.contains("at most --size") || text.contains("available"),
            "{text}"
        );
        assert!(check_memory("test", 16, |_| 1).is_ok());
    }
}

/// How a maps file stores its displacements (`--precision`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum MapsPrecision {
    /// 16-bit floats: within 2⁻¹¹ of each value, half the bytes.
    Half,
    /// 32-bit floats: exact.
    Float,
}

impl From<MapsPrecision> for movemap_io::maps_exr::Precision {
    fn from(precision: MapsPrecision) -> Self {
        match precision {
            MapsPrecision::Half => movemap_io::maps_exr::Precision::Half,
            MapsPrecision::Float => movemap_io::maps_exr::Precision::Float,
        }
    }
}

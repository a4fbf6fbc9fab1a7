//! Byte counts as users write them: `1073741824`, `512MiB`, `2 GiB`, `64M`
//! (K, M, G, T and KiB .. TiB are powers of 1024; kB, MB, GB, TB powers of
//! 1000, as storage vendors use them).

/// Parses a byte count (see the module notes); the error names the text.
pub fn parse(text: &str) -> Result<u64, String> {
    let t = text.trim();
    let split = t
        .find(|c: char| !(c.is_ascii_digit() || c == '.'))
        .unwrap_or(t.len());
    let (num, unit) = t.split_at(split);
    let scale: f64 = match unit.trim() {
        "" | "B" => 1.0,
        "K" | "KiB" => 1024.0,
        "M" | "MiB" => 1024.0 * 1024.0,
        "G" | "GiB" => 1024.0 * 1024.0 * 1024.0,
        "T" | "TiB" => 1024.0 * 1024.0 * 1024.0 * 1024.0,
        "kB" | "KB" => 1e3,
        "MB" => 1e6,
        "GB" => 1e9,
        "TB" => 1e12,
        _ => {
            return Err(format!(
                "{text:?} is not a byte count: the unit must be one of B, K/KiB, M/MiB, G/GiB, \
                 T/TiB (powers of 1024) or kB, MB, GB, TB (powers of 1000)"
            ))
        }
    };
    let value: f64 = num
        .parse()
        .map_err(|_| format!("{text:?} is not a byte count: expected a number, then a unit"))?;
    let bytes = value * scale;
    if !(bytes.is_finite() && (1.0..1.8e19).contains(&bytes)) {
        return Err(format!(
            "{text:?} is not a usable byte count: it must be at least 1 byte and below 16 EiB"
        ));
    }
    Ok(bytes.round() as u64)
}

/// A byte count for messages, in the largest binary unit that keeps it at
/// least 1 (`512 B`, `1.50 KiB`, `2.00 GiB`): text [`parse`] reads back to
/// within the rounding of its two decimals.
pub fn show(bytes: u64) -> String {
    const UNITS: [&str; 4] = ["KiB", "MiB", "GiB", "TiB"];
    if bytes < 1024 {
        return format!("{bytes} B");
    }
    let mut v = bytes as f64 / 1024.0;
    let mut unit = 0;
    while v >= 1024.0 && unit + 1 < UNITS.len() {
        v /= 1024.0;
        unit += 1;
    }
    format!("{v:.2} {}", UNITS[unit])
}

/// Serde: an optional byte count given as an integer or a string ([`parse`]).
pub fn deserialize_opt<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Option<u64>, D::Error> {
    use serde::Deserialize;
    #[derive(Deserialize)]
    #[serde(untagged)]
    enum Raw {
        Int(i64),
        Text(String),
    }
    match Option::<Raw>::deserialize(d)? {
        None => Ok(None),
        Some(Raw::Int(n)) if n >= 1 => Ok(Some(n as u64)),
        Some(Raw::Int(n)) => Err(serde::de::Error::custom(format!(
            "a byte count must be at least 1, got {n}"
        ))),
        Some(Raw::Text(s)) => parse(&s).map(Some).map_err(serde::de::Error::custom),
    }
}

#[cfg(test)]
mod tests {
    use super::{parse, show};

    #[test]
    fn units_and_refusals() {
        assert_eq!(parse("1073741824"), Ok(1 << 30));
        assert_eq!(parse("512MiB"), Ok(512 << 20));
        assert_eq!(parse(" 2 GiB "), Ok(2 << 30));
        assert_eq!(parse("64M"), Ok(64 << 20));
        assert_eq!(parse("1.5K"), Ok(1536));
        assert_eq!(parse("3MB"), Ok(3_000_000));
        for bad in ["", "MiB", "12 parsecs", "0", "-5M", "1e400", "nan", "1..2G"] {
            assert!(parse(bad).is_err(), "{bad:?}");
        }
    }

    #[test]
    fn shown_counts_read_back() {
        assert_eq!(show(512), "512 B");
        assert_eq!(show(1536), "1.50 KiB");
        assert_eq!(show(2 << 30), "2.00 GiB");
        // Two decimals in the unit: within 0.5 % of the count (and exact
        // below 1 KiB).
        for n in [
            1,
            1023,
            1024,
            1025,
            99_999,
            123_456_789,
            5 << 40,
            u64::MAX / 3,
        ] {
            let back = parse(&show(n)).unwrap() as f64;
            assert!(
                (back - n as f64).abs() <= n as f64 * 0.005,
                "{n}: {}",
                show(n)
            );
        }
    }
}

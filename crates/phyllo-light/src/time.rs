//! Times with their zone: ISO 8601 / RFC 3339 date-times with a UTC offset
//! (`2006-08-01T09:00:00-05:00`, `2006-08-01 09:00-05:00`, `2006-08-01T14:00:00Z`).
//! A time without a zone is refused: the sun's position is off by 15° per hour of a wrong
//! zone, and a table's times are often written in local time without saying which.
//! Named zones (`America/Chicago`) are not read: write the offset that was in force.

use crate::error::{LightError, Result};

/// An instant with the UTC offset it was written in.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ZonedTime {
    /// Seconds since 1970-01-01T00:00:00Z (UTC; leap seconds not counted, as POSIX time).
    pub unix_s: f64,
    /// The offset of the zone it was written in (minutes east of UTC).
    pub offset_min: i32,
}

/// Days from 1970-01-01 to a proleptic Gregorian date (Hinnant's `days_from_civil`).
pub fn days_from_civil(year: i64, month: u32, day: u32) -> i64 {
    let y = if month <= 2 { year - 1 } else { year };
    let era = y.div_euclid(400);
    let yoe = y - era * 400;
    let m = i64::from(month);
    let doy = (153 * (if m > 2 { m - 3 } else { m + 9 }) + 2) / 5 + i64::from(day) - 1;
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    era * 146_097 + doe - 719_468
}

/// The date of a day count from 1970-01-01 (the inverse of [`days_from_civil`]).
pub fn civil_from_days(z: i64) -> (i64, u32, u32) {
    let z = z + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let m = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    (
        if m <= 2 {
            yoe + era * 400 + 1
        } else {
            yoe + era * 400
        },
        m,
        d,
    )
}

fn leap(year: i64) -> bool {
    (year % 4 == 0 && year % 100 != 0) || year % 400 == 0
}

fn days_in_month(year: i64, month: u32) -> u32 {
    match month {
        2 if leap(year) => 29,
        2 => 28,
        4 | 6 | 9 | 11 => 30,
        _ => 31,
    }
}

impl ZonedTime {
    /// Parses `YYYY-MM-DD[T ]HH:MM[:SS[.fff]]` followed by `Z` or `±HH:MM` (or `±HHMM`,
    /// `±HH`).
    pub fn parse(text: &str) -> Result<Self> {
        let bad = |reason: &str| LightError::Time {
            text: text.to_string(),
            reason: reason.to_string(),
        };
        let t = text.trim();
        let b = t.as_bytes();
        let digits = |range: std::ops::Range<usize>| -> Option<u32> {
            let s = t.get(range)?;
            s.bytes()
                .all(|c| c.is_ascii_digit())
                .then(|| s.parse().ok())
                .flatten()
        };
        let form = "expected YYYY-MM-DDTHH:MM[:SS] followed by a zone (Z or ±HH:MM)";
        if b.len() < 16
            || b[4] != b'-'
            || b[7] != b'-'
            || !(b[10] == b'T' || b[10] == b' ' || b[10] == b't')
            || b[13] != b':'
        {
            return Err(bad(form));
        }
        let (Some(year), Some(month), Some(day), Some(hour), Some(minute)) = (
            digits(0..4),
            digits(5..7),
            digits(8..10),
            digits(11..13),
            digits(14..16),
        ) else {
            return Err(bad(form));
        };
        let mut i = 16;
        let mut second = 0.0f64;
        if b.get(i) == Some(&b':') {
            let start = i + 1;
            let mut end = start;
            while end < b.len() && (b[end].is_ascii_digit() || b[end] == b'.') {
                end += 1;
            }
            let s = &t[start..end];
            if s.len() < 2 || !s.as_bytes()[..2].iter().all(u8::is_ascii_digit) {
                return Err(bad(form));
            }
            second = s.parse().map_err(|_| bad(form))?;
            i = end;
        }
        let zone = &t[i..];
        let offset_min: i32 = if zone.is_empty() {
            return Err(bad(
                "has no time zone: write the UTC offset that was in force (for example \
                 2006-08-01T09:00:00-05:00) or Z for UTC",
            ));
        } else if zone == "Z" || zone == "z" {
            0
        } else {
            let sign = match zone.as_bytes()[0] {
                b'+' => 1,
                b'-' => -1,
                _ => {
                    return Err(bad(
                        "the zone must be Z or ±HH:MM (named zones are not read)",
                    ));
                }
            };
            let z = zone[1..].replace(':', "");
            let ok = z.len() == 2 || z.len() == 4;
            let (hh, mm) = match (
                ok,
                z.get(0..2).and_then(|s| s.parse::<i32>().ok()),
                z.get(2..4),
            ) {
                (true, Some(h), None) => (h, 0),
                (true, Some(h), Some(m)) => match m.parse::<i32>() {
                    Ok(m) => (h, m),
                    Err(_) => return Err(bad("the zone must be Z or ±HH:MM")),
                },
                _ => return Err(bad("the zone must be Z or ±HH:MM")),
            };
            if hh > 18 || mm > 59 || hh * 60 + mm > 18 * 60 {
                return Err(bad("the zone's offset is beyond ±18:00"));
            }
            sign * (hh * 60 + mm)
        };
        if !(1..=12).contains(&month) {
            return Err(bad("the month is not 1 to 12"));
        }
        if day == 0 || day > days_in_month(i64::from(year), month) {
            return Err(bad("the day does not exist in that month"));
        }
        if hour > 23 || minute > 59 || !(0.0..60.0).contains(&second) {
            return Err(bad("the hour, minute or second is out of range"));
        }
        let days = days_from_civil(i64::from(year), month, day);
        let local_s =
            days as f64 * 86_400.0 + f64::from(hour) * 3600.0 + f64::from(minute) * 60.0 + second;
        Ok(Self {
            unix_s: local_s - f64::from(offset_min) * 60.0,
            offset_min,
        })
    }

    /// The Julian date (UT).
    pub fn julian_date(&self) -> f64 {
        self.unix_s / 86_400.0 + 2_440_587.5
    }

    /// The UTC date (year, month, day).
    pub fn utc_date(&self) -> (i64, u32, u32) {
        civil_from_days((self.unix_s / 86_400.0).floor() as i64)
    }

    /// The local date in the zone it was written in.
    pub fn local_date(&self) -> (i64, u32, u32) {
        civil_from_days(
            ((self.unix_s + f64::from(self.offset_min) * 60.0) / 86_400.0).floor() as i64,
        )
    }

    /// The day of the year (1–366) of the local date.
    pub fn local_day_of_year(&self) -> u32 {
        let (y, m, d) = self.local_date();
        (days_from_civil(y, m, d) - days_from_civil(y, 1, 1) + 1) as u32
    }

    /// The local clock time (hours since local midnight).
    pub fn local_hours(&self) -> f64 {
        (self.unix_s + f64::from(self.offset_min) * 60.0).rem_euclid(86_400.0) / 3600.0
    }

    /// Written back in its own zone, to the second (`2006-08-01T09:00:00-05:00`).
    pub fn to_rfc3339(&self) -> String {
        let local = (self.unix_s + f64::from(self.offset_min) * 60.0).round() as i64;
        let (y, m, d) = civil_from_days(local.div_euclid(86_400));
        let s = local.rem_euclid(86_400);
        let zone = if self.offset_min == 0 {
            "Z".to_string()
        } else {
            let o = self.offset_min.abs();
            format!(
                "{}{:02}:{:02}",
                if self.offset_min < 0 { '-' } else { '+' },
                o / 60,
                o % 60
            )
        };
        format!(
            "{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}{zone}",
            s / 3600,
            s / 60 % 60,
            s % 60
        )
    }

    /// The decimal year of the UTC month's middle, as ΔT tables are indexed
    /// (`year + (month − 0.5) / 12`, Espenak & Meeus).
    pub fn decimal_year(&self) -> f64 {
        let (y, m, _) = self.utc_date();
        y as f64 + (f64::from(m) - 0.5) / 12.0
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, reason = "test code")]
mod tests {
    use super::*;

    #[test]
    fn reads_zones_and_refuses_times_without_one() {
        let a = ZonedTime::parse("2006-08-01T09:00:00-05:00").unwrap();
        let b = ZonedTime::parse("2006-08-01 14:00Z").unwrap();
        assert_eq!(a.unix_s, b.unix_s);
        assert_eq!(a.unix_s, 1_154_440_800.0);
        assert_eq!(a.to_rfc3339(), "2006-08-01T09:00:00-05:00");
        assert_eq!(
            ZonedTime::parse("2024-12-29T21:27:18+00:30")
                .unwrap()
                .to_rfc3339(),
            "2024-12-29T21:27:18+00:30"
        );
        assert!((a.local_hours() - 9.0).abs() < 1e-12);
        assert_eq!(a.local_day_of_year(), 213);
        assert_eq!(
            ZonedTime::parse("2000-03-01T00:00:00.5+0530")
                .unwrap()
                .offset_min,
            330
        );
        let e = ZonedTime::parse("2006-08-01T09:00:00")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("no time zone") && e.contains("2006-08-01T09:00:00"),
            "{e}"
        );
        for bad in [
            "2006-02-30T09:00Z",
            "2006-13-01T09:00Z",
            "2006-08-01T24:00Z",
            "yesterday",
            "2006-08-01T09:00+19:00",
            "2006-08-01T09:00 CDT",
        ] {
            assert!(ZonedTime::parse(bad).is_err(), "{bad}");
        }
        for z in [-800_000i64, -1, 0, 1, 59, 60, 10_957, 20_000, 2_000_000] {
            let (y, m, d) = civil_from_days(z);
            assert_eq!(days_from_civil(y, m, d), z);
        }
    }
}

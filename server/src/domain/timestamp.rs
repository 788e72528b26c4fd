//! [`Timestamp`]: a moment in UTC as rows, views and the wire carry it. Stored and sent as
//! fixed-width RFC 3339 (nine fraction digits, `Z`), so every stored time has one width and
//! text order is time order (`ORDER BY created_at`, `started_at >= $1`).
use std::fmt;

use serde::{Deserialize, Deserializer, Serialize, Serializer};
use time::OffsetDateTime;
use time::format_description::BorrowedFormatItem;
use time::format_description::well_known::Rfc3339;

/// The stored and wire form: RFC 3339 in UTC with all nine digits of the second's fraction, so
/// every stored time has the same width and text order is time order (`ORDER BY at`, `>=`).
const FIXED: &[BorrowedFormatItem<'static>] = time::macros::format_description!(
    "[year]-[month]-[day]T[hour]:[minute]:[second].[subsecond digits:9]Z"
);

/// The earliest and latest times [`FIXED`] can write (four-digit years).
pub const STORABLE: (OffsetDateTime, OffsetDateTime) = (
    time::macros::datetime!(0000-01-01 00:00 UTC),
    time::macros::datetime!(9999-12-31 23:59:59.999_999_999 UTC),
);

/// A moment, in UTC.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, utoipa::ToSchema)]
#[schema(value_type = String, format = DateTime)]
pub struct Timestamp(pub OffsetDateTime);

impl Timestamp {
    /// Now.
    pub fn now() -> Timestamp {
        Timestamp(OffsetDateTime::now_utc())
    }

    /// The fixed-width text. Total: the services refuse times outside a sane window before
    /// anything is stored, so a time outside four-digit years never gets here; if one did, it
    /// would be written as the nearest storable time rather than fail or panic the request.
    pub fn stored(self) -> String {
        let (earliest, latest) = STORABLE;
        let t = self.0;
        let utc =
            t.checked_to_offset(time::UtcOffset::UTC)
                .unwrap_or(if t.offset().is_negative() {
                    latest
                } else {
                    earliest
                });
        // A UTC time of a four-digit year has every component `FIXED` asks for.
        utc.clamp(earliest, latest)
            .format(FIXED)
            .unwrap_or_default()
    }

    /// Parses RFC 3339 (any fraction width, any offset).
    pub fn parse(s: &str) -> Result<Timestamp, time::error::Parse> {
        OffsetDateTime::parse(s, &Rfc3339).map(Timestamp)
    }

    /// `YYYY-MM-DD HH:MM` in UTC, for compact tables.
    pub fn minute(self) -> String {
        let t = self.0.to_offset(time::UtcOffset::UTC);
        format!(
            "{:04}-{:02}-{:02} {:02}:{:02}",
            t.year(),
            u8::from(t.month()),
            t.day(),
            t.hour(),
            t.minute()
        )
    }

    /// "15 Dec 2026, 11:00 CET": the moment on the clock of the IANA zone `timezone` (UTC when
    /// unknown) with the zone's abbreviation. Every page shows a patient's times this way, in
    /// the patient's zone, so a caregiver and a therapist in another zone read the same thing.
    pub fn local_minute(self, timezone: &str) -> String {
        self.local(timezone, "%-d %b %Y, %H:%M %Z")
    }

    /// As [`Timestamp::local_minute`] with seconds, where events a moment apart are compared
    /// (a job's queued, started and finished times).
    pub fn local_second(self, timezone: &str) -> String {
        self.local(timezone, "%-d %b %Y, %H:%M:%S %Z")
    }

    /// "2026-12-15 11:00 CET": the local minute in a form that sorts as text, for exports.
    pub fn local_sortable(self, timezone: &str) -> String {
        self.local(timezone, "%Y-%m-%d %H:%M %Z")
    }

    fn local(self, timezone: &str, format: &str) -> String {
        let zone = jiff::tz::TimeZone::get(timezone).unwrap_or(jiff::tz::TimeZone::UTC);
        match jiff::Timestamp::new(self.0.unix_timestamp(), 0) {
            Ok(t) => t.to_zoned_datetime(zone).strftime(format).to_string(),
            Err(_) => format!("{} UTC", self.minute()),
        }
    }
}

impl From<OffsetDateTime> for Timestamp {
    fn from(t: OffsetDateTime) -> Self {
        Timestamp(t)
    }
}

impl fmt::Display for Timestamp {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.stored())
    }
}

impl Serialize for Timestamp {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

impl<'de> Deserialize<'de> for Timestamp {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let s = String::deserialize(d)?;
        Timestamp::parse(&s).map_err(serde::de::Error::custom)
    }
}

super::stored::stored_as_text!(Timestamp, |t| t.stored(), Timestamp::parse);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_has_one_width_and_round_trips() {
        let a = Timestamp::parse("2026-12-15T10:00:00Z").unwrap();
        let b = Timestamp(a.0 + time::Duration::milliseconds(500));
        assert_eq!(a.to_string(), "2026-12-15T10:00:00.000000000Z");
        assert_eq!(a.to_string().len(), b.to_string().len());
        assert!(a.to_string() < b.to_string());
        assert_eq!(Timestamp::parse(&b.to_string()).unwrap(), b);
        assert_eq!(serde_json::to_value(b).unwrap(), b.to_string());
        assert_eq!(b.minute(), "2026-12-15 10:00");
    }

    #[test]
    fn local_times_are_in_the_patients_zone_and_name_it() {
        let t = Timestamp::parse("2026-12-15T10:00:05.7Z").unwrap();
        assert_eq!(t.local_minute("Europe/Amsterdam"), "15 Dec 2026, 11:00 CET");
        assert_eq!(
            t.local_second("America/New_York"),
            "15 Dec 2026, 05:00:05 EST"
        );
        assert_eq!(t.local_minute("Not/A_Zone"), "15 Dec 2026, 10:00 UTC");
        let summer = Timestamp::parse("2026-07-01T10:00:00Z").unwrap();
        assert_eq!(
            summer.local_minute("Europe/Amsterdam"),
            "1 Jul 2026, 12:00 CEST"
        );
        assert_eq!(
            summer.local_sortable("Europe/Amsterdam"),
            "2026-07-01 12:00 CEST"
        );
    }
}

//! [`Timestamp`]: a moment in UTC as rows, views and the wire carry it. Stored and sent as
//! fixed-width RFC 3339 (nine fraction digits, `Z`), so every stored time has one width and
//! text order is time order (`ORDER BY created_at`, `started_at >= ?`).
use std::fmt;

use serde::{Deserialize, Deserializer, Serialize, Serializer};
use sqlx::encode::IsNull;
use sqlx::error::BoxDynError;
use sqlx::sqlite::{Sqlite, SqliteArgumentsBuffer, SqliteTypeInfo, SqliteValueRef};
use time::OffsetDateTime;
use time::format_description::BorrowedFormatItem;
use time::format_description::well_known::Rfc3339;

/// The stored and wire form.
const FIXED: &[BorrowedFormatItem<'static>] = time::macros::format_description!(
    "[year]-[month]-[day]T[hour]:[minute]:[second].[subsecond digits:9]Z"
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

    /// The fixed-width text; `None` for a year outside 0000–9999 (refused before it is stored).
    pub fn try_format(self) -> Option<String> {
        self.0.to_offset(time::UtcOffset::UTC).format(FIXED).ok()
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
}

impl From<OffsetDateTime> for Timestamp {
    fn from(t: OffsetDateTime) -> Self {
        Timestamp(t)
    }
}

impl fmt::Display for Timestamp {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.try_format() {
            Some(s) => f.write_str(&s),
            None => write!(f, "{}", self.0),
        }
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

impl sqlx::Type<Sqlite> for Timestamp {
    fn type_info() -> SqliteTypeInfo {
        <String as sqlx::Type<Sqlite>>::type_info()
    }
    fn compatible(ty: &SqliteTypeInfo) -> bool {
        <String as sqlx::Type<Sqlite>>::compatible(ty)
    }
}

impl sqlx::Encode<'_, Sqlite> for Timestamp {
    fn encode_by_ref(&self, buf: &mut SqliteArgumentsBuffer) -> Result<IsNull, BoxDynError> {
        let s = self
            .try_format()
            .ok_or("a time outside the years 0000-9999 cannot be stored")?;
        <String as sqlx::Encode<Sqlite>>::encode(s, buf)
    }
}

impl sqlx::Decode<'_, Sqlite> for Timestamp {
    fn decode(value: SqliteValueRef<'_>) -> Result<Self, BoxDynError> {
        let s = <&str as sqlx::Decode<Sqlite>>::decode(value)?;
        Ok(Timestamp::parse(s)?)
    }
}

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
}

//! How domain values bind and read through sqlx's `Any` driver (the one driver over SQLite and
//! PostgreSQL, see [`crate::db`]): as TEXT.
//!
//! `Any` carries only booleans, integers, floats, text and bytes, and sqlx's derives do not
//! reach it for enums, so every typed id, time and word is turned into its stored text here,
//! once, with the same text SQLite always held.

/// Implements `sqlx::{Type, Encode, Decode}<Any>` for `$ty`, stored as TEXT: `$to` turns `&$ty`
/// into a `String`, `$from` turns a `&str` into `Result<$ty, E>` for any error `E`.
macro_rules! stored_as_text {
    ($ty:ty, $to:expr, $from:expr) => {
        impl sqlx::Type<sqlx::Any> for $ty {
            fn type_info() -> sqlx::any::AnyTypeInfo {
                <String as sqlx::Type<sqlx::Any>>::type_info()
            }
            fn compatible(ty: &sqlx::any::AnyTypeInfo) -> bool {
                <String as sqlx::Type<sqlx::Any>>::compatible(ty)
            }
        }

        impl sqlx::Encode<'_, sqlx::Any> for $ty {
            fn encode_by_ref(
                &self,
                buf: &mut <sqlx::Any as sqlx::Database>::ArgumentBuffer,
            ) -> Result<sqlx::encode::IsNull, sqlx::error::BoxDynError> {
                let to: fn(&$ty) -> String = $to;
                <String as sqlx::Encode<sqlx::Any>>::encode(to(self), buf)
            }
        }

        impl sqlx::Decode<'_, sqlx::Any> for $ty {
            fn decode(
                value: <sqlx::Any as sqlx::Database>::ValueRef<'_>,
            ) -> Result<Self, sqlx::error::BoxDynError> {
                let text = <&str as sqlx::Decode<sqlx::Any>>::decode(value)?;
                Ok(($from)(text)?)
            }
        }
    };
}

/// Stores unit enums by their serde name (`snake_case`, the name sqlx's derive stored).
macro_rules! stored_by_serde_name {
    ($($ty:ty),+ $(,)?) => {$(
        $crate::domain::stored::stored_as_text!(
            $ty,
            |v| $crate::domain::stored::serde_name(v),
            |s: &str| serde_json::from_value::<$ty>(serde_json::Value::String(s.to_owned()))
        );
    )+};
}

pub(crate) use stored_as_text;

/// The name serde gives a unit variant.
pub(crate) fn serde_name(v: &impl serde::Serialize) -> String {
    serde_json::to_value(v)
        .ok()
        .and_then(|v| v.as_str().map(str::to_owned))
        .unwrap_or_default()
}

stored_by_serde_name!(
    super::Role,
    super::GoalStatus,
    super::Steering,
    super::ActorKind,
    super::Action,
    super::Entity,
    super::JobState,
    super::JobOutcome,
    super::JobReason,
);

#[cfg(test)]
mod tests {
    use super::super::{Action, JobOutcome, Role};
    use super::serde_name;

    #[test]
    fn enums_are_stored_by_their_snake_case_names() {
        assert_eq!(serde_name(&Role::Therapist), "therapist");
        assert_eq!(serde_name(&JobOutcome::KeptPrevious), "kept_previous");
        assert_eq!(serde_name(&Action::UpdateStatus), "update_status");
    }
}

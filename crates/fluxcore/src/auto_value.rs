//! Settings written as the string `"auto"` or a number (the threshold, the object scale):
//! one serde visitor for both.

use std::fmt;
use std::marker::PhantomData;
use std::str::FromStr;

use crate::error::Error;

/// A setting that is `"auto"` or a number; `FromStr` parses both spellings.
pub(crate) trait AutoOrNumber: FromStr<Err = Error> {
    /// What the value must be, for the parser's message.
    const EXPECTING: &'static str;

    /// The fixed value `v`, checked.
    ///
    /// # Errors
    /// [`Error::Config`] naming the setting.
    fn fixed(v: f64) -> Result<Self, Error>;
}

/// Deserializes an [`AutoOrNumber`] from a string or a number.
pub(crate) fn deserialize<'de, D: serde::Deserializer<'de>, T: AutoOrNumber>(
    d: D,
) -> Result<T, D::Error> {
    d.deserialize_any(Visitor(PhantomData))
}

struct Visitor<T>(PhantomData<T>);

impl<T: AutoOrNumber> Visitor<T> {
    fn fixed<E: serde::de::Error>(v: f64) -> Result<T, E> {
        T::fixed(v).map_err(|e| E::custom(e.to_string()))
    }
}

impl<T: AutoOrNumber> serde::de::Visitor<'_> for Visitor<T> {
    type Value = T;

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(T::EXPECTING)
    }

    fn visit_f64<E: serde::de::Error>(self, v: f64) -> Result<T, E> {
        Self::fixed(v)
    }

    fn visit_i64<E: serde::de::Error>(self, v: i64) -> Result<T, E> {
        Self::fixed(v as f64)
    }

    fn visit_u64<E: serde::de::Error>(self, v: u64) -> Result<T, E> {
        Self::fixed(v as f64)
    }

    fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<T, E> {
        v.parse().map_err(|e: Error| E::custom(e.to_string()))
    }
}

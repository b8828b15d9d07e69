//! The settings users type, one struct per learner ([`QSettings`], [`DqnSettings`]), each field
//! declared once and serving every front end: the command line (clap derive: field `foo_bar` is
//! flag `--foo-bar`), sweep specs and `runs.jsonl` records (serde: key `foo_bar`), the Python
//! package (keyword `foo_bar`) and the library's defaults (`Default`). Errors name the key; each
//! front end spells it ([`crate::Error::for_cli`]).
//!
//! A settings struct validates itself and makes the kernel's parameter structs, and
//! [`q::batch_data`] / [`dqn::batch_data`] build a whole batch of runs from settings, seeds and
//! streams: the one path from settings to training that `train`, `sweep` and Python share.

pub mod dqn;
pub mod learner;
pub mod q;

pub use dqn::DqnSettings;
pub use learner::{Learner, LearnerSettings, Mazes, Run, Settings};
pub use q::QSettings;

use std::path::Path;

use serde::de::{DeserializeOwned, Deserializer, Visitor};
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::maze::{Maze, ParseOptions};

/// The maze used when none is given; the binary carries a copy, so it works from any folder.
pub const PAPER_MAZE_PATH: &str = "mazes/paper-61x21.txt";

/// The shipped paper maze's text (61x21, Table 2's metrics).
pub const PAPER_MAZE: &str = include_str!("../../mazes/paper-61x21.txt");

/// Loads the maze a `maze` setting names: a file, or the built-in paper maze when the setting is
/// [`PAPER_MAZE_PATH`] and no such file exists here.
pub fn load_maze(name: &str, opts: &ParseOptions) -> Result<Maze> {
    if name.is_empty() {
        return Err(Error::setting(
            "maze",
            "is empty; give the path of a maze file, or leave it out for the paper maze",
        ));
    }
    let path = Path::new(name);
    if !path.exists() && name == PAPER_MAZE_PATH {
        let opts = ParseOptions { file: Some(name.into()), ..opts.clone() };
        return Ok(Maze::parse(PAPER_MAZE, &opts)?);
    }
    Ok(Maze::load(path, opts)?)
}

/// The field names of a settings struct, in declaration order (read from its `Deserialize`
/// impl, which lists them: the order records and tables show them in).
pub fn keys<S: DeserializeOwned>() -> &'static [&'static str] {
    struct Names(Option<&'static [&'static str]>);
    impl<'de> Deserializer<'de> for &mut Names {
        type Error = serde::de::value::Error;
        fn deserialize_struct<V: Visitor<'de>>(
            self,
            _name: &'static str,
            fields: &'static [&'static str],
            _visitor: V,
        ) -> Result<V::Value, Self::Error> {
            self.0 = Some(fields);
            Err(serde::de::Error::custom("names only"))
        }
        fn deserialize_any<V: Visitor<'de>>(self, _visitor: V) -> Result<V::Value, Self::Error> {
            Err(serde::de::Error::custom("names only"))
        }
        serde::forward_to_deserialize_any! {
            bool i8 i16 i32 i64 i128 u8 u16 u32 u64 u128 f32 f64 char str string bytes byte_buf option
            unit unit_struct newtype_struct seq tuple tuple_struct map enum identifier ignored_any
        }
    }
    let mut names = Names(None);
    let _ = S::deserialize(&mut names);
    names.0.unwrap_or(&[])
}

/// The settings `table` gives (a spec's keys), every other field at its default. A key the
/// struct lacks, or a value of the wrong type, is an error naming the key and what it takes;
/// `what` names the learner in the message (`Q-learning`).
pub fn from_table<S: Serialize + DeserializeOwned + Default>(table: &toml::Table, what: &str) -> Result<S> {
    let pairs = table
        .iter()
        .map(|(k, v)| {
            // JSON has no NaN or infinity: serde_json would make them null, which reads as "off".
            if let Some(f) = non_finite(v) {
                return Err(Error::setting(
                    k,
                    format!("`{f}` is not a finite number; give a number such as 0.5"),
                ));
            }
            Ok((k.clone(), serde_json::to_value(v).map_err(|e| Error::setting(k, e.to_string()))?, v))
        })
        .collect::<Result<Vec<_>>>()?;
    overlay(pairs.iter().map(|(k, j, v)| (k.as_str(), j.clone(), Some(*v))), what)
}

/// The settings with `pairs` (key, JSON value, the TOML value it came from if any) over the
/// defaults; see [`from_table`]. The Python package passes keywords this way.
pub fn overlay<'a, S: Serialize + DeserializeOwned + Default>(
    pairs: impl Iterator<Item = (&'a str, serde_json::Value, Option<&'a toml::Value>)>,
    what: &str,
) -> Result<S> {
    let known = keys::<S>();
    let mut base = serde_json::to_value(S::default()).map_err(|e| Error::invalid(what, e.to_string()))?;
    for (k, v, from) in pairs {
        if !known.contains(&k) {
            return Err(Error::setting(
                k,
                format!("is not a {what} setting; the settings are: {}", known.join(", ")),
            ));
        }
        let mut one = base.clone();
        one[k] = v.clone();
        if let Err(e) = serde_json::from_value::<S>(one) {
            let got = from.map_or_else(|| v.to_string(), |t| format!("{} `{}`", t.type_str(), show(t)));
            return Err(Error::setting(k, type_message(&e.to_string(), &got)));
        }
        base[k] = v;
    }
    serde_json::from_value(base).map_err(|e| Error::invalid(what, e.to_string()))
}

/// The first NaN or infinity in `v` (a list's items too), spelled as TOML writes it.
fn non_finite(v: &toml::Value) -> Option<&'static str> {
    match v {
        toml::Value::Float(f) if f.is_nan() => Some("nan"),
        toml::Value::Float(f) if f.is_infinite() => Some(if *f > 0.0 { "inf" } else { "-inf" }),
        toml::Value::Array(items) => items.iter().find_map(non_finite),
        _ => None,
    }
}

/// A TOML value for an error message (written as JSON, which reads the same for scalars and lists).
pub fn show(v: &toml::Value) -> String {
    serde_json::to_string(v).unwrap_or_default()
}

/// "expected a whole number, got string `"ten"`" from serde's message about the value `got`.
fn type_message(serde_message: &str, got: &str) -> String {
    let expected = serde_message.split("expected ").nth(1).unwrap_or("").trim().trim_end_matches('.');
    let want = match expected.split(" for key").next().unwrap_or("") {
        "u32" => format!("a whole number in 0..={}", u32::MAX),
        "f32" | "f64" => "a number".into(),
        "a boolean" => "true or false".into(),
        "a string" => "a string in quotes".into(),
        other => other.to_string(),
    };
    format!("expected {want}, got {got}")
}

/// Deserializes an option that can be off: a number, or `false` (TOML) / `null` (JSON) for off.
/// `true` is refused: it names no value.
pub fn off_or<'de, D, T>(d: D) -> Result<Option<T>, D::Error>
where
    D: Deserializer<'de>,
    T: Deserialize<'de>,
{
    use serde::de::value::{F64Deserializer, I64Deserializer, U64Deserializer};
    struct OffOr<T>(std::marker::PhantomData<T>);
    impl<'de, T: Deserialize<'de>> Visitor<'de> for OffOr<T> {
        type Value = Option<T>;
        fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
            f.write_str("a number, or `false` for off")
        }
        fn visit_bool<E: serde::de::Error>(self, v: bool) -> Result<Self::Value, E> {
            if v {
                Err(E::invalid_value(serde::de::Unexpected::Bool(true), &self))
            } else {
                Ok(None)
            }
        }
        fn visit_unit<E: serde::de::Error>(self) -> Result<Self::Value, E> {
            Ok(None)
        }
        fn visit_none<E: serde::de::Error>(self) -> Result<Self::Value, E> {
            Ok(None)
        }
        fn visit_some<D2: Deserializer<'de>>(self, d: D2) -> Result<Self::Value, D2::Error> {
            d.deserialize_any(self)
        }
        fn visit_f64<E: serde::de::Error>(self, v: f64) -> Result<Self::Value, E> {
            T::deserialize(F64Deserializer::<E>::new(v)).map(Some)
        }
        fn visit_i64<E: serde::de::Error>(self, v: i64) -> Result<Self::Value, E> {
            T::deserialize(I64Deserializer::<E>::new(v)).map(Some)
        }
        fn visit_u64<E: serde::de::Error>(self, v: u64) -> Result<Self::Value, E> {
            T::deserialize(U64Deserializer::<E>::new(v)).map(Some)
        }
    }
    d.deserialize_any(OffOr(std::marker::PhantomData))
}

/// An error when more than one of the named epsilon-schedule options is on: a run has one.
pub fn at_most_one_schedule(options: &[(&str, bool)]) -> Result<()> {
    let set: Vec<&str> = options.iter().filter(|(_, on)| *on).map(|(k, _)| *k).collect();
    if set.len() > 1 {
        return Err(Error::setting(
            set.join("/"),
            format!(
                "{} are all set, but a run has one epsilon schedule; turn all but one off",
                set.join(", ")
            ),
        ));
    }
    Ok(())
}

/// `v` is a finite number in `[0, 1]`.
pub(crate) fn unit(v: f32) -> bool {
    v.is_finite() && (0.0..=1.0).contains(&v)
}

/// `Ok` when `ok`, else the error for setting `key` with `message`.
pub(crate) fn check(ok: bool, key: &str, message: impl FnOnce() -> String) -> Result<()> {
    if ok {
        Ok(())
    } else {
        Err(Error::setting(key, message()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_come_in_declaration_order() {
        let k = keys::<QSettings>();
        assert_eq!(&k[..3], &["maze", "alpha", "gamma"]);
        assert!(keys::<DqnSettings>().contains(&"fixed_tail"));
    }

    #[test]
    fn tables_name_bad_keys_and_types() {
        let t: toml::Table = toml::from_str("episodes = \"ten\"").unwrap();
        let e = from_table::<QSettings>(&t, "Q-learning").unwrap_err().to_string();
        assert!(e.contains("invalid episodes: expected a whole number"), "{e}");
        let t: toml::Table = toml::from_str("alpah = 0.5").unwrap();
        let e = from_table::<QSettings>(&t, "Q-learning").unwrap_err().to_string();
        assert!(e.contains("alpah") && e.contains("the settings are: maze, alpha"), "{e}");
        let t: toml::Table = toml::from_str("adaptive_alpha = true").unwrap();
        let e = from_table::<QSettings>(&t, "Q-learning").unwrap_err().to_string();
        assert!(e.contains("invalid adaptive_alpha") && e.contains("false"), "{e}");
        let t: toml::Table = toml::from_str("adaptive_alpha = false\nalpha = 1").unwrap();
        let s = from_table::<QSettings>(&t, "Q-learning").unwrap();
        assert_eq!((s.adaptive_alpha, s.alpha), (None, 1.0));
    }
}

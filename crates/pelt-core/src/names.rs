//! Enums that users name in scene files and on the command line.
//!
//! [`named_enum!`] declares such an enum from one table of variants and
//! their names. The table drives `name()`, `FromStr` (with an error that
//! lists every name), serde, and [`NamedEnum::NAMES`] for help texts, so a
//! name is written down once.

/// An enum declared by [`named_enum!`].
pub trait NamedEnum: Sized + Copy + 'static {
    /// What the enum is called in messages ("renormalization model").
    const WHAT: &'static str;
    /// Every variant with its name, in declaration order.
    const NAMES: &'static [(Self, &'static str)];

    /// The variant's name.
    fn name(self) -> &'static str;

    /// The names as "a, b or c", for messages and help texts.
    fn choices() -> String {
        let names: Vec<&str> = Self::NAMES.iter().map(|(_, n)| *n).collect();
        match names.split_last() {
            Some((last, rest)) if !rest.is_empty() => format!("{} or {last}", rest.join(", ")),
            _ => names.join(""),
        }
    }
}

/// A name that is not one of an enum's.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct UnknownName {
    /// The enum's [`NamedEnum::WHAT`].
    pub what: &'static str,
    /// What was given.
    pub given: String,
    /// The accepted names, as [`NamedEnum::choices`] writes them.
    pub expected: String,
}

impl std::fmt::Display for UnknownName {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "unknown {} '{}': expected {}", self.what, self.given, self.expected)
    }
}

impl std::error::Error for UnknownName {}

/// Declares a `Copy` enum whose variants users name: see the module docs.
/// `enum Name: "what", default Variant { … }` also implements `Default`.
#[macro_export]
macro_rules! named_enum {
    (
        $(#[$meta:meta])*
        $vis:vis enum $name:ident: $what:literal, default $default:ident {
            $( $(#[$vmeta:meta])* $variant:ident = $text:literal ),+ $(,)?
        }
    ) => {
        $crate::named_enum! {
            $(#[$meta])*
            $vis enum $name: $what {
                $( $(#[$vmeta])* $variant = $text ),+
            }
        }

        impl Default for $name {
            fn default() -> Self {
                $name::$default
            }
        }
    };
    (
        $(#[$meta:meta])*
        $vis:vis enum $name:ident: $what:literal {
            $( $(#[$vmeta:meta])* $variant:ident = $text:literal ),+ $(,)?
        }
    ) => {
        $(#[$meta])*
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
        $vis enum $name {
            $( $(#[$vmeta])* $variant ),+
        }

        impl $crate::names::NamedEnum for $name {
            const WHAT: &'static str = $what;
            const NAMES: &'static [(Self, &'static str)] = &[$(($name::$variant, $text)),+];
            fn name(self) -> &'static str {
                match self {
                    $($name::$variant => $text),+
                }
            }
        }

        impl $name {
            /// The name users write for this variant.
            pub fn name(self) -> &'static str {
                <Self as $crate::names::NamedEnum>::name(self)
            }
        }

        impl std::fmt::Display for $name {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str(self.name())
            }
        }

        impl std::str::FromStr for $name {
            type Err = $crate::names::UnknownName;
            fn from_str(s: &str) -> Result<Self, Self::Err> {
                use $crate::names::NamedEnum;
                Self::NAMES
                    .iter()
                    .find(|(_, n)| *n == s)
                    .map(|(v, _)| *v)
                    .ok_or_else(|| $crate::names::UnknownName {
                        what: Self::WHAT,
                        given: s.to_string(),
                        expected: Self::choices(),
                    })
            }
        }

        impl serde::Serialize for $name {
            fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
                s.serialize_str(self.name())
            }
        }

        impl<'de> serde::Deserialize<'de> for $name {
            fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
                let s = <std::borrow::Cow<'de, str> as serde::Deserialize>::deserialize(d)?;
                s.parse().map_err(serde::de::Error::custom)
            }
        }
    };
}

#[cfg(test)]
mod tests {
    use super::NamedEnum;

    crate::named_enum! {
        /// A test enum.
        enum Fruit: "fruit" {
            /// A.
            Apple = "apple",
            /// P.
            Pear = "pear",
            /// Q.
            Quince = "quince",
        }
    }

    #[test]
    fn one_table_drives_names_parsing_and_serde() {
        assert_eq!("pear".parse::<Fruit>(), Ok(Fruit::Pear));
        let e = "plum".parse::<Fruit>().unwrap_err().to_string();
        assert_eq!(e, "unknown fruit 'plum': expected apple, pear or quince");
        assert_eq!(Fruit::Quince.to_string(), "quince");
        #[derive(serde::Deserialize, serde::Serialize)]
        struct T {
            f: Fruit,
        }
        let t: T = toml::from_str("f = \"apple\"").unwrap();
        assert_eq!(t.f, Fruit::Apple);
        assert_eq!(toml::to_string(&T { f: Fruit::Pear }).unwrap().trim(), "f = \"pear\"");
        assert!(toml::from_str::<T>("f = \"fig\"").is_err());
        assert_eq!(Fruit::NAMES.len(), 3);
    }
}

//! An error with its causes on one line, for the places that hand an error on as text (replies,
//! reports, logs): libraries keep the cause as `#[source]` and leave it out of their own message,
//! so `{e}` alone would drop it.

use std::fmt;

/// Displays an error and each of its [`std::error::Error::source`]s, joined by ": " (the same text
/// as anyhow's `{:#}`).
///
/// ```
/// use twin_types::Chain;
/// let inner = std::io::Error::other("disk full");
/// #[derive(Debug)]
/// struct Outer(std::io::Error);
/// impl std::fmt::Display for Outer {
///     fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result { f.write_str("writing run.mcap") }
/// }
/// impl std::error::Error for Outer {
///     fn source(&self) -> Option<&(dyn std::error::Error + 'static)> { Some(&self.0) }
/// }
/// assert_eq!(Chain(&Outer(inner)).to_string(), "writing run.mcap: disk full");
/// ```
pub struct Chain<'a>(pub &'a (dyn std::error::Error + 'static));

/// A cause whose text its error's message already holds is not repeated: some libraries'
/// errors (zenoh's) print their cause in their own message and return it as `source()` too.
impl fmt::Display for Chain<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let mut shown = self.0.to_string();
        f.write_str(&shown)?;
        let mut cause = self.0.source();
        while let Some(c) = cause {
            let text = c.to_string();
            if !shown.contains(&text) {
                write!(f, ": {text}")?;
            }
            shown = text;
            cause = c.source();
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An error that prints its cause in its own message and also returns it as its source, as
    /// zenoh's do.
    #[derive(Debug)]
    struct Telling(std::io::Error);

    impl fmt::Display for Telling {
        fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
            write!(f, "cannot bind - Caused by {}", self.0)
        }
    }

    impl std::error::Error for Telling {
        fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
            Some(&self.0)
        }
    }

    #[derive(Debug)]
    struct Outer(Telling);

    impl fmt::Display for Outer {
        fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
            f.write_str("cannot open a zenoh session")
        }
    }

    impl std::error::Error for Outer {
        fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
            Some(&self.0)
        }
    }

    #[test]
    fn a_cause_its_error_already_prints_is_not_printed_twice() {
        let e = Outer(Telling(std::io::Error::other("address in use")));
        assert_eq!(
            Chain(&e).to_string(),
            "cannot open a zenoh session: cannot bind - Caused by address in use"
        );
    }
}

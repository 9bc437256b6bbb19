//! Why bytes or a key could not be taken as a message of the contract.

use thiserror::Error;

/// A message could not be decoded; every variant names where and what.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum DecodeError {
    #[error("truncated at byte {at}: needs {need} more bytes, {left} left")]
    Truncated { at: usize, need: usize, left: usize },
    #[error("encapsulation {0:02x?} is not CDR little endian (00 01)")]
    Encapsulation([u8; 2]),
    #[error("byte {at}: {value} is not a boolean (0 or 1)")]
    InvalidBool { at: usize, value: u8 },
    #[error("byte {at}: string is not NUL-terminated UTF-8")]
    InvalidString { at: usize },
    #[error("byte {at}: field `{field}` has {got} entries, expected {expected}")]
    Length {
        field: &'static str,
        at: usize,
        expected: usize,
        got: usize,
    },
    #[error("field `{field}`: {value} is not a known value")]
    InvalidEnum { field: &'static str, value: u8 },
    #[error("field `{field}` of {message}: not a finite number")]
    NonFinite {
        message: &'static str,
        field: &'static str,
    },
    #[error("field `{field}` of {message}: {value} is out of range ({expected})")]
    OutOfRange {
        message: &'static str,
        field: &'static str,
        value: f64,
        expected: &'static str,
    },
    #[error("expected a {expected} message, the sample says `{got}`")]
    WrongType { expected: &'static str, got: String },
    #[error("{message} version {got} is not supported (this build reads version {supported})")]
    UnsupportedVersion {
        message: &'static str,
        supported: u16,
        got: u16,
    },
    #[error("schema `{0}` is not of the form `twin.Type/VERSION`")]
    BadSchema(String),
    #[error("field `{field}` has {len} entries, at most {max} are allowed")]
    TooMany {
        field: &'static str,
        len: usize,
        max: usize,
    },
}

/// A key-expression prefix that cannot be used.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum PrefixError {
    #[error("key prefix is empty")]
    Empty,
    #[error("key prefix `{0}`: must not start or end with `/` or contain an empty chunk")]
    Slashes(String),
    #[error("key `{0}`: `{1}` is a wildcard or reserved character of key expressions")]
    Reserved(String, char),
    #[error("person id `{0}`: must be 1 to 64 characters")]
    Person(String),
}

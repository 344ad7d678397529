//! The one error type of the crate.

use core::fmt;

/// Everything that can go wrong in the filter or the model decoder. Each is data-dependent and
/// recoverable; none is a panic.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum Error {
    /// A sample value is NaN or infinite (observed dof `dof`). The state is untouched.
    NonFinite {
        /// Index of the offending observed dof.
        dof: u8,
    },
    /// A sample has the wrong number of values.
    SampleLength {
        /// Observed dofs M of the model.
        expected: u16,
        /// Values given.
        found: u16,
    },
    /// The innovation covariance S is not positive definite (Cholesky failed). The predict
    /// step has been applied; the update has not.
    NotPositiveDefinite,
    /// Every member predicts the same observation, so the update can learn nothing. The predict
    /// step has been applied.
    Collapsed,
    /// The update would drive the state beyond [`crate::Real::LIMIT`]. The predict step has
    /// been applied; the update has not.
    Overflow,
    /// The layout is invalid: see [`crate::Layout::validate`].
    Layout,
    /// A size does not match what the storage or the firmware was built for.
    Dimension {
        /// Which size: `b'N'` state, `b'E'` members, `b'M'` observed dofs, `b'S'` scratch.
        what: u8,
        /// What the storage holds.
        expected: u32,
        /// What the model asks for.
        found: u32,
    },
    /// A model parameter (noise, range, gate) is not finite or out of its range.
    Parameter,
    /// The model file does not start with the magic bytes `TNDM`.
    Magic,
    /// The model file's format version is not one this build reads.
    Version {
        /// Version in the file.
        found: u16,
    },
    /// The model file's scalar type is not one this filter can run in.
    Scalar {
        /// Tag in the file (4 = f32, 8 = f64).
        found: u8,
        /// The filter's tag, or 0 where any known tag would do (a tag neither 4 nor 8, found
        /// before a filter is chosen: [`crate::model::read_header`]).
        expected: u8,
    },
    /// The model file ends early.
    Truncated,
    /// The model file's CRC-32 does not match its contents.
    Checksum,
    /// The file holds an intact model followed by `extra` bytes more (appended to it).
    Trailing {
        /// Bytes after the model's end.
        extra: u32,
    },
    /// The model file's body does not decode (postcard error), or bytes follow its end.
    Body,
    /// An output buffer is too small to encode a model into.
    BufferTooSmall,
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::NonFinite { dof } => {
                write!(f, "sample value of observed dof {dof} is not finite")
            }
            Self::SampleLength { expected, found } => {
                write!(
                    f,
                    "sample has {found} values, the model observes {expected}"
                )
            }
            Self::NotPositiveDefinite => {
                f.write_str("innovation covariance is not positive definite")
            }
            Self::Collapsed => {
                f.write_str("ensemble collapsed: all members predict the same observation")
            }
            Self::Overflow => f.write_str("update would overflow the state"),
            Self::Layout => f.write_str("invalid state layout"),
            Self::Dimension {
                what,
                expected,
                found,
            } => write!(
                f,
                "dimension {} mismatch: built for {expected}, model has {found}",
                char::from(what)
            ),
            Self::Parameter => f.write_str("model parameter out of range"),
            Self::Magic => f.write_str("not a tandem model file (bad magic bytes)"),
            Self::Version { found } => write!(f, "unsupported model format version {found}"),
            Self::Scalar { found, expected } => {
                let name = |tag: u8| match tag {
                    4 => Some("f32"),
                    8 => Some("f64"),
                    _ => None,
                };
                match (name(found), name(expected)) {
                    (Some(file), Some(filter)) => write!(
                        f,
                        "model is {file} (scalar tag {found}) and this filter runs {filter}"
                    ),
                    _ => write!(f, "unsupported scalar tag {found} (4 for f32, 8 for f64)"),
                }
            }
            Self::Truncated => f.write_str("model file is truncated"),
            Self::Checksum => f.write_str("model file checksum mismatch (corrupted)"),
            Self::Trailing { extra } => write!(
                f,
                "model file has {extra} bytes after the model's end (appended to it?)"
            ),
            Self::Body => f.write_str("model file body is malformed"),
            Self::BufferTooSmall => f.write_str("output buffer too small"),
        }
    }
}

impl core::error::Error for Error {}

impl Error {
    /// `Ok` when `found` is `expected`, else [`Error::Dimension`] for `what`.
    pub(crate) fn check_dim(what: u8, expected: usize, found: usize) -> Result<(), Error> {
        if expected == found {
            Ok(())
        } else {
            Err(Error::Dimension {
                what,
                expected: expected as u32,
                found: found as u32,
            })
        }
    }
}

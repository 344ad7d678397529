//! The one error type of the crate: why the firmware refused to run.

use core::fmt;

/// Why the firmware entered its safe state at boot. Each has a stable numeric
/// [`Error::code`] for a status register or a test harness.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum Error {
    /// `tandem-core` refused the model file: bad magic, version, scalar type or checksum, a
    /// truncated or malformed file, or N, E, M other than the firmware was built for.
    Model(tandem_core::Error),
    /// The model's joint space has another number of dofs than the actuator drives (0 when the
    /// model has no joint space).
    Joints {
        /// Joints of the actuator.
        expected: u16,
        /// Joint dofs of the model.
        found: u16,
    },
    /// The model was trained on demos at another rate than the loop's
    /// ([`crate::Config::rate_hz`]), by more than 1 %. Its phase velocity is per sample: a
    /// 100 Hz model stepped at 120 Hz would run its phase 20 % fast.
    Rate {
        /// The demos' rate, in millihertz ([`tandem_core::Params::rate_millihertz`]).
        model_millihertz: u32,
        /// The loop's rate.
        loop_hz: u32,
    },
}

impl Error {
    /// A stable code, never 0:
    ///
    /// | code | meaning |
    /// |---|---|
    /// | `0x0101` | bad magic bytes |
    /// | `0x0102` | unsupported format version |
    /// | `0x0103` | wrong scalar type |
    /// | `0x0104` | truncated file |
    /// | `0x0105` | checksum mismatch (corrupted) |
    /// | `0x0109` | bytes after the model's end |
    /// | `0x0106` | malformed body |
    /// | `0x0107` | invalid layout |
    /// | `0x0108` | parameter out of range |
    /// | `0x0111`, `0x0112`, `0x0113`, `0x0114` | dimension mismatch in N, E, M, scratch |
    /// | `0x01ff` | any other model error |
    /// | `0x0201` | joint count mismatch |
    /// | `0x0202` | the model's rate is not the loop's |
    pub fn code(&self) -> u16 {
        use tandem_core::Error as Core;
        match *self {
            Self::Model(e) => match e {
                Core::Magic => 0x0101,
                Core::Version { .. } => 0x0102,
                Core::Scalar { .. } => 0x0103,
                Core::Truncated => 0x0104,
                Core::Checksum => 0x0105,
                Core::Trailing { .. } => 0x0109,
                Core::Body => 0x0106,
                Core::Layout => 0x0107,
                Core::Parameter => 0x0108,
                Core::Dimension { what, .. } => match what {
                    b'N' => 0x0111,
                    b'E' => 0x0112,
                    b'M' => 0x0113,
                    b'S' => 0x0114,
                    _ => 0x01ff,
                },
                _ => 0x01ff,
            },
            Self::Joints { .. } => 0x0201,
            Self::Rate { .. } => 0x0202,
        }
    }
}

impl From<tandem_core::Error> for Error {
    fn from(e: tandem_core::Error) -> Self {
        Self::Model(e)
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Model(e) => write!(f, "model refused at boot: {e}"),
            Self::Joints { expected, found } => write!(
                f,
                "model has {found} joint dofs, the actuator drives {expected}"
            ),
            Self::Rate {
                model_millihertz,
                loop_hz,
            } => {
                let (whole, milli) = (model_millihertz / 1000, model_millihertz % 1000);
                write!(f, "model trained at {whole}")?;
                if milli != 0 {
                    // 29 970 → "29.97": the fraction without its trailing zeros.
                    let (mut digits, mut width) = (milli, 3);
                    while digits % 10 == 0 {
                        digits /= 10;
                        width -= 1;
                    }
                    write!(f, ".{digits:0width$}")?;
                }
                write!(
                    f,
                    " Hz, the loop runs at {loop_hz} Hz: the phase velocity is per sample"
                )
            }
        }
    }
}

impl core::error::Error for Error {
    fn source(&self) -> Option<&(dyn core::error::Error + 'static)> {
        match self {
            Self::Model(e) => Some(e),
            Self::Joints { .. } | Self::Rate { .. } => None,
        }
    }
}

//! The `.tdm` model file: header, postcard body, ensemble, CRC-32. Byte layout in `FORMAT.md`.

use crate::{crc32::crc32, Buffers, Error, Filter, Params, Real};
use rand_core::{RngCore, SeedableRng};

/// The first four bytes of every model file.
pub const MAGIC: [u8; 4] = *b"TNDM";
/// The newest format version this build reads and writes. Version 4 adds the relaxation to
/// the prior perturbations after the rate ([`Params::relaxation`]); a model without one is
/// written as version 3, which readers of version 3 take, and files of version 3 and below
/// are read without it. Version 3 adds the demos' rate after the body's other fields
/// ([`Params::rate_millihertz`]); version 2 files are read without it. Version 2 stores
/// each space's weights function after function (the in-memory layout, [`crate::Layout`]);
/// version 1 stored them dof after dof and is still read, its weights put in the new order as
/// they are decoded.
pub const VERSION: u16 = 4;
/// The oldest format version this build reads.
pub const OLDEST_VERSION: u16 = 1;
/// Bytes before the body.
pub const HEADER_LEN: usize = 36;
/// Longest metadata section (UTF-8 text the host writes: names of the model, spaces, columns).
pub const MAX_METADATA: usize = 4096;
/// Longest postcard body this build writes or reads.
pub const MAX_BODY: usize = 1024;
const CRC_LEN: usize = 4;

/// The fixed-size header of a model file.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Header {
    /// Format version.
    pub version: u16,
    /// Scalar tag: 4 for f32, 8 for f64.
    pub scalar: u8,
    /// Total file length in bytes.
    pub total_len: u32,
    /// State length N.
    pub n: u32,
    /// Ensemble size E.
    pub e: u32,
    /// Observed dofs M.
    pub m: u32,
    /// Length of the postcard body.
    pub body_len: u32,
    /// Length of the metadata section after the ensemble.
    pub metadata_len: u32,
}

fn u16_at(b: &[u8], at: usize) -> Option<u16> {
    Some(u16::from_le_bytes(b.get(at..at + 2)?.try_into().ok()?))
}

fn u32_at(b: &[u8], at: usize) -> Option<u32> {
    Some(u32::from_le_bytes(b.get(at..at + 4)?.try_into().ok()?))
}

/// Whether a file starting with `head` (its first [`HEADER_LEN`] bytes, or the whole file if
/// shorter) is one [`read_header`] refuses as [`Error::Magic`] whatever follows: not this
/// format's magic bytes, and no consistent length pair either (a model whose magic bytes alone
/// are damaged is the checksum's to refuse). A host can then refuse a large foreign file
/// without reading it all. False for a head shorter than [`HEADER_LEN`].
pub fn is_foreign(head: &[u8]) -> bool {
    let Some(header) = head.get(..HEADER_LEN) else {
        return false;
    };
    let field = |at| u32_at(header, at);
    let length_intact = matches!((field(8), field(12)), (Some(a), Some(b)) if a == !b);
    !length_intact && header.get(..4) != Some(&MAGIC[..])
}

/// Reads and checks a model file's header and checksum without decoding the body: what a host
/// needs to size its buffers.
///
/// # Errors
/// [`Error::Truncated`], [`Error::Checksum`], [`Error::Trailing`], [`Error::Magic`],
/// [`Error::Version`] or [`Error::Scalar`] (tags other than 4 and 8).
pub fn read_header(bytes: &[u8]) -> Result<Header, Error> {
    let header = bytes.get(..HEADER_LEN).ok_or(Error::Truncated)?;
    let field = |at| u32_at(header, at).ok_or(Error::Truncated);
    let total_len = field(8)?;
    // The length is stored with its complement: a consistent pair longer than the file means
    // the file was cut short; an inconsistent pair is damage, found by the checksum below.
    let length_intact = total_len == !field(12)?;
    let (body, stored) = bytes.split_at(bytes.len().saturating_sub(CRC_LEN));
    let stored = u32_at(stored, 0).ok_or(Error::Truncated)?;
    if crc32(body) != stored {
        if length_intact && total_len as usize > bytes.len() {
            return Err(Error::Truncated);
        }
        // A consistent length shorter than the file, and the checksum right at that length: a
        // whole model with bytes appended.
        let total = total_len as usize;
        if length_intact && total < bytes.len() && total >= HEADER_LEN + CRC_LEN {
            let (model, rest) = bytes.split_at(total - CRC_LEN);
            if u32_at(rest, 0) == Some(crc32(model)) {
                return Err(Error::Trailing {
                    extra: (bytes.len() - total) as u32,
                });
            }
        }
        if is_foreign(header) {
            return Err(Error::Magic);
        }
        return Err(Error::Checksum);
    }
    if header.get(..4) != Some(&MAGIC[..]) {
        return Err(Error::Magic);
    }
    let version = u16_at(header, 4).ok_or(Error::Truncated)?;
    if !(OLDEST_VERSION..=VERSION).contains(&version) {
        return Err(Error::Version { found: version });
    }
    let scalar = header.get(6).copied().ok_or(Error::Truncated)?;
    if scalar != 4 && scalar != 8 {
        return Err(Error::Scalar {
            found: scalar,
            expected: 0,
        });
    }
    if total_len as usize != bytes.len() {
        return Err(Error::Body);
    }
    Ok(Header {
        version,
        scalar,
        total_len,
        n: field(16)?,
        e: field(20)?,
        m: field(24)?,
        body_len: field(28)?,
        metadata_len: field(32)?,
    })
}

/// The model at the start of `area`, a region that may be larger than the model: a flash
/// partition, say, whose erased rest reads 0xFF. Its own bytes when its header's length pair is
/// intact and the checksum holds at that length ([`read_header`] refuses such an area as
/// [`Error::Trailing`], bytes appended to a model); the area itself when the model fills it.
///
/// # Errors
/// Those of [`read_header`] on the area, but `Trailing`.
pub fn within(area: &[u8]) -> Result<&[u8], Error> {
    match read_header(area) {
        Ok(_) => Ok(area),
        Err(Error::Trailing { extra }) => area
            .len()
            .checked_sub(extra as usize)
            .and_then(|len| area.get(..len))
            .ok_or(Error::Truncated),
        Err(e) => Err(e),
    }
}

/// Decodes a model file: its parameters, and its ensemble written into `ensemble` (which must
/// hold exactly E·N values).
///
/// # Errors
/// Those of [`read_header`]; [`Error::Scalar`] when the file's scalar is not `T`;
/// [`Error::Body`] for a malformed body; [`Error::Dimension`] when the header, the layout and
/// `ensemble` disagree; [`Error::Layout`] or [`Error::Parameter`] from [`Params::validate`]
/// or for an ensemble value that is not finite or not below [`Real::LIMIT`] in magnitude.
pub fn decode<T: Real>(bytes: &[u8], ensemble: &mut [T]) -> Result<Params<T>, Error> {
    let header = read_header(bytes)?;
    if header.scalar != T::TAG {
        return Err(Error::Scalar {
            found: header.scalar,
            expected: T::TAG,
        });
    }
    let body_len = header.body_len as usize;
    if body_len > MAX_BODY {
        return Err(Error::Body);
    }
    let body = bytes
        .get(HEADER_LEN..HEADER_LEN + body_len)
        .ok_or(Error::Body)?;
    let (mut params, mut rest): (Params<T>, &[u8]) =
        postcard::take_from_bytes(body).map_err(|_| Error::Body)?;
    if header.version >= 3 {
        (params.rate_millihertz, rest) =
            postcard::take_from_bytes(rest).map_err(|_| Error::Body)?;
    }
    if header.version >= 4 {
        (params.relaxation, rest) = postcard::take_from_bytes(rest).map_err(|_| Error::Body)?;
        // Version 4 is written only with a relaxation: one without is a malformed body.
        if params.relaxation.is_none() {
            return Err(Error::Body);
        }
    }
    if !rest.is_empty() {
        return Err(Error::Body);
    }
    params.validate()?;
    let (n, e, m) = (header.n as usize, header.e as usize, header.m as usize);
    let dim = Error::check_dim;
    dim(b'N', params.layout.state_len(), n)?;
    dim(b'M', params.layout.observed_len(), m)?;
    dim(b'E', usize::from(params.members), e)?;
    dim(b'E', ensemble.len(), e * n)?;
    let data_start = HEADER_LEN + body_len;
    let data_len = e * n * T::BYTES;
    let meta_len = header.metadata_len as usize;
    if meta_len > MAX_METADATA || data_start + data_len + meta_len + CRC_LEN != bytes.len() {
        return Err(Error::Body);
    }
    let data = bytes
        .get(data_start..data_start + data_len)
        .ok_or(Error::Body)?;
    let layout = &params.layout;
    let weights_start = layout.weights_offset(0);
    for (x, values) in ensemble
        .chunks_exact_mut(n.max(1))
        // A row's bytes, provably not 0 (a product that wrapped would have made
        // `chunks_exact` keep its panic path in builds that cannot see n is small).
        .zip(data.chunks_exact(n.max(1).saturating_mul(T::BYTES).max(1)))
    {
        let mut values = values.chunks_exact(T::BYTES);
        let mut put = |at: usize| -> Result<(), Error> {
            let v = T::from_le(values.next().ok_or(Error::Body)?).ok_or(Error::Body)?;
            // What `Filter::new` would refuse is refused here, at load.
            if !T::within_limit(v) {
                return Err(Error::Parameter);
            }
            *x.get_mut(at).ok_or(Error::Body)? = v;
            Ok(())
        };
        if header.version >= 2 {
            (0..n).try_for_each(&mut put)?;
            continue;
        }
        // Version 1: each space's weights dof after dof, read into their places here.
        (0..weights_start.min(n)).try_for_each(&mut put)?;
        for (g, space) in layout.spaces.iter().enumerate() {
            for d in 0..usize::from(space.dofs) {
                (0..usize::from(space.basis.count))
                    .try_for_each(|k| put(layout.weight_index(g, d, k).ok_or(Error::Body)?))?;
            }
        }
    }
    Ok(params)
}

/// The metadata section of a checked model file (empty when the file has none).
///
/// # Errors
/// Those of [`read_header`]; [`Error::Body`] when the section lies outside the file.
pub fn metadata(bytes: &[u8]) -> Result<&[u8], Error> {
    let header = read_header(bytes)?;
    let end = bytes.len().saturating_sub(CRC_LEN);
    let start = end
        .checked_sub(header.metadata_len as usize)
        .ok_or(Error::Body)?;
    bytes.get(start..end).ok_or(Error::Body)
}

/// Bytes a model of these parameters takes, without metadata.
///
/// # Errors
/// [`Error::Body`] when the parameters do not serialise within [`MAX_BODY`] bytes.
pub fn encoded_len<T: Real>(params: &Params<T>) -> Result<usize, Error> {
    encoded_len_with_metadata(params, 0)
}

/// Bytes a model of these parameters takes with `metadata_len` bytes of metadata.
///
/// # Errors
/// As [`encoded_len`].
pub fn encoded_len_with_metadata<T: Real>(
    params: &Params<T>,
    metadata_len: usize,
) -> Result<usize, Error> {
    let mut scratch = [0u8; MAX_BODY];
    let body = write_body(params, &mut scratch)?;
    let values = usize::from(params.members) * params.layout.state_len();
    Ok(HEADER_LEN + body + values * T::BYTES + metadata_len + CRC_LEN)
}

/// Writes a model file into `out`, returning the bytes written.
///
/// # Errors
/// Those of [`Params::validate`]; [`Error::Dimension`] when `ensemble` is not E·N values;
/// [`Error::BufferTooSmall`] when `out` is shorter than [`encoded_len`].
pub fn encode<T: Real>(params: &Params<T>, ensemble: &[T], out: &mut [u8]) -> Result<usize, Error> {
    encode_with_metadata(params, ensemble, &[], out)
}

/// As [`encode`], with a metadata section (at most [`MAX_METADATA`] bytes) that the decoder
/// skips and [`metadata`] returns.
///
/// # Errors
/// As [`encode`]; [`Error::Body`] for metadata over [`MAX_METADATA`] bytes.
pub fn encode_with_metadata<T: Real>(
    params: &Params<T>,
    ensemble: &[T],
    meta: &[u8],
    out: &mut [u8],
) -> Result<usize, Error> {
    if meta.len() > MAX_METADATA {
        return Err(Error::Body);
    }
    params.validate()?;
    let (n, e, m) = (
        params.layout.state_len(),
        usize::from(params.members),
        params.layout.observed_len(),
    );
    if ensemble.len() != e * n {
        return Err(Error::Dimension {
            what: b'E',
            expected: (e * n) as u32,
            found: ensemble.len() as u32,
        });
    }
    let total = encoded_len_with_metadata(params, meta.len())?;
    let out = out.get_mut(..total).ok_or(Error::BufferTooSmall)?;
    let (header, rest) = out.split_at_mut(HEADER_LEN);
    let body_len = write_body(params, rest)?;
    header.fill(0);
    let put = |h: &mut [u8], at: usize, v: u32| {
        if let Some(dst) = h.get_mut(at..at + 4) {
            dst.copy_from_slice(&v.to_le_bytes());
        }
    };
    if let Some(dst) = header.get_mut(..4) {
        dst.copy_from_slice(&MAGIC);
    }
    if let Some(dst) = header.get_mut(4..6) {
        dst.copy_from_slice(&version_of(params).to_le_bytes());
    }
    if let Some(dst) = header.get_mut(6) {
        *dst = T::TAG;
    }
    put(header, 8, total as u32);
    put(header, 12, !(total as u32));
    put(header, 16, n as u32);
    put(header, 20, e as u32);
    put(header, 24, m as u32);
    put(header, 28, body_len as u32);
    put(header, 32, meta.len() as u32);
    let data = rest.get_mut(body_len..).ok_or(Error::BufferTooSmall)?;
    let (values, tail) = data.split_at_mut(ensemble.len() * T::BYTES);
    for (v, chunk) in ensemble.iter().zip(values.chunks_exact_mut(T::BYTES)) {
        v.write_le(chunk);
    }
    if let Some(dst) = tail.get_mut(..meta.len()) {
        dst.copy_from_slice(meta);
    }
    let crc = crc32(out.get(..total - CRC_LEN).unwrap_or(&[]));
    if let Some(dst) = out.get_mut(total - CRC_LEN..) {
        dst.copy_from_slice(&crc.to_le_bytes());
    }
    Ok(total)
}

/// The version a model of `params` is written as: 4 with a relaxation, else 3.
fn version_of<T: Real>(params: &Params<T>) -> u16 {
    if params.relaxation.is_some() {
        VERSION
    } else {
        3
    }
}

/// The body: `params` in postcard, then its rate (version 3), then its relaxation (version 4).
/// Returns its length, at most [`MAX_BODY`].
fn write_body<T: Real>(params: &Params<T>, out: &mut [u8]) -> Result<usize, Error> {
    let limit = out.len().min(MAX_BODY);
    let out = out.get_mut(..limit).unwrap_or_default();
    let fields = postcard::to_slice(params, out)
        .map_err(|_| Error::Body)?
        .len();
    let rest = out.get_mut(fields..).unwrap_or_default();
    let rate = postcard::to_slice(&params.rate_millihertz, rest)
        .map_err(|_| Error::Body)?
        .len();
    let mut len = fields + rate;
    if params.relaxation.is_some() {
        let rest = out.get_mut(len..).unwrap_or_default();
        len += postcard::to_slice(&params.relaxation, rest)
            .map_err(|_| Error::Body)?
            .len();
    }
    Ok(len)
}

impl<T: Real, B: Buffers<T>, R: RngCore + SeedableRng> Filter<T, B, R> {
    /// Decodes a model file into `buffers` and starts a filter on it: what the firmware does at
    /// boot, and again to restart an interaction.
    ///
    /// # Errors
    /// Those of [`decode`]; [`Error::Dimension`] when `buffers` were built for other sizes.
    pub fn from_model(bytes: &[u8], mut buffers: B) -> Result<Self, Error> {
        let header = read_header(bytes)?;
        if let Some((n, e, m)) = buffers.dims() {
            for (what, expected, found) in [
                (b'N', n, header.n),
                (b'E', e, header.e),
                (b'M', m, header.m),
            ] {
                if expected != found as usize {
                    return Err(Error::Dimension {
                        what,
                        expected: expected as u32,
                        found,
                    });
                }
            }
        }
        let params = decode(bytes, buffers.parts().ensemble)?;
        Self::new(params, buffers)
    }
}

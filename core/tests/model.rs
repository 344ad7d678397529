//! The `.tdm` model file: round trips, every single-byte corruption, every truncation, the
//! specific error of each header check, the dimension checks of `Filter::from_model`, and the
//! byte layout of `core/FORMAT.md` read back by hand.

mod common;

use common::{bits, buffers, layout, Settings, VecFilter};
use rand_core::SeedableRng;
use tandem_core::{
    crc32,
    model::{
        self, decode, encode, encode_with_metadata, encoded_len, read_header, HEADER_LEN, MAGIC,
        MAX_METADATA, VERSION,
    },
    standard_normal, Basis, Error, Filter, Fusion, Params, Pcg32, Real, Role, Space, Storage,
};

/// State length, members and observed dofs of the small model.
const N: usize = 11;
const E: usize = 3;
const M: usize = 1;
const META: &[u8] = b"name = \"small\"";

/// A small model exercising every field: O 1×3 with a normalised basis, T 1×2 on shifted
/// centres, J 1×2, an LMO of order 2 (N = 2 + 2 + 7 = 11), a gate, full fusion and a seed
/// that needs a long varint.
fn small<T: Real>() -> (Params<T>, Vec<T>) {
    let c = T::from_f64;
    let observed = Space {
        role: Role::Observed,
        dofs: 1,
        basis: Basis {
            normalized: true,
            ..Basis::new(3, c(0.05))
        },
    };
    let task = Space {
        role: Role::Task,
        dofs: 1,
        basis: Basis {
            start: c(-0.1),
            end: c(1.1),
            ..Basis::new(2, c(0.2))
        },
    };
    let joint = Space {
        role: Role::Joint,
        dofs: 1,
        basis: Basis::new(2, c(0.04)),
    };
    let mut settings = Settings::quiet(M, 2.5e-3);
    settings.noise = [1e-3, 2e-4, 3e-5];
    settings.velocity = (0.001, 0.05);
    settings.gate = Some(16.0);
    settings.fusion = Fusion::Full;
    settings.seed = 0x0123_4567_89ab_cdef;
    let params = settings.params(layout(&[observed, task, joint], 2), E);
    assert_eq!(params.layout.state_len(), N);
    let mut rng = Pcg32::seed_from_u64(77);
    let mut ensemble: Vec<T> = (0..E * N).map(|_| standard_normal(&mut rng)).collect();
    for x in ensemble.chunks_exact_mut(N) {
        x[0] = T::ZERO;
        x[1] = c(0.01);
    }
    (params, ensemble)
}

fn file<T: Real>(meta: &[u8]) -> Vec<u8> {
    let (params, ensemble) = small::<T>();
    let mut out = vec![0u8; 4096];
    let len = encode_with_metadata(&params, &ensemble, meta, &mut out).unwrap();
    out.truncate(len);
    out
}

/// Rewrites the CRC after a deliberate edit, so that the check under test is the one reached.
fn reseal(bytes: &mut [u8]) {
    let end = bytes.len() - 4;
    let crc = crc32(&bytes[..end]);
    bytes[end..].copy_from_slice(&crc.to_le_bytes());
}

fn put_u32(bytes: &mut [u8], at: usize, v: u32) {
    bytes[at..at + 4].copy_from_slice(&v.to_le_bytes());
}

/// A version-3 file as an older `version` wrote it: without the rate after the body's other
/// fields (`rate_len` bytes), lengths and checksum to match.
fn as_version(v3: &[u8], version: u16, rate_len: usize) -> Vec<u8> {
    let header = read_header(v3).unwrap();
    let body_end = HEADER_LEN + header.body_len as usize;
    let mut old = [&v3[..body_end - rate_len], &v3[body_end..]].concat();
    old[4..6].copy_from_slice(&version.to_le_bytes());
    let total = old.len() as u32;
    put_u32(&mut old, 8, total);
    put_u32(&mut old, 12, !total);
    put_u32(&mut old, 28, header.body_len - rate_len as u32);
    reseal(&mut old);
    old
}

fn round_trip<T: Real>() {
    let (params, ensemble) = small::<T>();
    for meta in [&b""[..], META] {
        let bytes = file::<T>(meta);
        let header = read_header(&bytes).unwrap();
        // No relaxation: version 3, which readers of version 3 take.
        assert_eq!(header.version, 3);
        assert_eq!(header.scalar, T::TAG);
        assert_eq!(header.total_len as usize, bytes.len());
        assert_eq!(
            (header.n, header.e, header.m),
            (N as u32, E as u32, M as u32)
        );
        assert_eq!(header.metadata_len as usize, meta.len());
        assert_eq!(model::metadata(&bytes).unwrap(), meta);
        if meta.is_empty() {
            assert_eq!(encoded_len(&params).unwrap(), bytes.len());
        }

        let mut decoded = vec![T::ZERO; E * N];
        assert_eq!(decode(&bytes, &mut decoded).unwrap(), params);
        assert_eq!(bits(&decoded), bits(&ensemble));

        // Through a filter on host buffers and on fixed storage, which then step alike.
        let b = buffers(&params, vec![T::ZERO; E * N]);
        let mut from_vecs: VecFilter<T> = Filter::from_model(&bytes, b).unwrap();
        let mut storage = Box::new(Storage::<T, N, E, M>::new());
        let mut from_storage: Filter<T, _> = Filter::from_model(&bytes, &mut *storage).unwrap();
        let mut direct: VecFilter<T> = common::filter(params.clone(), ensemble.clone());
        assert_eq!(from_vecs.params(), &params);
        assert_eq!(bits(from_storage.ensemble()), bits(&ensemble));
        let y = [T::from_f64(0.2)];
        let outputs = [
            from_vecs.step(Some(&y)).unwrap(),
            from_storage.step(Some(&y)).unwrap(),
            direct.step(Some(&y)).unwrap(),
        ];
        assert_eq!(
            common::output_bits(&outputs[0]),
            common::output_bits(&outputs[2])
        );
        assert_eq!(
            common::output_bits(&outputs[1]),
            common::output_bits(&outputs[2])
        );
        assert_eq!(bits(from_storage.ensemble()), bits(direct.ensemble()));
    }
}

#[test]
fn encode_then_decode_gives_the_same_params_and_ensemble_bits() {
    round_trip::<f32>();
    round_trip::<f64>();
}

#[test]
fn every_single_byte_corruption_is_a_checksum_error() {
    for bytes in [file::<f32>(META), file::<f64>(b"")] {
        let mut scratch = vec![0.0f64; E * N];
        let mut scratch32 = vec![0.0f32; E * N];
        for at in 0..bytes.len() {
            for flip in [0x01u8, 0x80, 0xff] {
                let mut bad = bytes.clone();
                bad[at] ^= flip;
                assert_eq!(
                    read_header(&bad),
                    Err(Error::Checksum),
                    "byte {at} ^ {flip:#x}"
                );
                assert_eq!(decode(&bad, &mut scratch), Err(Error::Checksum));
                assert_eq!(decode(&bad, &mut scratch32), Err(Error::Checksum));
            }
        }
    }
}

#[test]
fn every_truncation_is_reported_as_truncated() {
    for bytes in [file::<f32>(META), file::<f64>(b"")] {
        let mut scratch = vec![0.0f64; E * N];
        for len in 0..bytes.len() {
            assert_eq!(
                read_header(&bytes[..len]),
                Err(Error::Truncated),
                "cut at {len}"
            );
            assert_eq!(decode(&bytes[..len], &mut scratch), Err(Error::Truncated));
        }
    }
}

#[test]
fn bytes_appended_to_an_intact_model_are_named_as_such() {
    // They had been reported as a checksum mismatch, as if the model were damaged.
    for bytes in [file::<f32>(META), file::<f64>(b"")] {
        let mut scratch = vec![0.0f64; E * N];
        for extra in [1usize, 3, 4, 100] {
            let mut longer = bytes.clone();
            longer.extend(std::iter::repeat_n(0xA5u8, extra));
            let trailing = Error::Trailing {
                extra: extra as u32,
            };
            assert_eq!(read_header(&longer), Err(trailing), "{extra} bytes");
            assert_eq!(decode(&longer, &mut scratch), Err(trailing));
        }
        // Damage as well as an appendix is damage.
        let mut both = bytes.clone();
        both[40] ^= 1;
        both.push(0);
        assert_eq!(read_header(&both), Err(Error::Checksum));
    }
    let message = Error::Trailing { extra: 12 }.to_string();
    assert_eq!(
        message,
        "model file has 12 bytes after the model's end (appended to it?)"
    );
}

/// A model at the start of a larger flash area (erased to 0xFF) is taken off its front by
/// `model::within`; `read_header` on the whole area says `Trailing`, which had left a firmware
/// with the model in a partition no way to find its length.
#[test]
fn a_model_in_a_larger_flash_area_is_found_by_within() {
    let bytes = file::<f32>(META);
    let mut area = bytes.clone();
    area.resize(32 * 1024, 0xFF);
    assert!(matches!(read_header(&area), Err(Error::Trailing { .. })));
    assert_eq!(tandem_core::model::within(&area), Ok(&bytes[..]));
    assert_eq!(tandem_core::model::within(&bytes), Ok(&bytes[..]));
    // An erased area, or a damaged model in one, is still refused.
    assert_eq!(tandem_core::model::within(&[0xFF; 4096]), Err(Error::Magic));
    let mut damaged = area.clone();
    damaged[40] ^= 1;
    assert_eq!(tandem_core::model::within(&damaged), Err(Error::Checksum));
    let mut scratch = vec![0.0f32; E * N];
    decode(tandem_core::model::within(&area).unwrap(), &mut scratch).unwrap();
}

#[test]
fn each_header_check_gives_its_own_error() {
    let good = file::<f32>(META);
    let mut scratch = vec![0.0f32; E * N];
    let edited = |at: usize, bytes_at: &[u8]| {
        let mut b = good.clone();
        b[at..at + bytes_at.len()].copy_from_slice(bytes_at);
        reseal(&mut b);
        b
    };

    assert_eq!(read_header(&edited(0, b"TNDX")), Err(Error::Magic));
    // Not a model file at all: the length pair is nonsense and so is the magic.
    let text = b"id,x,y,z\n0,0.1,0.2,0.3\n1,0.1,0.2,0.3\n2,0.1,0.2,0.3\n".to_vec();
    assert_eq!(read_header(&text), Err(Error::Magic));
    for version in [0u16, VERSION + 1] {
        assert_eq!(
            read_header(&edited(4, &version.to_le_bytes())),
            Err(Error::Version { found: version })
        );
    }
    assert_eq!(
        read_header(&edited(6, &[2])),
        Err(Error::Scalar {
            found: 2,
            expected: 0
        })
    );
    // A consistent length pair that disagrees with the file, under a valid checksum.
    let len = good.len() as u32 - 1;
    let mut pair = len.to_le_bytes().to_vec();
    pair.extend((!len).to_le_bytes());
    assert_eq!(read_header(&edited(8, &pair)), Err(Error::Body));

    // The scalar must be the filter's.
    let mut as_f64 = vec![0.0f64; E * N];
    let f32_in_f64 = Error::Scalar {
        found: 4,
        expected: 8,
    };
    assert_eq!(decode(&good, &mut as_f64), Err(f32_in_f64));
    // Said as what it is, not as a tag this build cannot read (it had been "unsupported scalar
    // tag 4").
    assert_eq!(
        f32_in_f64.to_string(),
        "model is f32 (scalar tag 4) and this filter runs f64"
    );
    assert_eq!(
        Error::Scalar {
            found: 2,
            expected: 0
        }
        .to_string(),
        "unsupported scalar tag 2 (4 for f32, 8 for f64)"
    );
    assert_eq!(
        decode(&file::<f64>(b""), &mut scratch),
        Err(Error::Scalar {
            found: 8,
            expected: 4
        })
    );
    let b = buffers(&small::<f64>().0, vec![0.0; E * N]);
    assert_eq!(
        VecFilter::<f64>::from_model(&good, b).unwrap_err(),
        Error::Scalar {
            found: 4,
            expected: 8
        }
    );

    // Header dimensions against the body's layout.
    let dim = |what, expected, found| Error::Dimension {
        what,
        expected,
        found,
    };
    let mut b = good.clone();
    put_u32(&mut b, 16, N as u32 + 1);
    reseal(&mut b);
    assert_eq!(
        decode(&b, &mut scratch),
        Err(dim(b'N', N as u32, N as u32 + 1))
    );
    let mut b = good.clone();
    put_u32(&mut b, 24, 2);
    reseal(&mut b);
    assert_eq!(decode(&b, &mut scratch), Err(dim(b'M', 1, 2)));
    let mut b = good.clone();
    put_u32(&mut b, 20, E as u32 + 1);
    reseal(&mut b);
    assert_eq!(
        decode(&b, &mut scratch),
        Err(dim(b'E', E as u32, E as u32 + 1))
    );
    // The caller's ensemble slice.
    let mut short = vec![0.0f32; E * N - 1];
    assert_eq!(
        decode(&good, &mut short),
        Err(dim(b'E', (E * N - 1) as u32, (E * N) as u32))
    );

    // Section lengths and contents.
    let body_len = read_header(&good).unwrap().body_len;
    let mut b = good.clone();
    put_u32(&mut b, 28, body_len - 1);
    reseal(&mut b);
    assert_eq!(decode(&b, &mut scratch), Err(Error::Body));
    let mut b = good.clone();
    put_u32(&mut b, 32, MAX_METADATA as u32 + 1);
    reseal(&mut b);
    assert_eq!(decode(&b, &mut scratch), Err(Error::Body));
    let first_value = HEADER_LEN + body_len as usize;
    let mut b = good.clone();
    b[first_value..first_value + 4].copy_from_slice(&f32::NAN.to_le_bytes());
    reseal(&mut b);
    assert_eq!(decode(&b, &mut scratch), Err(Error::Parameter));
    // Finite but beyond `Real::LIMIT`: `Filter::new` would refuse it, so decoding does too.
    for v in [<f32 as Real>::LIMIT, -2.0 * <f32 as Real>::LIMIT, f32::MAX] {
        let mut b = good.clone();
        b[first_value..first_value + 4].copy_from_slice(&v.to_le_bytes());
        reseal(&mut b);
        assert_eq!(decode(&b, &mut scratch), Err(Error::Parameter), "{v}");
    }
}

#[test]
fn from_model_checks_the_storage_it_was_compiled_for() {
    let bytes = file::<f32>(META);
    let dim = |what, expected, found| Error::Dimension {
        what,
        expected,
        found,
    };
    let mut wrong_n = Storage::<f32, 12, E, M>::new();
    assert_eq!(
        Filter::<f32, _>::from_model(&bytes, &mut wrong_n).unwrap_err(),
        dim(b'N', 12, N as u32)
    );
    let mut wrong_e = Storage::<f32, N, 4, M>::new();
    assert_eq!(
        Filter::<f32, _>::from_model(&bytes, &mut wrong_e).unwrap_err(),
        dim(b'E', 4, E as u32)
    );
    let mut wrong_m = Storage::<f32, N, E, 2>::new();
    assert_eq!(
        Filter::<f32, _>::from_model(&bytes, &mut wrong_m).unwrap_err(),
        dim(b'M', 2, M as u32)
    );
    // A board built for the ur5 reference size (29 KB of storage, so on the heap here).
    let mut ur5 = Box::new(Storage::<f32, 158, 45, 3>::new());
    assert_eq!(
        Filter::<f32, _>::from_model(&bytes, &mut *ur5).unwrap_err(),
        dim(b'N', 158, N as u32)
    );
    // Storage of the right sizes in the wrong scalar: the decoder's scalar check.
    let mut f64_storage = Storage::<f64, N, E, M>::new();
    assert_eq!(
        Filter::<f64, _>::from_model(&bytes, &mut f64_storage).unwrap_err(),
        Error::Scalar {
            found: 4,
            expected: 8
        }
    );
    // Host scratch of the wrong length.
    let (params, _) = small::<f32>();
    let mut b = buffers(&params, vec![0.0; E * N]);
    b.2.pop();
    assert_eq!(
        VecFilter::<f32>::from_model(&bytes, b).unwrap_err(),
        dim(b'S', (M * N - 1) as u32, (M * N) as u32)
    );
}

#[test]
fn encode_reports_bad_input() {
    let (params, ensemble) = small::<f64>();
    let total = encoded_len(&params).unwrap();
    let mut out = vec![0u8; total - 1];
    assert_eq!(
        encode(&params, &ensemble, &mut out),
        Err(Error::BufferTooSmall)
    );
    let mut out = vec![0u8; total];
    assert_eq!(encode(&params, &ensemble, &mut out), Ok(total));
    assert_eq!(
        encode(&params, &ensemble[1..], &mut out),
        Err(Error::Dimension {
            what: b'E',
            expected: (E * N) as u32,
            found: (E * N - 1) as u32,
        })
    );
    let big = vec![b'x'; MAX_METADATA + 1];
    let mut out = vec![0u8; 8192];
    assert_eq!(
        encode_with_metadata(&params, &ensemble, &big, &mut out),
        Err(Error::Body)
    );
    let mut bad = params.clone();
    bad.members = 1;
    assert_eq!(encode(&bad, &ensemble, &mut out), Err(Error::Parameter));
}

// ---------------------------------------------------------------------------------------------
// FORMAT.md, read back by hand

/// A cursor over postcard's wire format as FORMAT.md describes it.
struct Wire<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl Wire<'_> {
    fn byte(&mut self) -> u8 {
        let b = self.bytes[self.at];
        self.at += 1;
        b
    }
    /// Unsigned LEB128: 7 bits a byte, least significant first, high bit = more.
    fn varint(&mut self) -> u64 {
        let (mut v, mut shift) = (0u64, 0);
        loop {
            let b = self.byte();
            v |= u64::from(b & 0x7f) << shift;
            if b & 0x80 == 0 {
                return v;
            }
            shift += 7;
        }
    }
    fn scalar(&mut self, width: usize) -> f64 {
        let raw = &self.bytes[self.at..self.at + width];
        self.at += width;
        match width {
            4 => f64::from(f32::from_le_bytes(raw.try_into().unwrap())),
            _ => f64::from_le_bytes(raw.try_into().unwrap()),
        }
    }
}

fn format_matches<T: Real>() {
    let (params, ensemble) = small::<T>();
    let bytes = file::<T>(META);
    let u32_at = |at: usize| u32::from_le_bytes(bytes[at..at + 4].try_into().unwrap());

    // Header.
    assert_eq!(&bytes[0..4], &MAGIC);
    assert_eq!(u16::from_le_bytes([bytes[4], bytes[5]]), 3);
    assert_eq!(bytes[6], T::TAG);
    assert_eq!(bytes[7], 0);
    assert_eq!(u32_at(8) as usize, bytes.len());
    assert_eq!(u32_at(12), !u32_at(8));
    assert_eq!([u32_at(16), u32_at(20), u32_at(24)], [11, 3, 1]);
    let body_len = u32_at(28) as usize;
    assert_eq!(u32_at(32) as usize, META.len());
    assert_eq!(HEADER_LEN, 36);

    // Body: Params in declaration order.
    let w = T::BYTES;
    let c = |v: T| v.to_f64();
    let mut r = Wire {
        bytes: &bytes[36..36 + body_len],
        at: 0,
    };
    assert_eq!(r.varint(), params.layout.spaces.len() as u64);
    for s in &params.layout.spaces {
        let role = [Role::Observed, Role::Task, Role::Joint, Role::Other][r.varint() as usize];
        assert_eq!(role, s.role);
        assert_eq!(r.varint(), u64::from(s.dofs));
        assert_eq!(r.varint(), u64::from(s.basis.count));
        assert_eq!(r.scalar(w), c(s.basis.width));
        assert_eq!(r.scalar(w), c(s.basis.start));
        assert_eq!(r.scalar(w), c(s.basis.end));
        assert_eq!(r.byte(), u8::from(s.basis.normalized));
    }
    assert_eq!(r.byte(), params.layout.lmo_order);
    assert_eq!(r.varint(), u64::from(params.members));
    assert_eq!(r.varint(), params.measurement_variance.len() as u64);
    for &v in &params.measurement_variance {
        assert_eq!(r.scalar(w), c(v));
    }
    assert_eq!(r.scalar(w), c(params.noise.phase));
    assert_eq!(r.scalar(w), c(params.noise.phase_velocity));
    assert_eq!(r.scalar(w), c(params.noise.lmo));
    assert_eq!(r.scalar(w), c(params.phase_velocity_min));
    assert_eq!(r.scalar(w), c(params.phase_velocity_max));
    assert_eq!(r.byte(), 1, "gate is Some");
    assert_eq!(r.scalar(w), c(params.gate.unwrap()));
    assert_eq!(r.varint(), 1, "Fusion::Full");
    assert_eq!(r.varint(), params.seed);
    assert_eq!(r.byte(), 1, "the rate is Some");
    assert_eq!(r.varint(), u64::from(params.rate_millihertz.unwrap()));
    assert_eq!(r.at, body_len, "the body is exactly Params and the rate");

    // Ensemble, metadata, CRC.
    let data = 36 + body_len;
    let mut r = Wire {
        bytes: &bytes,
        at: data,
    };
    for &v in &ensemble {
        assert_eq!(r.scalar(w).to_bits(), v.to_f64().to_bits());
    }
    assert_eq!(&bytes[r.at..r.at + META.len()], META);
    let end = bytes.len() - 4;
    assert_eq!(r.at + META.len(), end);
    assert_eq!(u32_at(end), crc32(&bytes[..end]));
}

#[test]
fn the_bytes_are_laid_out_as_format_md_says() {
    format_matches::<f32>();
    format_matches::<f64>();
}

/// The example of FORMAT.md, byte for byte: the page is checked against the encoder.
#[test]
fn the_example_in_format_md_is_what_the_encoder_writes() {
    let page = include_str!("../FORMAT.md");
    let example = page.split("## Example").nth(1).expect("an Example section");
    let block = example
        .split("```text")
        .nth(1)
        .and_then(|b| b.split("```").next())
        .expect("a text block");
    let documented: Vec<u8> = block
        .lines()
        .flat_map(|line| line.split_whitespace().skip(1))
        .map(|hex| u8::from_str_radix(hex, 16).expect("hex bytes"))
        .collect();

    let spaces = [
        common::space::<f32>(Role::Observed, 1, 2, 0.25),
        common::space(Role::Joint, 1, 2, 0.25),
    ];
    let mut settings = Settings::quiet(1, 0.01);
    settings.noise = [0.0, 0.001, 0.0];
    settings.velocity = (0.0, 0.1);
    settings.seed = 300;
    let params = settings.params(layout(&spaces, 0), 2);
    let ensemble = [
        0.0f32, 0.01, 1.0, -1.0, 0.5, 2.0, 0.0, 0.02, 1.5, -0.5, 0.25, 1.0,
    ];
    let mut out = vec![0u8; 256];
    let len = encode_with_metadata(&params, &ensemble, b"hi", &mut out).unwrap();
    assert_eq!(len, 158);
    assert_eq!(&out[..len], &documented[..]);
}

/// A version-1 file stored each space's weights dof after dof: it still loads, each weight in
/// its place in the function-after-function order of version 2.
#[test]
fn version_1_files_load_with_their_weights_reordered() {
    let space = |role, dofs, count| Space {
        role,
        dofs,
        basis: Basis::new(count, 0.05),
    };
    let spaces = [
        space(Role::Observed, 2, 3),
        space(Role::Task, 1, 2),
        space(Role::Joint, 2, 2),
    ];
    let params = Settings::quiet(2, 1e-3).params(layout(&spaces, 2), 2);
    let layout = &params.layout;
    let n = layout.state_len();
    assert_eq!(n, 2 + 4 + 6 + 2 + 4);
    let ensemble: Vec<f64> = (0..2 * n).map(|i| i as f64 * 0.01).collect();
    let mut v3 = vec![0u8; 4096];
    let len = encode(&params, &ensemble, &mut v3).unwrap();
    v3.truncate(len);
    // Some(120 000): 01, then c0 a9 07.
    let v2 = as_version(&v3, 2, 4);

    // The same model as version 1 wrote it: each member's weights dof after dof.
    let mut v1 = as_version(&v3, 1, 4);
    let data = HEADER_LEN + read_header(&v2).unwrap().body_len as usize;
    let mut at = data;
    for x in ensemble.chunks_exact(n) {
        let mut file_order: Vec<f64> = x[..layout.weights_offset(0)].to_vec();
        for (g, space) in layout.spaces.iter().enumerate() {
            for d in 0..usize::from(space.dofs) {
                file_order.extend(layout.dof_weights(x, g, d));
            }
        }
        for v in file_order {
            v1[at..at + 8].copy_from_slice(&v.to_le_bytes());
            at += 8;
        }
    }
    assert_ne!(
        v1[data..at],
        v2[data..at],
        "the two orders differ for this layout"
    );
    reseal(&mut v1);

    // Neither older version says its rate.
    let unrated = Params {
        rate_millihertz: None,
        relaxation: None,
        ..params.clone()
    };
    let mut decoded = vec![0.0f64; 2 * n];
    assert_eq!(decode(&v1, &mut decoded).unwrap(), unrated);
    assert_eq!(bits(&decoded), bits(&ensemble));
    let mut decoded = vec![0.0f64; 2 * n];
    assert_eq!(decode(&v2, &mut decoded).unwrap(), unrated);
    assert_eq!(bits(&decoded), bits(&ensemble));
    let mut decoded = vec![0.0f64; 2 * n];
    assert_eq!(decode(&v3, &mut decoded).unwrap(), params);
    assert_eq!(bits(&decoded), bits(&ensemble));
}

/// Version 3 keeps the demos' rate, or that it is not known; a rate of 0 Hz is refused, and
/// an older version's body with a rate after it is malformed.
#[test]
fn the_rate_is_kept_and_checked() {
    let (params, ensemble) = small::<f32>();
    let encoded = |rate| {
        let p = Params {
            rate_millihertz: rate,
            relaxation: None,
            ..params.clone()
        };
        let mut out = vec![0u8; encoded_len(&p).unwrap()];
        encode(&p, &ensemble, &mut out).map(|len| out[..len].to_vec())
    };
    for rate in [None, Some(1), Some(29_970), Some(u32::MAX)] {
        let bytes = encoded(rate).unwrap();
        let mut decoded = vec![0.0f32; ensemble.len()];
        assert_eq!(decode(&bytes, &mut decoded).unwrap().rate_millihertz, rate);
    }
    assert_eq!(encoded(Some(0)), Err(Error::Parameter));
    // The same zero written by hand (00 → 01 00): refused at load.
    let mut zero = encoded(None).unwrap();
    let body_len = read_header(&zero).unwrap().body_len;
    let body_end = HEADER_LEN + body_len as usize;
    zero[body_end - 1] = 1;
    zero.insert(body_end, 0);
    let total = zero.len() as u32;
    put_u32(&mut zero, 8, total);
    put_u32(&mut zero, 12, !total);
    put_u32(&mut zero, 28, body_len + 1);
    reseal(&mut zero);
    let mut decoded = vec![0.0f32; ensemble.len()];
    assert_eq!(decode(&zero, &mut decoded), Err(Error::Parameter));
    // A version-2 file does not have the rate: one after its body is left over.
    let mut v2 = encoded(Some(120_000)).unwrap();
    v2[4..6].copy_from_slice(&2u16.to_le_bytes());
    reseal(&mut v2);
    assert_eq!(decode(&v2, &mut decoded), Err(Error::Body));
}

/// A relaxation is written after the rate as version 4, and read back; a model without one
/// stays version 3 (what version-3 readers take). A relaxation outside (0, 1] is refused, and
/// a version-4 file without one, or a version-3 file with one after its rate, is malformed.
#[test]
fn the_relaxation_is_kept_as_version_4_and_checked() {
    let (params, ensemble) = small::<f32>();
    let encoded = |relaxation| {
        let p = Params {
            relaxation,
            ..params.clone()
        };
        let mut out = vec![0u8; encoded_len(&p).unwrap()];
        encode(&p, &ensemble, &mut out).map(|len| out[..len].to_vec())
    };
    for (relaxation, version) in [
        (None, 3),
        (Some(0.5), VERSION),
        (Some(1e-3), 4),
        (Some(1.0), 4),
    ] {
        let bytes = encoded(relaxation).unwrap();
        assert_eq!(
            read_header(&bytes).unwrap().version,
            version,
            "{relaxation:?}"
        );
        let mut decoded = vec![0.0f32; ensemble.len()];
        let back = decode(&bytes, &mut decoded).unwrap();
        assert_eq!(back.relaxation, relaxation);
        assert_eq!(back.rate_millihertz, params.rate_millihertz);
        assert_eq!(bits(&decoded), bits(&ensemble));
    }
    // 1e-30 would do nothing: 1 − α is 1 in f32.
    for bad in [0.0, 1e-30, -0.5, 1.001, f32::NAN, f32::INFINITY] {
        assert_eq!(encoded(Some(bad)), Err(Error::Parameter), "{bad}");
    }
    // 0.5 written, then its last bytes made 1.5's (f32 little-endian: 0x3f000000, 0x3fc00000).
    let mut high = encoded(Some(0.5)).unwrap();
    let body_end = HEADER_LEN + read_header(&high).unwrap().body_len as usize;
    assert_eq!(&high[body_end - 5..body_end], &[1, 0, 0, 0, 0x3f]);
    high[body_end - 2] = 0xc0;
    reseal(&mut high);
    let mut decoded = vec![0.0f32; ensemble.len()];
    assert_eq!(decode(&high, &mut decoded), Err(Error::Parameter));
    // Version 4 says a relaxation follows the rate: a version-3 body under it is malformed.
    let mut v4 = encoded(None).unwrap();
    v4[4..6].copy_from_slice(&4u16.to_le_bytes());
    reseal(&mut v4);
    assert_eq!(decode(&v4, &mut decoded), Err(Error::Body));
    // And a version-3 file does not have one: one after its rate is left over.
    let mut v3 = encoded(Some(0.5)).unwrap();
    v3[4..6].copy_from_slice(&3u16.to_le_bytes());
    reseal(&mut v3);
    assert_eq!(decode(&v3, &mut decoded), Err(Error::Body));
    // An f64 relaxation that does nothing in f32 (1 − α rounds to 1 there) is none there: the
    // f32 model is written as version 3.
    for tiny in [1e-9, 1e-12] {
        let wide = Params {
            relaxation: Some(tiny),
            ..params.cast::<f64>()
        };
        assert_eq!(wide.validate(), Ok(()));
        let narrow = wide.cast::<f32>();
        assert_eq!(narrow.relaxation, None, "{tiny}");
        let mut out = vec![0u8; encoded_len(&narrow).unwrap()];
        let len = encode(&narrow, &ensemble, &mut out).unwrap();
        assert_eq!(read_header(&out[..len]).unwrap().version, 3, "{tiny}");
    }
}

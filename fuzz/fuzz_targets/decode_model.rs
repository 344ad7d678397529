//! Any bytes as a `.tdm` model file: `read_header`, `metadata`, `decode` (f32 and f64) and
//! `Filter::from_model` must return `Ok` or `Err`, never panic or hang.
//!
//! Random bytes almost never carry a valid CRC-32, so every input is checked twice: as given,
//! and with its length pair (bytes 8..16) and checksum (last 4 bytes) made consistent, which
//! lets the mutations reach the postcard body, the dimension checks and the ensemble.
#![no_main]

use libfuzzer_sys::fuzz_target;
use tandem_core::{
    crc32,
    model::{self, HEADER_LEN, MAX_METADATA},
    Error, Filter, Pcg32, Real,
};

/// Largest buffer (values) the target allocates for a header's N·E, E·M or M·N.
const MAX_VALUES: usize = 1 << 20;
/// Largest ensemble (N·E values) a decoded model is also stepped on.
const MAX_STEPPED: usize = 1 << 16;

type Vecs<T> = (Vec<T>, Vec<T>, Vec<T>);

fn buffers<T: Real>(n: usize, e: usize, m: usize) -> Vecs<T> {
    (
        vec![T::ZERO; n * e],
        vec![T::ZERO; e * m],
        vec![T::ZERO; m * n],
    )
}

/// Decodes `bytes` as a model of scalar `T`; on success checks what the decoder promises and
/// that the model survives an encode/decode round trip. Returns whether it decoded.
fn decode_as<T: Real>(bytes: &[u8], n: usize, e: usize, m: usize) -> bool {
    let mut ensemble = vec![T::ZERO; n * e];
    let decoded = model::decode::<T>(bytes, &mut ensemble);
    let from_model = Filter::<T, Vecs<T>, Pcg32>::from_model(bytes, buffers(n, e, m));
    // `from_model` is `decode` plus `Filter::new`: it accepts no file `decode` rejects, and
    // rejects one `decode` accepts only for an ensemble value at or beyond `Real::LIMIT`
    // (which `Filter::new` refuses and `decode` lets through).
    match (&decoded, &from_model) {
        (Err(_), Ok(_)) => panic!("from_model accepted what decode rejects: {decoded:?}"),
        (Ok(_), Err(e)) => {
            assert_eq!(*e, Error::Parameter, "decode Ok but from_model {e:?}");
            assert!(
                ensemble.iter().any(|v| !(v.abs() < T::LIMIT)),
                "from_model Parameter with every value below LIMIT"
            );
        }
        (Err(a), Err(b)) => assert_eq!(a, b, "decode and from_model fail differently"),
        (Ok(_), Ok(_)) => {}
    }
    let Ok(params) = decoded else {
        return false;
    };
    assert!(params.validate().is_ok(), "decode returned invalid params");
    assert!(
        ensemble.iter().all(|v| v.is_finite()),
        "non-finite ensemble"
    );
    assert_eq!(params.layout.state_len(), n);
    assert_eq!(usize::from(params.members), e);
    assert_eq!(params.layout.observed_len(), m);

    // Round trip: what was decoded encodes, and decodes back to the same model.
    let meta = model::metadata(bytes).expect("metadata of a decoded model");
    assert!(meta.len() <= MAX_METADATA);
    let len = model::encoded_len_with_metadata(&params, meta.len()).expect("encoded_len");
    let mut out = vec![0u8; len];
    let written =
        model::encode_with_metadata(&params, &ensemble, meta, &mut out).expect("re-encode");
    assert_eq!(written, len);
    let mut again = vec![T::ZERO; n * e];
    let params2 = model::decode::<T>(&out, &mut again).expect("re-decode");
    assert_eq!(params, params2);
    assert!(ensemble
        .iter()
        .zip(&again)
        .all(|(a, b)| a.to_f64().to_bits() == b.to_f64().to_bits()));

    // A decoded model must also run: a few steps, any result but a panic.
    if let (Ok(mut filter), true) = (from_model, n * e <= MAX_STEPPED) {
        let zeros = vec![T::ZERO; m];
        let half = vec![T::HALF; m];
        let _ = filter.step(None);
        let _ = filter.step(Some(&zeros));
        let _ = filter.step(Some(&half));
        let present: Vec<bool> = (0..m).map(|d| d % 2 == 0).collect();
        let _ = filter.step_partial(&half, &present);
    }
    true
}

fn check(bytes: &[u8]) {
    let header = model::read_header(bytes);
    let meta = model::metadata(bytes);
    match header {
        Err(e) => assert_eq!(meta, Err(e), "metadata and read_header disagree"),
        Ok(_) => assert!(
            matches!(meta, Ok(_) | Err(Error::Body)),
            "metadata: {meta:?}"
        ),
    }
    let Ok(h) = header else {
        return;
    };
    let (n, e, m) = (h.n as usize, h.e as usize, h.m as usize);
    let (Some(ne), Some(em), Some(mn)) = (n.checked_mul(e), e.checked_mul(m), m.checked_mul(n))
    else {
        return;
    };
    if ne > MAX_VALUES || em > MAX_VALUES || mn > MAX_VALUES {
        return;
    }
    let f32_ok = decode_as::<f32>(bytes, n, e, m);
    let f64_ok = decode_as::<f64>(bytes, n, e, m);
    assert!(!(f32_ok && f64_ok), "one file decoded as both f32 and f64");
}

fuzz_target!(|data: &[u8]| {
    check(data);
    if data.len() >= HEADER_LEN + 4 {
        let mut fixed = data.to_vec();
        let len = fixed.len();
        let total = len as u32;
        fixed[8..12].copy_from_slice(&total.to_le_bytes());
        fixed[12..16].copy_from_slice(&(!total).to_le_bytes());
        let crc = crc32(&fixed[..len - 4]);
        fixed[len - 4..].copy_from_slice(&crc.to_le_bytes());
        if fixed != data {
            check(&fixed);
        }
    }
});

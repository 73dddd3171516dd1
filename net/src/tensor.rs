//! `Tensor` ⇄ `(shape, data)`: little-endian bytes, one copy each way.
//!
//! Encoding copies the `f32`s into one [`Bytes`] buffer; decoding copies the bytes into one
//! `Vec<f32>` (`chunks_exact(4)` + `f32::from_le_bytes`, which compiles to a plain copy on
//! little-endian hosts). `u8` tensors are not copied at all in either direction.
//!
//! Decoders check everything before allocating: the dtype, the shape's element count (with
//! overflow checks) against a caller's limit, and the data length against the shape.

use bytes::Bytes;
use wbc_proto::v1::{DType, Tensor};

use crate::Refusal;

/// Bytes per element of a dtype; `None` for unspecified/unknown values.
pub fn dtype_size(dtype: i32) -> Option<usize> {
    match DType::try_from(dtype) {
        Ok(DType::DtypeF32) => Some(4),
        Ok(DType::DtypeU8) => Some(1),
        _ => None,
    }
}

/// `f32`s as little-endian bytes (one copy).
pub fn f32_to_le_bytes(data: &[f32]) -> Bytes {
    let mut buf = vec![0u8; data.len() * 4];
    for (dst, x) in buf.chunks_exact_mut(4).zip(data) {
        dst.copy_from_slice(&x.to_le_bytes());
    }
    Bytes::from(buf)
}

/// Appends little-endian `f32`s from `bytes` to `out`, checking that every value is finite.
/// `bytes.len()` must be a multiple of 4 (checked). On a non-finite value returns its element
/// index within `bytes`; `out` may then hold a prefix of the values.
pub fn extend_f32_finite(out: &mut Vec<f32>, bytes: &[u8]) -> Result<(), FiniteError> {
    if !bytes.len().is_multiple_of(4) {
        return Err(FiniteError::Misaligned);
    }
    let start = out.len();
    out.extend(
        bytes
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])),
    );
    // A separate pass keeps the copy vectorised; the check is branch-free per element.
    let new = &out[start..];
    if !new.iter().all(|x| x.is_finite()) {
        let index = new.iter().position(|x| !x.is_finite()).unwrap_or(0);
        return Err(FiniteError::NonFinite(index));
    }
    Ok(())
}

/// Why [`extend_f32_finite`] failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FiniteError {
    Misaligned,
    NonFinite(usize),
}

/// Number of elements of `shape`, or `None` on overflow.
pub fn checked_numel(shape: &[u64]) -> Option<u64> {
    shape.iter().try_fold(1u64, |acc, &d| acc.checked_mul(d))
}

/// A named `f32` tensor (one copy of `data`).
pub fn encode_f32(name: impl Into<String>, shape: &[usize], data: &[f32]) -> Tensor {
    debug_assert_eq!(
        shape.iter().product::<usize>(),
        data.len(),
        "shape does not match data"
    );
    Tensor {
        name: name.into(),
        shape: shape.iter().map(|&d| d as u64).collect(),
        dtype: DType::DtypeF32 as i32,
        data: f32_to_le_bytes(data),
    }
}

/// A named `u8` tensor (no copy when `data` is already `Bytes` or a `Vec<u8>`).
pub fn encode_u8(name: impl Into<String>, shape: &[usize], data: impl Into<Bytes>) -> Tensor {
    let data = data.into();
    debug_assert_eq!(
        shape.iter().product::<usize>(),
        data.len(),
        "shape does not match data"
    );
    Tensor {
        name: name.into(),
        shape: shape.iter().map(|&d| d as u64).collect(),
        dtype: DType::DtypeU8 as i32,
        data,
    }
}

/// Checks a tensor's dtype, size (elements ≤ `max_elems`) and data length; returns its shape.
pub fn check_tensor(t: &Tensor, dtype: DType, max_elems: u64) -> Result<Vec<usize>, Refusal> {
    let what = || tensor_label(&t.name);
    if t.dtype != dtype as i32 {
        return Err(Refusal::DType {
            what: what(),
            got: t.dtype,
            expected: dtype.as_str_name(),
        });
    }
    let numel = checked_numel(&t.shape).ok_or_else(|| Refusal::TooLarge {
        what: what(),
        size: u64::MAX,
        limit: max_elems,
    })?;
    if numel > max_elems {
        return Err(Refusal::TooLarge {
            what: what(),
            size: numel,
            limit: max_elems,
        });
    }
    // numel ≤ max_elems, which callers keep far below usize::MAX / 4.
    let elem = dtype_size(t.dtype).unwrap_or(1) as u64;
    let expected = numel.saturating_mul(elem);
    if t.data.len() as u64 != expected {
        return Err(Refusal::DataLength {
            what: what(),
            got: t.data.len() as u64,
            expected,
        });
    }
    Ok(t.shape.iter().map(|&d| d as usize).collect())
}

/// Decodes an `f32` tensor: `(shape, values)`, refusing a wrong dtype, a length that does not
/// match the shape, more than `max_elems` elements, or any NaN/inf. One copy.
pub fn decode_f32(t: &Tensor, max_elems: u64) -> Result<(Vec<usize>, Vec<f32>), Refusal> {
    let shape = check_tensor(t, DType::DtypeF32, max_elems)?;
    let mut out = Vec::with_capacity(t.data.len() / 4);
    match extend_f32_finite(&mut out, &t.data) {
        Ok(()) => Ok((shape, out)),
        Err(FiniteError::NonFinite(i)) => Err(Refusal::NonFinite {
            what: tensor_label(&t.name),
            index: i as u64,
        }),
        // check_tensor verified the length is numel * 4.
        Err(FiniteError::Misaligned) => Err(Refusal::DataLength {
            what: tensor_label(&t.name),
            got: t.data.len() as u64,
            expected: t.data.len() as u64 / 4 * 4,
        }),
    }
}

/// Decodes a `u8` tensor without copying: `(shape, bytes)` (a slice of the receive buffer).
pub fn decode_u8(t: &Tensor, max_elems: u64) -> Result<(Vec<usize>, Bytes), Refusal> {
    let shape = check_tensor(t, DType::DtypeU8, max_elems)?;
    Ok((shape, t.data.clone()))
}

/// A tensor name for messages: at most 64 characters, control characters replaced.
pub(crate) fn tensor_label(name: &str) -> String {
    let mut s: String = name
        .chars()
        .take(64)
        .map(|c| if c.is_control() { '?' } else { c })
        .collect();
    if s.is_empty() {
        s.push_str("<unnamed tensor>");
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn f32_round_trip() {
        let data = [1.0f32, -2.5, 3.25e-8, f32::MAX, f32::MIN_POSITIVE, -0.0];
        let t = encode_f32("w", &[2, 3], &data);
        assert_eq!(t.data.len(), 24);
        assert_eq!(&t.data[..4], &1.0f32.to_le_bytes());
        let (shape, back) = decode_f32(&t, 1 << 20).unwrap();
        assert_eq!(shape, vec![2, 3]);
        assert_eq!(
            back.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
            data.iter().map(|x| x.to_bits()).collect::<Vec<_>>()
        );
    }

    #[test]
    fn u8_is_zero_copy() {
        let bytes = Bytes::from(vec![0u8, 1, 1, 0]);
        let t = encode_u8("flags", &[4], bytes.clone());
        let (shape, back) = decode_u8(&t, 16).unwrap();
        assert_eq!(shape, vec![4]);
        assert_eq!(back.as_ptr(), bytes.as_ptr());
    }

    #[test]
    fn refusals() {
        let mut t = encode_f32("w", &[2, 2], &[1.0, 2.0, 3.0, 4.0]);
        assert_eq!(decode_f32(&t, 3).unwrap_err().reason(), "too_large");
        t.shape = vec![u64::MAX, 2];
        assert_eq!(decode_f32(&t, 1 << 30).unwrap_err().reason(), "too_large");
        t.shape = vec![2, 3];
        assert_eq!(decode_f32(&t, 100).unwrap_err().reason(), "data_length");
        t.shape = vec![2, 2];
        t.dtype = DType::DtypeU8 as i32;
        assert_eq!(decode_f32(&t, 100).unwrap_err().reason(), "dtype");
        t.dtype = 77;
        assert_eq!(decode_f32(&t, 100).unwrap_err().reason(), "dtype");
        let t = encode_f32("w", &[3], &[1.0, f32::NAN, 2.0]);
        assert_eq!(
            decode_f32(&t, 100).unwrap_err(),
            Refusal::NonFinite {
                what: "w".into(),
                index: 1
            }
        );
        let t = encode_f32("w", &[1], &[f32::NEG_INFINITY]);
        assert_eq!(decode_f32(&t, 100).unwrap_err().reason(), "non_finite");
    }

    #[test]
    fn misaligned() {
        let mut v = Vec::new();
        assert_eq!(
            extend_f32_finite(&mut v, &[0, 0, 0]),
            Err(FiniteError::Misaligned)
        );
    }
}

//! numpy arrays as data: [`to_ndarray`] decodes what numpy pickles (`_reconstruct` with its
//! `ndarray.__setstate__` state, protocol-5 `_frombuffer`, numpy scalars) and nested lists of
//! numbers into an [`NdArray`] of f64 in C order; any numeric dtype, either byte order, C or
//! Fortran layout.

use super::error::NdArrayError;
use super::value::{Object, Value};

/// A decoded numpy array (any numeric dtype, as f64), row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct NdArray {
    /// Dimensions (empty for a scalar).
    pub shape: Vec<usize>,
    /// Elements in C order.
    pub data: Vec<f64>,
}

const NUMPY_MULTIARRAY: [&str; 2] = ["numpy.core.multiarray", "numpy._core.multiarray"];
const NUMPY_NUMERIC: [&str; 2] = ["numpy.core.numeric", "numpy._core.numeric"];
/// Deepest nesting of lists [`to_ndarray`] reads.
const MAX_DEPTH: usize = 8;

/// Decodes a numpy array (`_reconstruct` + state, protocol-5 `_frombuffer`, a numpy scalar)
/// or a nested list/tuple of numbers.
pub fn to_ndarray(v: &Value) -> Result<NdArray, NdArrayError> {
    to_ndarray_depth(v, 0)
}

fn to_ndarray_depth(v: &Value, depth: usize) -> Result<NdArray, NdArrayError> {
    if depth > MAX_DEPTH {
        return Err(NdArrayError::TooDeep(MAX_DEPTH));
    }
    match v {
        Value::Int(i) => Ok(NdArray { shape: vec![], data: vec![*i as f64] }),
        Value::Float(f) => Ok(NdArray { shape: vec![], data: vec![*f] }),
        Value::Bool(b) => Ok(NdArray { shape: vec![], data: vec![f64::from(u8::from(*b))] }),
        Value::List(_) | Value::Tuple(_) => {
            let items = v.items().unwrap_or_default();
            let mut shape: Option<Vec<usize>> = None;
            let mut data = Vec::new();
            for (i, item) in items.iter().enumerate() {
                let a = to_ndarray_depth(item, depth + 1)
                    .map_err(|e| NdArrayError::Item { index: i, reason: Box::new(e) })?;
                match &shape {
                    None => shape = Some(a.shape.clone()),
                    Some(s) if *s != a.shape => {
                        return Err(NdArrayError::Ragged { index: i, shape: a.shape, first: s.clone() });
                    }
                    Some(_) => {}
                }
                data.extend(a.data);
            }
            let mut full = vec![items.len()];
            full.extend(shape.unwrap_or_default());
            Ok(NdArray { shape: full, data })
        }
        Value::Object(o) => {
            let o = o.borrow();
            let Some((module, name)) = o.callable.global_name() else {
                return Err(NdArrayError::NotArray(v.type_name()));
            };
            match name {
                "_reconstruct" if NUMPY_MULTIARRAY.contains(&module) => reconstructed(&o),
                "_frombuffer" if NUMPY_NUMERIC.contains(&module) => from_buffer(&o.args),
                "scalar" if NUMPY_MULTIARRAY.contains(&module) => {
                    let args = o.args.items().unwrap_or_default();
                    let [dtype, Value::Bytes(b)] = args.as_slice() else {
                        return Err(NdArrayError::ScalarArgs);
                    };
                    let data = decode_elements(&Dtype::parse(dtype)?, b, 1)?;
                    Ok(NdArray { shape: vec![], data })
                }
                _ => Err(NdArrayError::NotArray(v.type_name())),
            }
        }
        other => Err(NdArrayError::NotArray(other.type_name())),
    }
}

fn shape_of(v: &Value) -> Result<Vec<usize>, NdArrayError> {
    let items = match v {
        Value::Int(_) => vec![v.clone()],
        _ => v.items().ok_or_else(|| NdArrayError::ShapeType(v.type_name()))?,
    };
    items
        .iter()
        .map(|d| {
            d.as_int().and_then(|i| usize::try_from(i).ok()).ok_or_else(|| NdArrayError::Dimension(dimension_text(d)))
        })
        .collect()
}

/// A dimension as loaded, for errors: a number as written, anything else by its type (never
/// the whole value, which may be large or deep).
fn dimension_text(d: &Value) -> String {
    match d {
        Value::Int(i) => i.to_string(),
        Value::Float(f) => f.to_string(),
        other => other.type_name(),
    }
}

fn reconstructed(o: &Object) -> Result<NdArray, NdArrayError> {
    let state = o.state.as_ref().ok_or(NdArrayError::NoState)?;
    let items = state.items().ok_or(NdArrayError::StateNotTuple)?;
    // (version, shape, dtype, is_fortran, data) or the older (shape, dtype, is_fortran, data).
    let fields = match items.len() {
        5 => &items[1..],
        4 => &items[..],
        n => return Err(NdArrayError::StateFields(n)),
    };
    let shape = shape_of(&fields[0])?;
    let dtype = Dtype::parse(&fields[1])?;
    let fortran = matches!(fields[2], Value::Bool(true) | Value::Int(1));
    let Value::Bytes(raw) = &fields[3] else {
        return Err(NdArrayError::ObjectData(fields[3].type_name()));
    };
    let count = element_count(&shape)?;
    let data = decode_elements(&dtype, raw, count)?;
    Ok(NdArray { data: if fortran { fortran_to_c(&shape, data) } else { data }, shape })
}

fn from_buffer(args: &Value) -> Result<NdArray, NdArrayError> {
    let items = args.items().unwrap_or_default();
    let [Value::Bytes(raw), dtype, shape, order] = items.as_slice() else {
        return Err(NdArrayError::FromBufferArgs);
    };
    let shape = shape_of(shape)?;
    let dtype = Dtype::parse(dtype)?;
    let count = element_count(&shape)?;
    let data = decode_elements(&dtype, raw, count)?;
    Ok(NdArray { data: if order.as_text() == Some("F") { fortran_to_c(&shape, data) } else { data }, shape })
}

fn element_count(shape: &[usize]) -> Result<usize, NdArrayError> {
    shape.iter().try_fold(1usize, |a, &d| a.checked_mul(d)).ok_or_else(|| NdArrayError::ShapeOverflow(shape.to_vec()))
}

fn fortran_to_c(shape: &[usize], data: Vec<f64>) -> Vec<f64> {
    if shape.len() < 2 {
        return data;
    }
    let n = data.len();
    let mut out = vec![0.0; n];
    // Column-major strides.
    let mut f_strides = vec![1usize; shape.len()];
    for i in 1..shape.len() {
        f_strides[i] = f_strides[i - 1] * shape[i - 1];
    }
    let mut idx = vec![0usize; shape.len()];
    for slot in out.iter_mut() {
        let f: usize = idx.iter().zip(&f_strides).map(|(i, s)| i * s).sum();
        *slot = data[f];
        for d in (0..shape.len()).rev() {
            idx[d] += 1;
            if idx[d] < shape[d] {
                break;
            }
            idx[d] = 0;
        }
    }
    out
}

struct Dtype {
    kind: char,
    size: usize,
    big_endian: bool,
}

impl Dtype {
    fn parse(v: &Value) -> Result<Dtype, NdArrayError> {
        let Value::Object(o) = v else {
            return Err(NdArrayError::DtypeType(v.type_name()));
        };
        let o = o.borrow();
        if o.callable.global_name() != Some(("numpy", "dtype")) {
            return Err(NdArrayError::DtypeCallable(v.type_name()));
        }
        let args = o.args.items().unwrap_or_default();
        let code = args.first().and_then(Value::as_text).ok_or(NdArrayError::DtypeNoCode)?;
        let mut chars = code.chars();
        let kind = chars.next().ok_or(NdArrayError::DtypeEmptyCode)?;
        let size: usize = chars.as_str().parse().map_err(|_| NdArrayError::DtypeNotNumeric(code.to_string()))?;
        let order = o
            .state
            .as_ref()
            .and_then(Value::items)
            .and_then(|s| s.get(1).and_then(|b| b.as_text().map(str::to_string)));
        let big_endian = order.as_deref() == Some(">");
        match (kind, size) {
            ('f', 4 | 8) | ('i' | 'u', 1 | 2 | 4 | 8) | ('b', 1) => Ok(Dtype { kind, size, big_endian }),
            _ => Err(NdArrayError::DtypeUnsupported(code.to_string())),
        }
    }
}

fn decode_elements(dtype: &Dtype, raw: &[u8], count: usize) -> Result<Vec<f64>, NdArrayError> {
    let need = count.checked_mul(dtype.size).ok_or(NdArrayError::TooLarge)?;
    if raw.len() != need {
        return Err(NdArrayError::DataLength { found: raw.len(), expected: need });
    }
    let mut out = Vec::with_capacity(count);
    for chunk in raw.chunks_exact(dtype.size) {
        let mut b = [0u8; 8];
        b[..dtype.size].copy_from_slice(chunk);
        if dtype.big_endian {
            b[..dtype.size].reverse();
        }
        let x = match (dtype.kind, dtype.size) {
            ('f', 8) => f64::from_le_bytes(b),
            ('f', 4) => f64::from(f32::from_le_bytes([b[0], b[1], b[2], b[3]])),
            ('u' | 'b', _) => u64::from_le_bytes(b) as f64,
            (_, n) => {
                // Sign-extend an n-byte integer.
                let shift = 64 - 8 * n as u32;
                ((i64::from_le_bytes(b) << shift) >> shift) as f64
            }
        };
        out.push(x);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use std::cell::RefCell;
    use std::rc::Rc;

    use super::*;

    #[test]
    fn fortran_order_is_transposed() {
        // [[1, 2, 3], [4, 5, 6]] stored column-major is 1 4 2 5 3 6.
        assert_eq!(fortran_to_c(&[2, 3], vec![1.0, 4.0, 2.0, 5.0, 3.0, 6.0]), vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
    }

    fn list(items: Vec<Value>) -> Value {
        Value::List(Rc::new(RefCell::new(items)))
    }

    #[test]
    fn errors_name_the_item_and_the_shapes() {
        let ragged = list(vec![list(vec![Value::Int(1), Value::Int(2)]), list(vec![Value::Float(3.0)])]);
        let e = to_ndarray(&ragged).unwrap_err();
        assert_eq!(e, NdArrayError::Ragged { index: 1, shape: vec![1], first: vec![2] });
        assert_eq!(e.to_string(), "[1] has shape [1], [0] has [2] (ragged)");

        let text = list(vec![Value::Int(1), list(vec![Value::Int(2), Value::Str("x".into())])]);
        let e = to_ndarray(&text).unwrap_err();
        let inner = NdArrayError::Item { index: 1, reason: Box::new(NdArrayError::NotArray("str".into())) };
        assert_eq!(e, NdArrayError::Item { index: 1, reason: Box::new(inner) });
        assert_eq!(e.to_string(), "[1]: [1]: str is not an array");

        let mut deep = Value::Int(0);
        for _ in 0..=MAX_DEPTH + 1 {
            deep = list(vec![deep]);
        }
        assert!(to_ndarray(&deep).unwrap_err().to_string().ends_with("nested more than 8 levels deep"));
        assert_eq!(to_ndarray(&list(vec![Value::Int(4), Value::Bool(true)])).unwrap().data, vec![4.0, 1.0]);
    }
}

//! The calls the machine meets (`REDUCE`, `NEWOBJ`, `OBJ`, `INST`): the byte-string
//! constructors Python 3 emits for bytes at protocol ≤ 2 (`_codecs.encode(s, "latin1")`,
//! `bytearray`, `bytes`) are evaluated; every other call is kept as an [`Object`].

use std::cell::RefCell;
use std::rc::Rc;

use super::error::CallError;
use super::value::{Object, Value};

/// A call kept as data, its state not yet built.
pub(super) fn object(callable: Value, args: Value) -> Value {
    Value::Object(Rc::new(RefCell::new(Object { callable, args, state: None })))
}

/// Evaluates the byte-string constructors; keeps every other call as an [`Object`].
pub(super) fn reduce(callable: Value, args: Value) -> Result<Value, CallError> {
    let name = callable.global_name().map(|(m, n)| (m.to_string(), n.to_string()));
    let items = args.items().unwrap_or_default();
    match name.as_ref().map(|(m, n)| (m.as_str(), n.as_str())) {
        Some(("_codecs", "encode")) => match items.as_slice() {
            [Value::Str(s), enc] if matches!(enc.as_text(), Some("latin1" | "latin-1" | "iso-8859-1")) => {
                latin1_bytes(s).map(|b| Value::Bytes(b.into()))
            }
            [Value::Str(s), enc] if matches!(enc.as_text(), Some("utf8" | "utf-8")) => {
                Ok(Value::Bytes(s.as_bytes().into()))
            }
            _ => Err(CallError::CodecsEncode),
        },
        Some(("builtins" | "__builtin__", "bytearray" | "bytes")) => match items.as_slice() {
            [] => Ok(Value::Bytes(Rc::from(Vec::new()))),
            [Value::Bytes(b)] => Ok(Value::Bytes(b.clone())),
            [Value::Str(s), enc] if matches!(enc.as_text(), Some("latin1" | "latin-1")) => {
                latin1_bytes(s).map(|b| Value::Bytes(b.into()))
            }
            _ => Err(CallError::Bytes),
        },
        _ => Ok(object(callable, args)),
    }
}

/// The bytes of latin-1 text (each character one byte).
fn latin1_bytes(s: &str) -> Result<Vec<u8>, CallError> {
    s.chars().map(|c| u8::try_from(u32::from(c)).map_err(|_| CallError::NotLatin1 { character: c })).collect()
}

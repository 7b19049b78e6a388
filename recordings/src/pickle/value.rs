//! The value model: what a pickle loads into ([`Value`]), calls kept as data ([`Object`]), and
//! the accessors the readers use (items, dict keys, text).

use std::cell::RefCell;
use std::rc::Rc;

/// A pickled value.
#[derive(Debug, Clone)]
pub enum Value {
    /// `None`.
    None,
    /// `True` / `False`.
    Bool(bool),
    /// An integer that fits 64 bits.
    Int(i64),
    /// A longer integer (little-endian two's complement bytes).
    BigInt(Rc<[u8]>),
    /// A float.
    Float(f64),
    /// A text string.
    Str(Rc<str>),
    /// Bytes (also Python 2 `str` and `bytearray`).
    Bytes(Rc<[u8]>),
    /// A tuple.
    Tuple(Rc<[Value]>),
    /// A list.
    List(Rc<RefCell<Vec<Value>>>),
    /// A dict, in insertion order.
    Dict(Rc<RefCell<Vec<(Value, Value)>>>),
    /// A set or frozenset.
    Set(Rc<RefCell<Vec<Value>>>),
    /// A global reference `module.name`, not imported.
    Global(Rc<(String, String)>),
    /// The result of calling something: kept as callable + arguments + state.
    Object(Rc<RefCell<Object>>),
}

/// A call the machine did not evaluate.
#[derive(Debug, Clone)]
pub struct Object {
    /// What was called (usually a [`Value::Global`]).
    pub callable: Value,
    /// The argument tuple.
    pub args: Value,
    /// State given by `BUILD` (`__setstate__`), if any.
    pub state: Option<Value>,
}

impl Value {
    /// Python-ish type name for error messages.
    pub fn type_name(&self) -> String {
        match self {
            Value::None => "None".into(),
            Value::Bool(_) => "bool".into(),
            Value::Int(_) | Value::BigInt(_) => "int".into(),
            Value::Float(_) => "float".into(),
            Value::Str(_) => "str".into(),
            Value::Bytes(_) => "bytes".into(),
            Value::Tuple(_) => "tuple".into(),
            Value::List(_) => "list".into(),
            Value::Dict(_) => "dict".into(),
            Value::Set(_) => "set".into(),
            Value::Global(g) => format!("global {}.{}", g.0, g.1),
            // One level only: a chain of calls must not recurse.
            Value::Object(o) => match &o.borrow().callable {
                Value::Global(g) => format!("{}.{}(...)", g.0, g.1),
                Value::Object(_) => "call result(...)".into(),
                other => format!("{}(...)", other.type_name()),
            },
        }
    }

    /// The items of a list or tuple.
    pub fn items(&self) -> Option<Vec<Value>> {
        match self {
            Value::List(l) => Some(l.borrow().clone()),
            Value::Tuple(t) => Some(t.to_vec()),
            _ => None,
        }
    }

    /// The value under a string key of a dict (text or bytes keys).
    pub fn get(&self, key: &str) -> Option<Value> {
        let Value::Dict(d) = self else { return None };
        d.borrow().iter().find(|(k, _)| k.as_text() == Some(key)).map(|(_, v)| v.clone())
    }

    /// The keys of a dict that are strings.
    pub fn keys(&self) -> Vec<String> {
        let Value::Dict(d) = self else { return Vec::new() };
        d.borrow().iter().filter_map(|(k, _)| k.as_text().map(str::to_string)).collect()
    }

    /// Text of a `str`, or of ASCII/UTF-8 `bytes` (Python 2 strings).
    pub fn as_text(&self) -> Option<&str> {
        match self {
            Value::Str(s) => Some(s),
            Value::Bytes(b) => std::str::from_utf8(b).ok(),
            _ => None,
        }
    }

    /// An `int` (or `bool`) that fits 64 bits.
    pub(super) fn as_int(&self) -> Option<i64> {
        match self {
            Value::Int(i) => Some(*i),
            Value::Bool(b) => Some(i64::from(*b)),
            _ => None,
        }
    }

    /// `(module, name)` of a [`Value::Global`].
    pub(super) fn global_name(&self) -> Option<(&str, &str)> {
        match self {
            Value::Global(g) => Some((g.0.as_str(), g.1.as_str())),
            _ => None,
        }
    }
}

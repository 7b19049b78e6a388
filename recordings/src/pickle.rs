//! A small Python pickle machine for data files, and the encoder DAPG export uses.
//!
//! [`load`] runs the opcodes of protocols 0–5 that data pickles use. It imports nothing and
//! calls nothing: a `GLOBAL` becomes [`Value::Global`], and `REDUCE` / `NEWOBJ` / `BUILD` keep
//! the callable with its arguments and state as a [`Value::Object`], so numpy arrays survive as
//! data ([`to_ndarray`] decodes them). The only calls evaluated are the byte-string
//! constructors `_codecs.encode(s, "latin1")` and `bytearray`/`bytes`, which Python 3 emits for
//! bytes at protocol ≤ 2. Persistent ids, extension codes and out-of-band buffers are refused.
//! Every length is checked against the input before anything is allocated.
//!
//! [`Encoder`] writes protocol-2 opcodes, and numpy float64 arrays exactly the way numpy
//! pickles them at protocol 2 (`numpy.core.multiarray._reconstruct` + `ndarray.__setstate__`),
//! naming `numpy.core` so numpy 1.x loads the file too (numpy 2 still resolves it).

use std::cell::RefCell;
use std::collections::HashMap;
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
            Value::Object(o) => match &o.borrow().callable {
                Value::Global(g) => format!("{}.{}(...)", g.0, g.1),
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

    fn as_int(&self) -> Option<i64> {
        match self {
            Value::Int(i) => Some(*i),
            Value::Bool(b) => Some(i64::from(*b)),
            _ => None,
        }
    }

    fn global_name(&self) -> Option<(&str, &str)> {
        match self {
            Value::Global(g) => Some((g.0.as_str(), g.1.as_str())),
            _ => None,
        }
    }
}

/// Why a pickle could not be loaded.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PickleError {
    /// Byte offset of the failing opcode.
    pub offset: usize,
    /// What went wrong.
    pub reason: String,
}

struct Machine<'a> {
    data: &'a [u8],
    pos: usize,
    op_start: usize,
    stack: Vec<Value>,
    marks: Vec<usize>,
    memo: HashMap<u32, Value>,
}

/// Loads a pickle.
pub fn load(data: &[u8]) -> Result<Value, PickleError> {
    let mut m = Machine { data, pos: 0, op_start: 0, stack: Vec::new(), marks: Vec::new(), memo: HashMap::new() };
    m.run()
}

impl<'a> Machine<'a> {
    fn err<T>(&self, reason: impl Into<String>) -> Result<T, PickleError> {
        Err(PickleError { offset: self.op_start, reason: reason.into() })
    }

    fn take(&mut self, n: usize) -> Result<&'a [u8], PickleError> {
        if n > self.data.len() - self.pos {
            return self.err(format!("needs {n} more bytes, {} left (truncated?)", self.data.len() - self.pos));
        }
        let s = &self.data[self.pos..self.pos + n];
        self.pos += n;
        Ok(s)
    }

    fn u8(&mut self) -> Result<u8, PickleError> {
        Ok(self.take(1)?[0])
    }

    fn le<const N: usize>(&mut self) -> Result<[u8; N], PickleError> {
        let mut b = [0u8; N];
        b.copy_from_slice(self.take(N)?);
        Ok(b)
    }

    fn len32(&mut self) -> Result<usize, PickleError> {
        let n = i32::from_le_bytes(self.le()?);
        match usize::try_from(n) {
            Ok(n) => Ok(n),
            Err(_) => self.err(format!("negative length {n}")),
        }
    }

    fn len64(&mut self) -> Result<usize, PickleError> {
        let n = u64::from_le_bytes(self.le()?);
        match usize::try_from(n) {
            Ok(n) => Ok(n),
            Err(_) => self.err(format!("length {n} too large")),
        }
    }

    fn line(&mut self) -> Result<&'a str, PickleError> {
        let rest = &self.data[self.pos..];
        let Some(end) = rest.iter().position(|&b| b == b'\n') else {
            return self.err("text argument has no end of line (truncated?)");
        };
        self.pos += end + 1;
        match std::str::from_utf8(&rest[..end]) {
            Ok(s) => Ok(s),
            Err(_) => self.err("text argument is not UTF-8"),
        }
    }

    fn pop(&mut self) -> Result<Value, PickleError> {
        if self.marks.last().is_some_and(|&m| m >= self.stack.len()) {
            return self.err("stack underflow (MARK reached)");
        }
        match self.stack.pop() {
            Some(v) => Ok(v),
            None => self.err("stack underflow"),
        }
    }

    fn top(&mut self) -> Result<&mut Value, PickleError> {
        if self.stack.is_empty() || self.marks.last().is_some_and(|&m| m >= self.stack.len()) {
            return self.err("stack underflow");
        }
        let last = self.stack.len() - 1;
        Ok(&mut self.stack[last])
    }

    fn pop_mark(&mut self) -> Result<Vec<Value>, PickleError> {
        let Some(m) = self.marks.pop() else {
            return self.err("no MARK on the stack");
        };
        Ok(self.stack.split_off(m))
    }

    fn memo_get(&self, i: u32) -> Result<Value, PickleError> {
        match self.memo.get(&i) {
            Some(v) => Ok(v.clone()),
            None => self.err(format!("memo index {i} was never stored")),
        }
    }

    fn memo_put(&mut self, i: u32) -> Result<(), PickleError> {
        let v = self.top()?.clone();
        self.memo.insert(i, v);
        Ok(())
    }

    fn push_str(&mut self, bytes: &[u8]) -> Result<(), PickleError> {
        match std::str::from_utf8(bytes) {
            Ok(s) => {
                self.stack.push(Value::Str(s.into()));
                Ok(())
            }
            Err(e) => self.err(format!("string is not UTF-8: {e}")),
        }
    }

    fn run(&mut self) -> Result<Value, PickleError> {
        loop {
            self.op_start = self.pos;
            if self.pos >= self.data.len() {
                return self.err("ended without STOP (truncated?)");
            }
            let op = self.u8()?;
            match op {
                0x80 => {
                    let p = self.u8()?;
                    if p > 5 {
                        return self.err(format!("protocol {p} is newer than 5"));
                    }
                }
                0x95 => {
                    self.take(8)?;
                }
                b'.' => {
                    let v = self.pop()?;
                    return Ok(v);
                }
                b'(' => self.marks.push(self.stack.len()),
                b'0' => {
                    if self.marks.last() == Some(&self.stack.len()) {
                        self.marks.pop();
                    } else {
                        self.pop()?;
                    }
                }
                b'1' => {
                    self.pop_mark()?;
                }
                b'2' => {
                    let v = self.top()?.clone();
                    self.stack.push(v);
                }
                b'N' => self.stack.push(Value::None),
                0x88 => self.stack.push(Value::Bool(true)),
                0x89 => self.stack.push(Value::Bool(false)),
                b'I' => {
                    let l = self.line()?;
                    let v = match l {
                        "01" => Value::Bool(true),
                        "00" => Value::Bool(false),
                        _ => match l.parse() {
                            Ok(i) => Value::Int(i),
                            Err(_) => return self.err(format!("INT argument `{l}` is not an integer")),
                        },
                    };
                    self.stack.push(v);
                }
                b'J' => {
                    let v = i32::from_le_bytes(self.le()?);
                    self.stack.push(Value::Int(i64::from(v)));
                }
                b'K' => {
                    let v = self.u8()?;
                    self.stack.push(Value::Int(i64::from(v)));
                }
                b'M' => {
                    let v = u16::from_le_bytes(self.le()?);
                    self.stack.push(Value::Int(i64::from(v)));
                }
                b'L' => {
                    let l = self.line()?;
                    match l.trim_end_matches('L').parse() {
                        Ok(i) => self.stack.push(Value::Int(i)),
                        Err(_) => return self.err(format!("LONG argument `{l}` does not fit 64 bits")),
                    }
                }
                0x8a | 0x8b => {
                    let n = if op == 0x8a { usize::from(self.u8()?) } else { self.len32()? };
                    let b = self.take(n)?;
                    self.stack.push(long_from_bytes(b));
                }
                b'F' => {
                    let l = self.line()?;
                    match l.parse() {
                        Ok(f) => self.stack.push(Value::Float(f)),
                        Err(_) => return self.err(format!("FLOAT argument `{l}` is not a number")),
                    }
                }
                b'G' => {
                    let v = f64::from_be_bytes(self.le()?);
                    self.stack.push(Value::Float(v));
                }
                b'S' => {
                    let l = self.line()?;
                    match unquote_py_string(l) {
                        Some(b) => self.stack.push(Value::Bytes(b.into())),
                        None => return self.err("STRING argument is not a quoted string"),
                    }
                }
                b'V' => {
                    let l = self.line()?;
                    match raw_unicode_unescape(l) {
                        Some(s) => self.stack.push(Value::Str(s.into())),
                        None => return self.err("UNICODE argument has a bad escape"),
                    }
                }
                b'T' | b'U' | b'B' | b'C' | 0x8e | 0x96 => {
                    let n = match op {
                        b'T' | b'B' => self.len32()?,
                        b'U' | b'C' => usize::from(self.u8()?),
                        _ => self.len64()?,
                    };
                    let b = self.take(n)?;
                    self.stack.push(Value::Bytes(b.into()));
                }
                b'X' | 0x8c | 0x8d => {
                    let n = match op {
                        b'X' => self.len32()?,
                        0x8c => usize::from(self.u8()?),
                        _ => self.len64()?,
                    };
                    let b = self.take(n)?;
                    self.push_str(b)?;
                }
                b')' => self.stack.push(Value::Tuple(Rc::from(Vec::new()))),
                0x85..=0x87 => {
                    let n = usize::from(op - 0x84);
                    if self.stack.len() < n || self.marks.last().is_some_and(|&m| m > self.stack.len() - n) {
                        return self.err("stack underflow");
                    }
                    let items = self.stack.split_off(self.stack.len() - n);
                    self.stack.push(Value::Tuple(items.into()));
                }
                b't' => {
                    let items = self.pop_mark()?;
                    self.stack.push(Value::Tuple(items.into()));
                }
                b']' => self.stack.push(Value::List(Rc::new(RefCell::new(Vec::new())))),
                b'l' => {
                    let items = self.pop_mark()?;
                    self.stack.push(Value::List(Rc::new(RefCell::new(items))));
                }
                b'}' => self.stack.push(Value::Dict(Rc::new(RefCell::new(Vec::new())))),
                b'd' => {
                    let items = self.pop_mark()?;
                    let pairs = self.pairs(items)?;
                    self.stack.push(Value::Dict(Rc::new(RefCell::new(pairs))));
                }
                0x8f => self.stack.push(Value::Set(Rc::new(RefCell::new(Vec::new())))),
                0x90 => {
                    let items = self.pop_mark()?;
                    match self.top()? {
                        Value::Set(s) => s.borrow_mut().extend(items),
                        other => {
                            let t = other.type_name();
                            return self.err(format!("ADDITEMS on a {t}"));
                        }
                    }
                }
                0x91 => {
                    let items = self.pop_mark()?;
                    self.stack.push(Value::Set(Rc::new(RefCell::new(items))));
                }
                b'a' | b'e' => {
                    let items = if op == b'a' { vec![self.pop()?] } else { self.pop_mark()? };
                    match self.top()? {
                        Value::List(l) => l.borrow_mut().extend(items),
                        other => {
                            let t = other.type_name();
                            return self.err(format!("APPEND to a {t}"));
                        }
                    }
                }
                b's' | b'u' => {
                    let pairs = if op == b's' {
                        let v = self.pop()?;
                        let k = self.pop()?;
                        vec![(k, v)]
                    } else {
                        let items = self.pop_mark()?;
                        self.pairs(items)?
                    };
                    match self.top()? {
                        Value::Dict(d) => {
                            let mut d = d.borrow_mut();
                            for (k, v) in pairs {
                                set_item(&mut d, k, v);
                            }
                        }
                        other => {
                            let t = other.type_name();
                            return self.err(format!("SETITEM on a {t}"));
                        }
                    }
                }
                b'c' => {
                    let module = self.line()?.to_string();
                    let name = self.line()?.to_string();
                    self.stack.push(Value::Global(Rc::new((module, name))));
                }
                0x93 => {
                    let name = self.pop()?;
                    let module = self.pop()?;
                    match (module.as_text(), name.as_text()) {
                        (Some(m), Some(n)) => self.stack.push(Value::Global(Rc::new((m.to_string(), n.to_string())))),
                        _ => return self.err("STACK_GLOBAL needs two strings"),
                    }
                }
                b'R' => {
                    let args = self.pop()?;
                    let callable = self.pop()?;
                    let v = reduce(callable, args).or_else(|e| self.err(e))?;
                    self.stack.push(v);
                }
                0x81 => {
                    let args = self.pop()?;
                    let cls = self.pop()?;
                    self.stack.push(object(cls, args));
                }
                0x92 => {
                    let _kwargs = self.pop()?;
                    let args = self.pop()?;
                    let cls = self.pop()?;
                    self.stack.push(object(cls, args));
                }
                b'o' => {
                    let mut items = self.pop_mark()?;
                    if items.is_empty() {
                        return self.err("OBJ without a class");
                    }
                    let cls = items.remove(0);
                    self.stack.push(object(cls, Value::Tuple(items.into())));
                }
                b'i' => {
                    let module = self.line()?.to_string();
                    let name = self.line()?.to_string();
                    let items = self.pop_mark()?;
                    self.stack.push(object(Value::Global(Rc::new((module, name))), Value::Tuple(items.into())));
                }
                b'b' => {
                    let state = self.pop()?;
                    match self.top()? {
                        Value::Object(o) => o.borrow_mut().state = Some(state),
                        other => {
                            let t = other.type_name();
                            return self.err(format!("BUILD on a {t}"));
                        }
                    }
                }
                b'p' => {
                    let l = self.line()?;
                    match l.parse() {
                        Ok(i) => self.memo_put(i)?,
                        Err(_) => return self.err(format!("PUT index `{l}` is not a number")),
                    }
                }
                b'q' => {
                    let i = u32::from(self.u8()?);
                    self.memo_put(i)?;
                }
                b'r' => {
                    let i = u32::from_le_bytes(self.le()?);
                    self.memo_put(i)?;
                }
                0x94 => {
                    let i = u32::try_from(self.memo.len()).unwrap_or(u32::MAX);
                    self.memo_put(i)?;
                }
                b'g' => {
                    let l = self.line()?;
                    let v = match l.parse() {
                        Ok(i) => self.memo_get(i)?,
                        Err(_) => return self.err(format!("GET index `{l}` is not a number")),
                    };
                    self.stack.push(v);
                }
                b'h' => {
                    let i = u32::from(self.u8()?);
                    let v = self.memo_get(i)?;
                    self.stack.push(v);
                }
                b'j' => {
                    let i = u32::from_le_bytes(self.le()?);
                    let v = self.memo_get(i)?;
                    self.stack.push(v);
                }
                b'P' | b'Q' => return self.err("persistent ids are not supported"),
                0x82..=0x84 => return self.err("extension registry codes are not supported"),
                0x97 | 0x98 => return self.err("out-of-band buffers are not supported"),
                other => return self.err(format!("unknown opcode 0x{other:02x}")),
            }
        }
    }

    fn pairs(&self, items: Vec<Value>) -> Result<Vec<(Value, Value)>, PickleError> {
        if !items.len().is_multiple_of(2) {
            return self.err("odd number of items for a dict");
        }
        let mut it = items.into_iter();
        let mut out = Vec::new();
        while let (Some(k), Some(v)) = (it.next(), it.next()) {
            out.push((k, v));
        }
        Ok(out)
    }
}

fn set_item(d: &mut Vec<(Value, Value)>, k: Value, v: Value) {
    if let Some(key) = k.as_text()
        && let Some(slot) = d.iter_mut().find(|(x, _)| x.as_text() == Some(key))
    {
        slot.1 = v;
        return;
    }
    d.push((k, v));
}

fn object(callable: Value, args: Value) -> Value {
    Value::Object(Rc::new(RefCell::new(Object { callable, args, state: None })))
}

/// Evaluates the byte-string constructors; keeps every other call as an [`Object`].
fn reduce(callable: Value, args: Value) -> Result<Value, String> {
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
            _ => Err("_codecs.encode with arguments other than (str, 'latin1')".into()),
        },
        Some(("builtins" | "__builtin__", "bytearray" | "bytes")) => match items.as_slice() {
            [] => Ok(Value::Bytes(Rc::from(Vec::new()))),
            [Value::Bytes(b)] => Ok(Value::Bytes(b.clone())),
            [Value::Str(s), enc] if matches!(enc.as_text(), Some("latin1" | "latin-1")) => {
                latin1_bytes(s).map(|b| Value::Bytes(b.into()))
            }
            _ => Err("bytearray/bytes with unsupported arguments".into()),
        },
        _ => Ok(object(callable, args)),
    }
}

fn latin1_bytes(s: &str) -> Result<Vec<u8>, String> {
    s.chars()
        .map(|c| u8::try_from(u32::from(c)).map_err(|_| format!("character U+{:04X} is not latin-1", u32::from(c))))
        .collect()
}

fn long_from_bytes(b: &[u8]) -> Value {
    if b.is_empty() {
        return Value::Int(0);
    }
    if b.len() <= 8 {
        let fill = if b[b.len() - 1] & 0x80 != 0 { 0xff } else { 0 };
        let mut buf = [fill; 8];
        buf[..b.len()].copy_from_slice(b);
        Value::Int(i64::from_le_bytes(buf))
    } else {
        Value::BigInt(b.into())
    }
}

/// Protocol-0 `STRING` argument: a Python repr in single or double quotes.
fn unquote_py_string(l: &str) -> Option<Vec<u8>> {
    let b = l.as_bytes();
    if b.len() < 2 || b[0] != b[b.len() - 1] || !matches!(b[0], b'\'' | b'"') {
        return None;
    }
    let inner = &b[1..b.len() - 1];
    let mut out = Vec::with_capacity(inner.len());
    let mut i = 0;
    while i < inner.len() {
        let c = inner[i];
        i += 1;
        if c != b'\\' {
            out.push(c);
            continue;
        }
        let e = *inner.get(i)?;
        i += 1;
        match e {
            b'n' => out.push(b'\n'),
            b't' => out.push(b'\t'),
            b'r' => out.push(b'\r'),
            b'0' => out.push(0),
            b'\\' | b'\'' | b'"' => out.push(e),
            b'x' => {
                let h = std::str::from_utf8(inner.get(i..i + 2)?).ok()?;
                out.push(u8::from_str_radix(h, 16).ok()?);
                i += 2;
            }
            _ => return None,
        }
    }
    Some(out)
}

/// Protocol-0 `UNICODE` argument (raw-unicode-escape).
fn raw_unicode_unescape(l: &str) -> Option<String> {
    let mut out = String::with_capacity(l.len());
    let mut chars = l.chars().peekable();
    while let Some(c) = chars.next() {
        if c == '\\' && matches!(chars.peek(), Some('u' | 'U')) {
            let n = if chars.next() == Some('u') { 4 } else { 8 };
            let hex: String = chars.by_ref().take(n).collect();
            out.push(char::from_u32(u32::from_str_radix(&hex, 16).ok()?)?);
        } else {
            out.push(c);
        }
    }
    Some(out)
}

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

/// Decodes a numpy array (`_reconstruct` + state, protocol-5 `_frombuffer`, a numpy scalar)
/// or a nested list/tuple of numbers.
pub fn to_ndarray(v: &Value) -> Result<NdArray, String> {
    to_ndarray_depth(v, 0)
}

fn to_ndarray_depth(v: &Value, depth: usize) -> Result<NdArray, String> {
    if depth > 8 {
        return Err("nested more than 8 levels deep".into());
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
                let a = to_ndarray_depth(item, depth + 1).map_err(|e| format!("[{i}]: {e}"))?;
                match &shape {
                    None => shape = Some(a.shape.clone()),
                    Some(s) if *s != a.shape => {
                        return Err(format!("[{i}] has shape {:?}, [0] has {s:?} (ragged)", a.shape));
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
                return Err(format!("{} is not an array", v.type_name()));
            };
            match name {
                "_reconstruct" if NUMPY_MULTIARRAY.contains(&module) => reconstructed(&o),
                "_frombuffer" if NUMPY_NUMERIC.contains(&module) => from_buffer(&o.args),
                "scalar" if NUMPY_MULTIARRAY.contains(&module) => {
                    let args = o.args.items().unwrap_or_default();
                    let [dtype, Value::Bytes(b)] = args.as_slice() else {
                        return Err("numpy scalar without (dtype, bytes)".into());
                    };
                    let data = decode_elements(&Dtype::parse(dtype)?, b, 1)?;
                    Ok(NdArray { shape: vec![], data })
                }
                _ => Err(format!("{} is not an array", v.type_name())),
            }
        }
        other => Err(format!("{} is not an array", other.type_name())),
    }
}

fn shape_of(v: &Value) -> Result<Vec<usize>, String> {
    let items = match v {
        Value::Int(_) => vec![v.clone()],
        _ => v.items().ok_or_else(|| format!("shape is a {}, not a tuple", v.type_name()))?,
    };
    items
        .iter()
        .map(|d| d.as_int().and_then(|i| usize::try_from(i).ok()).ok_or_else(|| format!("bad dimension {d:?}")))
        .collect()
}

fn reconstructed(o: &Object) -> Result<NdArray, String> {
    let state = o.state.as_ref().ok_or("ndarray without state (BUILD missing)")?;
    let items = state.items().ok_or("ndarray state is not a tuple")?;
    // (version, shape, dtype, is_fortran, data) or the older (shape, dtype, is_fortran, data).
    let fields = match items.len() {
        5 => &items[1..],
        4 => &items[..],
        n => return Err(format!("ndarray state has {n} fields, expected 4 or 5")),
    };
    let shape = shape_of(&fields[0])?;
    let dtype = Dtype::parse(&fields[1])?;
    let fortran = matches!(fields[2], Value::Bool(true) | Value::Int(1));
    let Value::Bytes(raw) = &fields[3] else {
        return Err(format!("ndarray data is a {} (object arrays are not supported)", fields[3].type_name()));
    };
    let count = element_count(&shape)?;
    let data = decode_elements(&dtype, raw, count)?;
    Ok(NdArray { data: if fortran { fortran_to_c(&shape, data) } else { data }, shape })
}

fn from_buffer(args: &Value) -> Result<NdArray, String> {
    let items = args.items().unwrap_or_default();
    let [Value::Bytes(raw), dtype, shape, order] = items.as_slice() else {
        return Err("_frombuffer without (buffer, dtype, shape, order)".into());
    };
    let shape = shape_of(shape)?;
    let dtype = Dtype::parse(dtype)?;
    let count = element_count(&shape)?;
    let data = decode_elements(&dtype, raw, count)?;
    Ok(NdArray { data: if order.as_text() == Some("F") { fortran_to_c(&shape, data) } else { data }, shape })
}

fn element_count(shape: &[usize]) -> Result<usize, String> {
    shape.iter().try_fold(1usize, |a, &d| a.checked_mul(d)).ok_or_else(|| format!("shape {shape:?} overflows"))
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
    fn parse(v: &Value) -> Result<Dtype, String> {
        let Value::Object(o) = v else {
            return Err(format!("dtype is a {}", v.type_name()));
        };
        let o = o.borrow();
        if o.callable.global_name() != Some(("numpy", "dtype")) {
            return Err(format!("dtype is {}", v.type_name()));
        }
        let args = o.args.items().unwrap_or_default();
        let code = args.first().and_then(Value::as_text).ok_or("dtype without a type code")?;
        let mut chars = code.chars();
        let kind = chars.next().ok_or("empty dtype code")?;
        let size: usize = chars.as_str().parse().map_err(|_| format!("dtype `{code}` is not numeric"))?;
        let order = o
            .state
            .as_ref()
            .and_then(Value::items)
            .and_then(|s| s.get(1).and_then(|b| b.as_text().map(str::to_string)));
        let big_endian = order.as_deref() == Some(">");
        match (kind, size) {
            ('f', 4 | 8) | ('i' | 'u', 1 | 2 | 4 | 8) | ('b', 1) => Ok(Dtype { kind, size, big_endian }),
            _ => Err(format!("dtype `{code}` is not a supported number type")),
        }
    }
}

fn decode_elements(dtype: &Dtype, raw: &[u8], count: usize) -> Result<Vec<f64>, String> {
    let need = count.checked_mul(dtype.size).ok_or("array too large")?;
    if raw.len() != need {
        return Err(format!("array data is {} bytes, shape and dtype need {need}", raw.len()));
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

/// Writes protocol-2 pickle opcodes.
#[derive(Debug, Default)]
pub struct Encoder {
    out: Vec<u8>,
    next_memo: u32,
    globals: HashMap<(&'static str, &'static str), u32>,
    dtype_f8: Option<u32>,
}

impl Encoder {
    /// Starts a protocol-2 pickle.
    pub fn new() -> Self {
        let mut e = Encoder::default();
        e.out.extend_from_slice(&[0x80, 2]);
        e
    }

    /// Ends the pickle (`STOP`) and returns its bytes.
    pub fn finish(mut self) -> Vec<u8> {
        self.out.push(b'.');
        self.out
    }

    fn put(&mut self) -> u32 {
        let i = self.next_memo;
        self.next_memo += 1;
        match u8::try_from(i) {
            Ok(b) => self.out.extend_from_slice(&[b'q', b]),
            Err(_) => {
                self.out.push(b'r');
                self.out.extend_from_slice(&i.to_le_bytes());
            }
        }
        i
    }

    fn get(&mut self, i: u32) {
        match u8::try_from(i) {
            Ok(b) => self.out.extend_from_slice(&[b'h', b]),
            Err(_) => {
                self.out.push(b'j');
                self.out.extend_from_slice(&i.to_le_bytes());
            }
        }
    }

    /// `MARK`.
    pub fn mark(&mut self) {
        self.out.push(b'(');
    }

    /// `EMPTY_LIST`.
    pub fn empty_list(&mut self) {
        self.out.push(b']');
    }

    /// `APPENDS` (items since the last mark).
    pub fn appends(&mut self) {
        self.out.push(b'e');
    }

    /// `EMPTY_DICT`.
    pub fn empty_dict(&mut self) {
        self.out.push(b'}');
    }

    /// `SETITEMS` (key/value pairs since the last mark).
    pub fn set_items(&mut self) {
        self.out.push(b'u');
    }

    /// `TUPLE` (items since the last mark).
    pub fn tuple(&mut self) {
        self.out.push(b't');
    }

    /// `REDUCE`.
    pub fn reduce(&mut self) {
        self.out.push(b'R');
    }

    /// `BUILD`.
    pub fn build(&mut self) {
        self.out.push(b'b');
    }

    /// `NONE`.
    pub fn none(&mut self) {
        self.out.push(b'N');
    }

    /// `NEWTRUE` / `NEWFALSE`.
    pub fn bool(&mut self, b: bool) {
        self.out.push(if b { 0x88 } else { 0x89 });
    }

    /// The shortest integer opcode.
    pub fn int(&mut self, i: i64) {
        if let Ok(b) = u8::try_from(i) {
            self.out.extend_from_slice(&[b'K', b]);
        } else if let Ok(w) = u16::try_from(i) {
            self.out.push(b'M');
            self.out.extend_from_slice(&w.to_le_bytes());
        } else if let Ok(d) = i32::try_from(i) {
            self.out.push(b'J');
            self.out.extend_from_slice(&d.to_le_bytes());
        } else {
            self.out.extend_from_slice(&[0x8a, 8]);
            self.out.extend_from_slice(&i.to_le_bytes());
        }
    }

    /// `BINFLOAT`.
    pub fn float(&mut self, f: f64) {
        self.out.push(b'G');
        self.out.extend_from_slice(&f.to_be_bytes());
    }

    /// `BINUNICODE`.
    pub fn str(&mut self, s: &str) {
        self.out.push(b'X');
        self.out.extend_from_slice(&(s.len() as u32).to_le_bytes());
        self.out.extend_from_slice(s.as_bytes());
    }

    /// `GLOBAL module name`, memoised.
    pub fn global(&mut self, module: &'static str, name: &'static str) {
        if let Some(&i) = self.globals.get(&(module, name)) {
            self.get(i);
            return;
        }
        self.out.push(b'c');
        self.out.extend_from_slice(module.as_bytes());
        self.out.push(b'\n');
        self.out.extend_from_slice(name.as_bytes());
        self.out.push(b'\n');
        let i = self.put();
        self.globals.insert((module, name), i);
    }

    /// Bytes the protocol-2 way Python 3 writes them: `_codecs.encode(latin1 text, 'latin1')`.
    pub fn bytes(&mut self, b: &[u8]) {
        self.global("_codecs", "encode");
        let text: String = b.iter().map(|&c| char::from(c)).collect();
        self.str(&text);
        self.str("latin1");
        self.out.push(0x86); // TUPLE2
        self.reduce();
    }

    /// A C-ordered float64 numpy array of `shape` (`data.len()` must be its element count).
    pub fn ndarray_f8(&mut self, shape: &[usize], data: &[f64]) {
        self.global("numpy.core.multiarray", "_reconstruct");
        self.global("numpy", "ndarray");
        self.int(0);
        self.out.push(0x85); // TUPLE1
        self.bytes(b"b");
        self.out.push(0x87); // TUPLE3
        self.reduce();
        self.mark();
        self.int(1);
        self.mark();
        for &d in shape {
            self.int(d as i64);
        }
        self.tuple();
        match self.dtype_f8 {
            Some(i) => self.get(i),
            None => {
                self.global("numpy", "dtype");
                self.str("f8");
                self.bool(false);
                self.bool(true);
                self.out.push(0x87); // TUPLE3
                self.reduce();
                self.mark();
                self.int(3);
                self.str("<");
                self.none();
                self.none();
                self.none();
                self.int(-1);
                self.int(-1);
                self.int(0);
                self.tuple();
                self.build();
                self.dtype_f8 = Some(self.put());
            }
        }
        self.bool(false);
        let raw: Vec<u8> = data.iter().flat_map(|x| x.to_le_bytes()).collect();
        self.bytes(&raw);
        self.tuple();
        self.build();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn encoder_output_loads_back() {
        let mut e = Encoder::new();
        e.empty_dict();
        e.mark();
        e.str("a");
        e.ndarray_f8(&[2, 3], &[0.0, 1.0, 2.0, 3.0, 4.0, -5.5]);
        e.str("b");
        e.ndarray_f8(&[2], &[7.0, 1e300]);
        e.str("n");
        e.int(-70000);
        e.set_items();
        let v = load(&e.finish()).unwrap();
        let a = to_ndarray(&v.get("a").unwrap()).unwrap();
        assert_eq!(a, NdArray { shape: vec![2, 3], data: vec![0.0, 1.0, 2.0, 3.0, 4.0, -5.5] });
        assert_eq!(to_ndarray(&v.get("b").unwrap()).unwrap().data, vec![7.0, 1e300]);
        assert!(matches!(v.get("n"), Some(Value::Int(-70000))));
    }

    #[test]
    fn fortran_order_is_transposed() {
        // [[1, 2, 3], [4, 5, 6]] stored column-major is 1 4 2 5 3 6.
        assert_eq!(fortran_to_c(&[2, 3], vec![1.0, 4.0, 2.0, 5.0, 3.0, 6.0]), vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
    }

    #[test]
    fn refuses_bad_input_with_offsets() {
        assert!(load(b"").unwrap_err().reason.contains("STOP"));
        let e = load(b"\x80\x02X\xff\x00\x00\x00ab").unwrap_err();
        assert_eq!(e.offset, 2);
        assert!(e.reason.contains("truncated"), "{}", e.reason);
        assert!(load(b"\x80\x02h\x05.").unwrap_err().reason.contains("memo index 5"));
        assert!(load(b"\x80\x02a.").unwrap_err().reason.contains("underflow"));
        assert!(load(b"\x80\x02\xff.").unwrap_err().reason.contains("unknown opcode 0xff"));
        assert!(load(b"(.").unwrap_err().reason.contains("MARK"));
    }
}

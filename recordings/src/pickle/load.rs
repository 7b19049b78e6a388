//! What each opcode does: [`load`] runs the opcodes of protocols 0–5 that data pickles use
//! on a [`Machine`], from `PROTO` to `STOP`, within [`LoadLimits`]. Calls are handed to
//! [`calls::reduce`]; protocol-0 text arguments are decoded by [`protocol0`](super::protocol0).

use std::cell::RefCell;
use std::rc::Rc;

use super::calls::{self, object};
use super::error::{LoadProblem, PickleError};
use super::limits::LoadLimits;
use super::machine::Machine;
use super::protocol0::{raw_unicode_unescape, unquote_py_string};
use super::value::Value;

/// Loads a pickle within the limits for its size ([`LoadLimits::for_input`]).
pub fn load(data: &[u8]) -> Result<Value, PickleError> {
    load_with(data, LoadLimits::for_input(data.len()))
}

/// Loads a pickle within `limits`.
pub fn load_with(data: &[u8], limits: LoadLimits) -> Result<Value, PickleError> {
    Machine::new(data, limits).run()
}

impl Machine<'_> {
    /// Runs opcodes until `STOP`; returns what it pops.
    fn run(&mut self) -> Result<Value, PickleError> {
        loop {
            if !self.next_op() {
                return self.err(LoadProblem::NoStop);
            }
            let op = self.u8()?;
            match op {
                0x80 => {
                    let p = self.u8()?;
                    if p > 5 {
                        return self.err(LoadProblem::Protocol(p));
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
                    self.push_copy(v)?;
                }
                b'N' => self.push_new(Value::None)?,
                0x88 => self.push_new(Value::Bool(true))?,
                0x89 => self.push_new(Value::Bool(false))?,
                b'I' => {
                    let l = self.line()?;
                    let v = match l {
                        "01" => Value::Bool(true),
                        "00" => Value::Bool(false),
                        _ => match l.parse() {
                            Ok(i) => Value::Int(i),
                            Err(_) => return self.err(LoadProblem::Int(l.to_string())),
                        },
                    };
                    self.push_new(v)?;
                }
                b'J' => {
                    let v = i32::from_le_bytes(self.le()?);
                    self.push_new(Value::Int(i64::from(v)))?;
                }
                b'K' => {
                    let v = self.u8()?;
                    self.push_new(Value::Int(i64::from(v)))?;
                }
                b'M' => {
                    let v = u16::from_le_bytes(self.le()?);
                    self.push_new(Value::Int(i64::from(v)))?;
                }
                b'L' => {
                    let l = self.line()?;
                    match l.trim_end_matches('L').parse() {
                        Ok(i) => self.push_new(Value::Int(i))?,
                        Err(_) => return self.err(LoadProblem::Long(l.to_string())),
                    }
                }
                0x8a | 0x8b => {
                    let n = if op == 0x8a { usize::from(self.u8()?) } else { self.len32()? };
                    let b = self.take(n)?;
                    self.push_new(long_from_bytes(b))?;
                }
                b'F' => {
                    let l = self.line()?;
                    match l.parse() {
                        Ok(f) => self.push_new(Value::Float(f))?,
                        Err(_) => return self.err(LoadProblem::Float(l.to_string())),
                    }
                }
                b'G' => {
                    let v = f64::from_be_bytes(self.le()?);
                    self.push_new(Value::Float(v))?;
                }
                b'S' => {
                    let l = self.line()?;
                    match unquote_py_string(l) {
                        Some(b) => self.push_new(Value::Bytes(b.into()))?,
                        None => return self.err(LoadProblem::QuotedString),
                    }
                }
                b'V' => {
                    let l = self.line()?;
                    match raw_unicode_unescape(l) {
                        Some(s) => self.push_new(Value::Str(s.into()))?,
                        None => return self.err(LoadProblem::UnicodeEscape),
                    }
                }
                b'T' | b'U' | b'B' | b'C' | 0x8e | 0x96 => {
                    let n = match op {
                        b'T' | b'B' => self.len32()?,
                        b'U' | b'C' => usize::from(self.u8()?),
                        _ => self.len64()?,
                    };
                    let b = self.take(n)?;
                    self.push_new(Value::Bytes(b.into()))?;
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
                b')' => self.push_new(Value::Tuple(Rc::from(Vec::new())))?,
                0x85..=0x87 => {
                    let n = usize::from(op - 0x84);
                    if self.stack.len() < n || self.marks.last().is_some_and(|&m| m > self.stack.len() - n) {
                        return self.err(LoadProblem::Underflow);
                    }
                    let items = self.stack.split_off(self.stack.len() - n);
                    self.push_new(Value::Tuple(items.into()))?;
                }
                b't' => {
                    let items = self.pop_mark()?;
                    self.push_new(Value::Tuple(items.into()))?;
                }
                b']' => self.push_new(Value::List(Rc::new(RefCell::new(Vec::new()))))?,
                b'l' => {
                    let items = self.pop_mark()?;
                    self.push_new(Value::List(Rc::new(RefCell::new(items))))?;
                }
                b'}' => self.push_new(Value::Dict(Rc::new(RefCell::new(Vec::new()))))?,
                b'd' => {
                    let items = self.pop_mark()?;
                    let pairs = self.pairs(items)?;
                    self.push_new(Value::Dict(Rc::new(RefCell::new(Vec::new()))))?;
                    self.set_items(pairs)?;
                }
                0x8f => self.push_new(Value::Set(Rc::new(RefCell::new(Vec::new()))))?,
                0x90 => {
                    let items = self.pop_mark()?;
                    if matches!(self.top()?, Value::Set(_)) {
                        self.grow_top(&items)?;
                    }
                    match self.top()? {
                        Value::Set(s) => s.borrow_mut().extend(items),
                        other => {
                            let t = other.type_name();
                            return self.err(LoadProblem::AddItems(t));
                        }
                    }
                }
                0x91 => {
                    let items = self.pop_mark()?;
                    self.push_new(Value::Set(Rc::new(RefCell::new(items))))?;
                }
                b'a' | b'e' => {
                    let items = if op == b'a' { vec![self.pop()?] } else { self.pop_mark()? };
                    if matches!(self.top()?, Value::List(_)) {
                        self.grow_top(&items)?;
                    }
                    match self.top()? {
                        Value::List(l) => l.borrow_mut().extend(items),
                        other => {
                            let t = other.type_name();
                            return self.err(LoadProblem::Append(t));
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
                    self.set_items(pairs)?;
                }
                b'c' => {
                    let module = self.line()?.to_string();
                    let name = self.line()?.to_string();
                    self.push_new(Value::Global(Rc::new((module, name))))?;
                }
                0x93 => {
                    let name = self.pop()?;
                    let module = self.pop()?;
                    match (module.as_text(), name.as_text()) {
                        (Some(m), Some(n)) => self.push_new(Value::Global(Rc::new((m.to_string(), n.to_string()))))?,
                        _ => return self.err(LoadProblem::StackGlobal),
                    }
                }
                b'R' => {
                    let args = self.pop()?;
                    let callable = self.pop()?;
                    let v = calls::reduce(callable, args).or_else(|e| self.err(e))?;
                    self.push_new(v)?;
                }
                0x81 => {
                    let args = self.pop()?;
                    let cls = self.pop()?;
                    self.push_new(object(cls, args))?;
                }
                0x92 => {
                    let _kwargs = self.pop()?;
                    let args = self.pop()?;
                    let cls = self.pop()?;
                    self.push_new(object(cls, args))?;
                }
                b'o' => {
                    let mut items = self.pop_mark()?;
                    if items.is_empty() {
                        return self.err(LoadProblem::ObjWithoutClass);
                    }
                    let cls = items.remove(0);
                    let args = self.register(Value::Tuple(items.into()))?;
                    self.push_new(object(cls, args))?;
                }
                b'i' => {
                    let module = self.line()?.to_string();
                    let name = self.line()?.to_string();
                    let items = self.pop_mark()?;
                    let args = self.register(Value::Tuple(items.into()))?;
                    self.push_new(object(Value::Global(Rc::new((module, name))), args))?;
                }
                b'b' => {
                    let state = self.pop()?;
                    if matches!(self.top()?, Value::Object(_)) {
                        self.grow_top(std::slice::from_ref(&state))?;
                    }
                    match self.top()? {
                        Value::Object(o) => o.borrow_mut().state = Some(state),
                        other => {
                            let t = other.type_name();
                            return self.err(LoadProblem::Build(t));
                        }
                    }
                }
                b'p' => {
                    let l = self.line()?;
                    match l.parse() {
                        Ok(i) => self.memo_put(i)?,
                        Err(_) => return self.err(LoadProblem::PutIndex(l.to_string())),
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
                    let i = self.memo_len();
                    self.memo_put(i)?;
                }
                b'g' => {
                    let l = self.line()?;
                    match l.parse() {
                        Ok(i) => self.push_memo(i)?,
                        Err(_) => return self.err(LoadProblem::GetIndex(l.to_string())),
                    }
                }
                b'h' => {
                    let i = u32::from(self.u8()?);
                    self.push_memo(i)?;
                }
                b'j' => {
                    let i = u32::from_le_bytes(self.le()?);
                    self.push_memo(i)?;
                }
                b'P' | b'Q' => return self.err(LoadProblem::PersistentId),
                0x82..=0x84 => return self.err(LoadProblem::ExtensionCode),
                0x97 | 0x98 => return self.err(LoadProblem::OutOfBandBuffer),
                other => return self.err(LoadProblem::UnknownOpcode(other)),
            }
        }
    }

    /// `SETITEM(S)` (and `DICT`): `pairs` into the dict on top of the stack, each in constant
    /// time.
    fn set_items(&mut self, pairs: Vec<(Value, Value)>) -> Result<(), PickleError> {
        let d = match self.top()? {
            d @ Value::Dict(_) => d.clone(),
            other => {
                let t = other.type_name();
                return self.err(LoadProblem::SetItem(t));
            }
        };
        let items: Vec<Value> = pairs.iter().flat_map(|(k, v)| [k.clone(), v.clone()]).collect();
        self.grow_top(&items)?;
        drop(items);
        for (k, v) in pairs {
            self.set_item(&d, k, v);
        }
        Ok(())
    }

    /// Key/value pairs from the items since a mark.
    fn pairs(&self, items: Vec<Value>) -> Result<Vec<(Value, Value)>, PickleError> {
        if !items.len().is_multiple_of(2) {
            return self.err(LoadProblem::OddDict);
        }
        let mut it = items.into_iter();
        let mut out = Vec::new();
        while let (Some(k), Some(v)) = (it.next(), it.next()) {
            out.push((k, v));
        }
        Ok(out)
    }
}

/// A `LONG1`/`LONG4` argument (little-endian two's complement).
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pickle::CallError;

    /// The message of the error `load` gives for `data`.
    fn reason(data: &[u8]) -> String {
        load(data).unwrap_err().reason.to_string()
    }

    #[test]
    fn refuses_bad_input_with_offsets() {
        assert!(reason(b"").contains("STOP"));
        let e = load(b"\x80\x02X\xff\x00\x00\x00ab").unwrap_err();
        assert_eq!(e.offset, 2);
        assert!(e.reason.to_string().contains("truncated"), "{}", e.reason);
        assert!(reason(b"\x80\x02h\x05.").contains("memo index 5"));
        assert!(reason(b"\x80\x02a.").contains("underflow"));
        assert!(reason(b"\x80\x02\xff.").contains("unknown opcode 0xff"));
        assert!(reason(b"(.").contains("MARK"));
    }

    /// A dict of `n` distinct text keys, set one `SETITEM` at a time, then one key again.
    fn dict_of(n: usize) -> Vec<u8> {
        let mut p = b"\x80\x02}".to_vec();
        for i in 0..n {
            let k = format!("k{i}");
            p.push(0x8c);
            p.push(k.len() as u8);
            p.extend(k.as_bytes());
            p.extend(b"K\x01s");
        }
        p.extend(b"\x8c\x02k0K\x02s.");
        p
    }

    #[test]
    fn dict_insertion_makes_a_bounded_number_of_key_comparisons_per_key() {
        use crate::pickle::machine::KEY_COMPARISONS;
        for n in [20_000, 40_000, 80_000] {
            KEY_COMPARISONS.with(|c| c.set(0));
            let v = load(&dict_of(n)).unwrap();
            let compared = KEY_COMPARISONS.with(|c| c.get());
            assert_eq!(v.keys().len(), n);
            assert!(matches!(v.get("k0"), Some(Value::Int(2))), "the repeated key replaced its value");
            // Hashing compares a key with the few that share its bucket: far below n per key.
            assert!(compared <= 4 * n as u64, "{n} keys: {compared} comparisons");
            assert!(compared >= 1, "the repeated key was compared");
        }
    }

    #[test]
    fn problems_carry_the_values_at_fault() {
        // BINUNICODE of 255 bytes with 2 left.
        let e = load(b"\x80\x02X\xff\x00\x00\x00ab").unwrap_err();
        assert_eq!(e, PickleError { offset: 2, reason: LoadProblem::Truncated { needed: 255, left: 2 } });
        assert_eq!(e.to_string(), "byte 2: needs 255 more bytes, 2 left (truncated?)");
        assert_eq!(load(b"\x80\x06.").unwrap_err().reason, LoadProblem::Protocol(6));
        assert_eq!(load(b"I1x\n.").unwrap_err().reason, LoadProblem::Int("1x".into()));
        // APPEND onto a dict names the dict.
        assert_eq!(load(b"}K\x01a.").unwrap_err().reason, LoadProblem::Append("dict".into()));
        // bytes from text with a character above U+00FF.
        let e = load(b"c_codecs\nencode\nX\x02\x00\x00\x00\xc4\x80X\x06\x00\x00\x00latin1\x86R.").unwrap_err();
        assert_eq!(e.reason, LoadProblem::Call(CallError::NotLatin1 { character: '\u{100}' }));
        assert_eq!(e.reason.to_string(), "character U+0100 is not latin-1");
    }
}

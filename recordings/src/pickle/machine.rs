//! The machine's state (input and read position, stack and marks, memo, what each container
//! holds) and the primitives every opcode is made of: reading arguments, popping, peeking, the
//! memo, building and growing containers. Every length is checked against the input before
//! anything is taken; every value built is charged against the [`LoadLimits`] budget (a memo
//! reference or `DUP` as a full copy of what it references) and every container's nesting
//! depth against the depth limit, at the opcode that would exceed it.

use std::collections::HashMap;
use std::hash::{Hash, Hasher};

use super::error::{LoadProblem, PickleError};
use super::limits::{LoadLimits, VALUE_BYTES};
use super::value::Value;

/// What the machine knows of one container it built: how deep it nests, how many bytes a full
/// copy of it (memo references expanded) takes, and whether another container holds it.
#[derive(Debug, Clone, Copy)]
struct Shape {
    depth: u32,
    bytes: u64,
    contained: bool,
}

/// A dict key compared as Python compares text keys (`str`, or UTF-8 `bytes` as this reader
/// has always treated them).
enum TextKey {
    Str(std::rc::Rc<str>),
    Bytes(std::rc::Rc<[u8]>),
}

impl TextKey {
    /// The key of a text value; `None` for other keys (never replaced, as before).
    fn of(v: &Value) -> Option<TextKey> {
        match v {
            Value::Str(s) => Some(TextKey::Str(s.clone())),
            Value::Bytes(b) if std::str::from_utf8(b).is_ok() => Some(TextKey::Bytes(b.clone())),
            _ => None,
        }
    }

    fn text(&self) -> &[u8] {
        match self {
            TextKey::Str(s) => s.as_bytes(),
            TextKey::Bytes(b) => b,
        }
    }
}

#[cfg(test)]
thread_local! {
    /// Key comparisons made on this thread (tests count them to show insertion is linear).
    pub(super) static KEY_COMPARISONS: std::cell::Cell<u64> = const { std::cell::Cell::new(0) };
}

impl PartialEq for TextKey {
    fn eq(&self, other: &Self) -> bool {
        #[cfg(test)]
        KEY_COMPARISONS.with(|c| c.set(c.get() + 1));
        self.text() == other.text()
    }
}

impl Eq for TextKey {}

impl Hash for TextKey {
    fn hash<H: Hasher>(&self, state: &mut H) {
        self.text().hash(state);
    }
}

/// The address of a container's allocation, its identity while the machine runs.
fn address(v: &Value) -> Option<usize> {
    Some(match v {
        Value::Tuple(t) => t.as_ptr() as *const () as usize,
        Value::List(l) | Value::Set(l) => std::rc::Rc::as_ptr(l) as *const () as usize,
        Value::Dict(d) => std::rc::Rc::as_ptr(d) as *const () as usize,
        Value::Object(o) => std::rc::Rc::as_ptr(o) as *const () as usize,
        _ => return None,
    })
}

/// The machine: its input and read position, the stack with its marks, and the memo.
pub(super) struct Machine<'a> {
    data: &'a [u8],
    pos: usize,
    op_start: usize,
    /// The stack.
    pub(super) stack: Vec<Value>,
    /// Stack heights at each `MARK`, innermost last.
    pub(super) marks: Vec<usize>,
    memo: HashMap<u32, Value>,
    limits: LoadLimits,
    /// Bytes charged so far (values built, memo references as copies).
    charged: u64,
    /// Every container built, by [`address`]; a new container at a freed one's address
    /// replaces its entry.
    shapes: HashMap<usize, Shape>,
    /// Each dict's text keys and their positions, so `SETITEM` is constant time.
    dict_keys: HashMap<usize, HashMap<TextKey, usize>>,
}

impl<'a> Machine<'a> {
    /// A machine at the start of `data`.
    pub(super) fn new(data: &'a [u8], limits: LoadLimits) -> Self {
        Machine {
            data,
            pos: 0,
            op_start: 0,
            stack: Vec::new(),
            marks: Vec::new(),
            memo: HashMap::new(),
            limits,
            charged: 0,
            shapes: HashMap::new(),
            dict_keys: HashMap::new(),
        }
    }

    /// Starts the next opcode; `false` at the end of the input.
    pub(super) fn next_op(&mut self) -> bool {
        self.op_start = self.pos;
        self.pos < self.data.len()
    }

    /// Fails the current opcode.
    pub(super) fn err<T>(&self, reason: impl Into<LoadProblem>) -> Result<T, PickleError> {
        Err(PickleError { offset: self.op_start, reason: reason.into() })
    }

    /// The next `n` bytes of input.
    pub(super) fn take(&mut self, n: usize) -> Result<&'a [u8], PickleError> {
        if n > self.data.len() - self.pos {
            return self.err(LoadProblem::Truncated { needed: n, left: self.data.len() - self.pos });
        }
        let s = &self.data[self.pos..self.pos + n];
        self.pos += n;
        Ok(s)
    }

    /// The next byte.
    pub(super) fn u8(&mut self) -> Result<u8, PickleError> {
        Ok(self.take(1)?[0])
    }

    /// The next `N` bytes, for `from_le_bytes` / `from_be_bytes`.
    pub(super) fn le<const N: usize>(&mut self) -> Result<[u8; N], PickleError> {
        let mut b = [0u8; N];
        b.copy_from_slice(self.take(N)?);
        Ok(b)
    }

    /// A 4-byte little-endian length.
    pub(super) fn len32(&mut self) -> Result<usize, PickleError> {
        let n = i32::from_le_bytes(self.le()?);
        match usize::try_from(n) {
            Ok(n) => Ok(n),
            Err(_) => self.err(LoadProblem::NegativeLength(n)),
        }
    }

    /// An 8-byte little-endian length.
    pub(super) fn len64(&mut self) -> Result<usize, PickleError> {
        let n = u64::from_le_bytes(self.le()?);
        match usize::try_from(n) {
            Ok(n) => Ok(n),
            Err(_) => self.err(LoadProblem::LengthTooLarge(n)),
        }
    }

    /// A protocol-0 text argument up to its newline.
    pub(super) fn line(&mut self) -> Result<&'a str, PickleError> {
        let rest = &self.data[self.pos..];
        let Some(end) = rest.iter().position(|&b| b == b'\n') else {
            return self.err(LoadProblem::UnterminatedLine);
        };
        self.pos += end + 1;
        match std::str::from_utf8(&rest[..end]) {
            Ok(s) => Ok(s),
            Err(_) => self.err(LoadProblem::LineNotUtf8),
        }
    }

    /// Pops the top item (not below the innermost mark).
    pub(super) fn pop(&mut self) -> Result<Value, PickleError> {
        if self.marks.last().is_some_and(|&m| m >= self.stack.len()) {
            return self.err(LoadProblem::MarkReached);
        }
        match self.stack.pop() {
            Some(v) => Ok(v),
            None => self.err(LoadProblem::Underflow),
        }
    }

    /// The top item (not below the innermost mark).
    pub(super) fn top(&mut self) -> Result<&mut Value, PickleError> {
        if self.stack.is_empty() || self.marks.last().is_some_and(|&m| m >= self.stack.len()) {
            return self.err(LoadProblem::Underflow);
        }
        let last = self.stack.len() - 1;
        Ok(&mut self.stack[last])
    }

    /// Pops the innermost mark and the items above it.
    pub(super) fn pop_mark(&mut self) -> Result<Vec<Value>, PickleError> {
        let Some(m) = self.marks.pop() else {
            return self.err(LoadProblem::NoMark);
        };
        Ok(self.stack.split_off(m))
    }

    /// Pushes memo slot `i`, charged as a copy of what it holds.
    pub(super) fn push_memo(&mut self, i: u32) -> Result<(), PickleError> {
        let v = match self.memo.get(&i) {
            Some(v) => v.clone(),
            None => return self.err(LoadProblem::MemoMissing(i)),
        };
        self.push_copy(v)
    }

    /// Pushes another reference to a value already built (`DUP`, a memo reference), charged
    /// as a full copy: what a reader that walks the result would hold.
    pub(super) fn push_copy(&mut self, v: Value) -> Result<(), PickleError> {
        let bytes = self.shape(&v).bytes;
        self.charge(bytes)?;
        self.stack.push(v);
        Ok(())
    }

    /// Pushes a value just made: a scalar, or a container of items the stack held (which it
    /// now holds), charged for itself.
    pub(super) fn push_new(&mut self, v: Value) -> Result<(), PickleError> {
        let v = self.register(v)?;
        self.stack.push(v);
        Ok(())
    }

    /// A value just made, charged for itself and (a container) its shape recorded.
    pub(super) fn register(&mut self, v: Value) -> Result<Value, PickleError> {
        let shape = self.shape_new(&v)?;
        self.charge(if address(&v).is_some() { VALUE_BYTES } else { shape.bytes })?;
        if let Some(a) = address(&v) {
            self.shapes.insert(a, shape);
            if let Value::Dict(d) = &v {
                let mut index = HashMap::new();
                for (i, (k, _)) in d.borrow().iter().enumerate() {
                    if let Some(key) = TextKey::of(k) {
                        index.insert(key, i);
                    }
                }
                self.dict_keys.insert(a, index);
            }
        }
        Ok(v)
    }

    /// Charges `bytes` against the budget.
    fn charge(&mut self, bytes: u64) -> Result<(), PickleError> {
        self.charged = self.charged.saturating_add(bytes);
        if self.charged > self.limits.budget_bytes {
            return self.err(LoadProblem::OverBudget { budget_bytes: self.limits.budget_bytes });
        }
        Ok(())
    }

    /// The depth and full size of a value built earlier.
    fn shape(&self, v: &Value) -> Shape {
        match address(v) {
            Some(a) => self.shapes.get(&a).copied().unwrap_or(Shape { depth: 1, bytes: VALUE_BYTES, contained: true }),
            None => Shape { depth: 0, bytes: scalar_bytes(v), contained: false },
        }
    }

    /// The shape of a value just made from `v`'s items; marks the items contained.
    fn shape_new(&mut self, v: &Value) -> Result<Shape, PickleError> {
        let Some(_) = address(v) else {
            return Ok(Shape { depth: 0, bytes: scalar_bytes(v), contained: false });
        };
        let mut shape = Shape { depth: 1, bytes: VALUE_BYTES, contained: false };
        self.absorb(&mut shape, &children(v))?;
        Ok(shape)
    }

    /// Adds `items` to a container of shape `shape`: its depth and size grow, the items become
    /// contained. Fails past the depth limit.
    fn absorb(&mut self, shape: &mut Shape, items: &[Value]) -> Result<(), PickleError> {
        for item in items {
            let s = self.shape(item);
            shape.depth = shape.depth.max(s.depth + 1);
            shape.bytes = shape.bytes.saturating_add(s.bytes);
            if let Some(a) = address(item)
                && let Some(e) = self.shapes.get_mut(&a)
            {
                e.contained = true;
            }
        }
        if shape.depth > self.limits.max_depth {
            return self.err(LoadProblem::TooDeep { max_depth: self.limits.max_depth });
        }
        Ok(())
    }

    /// Checks that the top of the stack may take `items` (`APPEND`, `SETITEM`, `ADDITEMS`,
    /// `BUILD`): no other container holds it (so its depth and size are exact and no cycle can
    /// form) and it is not among the items. Records its new depth and size; the caller then
    /// changes it.
    pub(super) fn grow_top(&mut self, items: &[Value]) -> Result<(), PickleError> {
        let target = self.top()?.clone();
        let Some(a) = address(&target) else { return Ok(()) };
        let mut shape = self.shape(&target);
        if shape.contained || items.iter().any(|i| address(i) == Some(a)) {
            return self.err(LoadProblem::SharedChange(target.type_name()));
        }
        self.absorb(&mut shape, items)?;
        self.shapes.insert(a, shape);
        Ok(())
    }

    /// `d[k] = v` on the dict on top of the stack (after [`Self::grow_top`]), replacing the
    /// value of an equal text key.
    pub(super) fn set_item(&mut self, d: &Value, k: Value, v: Value) {
        let Value::Dict(dict) = d else { return };
        let Some(a) = address(d) else { return };
        let index = self.dict_keys.entry(a).or_default();
        let mut dict = dict.borrow_mut();
        if let Some(key) = TextKey::of(&k) {
            if let Some(&i) = index.get(&key) {
                dict[i].1 = v;
                return;
            }
            index.insert(key, dict.len());
        }
        dict.push((k, v));
    }

    /// Stores the top item in memo slot `i` (charged: the slot itself).
    pub(super) fn memo_put(&mut self, i: u32) -> Result<(), PickleError> {
        let v = self.top()?.clone();
        self.charge(VALUE_BYTES)?;
        self.memo.insert(i, v);
        Ok(())
    }

    /// Pushes UTF-8 `bytes` as a `str`.
    pub(super) fn push_str(&mut self, bytes: &[u8]) -> Result<(), PickleError> {
        match std::str::from_utf8(bytes) {
            Ok(s) => self.push_new(Value::Str(s.into())),
            Err(e) => self.err(LoadProblem::StrNotUtf8(e)),
        }
    }

    /// The next memo slot `MEMOIZE` fills.
    pub(super) fn memo_len(&self) -> u32 {
        u32::try_from(self.memo.len()).unwrap_or(u32::MAX)
    }
}

/// A scalar's bytes: the value and its text, bytes or digits.
fn scalar_bytes(v: &Value) -> u64 {
    let payload = match v {
        Value::Str(s) => s.len(),
        Value::Bytes(b) | Value::BigInt(b) => b.len(),
        Value::Global(g) => g.0.len() + g.1.len(),
        _ => 0,
    };
    VALUE_BYTES + payload as u64
}

/// The values a container holds directly (cheap clones: reference counts).
fn children(v: &Value) -> Vec<Value> {
    match v {
        Value::Tuple(t) => t.to_vec(),
        Value::List(l) | Value::Set(l) => l.borrow().clone(),
        Value::Dict(d) => d.borrow().iter().flat_map(|(k, v)| [k.clone(), v.clone()]).collect(),
        Value::Object(o) => {
            let o = o.borrow();
            [Some(o.callable.clone()), Some(o.args.clone()), o.state.clone()].into_iter().flatten().collect()
        }
        _ => Vec::new(),
    }
}

//! The machine's state (input and read position, stack and marks, memo) and the primitives
//! every opcode is made of: reading arguments, popping, peeking, the memo. Every length is
//! checked against the input before anything is taken.

use std::collections::HashMap;

use super::error::{LoadProblem, PickleError};
use super::value::Value;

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
}

impl<'a> Machine<'a> {
    /// A machine at the start of `data`.
    pub(super) fn new(data: &'a [u8]) -> Self {
        Machine { data, pos: 0, op_start: 0, stack: Vec::new(), marks: Vec::new(), memo: HashMap::new() }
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

    /// The memo's slot `i`.
    pub(super) fn memo_get(&self, i: u32) -> Result<Value, PickleError> {
        match self.memo.get(&i) {
            Some(v) => Ok(v.clone()),
            None => self.err(LoadProblem::MemoMissing(i)),
        }
    }

    /// Stores the top item in memo slot `i`.
    pub(super) fn memo_put(&mut self, i: u32) -> Result<(), PickleError> {
        let v = self.top()?.clone();
        self.memo.insert(i, v);
        Ok(())
    }

    /// Pushes UTF-8 `bytes` as a `str`.
    pub(super) fn push_str(&mut self, bytes: &[u8]) -> Result<(), PickleError> {
        match std::str::from_utf8(bytes) {
            Ok(s) => {
                self.stack.push(Value::Str(s.into()));
                Ok(())
            }
            Err(e) => self.err(LoadProblem::StrNotUtf8(e)),
        }
    }

    /// The next memo slot `MEMOIZE` fills.
    pub(super) fn memo_len(&self) -> u32 {
        u32::try_from(self.memo.len()).unwrap_or(u32::MAX)
    }
}

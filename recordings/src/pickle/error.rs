//! Why a pickle did not load ([`PickleError`]: the opcode's offset and a [`LoadProblem`], which
//! may be a refused [`CallError`]) and why a value is not a numeric array ([`NdArrayError`]).
//! Each names the value, length or opcode at fault; the messages are the ones users see.

/// Why a pickle could not be loaded: where, and what was wrong there.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("byte {offset}: {reason}")]
pub struct PickleError {
    /// Byte offset of the failing opcode.
    pub offset: usize,
    /// What went wrong.
    pub reason: LoadProblem,
}

/// What the machine found wrong at an opcode.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum LoadProblem {
    /// The input ends inside an opcode's argument.
    #[error("needs {needed} more bytes, {left} left (truncated?)")]
    Truncated {
        /// Bytes the argument needs.
        needed: usize,
        /// Bytes left in the input.
        left: usize,
    },
    /// A 32-bit length is negative.
    #[error("negative length {0}")]
    NegativeLength(i32),
    /// A 64-bit length does not fit this machine's address space.
    #[error("length {0} too large")]
    LengthTooLarge(u64),
    /// A protocol-0 text argument has no newline.
    #[error("text argument has no end of line (truncated?)")]
    UnterminatedLine,
    /// A protocol-0 text argument is not UTF-8.
    #[error("text argument is not UTF-8")]
    LineNotUtf8,
    /// A pop would take an item below the innermost `MARK`.
    #[error("stack underflow (MARK reached)")]
    MarkReached,
    /// A pop or peek on an empty stack (or at a `MARK`).
    #[error("stack underflow")]
    Underflow,
    /// An opcode that collects items since a `MARK` found none.
    #[error("no MARK on the stack")]
    NoMark,
    /// A `GET` of a memo slot no `PUT` filled.
    #[error("memo index {0} was never stored")]
    MemoMissing(u32),
    /// A text string's bytes are not UTF-8.
    #[error("string is not UTF-8: {0}")]
    StrNotUtf8(std::str::Utf8Error),
    /// The input ended before `STOP`.
    #[error("ended without STOP (truncated?)")]
    NoStop,
    /// A `PROTO` newer than the machine knows.
    #[error("protocol {0} is newer than 5")]
    Protocol(u8),
    /// A protocol-0 `INT` argument that is not an integer.
    #[error("INT argument `{0}` is not an integer")]
    Int(String),
    /// A protocol-0 `LONG` argument that is not an integer of 64 bits.
    #[error("LONG argument `{0}` does not fit 64 bits")]
    Long(String),
    /// A protocol-0 `FLOAT` argument that is not a number.
    #[error("FLOAT argument `{0}` is not a number")]
    Float(String),
    /// A protocol-0 `STRING` argument that is not a quoted Python string.
    #[error("STRING argument is not a quoted string")]
    QuotedString,
    /// A protocol-0 `UNICODE` argument with an escape that is not `\uXXXX` / `\UXXXXXXXX`.
    #[error("UNICODE argument has a bad escape")]
    UnicodeEscape,
    /// A protocol-0 `PUT` index that is not a number.
    #[error("PUT index `{0}` is not a number")]
    PutIndex(String),
    /// A protocol-0 `GET` index that is not a number.
    #[error("GET index `{0}` is not a number")]
    GetIndex(String),
    /// `ADDITEMS` on something that is not a set (its type named).
    #[error("ADDITEMS on a {0}")]
    AddItems(String),
    /// `APPEND`/`APPENDS` on something that is not a list (its type named).
    #[error("APPEND to a {0}")]
    Append(String),
    /// `SETITEM`/`SETITEMS` on something that is not a dict (its type named).
    #[error("SETITEM on a {0}")]
    SetItem(String),
    /// `BUILD` on something that is not a call's result (its type named).
    #[error("BUILD on a {0}")]
    Build(String),
    /// `STACK_GLOBAL` whose module and name are not both strings.
    #[error("STACK_GLOBAL needs two strings")]
    StackGlobal,
    /// `OBJ` with nothing after its `MARK`.
    #[error("OBJ without a class")]
    ObjWithoutClass,
    /// A `dict`/`SETITEMS` with a key and no value.
    #[error("odd number of items for a dict")]
    OddDict,
    /// A byte-string constructor called with arguments it is not evaluated for.
    #[error(transparent)]
    Call(#[from] CallError),
    /// `PERSID` / `BINPERSID`.
    #[error("persistent ids are not supported")]
    PersistentId,
    /// `EXT1` / `EXT2` / `EXT4`.
    #[error("extension registry codes are not supported")]
    ExtensionCode,
    /// `NEXT_BUFFER` / `READONLY_BUFFER`.
    #[error("out-of-band buffers are not supported")]
    OutOfBandBuffer,
    /// Containers nested deeper than the limit (at the opcode that would nest one more).
    #[error("containers nest deeper than {max_depth} levels (data pickles nest fewer than 10)")]
    TooDeep {
        /// The limit ([`super::MAX_DEPTH`]).
        max_depth: u32,
    },
    /// The values built, memo references counted as copies, exceed the budget.
    #[error(
        "builds more than {budget_bytes} bytes of values (memo references count as copies of what they \
         reference; the budget is max(64 MiB, 32 × the file's size))"
    )]
    OverBudget {
        /// The budget ([`super::LoadLimits::budget_bytes`]).
        budget_bytes: u64,
    },
    /// A container changed after another container took it, or made to hold itself: a cyclic
    /// structure, which data files do not have (the container's type named).
    #[error("changes a {0} that another container already holds (cyclic structures are not read)")]
    SharedChange(String),
    /// A byte that is no opcode of protocols 0–5.
    #[error("unknown opcode 0x{0:02x}")]
    UnknownOpcode(u8),
}

/// A call the machine evaluates (the byte-string constructors) with arguments it cannot.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum CallError {
    /// `_codecs.encode` with other than `(str, 'latin1')` or `(str, 'utf-8')`.
    #[error("_codecs.encode with arguments other than (str, 'latin1')")]
    CodecsEncode,
    /// `bytearray`/`bytes` with other than `()`, `(bytes,)` or `(str, 'latin1')`.
    #[error("bytearray/bytes with unsupported arguments")]
    Bytes,
    /// Latin-1 text with a character above U+00FF.
    #[error("character U+{:04X} is not latin-1", u32::from(*.character))]
    NotLatin1 {
        /// The character.
        character: char,
    },
}

/// Why a value is not a numeric array: which item, dimension, dtype or length is wrong.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum NdArrayError {
    /// Nested lists deeper than any array this reads.
    #[error("nested more than {0} levels deep")]
    TooDeep(usize),
    /// An item of a list or tuple is not an array (the item's index, then why).
    #[error("[{index}]: {reason}")]
    Item {
        /// The item's index.
        index: usize,
        /// Why it is not an array.
        reason: Box<NdArrayError>,
    },
    /// Items of a list or tuple with different shapes.
    #[error("[{index}] has shape {shape:?}, [0] has {first:?} (ragged)")]
    Ragged {
        /// The first item whose shape differs.
        index: usize,
        /// Its shape.
        shape: Vec<usize>,
        /// The shape of item 0.
        first: Vec<usize>,
    },
    /// A value that is no array, number or list of numbers (its type named).
    #[error("{0} is not an array")]
    NotArray(String),
    /// A `numpy.core.multiarray.scalar` call with other arguments.
    #[error("numpy scalar without (dtype, bytes)")]
    ScalarArgs,
    /// A `_frombuffer` call with other arguments.
    #[error("_frombuffer without (buffer, dtype, shape, order)")]
    FromBufferArgs,
    /// An array's shape is not a tuple (its type named).
    #[error("shape is a {0}, not a tuple")]
    ShapeType(String),
    /// A dimension that is not a non-negative integer (the value as loaded).
    #[error("bad dimension {0}")]
    Dimension(String),
    /// A shape whose element count overflows.
    #[error("shape {0:?} overflows")]
    ShapeOverflow(Vec<usize>),
    /// An `ndarray` without `BUILD` state.
    #[error("ndarray without state (BUILD missing)")]
    NoState,
    /// An `ndarray` state that is not a tuple.
    #[error("ndarray state is not a tuple")]
    StateNotTuple,
    /// An `ndarray` state with a field count numpy does not write.
    #[error("ndarray state has {0} fields, expected 4 or 5")]
    StateFields(usize),
    /// An `ndarray` whose data is not bytes (an object array; the data's type named).
    #[error("ndarray data is a {0} (object arrays are not supported)")]
    ObjectData(String),
    /// A dtype that is not a call (its type named).
    #[error("dtype is a {0}")]
    DtypeType(String),
    /// A dtype made by something other than `numpy.dtype` (what made it named).
    #[error("dtype is {0}")]
    DtypeCallable(String),
    /// A `numpy.dtype` call without a type code.
    #[error("dtype without a type code")]
    DtypeNoCode,
    /// A `numpy.dtype` call with an empty type code.
    #[error("empty dtype code")]
    DtypeEmptyCode,
    /// A type code whose size is not a number (`O`, `U10`, `V`…).
    #[error("dtype `{0}` is not numeric")]
    DtypeNotNumeric(String),
    /// A type code this reader does not decode (`c16`, `f2`…).
    #[error("dtype `{0}` is not a supported number type")]
    DtypeUnsupported(String),
    /// An array whose byte size overflows.
    #[error("array too large")]
    TooLarge,
    /// Data bytes that do not match the shape and dtype.
    #[error("array data is {found} bytes, shape and dtype need {expected}")]
    DataLength {
        /// Bytes in the pickle.
        found: usize,
        /// Bytes the shape and dtype need.
        expected: usize,
    },
}

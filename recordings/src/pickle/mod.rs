//! A small Python pickle machine for data files, and the encoder DAPG export uses.
//!
//! [`load`] runs the opcodes of protocols 0–5 that data pickles use. It imports nothing and
//! calls nothing: a `GLOBAL` becomes [`Value::Global`], and `REDUCE` / `NEWOBJ` / `BUILD` keep
//! the callable with its arguments and state as a [`Value::Object`], so numpy arrays survive as
//! data ([`to_ndarray`] decodes them). The only calls evaluated are the byte-string
//! constructors `_codecs.encode(s, "latin1")` and `bytearray`/`bytes`, which Python 3 emits for
//! bytes at protocol ≤ 2. Persistent ids, extension codes and out-of-band buffers are refused.
//! Every length is checked against the input before anything is allocated, and every load
//! runs within [`LoadLimits`]: containers nest at most [`MAX_DEPTH`] deep, and the values built
//! (memo references and `DUP` charged as copies of what they reference) stay within a budget
//! derived from the input's size. A container may only grow while no other container holds
//! it, so no cycle can form. Dict insertion is constant time.
//!
//! [`Encoder`] writes protocol-2 opcodes, and numpy float64 arrays exactly the way numpy
//! pickles them at protocol 2 (`numpy.core.multiarray._reconstruct` + `ndarray.__setstate__`),
//! naming `numpy.core` so numpy 1.x loads the file too (numpy 2 still resolves it).
//!
//! # Layout
//!
//! - `value`: [`Value`] and [`Object`], what a pickle loads into, with their accessors.
//! - `limits`: [`LoadLimits`], the depth limit and the budget, and why they are what they are.
//! - `machine`: the machine's input, stack, marks and memo, what each container holds (depth,
//!   size, whether contained; a dict's key index), and the primitives opcodes use.
//! - `load`: [`load`] and [`load_with`], what each opcode does.
//! - `calls`: the calls the machine evaluates (byte-string constructors) or keeps as data.
//! - `protocol0`: protocol 0's quoted `STRING` and raw-unicode-escape `UNICODE` arguments.
//! - `numpy`: [`NdArray`] and [`to_ndarray`], numpy arrays (and lists of numbers) as f64 data.
//! - `encode`: [`Encoder`], protocol-2 opcodes and numpy float64 arrays.
//! - `error`: [`PickleError`] (with its [`LoadProblem`] and [`CallError`]) and [`NdArrayError`].

mod calls;
mod encode;
mod error;
mod limits;
mod load;
mod machine;
mod numpy;
mod protocol0;
mod value;

pub use encode::Encoder;
pub use error::{CallError, LoadProblem, NdArrayError, PickleError};
pub use limits::{BUDGET_FLOOR_BYTES, BUDGET_PER_INPUT_BYTE, LoadLimits, MAX_DEPTH};
pub use load::{load, load_with};
pub use numpy::{NdArray, to_ndarray};
pub use value::{Object, Value};

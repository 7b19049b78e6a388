//! The encoder DAPG export uses: [`Encoder`] writes protocol-2 opcodes, and numpy float64
//! arrays exactly the way numpy pickles them at protocol 2 (`numpy.core.multiarray._reconstruct`
//! and `ndarray.__setstate__`), naming `numpy.core` so numpy 1.x loads the file too (numpy 2
//! still resolves it).

use std::collections::HashMap;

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
    use crate::pickle::{NdArray, Value, load, to_ndarray};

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
}

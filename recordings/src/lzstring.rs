//! LZ-string `decompressFromBase64` (pieroxy's lz-string 1.4, which leapjs-playback uses),
//! linear in the output size: dictionary entries are ranges of the output already produced
//! instead of copied strings (the `lz-str` crate's version copies every entry and looks each
//! base64 character up by linear search, ~1 MB/s here, too slow for 2 MB recordings in tests).
//!
//! Bit order follows the JavaScript: each 6-bit character is read from its most significant
//! bit, and the bits of a code are assembled least significant first.

/// Why decompression failed.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum LzError {
    /// A character outside the base64 alphabet, at this character index.
    BadCharacter(usize),
    /// The data ended before the end-of-stream code.
    Truncated,
    /// A code referred to a dictionary entry that does not exist.
    BadCode(u32),
    /// The output would exceed [`MAX_OUTPUT_UNITS`] (a decompression bomb or corrupt data).
    TooLarge,
}

/// Largest output accepted, in UTF-16 code units (512 MiB; real recordings are under 6 Mi).
pub const MAX_OUTPUT_UNITS: usize = 256 << 20;

impl std::error::Error for LzError {}

impl std::fmt::Display for LzError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            LzError::BadCharacter(i) => write!(f, "character {i} is not base64"),
            LzError::Truncated => write!(f, "the data ends before its end-of-stream code (truncated)"),
            LzError::BadCode(c) => write!(f, "code {c} refers to no dictionary entry (corrupt)"),
            LzError::TooLarge => write!(f, "the data decompresses to more than {MAX_OUTPUT_UNITS} characters"),
        }
    }
}

const ALPHABET: &[u8; 65] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/=";

/// The character stream as bits, most significant first within each 6-bit character.
struct Bits<'a> {
    values: &'a [u8],
    next: usize,
    buf: u64,
    buffered: u32,
    consumed: usize,
}

impl Bits<'_> {
    /// Reads an `n`-bit code (n ≤ 32), least significant bit first; past the end it reads
    /// zeros (as the JS does).
    fn read(&mut self, n: u32) -> u32 {
        while self.buffered < n {
            // `=` is 64 in the alphabet; like the JS, only its low 6 bits (zero) are read.
            let v = self.values.get(self.next).copied().unwrap_or(0) & 63;
            self.next += 1;
            self.buf |= u64::from(v) << (58 - self.buffered);
            self.buffered += 6;
        }
        let top = (self.buf >> (64 - n)) as u32; // the next n bits in stream order
        self.buf <<= n;
        self.buffered -= n;
        self.consumed += n as usize;
        top.reverse_bits() >> (32 - n)
    }

    /// Whether every bit of the input has been read (the JS `data.index > length`).
    fn exhausted(&self) -> bool {
        self.consumed >= 6 * self.values.len()
    }
}

#[derive(Clone, Copy)]
enum Entry {
    Char(u16),
    /// `len` code units of the output from `start`.
    Range(usize, usize),
}

/// Decompresses LZ-string base64 text (ASCII; whitespace not allowed) into UTF-16 code units.
pub fn decompress_from_base64(text: &[u8]) -> Result<Vec<u16>, LzError> {
    let mut table = [255u8; 256];
    for (i, &c) in ALPHABET.iter().enumerate() {
        table[usize::from(c)] = i as u8;
    }
    let mut values = Vec::with_capacity(text.len());
    for i in 0..text.len() {
        let v = table[usize::from(text[i])];
        if v == 255 {
            return Err(LzError::BadCharacter(i));
        }
        values.push(v);
    }
    if values.is_empty() {
        return Err(LzError::Truncated);
    }
    let mut bits = Bits { values: &values, next: 0, buf: 0, buffered: 0, consumed: 0 };
    let mut dict: Vec<Entry> = vec![Entry::Char(0), Entry::Char(1), Entry::Char(2)];
    let mut out: Vec<u16> = Vec::with_capacity(values.len() * 3);
    let c = match bits.read(2) {
        0 => bits.read(8) as u16,
        1 => bits.read(16) as u16,
        _ => return Ok(out),
    };
    dict.push(Entry::Char(c));
    out.push(c);
    let mut w = (0usize, 1usize); // the entry emitted last, as a range of `out`
    let mut num_bits = 3u32;
    let mut enlarge_in = 4u64;
    loop {
        if bits.exhausted() {
            return Err(LzError::Truncated);
        }
        let mut code = bits.read(num_bits);
        match code {
            0 | 1 => {
                let c = bits.read(if code == 0 { 8 } else { 16 }) as u16;
                dict.push(Entry::Char(c));
                code = (dict.len() - 1) as u32;
                enlarge_in -= 1;
            }
            2 => return Ok(out),
            _ => {}
        }
        if enlarge_in == 0 {
            enlarge_in = 1 << num_bits;
            num_bits += 1;
        }
        let start = out.len();
        if start > MAX_OUTPUT_UNITS {
            return Err(LzError::TooLarge);
        }
        let entry_len = match dict.get(code as usize) {
            Some(Entry::Char(c)) => {
                out.push(*c);
                1
            }
            Some(&Entry::Range(s, len)) => {
                out.extend_from_within(s..s + len);
                len
            }
            None if code as usize == dict.len() => {
                // w + w[0]
                out.extend_from_within(w.0..w.0 + w.1);
                out.push(out[w.0]);
                w.1 + 1
            }
            None => return Err(LzError::BadCode(code)),
        };
        // w + entry[0]: w is immediately followed in the output by the entry just emitted.
        dict.push(Entry::Range(w.0, w.1 + 1));
        enlarge_in -= 1;
        w = (start, entry_len);
        if enlarge_in == 0 {
            enlarge_in = 1 << num_bits;
            num_bits += 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn round_trip(s: &str) {
        let packed = lz_str::compress_to_base64(s);
        let wide = decompress_from_base64(packed.as_bytes()).unwrap();
        assert_eq!(String::from_utf16(&wide).unwrap(), s);
    }

    #[test]
    fn matches_the_reference_implementation() {
        round_trip("");
        round_trip("a");
        round_trip("aaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaa");
        round_trip("The quick brown fox jumps over the lazy dog, ünïcödé ✓ 𝄞");
        let long: String = (0..20_000).map(|i| char::from(b'a' + ((i * i + i / 7) % 26) as u8)).collect();
        round_trip(&long);
        let json: String = (0..3000).map(|i| format!("{{\"id\":{i},\"v\":[{}.5,-{}]}},", i % 17, i * 31)).collect();
        round_trip(&json);
    }

    #[test]
    fn refuses_truncated_and_foreign_text() {
        let packed = lz_str::compress_to_base64("some text that is long enough to be cut in the middle");
        let cut = &packed.as_bytes()[..packed.len() / 2];
        assert_eq!(decompress_from_base64(cut), Err(LzError::Truncated));
        assert_eq!(decompress_from_base64(b""), Err(LzError::Truncated));
        assert_eq!(decompress_from_base64(b"ab-cd"), Err(LzError::BadCharacter(2)));
    }
}

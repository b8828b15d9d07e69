//! Minimal `.npy` (NumPy format 1.0) writer for little-endian f32/f64/u32 arrays, C order.
//! `numpy.load` reads what this writes.

use std::path::Path;

use crate::error::{Error, Result};

/// Element types we write.
pub trait NpyElem: bytemuck::Pod {
    /// The NumPy dtype string.
    const DESCR: &'static str;
}
impl NpyElem for f32 {
    const DESCR: &'static str = "<f4";
}
impl NpyElem for f64 {
    const DESCR: &'static str = "<f8";
}
impl NpyElem for u32 {
    const DESCR: &'static str = "<u4";
}

/// The bytes of a `.npy` file holding `data` with `shape`.
pub fn to_bytes<T: NpyElem>(shape: &[usize], data: &[T]) -> Result<Vec<u8>> {
    let count: usize = shape.iter().product();
    if count != data.len() {
        return Err(Error::invalid(
            "npy shape",
            format!("shape {shape:?} holds {count} values, got {}", data.len()),
        ));
    }
    let dims: Vec<String> = shape.iter().map(|d| d.to_string()).collect();
    let shape_txt =
        if dims.len() == 1 { format!("({},)", dims[0]) } else { format!("({})", dims.join(", ")) };
    let mut header = format!("{{'descr': '{}', 'fortran_order': False, 'shape': {shape_txt}, }}", T::DESCR);
    // Magic (6) + version (2) + header length (2) + header + '\n', padded to a multiple of 64.
    let total = (10 + header.len() + 1).next_multiple_of(64);
    header.push_str(&" ".repeat(total - 10 - header.len() - 1));
    header.push('\n');
    let mut out = Vec::with_capacity(total + std::mem::size_of_val(data));
    out.extend_from_slice(b"\x93NUMPY\x01\x00");
    out.extend_from_slice(&(header.len() as u16).to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    // x86/ARM hosts are little-endian, as the descr says; big-endian hosts get swapped bytes.
    if cfg!(target_endian = "little") {
        out.extend_from_slice(bytemuck::cast_slice(data));
    } else {
        for x in data {
            let mut b = bytemuck::bytes_of(x).to_vec();
            b.reverse();
            out.extend_from_slice(&b);
        }
    }
    Ok(out)
}

/// Writes `data` with `shape` to `path` through [`super::write_file`] (a crash never leaves a
/// half-written array under the final name).
pub fn write<T: NpyElem>(path: impl AsRef<Path>, shape: &[usize], data: &[T]) -> Result<()> {
    super::write_file(path.as_ref(), &to_bytes(shape, data)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn header_is_aligned_and_parsable() {
        let b = to_bytes(&[2, 3], &[1.0f32, 2.0, 3.0, 4.0, 5.0, 6.0]).unwrap();
        assert_eq!(&b[..8], b"\x93NUMPY\x01\x00");
        let hlen = u16::from_le_bytes([b[8], b[9]]) as usize;
        assert_eq!((10 + hlen) % 64, 0);
        let header = std::str::from_utf8(&b[10..10 + hlen]).unwrap();
        assert!(header.contains("'shape': (2, 3)"), "{header}");
        assert!(header.ends_with('\n'));
        assert_eq!(b.len(), 10 + hlen + 24);
        assert_eq!(f32::from_le_bytes(b[10 + hlen..14 + hlen].try_into().unwrap()), 1.0);
        assert!(to_bytes(&[4], &[1u32, 2]).is_err());
        let one = to_bytes(&[3], &[1.0f64, 2.0, 3.0]).unwrap();
        assert!(std::str::from_utf8(&one[10..74]).unwrap().contains("(3,)"));
    }
}

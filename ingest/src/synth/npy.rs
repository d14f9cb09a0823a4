//! The NumPy `.npy` v1.0 format for float32 arrays: magic `\x93NUMPY`, version
//! 1.0, a little-endian u16 header length, a Python dict literal padded with
//! spaces and a newline so the data starts on a 64-byte boundary, then the data
//! in C order. Written by hand because it is 20 lines and needs no crate.

/// The bytes of an `h × w` little-endian float32 array.
pub fn npy_f32(data: &[f32], h: usize, w: usize) -> Vec<u8> {
    npy_f32_shaped(data, &[h, w])
}

/// The bytes of a little-endian float32 array of any `shape`, C order.
pub fn npy_f32_shaped(data: &[f32], shape: &[usize]) -> Vec<u8> {
    assert_eq!(
        data.len(),
        shape.iter().product::<usize>(),
        "npy data does not match its shape"
    );
    // Python writes a 1-tuple as `(n,)`.
    let dims: Vec<String> = shape.iter().map(usize::to_string).collect();
    let tuple = match dims.len() {
        1 => format!("{},", dims[0]),
        _ => dims.join(", "),
    };
    let dict = format!("{{'descr': '<f4', 'fortran_order': False, 'shape': ({tuple}), }}");
    // 6 magic + 2 version + 2 length bytes, the dict, then padding and '\n'.
    let unpadded = 10 + dict.len() + 1;
    let pad = (64 - unpadded % 64) % 64;
    let header = format!("{dict}{}\n", " ".repeat(pad));
    let mut out = Vec::with_capacity(10 + header.len() + data.len() * 4);
    out.extend_from_slice(b"\x93NUMPY\x01\x00");
    out.extend_from_slice(&(header.len() as u16).to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    for v in data {
        out.extend_from_slice(&v.to_le_bytes());
    }
    out
}

/// Reads what [`npy_f32`] writes: `(h, w, data)` of a 2-D little-endian
/// float32 C-order array, or why the bytes are not one.
pub fn read_npy_f32(bytes: &[u8]) -> std::result::Result<(usize, usize, Vec<f32>), String> {
    let (shape, data) = read_npy_f32_shaped(bytes)?;
    let [h, w] = shape[..] else {
        return Err(format!("shape {shape:?} is not 2-D"));
    };
    Ok((h, w, data))
}

/// Reads what [`npy_f32_shaped`] writes: `(shape, data)` of a little-endian
/// float32 C-order array, or why the bytes are not one.
pub fn read_npy_f32_shaped(bytes: &[u8]) -> std::result::Result<(Vec<usize>, Vec<f32>), String> {
    if bytes.len() < 10 || &bytes[..6] != b"\x93NUMPY" {
        return Err("not a .npy file (no \\x93NUMPY magic)".into());
    }
    let hlen = usize::from(u16::from_le_bytes([bytes[8], bytes[9]]));
    let header = bytes
        .get(10..10 + hlen)
        .and_then(|h| std::str::from_utf8(h).ok())
        .ok_or("header is cut short or not text")?;
    if !header.contains("'descr': '<f4'") || !header.contains("'fortran_order': False") {
        return Err(format!(
            "header {header:?} is not little-endian float32 in C order"
        ));
    }
    let shape: Vec<usize> = header
        .split("'shape': (")
        .nth(1)
        .and_then(|s| s.split(')').next())
        .ok_or("header has no shape")?
        .split(',')
        .filter(|s| !s.trim().is_empty())
        .map(|s| {
            s.trim()
                .parse()
                .map_err(|_| format!("shape entry {s:?} is not a number"))
        })
        .collect::<std::result::Result<_, _>>()?;
    let data: Vec<f32> = bytes[10 + hlen..]
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect();
    if data.len() != shape.iter().product::<usize>() || !(bytes.len() - 10 - hlen).is_multiple_of(4)
    {
        return Err(format!(
            "{} data bytes for shape {shape:?}",
            bytes.len() - 10 - hlen
        ));
    }
    Ok((shape, data))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn what_is_written_reads_back_and_bad_bytes_are_refused() {
        let bytes = npy_f32(&[1.0, 2.0, 3.0, 4.0, 5.0, 6.0], 2, 3);
        assert_eq!(
            read_npy_f32(&bytes).unwrap(),
            (2, 3, vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0])
        );
        assert!(
            read_npy_f32(&bytes[..bytes.len() - 4])
                .unwrap_err()
                .contains("data bytes")
        );
        assert!(read_npy_f32(b"PNG").unwrap_err().contains("magic"));
    }

    #[test]
    fn three_and_one_dimensional_arrays_read_back() {
        let data: Vec<f32> = (0..12).map(|v| v as f32).collect();
        let bytes = npy_f32_shaped(&data, &[2, 2, 3]);
        assert_eq!(read_npy_f32_shaped(&bytes).unwrap(), (vec![2, 2, 3], data));
        assert!(read_npy_f32(&bytes).unwrap_err().contains("not 2-D"));
        let one = npy_f32_shaped(&[1.0, 2.0], &[2]);
        let hlen = u16::from_le_bytes([one[8], one[9]]) as usize;
        assert!(
            std::str::from_utf8(&one[10..10 + hlen])
                .unwrap()
                .contains("'shape': (2,)")
        );
        assert_eq!(
            read_npy_f32_shaped(&one).unwrap(),
            (vec![2], vec![1.0, 2.0])
        );
    }

    #[test]
    fn header_is_aligned_and_parsable() {
        let bytes = npy_f32(&[1.0, 2.0, 3.0, 4.0, 5.0, 6.0], 2, 3);
        let hlen = u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
        assert_eq!((10 + hlen) % 64, 0);
        let header = std::str::from_utf8(&bytes[10..10 + hlen]).unwrap();
        assert!(header.starts_with("{'descr': '<f4', 'fortran_order': False, 'shape': (2, 3), }"));
        assert!(header.ends_with('\n'));
        let first = f32::from_le_bytes(bytes[10 + hlen..14 + hlen].try_into().unwrap());
        assert_eq!(first, 1.0);
        assert_eq!(bytes.len(), 10 + hlen + 24);
    }
}

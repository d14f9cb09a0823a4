//! Inspection images: PNG, JPEG and TIFF (8 and 16 bit). An image is decoded in
//! full to be accepted, so a truncated or damaged file is refused at ingest rather
//! than discovered by a job years later; EXIF gives the capture time when present.

use std::io::Cursor;
use std::path::Path;

use image::{ImageFormat, ImageReader};

use crate::{IngestError, Result};

/// What ingest learns of an image besides its bytes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ImageInfo {
    pub width: u32,
    pub height: u32,
    /// Bits per channel: 8 or 16.
    pub bit_depth: u8,
    pub media_type: &'static str,
    /// Seconds since the Unix epoch (UTC) of EXIF `DateTimeOriginal`, if any.
    pub captured_at: Option<i64>,
}

fn media_type(format: ImageFormat) -> Option<&'static str> {
    match format {
        ImageFormat::Png => Some("image/png"),
        ImageFormat::Jpeg => Some("image/jpeg"),
        ImageFormat::Tiff => Some("image/tiff"),
        _ => None,
    }
}

/// Validates the image `bytes` read from `path` and describes it.
pub fn inspect_image(path: &Path, bytes: &[u8]) -> Result<ImageInfo> {
    let bad = |reason: String| IngestError::invalid(path, "image", reason);
    let reader = ImageReader::new(Cursor::new(bytes))
        .with_guessed_format()
        .map_err(|e| bad(e.to_string()))?;
    let format = reader
        .format()
        .ok_or_else(|| bad("not a PNG, JPEG or TIFF file".into()))?;
    let media_type = media_type(format).ok_or_else(|| {
        bad(format!(
            "{format:?} images are not accepted; use PNG, JPEG or TIFF"
        ))
    })?;
    // The JPEG decoder fills a cut-off scan with grey instead of failing.
    if format == ImageFormat::Jpeg && !bytes.ends_with(&[0xFF, 0xD9]) {
        return Err(bad(
            "JPEG ends before its end-of-image marker (truncated)".into()
        ));
    }
    let decoded = reader
        .decode()
        .map_err(|e| bad(format!("does not decode: {e}")))?;
    let bit_depth = match decoded.color().bytes_per_pixel() / decoded.color().channel_count() {
        1 => 8,
        2 => 16,
        n => return Err(bad(format!("{}-bit channels are not accepted", n * 8))),
    };
    Ok(ImageInfo {
        width: decoded.width(),
        height: decoded.height(),
        bit_depth,
        media_type,
        captured_at: exif_capture_time(bytes),
    })
}

/// EXIF `DateTimeOriginal` (with `OffsetTimeOriginal` when present, else UTC).
fn exif_capture_time(bytes: &[u8]) -> Option<i64> {
    let exif = exif::Reader::new()
        .read_from_container(&mut Cursor::new(bytes))
        .ok()?;
    let field = exif.get_field(exif::Tag::DateTimeOriginal, exif::In::PRIMARY)?;
    let exif::Value::Ascii(ref parts) = field.value else {
        return None;
    };
    let mut t = exif::DateTime::from_ascii(parts.first()?).ok()?;
    if let Some(offset) = exif.get_field(exif::Tag::OffsetTimeOriginal, exif::In::PRIMARY)
        && let exif::Value::Ascii(ref o) = offset.value
        && let Some(o) = o.first()
    {
        let _ = t.parse_offset(o);
    }
    let date = chrono::NaiveDate::from_ymd_opt(t.year.into(), t.month.into(), t.day.into())?;
    let local = date.and_hms_opt(t.hour.into(), t.minute.into(), t.second.into())?;
    Some(local.and_utc().timestamp() - i64::from(t.offset.unwrap_or(0)) * 60)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn png(width: u32, height: u32) -> Vec<u8> {
        let img = image::RgbImage::from_fn(width, height, |x, y| image::Rgb([x as u8, y as u8, 7]));
        let mut out = Cursor::new(Vec::new());
        img.write_to(&mut out, ImageFormat::Png).unwrap();
        out.into_inner()
    }

    #[test]
    fn accepts_png_and_refuses_truncation() {
        let bytes = png(8, 6);
        let info = inspect_image(Path::new("a.png"), &bytes).unwrap();
        assert_eq!((info.width, info.height, info.bit_depth), (8, 6, 8));
        assert_eq!(info.media_type, "image/png");
        let err = inspect_image(Path::new("a.png"), &bytes[..bytes.len() / 2]).unwrap_err();
        assert!(err.to_string().starts_with("a.png: image:"), "{err}");
    }

    /// A JPEG with an EXIF APP1 segment holding `DateTimeOriginal` and its offset.
    fn jpeg_with_capture_time(when: &str, offset: &str) -> Vec<u8> {
        let rgb =
            image::RgbImage::from_fn(8, 8, |x, y| image::Rgb([x as u8 * 20, y as u8 * 20, 9]));
        let mut jpeg = Cursor::new(Vec::new());
        rgb.write_to(&mut jpeg, ImageFormat::Jpeg).unwrap();
        let jpeg = jpeg.into_inner();
        let ascii = |tag, text: &str| exif::Field {
            tag,
            ifd_num: exif::In::PRIMARY,
            value: exif::Value::Ascii(vec![text.as_bytes().to_vec()]),
        };
        let (taken, zone) = (
            ascii(exif::Tag::DateTimeOriginal, when),
            ascii(exif::Tag::OffsetTimeOriginal, offset),
        );
        let mut writer = exif::experimental::Writer::new();
        writer.push_field(&taken);
        writer.push_field(&zone);
        let mut tiff = Cursor::new(Vec::new());
        writer.write(&mut tiff, false).unwrap();
        let payload = [b"Exif\0\0".as_slice(), tiff.get_ref()].concat();
        let length = (payload.len() + 2) as u16;
        [
            &jpeg[..2],
            &[0xFF, 0xE1],
            &length.to_be_bytes(),
            &payload,
            &jpeg[2..],
        ]
        .concat()
    }

    #[test]
    fn exif_capture_time_with_its_offset() {
        let bytes = jpeg_with_capture_time("2027:04:01 10:30:00", "+02:00");
        let info = inspect_image(Path::new("c.jpg"), &bytes).unwrap();
        // 10:30 at UTC+2 is 08:30 UTC.
        let expected = chrono::NaiveDate::from_ymd_opt(2027, 4, 1)
            .and_then(|d| d.and_hms_opt(8, 30, 0))
            .map(|t| t.and_utc().timestamp());
        assert_eq!(info.captured_at, expected);
        assert_eq!(
            inspect_image(Path::new("p.png"), &png(4, 4))
                .unwrap()
                .captured_at,
            None
        );
    }

    #[test]
    fn sixteen_bit_tiff_and_truncated_jpeg() {
        let img = image::ImageBuffer::<image::Luma<u16>, _>::from_fn(4, 3, |x, _| {
            image::Luma([x as u16 * 1000])
        });
        let mut tiff = Cursor::new(Vec::new());
        img.write_to(&mut tiff, ImageFormat::Tiff).unwrap();
        let info = inspect_image(Path::new("t.tif"), tiff.get_ref()).unwrap();
        assert_eq!((info.bit_depth, info.media_type), (16, "image/tiff"));

        let rgb =
            image::RgbImage::from_fn(16, 16, |x, y| image::Rgb([x as u8 * 9, y as u8 * 9, 40]));
        let mut jpeg = Cursor::new(Vec::new());
        rgb.write_to(&mut jpeg, ImageFormat::Jpeg).unwrap();
        let jpeg = jpeg.into_inner();
        assert!(inspect_image(Path::new("j.jpg"), &jpeg).is_ok());
        let err = inspect_image(Path::new("j.jpg"), &jpeg[..jpeg.len() - 40]).unwrap_err();
        assert!(err.to_string().contains("truncated"), "{err}");
    }
}

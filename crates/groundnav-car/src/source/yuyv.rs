//! YUYV (YUV 4:2:2, V4L2 `YUYV`) frames to JPEG, for cameras that offer no MJPEG (feature
//! `v4l2`).
//!
//! The server decodes JPEG and PNG only (`groundnav_core::image_io::decode`), and a raw
//! 640 x 480 YUYV frame is 600 KiB against 30-60 KiB of JPEG, so the car encodes. The encoder is
//! `jpeg-encoder` (pure Rust, no dependencies: the car stays free of an image stack). YUYV is
//! already YCbCr, so no colour conversion is done: each pair of pixels' shared Cb and Cr is
//! given to both, the samples are stretched from the studio range of BT.601 video (Y 16-235,
//! Cb/Cr 16-240) to the full range JFIF expects, and the encoder subsamples chroma 4:2:2 again,
//! as the camera sent it.

/// JPEG quality used for YUYV frames (1-100).
pub const QUALITY: u8 = 85;

/// Why a YUYV frame could not be encoded.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum YuyvError {
    /// The buffer is shorter than `stride * height`, or the stride under `2 * width`.
    #[error("YUYV frame of {len} bytes is too short for {width}x{height} with stride {stride}")]
    Short {
        /// Bytes given.
        len: usize,
        /// Pixels per row.
        width: u32,
        /// Rows.
        height: u32,
        /// Bytes per row.
        stride: u32,
    },
    /// The width is odd, zero, or over JPEG's 65535.
    #[error("YUYV frame size {width}x{height} is not encodable (even width, 1..=65535)")]
    Size {
        /// Pixels per row.
        width: u32,
        /// Rows.
        height: u32,
    },
    /// The encoder failed.
    #[error("JPEG encoder: {0}")]
    Encode(String),
}

/// `n / d` rounded half away from zero (`d` > 0).
fn div_round(n: i32, d: i32) -> i32 {
    if n >= 0 {
        (n + d / 2) / d
    } else {
        (n - d / 2) / d
    }
}

/// Studio-range luma (16-235) to full range (0-255), rounded.
fn full_range_luma(y: u8) -> u8 {
    div_round((i32::from(y) - 16) * 255, 219).clamp(0, 255) as u8
}

/// Studio-range chroma (16-240 about 128) to full range (0-255), rounded.
fn full_range_chroma(c: u8) -> u8 {
    (div_round((i32::from(c) - 128) * 255, 224) + 128).clamp(0, 255) as u8
}

/// Interleaved full-range YCbCr (3 bytes a pixel) from a YUYV buffer whose rows are `stride`
/// bytes apart.
pub fn yuyv_to_ycbcr(
    yuyv: &[u8],
    width: u32,
    height: u32,
    stride: u32,
) -> Result<Vec<u8>, YuyvError> {
    if width == 0 || !width.is_multiple_of(2) || width > 65535 || height == 0 || height > 65535 {
        return Err(YuyvError::Size { width, height });
    }
    let short = || YuyvError::Short {
        len: yuyv.len(),
        width,
        height,
        stride,
    };
    let (w, h, stride) = (width as usize, height as usize, stride as usize);
    if stride < 2 * w {
        return Err(short());
    }
    // The last row needs only its pixels, not the padding after them.
    if yuyv.len() < stride * (h - 1) + 2 * w {
        return Err(short());
    }
    let mut out = Vec::with_capacity(w * h * 3);
    for row in 0..h {
        let line = &yuyv[row * stride..row * stride + 2 * w];
        for quad in line.chunks_exact(4) {
            let (y0, u, y1, v) = (quad[0], quad[1], quad[2], quad[3]);
            let (cb, cr) = (full_range_chroma(u), full_range_chroma(v));
            out.extend_from_slice(&[full_range_luma(y0), cb, cr, full_range_luma(y1), cb, cr]);
        }
    }
    Ok(out)
}

/// A JPEG of a YUYV frame (see the module doc).
pub fn yuyv_to_jpeg(
    yuyv: &[u8],
    width: u32,
    height: u32,
    stride: u32,
) -> Result<Vec<u8>, YuyvError> {
    let ycbcr = yuyv_to_ycbcr(yuyv, width, height, stride)?;
    let mut jpeg = Vec::with_capacity(ycbcr.len() / 10);
    let mut encoder = jpeg_encoder::Encoder::new(&mut jpeg, QUALITY);
    encoder.set_sampling_factor(jpeg_encoder::SamplingFactor::R_4_2_2);
    encoder
        .encode(
            &ycbcr,
            width as u16,
            height as u16,
            jpeg_encoder::ColorType::Ycbcr,
        )
        .map_err(|e| YuyvError::Encode(e.to_string()))?;
    Ok(jpeg)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn yuyv_pairs_share_their_chroma_and_are_stretched_to_full_range() {
        // One row of 4 pixels: black and white sharing neutral chroma, then two mid-grey
        // pixels with the chroma extremes; 2 bytes of row padding (stride 10).
        let row = [16, 128, 235, 128, 126, 16, 126, 240, 0xAA, 0xAA];
        let out = yuyv_to_ycbcr(&row, 4, 1, 10).unwrap();
        assert_eq!(
            out,
            vec![0, 128, 128, 255, 128, 128, 128, 0, 255, 128, 0, 255]
        );
    }

    #[test]
    fn bad_sizes_are_refused() {
        assert!(matches!(
            yuyv_to_ycbcr(&[0; 8], 3, 1, 8),
            Err(YuyvError::Size { .. })
        ));
        assert!(matches!(
            yuyv_to_ycbcr(&[0; 7], 4, 1, 8),
            Err(YuyvError::Short { .. })
        ));
        assert!(matches!(
            yuyv_to_ycbcr(&[0; 16], 4, 2, 6),
            Err(YuyvError::Short { .. })
        ));
        // Two rows with padding: the last row's padding may be missing.
        assert_eq!(yuyv_to_ycbcr(&[16; 18], 4, 2, 10).unwrap().len(), 24);
    }

    #[test]
    fn a_yuyv_frame_becomes_a_jpeg_of_its_size() {
        let (w, h) = (64u32, 48u32);
        let yuyv: Vec<u8> = (0..w * h * 2).map(|i| (i % 200 + 16) as u8).collect();
        let jpeg = yuyv_to_jpeg(&yuyv, w, h, 2 * w).unwrap();
        assert!(jpeg.starts_with(&[0xFF, 0xD8, 0xFF]) && jpeg.ends_with(&[0xFF, 0xD9]));
        // The frame header (SOF0) gives the height then the width.
        let sof = jpeg.windows(2).position(|p| p == [0xFF, 0xC0]).unwrap();
        let hw = &jpeg[sof + 5..sof + 9];
        assert_eq!(
            (
                u16::from_be_bytes([hw[0], hw[1]]),
                u16::from_be_bytes([hw[2], hw[3]])
            ),
            (48, 64)
        );
    }
}

//! Splitting an MJPEG byte stream (concatenated JPEG files, as `rpicam-vid --codec mjpeg -o -`
//! writes) into JPEG frames.
//!
//! A frame starts at an SOI marker (`FF D8`) and ends at its EOI (`FF D9`). Looking for `FF D9`
//! alone is not enough: an APP1 (EXIF) segment may carry a thumbnail JPEG with its own SOI and
//! EOI. So [`MjpegSplitter`] follows the JPEG structure (ITU-T T.81, annex B): marker segments
//! are skipped by their 16-bit length; after SOS the entropy-coded data runs until a marker
//! other than a stuffed `FF 00` or a restart marker `FF D0`..`FF D7`. Bytes before an SOI,
//! and a frame whose structure breaks (a non-marker where a marker must be, a segment length
//! under 2, a frame over the size cap), are dropped and counted; the splitter then looks for the
//! next SOI. It keeps its state between [`MjpegSplitter::push`] calls, so reads may end
//! anywhere, even inside a marker.

/// The default cap on one frame, bytes (16 MiB: far above a 4K JPEG).
pub const DEFAULT_MAX_FRAME_BYTES: usize = 16 << 20;

#[derive(Debug, Clone, Copy, PartialEq)]
enum State {
    /// Outside a frame; `prev_ff`: the last byte was `FF`.
    Seek { prev_ff: bool },
    /// Inside the header, a marker's `FF` must come next.
    MarkerStart,
    /// After a marker's `FF`: the marker code (or fill `FF`s).
    MarkerCode,
    /// The high byte of a segment's length.
    LenHigh { sos: bool },
    /// The low byte of a segment's length.
    LenLow { sos: bool, high: u8 },
    /// Inside a segment's payload.
    Payload { remaining: usize, sos: bool },
    /// Entropy-coded data; `prev_ff`: the last byte was `FF`.
    Entropy { prev_ff: bool },
}

/// Splits an MJPEG stream into JPEG frames; feed it bytes with [`push`](Self::push).
#[derive(Debug)]
pub struct MjpegSplitter {
    state: State,
    frame: Vec<u8>,
    /// The frame being read has passed an SOS (a JPEG without one is no image).
    scanned: bool,
    max_frame_bytes: usize,
    skipped_bytes: u64,
    broken_frames: u64,
}

impl Default for MjpegSplitter {
    fn default() -> Self {
        Self::new(DEFAULT_MAX_FRAME_BYTES)
    }
}

impl MjpegSplitter {
    /// A splitter that drops any frame longer than `max_frame_bytes`.
    pub fn new(max_frame_bytes: usize) -> Self {
        MjpegSplitter {
            state: State::Seek { prev_ff: false },
            frame: Vec::new(),
            scanned: false,
            max_frame_bytes: max_frame_bytes.max(4),
            skipped_bytes: 0,
            broken_frames: 0,
        }
    }

    /// Bytes dropped outside any frame (garbage before an SOI) so far.
    pub fn skipped_bytes(&self) -> u64 {
        self.skipped_bytes
    }

    /// Frames started and dropped because their structure broke or they outgrew the cap.
    pub fn broken_frames(&self) -> u64 {
        self.broken_frames
    }

    /// Feeds `bytes` and calls `on_frame` with each JPEG completed by them, in order.
    pub fn push(&mut self, bytes: &[u8], mut on_frame: impl FnMut(Vec<u8>)) {
        let mut i = 0;
        while i < bytes.len() {
            // Payloads are copied in one go rather than byte by byte.
            if let State::Payload { remaining, sos } = self.state {
                let n = remaining.min(bytes.len() - i);
                if !self.keep(&bytes[i..i + n]) {
                    i += n;
                    continue;
                }
                i += n;
                self.scanned |= sos && remaining == n;
                self.state = match remaining - n {
                    0 if sos => State::Entropy { prev_ff: false },
                    0 => State::MarkerStart,
                    r => State::Payload { remaining: r, sos },
                };
                continue;
            }
            let b = bytes[i];
            i += 1;
            if let Some(frame) = self.step(b) {
                on_frame(frame);
            }
        }
    }

    /// Appends to the frame; on outgrowing the cap drops it and resynchronises (false).
    fn keep(&mut self, bytes: &[u8]) -> bool {
        if self.frame.len() + bytes.len() > self.max_frame_bytes {
            self.broken();
            return false;
        }
        self.frame.extend_from_slice(bytes);
        true
    }

    fn broken(&mut self) {
        self.broken_frames += 1;
        self.frame.clear();
        self.state = State::Seek { prev_ff: false };
    }

    fn start_frame(&mut self) {
        self.frame.clear();
        self.frame.extend_from_slice(&[0xFF, 0xD8]);
        self.scanned = false;
        self.state = State::MarkerStart;
    }

    /// One byte (outside a payload); returns a frame when this byte ended one.
    fn step(&mut self, b: u8) -> Option<Vec<u8>> {
        match self.state {
            State::Seek { prev_ff } => {
                if prev_ff && b == 0xD8 {
                    // The FF before it was counted as skipped; it belongs to the frame.
                    self.skipped_bytes -= 1;
                    self.start_frame();
                } else {
                    self.skipped_bytes += 1;
                    self.state = State::Seek { prev_ff: b == 0xFF };
                }
                None
            }
            State::MarkerStart => {
                if b == 0xFF {
                    self.state = State::MarkerCode;
                    self.keep(&[b]);
                } else {
                    self.broken();
                    self.state = State::Seek { prev_ff: false };
                    self.skipped_bytes += 1;
                }
                None
            }
            State::MarkerCode => self.marker(b),
            State::LenHigh { sos } => {
                if self.keep(&[b]) {
                    self.state = State::LenLow { sos, high: b };
                }
                None
            }
            State::LenLow { sos, high } => {
                let len = usize::from(high) << 8 | usize::from(b);
                if len < 2 {
                    self.broken();
                } else if self.keep(&[b]) {
                    self.scanned |= sos && len == 2;
                    self.state = match len - 2 {
                        0 if sos => State::Entropy { prev_ff: false },
                        0 => State::MarkerStart,
                        remaining => State::Payload { remaining, sos },
                    };
                }
                None
            }
            State::Entropy { prev_ff } => {
                if prev_ff {
                    match b {
                        // A stuffed zero or a restart marker: still entropy-coded data.
                        0x00 | 0xD0..=0xD7 => {
                            if self.keep(&[b]) {
                                self.state = State::Entropy { prev_ff: false };
                            }
                            None
                        }
                        0xFF => {
                            self.keep(&[b]);
                            None
                        }
                        _ => self.marker(b),
                    }
                } else {
                    if self.keep(&[b]) {
                        self.state = State::Entropy { prev_ff: b == 0xFF };
                    }
                    None
                }
            }
            State::Payload { .. } => unreachable!("payloads are consumed in push"),
        }
    }

    /// A marker code after its `FF` (already kept).
    fn marker(&mut self, b: u8) -> Option<Vec<u8>> {
        match b {
            // Fill bytes before a marker code.
            0xFF => {
                self.keep(&[b]);
                self.state = State::MarkerCode;
                None
            }
            0xD9 => {
                if !self.scanned {
                    // SOI then EOI with no scan: a thumbnail's markers in garbage, not a frame.
                    self.broken();
                    return None;
                }
                if !self.keep(&[b]) {
                    return None;
                }
                self.state = State::Seek { prev_ff: false };
                Some(std::mem::take(&mut self.frame))
            }
            // An SOI where a marker should be: the previous frame broke off; this one starts.
            0xD8 => {
                self.broken_frames += 1;
                self.start_frame();
                None
            }
            // Markers without a length (TEM, RSTn).
            0x01 | 0xD0..=0xD7 => {
                if self.keep(&[b]) {
                    self.state = State::MarkerStart;
                }
                None
            }
            0x00 => {
                self.broken();
                None
            }
            _ => {
                if self.keep(&[b]) {
                    self.state = State::LenHigh { sos: b == 0xDA };
                }
                None
            }
        }
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A structurally complete JPEG: an APP1 segment holding a thumbnail's own SOI and EOI,
    /// a DQT, an SOS, entropy data with a stuffed `FF 00`, a restart marker and fill bytes,
    /// and the EOI. `tag` makes frames tell apart.
    pub(crate) fn frame(tag: u8) -> Vec<u8> {
        let mut f = vec![0xFF, 0xD8];
        let app1 = [b'E', b'x', b'i', b'f', 0, 0, 0xFF, 0xD8, 0xFF, 0xD9, tag];
        f.extend_from_slice(&[0xFF, 0xE1, 0, (app1.len() + 2) as u8]);
        f.extend_from_slice(&app1);
        f.extend_from_slice(&[0xFF, 0xDB, 0, 4, 1, 2]);
        f.extend_from_slice(&[0xFF, 0xDA, 0, 3, 9]);
        f.extend_from_slice(&[tag, 0x12, 0xFF, 0x00, 0x34, 0xFF, 0xD3, 0x56, 0xFF, 0xFF]);
        f.extend_from_slice(&[0xFF, 0xD9]);
        f
    }

    fn split(chunks: &[&[u8]], splitter: &mut MjpegSplitter) -> Vec<Vec<u8>> {
        let mut out = Vec::new();
        for c in chunks {
            splitter.push(c, |f| out.push(f));
        }
        out
    }

    #[test]
    fn frames_split_at_their_own_eoi_not_the_thumbnails() {
        let mut stream = Vec::new();
        stream.extend(frame(1));
        stream.extend(frame(2));
        let mut s = MjpegSplitter::default();
        let out = split(&[&stream], &mut s);
        assert_eq!(out, vec![frame(1), frame(2)]);
        assert_eq!((s.skipped_bytes(), s.broken_frames()), (0, 0));
    }

    #[test]
    fn every_split_point_gives_the_same_frames() {
        let mut stream = b"garbage\xFF\x00".to_vec();
        stream.extend(frame(1));
        stream.extend(b"\x00\xFFjunk");
        stream.extend(frame(2));
        for cut in 0..=stream.len() {
            let mut s = MjpegSplitter::default();
            let out = split(&[&stream[..cut], &stream[cut..]], &mut s);
            assert_eq!(out, vec![frame(1), frame(2)], "cut at {cut}");
            assert_eq!(s.skipped_bytes(), 9 + 6, "cut at {cut}");
        }
        // One byte at a time.
        let mut s = MjpegSplitter::default();
        let bytes: Vec<&[u8]> = stream.chunks(1).collect();
        assert_eq!(split(&bytes, &mut s), vec![frame(1), frame(2)]);
    }

    #[test]
    fn a_broken_frame_is_dropped_and_the_next_one_found() {
        // A frame cut off inside its entropy data (after `FF 00`), then a whole one: the new
        // SOI is a marker where entropy data ends, so the first is dropped.
        let mut stream = frame(1)[..32].to_vec();
        stream.extend(frame(2));
        // A frame whose header has a non-marker byte where a marker must be: dropped, and the
        // rest is garbage, in which the thumbnail's `FF D8 FF D9` is no frame either.
        let mut bad = frame(3);
        bad[2] = 0x00;
        stream.extend(bad);
        stream.extend(frame(4));
        let mut s = MjpegSplitter::default();
        assert_eq!(split(&[&stream], &mut s), vec![frame(2), frame(4)]);
        assert_eq!(s.broken_frames(), 3);
    }

    #[test]
    fn a_frame_over_the_cap_is_dropped() {
        let mut stream = frame(1);
        stream.extend(frame(2));
        let mut s = MjpegSplitter::new(frame(1).len() - 1);
        assert!(split(&[&stream], &mut s).is_empty());
        let mut s = MjpegSplitter::new(frame(1).len());
        assert_eq!(split(&[&stream], &mut s), vec![frame(1), frame(2)]);
    }

    #[test]
    fn a_real_encoded_jpeg_splits_whole() {
        let mut jpeg = Vec::new();
        let pixels: Vec<u8> = (0..32 * 24 * 3).map(|i| (i * 7 % 251) as u8).collect();
        jpeg_encoder::Encoder::new(&mut jpeg, 80)
            .encode(&pixels, 32, 24, jpeg_encoder::ColorType::Rgb)
            .unwrap();
        let mut stream = jpeg.clone();
        stream.extend(&jpeg);
        let mut s = MjpegSplitter::default();
        let bytes: Vec<&[u8]> = stream.chunks(7).collect();
        assert_eq!(split(&bytes, &mut s), vec![jpeg.clone(), jpeg]);
    }
}

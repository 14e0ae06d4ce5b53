//! JPEG encoding for the dataset's rgb images: libjpeg-turbo's TurboJPEG API when the system
//! has it (`libturbojpeg.so.0`, Debian `libturbojpeg0`; loaded at run time, so building simrig
//! needs no JPEG headers), otherwise the pure-Rust `jpeg-encoder`. Both write baseline JFIF with
//! 4:2:0 chroma, as Pillow (and so BlenderProc) does; libjpeg-turbo is ~3x faster here
//! (640×480 at q 95: ~1.3 ms against ~4 ms on one core), and it is the library Pillow itself
//! encodes with. Which one wrote a dataset goes into its manifest.

use std::ffi::{CStr, c_char, c_int, c_uchar, c_ulong, c_void};
use std::sync::OnceLock;

/// The encoder in use, for manifests and logs.
pub fn encoder_name() -> &'static str {
    if turbo().is_some() {
        "libjpeg-turbo (libturbojpeg.so.0)"
    } else {
        "jpeg-encoder 0.7 (pure Rust)"
    }
}

type InitFn = unsafe extern "C" fn() -> *mut c_void;
type CompressFn = unsafe extern "C" fn(
    *mut c_void,
    *const c_uchar,
    c_int,
    c_int,
    c_int,
    c_int,
    *mut *mut c_uchar,
    *mut c_ulong,
    c_int,
    c_int,
    c_int,
) -> c_int;
type DestroyFn = unsafe extern "C" fn(*mut c_void) -> c_int;
type FreeFn = unsafe extern "C" fn(*mut c_uchar);
type ErrorFn = unsafe extern "C" fn(*mut c_void) -> *mut c_char;

/// The TurboJPEG entry points simrig uses (stable since libjpeg-turbo 1.4).
struct TurboLib {
    init: InitFn,
    compress: CompressFn,
    destroy: DestroyFn,
    free: FreeFn,
    error: ErrorFn,
    /// Keeps the library mapped for the process's lifetime.
    _lib: libloading::Library,
}

const TJPF_RGB: c_int = 0;
const TJSAMP_420: c_int = 2;

/// The library, loaded once; `None` when the system lacks it or [`crate::settings`] asks for
/// the fallback.
fn turbo() -> Option<&'static TurboLib> {
    static LIB: OnceLock<Option<TurboLib>> = OnceLock::new();
    LIB.get_or_init(|| {
        if crate::settings::get().jpeg == crate::settings::JpegChoice::Rust {
            return None;
        }
        // SAFETY: loading libturbojpeg runs no initialisation code with preconditions, and the
        // symbols are read with the signatures turbojpeg.h declares.
        unsafe {
            let lib = libloading::Library::new("libturbojpeg.so.0").ok()?;
            let init = *lib.get::<InitFn>(b"tjInitCompress\0").ok()?;
            let compress = *lib.get::<CompressFn>(b"tjCompress2\0").ok()?;
            let destroy = *lib.get::<DestroyFn>(b"tjDestroy\0").ok()?;
            let free = *lib.get::<FreeFn>(b"tjFree\0").ok()?;
            let error = *lib.get::<ErrorFn>(b"tjGetErrorStr2\0").ok()?;
            Some(TurboLib {
                init,
                compress,
                destroy,
                free,
                error,
                _lib: lib,
            })
        }
    })
    .as_ref()
}

/// A JPEG encoder with its reusable state (one per thread).
pub struct JpegEncoder {
    turbo: Option<TurboState>,
}

struct TurboState {
    lib: &'static TurboLib,
    handle: *mut c_void,
    /// The output buffer TurboJPEG allocates and grows; reused between images.
    buf: *mut c_uchar,
    capacity: c_ulong,
}

// SAFETY: a TurboJPEG handle and its buffer may move between threads; they are used by one
// thread at a time (`&mut self`).
unsafe impl Send for TurboState {}

impl Drop for TurboState {
    fn drop(&mut self) {
        // SAFETY: `buf` came from TurboJPEG (or is null) and `handle` from tjInitCompress.
        unsafe {
            if !self.buf.is_null() {
                (self.lib.free)(self.buf);
            }
            (self.lib.destroy)(self.handle);
        }
    }
}

impl Default for JpegEncoder {
    fn default() -> Self {
        Self::new()
    }
}

impl JpegEncoder {
    /// An encoder using libjpeg-turbo when available.
    pub fn new() -> Self {
        let turbo = turbo().and_then(|lib| {
            // SAFETY: tjInitCompress has no preconditions; null means failure.
            let handle = unsafe { (lib.init)() };
            (!handle.is_null()).then_some(TurboState {
                lib,
                handle,
                buf: std::ptr::null_mut(),
                capacity: 0,
            })
        });
        Self { turbo }
    }

    /// The pure-Rust encoder, whatever the system has (for comparisons).
    pub fn pure_rust() -> Self {
        Self { turbo: None }
    }

    /// Whether this encoder uses libjpeg-turbo.
    pub fn is_turbo(&self) -> bool {
        self.turbo.is_some()
    }

    /// Encodes packed 8-bit RGB (`width·height·3` bytes) at `quality` (1–100), 4:2:0, into
    /// `out` (cleared first).
    pub fn encode_rgb(
        &mut self,
        rgb: &[u8],
        width: u32,
        height: u32,
        quality: u8,
        out: &mut Vec<u8>,
    ) -> Result<(), String> {
        if rgb.len() != width as usize * height as usize * 3
            || width == 0
            || height == 0
            || width > 65_535
            || height > 65_535
        {
            return Err(format!(
                "{} bytes is not a {width}×{height} RGB image",
                rgb.len()
            ));
        }
        out.clear();
        match &mut self.turbo {
            Some(t) => {
                let mut size = t.capacity;
                // SAFETY: `rgb` holds width·height·3 bytes (checked above) with rows of width·3
                // bytes; `t.buf` is null or a TurboJPEG buffer of `capacity` bytes, which
                // tjCompress2 may grow (it updates the pointer and size).
                let rc = unsafe {
                    (t.lib.compress)(
                        t.handle,
                        rgb.as_ptr(),
                        width as c_int,
                        0,
                        height as c_int,
                        TJPF_RGB,
                        &mut t.buf,
                        &mut size,
                        TJSAMP_420,
                        c_int::from(quality.clamp(1, 100)),
                        0,
                    )
                };
                if rc != 0 || t.buf.is_null() {
                    // SAFETY: tjGetErrorStr2 returns a NUL-terminated static or per-handle string.
                    let msg = unsafe { CStr::from_ptr((t.lib.error)(t.handle)) }
                        .to_string_lossy()
                        .into_owned();
                    return Err(format!("libjpeg-turbo: {msg}"));
                }
                t.capacity = t.capacity.max(size);
                // SAFETY: on success `buf` holds `size` bytes of JPEG.
                out.extend_from_slice(unsafe { std::slice::from_raw_parts(t.buf, size as usize) });
                Ok(())
            }
            None => {
                // jpeg-encoder's SIMD path; chroma at half resolution as libjpeg writes it
                // (jpeg-encoder would choose 4:4:4 above quality 90).
                let mut encoder = jpeg_encoder::Encoder::new(&mut *out, quality.clamp(1, 100));
                encoder.set_sampling_factor(jpeg_encoder::SamplingFactor::F_2_2);
                encoder
                    .encode(
                        rgb,
                        width as u16,
                        height as u16,
                        jpeg_encoder::ColorType::Rgb,
                    )
                    .map_err(|e| format!("jpeg-encoder: {e}"))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A picture with edges, gradients and noise: what a rendered part with sensor noise gives.
    fn picture(w: u32, h: u32) -> Vec<u8> {
        let mut s = 0x9E37_79B9_7F4A_7C15u64;
        let mut rgb = Vec::with_capacity((w * h * 3) as usize);
        for y in 0..h {
            for x in 0..w {
                s ^= s << 13;
                s ^= s >> 7;
                s ^= s << 17;
                let inside = (x as i32 - w as i32 / 2).pow(2) + (y as i32 - h as i32 / 2).pow(2)
                    < (h as i32 / 3).pow(2);
                let base = if inside {
                    [200.0, 150.0 + 0.2 * x as f64, 60.0]
                } else {
                    [240.0, 240.0, 240.0 - 0.1 * y as f64]
                };
                for c in base {
                    rgb.push((c + ((s >> 8) & 7) as f64 - 3.5).clamp(0.0, 255.0) as u8);
                }
            }
        }
        rgb
    }

    fn decode(jpg: &[u8]) -> (u32, u32, Vec<u8>, image::ColorType) {
        let img = image::load_from_memory_with_format(jpg, image::ImageFormat::Jpeg)
            .expect("a decodable JPEG");
        let ct = img.color();
        let rgb = img.to_rgb8();
        (rgb.width(), rgb.height(), rgb.into_raw(), ct)
    }

    fn mean_abs_error(a: &[u8], b: &[u8]) -> f64 {
        a.iter()
            .zip(b)
            .map(|(x, y)| (*x as f64 - *y as f64).abs())
            .sum::<f64>()
            / a.len() as f64
    }

    #[test]
    fn both_encoders_write_faithful_decodable_jpegs_that_are_deterministic() {
        let (w, h) = (96, 72);
        let rgb = picture(w, h);
        for mut enc in [JpegEncoder::new(), JpegEncoder::pure_rust()] {
            let (mut a, mut b) = (Vec::new(), Vec::new());
            enc.encode_rgb(&rgb, w, h, 95, &mut a).expect("encodes");
            // A second image through the same (reused) state, then the first again.
            enc.encode_rgb(&picture(w * 2, h * 2), w * 2, h * 2, 95, &mut b)
                .expect("encodes a larger image");
            enc.encode_rgb(&rgb, w, h, 95, &mut b).expect("encodes");
            assert_eq!(a, b, "same image, same bytes (turbo: {})", enc.is_turbo());
            let (dw, dh, back, ct) = decode(&a);
            assert_eq!((dw, dh, ct), (w, h, image::ColorType::Rgb8));
            let err = mean_abs_error(&rgb, &back);
            assert!(
                err < 4.0,
                "q 95 stays close to the source: mean error {err} (turbo: {})",
                enc.is_turbo()
            );
            // Lower quality is smaller and further off: the quality setting reaches the encoder.
            let mut low = Vec::new();
            enc.encode_rgb(&rgb, w, h, 30, &mut low).expect("encodes");
            assert!(
                low.len() < a.len() * 2 / 3,
                "q 30 {} bytes vs q 95 {}",
                low.len(),
                a.len()
            );
            assert!(mean_abs_error(&rgb, &decode(&low).2) > err);
        }
    }

    #[test]
    fn a_buffer_of_the_wrong_size_is_an_error() {
        let mut out = Vec::new();
        let err = JpegEncoder::new()
            .encode_rgb(&[0u8; 10], 4, 4, 95, &mut out)
            .expect_err("10 bytes is not 4×4 RGB");
        assert!(err.contains("4×4"), "{err}");
    }
}

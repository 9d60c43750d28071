//! A reader for X Window Dump (XWD, file version 7) images, the format `Xvfb -fbdir DIR` keeps
//! its screen in (`DIR/Xvfb_screen0`) and `xwd` writes, so a test can look at what an X client
//! such as rviz drew without an image library or a screenshot tool.
//!
//! Only what an Xvfb true-colour screen gives is read: ZPixmap, 24 or 32 bits per pixel, the
//! channel masks from the header. The header's own byte order is found from its version field
//! (Xvfb writes it in the host's order, `xwd` in big-endian); the pixels follow `byte_order`.
//! Every length is checked against the file before it is used: a truncated or foreign file is
//! an error naming the field, never a panic. Layout: X11's `XWDFile.h` (X.Org, MIT licence).

use std::fmt;

/// Size of the fixed header: 25 CARD32 fields.
const HEADER_LEN: usize = 100;
/// Largest width or height accepted, pixels: an X screen is at most 32767 on a side.
const MAX_SIDE: u32 = 32_767;

/// Why a buffer is not an XWD image this reader takes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum XwdError {
    /// Shorter than the header, or than what the header says follows it.
    Truncated {
        /// What was being read.
        what: &'static str,
        /// Bytes it needs, counted from the start of the file.
        need: usize,
        /// Bytes the file has.
        have: usize,
    },
    /// The version field (bytes 4..8) is 7 in neither byte order: not an XWD file.
    NotXwd {
        /// The field read as big-endian.
        version: u32,
    },
    /// A header field outside what this reader takes (named as in `XWDFile.h`).
    Unsupported {
        /// The header field.
        field: &'static str,
        /// Its value.
        value: u32,
    },
}

impl fmt::Display for XwdError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Truncated { what, need, have } => {
                write!(
                    f,
                    "XWD truncated in the {what}: needs {need} bytes, has {have}"
                )
            }
            Self::NotXwd { version } => write!(
                f,
                "not an XWD file: file_version (bytes 4..8) is {version:#x}, not 7"
            ),
            Self::Unsupported { field, value } => {
                write!(f, "XWD header field {field} = {value} is not supported")
            }
        }
    }
}

impl std::error::Error for XwdError {}

/// A decoded image: `width × height` pixels, row-major from the top left, as 8-bit RGB.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Image {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// `[r, g, b]` per pixel, `width * height` of them.
    pub pixels: Vec<[u8; 3]>,
}

impl Image {
    /// The pixel at column `x`, row `y` (both in range).
    pub fn at(&self, x: usize, y: usize) -> [u8; 3] {
        self.pixels[y * self.width + x]
    }
}

/// Where a channel sits in a pixel value, from its mask.
#[derive(Clone, Copy)]
struct Channel {
    shift: u32,
    max: u32,
}

impl Channel {
    fn of(mask: u32, field: &'static str) -> Result<Self, XwdError> {
        if mask == 0 {
            return Err(XwdError::Unsupported { field, value: 0 });
        }
        let shift = mask.trailing_zeros();
        let max = mask >> shift;
        // A mask must be one run of ones (e.g. 0xff0000), not a scattered bit pattern.
        if max & (max + 1) != 0 {
            return Err(XwdError::Unsupported { field, value: mask });
        }
        Ok(Self { shift, max })
    }

    fn get(self, v: u32) -> u8 {
        let c = (v >> self.shift) & self.max;
        // Scale to 8 bits (a 5- or 6-bit channel too), rounding.
        ((u64::from(c) * 255 + u64::from(self.max) / 2) / u64::from(self.max)) as u8
    }
}

/// Decodes an XWD image (see the module documentation for what is supported).
pub fn decode(bytes: &[u8]) -> Result<Image, XwdError> {
    let have = bytes.len();
    if have < HEADER_LEN {
        return Err(XwdError::Truncated {
            what: "header",
            need: HEADER_LEN,
            have,
        });
    }
    let be = |i: usize| u32::from_be_bytes(bytes[4 * i..4 * i + 4].try_into().unwrap());
    let le = |i: usize| u32::from_le_bytes(bytes[4 * i..4 * i + 4].try_into().unwrap());
    let field: &dyn Fn(usize) -> u32 = if be(1) == 7 {
        &be
    } else if le(1) == 7 {
        &le
    } else {
        return Err(XwdError::NotXwd { version: be(1) });
    };
    let check = |name: &'static str, v: u32, ok: bool| {
        if ok {
            Ok(v)
        } else {
            Err(XwdError::Unsupported {
                field: name,
                value: v,
            })
        }
    };
    let header_size = field(0);
    check(
        "header_size",
        header_size,
        header_size as usize >= HEADER_LEN,
    )?;
    let format = field(2);
    check("pixmap_format", format, format == 2)?; // ZPixmap
    let width = field(4);
    check("pixmap_width", width, (1..=MAX_SIDE).contains(&width))?;
    let height = field(5);
    check("pixmap_height", height, (1..=MAX_SIDE).contains(&height))?;
    let byte_order = field(7);
    check("byte_order", byte_order, byte_order <= 1)?;
    let bpp = field(11);
    check("bits_per_pixel", bpp, bpp == 24 || bpp == 32)?;
    let bytes_per_line = field(12);
    let px_bytes = bpp as usize / 8;
    check(
        "bytes_per_line",
        bytes_per_line,
        bytes_per_line as usize >= width as usize * px_bytes,
    )?;
    let red = Channel::of(field(14), "red_mask")?;
    let green = Channel::of(field(15), "green_mask")?;
    let blue = Channel::of(field(16), "blue_mask")?;
    let ncolors = field(19);
    check("ncolors", ncolors, ncolors <= 65_536)?;

    // Header (with the window name), then 12 bytes per colormap entry, then the rows.
    let start = header_size as usize + 12 * ncolors as usize;
    let (width, height, bpl) = (width as usize, height as usize, bytes_per_line as usize);
    let need = start + bpl * (height - 1) + width * px_bytes;
    if have < need {
        return Err(XwdError::Truncated {
            what: "pixel rows",
            need,
            have,
        });
    }
    let mut pixels = Vec::with_capacity(width * height);
    for y in 0..height {
        let row = &bytes[start + y * bpl..start + y * bpl + width * px_bytes];
        for p in row.chunks_exact(px_bytes) {
            let mut b = [0u8; 4];
            b[..px_bytes].copy_from_slice(p);
            let v = if byte_order == 0 {
                u32::from_le_bytes(b)
            } else if px_bytes == 4 {
                u32::from_be_bytes(b)
            } else {
                u32::from_be_bytes([0, b[0], b[1], b[2]])
            };
            pixels.push([red.get(v), green.get(v), blue.get(v)]);
        }
    }
    Ok(Image {
        width,
        height,
        pixels,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 3×2 image, 32 bpp, with the header in `header` order and pixels in `pixels` order.
    fn sample(header_be: bool, pixels_le: bool) -> Vec<u8> {
        let name = b"shot\0\0\0\0";
        let header_size = (HEADER_LEN + name.len()) as u32;
        let mut h = [0u32; 25];
        h[0] = header_size;
        h[1] = 7;
        h[2] = 2;
        h[3] = 24;
        h[4] = 3;
        h[5] = 2;
        h[7] = u32::from(!pixels_le);
        h[11] = 32;
        h[12] = 16; // padded: 4 pixels of room per row
        h[14] = 0xff0000;
        h[15] = 0x00ff00;
        h[16] = 0x0000ff;
        h[19] = 1;
        let mut out = Vec::new();
        for v in h {
            out.extend(if header_be {
                v.to_be_bytes()
            } else {
                v.to_le_bytes()
            });
        }
        out.extend(name);
        out.extend([0u8; 12]); // one colormap entry
        for y in 0..2u32 {
            for x in 0..4u32 {
                let v = (10 * x + y) << 16 | (100 + x) << 8 | (200 + y);
                out.extend(if pixels_le {
                    v.to_le_bytes()
                } else {
                    v.to_be_bytes()
                });
            }
        }
        out
    }

    #[test]
    fn reads_both_byte_orders_skipping_name_colormap_and_padding() {
        for (hbe, ple) in [(true, true), (false, true), (true, false)] {
            let img = decode(&sample(hbe, ple)).unwrap();
            assert_eq!((img.width, img.height), (3, 2));
            assert_eq!(img.at(0, 0), [0, 100, 200]);
            assert_eq!(img.at(2, 1), [21, 102, 201]);
        }
    }

    #[test]
    fn hostile_files_are_errors_naming_the_field() {
        let good = sample(true, true);
        // The last row's padding (one pixel's room) is not needed; its last pixel is.
        assert!(decode(&good[..good.len() - 4]).is_ok());
        for cut in [0, 50, 99, 100, good.len() - 5] {
            assert!(
                matches!(decode(&good[..cut]), Err(XwdError::Truncated { .. })),
                "cut at {cut}"
            );
        }
        let mut v = good.clone();
        v[7] = 6;
        assert!(matches!(decode(&v), Err(XwdError::NotXwd { .. })));
        let set = |i: usize, val: u32| {
            let mut v = good.clone();
            v[4 * i..4 * i + 4].copy_from_slice(&val.to_be_bytes());
            decode(&v).unwrap_err().to_string()
        };
        assert!(set(0, 10).contains("header_size"));
        assert!(set(0, u32::MAX).contains("truncated"));
        assert!(set(4, 0).contains("pixmap_width"));
        assert!(set(5, 40_000).contains("pixmap_height"));
        assert!(set(11, 16).contains("bits_per_pixel"));
        assert!(set(12, 4).contains("bytes_per_line"));
        assert!(set(14, 0xf0f0f0).contains("red_mask"));
        assert!(set(19, u32::MAX).contains("ncolors"));
    }
}

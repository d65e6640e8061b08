//! Text: the embedded font, and the pen that places every piece of text identically on
//! both backends (see [`Pen`]).

use std::sync::OnceLock;

use anyhow::Result;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::{LABEL_PX, NOTE, TITLE_PX};

/// The committed font file; `include_bytes!` gives it the `'static` lifetime plotters needs.
pub(crate) const FONT_BYTES: &[u8] = include_bytes!("../../assets/DejaVuSans.ttf");

/// Family name used for every piece of text. It is also written verbatim as the SVG
/// `font-family`, so it doubles as a CSS fallback list for viewers without DejaVu Sans.
pub(crate) const FONT: &str = "DejaVu Sans, sans-serif";

/// Vertical meaning of a text anchor point.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum VAlign {
    /// Top of the capital letters.
    Top,
    /// Half the capital height.
    Middle,
}

/// How one piece of text looks and where it hangs from its anchor point.
#[derive(Clone, Copy)]
pub(crate) struct TextSpec {
    pub(crate) size: f64,
    pub(crate) color: RGBColor,
    pub(crate) h: HPos,
    pub(crate) v: VAlign,
    /// Reads bottom to top (y-axis titles).
    pub(crate) rotated: bool,
}

impl TextSpec {
    pub(crate) fn new(size: f64, h: HPos, v: VAlign) -> Self {
        Self {
            size,
            color: BLACK,
            h,
            v,
            rotated: false,
        }
    }
}

/// Draws text identically placed on both backends.
///
/// SVG text is laid out by the viewer, so it is emitted as whole strings. For PNG, plotters
/// 0.3.7's ab_glyph renderer puts each glyph's ink box at the pen position, dropping the left
/// side bearing: letters jitter by a pixel or two ("con stant") and combining marks such as
/// the bar of V̄ land after their base letter. The PNG pen therefore draws glyph by glyph at
/// pen + bearing, with bearings read from the embedded font ([`FontMetrics`]).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Pen {
    pub(crate) per_glyph: bool,
}

impl Pen {
    pub(crate) fn text<DB: DrawingBackend>(
        self,
        area: &DrawingArea<DB, Shift>,
        text: &str,
        at: (i32, i32),
        spec: TextSpec,
    ) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        if text.is_empty() {
            return Ok(());
        }
        let m = FontMetrics::get();
        let font = FontDesc::new(FontFamily::Name(FONT), spec.size, FontStyle::Normal);
        let rotation = if spec.rotated {
            FontTransform::Rotate270
        } else {
            FontTransform::None
        };
        // Offsets are computed along the text (x) and across it (y, down) and then turned
        // into screen offsets; rotated text reads upwards.
        let place = |lx: i32, ly: i32| {
            if spec.rotated {
                (at.0 + ly, at.1 - lx)
            } else {
                (at.0 + lx, at.1 + ly)
            }
        };
        // The two backends size the em differently: SVG writes font-size = size / 1.24,
        // ab_glyph scales the font's ascent-to-descent height to `size`.
        let em = if self.per_glyph {
            spec.size * m.units_per_em / m.units_height
        } else {
            spec.size / 1.24
        };
        let cap = m.cap_height * em;
        let to_baseline = match spec.v {
            VAlign::Top => cap,
            VAlign::Middle => cap / 2.0,
        };

        if !self.per_glyph {
            // With VPos::Top the SVG backend sets dy = 0.76 em, i.e. the baseline sits
            // 0.76 em below the given point.
            let ly = (to_baseline - 0.76 * em).round() as i32;
            let style = font
                .color(&spec.color)
                .pos(Pos::new(spec.h, VPos::Top))
                .transform(rotation);
            area.draw(&Text::new(text, place(0, ly), style))?;
            return Ok(());
        }

        // Widths measured at 64× size give the pen position to 1/64 px: plotters truncates
        // layout widths to whole pixels, which would add its own jitter.
        const FINE: f64 = 64.0;
        let fine = FontDesc::new(FontFamily::Name(FONT), spec.size * FINE, FontStyle::Normal);
        let advance = |s: &str| -> Result<f64> { Ok(f64::from(fine.box_size(s)?.0) / FINE) };
        let width = advance(text)?;
        let x0 = match spec.h {
            HPos::Left => 0.0,
            HPos::Center => -width / 2.0,
            HPos::Right => -width,
        };
        // ab_glyph puts the baseline size / 2 below the point it draws at.
        let ly = (to_baseline - spec.size / 2.0).round() as i32;
        let px_per_unit = spec.size / m.units_height;
        let style = font.color(&spec.color).transform(rotation);
        let mut prev: Option<char> = None;
        for (i, c) in text.char_indices() {
            let glyph = &text[i..i + c.len_utf8()];
            // Pen position of this glyph including its kerning with the previous one.
            let pen = advance(&text[..i + glyph.len()])? - advance(glyph)?;
            let bearing = (f64::from(m.left_bearing(c)) * px_per_unit).floor() as i32;
            // DejaVu's combining marks sit just above lowercase letters; the font's own
            // (GPOS) lift over capitals is not applied by ab_glyph, so do it here.
            let lift = if is_combining(c) && prev.is_some_and(is_tall) {
                ((m.cap_height - m.x_height) * m.units_per_em * px_per_unit).round() as i32
            } else {
                0
            };
            let lx = (x0 + pen).round() as i32 + bearing;
            let drop = m.truncation_drop(c, spec.size);
            area.draw(&Text::new(
                glyph,
                place(lx, ly - lift - drop),
                style.clone(),
            ))?;
            if !is_combining(c) {
                prev = Some(c);
            }
        }
        Ok(())
    }

    /// Advance width of `text` in pixels at `size`.
    pub(crate) fn width(text: &str, size: f64) -> Result<i32> {
        let font = FontDesc::new(FontFamily::Name(FONT), size, FontStyle::Normal);
        Ok(i32::try_from(font.box_size(text)?.0).unwrap_or(i32::MAX))
    }
}

/// Combining diacritical marks (U+0300–U+036F), e.g. the overline of V̄.
pub(crate) fn is_combining(c: char) -> bool {
    ('\u{300}'..='\u{36f}').contains(&c)
}

/// Letters reaching cap height, over which combining marks must be lifted.
pub(crate) fn is_tall(c: char) -> bool {
    c.is_uppercase() || c.is_ascii_digit() || "bdfhklt".contains(c)
}

/// The few metrics of the embedded font the PNG pen needs (plotters does not expose them),
/// read with ttf-parser. Heights are fractions of the em.
#[derive(Debug)]
pub(crate) struct FontMetrics {
    pub(crate) units_per_em: f64,
    /// Ascender − descender: the height ab_glyph scales to the requested size.
    pub(crate) units_height: f64,
    pub(crate) cap_height: f64,
    pub(crate) x_height: f64,
    pub(crate) face: Option<ttf_parser::Face<'static>>,
}

impl FontMetrics {
    pub(crate) fn get() -> &'static FontMetrics {
        static METRICS: OnceLock<FontMetrics> = OnceLock::new();
        METRICS.get_or_init(|| {
            Self::parse(FONT_BYTES).unwrap_or(FontMetrics {
                // DejaVu Sans' values, so a broken font only loses the bearing correction.
                units_per_em: 2048.0,
                units_height: 2384.0,
                cap_height: 0.729,
                x_height: 0.547,
                face: None,
            })
        })
    }

    pub(crate) fn parse(font: &'static [u8]) -> Option<FontMetrics> {
        let face = ttf_parser::Face::parse(font, 0).ok()?;
        let units_per_em = f64::from(face.units_per_em());
        // DejaVu's OS/2 table predates sCapHeight/sxHeight, so measure the tops of H and x.
        let top = |c| {
            let g = face.glyph_index(c)?;
            Some(f64::from(face.glyph_bounding_box(g)?.y_max) / units_per_em)
        };
        Some(FontMetrics {
            units_per_em,
            units_height: f64::from(face.ascender()) - f64::from(face.descender()),
            cap_height: top('H')?,
            x_height: top('x')?,
            face: Some(face),
        })
    }

    /// Glyph index of `c`; 0 (`.notdef`) when unmapped.
    pub(crate) fn glyph(&self, c: char) -> u16 {
        self.face
            .as_ref()
            .and_then(|f| f.glyph_index(c))
            .map_or(0, |g| g.0)
    }

    /// The pixel by which ab_glyph draws `c` too low at `size` (0 or 1).
    ///
    /// ab_glyph places a glyph's top row at `trunc(size / 2 + top)`, `top` being the glyph's
    /// highest pixel row relative to the baseline (negative above it). Truncation rounds
    /// towards zero, so glyphs reaching above `size / 2` (digits, letters) land half a pixel
    /// low while short ones (`.`, `,`) land half a pixel high: at odd sizes a decimal point
    /// sat a whole pixel above the digits' baseline (`0·25`). Undoing the truncation of the
    /// glyphs it rounds up gives every glyph the same (floor) rounding.
    pub(crate) fn truncation_drop(&self, c: char, size: f64) -> i32 {
        let Some(face) = &self.face else { return 0 };
        let Some(bbox) = face.glyph_bounding_box(ttf_parser::GlyphId(self.glyph(c))) else {
            return 0;
        };
        // ab_glyph's own arithmetic, in f32: the scale maps ascender − descender to `size`.
        let size = size as f32;
        let scale = size / self.units_height as f32;
        let shift = size / 2.0 + (-f32::from(bbox.y_max) * scale).floor();
        i32::from(shift < 0.0 && shift.fract() != 0.0)
    }

    /// Left side bearing of `c` in font units (0 when unknown).
    pub(crate) fn left_bearing(&self, c: char) -> i16 {
        let Some(face) = &self.face else { return 0 };
        face.glyph_hor_side_bearing(ttf_parser::GlyphId(self.glyph(c)))
            .unwrap_or(0)
    }
}

/// Draws the figure title (and an optional subtitle) and returns the height they take.
pub(crate) fn draw_header<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    pen: Pen,
    title: &str,
    subtitle: &str,
) -> Result<u32>
where
    DB::ErrorType: 'static,
{
    let (width, _) = root.dim_in_pixel();
    let centre = i32::try_from(width / 2).unwrap_or(0);
    pen.text(
        root,
        title,
        (centre, 14),
        TextSpec::new(TITLE_PX, HPos::Center, VAlign::Top),
    )?;
    if subtitle.is_empty() {
        return Ok(header_height(subtitle));
    }
    let spec = TextSpec {
        color: NOTE,
        ..TextSpec::new(LABEL_PX, HPos::Center, VAlign::Top)
    };
    pen.text(root, subtitle, (centre, 44), spec)?;
    Ok(header_height(subtitle))
}

pub(crate) fn header_height(subtitle: &str) -> u32 {
    if subtitle.is_empty() { 44 } else { 66 }
}

/// Splits `label` at `_` into lines no wider than `max_px` (a single part may be wider);
/// the underscores stay at the line ends so the name still reads as one identifier.
pub(crate) fn wrap_label(label: &str, max_px: i32) -> Result<String> {
    if Pen::width(label, LABEL_PX)? <= max_px {
        return Ok(label.to_owned());
    }
    let parts: Vec<String> = {
        let pieces: Vec<&str> = label.split('_').collect();
        let last = pieces.len().saturating_sub(1);
        pieces
            .iter()
            .enumerate()
            .map(|(i, p)| {
                if i < last {
                    format!("{p}_")
                } else {
                    (*p).to_owned()
                }
            })
            .collect()
    };
    let mut lines: Vec<String> = Vec::new();
    for part in parts {
        match lines.last_mut() {
            Some(line) if Pen::width(&format!("{line}{part}"), LABEL_PX)? <= max_px => {
                line.push_str(&part);
            }
            _ => lines.push(part),
        }
    }
    Ok(lines.join("\n"))
}

//! The animation: frames drawn in parallel batches, mapped to the fixed palette by direct
//! index, and LZW-encoded in order.

use super::*;

/// The fixed palette: white, greys, and each figure colour blended with white at several
/// strengths (antialiased edges and the translucent trails land on these).
pub(super) fn palette() -> Vec<RGBColor> {
    let mut p = vec![WHITE, RGBColor(248, 248, 248)];
    for g in [0u8, 40, 60, 90, 120, 150, 180, 205, 225, 240] {
        p.push(RGBColor(g, g, g));
    }
    let base = [AGENT, ATTACKED, SPOOFED, GHOST, DESIRED, MARKER];
    for c in base {
        for a in [1.0, 0.8, 0.6, 0.45, 0.3, 0.15] {
            let mix = |v: u8| (f64::from(v) * a + 248.0 * (1.0 - a)).round() as u8;
            p.push(RGBColor(mix(c.0), mix(c.1), mix(c.2)));
        }
    }
    p
}

/// Maps RGB pixels to the nearest palette entry, through a table over all 2²⁴ colours filled
/// on first sight (one load per pixel; the table's pages are touched only for the few
/// colours a frame contains). Runs of one colour, most of a frame, cost a comparison.
pub(super) struct Quantizer {
    pub(super) palette: Vec<RGBColor>,
    /// Palette index per colour `r << 16 | g << 8 | b`, [`Quantizer::UNSEEN`] until seen.
    pub(super) table: Vec<u8>,
}

impl Quantizer {
    /// Marks a colour not looked up yet (palettes hold fewer than 128 entries).
    const UNSEEN: u8 = u8::MAX;

    pub(super) fn new(palette: Vec<RGBColor>) -> Self {
        Self {
            palette,
            table: vec![Self::UNSEEN; 1 << 24],
        }
    }

    pub(super) fn index(&mut self, px: [u8; 3]) -> u8 {
        let key = (usize::from(px[0]) << 16) | (usize::from(px[1]) << 8) | usize::from(px[2]);
        let slot = self.table[key];
        if slot != Self::UNSEEN {
            return slot;
        }
        let d = |c: &RGBColor| {
            let dr = i32::from(c.0) - i32::from(px[0]);
            let dg = i32::from(c.1) - i32::from(px[1]);
            let db = i32::from(c.2) - i32::from(px[2]);
            dr * dr + dg * dg + db * db
        };
        let best = (0..self.palette.len())
            .min_by_key(|&i| d(&self.palette[i]))
            .unwrap_or(0);
        let best = u8::try_from(best).unwrap_or(0);
        self.table[key] = best;
        best
    }

    /// Palette indices of an RGB buffer, into `out` (cleared first).
    pub(super) fn indices(&mut self, rgb: &[u8], out: &mut Vec<u8>) {
        out.clear();
        out.reserve(rgb.len() / 3);
        let mut last: Option<([u8; 3], u8)> = None;
        for p in rgb.chunks_exact(3) {
            let px = [p[0], p[1], p[2]];
            let i = match last {
                Some((c, i)) if c == px => i,
                _ => {
                    let i = self.index(px);
                    last = Some((px, i));
                    i
                }
            };
            out.push(i);
        }
    }
}

thread_local! {
    /// One quantiser per thread: its table depends only on the fixed palette, so every
    /// thread maps a colour to the same index.
    static QUANTIZER: std::cell::RefCell<Option<Quantizer>> =
        const { std::cell::RefCell::new(None) };
}

/// Frames drawn, quantised and compressed together (in parallel) before they are written in
/// order; bounds the memory to a few frames' indices.
pub(super) const GIF_BATCH: usize = 16;

/// Frame `f` of `scene` as palette indices.
pub(super) fn frame_indices(
    scene: &Scene,
    f: usize,
    ranges: &[Ranges],
    (w, h): (u32, u32),
) -> Result<Vec<u8>> {
    let mut rgb = vec![0u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
        draw_frame(&root, scene, f, ranges)?;
        root.present()?;
    }
    let mut indices = Vec::new();
    QUANTIZER.with(|q| {
        q.borrow_mut()
            .get_or_insert_with(|| Quantizer::new(palette()))
            .indices(&rgb, &mut indices);
    });
    Ok(indices)
}

/// Writes the animation of `scene` to `path`; returns the number of frames.
///
/// Frames are drawn, quantised and LZW-compressed in parallel, `GIF_BATCH` at a time, and
/// written in order: the file's bytes do not depend on the thread count.
pub fn gif(path: &Path, scene: &Scene) -> Result<usize> {
    use rayon::prelude::*;

    plot::ensure_font()?;
    let (w, h) = GIF_SIZE;
    let (w16, h16) = (u16::try_from(w)?, u16::try_from(h)?);
    let frames = scene.frames();
    anyhow::ensure!(frames > 0, "no recorded frames to animate");
    let ranges = scene.panel_ranges();

    let palette = palette();
    anyhow::ensure!(palette.len() < 128, "palette too large");
    let transparent = u8::try_from(palette.len()).context("palette too large")?;
    // A GIF palette has a power-of-two size; the spare entries (one is the transparent
    // index) are white.
    let mut table: Vec<u8> = palette.iter().flat_map(|c| [c.0, c.1, c.2]).collect();
    table.resize(3 * 128, 255);

    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("creating directory {}", dir.display()))?;
    }
    let file =
        std::fs::File::create(path).with_context(|| format!("creating {}", path.display()))?;
    let mut encoder = gif::Encoder::new(std::io::BufWriter::new(file), w16, h16, &table)?;
    encoder.set_repeat(gif::Repeat::Infinite)?;

    let mut previous: Option<Vec<u8>> = None;
    for start in (0..frames).step_by(GIF_BATCH) {
        let batch: Vec<usize> = (start..frames.min(start + GIF_BATCH)).collect();
        let indices = batch
            .par_iter()
            .map(|&f| frame_indices(scene, f, &ranges, (w, h)))
            .collect::<Result<Vec<_>>>()?;
        // Unchanged pixels become transparent: the previous frame shows through.
        let encoded: Vec<gif::Frame<'static>> = batch
            .par_iter()
            .enumerate()
            .map(|(b, &f)| {
                let before = if b == 0 {
                    previous.as_ref()
                } else {
                    Some(&indices[b - 1])
                };
                let now = &indices[b];
                let pixels: Vec<u8> = match before {
                    Some(prev) => now
                        .iter()
                        .zip(prev)
                        .map(|(&i, &p)| if i == p { transparent } else { i })
                        .collect(),
                    None => now.clone(),
                };
                let mut frame = gif::Frame::from_indexed_pixels(
                    w16,
                    h16,
                    pixels,
                    before.is_some().then_some(transparent),
                );
                frame.dispose = gif::DisposalMethod::Keep;
                frame.delay = if f + 1 == frames { HOLD_CS } else { DELAY_CS };
                frame.make_lzw_pre_encoded();
                frame
            })
            .collect();
        for frame in &encoded {
            encoder.write_lzw_pre_encoded_frame(frame)?;
        }
        previous = indices.into_iter().last();
    }
    encoder.into_inner()?;
    Ok(frames)
}

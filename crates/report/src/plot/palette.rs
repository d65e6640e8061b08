//! The colours: Okabe–Ito's colour-blind-safe palette for series, greys for references,
//! markers and notes.

use plotters::style::RGBColor;

/// Okabe & Ito's colour-blind-safe palette (black moved last, yellow left out: it vanishes on
/// white), then darker colours (from Paul Tol's schemes) that stay apart from those seven, for
/// figures with more series: a method keeps its slot in every figure, so any two may meet.
pub(crate) const PALETTE: [RGBColor; 12] = [
    RGBColor(0, 114, 178),   // blue
    RGBColor(213, 94, 0),    // vermillion
    RGBColor(0, 158, 115),   // bluish green
    RGBColor(204, 121, 167), // reddish purple
    RGBColor(230, 159, 0),   // orange
    RGBColor(86, 180, 233),  // sky blue
    RGBColor(0, 0, 0),       // black
    RGBColor(51, 34, 136),   // indigo
    RGBColor(153, 153, 51),  // olive
    RGBColor(136, 34, 85),   // wine
    RGBColor(17, 119, 51),   // dark green
    RGBColor(120, 70, 20),   // brown
];

/// Colour of reference curves (drawn dashed in every panel).
pub(crate) const REFERENCE: RGBColor = RGBColor(120, 120, 120);
/// Colour of the IQR bar and whiskers inside violins.
pub(crate) const INNER: RGBColor = RGBColor(51, 51, 51);
/// Colour of vertical markers, reference lines and their labels.
pub(crate) const MARKER: RGBColor = RGBColor(60, 60, 60);
/// Colour of subtitles and notes.
pub(crate) const NOTE: RGBColor = RGBColor(90, 90, 90);

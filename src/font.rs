//! The shipped font (DejaVu Sans), registered once as plotters' `sans-serif`
//! for every figure the tool draws (the scene's top view, the reports).

use std::sync::Once;

use plotters::style::FontStyle;

static FONT: Once = Once::new();
static FONT_BYTES: &[u8] = include_bytes!("../assets/fonts/DejaVuSans.ttf");

/// The shipped font did not load.
#[derive(Debug, thiserror::Error)]
#[error("the shipped font assets/fonts/DejaVuSans.ttf is not a valid font")]
pub struct FontError;

/// Registers the shipped DejaVu Sans as plotters' `sans-serif` (once).
pub fn register() -> Result<(), FontError> {
    let mut ok = true;
    FONT.call_once(|| {
        ok = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT_BYTES).is_ok();
    });
    if ok {
        Ok(())
    } else {
        Err(FontError)
    }
}

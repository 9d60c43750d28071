//! Reports and plots written by the study commands: Markdown tables ([`markdown`]) and SVG
//! figures ([`plot`]) — the per-trial error-band figure of the paper's Fig. 4 and a scatter
//! plot, shared by the prediction and closed-loop studies.

pub mod markdown;
pub mod plot;

//! Reports and plots (Markdown tables, SVG figures) written by the study commands.

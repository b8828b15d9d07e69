//! Reports: dependency-free charts (line, scatter, grouped bar, heat map) written as SVG and PNG
//! for `mazerl sweep summary` and `mazerl paper`. See [`plot`] for an example.

mod axis;
mod bar;
mod canvas;
mod font;
mod heatmap;
mod layout;
pub mod plot;
mod scene;

pub use canvas::xml_escape;
pub use plot::{
    BarChart, BarGroup, Chart, Heatmap, Legend, LineChart, ScatterChart, ScatterSeries, Series,
    DEFAULT_HEIGHT, DEFAULT_WIDTH,
};
pub use scene::{Anchor, Prim, Rgb, Scene, PALETTE};

//! `mazerl._core`, the compiled half of the `mazerl` Python package (the Python half is
//! `python/mazerl/`): mazes, the vector environment's core, the learners and sweeps.

use pyo3::prelude::*;

mod errors;
mod interrupt;
mod learners;
mod maze;
mod optimize;
mod sweeps;
mod venv;

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    maze::register(m)?;
    m.add_class::<venv::VecCore>()?;
    m.add_function(wrap_pyfunction!(learners::train_q, m)?)?;
    m.add_function(wrap_pyfunction!(learners::train_dqn, m)?)?;
    m.add_function(wrap_pyfunction!(optimize::train_batch, m)?)?;
    m.add_function(wrap_pyfunction!(optimize::metric_directions, m)?)?;
    m.add_function(wrap_pyfunction!(optimize::setting_keys, m)?)?;
    m.add_function(wrap_pyfunction!(sweeps::sweep_run, m)?)?;
    m.add_function(wrap_pyfunction!(sweeps::sweep_summary, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}

//! `quadcore._quadcore`: the compiled part of the `quadcore` Python package
//! (python/quadcore/ holds the rest): the core's robot model and dynamics,
//! gait plans with their verdicts, the closed loop in the plant, and the
//! gait search. Bad input raises `ValueError` with the core's message.

mod convert;
mod robot;
mod search;
mod walk;

use pyo3::prelude::*;

#[pymodule]
#[pyo3(name = "_quadcore")]
fn quadcore_module(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<robot::Robot>()?;
    m.add_function(wrap_pyfunction!(walk::gait_presets, m)?)?;
    m.add_function(wrap_pyfunction!(walk::gait, m)?)?;
    m.add_function(wrap_pyfunction!(walk::plan, m)?)?;
    m.add_function(wrap_pyfunction!(walk::verdict, m)?)?;
    m.add_function(wrap_pyfunction!(walk::simulate, m)?)?;
    m.add_class::<search::Search>()?;
    m.add_class::<search::Variant>()?;
    m.add_function(wrap_pyfunction!(search::evaluation_settings, m)?)?;
    m.add_function(wrap_pyfunction!(search::evaluate_variant, m)?)?;
    m.add(
        "DEFAULT_ROBOT_URDF",
        quadcore::model::default_robot::DEFAULT_ROBOT_URDF,
    )?;
    m.add(
        "DEFAULT_STANDING_JOINTS",
        quadcore::model::default_robot::DEFAULT_STANDING_JOINTS.to_vec(),
    )?;
    Ok(())
}

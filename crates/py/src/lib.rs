//! `deckland._deckland`, the native half of the `deckland` Python package: scenarios (built-in,
//! from a file, with overrides), whole landings, the step API with the state between steps
//! as NumPy arrays and an externally flown mode (commands set between steps, or a Python
//! controller called at each control tick), and campaigns run one run at a time with the
//! CLI's output files. Frames and units are the simulator's: world NED, body FRD, SI units, times
//! in seconds at the boundary (nanoseconds inside).
//!
//! Errors are Python exceptions carrying the CLI's messages: `ValueError` for bad input (a
//! scenario, an override, a command), `RuntimeError` for a failure of the simulation itself.

use std::path::PathBuf;
use std::sync::Arc;

use numpy::PyArray1;
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use deckland_flight::Command;
use deckland_sim::ScenarioSource;
use nalgebra::{UnitQuaternion, Vector3};

/// Where a scenario comes from: a built-in or a file, or one run of a campaign.
#[derive(Clone)]
enum Origin {
    Source(ScenarioSource),
    CampaignRun {
        campaign: Arc<deckland_sim::campaign::Campaign>,
        draw: deckland_sim::campaign::RunDraw,
    },
}

/// A scenario's text: where it comes from and the overrides applied to it, as `--set` takes
/// them (after a campaign run's own); the validated scenario beside it.
#[pyclass(frozen, module = "deckland._deckland")]
struct Scenario {
    origin: Origin,
    overrides: Vec<String>,
    inner: deckland_sim::Scenario,
}

fn value_error(error: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(error.to_string())
}

/// A Python value as a TOML literal, for `--set KEY=VALUE`.
fn toml_literal(value: &Bound<'_, PyAny>) -> PyResult<String> {
    // bool first: it is an int to Python.
    if let Ok(b) = value.cast::<pyo3::types::PyBool>() {
        return Ok(b.is_true().to_string());
    }
    if let Ok(i) = value.extract::<i64>() {
        return Ok(i.to_string());
    }
    if let Ok(f) = value.extract::<f64>() {
        return Ok(if f.is_nan() {
            "nan".to_string()
        } else if f.is_infinite() {
            if f > 0.0 { "inf" } else { "-inf" }.to_string()
        } else {
            format!("{f:?}")
        });
    }
    if let Ok(s) = value.extract::<String>() {
        return Ok(toml::Value::String(s).to_string());
    }
    if let Ok(list) = value.cast::<PyList>() {
        let items: PyResult<Vec<String>> = list.iter().map(|v| toml_literal(&v)).collect();
        return Ok(format!("[{}]", items?.join(", ")));
    }
    Err(value_error(format!(
        "an override's value must be a bool, a number, a string or a list of them, not {}",
        value.get_type().name()?
    )))
}

#[pymethods]
impl Scenario {
    /// A built-in scenario by name (`deckland scenarios` lists them).
    #[staticmethod]
    fn builtin(name: &str) -> PyResult<Self> {
        let source = ScenarioSource::resolve(Some(name)).map_err(value_error)?;
        if matches!(source, ScenarioSource::File(_)) {
            return Err(value_error(format!(
                "`{name}` is a file; use Scenario.from_file for files"
            )));
        }
        Self::load(Origin::Source(source), Vec::new())
    }

    /// A scenario file (TOML; files it names are found relative to it).
    #[staticmethod]
    fn from_file(path: PathBuf) -> PyResult<Self> {
        if !path.is_file() {
            return Err(value_error(format!("{}: no such file", path.display())));
        }
        Self::load(Origin::Source(ScenarioSource::File(path)), Vec::new())
    }

    /// This scenario with `overrides` applied: dotted keys and values, as `--set` takes them
    /// (`{"controller.k3_mps": 21, "vehicle.actuators": "ideal"}`).
    fn with_overrides(&self, overrides: &Bound<'_, PyDict>) -> PyResult<Self> {
        let mut all = self.overrides.clone();
        for (key, value) in overrides.iter() {
            let key: String = key
                .extract()
                .map_err(|_| value_error("override keys must be strings"))?;
            all.push(format!("{key}={}", toml_literal(&value)?));
        }
        Self::load(self.origin.clone(), all)
    }

    /// The scenario's name.
    #[getter]
    fn name(&self) -> String {
        self.inner.name.clone()
    }

    /// The overrides applied, as `--set` arguments (a campaign run's first: its fixed ones,
    /// its seed and its draws).
    #[getter]
    fn overrides(&self) -> Vec<String> {
        match &self.origin {
            Origin::Source(_) => self.overrides.clone(),
            Origin::CampaignRun { campaign, draw } => {
                let mut all = campaign.overrides(draw);
                all.extend_from_slice(&self.overrides);
                all
            }
        }
    }

    /// The landing law's gains: `k1_mps2`, `k2_s`, `k3_mps`, `w_d_per_s`.
    #[getter]
    fn gains<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let g = &self.inner.gains;
        let dict = PyDict::new(py);
        dict.set_item("k1_mps2", g.k1_mps2)?;
        dict.set_item("k2_s", g.k2_s)?;
        dict.set_item("k3_mps", g.k3_mps)?;
        dict.set_item("w_d_per_s", g.w_d_per_s)?;
        Ok(dict)
    }

    /// The height above the deck at which the scenario's stack cuts the motors (m), or None
    /// when it cuts on the contact felt by the IMU.
    #[getter]
    fn cut_height_m(&self) -> Option<f64> {
        cut_height_m(&self.inner)
    }

    fn __repr__(&self) -> String {
        format!(
            "Scenario({:?}, overrides={:?})",
            self.inner.name, self.overrides
        )
    }
}

impl Scenario {
    fn load(origin: Origin, overrides: Vec<String>) -> PyResult<Self> {
        let inner = match &origin {
            Origin::Source(source) => source.load(&overrides).map_err(value_error)?,
            Origin::CampaignRun { campaign, draw } => campaign
                .scenario_with(draw, &overrides)
                .map_err(value_error)?,
        };
        Ok(Self {
            origin,
            overrides,
            inner,
        })
    }
}

fn cut_height_m(scenario: &deckland_sim::Scenario) -> Option<f64> {
    deckland_sim::flight_config(scenario)
        .contact_touchdown
        .is_none()
        .then_some(scenario.d_cut_m)
}

/// serde's JSON of `value` as Python objects (dicts, lists, floats; NaN is None).
fn to_python<'py>(py: Python<'py>, value: &impl serde::Serialize) -> PyResult<Bound<'py, PyAny>> {
    let text = serde_json::to_string(value).map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
    py.import("json")?.call_method1("loads", (text,))
}

/// The telemetry rows as columns: name → float64 array (NaN where a row has none).
fn columns<'py>(
    py: Python<'py>,
    records: &[deckland_sim::TelemetryRecord],
) -> PyResult<Bound<'py, PyDict>> {
    let mut names: Vec<String> = Vec::new();
    let mut values: Vec<Vec<f64>> = Vec::new();
    for (row, record) in records.iter().enumerate() {
        let serde_json::Value::Object(fields) =
            serde_json::to_value(record).map_err(|e| PyRuntimeError::new_err(e.to_string()))?
        else {
            continue;
        };
        for (name, value) in fields {
            let number = match value {
                serde_json::Value::Number(n) => n.as_f64(),
                // serde writes NaN as null.
                serde_json::Value::Null => Some(f64::NAN),
                _ => None,
            };
            let Some(number) = number else { continue };
            let column = match names.iter().position(|n| *n == name) {
                Some(i) => i,
                None => {
                    names.push(name);
                    values.push(vec![f64::NAN; row]);
                    names.len() - 1
                }
            };
            values[column].push(number);
        }
    }
    let dict = PyDict::new(py);
    for (name, column) in names.iter().zip(values) {
        dict.set_item(name, PyArray1::from_vec(py, column))?;
    }
    Ok(dict)
}

/// Runs `scenario` to its end: `(summary, trajectory)`, the summary as `summary.json` has it
/// and the trajectory as `trajectory.csv`'s columns.
#[pyfunction]
fn land<'py>(
    py: Python<'py>,
    scenario: &Scenario,
) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyDict>)> {
    let inner = scenario.inner.clone();
    let started = std::time::Instant::now();
    let result = py
        .detach(|| deckland_sim::Simulation::new(&inner).map(deckland_sim::Simulation::run))
        .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
    let summary = deckland_sim::RunSummary::new(&inner, &result, started.elapsed().as_secs_f64());
    Ok((to_python(py, &summary)?, columns(py, &result.records)?))
}

/// A simulation advanced one physics step at a time.
#[pyclass(unsendable, module = "deckland._deckland")]
struct Simulation {
    sim: deckland_sim::Simulation,
    external: bool,
    /// Whether the camera's frames are kept (the latest one) for `camera_frame`.
    frames: bool,
    running: bool,
    /// The latest camera frame, H × W × 3, its pixels moved into NumPy (not copied).
    latest_frame: Option<(f64, Py<numpy::PyArray3<u8>>)>,
}

fn vector<'py>(py: Python<'py>, v: &Vector3<f64>) -> Bound<'py, PyArray1<f64>> {
    PyArray1::from_slice(py, &[v.x, v.y, v.z])
}

/// A rotation as its unit quaternion's (w, x, y, z).
fn wxyz<'py>(py: Python<'py>, rotation: &UnitQuaternion<f64>) -> Bound<'py, PyArray1<f64>> {
    let q = rotation.quaternion();
    PyArray1::from_slice(py, &[q.w, q.i, q.j, q.k])
}

#[pymethods]
impl Simulation {
    /// A simulation of `scenario` at its start; with `external=True` the built-in law does not
    /// fly: each control tick flies the acceleration last given to `set_acceleration`.
    /// With `frames=True` the camera's frames are kept for `camera_frame` (rendered at the
    /// camera's rate even when the scenario's measurement is not the camera).
    #[new]
    #[pyo3(signature = (scenario, external = false, frames = false))]
    fn new(scenario: &Scenario, external: bool, frames: bool) -> PyResult<Self> {
        let sim = if external {
            deckland_sim::Simulation::externally_flown(&scenario.inner)
        } else if frames {
            deckland_sim::Simulation::recording(&scenario.inner)
        } else {
            deckland_sim::Simulation::new(&scenario.inner)
        }
        .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
        Ok(Self {
            sim,
            external,
            frames,
            running: true,
            latest_frame: None,
        })
    }

    /// One physics step; `False` once the run has ended (touchdown, crash or timeout).
    /// Stepping an ended run is an error. With `controller` (needs `external=True`), a step
    /// that is a control tick calls `controller(tick)` (see `run_until`).
    #[pyo3(signature = (controller = None))]
    fn step(&mut self, py: Python<'_>, controller: Option<Bound<'_, PyAny>>) -> PyResult<bool> {
        if !self.running {
            return Err(PyRuntimeError::new_err(
                "the run has ended; make a new Simulation to run again",
            ));
        }
        self.check_controller(controller.as_ref())?;
        self.one_step(py, controller.as_ref())?;
        Ok(self.running)
    }

    /// Steps until `t_s` of simulated time or the end of the run; whether it still runs.
    ///
    /// With `controller` (needs `external=True`), each control tick calls `controller(tick)`
    /// after the flight stack has measured and decided, and flies what it returns at that very
    /// tick: a world-NED acceleration (3 floats, m/s², kinematic), `"cut"` to cut the motors,
    /// or None to keep the last command. `tick` is a dict: `time_s`, `phase` (the stack's),
    /// `attitude_wxyz` (world from body, the autopilot's estimate), `position_m` and
    /// `velocity_mps` (or None), `features` (as `features()`, or None) and the stack's own
    /// `stack_command` (`acceleration`, `position`, `velocity`, `cut` or `abort`) with its
    /// `stack_acceleration_mps2` when it is an acceleration. An exception in the controller
    /// stops the stepping and is raised here.
    #[pyo3(signature = (t_s, controller = None))]
    fn run_until(
        &mut self,
        py: Python<'_>,
        t_s: f64,
        controller: Option<Bound<'_, PyAny>>,
    ) -> PyResult<bool> {
        if !t_s.is_finite() {
            return Err(value_error(format!("t_s = {t_s} is not a finite time")));
        }
        self.check_controller(controller.as_ref())?;
        let target_ns = (t_s.max(0.0) * 1e9).round() as u64;
        // The simulation is not `Send` (its measurement source is a trait object), so it runs
        // holding the interpreter.
        while self.running && self.sim.time_ns() < target_ns {
            self.one_step(py, controller.as_ref())?;
        }
        Ok(self.running)
    }

    /// Sets the acceleration flown from the next control tick on (world NED, m/s², kinematic:
    /// gravity is the autopilot's to cancel). Only with `external=True`.
    fn set_acceleration(&mut self, acceleration_mps2: Vec<f64>) -> PyResult<()> {
        if !self.external {
            return Err(value_error(
                "set_acceleration needs Simulation(scenario, external=True)",
            ));
        }
        self.sim
            .set_external_command(acceleration_command(&acceleration_mps2)?)
            .map_err(|e| PyRuntimeError::new_err(e.to_string()))
    }

    /// Simulated time (s).
    #[getter]
    fn time_s(&self) -> f64 {
        deckland_core::seconds(self.sim.time_ns())
    }

    /// Whether the run goes on.
    #[getter]
    fn running(&self) -> bool {
        self.running
    }

    /// The flight stack's mission phase (`hover`, `track`, `land`, `target-lost`, `aborted`).
    #[getter]
    fn phase(&self) -> &'static str {
        self.sim.flight_stack().phase().name()
    }

    /// The true state now: the vehicle (`position_m`, `velocity_mps`, NED; `attitude_wxyz`,
    /// world from body; `rate_radps`, body), the deck's target centre (`deck_position_m`,
    /// `deck_velocity_mps`, `deck_attitude_wxyz`), `wind_mps` and `height_m` above the deck.
    fn state<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let truth = self.sim.truth();
        let dict = PyDict::new(py);
        let body = &truth.body;
        dict.set_item("time_s", deckland_core::seconds(truth.time_ns))?;
        dict.set_item("position_m", vector(py, &body.position_in_world_m))?;
        dict.set_item("velocity_mps", vector(py, &body.velocity_in_world_mps))?;
        dict.set_item("attitude_wxyz", wxyz(py, &body.world_from_body))?;
        dict.set_item(
            "rate_radps",
            vector(py, &body.angular_velocity_in_body_radps),
        )?;
        let deck = &truth.deck;
        dict.set_item("deck_position_m", vector(py, &deck.position_in_world_m))?;
        dict.set_item("deck_velocity_mps", vector(py, &deck.velocity_in_world_mps))?;
        dict.set_item("deck_attitude_wxyz", wxyz(py, &deck.world_from_deck))?;
        dict.set_item("wind_mps", vector(py, &truth.wind_in_world_mps))?;
        dict.set_item("height_m", truth.height_m())?;
        Ok(dict)
    }

    /// The flight stack's latest visual measurement (`q`, `w_per_s`, `eta`, body FRD; `height_m`
    /// or None; `time_s`), or None before the first.
    fn features<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        self.sim
            .flight_stack()
            .measurement()
            .map(|m| measurement_dict(py, m))
            .transpose()
    }

    /// The telemetry so far, as `land`'s trajectory columns.
    fn trajectory<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        columns(py, self.sim.records())
    }

    /// The latest camera frame as an H × W × 3 `uint8` array (RGB), or None before the first;
    /// needs `frames=True` (or `external=True`). Its stamp is `camera_frame_time_s`.
    fn camera_frame<'py>(
        &self,
        py: Python<'py>,
    ) -> PyResult<Option<Bound<'py, numpy::PyArray3<u8>>>> {
        self.check_frames("camera_frame")?;
        Ok(self
            .latest_frame
            .as_ref()
            .map(|(_, frame)| frame.bind(py).clone()))
    }

    /// The stamp of the latest camera frame (s, on the IMU's clock), or None before the first.
    #[getter]
    fn camera_frame_time_s(&self) -> PyResult<Option<f64>> {
        self.check_frames("camera_frame_time_s")?;
        Ok(self.latest_frame.as_ref().map(|(t, _)| *t))
    }

    /// The flight stack's latest IMU sample: `gyro_radps` and `specific_force_mps2` (body FRD,
    /// means over the sample's interval) and `time_s`; None before the first.
    fn imu<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let Some(sample) = self.sim.flight_stack().imu().contiguous_samples().last() else {
            return Ok(None);
        };
        let dict = PyDict::new(py);
        dict.set_item("time_s", deckland_core::seconds(sample.time_ns))?;
        dict.set_item("gyro_radps", vector(py, &sample.gyro_in_body_radps))?;
        dict.set_item(
            "specific_force_mps2",
            vector(py, &sample.specific_force_in_body_mps2),
        )?;
        Ok(Some(dict))
    }

    /// Cuts the motors from the next control tick on, for good (only with `external=True`):
    /// the landing then settles and the run ends with its outcome.
    fn cut_motors(&mut self) -> PyResult<()> {
        if !self.external {
            return Err(value_error(
                "cut_motors needs Simulation(scenario, external=True)",
            ));
        }
        self.sim
            .set_external_command(Command::CutMotors)
            .map_err(|e| PyRuntimeError::new_err(e.to_string()))
    }

    /// The height above the deck at which the scenario's stack cuts the motors (m), or None
    /// when it cuts on the contact felt by the IMU.
    #[getter]
    fn cut_height_m(&self) -> Option<f64> {
        cut_height_m(self.sim.scenario())
    }

    /// Whether the landing gear has touched the deck.
    #[getter]
    fn touched_deck(&self) -> bool {
        self.sim.touched_deck()
    }

    /// How the run ended (`landed`, `hard-contact`, `tip-over`, `off-deck`, `collision`,
    /// `timeout`, …, as summary.json's `outcome`), or None while it runs.
    #[getter]
    fn outcome(&self) -> Option<&'static str> {
        self.sim.outcome().map(|o| o.as_str())
    }

    /// The rate of the control ticks (Hz): an external command is flown from the next one.
    #[getter]
    fn control_hz(&self) -> u64 {
        self.sim.scenario().rates.control_hz
    }
}

impl Simulation {
    fn check_controller(&self, controller: Option<&Bound<'_, PyAny>>) -> PyResult<()> {
        match controller {
            Some(_) if !self.external => Err(value_error(
                "a controller needs Simulation(scenario, external=True)",
            )),
            Some(c) if !c.is_callable() => Err(value_error(format!(
                "the controller must be callable, not {}",
                c.get_type().name()?
            ))),
            _ => Ok(()),
        }
    }

    /// One physics step, calling `controller` at a control tick.
    fn one_step(&mut self, py: Python<'_>, controller: Option<&Bound<'_, PyAny>>) -> PyResult<()> {
        match controller {
            None => self.running = self.sim.step(),
            Some(controller) => {
                let mut failure: Option<PyErr> = None;
                let mut pilot = |inputs: &deckland_sim::ControlTickInputs| {
                    if failure.is_some() {
                        return None;
                    }
                    match call_controller(py, controller, inputs) {
                        Ok(command) => command,
                        Err(error) => {
                            failure = Some(error);
                            None
                        }
                    }
                };
                self.running = self.sim.step_with(&mut pilot);
                if let Some(error) = failure {
                    self.keep_latest_frame(py)?;
                    return Err(error);
                }
            }
        }
        self.keep_latest_frame(py)
    }

    fn check_frames(&self, what: &str) -> PyResult<()> {
        if self.frames || self.external {
            Ok(())
        } else {
            Err(value_error(format!(
                "{what} needs Simulation(scenario, frames=True)"
            )))
        }
    }

    /// Keeps the newest rendered frame (moved into NumPy) and drops the rest, with the IMU
    /// samples a recording simulation keeps: memory stays flat however long the run.
    fn keep_latest_frame(&mut self, py: Python<'_>) -> PyResult<()> {
        if !self.frames && !self.external {
            return Ok(());
        }
        drop(self.sim.take_recorded_imu());
        if let Some(frame) = self.sim.take_recorded_frames().pop() {
            let (width, height) = frame.image.dimensions();
            let pixels = PyArray1::from_vec(py, frame.image.into_raw());
            let image =
                numpy::PyArrayMethods::reshape(&pixels, [height as usize, width as usize, 3])?;
            self.latest_frame = Some((deckland_core::seconds(frame.stamp_ns), image.unbind()));
        }
        Ok(())
    }
}

/// A campaign (a file or a built-in, with its run count and seed as given): its runs one at a
/// time, for any runner (a loop, a process pool, a Ray cluster), and its output files.
#[pyclass(frozen, module = "deckland._deckland")]
struct Campaign {
    /// What it was made from, for pickling: the argument, runs and seed.
    argument: String,
    runs_given: Option<usize>,
    seed_given: Option<u64>,
    inner: Arc<deckland_sim::campaign::Campaign>,
}

/// What makes a campaign again: (argument, runs, seed).
type CampaignArguments = (String, Option<usize>, Option<u64>);

#[pymethods]
impl Campaign {
    /// A campaign file (TOML) or a built-in campaign by name (`paper-robustness`,
    /// `sea-state-4`), with `runs` and `seed` in place of the file's, as `deckland campaign`
    /// takes them. ValueError with the command line's message on a bad campaign.
    #[new]
    #[pyo3(signature = (campaign, runs = None, seed = None))]
    fn new(campaign: PathBuf, runs: Option<usize>, seed: Option<u64>) -> PyResult<Self> {
        let argument = campaign.to_string_lossy().into_owned();
        let mut inner =
            deckland_sim::campaign::Campaign::resolve(&argument).map_err(value_error)?;
        if let Some(runs) = runs {
            inner = inner.with_runs(runs).map_err(value_error)?;
        }
        if let Some(seed) = seed {
            inner = inner.with_seed(seed).map_err(value_error)?;
        }
        inner.check().map_err(value_error)?;
        // A file is named by its absolute path, so a worker elsewhere in the tree finds it.
        let argument = if campaign.is_file() {
            std::path::absolute(&campaign).map_or(argument, |p| p.to_string_lossy().into_owned())
        } else {
            argument
        };
        Ok(Self {
            argument,
            runs_given: runs,
            seed_given: seed,
            inner: Arc::new(inner),
        })
    }

    /// The campaign's name.
    #[getter]
    fn name(&self) -> String {
        self.inner.name.clone()
    }

    /// How many runs it has.
    #[getter]
    fn runs(&self) -> usize {
        self.inner.runs
    }

    /// The campaign seed.
    #[getter]
    fn seed(&self) -> u64 {
        self.inner.seed
    }

    /// The randomised inputs: scenario key → distribution, as the file writes them.
    #[getter]
    fn inputs(&self) -> Vec<(String, String)> {
        self.inner
            .inputs
            .iter()
            .map(|i| (i.key.clone(), i.text.clone()))
            .collect()
    }

    /// Run `run`'s scenario (its draws and seed applied), e.g. to fly it yourself.
    fn scenario(&self, run: usize) -> PyResult<Scenario> {
        let draw = self.inner.draw(run);
        Scenario::load(
            Origin::CampaignRun {
                campaign: Arc::clone(&self.inner),
                draw,
            },
            Vec::new(),
        )
    }

    /// Runs run `run` (any index; the campaign's are `0..runs`) with the built-in law and
    /// returns its row of `runs.csv` as (column, value) pairs. A run that cannot be built or
    /// fails is a row with outcome `error`, as in `deckland campaign`. Releases the
    /// interpreter while it runs.
    fn run_one(&self, py: Python<'_>, run: usize) -> PyResult<Vec<(String, String)>> {
        let campaign = Arc::clone(&self.inner);
        py.detach(move || campaign.run_one(run))
            .map_err(|e| PyRuntimeError::new_err(format!("serialising a run summary: {e}")))
    }

    /// `(runs_csv, stats_json)`, the bytes `deckland campaign` writes, of the rows `runs`
    /// (from `run_one`, in any order). `complete` is true when they are the runs `0..runs`.
    fn files<'py>(
        &self,
        py: Python<'py>,
        runs: Vec<Vec<(String, String)>>,
    ) -> PyResult<(Bound<'py, pyo3::types::PyBytes>, String)> {
        let mut indices: Vec<Option<usize>> = runs
            .iter()
            .map(|cells| {
                cells
                    .iter()
                    .find(|(c, _)| c == "run")
                    .and_then(|(_, v)| v.parse().ok())
            })
            .collect();
        if indices.iter().any(Option::is_none) {
            return Err(value_error(
                "every row needs its `run` index (from run_one)",
            ));
        }
        indices.sort_unstable();
        let mut meta = deckland_sim::campaign::CampaignMeta::new(&self.inner, None);
        meta.complete = indices.iter().copied().eq((0..self.inner.runs).map(Some));
        let (_, csv, stats) = meta.files(runs).map_err(PyRuntimeError::new_err)?;
        Ok((pyo3::types::PyBytes::new(py, &csv), stats))
    }

    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, CampaignArguments)> {
        let this = slf.get();
        Ok((
            slf.get_type().into_any(),
            (this.argument.clone(), this.runs_given, this.seed_given),
        ))
    }

    fn __repr__(&self) -> String {
        format!(
            "Campaign({:?}, runs={}, seed={})",
            self.inner.name, self.inner.runs, self.inner.seed
        )
    }
}

/// A control tick's inputs as the dict a Python controller gets.
fn tick_dict<'py>(
    py: Python<'py>,
    inputs: &deckland_sim::ControlTickInputs,
) -> PyResult<Bound<'py, PyDict>> {
    let dict = PyDict::new(py);
    let estimate = &inputs.estimate;
    dict.set_item("time_s", deckland_core::seconds(inputs.time_ns))?;
    dict.set_item("phase", inputs.phase.name())?;
    dict.set_item("attitude_wxyz", wxyz(py, &estimate.world_from_body))?;
    dict.set_item(
        "position_m",
        estimate.position_in_world_m.map(|v| vector(py, &v)),
    )?;
    dict.set_item(
        "velocity_mps",
        estimate.velocity_in_world_mps.map(|v| vector(py, &v)),
    )?;
    let features = inputs
        .measurement
        .as_ref()
        .map(|m| measurement_dict(py, m))
        .transpose()?;
    dict.set_item("features", features)?;
    let (name, acceleration) = match &inputs.stack_command {
        Command::AccelerationInWorld {
            acceleration_in_world_mps2,
        } => ("acceleration", Some(vector(py, acceleration_in_world_mps2))),
        Command::Position(_) => ("position", None),
        Command::Velocity { .. } => ("velocity", None),
        Command::CutMotors => ("cut", None),
        Command::Abort => ("abort", None),
    };
    dict.set_item("stack_command", name)?;
    dict.set_item("stack_acceleration_mps2", acceleration)?;
    Ok(dict)
}

/// Calls a Python controller on a tick and reads its answer as a command.
fn call_controller(
    py: Python<'_>,
    controller: &Bound<'_, PyAny>,
    inputs: &deckland_sim::ControlTickInputs,
) -> PyResult<Option<Command>> {
    let answer = controller.call1((tick_dict(py, inputs)?,))?;
    if answer.is_none() {
        return Ok(None);
    }
    if let Ok(text) = answer.extract::<String>() {
        return if text == "cut" {
            Ok(Some(Command::CutMotors))
        } else {
            Err(value_error(format!(
                "a controller returns 3 floats, \"cut\" or None, not the string {text:?}"
            )))
        };
    }
    let values: Vec<f64> = answer.extract().map_err(|_| {
        value_error(format!(
            "a controller returns 3 floats, \"cut\" or None, not {}",
            answer
                .get_type()
                .name()
                .map_or_else(|_| "that".to_string(), |n| n.to_string())
        ))
    })?;
    Ok(Some(acceleration_command(&values)?))
}

/// A world-NED acceleration command from Python's numbers, checked.
fn acceleration_command(values: &[f64]) -> PyResult<Command> {
    let [x, y, z] = values[..] else {
        return Err(value_error(format!(
            "the acceleration must have 3 components (north, east, down), not {}",
            values.len()
        )));
    };
    if ![x, y, z].iter().all(|v| v.is_finite()) {
        return Err(value_error(format!(
            "the acceleration must be finite, not [{x}, {y}, {z}]"
        )));
    }
    Ok(Command::AccelerationInWorld {
        acceleration_in_world_mps2: Vector3::new(x, y, z),
    })
}

/// A visual measurement as the dict `features()` gives.
fn measurement_dict<'py>(
    py: Python<'py>,
    m: &deckland_ibvs::VisualMeasurement,
) -> PyResult<Bound<'py, PyDict>> {
    let dict = PyDict::new(py);
    dict.set_item("time_s", deckland_core::seconds(m.time_ns))?;
    dict.set_item("q", vector(py, &m.centroid_q))?;
    dict.set_item("w_per_s", vector(py, &m.flow_w_per_s))?;
    dict.set_item("eta", vector(py, &m.deck_normal_in_body.into_inner()))?;
    dict.set_item("height_m", m.height_m)?;
    Ok(dict)
}

/// The native module.
#[pymodule]
fn _deckland(module: &Bound<'_, PyModule>) -> PyResult<()> {
    module.add_class::<Scenario>()?;
    module.add_class::<Simulation>()?;
    module.add_class::<Campaign>()?;
    module.add_function(wrap_pyfunction!(land, module)?)?;
    module.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}

//! `railtrack._native`: the Rust side of the Python package (`python/pysrc/railtrack`). The
//! Python layer turns the column bytes into numpy arrays and gives the classes their final
//! shape; everything numerical happens here, with the GIL released for the long calls.

#![allow(clippy::too_many_arguments)] // the calls' signatures, mirrored
#![allow(clippy::type_complexity)] // tuples handed to Python as they are

use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyByteArray, PyBytes, PyDict};

use railtrack::cosim::{TransportConfig, WaitMode};
use railtrack::ffi::{HandleError, HandleErrorKind, TrackHandle};
use railtrack::scenario::Scenario;
use railtrack::study::{CaseRecord, Study, StudySource};
use railtrack::track::{Coupling, ProbeAnswer, StepOutput, WheelAnswer};
use std::sync::{Arc, Mutex, OnceLock};

fn scenario(text: Option<&str>, name: &str, sets: &[String]) -> PyResult<Scenario> {
    Scenario::from_toml_layers(text, name, sets).map_err(|e| PyValueError::new_err(e.to_string()))
}

/// Little-endian f64 bytes of a column (numpy reads them with `frombuffer`).
fn column_bytes<'py>(py: Python<'py>, v: impl Iterator<Item = f64>) -> Bound<'py, PyBytes> {
    let bytes: Vec<u8> = v.flat_map(f64::to_le_bytes).collect();
    PyBytes::new(py, &bytes)
}

/// The resolved scenario as TOML: the embedded default, the user layer `text` (named `name` in
/// messages), then the `KEY=VALUE` overrides.
#[pyfunction]
#[pyo3(signature = (text, name, sets))]
fn resolve(text: Option<&str>, name: &str, sets: Vec<String>) -> PyResult<String> {
    Ok(scenario(text, name, &sets)?.to_toml())
}

/// The embedded default scenario with its comments.
#[pyfunction]
fn default_toml() -> &'static str {
    railtrack::scenario::PAPER2016_TOML
}

/// The crate version.
#[pyfunction]
fn version() -> &'static str {
    env!("CARGO_PKG_VERSION")
}

/// One in-process run per speed: `[(speed_kmh, columns, [column bytes], summary_json,
/// n_wheels, wheel_forces bytes)]`.
#[pyfunction]
#[pyo3(signature = (text, name, sets, speeds=None))]
fn run<'py>(
    py: Python<'py>,
    text: Option<&str>,
    name: &str,
    sets: Vec<String>,
    speeds: Option<Vec<f64>>,
) -> PyResult<
    Vec<(
        f64,
        Vec<String>,
        Vec<Bound<'py, PyBytes>>,
        String,
        usize,
        Bound<'py, PyBytes>,
    )>,
> {
    let sc = scenario(text, name, &sets)?;
    let speeds = speeds.unwrap_or_else(|| sc.run.speeds_kmh.clone());
    for &v in &speeds {
        let max = railtrack::scenario::MAX_SPEED_KMH;
        if !(v.is_finite() && v > 0.0 && v <= max) {
            return Err(PyValueError::new_err(format!(
                "speeds: {v} km/h: must be in (0, {max}] km/h"
            )));
        }
    }
    let runs = py
        .detach(|| {
            speeds
                .iter()
                .map(|&v| {
                    railtrack::sim::run_speed(&sc, v, &mut |_, _| {})
                        .map_err(|e| format!("{v} km/h: {e}"))
                })
                .collect::<Result<Vec<_>, String>>()
        })
        .map_err(PyRuntimeError::new_err)?;
    let base = railtrack::sim::HistoryRow::COLUMNS;
    let lateral = railtrack::sim::LateralRow::COLUMNS;
    let mut out = Vec::new();
    for (v, r) in speeds.iter().zip(runs) {
        // The 3-D track's columns follow the vertical ones, as in history.csv.
        let with_lateral = !r.lateral.is_empty();
        let wheelset_cols = ["wheelset_lat_disp_m", "wheelset_yaw_rad"];
        let with_wheelset = !r.wheelset.is_empty();
        let cols: Vec<String> = base
            .iter()
            .chain(if with_lateral { &lateral[..] } else { &[] })
            .chain(if with_wheelset {
                &wheelset_cols[..]
            } else {
                &[]
            })
            .map(|s| (*s).to_string())
            .collect();
        let mut data: Vec<Bound<'py, PyBytes>> = (0..base.len())
            .map(|c| column_bytes(py, r.history.iter().map(|h| h.values()[c])))
            .collect();
        if with_lateral {
            data.extend(
                (0..lateral.len())
                    .map(|c| column_bytes(py, r.lateral.iter().map(|h| h.values()[c]))),
            );
        }
        if with_wheelset {
            data.extend((0..2).map(|c| column_bytes(py, r.wheelset.iter().map(|w| w[c]))));
        }
        let summary = serde_json::to_string(&r.summary)
            .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
        out.push((
            *v,
            cols,
            data,
            summary,
            r.n_wheels,
            column_bytes(py, r.wheel_forces_n.iter().copied()),
        ));
    }
    Ok(out)
}

/// Static deflection: `(rail columns, rail bytes, sleeper columns, sleeper bytes, loads)`.
/// Each load is `[x_m, P_n]`, `[x_m, P_n, rail]`, or on the 3-D track
/// `[x_m, P_n, rail, Y_n, e_m]` (as `railtrack static --load`).
#[pyfunction]
#[pyo3(signature = (text, name, sets, loads=None))]
fn static_deflection<'py>(
    py: Python<'py>,
    text: Option<&str>,
    name: &str,
    sets: Vec<String>,
    loads: Option<Vec<Vec<f64>>>,
) -> PyResult<(
    Vec<&'static str>,
    Vec<Bound<'py, PyBytes>>,
    Vec<&'static str>,
    Vec<Bound<'py, PyBytes>>,
    Vec<(f64, f64, u8)>,
)> {
    use railtrack::analysis::{
        check_static_loads, default_loads, static_analysis_loads, StaticLoad,
    };
    let sc = scenario(text, name, &sets)?;
    let loads: Vec<StaticLoad> = match loads {
        Some(l) => {
            let l = l
                .iter()
                .enumerate()
                .map(|(i, v)| static_load(i, v))
                .collect::<Result<Vec<_>, _>>()
                .map_err(PyValueError::new_err)?;
            check_static_loads(&sc, &l, |i| format!("loads[{i}]"))
                .map_err(PyValueError::new_err)?;
            l
        }
        None => default_loads(&sc)
            .map_err(PyValueError::new_err)?
            .into_iter()
            .map(StaticLoad::from)
            .collect(),
    };
    let r = py
        .detach(|| static_analysis_loads(&sc, &loads))
        .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
    // The columns of `railtrack static` (`static_rail.csv`, `static_sleepers.csv`).
    let split = |cols: Vec<railtrack::analysis::Column>| {
        cols.into_iter()
            .map(|(name, v)| (name, column_bytes(py, v.into_iter())))
            .unzip::<_, _, Vec<_>, Vec<_>>()
    };
    let (rail_cols, rail) = split(r.rail_columns());
    let (sl_cols, sl) = split(r.sleeper_columns());
    let echo = loads
        .iter()
        .map(|l| (l.x_m, l.vertical_n, l.rail))
        .collect();
    Ok((rail_cols, rail, sl_cols, sl, echo))
}

/// `loads[i]` as a [`railtrack::analysis::StaticLoad`]: 2 to 5 numbers.
fn static_load(i: usize, v: &[f64]) -> Result<railtrack::analysis::StaticLoad, String> {
    if !(2..=5).contains(&v.len()) {
        return Err(format!(
            "loads[{i}] = {v:?}: expected (x_m, P_n), (x_m, P_n, rail) or (x_m, P_n, rail, Y_n, e_m)"
        ));
    }
    let r = v.get(2).copied().unwrap_or(0.0);
    let rail = if r == 0.0 {
        0
    } else if r == 1.0 {
        1
    } else {
        return Err(format!("loads[{i}]: rail {r} must be 0 or 1"));
    };
    Ok(railtrack::analysis::StaticLoad {
        x_m: v[0],
        vertical_n: v[1],
        rail,
        lateral_n: v.get(3).copied().unwrap_or(0.0),
        offset_m: v.get(4).copied().unwrap_or(0.0),
    })
}

/// Point receptance over the scenario's `[receptance]` grid: `(columns, bytes)`; `direction`
/// as `railtrack receptance --direction`.
#[pyfunction]
#[pyo3(signature = (text, name, sets, direction="vertical"))]
fn receptance<'py>(
    py: Python<'py>,
    text: Option<&str>,
    name: &str,
    sets: Vec<String>,
    direction: &str,
) -> PyResult<(Vec<&'static str>, Vec<Bound<'py, PyBytes>>)> {
    use railtrack::analysis::receptance::{log_grid, receptance_in, Direction, ReceptanceRow};
    let dir = Direction::from_name(direction).ok_or_else(|| {
        PyValueError::new_err(format!(
            "direction = {direction:?}: must be one of {}",
            Direction::NAMES.join(", ")
        ))
    })?;
    let sc = scenario(text, name, &sets)?;
    let rc = &sc.receptance;
    let grid = log_grid(rc.min_hz, rc.max_hz, rc.points);
    let rows = py
        .detach(|| receptance_in(&sc.track, dir, &grid))
        .map_err(|e| PyValueError::new_err(format!("direction = {direction:?}: {e}")))?;
    let data = (0..ReceptanceRow::COLUMNS.len())
        .map(|c| column_bytes(py, rows.iter().map(|r| r.values()[c])))
        .collect();
    Ok((ReceptanceRow::COLUMNS.to_vec(), data))
}

/// A track handle (embedded track or client of `railtrack serve`), used by one thread: the
/// safe [`TrackHandle`] of the crate, the same one the C ABI wraps. The GIL is held during a
/// step: a step takes microseconds, about what releasing and re-taking the GIL would cost.
#[pyclass(unsendable)]
struct Handle {
    h: Option<TrackHandle>,
    /// `step_raw`'s input values, sized on the first call.
    scratch: Vec<f64>,
    /// Set when a call panicked (the handle's state may be half-updated): every later call
    /// fails, only `close` is left.
    poisoned: std::rc::Rc<std::cell::Cell<bool>>,
}

/// The handle during one call, poisoned if the call panics.
struct Guarded<'a> {
    h: &'a mut TrackHandle,
    _guard: railtrack::ffi::PoisonOnPanic,
}

impl std::ops::Deref for Guarded<'_> {
    type Target = TrackHandle;
    fn deref(&self) -> &TrackHandle {
        self.h
    }
}

impl std::ops::DerefMut for Guarded<'_> {
    fn deref_mut(&mut self) -> &mut TrackHandle {
        self.h
    }
}

/// Per-wheel fields of `step_raw`'s answer, each a block of n values: contact force,
/// penetration, rail at the contact at collocation, rail displacement, velocity and
/// acceleration, `w_free`, rail irregularity, next `w_free`, next rail irregularity, rail
/// irregularity at the step's end.
const FAST_FIELDS: usize = 11;

fn py_err(e: HandleError) -> PyErr {
    match e.kind {
        HandleErrorKind::Argument | HandleErrorKind::Scenario => PyValueError::new_err(e.message),
        _ => PyRuntimeError::new_err(e.message),
    }
}

fn coupling(code: u32) -> PyResult<Coupling> {
    match code {
        1 => Ok(Coupling::Displacement),
        2 => Ok(Coupling::Force),
        c => Err(PyValueError::new_err(format!(
            "coupling = {c}: expected 1 (displacement) or 2 (force)"
        ))),
    }
}

/// Every answer of a start or a step, by name: per-wheel lists, the compliances (n × n,
/// row-major), the probe rows (`PROBE_COLUMNS`) and whether `next_*` were prepared.
fn answer<'py>(py: Python<'py>, o: &StepOutput) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let per = |f: fn(&WheelAnswer) -> f64| o.wheels.iter().map(f).collect::<Vec<f64>>();
    d.set_item("contact_force_n", per(|w| w.contact_force_n))?;
    d.set_item("penetration_m", per(|w| w.penetration_m))?;
    d.set_item("rail_disp_colloc_m", per(|w| w.rail_disp_colloc_m))?;
    d.set_item("rail_disp_m", per(|w| w.rail_disp_m))?;
    d.set_item("rail_vel_m_s", per(|w| w.rail_vel_m_s))?;
    d.set_item("rail_acc_m_s2", per(|w| w.rail_acc_m_s2))?;
    d.set_item("w_free_m", per(|w| w.w_free_m))?;
    d.set_item("rail_irregularity_m", per(|w| w.rail_irregularity_m))?;
    d.set_item(
        "rail_irregularity_end_m",
        per(|w| w.rail_irregularity_end_m),
    )?;
    d.set_item("compliance", o.compliance.clone())?;
    d.set_item("prepared", o.prepared)?;
    if o.prepared {
        d.set_item("next_w_free_m", per(|w| w.next_w_free_m))?;
        d.set_item(
            "next_rail_irregularity_m",
            per(|w| w.next_rail_irregularity_m),
        )?;
        d.set_item("next_compliance", o.next_compliance.clone())?;
    }
    let probes: Vec<[f64; 8]> = o.probes.iter().map(ProbeAnswer::row).collect();
    d.set_item("probes", probes)?;
    if !o.structure_probes.is_empty() {
        // A track with a bridge deck or a slab: the structure under each probe.
        let rows: Vec<[f64; 4]> = o.structure_probes.iter().map(|p| p.row()).collect();
        d.set_item("structure_probes", rows)?;
    }
    let n = o.wheels.len();
    if n > 0 && o.compliance_yy.len() == n * n {
        // The 3-D track's answers.
        d.set_item("rail_lat_disp_m", per(|w| w.rail_lat_disp_m))?;
        d.set_item("rail_lat_vel_m_s", per(|w| w.rail_lat_vel_m_s))?;
        d.set_item("rail_roll_rad", per(|w| w.rail_roll_rad))?;
        d.set_item("rail_roll_rate_rad_s", per(|w| w.rail_roll_rate_rad_s))?;
        d.set_item("rail_lat_disp_colloc_m", per(|w| w.rail_lat_disp_colloc_m))?;
        d.set_item("rail_roll_colloc_rad", per(|w| w.rail_roll_colloc_rad))?;
        d.set_item("lat_free_m", per(|w| w.lat_free_m))?;
        d.set_item("lat_vel_free_m_s", per(|w| w.lat_vel_free_m_s))?;
        d.set_item("compliance_qy", o.compliance_qy.clone())?;
        d.set_item("compliance_yy", o.compliance_yy.clone())?;
        if o.prepared {
            d.set_item("next_lat_free_m", per(|w| w.next_lat_free_m))?;
            d.set_item("next_lat_vel_free_m_s", per(|w| w.next_lat_vel_free_m_s))?;
            d.set_item("next_compliance_qy", o.next_compliance_qy.clone())?;
            d.set_item("next_compliance_yy", o.next_compliance_yy.clone())?;
        }
        let lateral: Vec<[f64; 6]> = o.lateral_probes.iter().map(|p| p.row()).collect();
        d.set_item("lateral_probes", lateral)?;
    }
    Ok(d)
}

impl Handle {
    fn get(&mut self) -> PyResult<Guarded<'_>> {
        Self::guarded(&mut self.h, &self.poisoned)
    }

    /// The handle `h` for one call, refused once `poisoned`.
    fn guarded<'a>(
        h: &'a mut Option<TrackHandle>,
        poisoned: &std::rc::Rc<std::cell::Cell<bool>>,
    ) -> PyResult<Guarded<'a>> {
        if poisoned.get() {
            return Err(PyRuntimeError::new_err(
                "the handle failed earlier (a call panicked) and can only be closed",
            ));
        }
        let guard = railtrack::ffi::PoisonOnPanic::new(poisoned);
        let h = h
            .as_mut()
            .ok_or_else(|| PyRuntimeError::new_err("the handle is closed"))?;
        Ok(Guarded { h, _guard: guard })
    }
}

#[pymethods]
impl Handle {
    /// An embedded track of the scenario TOML `text` (None: the default).
    #[staticmethod]
    #[pyo3(signature = (text=None))]
    fn embedded(text: Option<&str>) -> PyResult<Self> {
        let sc = scenario(text, "scenario", &[])?;
        let h = TrackHandle::embedded(&sc).map_err(py_err)?;
        Ok(Self {
            h: Some(h),
            scratch: Vec::new(),
            poisoned: std::rc::Rc::default(),
        })
    }

    /// A client of `railtrack serve --instance <instance>`; `wait` 0 busy, 1 spin then block,
    /// 2 block. While it waits for the server the GIL is released (other Python threads run)
    /// and Ctrl-C is honoured.
    #[staticmethod]
    #[pyo3(signature = (instance, timeout_s=5.0, wait=0))]
    fn client(py: Python<'_>, instance: &str, timeout_s: f64, wait: u32) -> PyResult<Self> {
        let mode = match wait {
            0 => WaitMode::Busy,
            1 => WaitMode::Spin,
            2 => WaitMode::Block,
            w => {
                return Err(PyValueError::new_err(format!(
                    "wait = {w}: expected 0 (busy), 1 (spin) or 2 (block)"
                )))
            }
        };
        let mut signal = None;
        let h = TrackHandle::client_with_idle(
            instance,
            &TransportConfig::iceoryx2(),
            mode,
            timeout_s,
            &mut |pause| {
                py.detach(|| std::thread::sleep(pause));
                match py.check_signals() {
                    Ok(()) => true,
                    Err(e) => {
                        signal = Some(e);
                        false
                    }
                }
            },
        );
        if let Some(e) = signal {
            return Err(e);
        }
        Ok(Self {
            h: Some(h.map_err(py_err)?),
            scratch: Vec::new(),
            poisoned: std::rc::Rc::default(),
        })
    }

    /// `(dt_s, theta, track_length_m)`.
    fn info(&mut self) -> PyResult<(f64, f64, f64)> {
        Ok(self.get()?.info())
    }

    /// The track's integrator: `{"kind", "code", "theta", "beta", "gamma", "alpha", "alpha_m",
    /// "alpha_f"}`, with `"variant"` for generalized-α.
    fn integrator<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let i = self.get()?.integrator().map_err(py_err)?;
        let d = PyDict::new(py);
        let kind = match i.kind {
            railtrack::scenario::model::IntegratorKind::WilsonTheta => "wilson-theta",
            railtrack::scenario::model::IntegratorKind::Newmark => "newmark",
            railtrack::scenario::model::IntegratorKind::Hht => "hht",
            railtrack::scenario::model::IntegratorKind::GeneralizedAlpha => "generalized-alpha",
        };
        d.set_item("kind", kind)?;
        if i.kind == railtrack::scenario::model::IntegratorKind::GeneralizedAlpha {
            let variant = if i.arnold_bruls {
                "arnold-bruls"
            } else {
                "chung-hulbert"
            };
            d.set_item("variant", variant)?;
        }
        d.set_item("code", i.code())?;
        d.set_item("theta", i.theta)?;
        d.set_item("beta", i.beta)?;
        d.set_item("gamma", i.gamma)?;
        d.set_item("alpha", i.alpha)?;
        d.set_item("alpha_m", i.alpha_m)?;
        d.set_item("alpha_f", i.alpha_f)?;
        Ok(d)
    }

    /// Rails of the wheels for the next start (0 left, 1 right).
    fn set_rails(&mut self, rails: Vec<u8>) -> PyResult<()> {
        self.get()?.set_rails(&rails).map_err(py_err)
    }

    /// The lateral forces (N) and contact offsets (m) of the wheels for the next start and the
    /// following steps (3-D track; empty lists clear them).
    fn set_lateral(
        &mut self,
        lateral_force_n: Vec<f64>,
        contact_offset_m: Vec<f64>,
    ) -> PyResult<()> {
        self.get()?
            .set_lateral(&lateral_force_n, &contact_offset_m)
            .map_err(py_err)
    }

    /// Starts a session; returns every answer (see `answer`), with `next_x_m` for step 0.
    #[pyo3(signature = (coupling_code, dt_s, x_m, static_load_n, wheel_radius_m, next_x_m=None))]
    fn start<'py>(
        &mut self,
        py: Python<'py>,
        coupling_code: u32,
        dt_s: f64,
        x_m: Vec<f64>,
        static_load_n: Vec<f64>,
        wheel_radius_m: f64,
        next_x_m: Option<Vec<f64>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let c = coupling(coupling_code)?;
        let mut g = self.get()?;
        let o = g
            .start(
                c,
                dt_s,
                &x_m,
                &static_load_n,
                wheel_radius_m,
                next_x_m.as_deref(),
            )
            .map_err(py_err)?;
        answer(py, o)
    }

    /// One step; returns every answer (see `answer`).
    #[pyo3(signature = (x_m, x_end_m, input, irregularity_m=None, next_x_m=None, tentative=false))]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        x_m: Vec<f64>,
        x_end_m: Vec<f64>,
        input: Vec<f64>,
        irregularity_m: Option<Vec<f64>>,
        next_x_m: Option<Vec<f64>>,
        tentative: bool,
    ) -> PyResult<Bound<'py, PyDict>> {
        let mut g = self.get()?;
        let o = g
            .step_arrays(
                &x_m,
                &x_end_m,
                &input,
                irregularity_m.as_deref(),
                next_x_m.as_deref(),
                tentative,
            )
            .map_err(py_err)?;
        answer(py, o)
    }

    /// One step on the package's own buffers, allocating nothing (`_Handle.step_fast`):
    /// reads `x_m`, `x_end_m`, `input`, `irregularity_m` and `next_x_m` (n values each) from
    /// the float64 values of the bytearray `inp` (5 n values) and writes the answer into the
    /// float64 values of the bytearray `out` ([`FAST_FIELDS`] per wheel, then the two
    /// compliances, then 8 values per probe). Returns whether the next step was prepared.
    /// Python objects, never addresses: the numpy arrays of the Python layer are views of
    /// these bytearrays.
    #[pyo3(signature = (inp, out, with_irregularity, with_next, tentative))]
    fn step_raw(
        &mut self,
        inp: &Bound<'_, PyByteArray>,
        out: &Bound<'_, PyByteArray>,
        with_irregularity: bool,
        with_next: bool,
        tentative: bool,
    ) -> PyResult<bool> {
        const W: usize = std::mem::size_of::<f64>();
        if inp.is(out) || inp.len() % (5 * W) != 0 || out.len() % W != 0 {
            return Err(PyValueError::new_err(
                "step_raw: inp must hold 5 n float64 values and out a whole number, in two \
                 bytearrays",
            ));
        }
        let n = inp.len() / (5 * W);
        // SAFETY: the GIL is held for the whole call and no Python code runs during it, so
        // nothing resizes or touches the bytearray while this copy reads it.
        let bytes = unsafe { inp.as_bytes() };
        let mut vals = std::mem::take(&mut self.scratch);
        vals.clear();
        vals.extend(
            bytes
                .chunks_exact(W)
                .map(|c| f64::from_ne_bytes(c.try_into().unwrap_or([0; W]))),
        );
        let inp: &[f64] = &vals;
        let (x, rest) = inp.split_at(n);
        let (xe, rest) = rest.split_at(n);
        let (q, rest) = rest.split_at(n);
        let (irr, next) = rest.split_at(n);
        let mut g = Self::guarded(&mut self.h, &self.poisoned)?;
        let o = g
            .step_arrays(
                x,
                xe,
                q,
                with_irregularity.then_some(irr),
                with_next.then_some(next),
                tentative,
            )
            .map_err(py_err)?;
        let need = FAST_FIELDS * n + 2 * n * n + 8 * o.probes.len();
        let out_len = out.len() / W;
        if out_len != need || o.wheels.len() != n {
            self.scratch = vals;
            return Err(PyValueError::new_err(format!(
                "step_raw: out has {out_len} values; this step needs {need}"
            )));
        }
        // SAFETY: as for `inp`: the GIL is held and no Python code runs while this writes.
        let out_bytes = unsafe { out.as_bytes_mut() };
        let mut put = |at: usize, v: f64| {
            out_bytes[at * W..(at + 1) * W].copy_from_slice(&v.to_ne_bytes());
        };
        for (j, w) in o.wheels.iter().enumerate() {
            let v = [
                w.contact_force_n,
                w.penetration_m,
                w.rail_disp_colloc_m,
                w.rail_disp_m,
                w.rail_vel_m_s,
                w.rail_acc_m_s2,
                w.w_free_m,
                w.rail_irregularity_m,
                w.next_w_free_m,
                w.next_rail_irregularity_m,
                w.rail_irregularity_end_m,
            ];
            for (f, x) in v.iter().enumerate() {
                put(f * n + j, *x);
            }
        }
        let c0 = FAST_FIELDS * n;
        let nn = n * n;
        if let Some(c) = o.compliance.get(..nn) {
            for (k, &v) in c.iter().enumerate() {
                put(c0 + k, v);
            }
        }
        if let Some(c) = o.next_compliance.get(..nn).filter(|_| o.prepared) {
            for (k, &v) in c.iter().enumerate() {
                put(c0 + nn + k, v);
            }
        }
        for (k, p) in o.probes.iter().enumerate() {
            let b = c0 + 2 * n * n + 8 * k;
            for (m, &v) in p.row().iter().enumerate() {
                put(b + m, v);
            }
        }
        let prepared = o.prepared;
        self.scratch = vals;
        Ok(prepared)
    }

    /// The complete state (embedded handles).
    fn checkpoint<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyBytes>> {
        let b = self.get()?.checkpoint().map_err(py_err)?;
        Ok(PyBytes::new(py, &b))
    }

    /// Restores a state of [`Self::checkpoint`].
    fn restore(&mut self, state: &[u8]) -> PyResult<()> {
        self.get()?.restore(state).map_err(py_err)
    }

    /// Back to the start's state.
    fn reset(&mut self) -> PyResult<()> {
        self.get()?.reset().map_err(py_err)
    }

    /// A round trip without effect.
    fn ping(&mut self) -> PyResult<()> {
        self.get()?.ping().map_err(py_err)
    }

    /// Ends the session (a server keeps serving for another client).
    fn release(&mut self) -> PyResult<()> {
        self.get()?.release().map_err(py_err)
    }

    /// Asks the server to stop (client handles).
    fn shutdown(&mut self) -> PyResult<()> {
        self.get()?.shutdown().map_err(py_err)
    }

    /// Closes the handle (also when the object is collected); a client ends its session.
    fn close(&mut self) {
        self.h = None;
    }
}

// ---- Studies (`railtrack.sweep`) ----

/// The study last built in this process, by its source JSON: a worker runs many cases of one
/// study, and building it checks every case's scenario once.
fn study_of(source_json: &str) -> PyResult<Arc<Study>> {
    static CACHE: LastBuilt<Study> = OnceLock::new();
    last_built(&CACHE, source_json, || {
        let src: StudySource = serde_json::from_str(source_json)
            .map_err(|e| PyValueError::new_err(format!("not a study source: {e}")))?;
        Study::from_source(&src).map_err(|e| PyValueError::new_err(e.0))
    })
}

/// The last object built in this process from a source JSON, with that JSON.
type LastBuilt<T> = OnceLock<Mutex<Option<(String, Arc<T>)>>>;

/// The object of `cache` built from `key`, built by `build` when the cache holds another.
fn last_built<T>(
    cache: &LastBuilt<T>,
    key: &str,
    build: impl FnOnce() -> PyResult<T>,
) -> PyResult<Arc<T>> {
    let mut slot = cache
        .get_or_init(|| Mutex::new(None))
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    if let Some((k, s)) = slot.as_ref() {
        if k == key {
            return Ok(Arc::clone(s));
        }
    }
    let s = Arc::new(build()?);
    *slot = Some((key.to_string(), Arc::clone(&s)));
    Ok(s)
}

/// Reads a study file (and its scenario file): `(source_json, n_cases, fingerprint)`.
#[pyfunction]
fn study_source(py: Python<'_>, path: &str, sets: Vec<String>) -> PyResult<(String, usize, u32)> {
    let src = StudySource::read(std::path::Path::new(path), &sets)
        .map_err(|e| PyValueError::new_err(e.0))?;
    let json = serde_json::to_string(&src).map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
    let s = py.detach(|| study_of(&json))?;
    Ok((json, s.n_cases(), s.fingerprint()))
}

/// Runs the missing cases on local threads (GIL released): `(ran, resumed, failures,
/// wall_time_s)`.
#[pyfunction]
fn study_run_local(
    py: Python<'_>,
    source_json: &str,
    out: &str,
    workers: usize,
    resume: bool,
) -> PyResult<(usize, usize, Vec<(usize, String)>, f64)> {
    let s = study_of(source_json)?;
    let opts = railtrack::study::RunOptions { workers, resume };
    let r = py
        .detach(|| {
            railtrack::study::run_study(&s, std::path::Path::new(out), &opts, &mut |_, _| {})
        })
        .map_err(|e| PyRuntimeError::new_err(e.0))?;
    Ok((r.ran, r.resumed, r.failures, r.wall_time_s))
}

/// Opens the output directory (refused with cases but without `resume`): the missing cases.
#[pyfunction]
fn study_pending(source_json: &str, out: &str, resume: bool) -> PyResult<Vec<usize>> {
    let s = study_of(source_json)?;
    let done = railtrack::study::open_dir(&s, std::path::Path::new(out), resume)
        .map_err(|e| PyRuntimeError::new_err(e.0))?;
    Ok((0..s.n_cases()).filter(|i| !done.contains_key(i)).collect())
}

/// Runs cases one after the other (what a cluster worker does, GIL released): per case, in
/// the order given, `(true, record JSON)` or `(false, the case's error)`.
#[pyfunction]
fn study_run_cases(
    py: Python<'_>,
    source_json: &str,
    case_ids: Vec<usize>,
) -> PyResult<Vec<(bool, String)>> {
    py.detach(|| {
        let s = study_of(source_json)?;
        Ok(case_ids
            .iter()
            .map(|&id| {
                if id >= s.n_cases() {
                    return (
                        false,
                        format!("case_id = {id}: the study has cases 0..{}", s.n_cases()),
                    );
                }
                match railtrack::study::run_case(&s, &s.case(id)) {
                    Ok((rec, _)) => match serde_json::to_string(&rec) {
                        Ok(j) => (true, j),
                        Err(e) => (false, e.to_string()),
                    },
                    Err(e) => (false, e.0),
                }
            })
            .collect())
    })
}

/// Writes a case record (JSON) into the study directory, atomically.
#[pyfunction]
fn study_write_case(source_json: &str, out: &str, record_json: &str) -> PyResult<()> {
    let s = study_of(source_json)?;
    let rec: CaseRecord = serde_json::from_str(record_json)
        .map_err(|e| PyValueError::new_err(format!("not a case record: {e}")))?;
    railtrack::study::write_case(&s, std::path::Path::new(out), &rec)
        .map_err(|e| PyRuntimeError::new_err(e.0))
}

/// Rebuilds `cases.csv`, `statistics.json` and (with `plots`) the plots from the case files:
/// the number of finished cases.
#[pyfunction]
fn study_finish(py: Python<'_>, source_json: &str, out: &str, plots: bool) -> PyResult<usize> {
    let s = study_of(source_json)?;
    py.detach(|| {
        let out = std::path::Path::new(out);
        let recs =
            railtrack::study::finish_study(&s, out).map_err(|e| PyRuntimeError::new_err(e.0))?;
        if plots && !recs.is_empty() {
            railtrack::study::plot::write_study_plots(&s, &recs, out)
                .map_err(PyRuntimeError::new_err)?;
        }
        Ok(recs.len())
    })
}

/// The calling thread's real-time mode (`railtrack vehicle --realtime`): `(locked, pinned
/// core or None, FIFO priority or None, [what the host refused])`.
#[pyfunction]
#[pyo3(signature = (cpu=None, priority=railtrack::cosim::realtime::DEFAULT_PRIORITY))]
fn enter_realtime(
    cpu: Option<usize>,
    priority: i32,
) -> PyResult<(bool, Option<usize>, Option<i32>, Vec<String>)> {
    use railtrack::cosim::realtime::{check, enter, RealtimeOptions};
    let opts = RealtimeOptions {
        cpu,
        server: false,
        priority,
    };
    check(&opts, railtrack::cosim::realtime::Naming::Arguments).map_err(PyValueError::new_err)?;
    let r = enter(&opts);
    Ok((
        r.locked.is_ok(),
        r.pinned.as_ref().ok().copied(),
        r.fifo.as_ref().ok().copied(),
        r.warnings(),
    ))
}

// ---- Settlement (`railtrack.settle`) ----

/// The settlement last built in this process, by its source JSON.
fn settle_of(source_json: &str) -> PyResult<Arc<railtrack::settle::file::Settle>> {
    static CACHE: LastBuilt<railtrack::settle::file::Settle> = OnceLock::new();
    last_built(&CACHE, source_json, || {
        let src: railtrack::settle::file::SettleSource = serde_json::from_str(source_json)
            .map_err(|e| PyValueError::new_err(format!("not a settle source: {e}")))?;
        railtrack::settle::file::Settle::from_source(&src).map_err(|e| PyValueError::new_err(e.0))
    })
}

/// Reads a settle file (and its scenario) with `KEY=VALUE` overrides of its keys:
/// `(source_json, name, n_trains)`.
#[pyfunction]
fn settle_source(
    py: Python<'_>,
    path: &str,
    sets: Vec<String>,
) -> PyResult<(String, String, usize)> {
    let src = railtrack::settle::file::SettleSource::read(std::path::Path::new(path), &sets)
        .map_err(|e| PyValueError::new_err(e.0))?;
    let json = serde_json::to_string(&src).map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
    let s = py.detach(|| settle_of(&json))?;
    Ok((json, s.name.clone(), s.traffic.len()))
}

/// One train's run on the track settled by `settlement_m` (one value per zone sleeper): its
/// result as JSON (what a cluster worker does, GIL released).
#[pyfunction]
fn settle_job(
    py: Python<'_>,
    source_json: &str,
    train: usize,
    settlement_m: Vec<f64>,
) -> PyResult<String> {
    py.detach(|| {
        let s = settle_of(source_json)?;
        if train >= s.traffic.len() || settlement_m.len() != s.sleepers.len() {
            return Err(PyValueError::new_err(format!(
                "train = {train}, {} settlements: the settlement has {} train(s) and {} zone sleepers",
                settlement_m.len(),
                s.traffic.len(),
                s.sleepers.len()
            )));
        }
        let r = railtrack::settle::engine::run_job(&s, train, &settlement_m)
            .map_err(|e| PyRuntimeError::new_err(e.0))?;
        serde_json::to_string(&r).map_err(|e| PyRuntimeError::new_err(e.to_string()))
    })
}

/// Runs (or with `resume` continues) the settlement into `out`. Without `runner` the trains of
/// each cycle run on `workers` local threads (GIL released); with it, `runner(settlement_m)`
/// returns the cycle's results (one JSON string per train, from `settle_job`). Writes the plots
/// with `plots`. `(cycles run, wall time s, days, largest settlement m)`.
#[pyfunction]
#[pyo3(signature = (source_json, out, workers, resume, plots, runner=None))]
fn settle_run(
    py: Python<'_>,
    source_json: &str,
    out: &str,
    workers: usize,
    resume: bool,
    plots: bool,
    runner: Option<Py<PyAny>>,
) -> PyResult<(usize, f64, f64, f64)> {
    use railtrack::settle::engine::{run_settle, run_settle_with, SettleOptions};
    use railtrack::settle::file::SettleError;
    use railtrack::settle::state::JobResult;
    let s = settle_of(source_json)?;
    let out = std::path::Path::new(out);
    let outcome = match runner {
        None => {
            py.detach(|| run_settle(&s, out, SettleOptions { workers, resume }, &mut |_, _| {}))
        }
        Some(f) => run_settle_with(
            &s,
            out,
            resume,
            &mut |_, _| {},
            &mut |settlement: &[f64]| {
                let texts: Vec<String> = f
                    .call1(py, (settlement.to_vec(),))
                    .and_then(|r| r.extract(py))
                    .map_err(|e| SettleError(format!("the runner failed: {e}")))?;
                texts
                    .iter()
                    .map(|t| {
                        serde_json::from_str::<JobResult>(t).map_err(|e| {
                            SettleError(format!("the runner returned no job result: {e}"))
                        })
                    })
                    .collect()
            },
        ),
    }
    .map_err(|e| PyRuntimeError::new_err(e.0))?;
    if plots {
        railtrack::settle::plot::write_settle_plots(&s, out, &outcome.state)
            .map_err(PyRuntimeError::new_err)?;
    }
    let last = outcome
        .state
        .cycles
        .last()
        .map_or(0.0, |c| c.max_settlement_m);
    Ok((outcome.ran, outcome.wall_time_s, outcome.state.day, last))
}

/// The native module.
#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    railtrack::cosim::quiet_middleware_logs();
    m.add_function(wrap_pyfunction!(resolve, m)?)?;
    m.add_function(wrap_pyfunction!(study_source, m)?)?;
    m.add_function(wrap_pyfunction!(study_run_local, m)?)?;
    m.add_function(wrap_pyfunction!(study_pending, m)?)?;
    m.add_function(wrap_pyfunction!(study_run_cases, m)?)?;
    m.add_function(wrap_pyfunction!(study_write_case, m)?)?;
    m.add_function(wrap_pyfunction!(study_finish, m)?)?;
    m.add_function(wrap_pyfunction!(default_toml, m)?)?;
    m.add_function(wrap_pyfunction!(version, m)?)?;
    m.add_function(wrap_pyfunction!(run, m)?)?;
    m.add_function(wrap_pyfunction!(enter_realtime, m)?)?;
    m.add_function(wrap_pyfunction!(settle_source, m)?)?;
    m.add_function(wrap_pyfunction!(settle_job, m)?)?;
    m.add_function(wrap_pyfunction!(settle_run, m)?)?;
    m.add_function(wrap_pyfunction!(static_deflection, m)?)?;
    m.add_function(wrap_pyfunction!(receptance, m)?)?;
    m.add_class::<Handle>()?;
    Ok(())
}

//! The FMI 3.0 Co-Simulation entry points (`fmi3Functions.h`). Every function of the
//! standard is exported; those this FMU does not support (Model Exchange, Scheduled Execution,
//! event mode, clocks, directional derivatives, configuration mode, types without variables)
//! return `fmi3Error` with the reason in the log. No panic crosses the boundary.

#![allow(non_snake_case)] // the standard's names
#![allow(clippy::missing_safety_doc)] // the contract of every function is the standard's
#![allow(clippy::too_many_arguments)] // the standard's signatures

use std::ffi::{c_char, c_int, c_void};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::PathBuf;

use super::{
    c_str, log_to, slice_in, slice_out, st, with_instance, Causality, Instance, Logger, Mode, Var,
};

/// `fmi3LogMessageCallback`.
pub type LogMessage = unsafe extern "C" fn(*mut c_void, c_int, *const c_char, *const c_char);

type Status = c_int;
type Instance3 = *mut c_void;
type Vr = u32;

/// `fmi3GetVersion`: "3.0".
#[no_mangle]
pub extern "C" fn fmi3GetVersion() -> *const c_char {
    c"3.0".as_ptr()
}

/// `fmi3SetDebugLogging`: switches the non-error messages on or off.
#[no_mangle]
pub unsafe extern "C" fn fmi3SetDebugLogging(
    instance: Instance3,
    logging_on: bool,
    _n_categories: usize,
    _categories: *const *const c_char,
) -> Status {
    unsafe {
        with_instance(instance, |i| {
            i.logging_on = logging_on;
            Ok(st::OK)
        })
    }
}

fn refuse_instantiate(log: Option<LogMessage>, env: *mut c_void, name: *const c_char, what: &str) {
    let name = if name.is_null() {
        String::new()
    } else {
        // SAFETY: a NUL-terminated string (the standard's contract).
        unsafe { std::ffi::CStr::from_ptr(name) }
            .to_string_lossy()
            .into_owned()
    };
    log_to(
        Logger::Fmi3(log, env),
        &name,
        st::ERROR,
        "logStatusError",
        what,
    );
}

/// `fmi3InstantiateModelExchange`: not supported (NULL).
#[no_mangle]
pub unsafe extern "C" fn fmi3InstantiateModelExchange(
    instance_name: *const c_char,
    _token: *const c_char,
    _resource_path: *const c_char,
    _visible: bool,
    _logging_on: bool,
    env: *mut c_void,
    log: Option<LogMessage>,
) -> Instance3 {
    let _ = catch_unwind(|| {
        refuse_instantiate(
            log,
            env,
            instance_name,
            "railtrack is a Co-Simulation FMU only: Model Exchange is not supported",
        );
    });
    std::ptr::null_mut()
}

/// `fmi3InstantiateScheduledExecution`: not supported (NULL).
#[no_mangle]
pub unsafe extern "C" fn fmi3InstantiateScheduledExecution(
    instance_name: *const c_char,
    _token: *const c_char,
    _resource_path: *const c_char,
    _visible: bool,
    _logging_on: bool,
    env: *mut c_void,
    log: Option<LogMessage>,
    _clock_update: *const c_void,
    _lock: *const c_void,
    _unlock: *const c_void,
) -> Instance3 {
    let _ = catch_unwind(|| {
        refuse_instantiate(
            log,
            env,
            instance_name,
            "railtrack is a Co-Simulation FMU only: Scheduled Execution is not supported",
        );
    });
    std::ptr::null_mut()
}

/// `fmi3InstantiateCoSimulation`: reads `resources/` and builds the track. Event mode, early
/// return and intermediate updates are not used (refused when asked for).
#[no_mangle]
pub unsafe extern "C" fn fmi3InstantiateCoSimulation(
    instance_name: *const c_char,
    token: *const c_char,
    resource_path: *const c_char,
    _visible: bool,
    logging_on: bool,
    event_mode_used: bool,
    _early_return_allowed: bool,
    _required_intermediate: *const Vr,
    _n_required_intermediate: usize,
    env: *mut c_void,
    log: Option<LogMessage>,
    _intermediate_update: *const c_void,
) -> Instance3 {
    let r = catch_unwind(AssertUnwindSafe(|| -> Result<Instance3, String> {
        let name = unsafe { c_str(instance_name, "instanceName") }?;
        if event_mode_used {
            return Err("eventModeUsed = true: this FMU has no event mode".into());
        }
        let res = unsafe { c_str(resource_path, "resourcePath") }?;
        let token = if token.is_null() {
            None
        } else {
            Some(unsafe { c_str(token, "instantiationToken") }?)
        };
        let inst = Instance::load(
            name,
            &PathBuf::from(res),
            token,
            3,
            Logger::Fmi3(log, env),
            logging_on,
        )?;
        Ok(Box::into_raw(Box::new(inst)).cast())
    }));
    match r {
        Ok(Ok(p)) => p,
        Ok(Err(msg)) => {
            refuse_instantiate(log, env, instance_name, &msg);
            std::ptr::null_mut()
        }
        Err(_) => {
            refuse_instantiate(
                log,
                env,
                instance_name,
                "internal error while instantiating",
            );
            std::ptr::null_mut()
        }
    }
}

/// `fmi3FreeInstance`.
#[no_mangle]
pub unsafe extern "C" fn fmi3FreeInstance(instance: Instance3) {
    if !instance.is_null() {
        let _ = catch_unwind(|| {
            // SAFETY: from fmi3InstantiateCoSimulation, freed once.
            drop(unsafe { Box::from_raw(instance.cast::<Instance>()) });
        });
    }
}

/// `fmi3EnterInitializationMode`.
#[no_mangle]
pub unsafe extern "C" fn fmi3EnterInitializationMode(
    instance: Instance3,
    _tolerance_defined: bool,
    _tolerance: f64,
    start_time: f64,
    _stop_time_defined: bool,
    _stop_time: f64,
) -> Status {
    unsafe {
        with_instance(instance, |i| {
            i.model.enter_initialization(start_time)?;
            i.needs_init = true;
            Ok(st::OK)
        })
    }
}

/// `fmi3ExitInitializationMode`: the track goes into static equilibrium under the static
/// loads at the start positions.
#[no_mangle]
pub unsafe extern "C" fn fmi3ExitInitializationMode(instance: Instance3) -> Status {
    unsafe {
        with_instance(instance, |i| {
            i.model.exit_initialization()?;
            i.needs_init = false;
            Ok(st::OK)
        })
    }
}

/// `fmi3EnterEventMode`: not supported.
#[no_mangle]
pub unsafe extern "C" fn fmi3EnterEventMode(instance: Instance3) -> Status {
    unsafe { unsupported(instance, "fmi3EnterEventMode", "this FMU has no event mode") }
}

/// `fmi3Terminate`.
#[no_mangle]
pub unsafe extern "C" fn fmi3Terminate(instance: Instance3) -> Status {
    unsafe {
        with_instance(instance, |i| {
            i.model.terminate();
            Ok(st::OK)
        })
    }
}

/// `fmi3Reset`: back to the state after instantiation.
#[no_mangle]
pub unsafe extern "C" fn fmi3Reset(instance: Instance3) -> Status {
    unsafe {
        with_instance(instance, |i| {
            let sc = i.scenario.clone();
            i.model.reset(&sc)?;
            i.needs_init = true;
            Ok(st::OK)
        })
    }
}

unsafe fn unsupported(instance: Instance3, function: &str, why: &str) -> Status {
    unsafe {
        with_instance(instance, |_| {
            Err(format!("{function}: not supported: {why}"))
        })
    }
}

/// Reads Float64 variables (arrays whole, in the order of `vrs`).
#[no_mangle]
pub unsafe extern "C" fn fmi3GetFloat64(
    instance: Instance3,
    vrs: *const Vr,
    n_vrs: usize,
    values: *mut f64,
    n_values: usize,
) -> Status {
    unsafe {
        with_instance(instance, |i| {
            let vrs = slice_in(vrs, n_vrs, "valueReferences")?;
            let out = slice_out(values, n_values, "values")?;
            i.refresh()?;
            let mut k = 0;
            for &vr in vrs {
                let v = Var::from_vr3(vr).ok_or_else(|| {
                    format!("fmi3GetFloat64: no variable has valueReference {vr}")
                })?;
                let vals = i.model.values(v);
                if k + vals.len() > out.len() {
                    return Err(format!("fmi3GetFloat64: nValues = {n_values} is too small for the variables asked for"));
                }
                out[k..k + vals.len()].copy_from_slice(vals);
                k += vals.len();
            }
            if k != out.len() {
                return Err(format!("fmi3GetFloat64: nValues = {n_values}, but the variables asked for have {k} values"));
            }
            Ok(st::OK)
        })
    }
}

/// Sets Float64 variables (parameters before initialization ends, inputs any time).
#[no_mangle]
pub unsafe extern "C" fn fmi3SetFloat64(
    instance: Instance3,
    vrs: *const Vr,
    n_vrs: usize,
    values: *const f64,
    n_values: usize,
) -> Status {
    unsafe {
        with_instance(instance, |i| {
            let vrs = slice_in(vrs, n_vrs, "valueReferences")?;
            let inp = slice_in(values, n_values, "values")?;
            // Check the whole call first: a refused call changes nothing.
            let mut total = 0;
            for &vr in vrs {
                let v = Var::from_vr3(vr).ok_or_else(|| {
                    format!("fmi3SetFloat64: no variable has valueReference {vr}")
                })?;
                total += i.model.layout.len(v);
            }
            if total != inp.len() {
                return Err(format!("fmi3SetFloat64: nValues = {n_values}, but the variables set have {total} values"));
            }
            let mut k = 0;
            for &vr in vrs {
                let v = Var::from_vr3(vr).unwrap_or(Var::Time);
                let len = i.model.layout.len(v);
                i.model.check_set(v, 0, &inp[k..k + len])?;
                k += len;
            }
            let mut k = 0;
            for &vr in vrs {
                let v = Var::from_vr3(vr).unwrap_or(Var::Time);
                let len = i.model.layout.len(v);
                i.model.set(v, 0, &inp[k..k + len])?;
                if v.causality() == Causality::Parameter || i.model.mode() == Mode::Initialization {
                    i.needs_init = true;
                }
                k += len;
            }
            Ok(st::OK)
        })
    }
}

macro_rules! no_variables_of_type {
    ($get:ident, $set:ident, $t:ty, $name:literal) => {
        #[doc = concat!("`fmi3Get", $name, "`: this FMU has no ", $name, " variables.")]
        #[no_mangle]
        pub unsafe extern "C" fn $get(
            instance: Instance3,
            vrs: *const Vr,
            n_vrs: usize,
            _values: *mut $t,
            _n_values: usize,
        ) -> Status {
            unsafe { none_of_type(instance, vrs, n_vrs, concat!("fmi3Get", $name), $name) }
        }
        #[doc = concat!("`fmi3Set", $name, "`: this FMU has no ", $name, " variables.")]
        #[no_mangle]
        pub unsafe extern "C" fn $set(
            instance: Instance3,
            vrs: *const Vr,
            n_vrs: usize,
            _values: *const $t,
            _n_values: usize,
        ) -> Status {
            unsafe { none_of_type(instance, vrs, n_vrs, concat!("fmi3Set", $name), $name) }
        }
    };
}

unsafe fn none_of_type(
    instance: Instance3,
    vrs: *const Vr,
    n: usize,
    function: &str,
    ty: &str,
) -> Status {
    unsafe {
        with_instance(instance, |_| {
            let vrs = slice_in(vrs, n, "valueReferences")?;
            match vrs.first() {
                None => Ok(st::OK),
                Some(vr) => Err(format!(
                    "{function}: valueReference {vr}: this FMU has no {ty} variables (all are Float64)"
                )),
            }
        })
    }
}

no_variables_of_type!(fmi3GetFloat32, fmi3SetFloat32, f32, "Float32");
no_variables_of_type!(fmi3GetInt8, fmi3SetInt8, i8, "Int8");
no_variables_of_type!(fmi3GetUInt8, fmi3SetUInt8, u8, "UInt8");
no_variables_of_type!(fmi3GetInt16, fmi3SetInt16, i16, "Int16");
no_variables_of_type!(fmi3GetUInt16, fmi3SetUInt16, u16, "UInt16");
no_variables_of_type!(fmi3GetInt32, fmi3SetInt32, i32, "Int32");
no_variables_of_type!(fmi3GetUInt32, fmi3SetUInt32, u32, "UInt32");
no_variables_of_type!(fmi3GetInt64, fmi3SetInt64, i64, "Int64");
no_variables_of_type!(fmi3GetUInt64, fmi3SetUInt64, u64, "UInt64");
no_variables_of_type!(fmi3GetBoolean, fmi3SetBoolean, bool, "Boolean");
no_variables_of_type!(fmi3GetString, fmi3SetString, *const c_char, "String");

/// `fmi3GetBinary`: this FMU has no Binary variables.
#[no_mangle]
pub unsafe extern "C" fn fmi3GetBinary(
    instance: Instance3,
    vrs: *const Vr,
    n_vrs: usize,
    _sizes: *mut usize,
    _values: *mut *const u8,
    _n_values: usize,
) -> Status {
    unsafe { none_of_type(instance, vrs, n_vrs, "fmi3GetBinary", "Binary") }
}

/// `fmi3SetBinary`: this FMU has no Binary variables.
#[no_mangle]
pub unsafe extern "C" fn fmi3SetBinary(
    instance: Instance3,
    vrs: *const Vr,
    n_vrs: usize,
    _sizes: *const usize,
    _values: *const *const u8,
    _n_values: usize,
) -> Status {
    unsafe { none_of_type(instance, vrs, n_vrs, "fmi3SetBinary", "Binary") }
}

/// `fmi3GetClock`: this FMU has no clocks.
#[no_mangle]
pub unsafe extern "C" fn fmi3GetClock(
    instance: Instance3,
    vrs: *const Vr,
    n_vrs: usize,
    _values: *mut bool,
) -> Status {
    unsafe { none_of_type(instance, vrs, n_vrs, "fmi3GetClock", "Clock") }
}

/// `fmi3SetClock`: this FMU has no clocks.
#[no_mangle]
pub unsafe extern "C" fn fmi3SetClock(
    instance: Instance3,
    vrs: *const Vr,
    n_vrs: usize,
    _values: *const bool,
) -> Status {
    unsafe { none_of_type(instance, vrs, n_vrs, "fmi3SetClock", "Clock") }
}

/// `fmi3GetNumberOfVariableDependencies`: not supported (the model structure declares every
/// output dependent on every input).
#[no_mangle]
pub unsafe extern "C" fn fmi3GetNumberOfVariableDependencies(
    instance: Instance3,
    _vr: Vr,
    _n: *mut usize,
) -> Status {
    unsafe {
        unsupported(
            instance,
            "fmi3GetNumberOfVariableDependencies",
            "dependencies are not provided",
        )
    }
}

/// `fmi3GetVariableDependencies`: not supported.
#[no_mangle]
pub unsafe extern "C" fn fmi3GetVariableDependencies(
    instance: Instance3,
    _dependent: Vr,
    _element_dependent: *mut usize,
    _independents: *mut Vr,
    _element_independents: *mut usize,
    _kinds: *mut c_int,
    _n: usize,
) -> Status {
    unsafe {
        unsupported(
            instance,
            "fmi3GetVariableDependencies",
            "dependencies are not provided",
        )
    }
}

/// `fmi3GetFMUState`: a copy of the whole state in memory (overwrites `*state` when it is
/// not NULL).
#[no_mangle]
pub unsafe extern "C" fn fmi3GetFMUState(instance: Instance3, state: *mut *mut c_void) -> Status {
    unsafe { super::get_state(instance, state) }
}

/// `fmi3SetFMUState`: back to a state from [`fmi3GetFMUState`] or [`fmi3DeserializeFMUState`].
#[no_mangle]
pub unsafe extern "C" fn fmi3SetFMUState(instance: Instance3, state: *mut c_void) -> Status {
    unsafe { super::set_state(instance, state) }
}

/// `fmi3FreeFMUState`.
#[no_mangle]
pub unsafe extern "C" fn fmi3FreeFMUState(instance: Instance3, state: *mut *mut c_void) -> Status {
    unsafe { super::free_state(instance, state) }
}

/// `fmi3SerializedFMUStateSize`.
#[no_mangle]
pub unsafe extern "C" fn fmi3SerializedFMUStateSize(
    instance: Instance3,
    state: *mut c_void,
    size: *mut usize,
) -> Status {
    unsafe { super::state_size(instance, state, size) }
}

/// `fmi3SerializeFMUState`.
#[no_mangle]
pub unsafe extern "C" fn fmi3SerializeFMUState(
    instance: Instance3,
    state: *mut c_void,
    bytes: *mut u8,
    size: usize,
) -> Status {
    unsafe { super::serialize_state(instance, state, bytes, size) }
}

/// `fmi3DeserializeFMUState`.
#[no_mangle]
pub unsafe extern "C" fn fmi3DeserializeFMUState(
    instance: Instance3,
    bytes: *const u8,
    size: usize,
    state: *mut *mut c_void,
) -> Status {
    unsafe { super::deserialize_state(instance, bytes, size, state) }
}

/// `fmi3GetDirectionalDerivative`: not supported (use the `compliance` output).
#[no_mangle]
pub unsafe extern "C" fn fmi3GetDirectionalDerivative(
    instance: Instance3,
    _unknowns: *const Vr,
    _n_unknowns: usize,
    _knowns: *const Vr,
    _n_knowns: usize,
    _seed: *const f64,
    _n_seed: usize,
    _sensitivity: *mut f64,
    _n_sensitivity: usize,
) -> Status {
    unsafe {
        unsupported(
            instance,
            "fmi3GetDirectionalDerivative",
            "the compliance output holds the rail's sensitivity to the contact forces",
        )
    }
}

/// `fmi3GetAdjointDerivative`: not supported.
#[no_mangle]
pub unsafe extern "C" fn fmi3GetAdjointDerivative(
    instance: Instance3,
    _unknowns: *const Vr,
    _n_unknowns: usize,
    _knowns: *const Vr,
    _n_knowns: usize,
    _seed: *const f64,
    _n_seed: usize,
    _sensitivity: *mut f64,
    _n_sensitivity: usize,
) -> Status {
    unsafe {
        unsupported(
            instance,
            "fmi3GetAdjointDerivative",
            "the compliance output holds the rail's sensitivity to the contact forces",
        )
    }
}

/// `fmi3EnterConfigurationMode`: not supported (no structural parameters).
#[no_mangle]
pub unsafe extern "C" fn fmi3EnterConfigurationMode(instance: Instance3) -> Status {
    unsafe {
        unsupported(instance, "fmi3EnterConfigurationMode", "this FMU has no structural parameters (the wheel count is fixed by `railtrack fmu --wheels`)")
    }
}

/// `fmi3ExitConfigurationMode`: not supported.
#[no_mangle]
pub unsafe extern "C" fn fmi3ExitConfigurationMode(instance: Instance3) -> Status {
    unsafe {
        unsupported(
            instance,
            "fmi3ExitConfigurationMode",
            "this FMU has no structural parameters",
        )
    }
}

macro_rules! no_clocks {
    ($f:ident, $($arg:ident : $t:ty),*) => {
        #[doc = concat!("`", stringify!($f), "`: not supported (this FMU has no clocks).")]
        #[no_mangle]
        pub unsafe extern "C" fn $f(instance: Instance3, $($arg: $t),*) -> Status {
            $(let _ = $arg;)*
            unsafe { unsupported(instance, stringify!($f), "this FMU has no clocks") }
        }
    };
}

no_clocks!(fmi3GetIntervalDecimal, vrs: *const Vr, n: usize, intervals: *mut f64, qualifiers: *mut c_int);
no_clocks!(fmi3GetIntervalFraction, vrs: *const Vr, n: usize, counters: *mut u64, resolutions: *mut u64, qualifiers: *mut c_int);
no_clocks!(fmi3GetShiftDecimal, vrs: *const Vr, n: usize, shifts: *mut f64);
no_clocks!(fmi3GetShiftFraction, vrs: *const Vr, n: usize, counters: *mut u64, resolutions: *mut u64);
no_clocks!(fmi3SetIntervalDecimal, vrs: *const Vr, n: usize, intervals: *const f64);
no_clocks!(fmi3SetIntervalFraction, vrs: *const Vr, n: usize, counters: *const u64, resolutions: *const u64);
no_clocks!(fmi3SetShiftDecimal, vrs: *const Vr, n: usize, shifts: *const f64);
no_clocks!(fmi3SetShiftFraction, vrs: *const Vr, n: usize, counters: *const u64, resolutions: *const u64);
no_clocks!(fmi3ActivateModelPartition, clock: Vr, time: f64);

/// `fmi3EvaluateDiscreteStates`: not supported (no event mode).
#[no_mangle]
pub unsafe extern "C" fn fmi3EvaluateDiscreteStates(instance: Instance3) -> Status {
    unsafe {
        unsupported(
            instance,
            "fmi3EvaluateDiscreteStates",
            "this FMU has no event mode",
        )
    }
}

/// `fmi3UpdateDiscreteStates`: not supported (no event mode).
#[no_mangle]
pub unsafe extern "C" fn fmi3UpdateDiscreteStates(
    instance: Instance3,
    _a: *mut bool,
    _b: *mut bool,
    _c: *mut bool,
    _d: *mut bool,
    _e: *mut bool,
    _f: *mut f64,
) -> Status {
    unsafe {
        unsupported(
            instance,
            "fmi3UpdateDiscreteStates",
            "this FMU has no event mode",
        )
    }
}

macro_rules! model_exchange_only {
    ($f:ident, $($arg:ident : $t:ty),*) => {
        #[doc = concat!("`", stringify!($f), "`: Model Exchange only; not supported.")]
        #[no_mangle]
        pub unsafe extern "C" fn $f(instance: Instance3, $($arg: $t),*) -> Status {
            $(let _ = $arg;)*
            unsafe { unsupported(instance, stringify!($f), "a Model Exchange function; this is a Co-Simulation FMU") }
        }
    };
}

model_exchange_only!(fmi3EnterContinuousTimeMode,);
model_exchange_only!(fmi3CompletedIntegratorStep, no_set_prior: bool, enter_event: *mut bool, terminate: *mut bool);
model_exchange_only!(fmi3SetTime, time: f64);
model_exchange_only!(fmi3SetContinuousStates, x: *const f64, n: usize);
model_exchange_only!(fmi3GetContinuousStateDerivatives, dx: *mut f64, n: usize);
model_exchange_only!(fmi3GetEventIndicators, z: *mut f64, n: usize);
model_exchange_only!(fmi3GetContinuousStates, x: *mut f64, n: usize);
model_exchange_only!(fmi3GetNominalsOfContinuousStates, x: *mut f64, n: usize);
model_exchange_only!(fmi3GetNumberOfEventIndicators, n: *mut usize);
model_exchange_only!(fmi3GetNumberOfContinuousStates, n: *mut usize);

/// `fmi3EnterStepMode`: not supported (no event mode; the instance is in step mode after
/// initialization).
#[no_mangle]
pub unsafe extern "C" fn fmi3EnterStepMode(instance: Instance3) -> Status {
    unsafe {
        unsupported(
            instance,
            "fmi3EnterStepMode",
            "this FMU has no event mode; it is in step mode after fmi3ExitInitializationMode",
        )
    }
}

/// `fmi3GetOutputDerivatives`: not supported (maxOutputDerivativeOrder = 0).
#[no_mangle]
pub unsafe extern "C" fn fmi3GetOutputDerivatives(
    instance: Instance3,
    _vrs: *const Vr,
    _n_vrs: usize,
    _orders: *const i32,
    _values: *mut f64,
    _n_values: usize,
) -> Status {
    unsafe {
        unsupported(
            instance,
            "fmi3GetOutputDerivatives",
            "output derivatives are not provided",
        )
    }
}

/// `fmi3DoStep`: `communicationStepSize / solver.dt_s` internal steps (see the module
/// documentation of [`super`] for the time each input refers to).
#[no_mangle]
pub unsafe extern "C" fn fmi3DoStep(
    instance: Instance3,
    t: f64,
    h: f64,
    _no_set_prior: bool,
    event_handling_needed: *mut bool,
    terminate_simulation: *mut bool,
    early_return: *mut bool,
    last_successful_time: *mut f64,
) -> Status {
    unsafe {
        with_instance(instance, |i| {
            let r = i.model.do_step(t, h);
            let now = i.model.time_s();
            for (p, v) in [
                (event_handling_needed, false),
                (terminate_simulation, false),
                (early_return, false),
            ] {
                if !p.is_null() {
                    // SAFETY: a non-null output flag (the standard's contract).
                    *p = v;
                }
            }
            if !last_successful_time.is_null() {
                // SAFETY: a non-null output (the standard's contract).
                *last_successful_time = now;
            }
            r.map(|()| st::OK)
        })
    }
}

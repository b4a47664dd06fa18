//! The FMI 2.0 Co-Simulation entry points (`fmi2Functions.h`), over the same model as FMI 3.0.
//! Arrays are indexed scalars (`wheel_x_m[1]` …, `compliance[1,2]` …); every array element
//! has its own value reference ([`super::Layout::vr2`]). Every function of the standard is
//! exported; unsupported ones return `fmi2Error` with the reason in the log.

#![allow(non_snake_case)] // the standard's names
#![allow(clippy::missing_safety_doc)] // the contract of every function is the standard's

use std::ffi::{c_char, c_int, c_void};
use std::panic::{catch_unwind, AssertUnwindSafe};

use super::{
    c_str, log_to, slice_in, slice_out, st, with_instance, Causality, Instance, Logger, Mode, Var,
};

/// `fmi2CallbackLogger` (variadic: the message is a printf format).
pub type CallbackLogger =
    unsafe extern "C" fn(*mut c_void, *const c_char, c_int, *const c_char, *const c_char, ...);

/// `fmi2CallbackFunctions`.
#[repr(C)]
pub struct CallbackFunctions {
    /// The logger.
    pub logger: Option<CallbackLogger>,
    /// `allocateMemory` (not used: this FMU allocates with Rust's allocator).
    pub allocate_memory: *const c_void,
    /// `freeMemory` (not used).
    pub free_memory: *const c_void,
    /// `stepFinished` (not used: doStep is synchronous).
    pub step_finished: *const c_void,
    /// The importer's environment pointer passed to the logger.
    pub component_environment: *mut c_void,
}

type Status = c_int;
type Component = *mut c_void;
type Vr = u32;

/// `fmi2GetTypesPlatform`: "default".
#[no_mangle]
pub extern "C" fn fmi2GetTypesPlatform() -> *const c_char {
    c"default".as_ptr()
}

/// `fmi2GetVersion`: "2.0".
#[no_mangle]
pub extern "C" fn fmi2GetVersion() -> *const c_char {
    c"2.0".as_ptr()
}

/// `fmi2SetDebugLogging`.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetDebugLogging(
    c: Component,
    logging_on: c_int,
    _n: usize,
    _categories: *const *const c_char,
) -> Status {
    unsafe {
        with_instance(c, |i| {
            i.logging_on = logging_on != 0;
            Ok(st::OK)
        })
    }
}

/// The directory of an `fmuResourceLocation` URI (`file:///abs/path`, `file:/abs/path` or a
/// plain path), percent-decoded.
#[must_use]
pub fn resource_dir(uri: &str) -> std::path::PathBuf {
    let rest = uri
        .strip_prefix("file://localhost")
        .or_else(|| uri.strip_prefix("file://"))
        .or_else(|| uri.strip_prefix("file:"))
        .unwrap_or(uri);
    let bytes = rest.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut k = 0;
    while k < bytes.len() {
        if bytes[k] == b'%' && k + 2 < bytes.len() {
            let hex = std::str::from_utf8(&bytes[k + 1..k + 3]).ok();
            if let Some(b) = hex.and_then(|h| u8::from_str_radix(h, 16).ok()) {
                out.push(b);
                k += 3;
                continue;
            }
        }
        out.push(bytes[k]);
        k += 1;
    }
    std::path::PathBuf::from(String::from_utf8_lossy(&out).into_owned())
}

/// `fmi2Instantiate` (Co-Simulation only).
#[no_mangle]
pub unsafe extern "C" fn fmi2Instantiate(
    instance_name: *const c_char,
    fmu_type: c_int,
    guid: *const c_char,
    resource_location: *const c_char,
    functions: *const CallbackFunctions,
    _visible: c_int,
    logging_on: c_int,
) -> Component {
    let (log, env) = if functions.is_null() {
        (None, std::ptr::null_mut())
    } else {
        // SAFETY: a pointer to the importer's callback struct (the standard's contract).
        let f = unsafe { &*functions };
        (f.logger, f.component_environment)
    };
    let logger = Logger::Fmi2(log, env);
    let r = catch_unwind(AssertUnwindSafe(|| -> Result<Component, String> {
        let name = unsafe { c_str(instance_name, "instanceName") }?;
        if fmu_type != 1 {
            return Err(format!(
                "fmuType = {fmu_type}: railtrack is a Co-Simulation FMU (fmi2CoSimulation = 1) only"
            ));
        }
        let loc = unsafe { c_str(resource_location, "fmuResourceLocation") }?;
        let guid = if guid.is_null() {
            None
        } else {
            Some(unsafe { c_str(guid, "fmuGUID") }?)
        };
        let inst = Instance::load(name, &resource_dir(loc), guid, 2, logger, logging_on != 0)?;
        Ok(Box::into_raw(Box::new(inst)).cast())
    }));
    let fail = |msg: &str| {
        let name = if instance_name.is_null() {
            String::new()
        } else {
            // SAFETY: a NUL-terminated string (the standard's contract).
            unsafe { std::ffi::CStr::from_ptr(instance_name) }
                .to_string_lossy()
                .into_owned()
        };
        log_to(logger, &name, st::ERROR, "logStatusError", msg);
    };
    match r {
        Ok(Ok(p)) => p,
        Ok(Err(msg)) => {
            fail(&msg);
            std::ptr::null_mut()
        }
        Err(_) => {
            fail("internal error while instantiating");
            std::ptr::null_mut()
        }
    }
}

/// `fmi2FreeInstance`.
#[no_mangle]
pub unsafe extern "C" fn fmi2FreeInstance(c: Component) {
    if !c.is_null() {
        let _ = catch_unwind(|| {
            // SAFETY: from fmi2Instantiate, freed once.
            drop(unsafe { Box::from_raw(c.cast::<Instance>()) });
        });
    }
}

/// `fmi2SetupExperiment`: the start time.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetupExperiment(
    c: Component,
    _tolerance_defined: c_int,
    _tolerance: f64,
    start_time: f64,
    _stop_time_defined: c_int,
    _stop_time: f64,
) -> Status {
    unsafe {
        with_instance(c, |i| {
            if i.model.mode() != Mode::Instantiated {
                return Err("fmi2SetupExperiment: only before fmi2EnterInitializationMode".into());
            }
            if !start_time.is_finite() {
                return Err(format!("startTime = {start_time}: must be finite"));
            }
            i.start_time_s = start_time;
            Ok(st::OK)
        })
    }
}

/// `fmi2EnterInitializationMode`.
#[no_mangle]
pub unsafe extern "C" fn fmi2EnterInitializationMode(c: Component) -> Status {
    unsafe {
        with_instance(c, |i| {
            let t = i.start_time_s;
            i.model.enter_initialization(t)?;
            i.needs_init = true;
            Ok(st::OK)
        })
    }
}

/// `fmi2ExitInitializationMode`: the track goes into static equilibrium.
#[no_mangle]
pub unsafe extern "C" fn fmi2ExitInitializationMode(c: Component) -> Status {
    unsafe {
        with_instance(c, |i| {
            i.model.exit_initialization()?;
            i.needs_init = false;
            Ok(st::OK)
        })
    }
}

/// `fmi2Terminate`.
#[no_mangle]
pub unsafe extern "C" fn fmi2Terminate(c: Component) -> Status {
    unsafe {
        with_instance(c, |i| {
            i.model.terminate();
            Ok(st::OK)
        })
    }
}

/// `fmi2Reset`.
#[no_mangle]
pub unsafe extern "C" fn fmi2Reset(c: Component) -> Status {
    unsafe {
        with_instance(c, |i| {
            let sc = i.scenario.clone();
            i.model.reset(&sc)?;
            i.needs_init = true;
            i.start_time_s = 0.0;
            Ok(st::OK)
        })
    }
}

unsafe fn unsupported(c: Component, function: &str, why: &str) -> Status {
    unsafe { with_instance(c, |_| Err(format!("{function}: not supported: {why}"))) }
}

fn var_of(i: &Instance, vr: Vr, function: &str) -> Result<(Var, usize), String> {
    i.model
        .layout
        .from_vr2(vr)
        .ok_or_else(|| format!("{function}: no variable has valueReference {vr}"))
}

/// `fmi2GetReal`.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetReal(
    c: Component,
    vrs: *const Vr,
    n: usize,
    values: *mut f64,
) -> Status {
    unsafe {
        with_instance(c, |i| {
            let vrs = slice_in(vrs, n, "vr")?;
            let out = slice_out(values, n, "value")?;
            i.refresh()?;
            for (o, &vr) in out.iter_mut().zip(vrs) {
                let (v, e) = var_of(i, vr, "fmi2GetReal")?;
                *o = i.model.values(v)[e];
            }
            Ok(st::OK)
        })
    }
}

/// `fmi2SetReal`: parameters before initialization ends, inputs any time.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetReal(
    c: Component,
    vrs: *const Vr,
    n: usize,
    values: *const f64,
) -> Status {
    unsafe {
        with_instance(c, |i| {
            let vrs = slice_in(vrs, n, "vr")?;
            let inp = slice_in(values, n, "value")?;
            // Check the whole call first: a refused call changes nothing.
            for (&x, &vr) in inp.iter().zip(vrs) {
                let (v, e) = var_of(i, vr, "fmi2SetReal")?;
                i.model.check_set(v, e, &[x])?;
            }
            for (&x, &vr) in inp.iter().zip(vrs) {
                let (v, e) = var_of(i, vr, "fmi2SetReal")?;
                i.model.set(v, e, &[x])?;
                if v.causality() == Causality::Parameter || i.model.mode() == Mode::Initialization {
                    i.needs_init = true;
                }
            }
            Ok(st::OK)
        })
    }
}

macro_rules! no_variables_of_type {
    ($get:ident, $set:ident, $t:ty, $name:literal) => {
        #[doc = concat!("`fmi2Get", $name, "`: this FMU has no ", $name, " variables.")]
        #[no_mangle]
        pub unsafe extern "C" fn $get(
            c: Component,
            vrs: *const Vr,
            n: usize,
            _values: *mut $t,
        ) -> Status {
            unsafe { none_of_type(c, vrs, n, concat!("fmi2Get", $name), $name) }
        }
        #[doc = concat!("`fmi2Set", $name, "`: this FMU has no ", $name, " variables.")]
        #[no_mangle]
        pub unsafe extern "C" fn $set(
            c: Component,
            vrs: *const Vr,
            n: usize,
            _values: *const $t,
        ) -> Status {
            unsafe { none_of_type(c, vrs, n, concat!("fmi2Set", $name), $name) }
        }
    };
}

unsafe fn none_of_type(c: Component, vrs: *const Vr, n: usize, function: &str, ty: &str) -> Status {
    unsafe {
        with_instance(c, |_| {
            let vrs = slice_in(vrs, n, "vr")?;
            match vrs.first() {
                None => Ok(st::OK),
                Some(vr) => Err(format!(
                    "{function}: valueReference {vr}: this FMU has no {ty} variables (all are Real)"
                )),
            }
        })
    }
}

no_variables_of_type!(fmi2GetInteger, fmi2SetInteger, c_int, "Integer");
no_variables_of_type!(fmi2GetBoolean, fmi2SetBoolean, c_int, "Boolean");
no_variables_of_type!(fmi2GetString, fmi2SetString, *const c_char, "String");

/// `fmi2GetFMUstate`: a copy of the whole state in memory.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetFMUstate(c: Component, state: *mut *mut c_void) -> Status {
    unsafe { super::get_state(c, state) }
}

/// `fmi2SetFMUstate`.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetFMUstate(c: Component, state: *mut c_void) -> Status {
    unsafe { super::set_state(c, state) }
}

/// `fmi2FreeFMUstate`.
#[no_mangle]
pub unsafe extern "C" fn fmi2FreeFMUstate(c: Component, state: *mut *mut c_void) -> Status {
    unsafe { super::free_state(c, state) }
}

/// `fmi2SerializedFMUstateSize`.
#[no_mangle]
pub unsafe extern "C" fn fmi2SerializedFMUstateSize(
    c: Component,
    state: *mut c_void,
    size: *mut usize,
) -> Status {
    unsafe { super::state_size(c, state, size) }
}

/// `fmi2SerializeFMUstate`.
#[no_mangle]
pub unsafe extern "C" fn fmi2SerializeFMUstate(
    c: Component,
    state: *mut c_void,
    bytes: *mut u8,
    size: usize,
) -> Status {
    unsafe { super::serialize_state(c, state, bytes, size) }
}

/// `fmi2DeSerializeFMUstate`.
#[no_mangle]
pub unsafe extern "C" fn fmi2DeSerializeFMUstate(
    c: Component,
    bytes: *const u8,
    size: usize,
    state: *mut *mut c_void,
) -> Status {
    unsafe { super::deserialize_state(c, bytes, size, state) }
}

/// `fmi2GetDirectionalDerivative`: not supported (use the `compliance` outputs).
#[no_mangle]
pub unsafe extern "C" fn fmi2GetDirectionalDerivative(
    c: Component,
    _unknown: *const Vr,
    _n_unknown: usize,
    _known: *const Vr,
    _n_known: usize,
    _dv_known: *const f64,
    _dv_unknown: *mut f64,
) -> Status {
    unsafe {
        unsupported(
            c,
            "fmi2GetDirectionalDerivative",
            "the compliance outputs hold the rail's sensitivity to the contact forces",
        )
    }
}

macro_rules! model_exchange_only {
    ($f:ident, $($arg:ident : $t:ty),*) => {
        #[doc = concat!("`", stringify!($f), "`: Model Exchange only; not supported.")]
        #[no_mangle]
        pub unsafe extern "C" fn $f(c: Component, $($arg: $t),*) -> Status {
            $(let _ = $arg;)*
            unsafe { unsupported(c, stringify!($f), "a Model Exchange function; this is a Co-Simulation FMU") }
        }
    };
}

model_exchange_only!(fmi2EnterEventMode,);
model_exchange_only!(fmi2NewDiscreteStates, info: *mut c_void);
model_exchange_only!(fmi2EnterContinuousTimeMode,);
model_exchange_only!(fmi2CompletedIntegratorStep, no_set_prior: c_int, enter_event: *mut c_int, terminate: *mut c_int);
model_exchange_only!(fmi2SetTime, time: f64);
model_exchange_only!(fmi2SetContinuousStates, x: *const f64, n: usize);
model_exchange_only!(fmi2GetDerivatives, dx: *mut f64, n: usize);
model_exchange_only!(fmi2GetEventIndicators, z: *mut f64, n: usize);
model_exchange_only!(fmi2GetContinuousStates, x: *mut f64, n: usize);
model_exchange_only!(fmi2GetNominalsOfContinuousStates, x: *mut f64, n: usize);

/// `fmi2SetRealInputDerivatives`: not supported (canInterpolateInputs = false).
#[no_mangle]
pub unsafe extern "C" fn fmi2SetRealInputDerivatives(
    c: Component,
    _vrs: *const Vr,
    _n: usize,
    _order: *const c_int,
    _values: *const f64,
) -> Status {
    unsafe {
        unsupported(
            c,
            "fmi2SetRealInputDerivatives",
            "input derivatives are not used",
        )
    }
}

/// `fmi2GetRealOutputDerivatives`: not supported (maxOutputDerivativeOrder = 0).
#[no_mangle]
pub unsafe extern "C" fn fmi2GetRealOutputDerivatives(
    c: Component,
    _vrs: *const Vr,
    _n: usize,
    _order: *const c_int,
    _values: *mut f64,
) -> Status {
    unsafe {
        unsupported(
            c,
            "fmi2GetRealOutputDerivatives",
            "output derivatives are not provided",
        )
    }
}

/// `fmi2DoStep` (synchronous).
#[no_mangle]
pub unsafe extern "C" fn fmi2DoStep(c: Component, t: f64, h: f64, _no_set_prior: c_int) -> Status {
    unsafe {
        with_instance(c, |i| {
            i.model.do_step(t, h)?;
            Ok(st::OK)
        })
    }
}

/// `fmi2CancelStep`: not supported (doStep is synchronous).
#[no_mangle]
pub unsafe extern "C" fn fmi2CancelStep(c: Component) -> Status {
    unsafe { unsupported(c, "fmi2CancelStep", "doStep is synchronous") }
}

/// `fmi2GetStatus`: `fmi2DoStepStatus` is always OK (synchronous steps).
#[no_mangle]
pub unsafe extern "C" fn fmi2GetStatus(c: Component, kind: c_int, value: *mut c_int) -> Status {
    unsafe {
        with_instance(c, |_| {
            if kind != 0 || value.is_null() {
                return Err(format!(
                    "fmi2GetStatus: status kind {kind} is not provided (doStep is synchronous)"
                ));
            }
            *value = st::OK;
            Ok(st::OK)
        })
    }
}

/// `fmi2GetRealStatus`: `fmi2LastSuccessfulTime`.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetRealStatus(c: Component, kind: c_int, value: *mut f64) -> Status {
    unsafe {
        with_instance(c, |i| {
            if kind != 2 || value.is_null() {
                return Err(format!("fmi2GetRealStatus: status kind {kind} is not provided (only fmi2LastSuccessfulTime)"));
            }
            *value = i.model.time_s();
            Ok(st::OK)
        })
    }
}

/// `fmi2GetIntegerStatus`: not provided.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetIntegerStatus(
    c: Component,
    kind: c_int,
    _value: *mut c_int,
) -> Status {
    unsafe {
        unsupported(
            c,
            "fmi2GetIntegerStatus",
            &format!("status kind {kind} is not provided"),
        )
    }
}

/// `fmi2GetBooleanStatus`: `fmi2Terminated` is always false.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetBooleanStatus(
    c: Component,
    kind: c_int,
    value: *mut c_int,
) -> Status {
    unsafe {
        with_instance(c, |_| {
            if kind != 3 || value.is_null() {
                return Err(format!("fmi2GetBooleanStatus: status kind {kind} is not provided (only fmi2Terminated)"));
            }
            *value = 0;
            Ok(st::OK)
        })
    }
}

/// `fmi2GetStringStatus`: not provided.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetStringStatus(
    c: Component,
    kind: c_int,
    _value: *mut *const c_char,
) -> Status {
    unsafe {
        unsupported(
            c,
            "fmi2GetStringStatus",
            &format!("status kind {kind} is not provided"),
        )
    }
}

//! The time step does not allocate: a counting global allocator watches this thread while the
//! in-process run (track, vehicle, contact Newton, wheel flat) advances 2 000 steps, including
//! impacts with loss of contact — for the 2-DOF vehicle and for the half car over a soft zone and hanging sleepers on a
//! Timoshenko rail.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

struct Counting;

thread_local! {
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

// SAFETY: forwards to the system allocator; only counts.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.with(|c| c.set(c.get() + 1));
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.with(|c| c.set(c.get() + 1));
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn advancing_the_in_process_run_does_not_allocate() {
    let sets: Vec<String> = ["run.start_x_m=89.0", "contact.model=hertz"]
        .iter()
        .map(|s| (*s).to_string())
        .collect();
    let s = railtrack::scenario::Scenario::load(None, &sets).unwrap();
    let mut sim = railtrack::simulation::InProcess::from_scenario(&s, 300.0).unwrap();
    sim.advance().unwrap();
    let before = ALLOCATIONS.with(Cell::get);
    let mut lost_contact = false;
    for _ in 0..2000 {
        sim.advance().unwrap();
        lost_contact |= sim.collocation_forces_n()[0] == 0.0;
    }
    let after = ALLOCATIONS.with(Cell::get);
    assert!(lost_contact, "the window should include the flat impact");
    assert_eq!(after - before, 0, "allocations during 2000 steps");
}

#[test]
fn the_half_car_over_soft_and_hanging_sleepers_on_a_timoshenko_rail_does_not_allocate() {
    let sets: Vec<String> = [
        "vehicle.kind=half-car",
        "track.rail.element=timoshenko",
        "run.start_x_m=89.0",
        "track.zones=[{from_m=88.0, to_m=92.0, ballast_stiffness_n_m=2e7, sleeper_mass_kg=150.0}, \
         {from_m=95.0, to_m=96.5, ballast_gap_m=3e-4}]",
    ]
    .iter()
    .map(|s| (*s).to_string())
    .collect();
    let s = railtrack::scenario::Scenario::load(None, &sets).unwrap();
    let mut sim = railtrack::simulation::InProcess::from_scenario(&s, 300.0).unwrap();
    sim.advance().unwrap();
    let before = ALLOCATIONS.with(Cell::get);
    for _ in 0..2000 {
        sim.advance().unwrap();
        let _ = sim.row();
    }
    let after = ALLOCATIONS.with(Cell::get);
    assert_eq!(after - before, 0, "allocations during 2000 half-car steps");
}

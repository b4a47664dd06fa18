! railtrack.f90 — Fortran 2003 bindings (iso_c_binding) of the C ABI in railtrack.h.
! The same functions, codes and rules; see railtrack.h for the meaning of every argument.
! Link with -lrailtrack. Optional C pointers (NULL in C) are type(c_ptr) passed by value:
! give c_null_ptr, or c_loc of an array with the target attribute.
module railtrack
  use, intrinsic :: iso_c_binding
  implicit none

  ! RAILTRACK_ABI_VERSION of railtrack.h (Fortran names are case-insensitive: this one must
  ! not clash with the function railtrack_abi_version).
  integer(c_int), parameter :: RAILTRACK_MODULE_ABI_VERSION = 4
  integer(c_int), parameter :: RAILTRACK_OK = 0
  integer(c_int), parameter :: RAILTRACK_ERR_ARGUMENT = -1
  integer(c_int), parameter :: RAILTRACK_ERR_SCENARIO = -2
  integer(c_int), parameter :: RAILTRACK_ERR_REFUSED = -3
  integer(c_int), parameter :: RAILTRACK_ERR_TRANSPORT = -4
  integer(c_int), parameter :: RAILTRACK_ERR_INTERNAL = -5
  integer(c_int), parameter :: RAILTRACK_ERR_BUFFER = -6
  integer(c_int), parameter :: RAILTRACK_ERR_UNSUPPORTED = -7
  integer(c_int32_t), parameter :: RAILTRACK_COUPLING_DISPLACEMENT = 1
  integer(c_int32_t), parameter :: RAILTRACK_COUPLING_FORCE = 2
  integer(c_int32_t), parameter :: RAILTRACK_TENTATIVE = 1
  integer(c_int32_t), parameter :: RAILTRACK_PREPARE_NEXT = 2

  ! Outputs of a step: c_loc of target arrays, or c_null_ptr.
  type, bind(c) :: railtrack_step_outputs
    type(c_ptr) :: contact_force_n = c_null_ptr
    type(c_ptr) :: rail_disp_m = c_null_ptr
    type(c_ptr) :: w_free_m = c_null_ptr
    type(c_ptr) :: compliance = c_null_ptr
    type(c_ptr) :: next_w_free_m = c_null_ptr
    type(c_ptr) :: next_compliance = c_null_ptr
    ! ABI 2
    type(c_ptr) :: penetration_m = c_null_ptr
    type(c_ptr) :: rail_disp_colloc_m = c_null_ptr
    type(c_ptr) :: rail_vel_m_s = c_null_ptr
    type(c_ptr) :: rail_acc_m_s2 = c_null_ptr
    type(c_ptr) :: rail_irregularity_m = c_null_ptr
    type(c_ptr) :: next_rail_irregularity_m = c_null_ptr
    type(c_ptr) :: probes = c_null_ptr
    integer(c_int32_t) :: probe_capacity = 0
    type(c_ptr) :: n_probes = c_null_ptr
    ! ABI 4
    type(c_ptr) :: rail_irregularity_end_m = c_null_ptr
  end type railtrack_step_outputs

  interface
    function railtrack_abi_version() bind(c, name="railtrack_abi_version") result(v)
      import :: c_int32_t
      integer(c_int32_t) :: v
    end function

    function railtrack_last_error(buf, len) bind(c, name="railtrack_last_error") result(n)
      import :: c_char, c_size_t
      character(kind=c_char), intent(out) :: buf(*)
      integer(c_size_t), value :: len
      integer(c_size_t) :: n
    end function

    function railtrack_open_embedded(scenario_toml, out_handle) &
        bind(c, name="railtrack_open_embedded") result(rc)
      import :: c_ptr, c_int
      type(c_ptr), value :: scenario_toml
      type(c_ptr), intent(out) :: out_handle
      integer(c_int) :: rc
    end function

    function railtrack_open_client(instance, timeout_s, out_handle) &
        bind(c, name="railtrack_open_client") result(rc)
      import :: c_char, c_double, c_ptr, c_int
      character(kind=c_char), intent(in) :: instance(*)
      real(c_double), value :: timeout_s
      type(c_ptr), intent(out) :: out_handle
      integer(c_int) :: rc
    end function

    subroutine railtrack_close(h) bind(c, name="railtrack_close")
      import :: c_ptr
      type(c_ptr), value :: h
    end subroutine

    function railtrack_info(h, dt_s, theta, track_length_m) bind(c, name="railtrack_info") result(rc)
      import :: c_ptr, c_double, c_int
      type(c_ptr), value :: h
      real(c_double), intent(out) :: dt_s, theta, track_length_m
      integer(c_int) :: rc
    end function

    function railtrack_handshake(h, n_wheels, coupling, dt_s, x_m, static_load_n, &
        wheel_radius_m, rail_disp_m) bind(c, name="railtrack_handshake") result(rc)
      import :: c_ptr, c_int32_t, c_double, c_int
      type(c_ptr), value :: h
      integer(c_int32_t), value :: n_wheels, coupling
      real(c_double), value :: dt_s, wheel_radius_m
      real(c_double), intent(in) :: x_m(*), static_load_n(*)
      real(c_double), intent(out) :: rail_disp_m(*)
      integer(c_int) :: rc
    end function

    function railtrack_step(h, flags, x_m, x_end_m, input, irregularity_m, next_x_m, outputs) &
        bind(c, name="railtrack_step") result(rc)
      import :: c_ptr, c_int32_t, c_double, c_int, railtrack_step_outputs
      type(c_ptr), value :: h
      integer(c_int32_t), value :: flags
      real(c_double), intent(in) :: x_m(*), x_end_m(*), input(*)
      type(c_ptr), value :: irregularity_m, next_x_m
      type(railtrack_step_outputs), intent(in) :: outputs
      integer(c_int) :: rc
    end function

    function railtrack_reset(h) bind(c, name="railtrack_reset") result(rc)
      import :: c_ptr, c_int
      type(c_ptr), value :: h
      integer(c_int) :: rc
    end function

    function railtrack_ping(h) bind(c, name="railtrack_ping") result(rc)
      import :: c_ptr, c_int
      type(c_ptr), value :: h
      integer(c_int) :: rc
    end function

    function railtrack_shutdown(h) bind(c, name="railtrack_shutdown") result(rc)
      import :: c_ptr, c_int
      type(c_ptr), value :: h
      integer(c_int) :: rc
    end function
  end interface
end module railtrack

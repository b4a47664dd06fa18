! The seed's 2-DOF vehicle in Fortran 2003 on an embedded librailtrack track (the module of
! interfaces/railtrack.f90), with the coupling of examples/c/vehicle_2dof.c: a tentative step
! gives w_free and the compliance, the contact is solved here, the step is committed.
!
!   gfortran -O2 -J build interfaces/railtrack.f90 examples/fortran/vehicle_2dof.f90 \
!            -L target/release -lrailtrack -Wl,-rpath,$PWD/target/release -o vehicle_2dof_f
!   ./vehicle_2dof_f out.csv 300
program vehicle_2dof
  use, intrinsic :: iso_c_binding
  use railtrack
  implicit none
  real(c_double), parameter :: g = 9.81d0, ms = 6687.5d0, mu = 1900.0d0, ks = 3.8d6, cs = 9.0d4
  real(c_double), parameter :: kh = 1.0d9, r = 0.458d0, flat = 0.1d0, impact = 90.0d0
  real(c_double), parameter :: x0 = 6.0d0, duration = 2.0d0
  type(c_ptr) :: h
  type(railtrack_step_outputs) :: o, c
  real(c_double), target :: wf(1), hh(1), wr(1)
  real(c_double) :: dt, theta, len, v, p(1), xa(1), w0(1), zero(1), q(1), xc(1), xe(1)
  real(c_double) :: tau, a0, a1, a2, km, kc, pc(3), qc(3), bc(3), cc(2), e0, dc(3)
  real(c_double) :: kd, h00, h11, h01, det, i00, i11, i01, u(2), vv(2), a(2), zu
  real(c_double) :: pp(2), qq(2), r0, r1, f0, f1, d, aa, uc(2), du, acc, vel, disp
  character(len=256) :: arg, out
  integer :: k, steps, i, unit
  integer(c_int) :: rc

  call get_command_argument(1, out)
  call get_command_argument(2, arg)
  read (arg, *) v
  v = v / 3.6d0
  rc = railtrack_open_embedded(c_null_ptr, h)
  if (rc /= RAILTRACK_OK) call fail("open")
  dt = 1.0d-4
  p(1) = (ms + mu) * g
  xa(1) = x0
  rc = railtrack_handshake(h, 1_c_int32_t, RAILTRACK_COUPLING_FORCE, dt, xa, p, r, w0)
  if (rc /= RAILTRACK_OK) call fail("handshake")
  rc = railtrack_info(h, dt, theta, len)
  if (theta > 1.0d0) then ! Wilson-θ
    tau = theta * dt
    a0 = 6.0d0 / tau**2; a1 = 3.0d0 / tau; a2 = 2.0d0 * a1
    km = a0; kc = a1
    pc = [a0, a2, 2.0d0]; qc = [a1, 2.0d0, tau / 2.0d0]
    bc = [a0 / theta, -a2 / theta, 1.0d0 - 3.0d0 / theta]; cc = [dt / 2.0d0, dt / 2.0d0]
    e0 = 0.0d0; dc = [dt, dt**2 / 3.0d0, dt**2 / 6.0d0]
  else ! Newmark, β = 1/4, γ = 1/2
    km = 4.0d0 / dt**2; kc = 2.0d0 / dt
    pc = [km, 4.0d0 / dt, 1.0d0]; qc = [kc, 1.0d0, 0.0d0]
    bc = [km, -4.0d0 / dt, -1.0d0]; cc = [dt / 2.0d0, dt / 2.0d0]
    e0 = 1.0d0; dc = [0.0d0, 0.0d0, 0.0d0]
  end if
  kd = ks + kc * cs
  h00 = kd + km * ms; h11 = kd + km * mu; h01 = -kd; det = h00 * h11 - h01 * h01
  i00 = h11 / det; i11 = h00 / det; i01 = -h01 / det
  zu = w0(1) + flat_depth(x0) + p(1) / kh
  u = [zu + ms * g / ks, zu]; vv = 0.0d0; a = 0.0d0
  open (newunit=unit, file=trim(out), status="replace", action="write")
  write (unit, '(a)') "t_s,wheel_x_m,contact_force_n,wheel_disp_m,rail_disp_contact_m"
  write (unit, '(5(es25.17e3,:,","))') 0.0d0, x0, law(zu - w0(1) - flat_depth(x0)), zu, w0(1)
  o%w_free_m = c_loc(wf); o%compliance = c_loc(hh)
  c%rail_disp_m = c_loc(wr)
  zero = 0.0d0
  steps = nint(duration / dt)
  do k = 0, steps - 1
    xc(1) = x0 + v * (k * dt + theta * dt)
    xe(1) = x0 + v * ((k + 1) * dt)
    if (xc(1) > len .or. xe(1) > len) exit
    do i = 1, 2
      pp(i) = pc(1) * u(i) + pc(2) * vv(i) + pc(3) * a(i)
      qq(i) = qc(1) * u(i) + qc(2) * vv(i) + qc(3) * a(i)
    end do
    r0 = ms * g + ms * pp(1) + cs * (qq(1) - qq(2))
    r1 = mu * g + mu * pp(2) + cs * (qq(2) - qq(1))
    f0 = i00 * r0 + i01 * r1; f1 = i01 * r0 + i11 * r1
    rc = railtrack_step(h, RAILTRACK_TENTATIVE, xc, xe, zero, c_null_ptr, c_null_ptr, o)
    if (rc /= RAILTRACK_OK) call fail("tentative step")
    d = f1 - wf(1) - flat_depth(xc(1)); aa = hh(1) + i11
    q(1) = 0.0d0
    if (d > 0.0d0) q(1) = kh * d / (1.0d0 + kh * aa)
    rc = railtrack_step(h, 0_c_int32_t, xc, xe, q, c_null_ptr, c_null_ptr, c)
    if (rc /= RAILTRACK_OK) call fail("step")
    uc = [f0 - i01 * q(1), f1 - i11 * q(1)]
    do i = 1, 2
      du = uc(i) - u(i)
      acc = bc(1) * du + bc(2) * vv(i) + bc(3) * a(i)
      vel = vv(i) + cc(1) * a(i) + cc(2) * acc
      disp = u(i) + e0 * du + dc(1) * vv(i) + dc(2) * a(i) + dc(3) * acc
      u(i) = disp; vv(i) = vel; a(i) = acc
    end do
    write (unit, '(5(es25.17e3,:,","))') (k + 1) * dt, xe(1), law(u(2) - wr(1) - flat_depth(xe(1))), &
      u(2), wr(1)
  end do
  close (unit)
  call railtrack_close(h)

contains

  real(c_double) function flat_depth(x)
    real(c_double), intent(in) :: x
    real(c_double), parameter :: pi = 3.14159265358979323846d0
    real(c_double) :: dd, circ, s, y
    dd = flat**2 / (16.0d0 * r); circ = 2.0d0 * pi * r
    s = modulo(x - impact + 0.5d0 * circ, circ) - 0.5d0 * circ
    y = s + 0.5d0 * flat
    flat_depth = 0.0d0
    if (y >= 0.0d0 .and. y <= flat) flat_depth = 0.5d0 * dd * (1.0d0 - cos(2.0d0 * pi * y / flat))
  end function

  real(c_double) function law(delta)
    real(c_double), intent(in) :: delta
    law = 0.0d0
    if (delta > 0.0d0) law = kh * delta
  end function

  subroutine fail(what)
    character(*), intent(in) :: what
    character(kind=c_char) :: buf(512)
    integer(c_size_t) :: n
    n = railtrack_last_error(buf, 512_c_size_t)
    write (*, *) "vehicle_2dof: ", what, ": ", buf(1:min(int(n), 511))
    stop 1
  end subroutine
end program vehicle_2dof

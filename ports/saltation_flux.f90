! saltation_flux.f90 - the flux law Q(u*, delta_s), Fortran 2008, one module.
! Paper: Eqs 5-8 and SI Eq. 16 (docs/law.md). SI units; covers in grain
! diameters. Q = 0 at and below the threshold u*t. Coefficients are those of
! saltation.law.PUBLISHED; pass your own saltation_law for a refit.
module saltation_flux
  use, intrinsic :: iso_c_binding, only: c_double
  implicit none
  private
  public :: saltation_law, saltation_published, saltation_threshold, saltation_a, &
            saltation_b, saltation_flux_q, saltation_steady_cover, &
            saltation_flux_from_initial_cover

  type, bind(c) :: saltation_law
    ! Fortran names are case-blind: amp_t = C_t, rate_t = c_t, amp_a = C_a,
    ! rate_a = c_a, rate_b = c_b, erosion_b = C_b of the paper.
    real(c_double) :: ustar_t_inf, a_inf, b_inf, amp_t, rate_t, amp_a, rate_a, rate_b, erosion_b
  end type

  type(saltation_law), parameter :: saltation_published = saltation_law( &
    0.165_c_double, 22.15_c_double, 5.28_c_double, 0.14_c_double, 0.83_c_double, &
    0.47_c_double, 0.76_c_double, 2.61_c_double, 0.02_c_double)

contains

  ! Eq. 6
  pure real(c_double) function saltation_threshold(c, s) bind(c, name="saltation_threshold")
    type(saltation_law), intent(in) :: c
    real(c_double), value, intent(in) :: s
    saltation_threshold = c%ustar_t_inf * (1.0_c_double - c%amp_t * exp(-c%rate_t * s))
  end function

  ! Eq. 7
  pure real(c_double) function saltation_a(c, s) bind(c, name="saltation_a")
    type(saltation_law), intent(in) :: c
    real(c_double), value, intent(in) :: s
    saltation_a = c%a_inf * (1.0_c_double - c%amp_a * exp(-c%rate_a * s))
  end function

  ! Eq. 8
  pure real(c_double) function saltation_b(c, s) bind(c, name="saltation_b")
    type(saltation_law), intent(in) :: c
    real(c_double), value, intent(in) :: s
    saltation_b = c%b_inf * exp(-c%rate_b * sqrt(s))
  end function

  ! Eq. 5: flux (kg/(m s))
  pure real(c_double) function saltation_flux_q(c, ustar, s, d, rho_f, g) bind(c, name="saltation_flux_q")
    type(saltation_law), intent(in) :: c
    real(c_double), value, intent(in) :: ustar, s, d, rho_f, g
    real(c_double) :: ut
    ut = saltation_threshold(c, s)
    if (.not. (ustar > ut)) then
      saltation_flux_q = 0.0_c_double
    else
      saltation_flux_q = saltation_a(c, s) * (1.0_c_double + saltation_b(c, s) * (ustar / ut - 1.0_c_double)) &
                         * sqrt(d / g) * rho_f * (ustar * ustar - ut * ut)
    end if
  end function

  ! SI Eq. 16
  pure real(c_double) function saltation_steady_cover(c, s0, ustar, d, g) bind(c, name="saltation_steady_cover")
    type(saltation_law), intent(in) :: c
    real(c_double), value, intent(in) :: s0, ustar, d, g
    saltation_steady_cover = max(s0 - c%erosion_b * ustar / sqrt(g * d), 0.0_c_double)
  end function

  pure real(c_double) function saltation_flux_from_initial_cover(c, ustar, s0, d, rho_f, g) &
      bind(c, name="saltation_flux_from_initial_cover")
    type(saltation_law), intent(in) :: c
    real(c_double), value, intent(in) :: ustar, s0, d, rho_f, g
    saltation_flux_from_initial_cover = saltation_flux_q(c, ustar, &
      saltation_steady_cover(c, s0, ustar, d, g), d, rho_f, g)
  end function

end module saltation_flux

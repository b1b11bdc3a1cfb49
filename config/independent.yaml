# Independent launch simulator (clutch_analysis/independent.py): test data for `clutch diagnose`
# that shares no code with the replay, the plant or the FE thermal model (issue #13 item 7).
# Every value: "# [unit] source".  "paper" = /work/shared/paper/dry-clutch-engagement-thermal-fe.txt.
# The *nominal* physics is the same car the diagnosis is told about (the nominal values of
# config/plant.yaml and config/thermal.yaml, restated here from their sources), written and
# integrated independently; the hidden effects change it in shapes the candidates do not assume.
independent:
  integrator:
    step_s: 0.001               # [s] classical RK4 step (stable to ~2 ms: friction slope ~1000 1/s, first plate cell ~1200 1/s); halving it moves the speeds by < 0.15 rad/s (test_independent_sim.py)
    ambient_k: 298.0            # [K] paper section 4: bulk air temperature 298 K

  clutch:                       # paper eq. (1)-(3), section 2
    n_pairs: 2                  # [-] paper eq. (3): single disc, two facings
    r_inner_m: 0.0775           # [m] 230 x 155 mm facing (DIN/ISO series for a C-segment car)
    r_outer_m: 0.115            # [m] 230 mm outer diameter
    lever_ratio: 4.0            # [-] diaphragm-spring finger lever (LuK clutch handbook: 3.5-5)
    touch_point_m: 0.0015       # [m] plate lift-off clearance at the plate (typical 1-2 mm)
    touch_ref_k: 298.0          # [K] kiss point measured cold (paper ambient)
    closed_deflection_m: 0.0008 # [m] cushion travel open -> closed (paper section 2.2, typ. 0.6-1.0 mm)
    closed_force_n: 4500.0      # [N] clamp load of a 230 mm clutch (4-5 kN)
    shape: [0.15, 0.35, 0.50]   # [-] progressive load-deflection g(u) = c1 u + c2 u^2 + c3 u^3 (paper Figure 4 shape)
    softening_per_k: 0.0008     # [1/K] paper Figure 4 trend: ~15 % less clamp load at 200 degC than at 20 degC
    softening_ref_k: 293.15     # [K] paper Figure 4 room-temperature curve
    softening_min: 0.5          # [-] clamp-load factor never below this (guard)
    alpha: -0.110               # [-] paper eq. (1), plateau region of Figure 3
    beta: 0.110                 # [-] paper eq. (1), Figure 3
    p0_pa: 330000.0             # [Pa] paper: Figure 2 tests at 0.33 MPa
    mu_delta: 0.09              # [-] paper eq. (2)
    v_star_m_s: 0.5             # [m/s] paper eq. (2)
    f_temp_c: [100.0, 150.0, 200.0, 250.0, 275.0, 300.0, 325.0, 350.0]   # [degC] paper Figure 2 abscissae
    f_value: [0.400, 0.410, 0.405, 0.390, 0.355, 0.305, 0.255, 0.210]    # [-] paper Figure 2 trend (held outside)
    mu_floor: 0.02              # [-] friction coefficient kept positive (guard)

  engine:
    inertia_kg_m2: 0.20         # [kg m^2] crank train + flywheel + cover, 1.4-1.6 L petrol
    tau_s: 0.10                 # [s] torque build-up (manifold filling), paper refs [17,18]
    idle_rad_s: 83.8            # [rad/s] 800 rpm
    idle_gain_nm_s_rad: 2.0     # [N m s/rad] own idle governor (proportional on the net torque), 5 rad/s droop at 10 N m load
    curve_rad_s: [52.4, 83.8, 104.7, 157.1, 209.4, 314.2, 418.9, 523.6, 628.3, 680.7]  # [rad/s] 500..6500 rpm
    max_torque_nm: [80.0, 110.0, 140.0, 190.0, 230.0, 250.0, 250.0, 230.0, 200.0, 180.0]  # [N m] full load, 1.6 L NA petrol
    drag_torque_nm: [-10.0, -12.0, -13.0, -15.0, -18.0, -22.0, -27.0, -32.0, -37.0, -40.0]  # [N m] motoring friction + pumping

  actuator:
    tau_s: 0.02                 # [s] position servo of the bearing (paper refs [17,18])
    rate_max_m_s: 0.10          # [m/s] full stroke in ~0.1 s
    closed_margin_m: 0.0003     # [m] bearing travel beyond the closed point when closed (full clamp load)

  driveline:
    disc_inertia_kg_m2: 0.016   # [kg m^2] disc with damper hub 0.006 + gearbox input 0.010, at the input shaft
    gear_ratios: [3.615, 2.053, 1.393, 1.061, 0.837]   # [-] 5-speed C-segment gearbox (1st 3.6-3.8)
    final_drive: 3.94           # [-] C-segment final drive (3.9-4.2)
    shaft_stiffness_nm_rad: 10000.0  # [N m/rad] both drive shafts at the wheels (shuffle ~2.7 Hz in 1st)
    shaft_damping_nm_s_rad: 250.0    # [N m s/rad] damping ratio ~0.2 of the shuffle mode
    wheel_inertia_kg_m2: 3.2    # [kg m^2] 4 wheels + brake discs
    tyre_radius_m: 0.31         # [m] 205/55 R16 dynamic radius
    rolling_coeff: 0.012        # [-] passenger-car tyre on asphalt
    rolling_eps_m_s: 0.1        # [m/s] smooth sign of the rolling resistance at rest
    air_density_kg_m3: 1.2      # [kg/m^3] ISA at 20 degC
    drag_area_m2: 0.64          # [m^2] c_d 0.29 x 2.2 m^2
    gravity_m_s2: 9.81          # [m/s^2] standard gravity

  thermal:                      # one contact pair, axisymmetric finite volumes (paper section 4, Table 1)
    convection_w_m2k: 20.0      # [W/(m^2 K)] paper section 4, all air-exposed faces
    facing_thickness_m: 0.0035  # [m] facing on one side of the disc; its back (disc mid-plane) adiabatic, paper Figure 15
    facing_rho_c_k: [1540.0, 750.0, 0.70]   # [kg/m^3, J/(kg K), W/(m K)] clutch disc column of paper Table 1
    plate_rho_c_k: [7250.0, 540.0, 48.0]    # [kg/m^3, J/(kg K), W/(m K)] pressure plate column of paper Table 1
    plate_overhang_m: [0.0055, 0.0038]      # [m] plate ring beyond the facing inside / outside (the section of config/thermal.yaml, docs/thermal.md)
    plate_zone_edges_m: [0.0860, 0.1085]    # [m] radii of the plate thickness steps (config/thermal.yaml section)
    plate_zone_thickness_m: [0.0025, 0.0068, 0.0051]  # [m] inner lip, middle, outer zone (config/thermal.yaml section)
    cell_radial_m: 0.0015       # [m] radial cell size (own grid; radial gradients are small, paper: heat flows normal to the faces)
    cell_first_m: 0.0002        # [m] axial size of the cells at the friction surface (RK4 stable to ~2 ms)
    cell_growth: 1.3            # [-] axial growth of the cell size away from the friction surface
    cell_max_m: 0.0008          # [m] largest axial cell

  thermocouple:
    r_m: 0.0975                 # [m] pressure-plate thermocouple near the mean friction radius (drilled blind hole)
    z_m: 0.003                  # [m] 3 mm below the plate friction surface

  driver:                       # own launch controller: engine-speed PI acting on the bearing + pedal map (not the project's mMPC/baseline)
    approach_s: 0.15            # [s] fast approach from open to pre_kiss_m before the kiss point
    pre_kiss_m: 0.0006          # [m] bearing stops this far before the (cold) kiss point
    ramp_m_s: 0.004             # [m/s] bearing feed-forward ramp after the approach
    kp_m_s_rad: 0.00005         # [m s/rad] bearing PI on engine speed: loop poles ~ -10 rad/s at dT/dy ~ 0.1 N m/um, J_e 0.2
    ki_m_rad: 0.00015           # [m/rad] integral gain (zero at 3 rad/s)
    pedal_rise_s: 1.0           # [s] pedal from 0 to its launch value
    close_slip_rad_s: 8.0       # [rad/s] below this slip the bearing closes fully
    close_s: 0.25               # [s] bearing closing time to fully closed
    runaway_rad_s: 20.0         # [rad/s] engine this far above its reference with the bearing closed: the torque limit below acts in the launch too
    torque_limit_share: 0.9     # [-] closed but still slipping after close_s: engine torque limited to this share of the clutch capacity at zero slip (TCU torque intervention)
    open_s: 0.3                 # [s] bearing opening time after the engaged phase
    brake_decel_m_s2: 3.5       # [m/s^2] braking to rest after the engaged phase
    brake_lead_s: 0.35          # [s] the brake is released this long before the launch (the replay has no brake: its window starts 0.3 s before the clutch slips under load)

  designs:                      # vehicle designs (mass, grade, pedal, engine speed held while slipping); inertias are the nominal car's
    car:     {mass_kg: 1500.0, grade_rad: 0.00, pedal: 0.55, speed_rad_s: 170.0, engaged_s: 1.5, pause_s: 1.0}   # [kg, rad, -, rad/s, s, s] C-segment car, flat road
    loaded:  {mass_kg: 2100.0, grade_rad: 0.05, pedal: 0.75, speed_rad_s: 210.0, engaged_s: 1.0, pause_s: 0.6}   # [kg, rad, -, rad/s, s, s] car with 4 passengers and luggage, 5 % grade
    trailer: {mass_kg: 2900.0, grade_rad: 0.09, pedal: 0.90, speed_rad_s: 240.0, engaged_s: 0.6, pause_s: 0.4}   # [kg, rad, -, rad/s, s, s] car with a loaded trailer, 9 % grade
  sequences:                    # engagement sequences drawn for a case (a design per engagement); back-to-back trailer launches pass 250 degC
    - [car, trailer, trailer, trailer, trailer, trailer]    # [-] ~560 K contact peak (nominal)
    - [trailer, trailer, loaded, trailer, trailer, trailer] # [-] severe
    - [loaded, trailer, trailer, trailer, car, trailer, trailer]  # [-] mixed
  logging:
    rates_hz: [50.0, 100.0, 1000.0]     # [Hz] logging rates drawn from (issue #13: 50 Hz to 1 kHz)
    jitter_fraction: 0.1        # [-] std of the sample-time jitter / sample period, when jitter is on
    noise_scale: [0.5, 2.0]     # [-] range of the noise scale drawn (issue #13: x0.5 to x2)
    initial_temp_k: [298.0, 360.0]      # [K] range of the unknown initial clutch temperature, when on
    start_mid_s: [0.3, 1.0]     # [s] a log that starts mid-engagement begins this long after the first slip onset
    noise:                      # nominal sensor noise (std at noise scale 1)
      omega_rad_s: 0.15         # [rad/s] incremental speed sensor, filtered
      pos_m: 0.000001           # [m] bearing position sensor (LVDT, 14 bit over 10 mm, filtered)
      engine_torque_nm: 0.1     # [N m] ECU torque estimate (smooth)
      speed_m_s: 0.02           # [m/s] wheel-speed derived vehicle speed
      temp_k: 0.3               # [K] type-K thermocouple with cold-junction compensation

  effects:                      # hidden effects: shape families the candidates do not assume; size drawn in [lo, hi] (barely detectable .. large)
    fade_saturating:   {maps: friction_fade,       size: [0.01, 0.08], width_k: [15.0, 40.0], knee_k: [493.15, 523.15]}   # [-, K, K] f drops by size*(1-exp(-(T-knee)/width)) above the knee
    fade_knee_shift:   {maps: friction_fade,       size: [0.0008, 0.003], shift_k: [20.0, 60.0], energy_j: [100000.0, 200000.0]}  # [1/K, K, J] linear fade whose knee (250 degC) moves down by shift*(1-exp(-E/energy)) with the heat E into the pair
    fade_linear:       {maps: friction_fade,       size: [0.0008, 0.003]}                  # [1/K] the candidate's own shape (fade_per_k above 250 degC): the interval-coverage reference
    cushion_quadratic: {maps: cushion_softening,   size: [0.000003, 0.00001]}              # [1/K^2] clamp load factor loses size*(T_cs - 293 K)^2
    cushion_onset:     {maps: cushion_softening,   size: [0.001, 0.003], onset_k: [373.15, 443.15]}  # [1/K, K] extra linear softening above an onset temperature
    touch_energy:      {maps: touch_point_drift,   size: [0.00004, 0.00015], energy_j: [50000.0, 150000.0]}   # [m, J] kiss point moves by size*(1-exp(-E/energy)) (plate expansion with the heat E)
    slip_exponential:  {maps: slip_speed_friction, size: [0.04, 0.12], v0_m_s: [0.3, 1.2]}  # [-, m/s] mu loses size*exp(-v/v0) at low sliding speed
    pressure_saturating: {maps: pressure_friction, size: [0.03, 0.10], p_sat_pa: [60000.0, 150000.0]}  # [-, Pa] mu gains size*((1-exp(-p/p_sat)) - (1-exp(-p0/p_sat))): a pressure term that saturates, zero at p0
    convection_speed:  {maps: convection,          size: [3.0, 12.0]}                      # [W s/(m^3 K)] h = 20 + size*v_vehicle (ventilation by the driving)
    convection_const:  {maps: convection,          size: [40.0, 90.0]}                     # [W/(m^2 K)] h constant (the candidate's shape): coverage reference
    partition_temp:    {maps: heat_partition,      size: [1.5, 5.0], temp_k: [373.15, 473.15]}  # [-, K] facing share gamma x (1 + (size-1) (1 - exp(-(T_cm-298)/temp)))
    lag_second_order:  {maps: actuator_lag,        size: [0.01, 0.06], zeta: [0.6, 1.0]}  # [s, -] effective bearing = 2nd-order filter of the measured, time constant size
    lag_dead_time:     {maps: actuator_lag,        size: [0.005, 0.04]}                    # [s] effective bearing = measured delayed by size

  faults:                       # sensor faults (not physics): the data is wrong, the clutch is nominal
    torque_bias:    {size: [2.0, 8.0]}        # [N m] ECU torque estimate offset (a few % of a launch torque)
    torque_gain:    {size: [0.02, 0.08]}      # [-] ECU torque estimate gain error
    speed_scale:    {size: [0.003, 0.02]}     # [-] disc-speed sensor scale error (tooth count / radius)
    tc_lag:         {size: [0.5, 4.0]}        # [s] thermocouple first-order lag (bead in a deep hole)
    tc_offset:      {size: [1.0, 5.0]}        # [K] thermocouple offset (cold-junction error)
    channel_delay:  {size: [0.01, 0.05]}      # [s] constant delay of the bearing-position channel against the others

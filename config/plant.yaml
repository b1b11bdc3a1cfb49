# Plant parameters of the virtual dry-clutch TCU (schema: clutch_plant/params.py).
# Every value: "# [unit] source".  A C-segment car (~1.5 t with driver, 1.4-1.6 L petrol,
# 5-speed AMT with a 230 mm single-plate dry clutch).
#
# What sets the heat input of a launch (the dissipated energy is about
# (1/2) J_eq omega_lock^2 + road work during slip, J_eq = J_2 / i^2):
#   vehicle.mass_kg, vehicle.tyre_radius_m, driveline.gear_ratios[0],
#   driveline.final_drive_ratio (-> J_eq), the scenario's engine speed reference
#   (omega during slip and at lock-up) and slip time (road work), road grade.
# The flux per contact pair is Q / n_pairs / A: clutch.r_inner_m, r_outer_m, n_pairs.
/**/plant_node:
  ros__parameters:
    sim:
      substep_s: 0.005               # [s] plant sub-step; implicit midpoint rule, shuffle mode ~2.7 Hz, disc mode ~9 Hz
      control_period_s: 0.01         # [s] MPC sample time (docs/architecture.md, rates)
      kernel: python                 # [-] project choice: sub-step kernel auto | python | numba (clutch_core.jit), see below
      # python = the plain-Python reference; numba = the same source compiled (or an error); auto =
      # numba when it imports, else python.  Tested equal (test/test_plant_kernels.py).  python by
      # default: a process that selects numba pays its import and cache load (~1-3 s, and a compile
      # after each change of clutch_plant/kernels.py), more than it saves in one launch1 x 5 run;
      # batch runs select numba.  Figures: docs/figures/bench_plant.md

    friction:                        # eq. (1)-(2) of the paper and its Figure 2
      alpha: -0.110                  # [-] paper eq. (1), identified from Figure 3 (plateau region)
      beta: 0.110                    # [-] paper eq. (1), identified from Figure 3
      p0_pa: 330000.0                # [Pa] paper: p0 = 0.33 MPa, pressure of the Figure 2 tests
      mu_delta: 0.09                 # [-] paper eq. (2)
      v_star_m_s: 0.5                # [m/s] paper eq. (2)
      # f(theta) = mu_inf at p = p0 (eq. (1)), read off the trend of Figure 2 (facing data
      # sheet, paper ref [27]): a smooth plateau 100-250 degC (slight rise to a maximum
      # near 150-200 degC, typical of phenolic-resin organic facings), then the sharp
      # decline above 250 degC (resin decomposition, paper section 2.1; severe above
      # 330 degC).  Domain: below 100 degC the value at 100 degC is held (no data; cold
      # facings sit on the plateau), above 350 degC the value at 350 degC is held (the
      # facing is then destroyed; the model is not meant to run there).
      f_table_temp_c: [100.0, 150.0, 200.0, 250.0, 275.0, 300.0, 325.0, 350.0]   # [degC] Figure 2 abscissae
      f_table_value: [0.400, 0.410, 0.405, 0.390, 0.355, 0.305, 0.255, 0.210]    # [-] Figure 2 trend, see above
      fade_onset_k: 523.15           # [K] 250 degC: friction-fade onset (paper sec. 2.1, Figure 2 knee); the extra fade hook starts here and the sweep counts launches to it
      critical_temp_k: 573.15        # [K] 300 degC: the paper's critical point of the facing (abstract, sec. 1, sec. 5); the sweep counts launches to it
      fade_per_k: 0.0                # [1/K] nominal off: fade beyond the Figure 2 table (diagnosis hook)
      mu_floor: 0.02                 # [-] model guard: eq. (2) kept positive at p -> 0 on a hot facing
      f_corr_temp_c: [100.0, 350.0]  # [degC] knots of the f(theta) correction curve (diagnosis hook; the Figure 2 table's range)
      f_corr_value: [0.0, 0.0]       # [-] nominal none: added to f(theta), piecewise linear between the knots, end values held

    clutch:
      n_pairs: 2                     # [-] paper eq. (3): n = 2 (single disc, two facings)
      r_inner_m: 0.0775              # [m] 230 x 155 mm facing (DIN/ISO series, C-segment); brief: 0.075-0.08
      r_outer_m: 0.115               # [m] 230 mm facing outer diameter; brief: 0.11-0.12
      lever_ratio: 4.0               # [-] diaphragm spring finger lever, typ. 3.5-5 (Reik, LuK clutch handbook)
      touch_point_m: 0.0015          # [m] plate lift-off clearance 1.5 mm at the open end (typical 1-2 mm)
      touch_offset_m: 0.0            # [m] nominal 0: kiss-point offset hook (wear / adaptation)
      touch_drift_m_per_k: 0.0       # [m/K] nominal 0: kiss-point drift with temperature (diagnosis hook)
      touch_ref_temp_k: 298.0        # [K] reference temperature of the kiss point (paper: 298 K ambient)
      touch_corr_temp_c: [25.0, 300.0]   # [degC] knots of the kiss-point correction curve over the cushion temperature (diagnosis hook)
      touch_corr_m: [0.0, 0.0]       # [m] nominal none: added to the kiss point, piecewise linear, end values held

    cushion:                         # section 2.2, Figure 4 (paper ref [28])
      closed_deflection_m: 0.0008    # [m] cushion travel open -> closed, typ. 0.6-1.0 mm
      closed_force_n: 4500.0         # [N] clamp load, brief: 4-5 kN for a 230 mm clutch
      shape_c1: 0.15                 # [-] progressive load-deflection curve (Figure 4 shape)
      shape_c2: 0.35                 # [-] Figure 4 shape
      shape_c3: 0.50                 # [-] Figure 4 shape (c1 + c2 + c3 = 1)
      softening_per_k: 0.0008        # [1/K] Figure 4 trend: ~15 % less load at 200 degC than at 20 degC
      softening_ref_temp_k: 293.15   # [K] Figure 4: room-temperature curve
      softening_min: 0.5             # [-] model guard: softening saturates
      load_corr_temp_c: [25.0, 300.0]    # [degC] knots of the clamp-load correction curve over the cushion temperature (diagnosis hook)
      load_corr_value: [0.0, 0.0]    # [-] nominal none: clamp load x (1 + value), piecewise linear, end values held

    actuator:
      stroke_m: 0.010                # [m] throwout bearing stroke (closed at 4 x 2.3 mm = 9.2 mm)
      tau_s: 0.02                    # [s] electro-hydraulic/electro-mechanical position servo (paper refs [17,18])
      rate_max_m_s: 0.10             # [m/s] full stroke in ~0.1 s
      tob_lag_s: 0.0                 # [s] nominal 0: measured -> effective bearing lag (diagnosis hook)

    engine:
      inertia_kg_m2: 0.20            # [kg m^2] crank train + flywheel + clutch cover, 1.4-1.6 L petrol
      tau_s: 0.10                    # [s] torque build-up (manifold filling), paper refs [17,18]
      idle_speed_rad_s: 83.8         # [rad/s] 800 rpm
      stall_speed_rad_s: 52.4        # [rad/s] 500 rpm
      curve_speed_rad_s: [52.4, 83.8, 104.7, 157.1, 209.4, 314.2, 418.9, 523.6, 628.3, 680.7]  # [rad/s] 500..6500 rpm
      curve_max_torque_nm: [80.0, 110.0, 140.0, 190.0, 230.0, 250.0, 250.0, 230.0, 200.0, 180.0]  # [N m] full load, 1.6 L NA petrol
      curve_drag_torque_nm: [-10.0, -12.0, -13.0, -15.0, -18.0, -22.0, -27.0, -32.0, -37.0, -40.0]  # [N m] motoring friction + pumping

    driveline:
      disc_inertia_kg_m2: 0.006      # [kg m^2] 230 mm clutch disc with damper hub
      gearbox_input_inertia_kg_m2: 0.010   # [kg m^2] primary shaft + gears referred to the input
      gear_ratios: [3.615, 2.053, 1.393, 1.061, 0.837]   # [-] 5-speed C-segment gearbox; brief: 1st 3.6-3.8
      final_drive_ratio: 3.94        # [-] brief: 3.9-4.2
      shaft_stiffness_nm_rad: 10000.0  # [N m/rad] both drive shafts at the wheels (shuffle ~2.7 Hz locked in 1st)
      shaft_damping_nm_s_rad: 250.0  # [N m s/rad] damping ratio ~0.2 of the shuffle mode
      sync_torque_nm: 20.0           # [N m] synchronizer torque at the input (1st->2nd sync in ~0.1 s)
      shift_open_capacity_nm: 1.0    # [N m] project choice: 'clutch open' for the gear logic (a gear leaves only below this static capacity); far below launch torques (~100-300 N m), above the 0 N m of the kiss point

    vehicle:
      mass_kg: 1500.0                # [kg] C-segment car (~1.4 t kerb) + driver; brief 1450-1550
      wheel_inertia_kg_m2: 3.2       # [kg m^2] 4 wheels + brake discs (~0.8 each)
      tyre_radius_m: 0.31            # [m] 205/55 R16 dynamic radius
      rolling_coeff: 0.012           # [-] passenger-car tyre on asphalt
      rolling_speed_eps_m_s: 0.1     # [m/s] regularisation of the rolling-resistance sign at rest
      air_density_kg_m3: 1.2         # [kg/m^3] ISA at 20 degC
      drag_area_m2: 0.64             # [m^2] c_d 0.29 x 2.2 m^2
      gravity_m_s2: 9.81             # [m/s^2] standard gravity

    lumped_thermal:                  # 3-node RC model of one contact pair (clutch_plant/lumped_thermal.py)
      ambient_k: 298.0               # [K] paper section 4: bulk temperature 298 K
      initial_k: 298.0               # [K] start at ambient
      interface_capacity_j_k: 178.0  # [J/K] 1.5 mm pressure-plate skin (7250 kg/m^3, 540 J/kg/K, A = 0.0227 m^2) + half facing (1540, 750, 1.75 mm); Table 1
      bulk_capacity_j_k: 400.0       # [J/K] remaining 4.5 mm of a 6 mm effective plate; Table 1
      cushion_capacity_j_k: 100.0    # [J/K] half facing + 0.7 mm steel cushion segments; Table 1
      interface_bulk_conductance_w_k: 363.0   # [W/K] k 48 W/m/K x A / 3 mm; Table 1
      interface_cushion_conductance_w_k: 9.1  # [W/K] k 0.70 W/m/K x A / 1.75 mm facing; Table 1
      bulk_convection_w_k: 0.9       # [W/K] h = 20 W/m^2/K (paper section 4) x ~0.045 m^2 exposed
      cushion_convection_w_k: 0.45   # [W/K] h = 20 W/m^2/K x 0.0227 m^2

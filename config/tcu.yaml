# mMPC TCU controller, issue #4.  Schema, units and ranges: clutch_tcu/tcu_params.py.
# The plant's own limits (stroke, bearing speed limit, engine torque curves, idle speed,
# inertias, control period) are NOT repeated here: the controller reads config/plant.yaml.
# Weights are tolerances: each cost term is (error / tolerance)^2 (1e6 = practically off).
# Tuning rationale and measured effect: docs/mpc.md.
/**/tcu_node:
  ros__parameters:
    horizon: 20                    # [-] 20 x 10 ms = 0.2 s, issue #4 asks >= 20 at 10 ms
    osqp:
      eps_abs: 1.0e-5              # [-] scaled variables; applied-input error vs 1e-10 solve in docs/mpc.md (issue #4: <= 1e-4)
      eps_rel: 1.0e-5              # [-] as eps_abs
      max_iter: 400                # [-] real-time cap; an unfinished solve falls back to the shifted plan (docs/mpc.md)
      polishing: false             # [-] not needed at eps 1e-5 (docs/mpc.md)
      rho: 0.1                     # [-] OSQP default
      adaptive_rho_interval: 25    # [-] fixed (OSQP default 0 = time-based, not reproducible)
      check_termination: 5         # [-] tuning, docs/mpc.md
      backend: auto                # [-] auto | codegen | python: OSQP's generated C solver per bank member (built on first use, clutch_tcu/osqp_codegen.py) or the Python OSQP API; auto = codegen where a C compiler exists, else python with a log line (docs/mpc.md)
    phases:
      closing:                     # slipping, closing (launch, re-engagement); tuning, docs/mpc.md
        omega_engine_rad_s: 5.0    # [rad/s]
        omega_clutch_rad_s: 5.0    # [rad/s]
        slip_rad_s: 5.0            # [rad/s]
        position_m: 0.001          # [m] y vs eq. (3) inverse of the reference torque
        engine_torque_nm: 50.0     # [N m]
        position_cmd_m: 0.001      # [m]
        engine_torque_cmd_nm: 50.0 # [N m]
        position_step_m: 0.0002    # [m] per 10 ms step
        engine_torque_step_nm: 5.0 # [N m] per 10 ms step
        terminal_factor: 5.0       # [-]
        clutch_jerk_rad_s3: 1.0e+6   # [rad/s^3] off
      lockup:                      # approach to lock-up (|slip| < scheduler.lockup_slip_rad_s); tuning, docs/mpc.md
        omega_engine_rad_s: 5.0    # [rad/s]
        omega_clutch_rad_s: 5.0    # [rad/s]
        slip_rad_s: 1.0            # [rad/s]
        position_m: 0.001          # [m]
        engine_torque_nm: 50.0     # [N m]
        position_cmd_m: 0.001      # [m]
        engine_torque_cmd_nm: 50.0 # [N m]
        position_step_m: 0.00005    # [m] smoother clutch torque towards lock-up
        engine_torque_step_nm: 5.0 # [N m]
        terminal_factor: 5.0       # [-]
        clutch_jerk_rad_s3: 1.0e+6   # [rad/s^3] off
      engaged:                     # locked: close fully, deliver the torque demand; tuning, docs/mpc.md
        omega_engine_rad_s: 2.0 # [rad/s] off: speeds follow the vehicle
        omega_clutch_rad_s: 1.0e+6 # [rad/s] off
        slip_rad_s: 1.0e+6         # [rad/s] off (locked model: no slip)
        position_m: 0.0002         # [m] to the end of the stroke
        engine_torque_nm: 50.0     # [N m] to the torque demand
        position_cmd_m: 0.0005     # [m]
        engine_torque_cmd_nm: 20.0 # [N m]
        position_step_m: 0.001     # [m]
        engine_torque_step_nm: 5.0 # [N m]
        terminal_factor: 1.0       # [-]
        clutch_jerk_rad_s3: 1.0e+6   # [rad/s^3] off
      opening:                     # shift: hand the torque over, open to the kiss point; tuning, docs/mpc.md
        omega_engine_rad_s: 1.0e+6 # [rad/s] off
        omega_clutch_rad_s: 1.0e+6 # [rad/s] off
        slip_rad_s: 1.0e+6         # [rad/s] off
        position_m: 0.0002         # [m] to the kiss point
        engine_torque_nm: 10.0     # [N m] to zero
        position_cmd_m: 0.0005     # [m]
        engine_torque_cmd_nm: 20.0 # [N m]
        position_step_m: 0.001     # [m]
        engine_torque_step_nm: 5.0 # [N m]
        terminal_factor: 1.0       # [-]
        clutch_jerk_rad_s3: 1.0e+6   # [rad/s^3] off
      sync:                        # clutch open, gear change: engine speed to the new gear's; tuning, docs/mpc.md
        omega_engine_rad_s: 3.0    # [rad/s]
        omega_clutch_rad_s: 1.0e+6 # [rad/s] off: the synchroniser drives the disc
        slip_rad_s: 1.0e+6         # [rad/s] off
        position_m: 0.0005         # [m] wait at the kiss point
        engine_torque_nm: 100.0    # [N m]
        position_cmd_m: 0.001      # [m]
        engine_torque_cmd_nm: 100.0 # [N m]
        position_step_m: 0.001     # [m]
        engine_torque_step_nm: 5.0 # [N m]
        terminal_factor: 1.0       # [-]
        clutch_jerk_rad_s3: 1.0e+6   # [rad/s^3] off
    idle:
      margin_rad_s: 1.0            # [rad/s] soft bound 1 rad/s above idle: the applied trajectory stays >= idle (issue #4)
      linear_weight_per_rad_s: 100.0   # [1/(rad/s)] exact penalty, >> tracking weights (1/25 per (rad/s)^2)
      quadratic_tol_rad_s: 0.5     # [rad/s] tuning, docs/mpc.md
    scheduler:
      lockup_slip_rad_s: 20.0      # [rad/s] tuning, docs/mpc.md
      locked_slip_rad_s: 0.5       # [rad/s] tuning, docs/mpc.md
      locked_hold_steps: 3         # [-] 30 ms, tuning
      handover_torque_nm: 5.0      # [N m] torque handed over to ~0 before the clutch opens: no engine flare (tuning, docs/mpc.md)
      engine_torque_rate_nm_s: 2000.0  # [N m/s] 20 N m per step; typical ECU torque-request rate limit (tuning)
      accel_blend_s: 0.6           # [s] smooth onset of the engaged speed ramp (lock-up jerk, docs/mpc.md)
      accel_lead_s: 0.5            # [s] ramp mostly built up at the reference lock-up: no acceleration dip (docs/mpc.md)
      sync_position_kiss_fraction: 0.5   # [-] wait at half the kiss point while synchronising (mMPC sync target and the baseline's position)
      safe_idle_time_s: 0.5        # [s] safe mode engine-speed pull to idle (gentle, no stall; tuning)
    model:
      position_step_m: 1.0e-6      # [m] finite-difference step of dT/dy (stroke ~ 1e-2 m)
      relinearise_rel_tol: 0.05    # [-] 5 % of each entry: skip the refactorisation for smaller model changes (docs/mpc.md)
      min_slip_rad_s: 0.5          # [rad/s] eq. (2) linearised at v_s > 0 (v* = 0.5 m/s ~ 5 rad/s at R_m ~ 0.1 m)
      accel_window_steps: 5        # [-] 50 ms smoothing of the reference accelerations (tuning)
      conservative_facing_temp_k: 573.15   # [K] 300 degC: low-friction side of Figure 2 (no observer)
      conservative_cushion_temp_k: 473.15  # [K] 200 degC cushion side, softened spring (Figure 4 trend)
      ambient_temp_k: 298.0        # [K] bulk air temperature of section 4 (temperature-blind model)
      speed_scale_rad_s: 100.0     # [rad/s] QP variable scaling: engine/disc speeds are O(100 rad/s) (idle 83.8, config/plant.yaml); same tolerance meaning for every variable (clutch_tcu/qp.py)
    baseline:                      # the PI comparator (clutch_tcu/baseline.py); its gains are the scenario's `baseline`
      engine_integrator_limit_nm: 200.0   # [N m] anti-windup of the engine-speed PI, ~ the engine's full-load torque scale (tuning)
      clutch_integrator_limit_nm: 100.0   # [N m] anti-windup of the clutch-speed PI during the launch (tuning)
      clutch_torque_max_factor: 1.2       # [-] clutch torque demand <= 1.2 x max engine torque: room for the inertia torque at lock-up (tuning)
      lock_hold_steps: 1                  # [-] lock declared on the first step below the scenario's lock_slip_rad_s

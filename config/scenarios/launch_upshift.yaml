# Manoeuvre 3 of the paper (sections 3.3 and 5.3): vehicle launch followed by a 1st-2nd
# up-shift.  The clutch is opened fast for the shift (torque to zero), the synchronizer
# brings the disc to the 2nd-gear speed, the engine speed is pulled down by closed
# throttle, and the re-engagement slips briefly: its heat is small.  Less total heat and
# a shorter slip than manoeuvre 1.  Schema: clutch_plant/scenario.py.
scenario:
  ros__parameters:
    name: launch_upshift                # [-] shipped name
    description: "Launch then 1st-2nd up-shift (paper manoeuvre 3)"   # [-] paper section 3
    plant_params_file: ""               # [-] default config/plant.yaml
    cycle_s: 8.0                        # [s] launch + 1st-gear acceleration + shift + 2nd-gear cruise
    load_cycles: 5                      # [-] paper section 5: each manoeuvre is repeated 5 times (load cycles)
    road_grade_rad: 0.0                 # [rad] level road
    engine_ref:                         # gentler launch: ~2300 rpm
      knot_t_s: [0.0, 0.6, 2.40]        # [s] rise in 0.6 s; lock-up at 2.4 s
      knot_speed_rad_s: [83.8, 240.0, 240.0]   # [rad/s] idle -> 2300 rpm
    launch:
      gear: 1                           # [-] launch in 1st
      clutch_ref_start_s: 0.10          # [s] bearing travel to the kiss point first
      lock_s: 2.40                      # [s] shorter slip than manoeuvre 1
    engaged:
      accel_rad_s2: 60.0                # [rad/s^2] ~1.3 m/s^2 vehicle acceleration in 1st after lock-up
      max_speed_rad_s: 340.0            # [rad/s] ~3250 rpm
      close_time_s: 0.3                 # [s] bearing ramp to fully closed after lock-up
    upshift:
      enabled: true                     # [-] 1st -> 2nd
      gear: 2                           # [-] target gear
      trigger_speed_rad_s: 335.0        # [rad/s] ~3200 rpm shift point
      reengage_slip_rad_s: 80.0         # [rad/s] start closing when the engine is within 80 rad/s (the clutch pulls the rest)
      reengage_s: 0.3                   # [s] slip ramp of the re-engagement
      sync_timeout_s: 1.5               # [s] re-engage anyway after this time in 2nd
    baseline:                           # tuning of clutch_tcu/baseline.py (as launch1)
      engine_kp_nm_s_rad: 2.0           # [N m s/rad] ~10 rad/s bandwidth on J_e = 0.2 kg m^2
      engine_ki_nm_rad: 10.0            # [N m/rad] integral time 0.2 s
      engaged_kp_nm_s_rad: 8.0          # [N m s/rad] J_e + J_eq ~ 0.95 kg m^2
      engaged_ki_nm_rad: 20.0           # [N m/rad] integral time 0.4 s
      clutch_kp_nm_s_rad: 4.0           # [N m s/rad] ~5 rad/s bandwidth on J_eq ~ 0.75 kg m^2
      clutch_ki_nm_rad: 10.0            # [N m/rad] integral time 0.4 s
      lock_slip_rad_s: 2.0              # [rad/s] declare lock-up below this slip

# Manoeuvre 2 of the paper (sections 3.2 and 5.2): vehicle launch in which the engine
# speed rises suddenly in the first half second (higher slip speed, more heat), slip
# phase about 2.70 s, then 5 s engaged; repeated 5 times.  Schema: clutch_plant/scenario.py.
scenario:
  ros__parameters:
    name: launch2                       # [-] shipped name
    description: "Launch with a sudden engine speed rise in the first 0.5 s, slip ~2.70 s, 5 s engaged (paper manoeuvre 2)"   # [-] paper section 3
    plant_params_file: ""               # [-] default config/plant.yaml
    cycle_s: 7.70                       # [s] paper 5.2: 2.70 s slip + 5 s engaged
    load_cycles: 5                      # [-] paper section 5: each manoeuvre is repeated 5 times (load cycles)
    road_grade_rad: 0.0                 # [rad] level road
    engine_ref:                         # sudden rise (0.5 s vs 0.8 s in launch1), higher early slip speed and peak power
      knot_t_s: [0.0, 0.5, 2.88]        # [s] paper 3.2: rise in the first half second, down to lock-up
      knot_speed_rad_s: [83.8, 300.0, 296.0]   # [rad/s] idle -> 2860 rpm in 0.5 s, ~2830 rpm at lock-up (lead 02:14: ~34-36 kJ, FE rise <= 40 K)
    launch:
      gear: 1                           # [-] launch in 1st
      clutch_ref_start_s: 0.05          # [s] bearing travel to the kiss point first
      lock_s: 2.88                      # [s] reference lock-up; gives the paper 5.2 slipping phase of ~2.70 s
    engaged:
      accel_rad_s2: 0.0                 # [rad/s^2] hold the lock-up speed
      max_speed_rad_s: 296.0            # [rad/s] unused with accel 0
      close_time_s: 0.3                 # [s] bearing ramp to fully closed after lock-up
    upshift:
      enabled: false                    # [-] no gear change in manoeuvre 2
      gear: 2                           # [-] unused
      trigger_speed_rad_s: 330.0        # [rad/s] unused
      reengage_slip_rad_s: 40.0         # [rad/s] unused
      reengage_s: 0.3                   # [s] unused
      sync_timeout_s: 1.0               # [s] unused
    baseline:                           # tuning of clutch_tcu/baseline.py (as launch1)
      engine_kp_nm_s_rad: 2.0           # [N m s/rad] ~10 rad/s bandwidth on J_e = 0.2 kg m^2
      engine_ki_nm_rad: 10.0            # [N m/rad] integral time 0.2 s
      engaged_kp_nm_s_rad: 8.0          # [N m s/rad] J_e + J_eq ~ 0.95 kg m^2
      engaged_ki_nm_rad: 20.0           # [N m/rad] integral time 0.4 s
      clutch_kp_nm_s_rad: 4.0           # [N m s/rad] ~5 rad/s bandwidth on J_eq ~ 0.75 kg m^2
      clutch_ki_nm_rad: 10.0            # [N m/rad] integral time 0.4 s
      lock_slip_rad_s: 2.0              # [rad/s] declare lock-up below this slip

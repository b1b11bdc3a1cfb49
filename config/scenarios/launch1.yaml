# Manoeuvre 1 of the paper (sections 3.1 and 5.1): vehicle launch, slip phase about
# 3.45 s, then 5 s engaged; the load cycle is repeated 5 times (~42 s window).
# Schema: clutch_plant/scenario.py.
scenario:
  ros__parameters:
    name: launch1                       # [-] shipped name
    description: "Launch from rest, slip ~3.45 s, 5 s engaged (paper manoeuvre 1)"   # [-] paper section 3
    plant_params_file: ""               # [-] default config/plant.yaml
    cycle_s: 8.45                       # [s] paper 5.1: 3.45 s slip + 5 s engaged
    load_cycles: 5                      # [-] paper section 5: each manoeuvre is repeated 5 times (load cycles)
    road_grade_rad: 0.0                 # [rad] level road
    engine_ref:                         # brisk launch: engine raised to ~2800 rpm, held
      knot_t_s: [0.0, 0.8, 3.67]        # [s] rise in 0.8 s, then held
      knot_speed_rad_s: [83.8, 293.2, 293.2]   # [rad/s] idle 800 rpm -> 2800 rpm, a brisk launch (sets the heat: ~(1/2) J_eq w^2)
    launch:
      gear: 1                           # [-] launch in 1st
      clutch_ref_start_s: 0.05          # [s] bearing travel to the kiss point first
      lock_s: 3.67                      # [s] reference lock-up; gives the paper 5.1 slipping phase of ~3.45 s (heat on -> lock-up)
    engaged:
      accel_rad_s2: 0.0                 # [rad/s^2] hold the lock-up speed (urban cruise in 1st)
      max_speed_rad_s: 293.2            # [rad/s] unused with accel 0
      close_time_s: 0.3                 # [s] bearing ramp to fully closed after lock-up
    upshift:
      enabled: false                    # [-] no gear change in manoeuvre 1
      gear: 2                           # [-] unused
      trigger_speed_rad_s: 330.0        # [rad/s] unused
      reengage_slip_rad_s: 40.0         # [rad/s] unused
      reengage_s: 0.3                   # [s] unused
      sync_timeout_s: 1.0               # [s] unused
    baseline:                           # tuning of clutch_tcu/baseline.py for this car
      engine_kp_nm_s_rad: 2.0           # [N m s/rad] ~10 rad/s bandwidth on J_e = 0.2 kg m^2
      engine_ki_nm_rad: 10.0            # [N m/rad] integral time 0.2 s
      engaged_kp_nm_s_rad: 8.0          # [N m s/rad] J_e + J_eq ~ 0.95 kg m^2
      engaged_ki_nm_rad: 20.0           # [N m/rad] integral time 0.4 s
      clutch_kp_nm_s_rad: 4.0           # [N m s/rad] ~5 rad/s bandwidth on J_eq ~ 0.75 kg m^2
      clutch_ki_nm_rad: 10.0            # [N m/rad] integral time 0.4 s
      lock_slip_rad_s: 2.0              # [rad/s] declare lock-up below this slip

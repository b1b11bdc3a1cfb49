# clutch diagnose: measured-data validation and diagnosis settings (issue #6).
# Schema (unit, range, meaning): clutch_analysis/measured.py (MeasuredLimits) and
# clutch_analysis/diagnose.py (DiagnoseSettings).
diagnose_node:
  ros__parameters:
    measured:
      omega:
        max_abs: 1100.0       # [rad/s] 10 500 rpm: above any passenger-car or truck engine; rpm data exceed it
        min_peak: 20.0        # [rad/s] 190 rpm: an engine log always runs above idle/2; krpm data stay below
      pos:
        max_abs: 0.05         # [m] 50 mm: beyond any throwout bearing travel (typ. 8-12 mm); mm data exceed it
        min_peak: 0.0005      # [m] 0.5 mm: an engagement moves the bearing more than this
      torque:
        max_abs: 5000.0       # [N m] above heavy-truck engine torque (about 3000 N m)
        min_peak: 5.0         # [N m] a launch always needs more; kN m data stay below
      speed:
        max_abs: 100.0        # [m/s] 360 km/h
        min_peak: 0.0         # [m/s] a log may stand still
      grade:
        max_abs: 0.6          # [rad] 34 deg, steeper than any road; percent or degree data exceed it
        min_peak: 0.0         # [rad] flat road allowed
      mass:
        max_abs: 60000.0      # [kg] heavy truck with trailer
        min_peak: 300.0       # [kg] lighter than any car: t instead of kg
      temp_min_k: 200.0       # [K] -73 degC; degC data (20..400) fall below it
      temp_max_k: 1000.0      # [K] far above facing decomposition (about 600 K)
      max_dt_s: 0.5           # [s] slower logging cannot resolve an engagement; ms data exceed it
      min_dt_s: 0.00001       # [s] 100 kHz; us or ns time stamps fall below
      max_gap_factor: 20.0    # [1] a gap of more than 20 periods is a spliced or truncated log
      max_nan_run_samples: 3  # [samples] dropouts up to 3 samples are interpolated (30 ms at 100 Hz)
      min_samples: 50         # [samples] fewer cannot hold one engagement
      lock_slip_rad_s: 2.0    # [rad/s] |slip| below this counts as locked for segmentation (about 20 rpm)
      lock_min_s: 0.3         # [s] a locked interval this long ends an engagement
    input:                      # data as it comes (clutch_analysis/measured.py InputSettings, alignment.py)
      jitter_tol: 0.01          # [-] periods within 1 % of the median count as uniform (logger clock resolution); beyond: resampled onto a uniform grid
      decimate_min_ratio: 1.5   # [-] a log at least 1.5 x faster than the replay (150 Hz for 100 Hz) is low-pass filtered and decimated to the replay period
      fir_periods: 4.0          # [-] anti-alias FIR half length 4 replay periods (81 taps at 1 kHz -> 100 Hz): gain 1.0005 / 1.004 / 0.998 at 2.7 / 9 / 30 Hz (shuffle, disc mode), 0.50 at the 50 Hz Nyquist rate, 0.13 at 60 Hz
      max_delay_s: 0.1          # [s] channel delays searched up to 0.1 s (CAN gateways and sensor filters: a few to tens of ms)
      min_delay_s: 0.005        # [s] delays from half a replay period (5 ms) are corrected; smaller ones are below the replay's time resolution
      warm_start_k: 5.0         # [K] a thermocouple 5 K (17 x its 0.3 K noise) above the nominal initial temperature at the log start: the log starts warm
      pre_heat_max_w_m2: 600000.0 # [W/m^2] pre-start flux searched up to 6e5 W/m^2 per contact pair (a heavy launch peaks near 4e5)
      initial_temp_span_k: 150.0 # [K] initial-temperature search range: +-75 K around a warm thermocouple start, nominal to +150 K for a log without thermocouple that starts mid-engagement (a clutch after a few launches)
    replay:
      window_min_pos_m: 0.004   # [m] bearing beyond 4 mm: within 2 mm of the nominal kiss point (6 mm = 4 x 1.5 mm, plant.yaml)
      window_pre_s: 0.3         # [s] replay starts 0.3 s before slip under load (covers a 0.3 s actuator lag)
      window_post_s: 0.5        # [s] 0.5 s after lock-up: two periods of the ~9 Hz disc mode, lock-up transient decayed
      slip_rad_s: 2.0           # [rad/s] |slip| above which a sample is slipping (about 20 rpm)
      restart_smooth_samples: 10 # [samples] restarts use a 21-sample (0.2 s) local quadratic fit of the measured speeds
      observer_tau_s: 0.1       # [s] engine-speed observer: 1 N m of clutch-torque error shows as 0.5 rad/s (J_e 0.2 kg m^2, 3 noise sigmas); keeps the hot-facing replay stable
      locked_start_accel_s: 0.1 # [s] a window starting locked takes its shaft twist from the engine torque and the acceleration over the last 0.1 s (10 samples at 100 Hz: noise / 3, shorter than the ~2.7 Hz shuffle period)
      segment_s: 1000.0         # [s] restart period of the speeds inside a window (1000: never, the observer suffices)
      thermo_stride: 10         # [samples] temperatures compared at 10 Hz (they change over seconds)
      virtual_probe_r_m: 0.0975 # [m] suggested pressure-plate thermocouple: near the mean friction radius (R_m, plant.yaml radii)
      virtual_probe_z_m: 0.003  # [m] 3 mm below the plate friction surface: typical drilled thermocouple depth
      thermal_shifts_rad_s: [0.0, 0.0001, 0.00018, 0.00032, 0.00056, 0.001, 0.0018, 0.0032, 0.0056, 0.01, 0.018, 0.032, 0.056, 0.1, 0.18, 0.32, 0.56, 1.0, 1.8, 3.2, 5.6, 10.0, 18.0, 32.0, 56.0, 100.0, 180.0, 320.0, 560.0, 1000.0]  # [1/s] log-spaced 1e-4..1e3: < 1e-5 K from the FE model (test_diagnose_replay.py)
      thermal_rel_tol: 1.0e-12  # [-] keeps ~90 directions
      h_lo_w_m2k: 2.0           # [W/(m^2 K)] lowest h the thermal basis covers (still air, well below the paper's 20)
      h_hi_w_m2k: 200.0         # [W/(m^2 K)] highest h (strongly ventilated bell housing)
      pre_heat_s: 1.0           # [s] a log that starts slipping under load: the facing was heated over 1 s before (a nuisance flux is fitted with the initial temperature; a heavy launch slips 3.4 s)
      facing_temp_error_k: 0.15   # [K] error of the replayed facing (interface) temperature the clutch torque sees, its effect on the outputs carried in the verdict budget (with the cushion's, in quadrature): the independent finite-volume model of the same section (clutch_analysis/independent.py) differs from the replay by 0.10-0.16 K RMS at the facing on 7-engagement logs to 592 K (the FE mesh: < 0.5 K at the peak, docs/thermal.md; docs/diagnose.md)
      cushion_temp_error_k: 0.6   # [K] the same for the cushion-side temperature (facing back at R_m, clamp-load softening and kiss point): the replay is 0.3-0.6 K cooler there than the independent model on those logs
      step_error_order: 1.0     # [-] step-halving (Richardson) estimate of the replay's time-step error, carried in the verdict budget: p = 1 is conservative (the centred-input replay converges at ~1.6 from 5 to 2.5 ms: 0.060 -> 0.020 rad/s disc speed against a 0.1 ms plant, docs/diagnose.md)
    generator:
      sample_period_s: 0.01       # [s] 100 Hz logging = the plant control period (plant.yaml sim.control_period_s); generate(sample_period_s=...) for 50 Hz .. 1 kHz
      plant_substep_s: 0.0002     # [s] the rig's plant at 0.2 ms, 25 x finer than plant.yaml sim.substep_s 5 ms: step_replay takes end-of-step inputs (first order), at 0.2 ms within ~0.03 rad/s of the continuous trace (0.82 rad/s disc speed at 5 ms, 0.24 at 0.5 ms against 0.1 ms; docs/diagnose.md)
      default_recipe: "launch,heavy*3,hill_start*2,heavy"   # [-] 7 engagements; severe ones back to back pass 250 degC (nominal facing peak 592 K with the 2.5/6.8/5.1 mm plate; the earlier 8-engagement "launch,heavy*4,hill_start,heavy*2" reached 597 K with the 3/7/12 mm plate and reaches 714 K with this one)
      thermocouple_r_m: 0.0975    # [m] pressure-plate thermocouple near the mean friction radius
      thermocouple_z_m: 0.003     # [m] 3 mm below the plate friction surface (drilled blind hole)
      noise:
        omega_rad_s: 0.15         # [rad/s] 1.4 rpm: incremental speed sensor after 100 Hz filtering
        pos_m: 0.000001           # [m] 1 um: bearing position sensor (LVDT, 14 bit over 10 mm, filtered)
        engine_torque_nm: 0.1     # [N m] ECU torque estimate: model-based and smooth at 100 Hz (its bias is not modelled)
        clutch_torque_nm: 1.5     # [N m] bench torque flange, 0.3 % of 500 N m
        speed_m_s: 0.02           # [m/s] wheel-speed derived vehicle speed
        temp_k: 0.3               # [K] type-K thermocouple with cold-junction compensation
      driver:
        kp_nm_s_rad: 3.0          # [N m s/rad] engine speed PI of the rig driver/ECU (settles in ~0.3 s with J_e 0.2)
        ki_nm_rad: 15.0           # [N m/rad] engine speed PI integral gain
        ref_rise_s: 0.6           # [s] engine speed reference rise idle -> launch speed
        pre_kiss_m: 0.0005        # [m] bearing approach ends 0.5 mm before the nominal kiss point
        approach_s: 0.15          # [s] fast approach open -> ramp start
        open_s: 0.3               # [s] clutch opening after the engaged phase
        torque_rise_s: 0.5        # [s] wanted clutch torque rise at the launch
        close_slip_rad_s: 10.0    # [rad/s] near lock-up the bearing closes fully
        close_s: 0.3              # [s] closing time near lock-up
        torque_margin: 0.8        # [-] the TCU keeps 20 % of the engine's full load for its speed control
        brake_decel_m_s2: 4.0     # [m/s^2] firm braking to rest
        closed_margin_m: 0.0003   # [m] bearing 0.3 mm beyond the closed point (full clamp load)
      manoeuvres:
        launch:                   # paper manoeuvre 1 style: flat road, nominal car
          mass_kg: 1500.0         # [kg] plant.yaml vehicle.mass_kg
          grade_rad: 0.0          # [rad] flat
          launch_speed_rad_s: 160.0   # [rad/s] 1530 rpm
          slip_s: 4.0             # [s] longest slip phase
          launch_torque_nm: 100.0 # [N m] wanted clutch torque while slipping
          engaged_s: 2.0          # [s] engaged phase
          engaged_torque_nm: 10.0 # [N m] gentle acceleration
          pause_s: 1.0            # [s] at rest before the launch
        hill_start:               # 12 % grade
          mass_kg: 1500.0         # [kg] nominal car
          grade_rad: 0.12         # [rad] 12 % hill
          launch_speed_rad_s: 200.0   # [rad/s] 1900 rpm
          slip_s: 5.0             # [s] longest slip phase
          launch_torque_nm: 150.0 # [N m] road load 35 N m at the engine + acceleration
          engaged_s: 1.5          # [s]
          engaged_torque_nm: 5.0  # [N m]
          pause_s: 0.8            # [s]
        heavy:                    # loaded car with trailer on a grade: the severe case
          mass_kg: 3000.0         # [kg] car + loaded trailer
          grade_rad: 0.10         # [rad] 10 % grade
          launch_speed_rad_s: 240.0   # [rad/s] 2300 rpm
          slip_s: 6.0             # [s] longest slip phase
          launch_torque_nm: 190.0 # [N m] road load 64 N m at the engine + acceleration (engine max ~240 N m)
          engaged_s: 0.5          # [s]
          engaged_torque_nm: 5.0  # [N m]
          pause_s: 0.3            # [s]
      effects:                    # realistic magnitudes of the hidden effects (uniform draw)
        fade_per_k: {lo: 0.0015, hi: 0.004}            # [1/K] f drops 0.075-0.2 at 300 degC (Fig. 2 knee steeper)
        softening_per_k: {lo: 0.0020, hi: 0.0035}      # [1/K] 2.5-4.4 x the nominal Fig. 4 trend
        touch_offset_m: {lo: 0.00008, hi: 0.00015}     # [m] 0.08-0.15 mm facing wear / adjuster error at the plate
        touch_drift_m_per_k: {lo: 0.000001, hi: 0.000002}  # [m/K] 0.1-0.2 mm per 100 K stack expansion
        convection_w_m2k: {lo: 50.0, hi: 90.0}         # [W/(m^2 K)] ventilated housing, 2.5-4.5 x the paper's 20
        partition_scale: {lo: 3.0, hi: 6.0}            # [-] 3-6 x Charron's gamma (poor plate contact)
        mu_delta: {lo: 0.16, hi: 0.24}                 # [-] paper 0.09: stronger slip-speed dependence
        v_star_m_s: {lo: 1.2, hi: 2.0}                 # [m/s] paper 0.5
        beta: {lo: 0.20, hi: 0.28}                     # [-] paper 0.11
        tob_lag_s: {lo: 0.04, hi: 0.10}                # [s] hydraulic release bearing lag
    diagnosis:
      noise_ratio_threshold: 1.3   # [-] a channel disagrees when its replay RMSE exceeds 1.3 x its budget: sensor noise and replay accuracy in quadrature (null replays of generated data: 1.0-1.15, bench/bench_diagnose.py)
      min_score: 0.3               # [-] a cause must explain >= 30 % of the excess (above-noise) held-out error
      min_delta_bic: 10.0          # [-] and improve BIC by >= 10 ("very strong", Kass & Raftery 1995)
      min_extra_score: 0.3         # [-] a further cause must explain >= 30 % of what the first leaves
      min_significance: 3.0        # [-] ... with a parameter >= 3 sigma (autocorrelation-inflated) away from nominal
      tie_rel: 0.1                 # [-] two causes tie when their held-out mean square errors (noise included) differ by < 10 %
      tie_t: 2.0                   # [-] ... or their per-engagement held-out loss difference is not significant (|t| < 2, about 5 %)
      confusion_corr: 0.9          # [-] ... and are confused when their fitted corrections correlate this much
      separation_ratio: 3.0        # [-] a measurement separates two causes when their predictions differ by 3 sensor sigmas (RMS)
      max_causes: 2                # [-] at most two causes are combined in the extended model
      complete_score: 0.99         # [-] no second cause is sought when the first removes 99 % of the above-noise held-out error
      max_pool: 3                  # [-] a second cause is tried among the three remaining candidates that best explain the current residual
      joint_design_points: 128     # [-] Sobol sample of the joint box, evaluated with the two plain starts in one batch (~2 s); the best row starts the joint fit
      max_nfev: 25                 # [-] model calls per least-squares fit (each call is one batch: a ladder of trust radii with their difference stencils)
      xtol: 0.0001                 # [-] relative step tolerance: 1e-4 of a parameter is far below its uncertainty
      stop_sigma: 0.1              # [-] a fit stops when the Gauss-Newton model puts the optimum within 0.1 standard errors (further RSS gain < 0.01 s^2)
      loeo_steps: 1                # [-] Gauss-Newton steps per left-out fold (1 = one-step approximation)
      interval_level: 0.95         # [-] reported intervals: 95 % (profile likelihood, widened to the engagement jackknife's t interval)
      rel_step: 0.01               # [-] finite-difference step as a fraction of the parameter scale
      lb_lags: 20                  # [-] Ljung-Box lags (0.2 s at 100 Hz)
      temp_bins_c: [100.0, 200.0, 250.0, 300.0]   # [degC] facing-temperature ranges of the residual table (250: fade onset, Fig. 2)
      sigma_floor:
        omega_rad_s: 0.01          # [rad/s] noise floor (quantisation of a 0.1 rpm resolution)
        torque_nm: 0.05            # [N m] noise floor
        speed_m_s: 0.001           # [m/s] noise floor
        temp_k: 0.02               # [K] noise floor
      replay_accuracy:             # RMS error of the replay twin on noise-free nominal generated data (bench/bench_diagnose.py --accuracy), added to the noise in quadrature for the verdict
        omega_rad_s: 0.031         # [rad/s] measured 0.010 (engine) / 0.019 (disc) with the default recipe and the 2.5/6.8/5.1 mm plate (facing to 592 K); kept at the 0.017 / 0.031 of the previous recipe and 3/7/12 mm plate (facing to 597 K), which covers both (0.025 / 0.054 with untwisted starts)
        torque_nm: 0.5             # [N m] not compared on generated data (no torque channel); ~0.1 % of a launch torque
        speed_m_s: 0.0007          # [m/s] measured 0.00041 (previous plate and recipe: 0.00068; untwisted starts 0.00099)
        temp_k: 0.016              # [K] measured 0.0113 (previous plate and recipe: 0.0158; untwisted 0.023), plate thermocouple
      sensor_sigma:                # noise of a sensor that is not fitted yet (separating measurement)
        torque_nm: 1.5             # [N m] bench torque flange, 0.3 % of 500 N m
        temp_k: 0.3                # [K] type-K thermocouple
        speed_m_s: 0.02            # [m/s] vehicle speed
    candidates:                    # fit bounds and scales (plausible physical ranges)
      fade_per_k: {lo: 0.0, hi: 0.01, scale: 0.002}              # [1/K] up to 0.5 loss of f at 300 degC
      softening_per_k: {lo: 0.0, hi: 0.006, scale: 0.001}        # [1/K] 0..7 x the Fig. 4 trend
      touch_offset_m: {lo: -0.0008, hi: 0.0008, scale: 0.0002}   # [m] +-0.8 mm plate travel (wear/adjuster)
      touch_drift_m_per_k: {lo: -0.00001, hi: 0.00001, scale: 0.000002}  # [m/K] +-1 mm per 100 K
      convection_w_m2k: {lo: 2.0, hi: 200.0, scale: 20.0}        # [W/(m^2 K)] still air .. ventilated (replay.h_* bounds)
      partition_scale: {lo: 0.1, hi: 16.0, scale: 1.0}           # [-] gamma x 0.1 .. 16 (gamma 0.06: 0.006 .. 0.98)
      mu_delta: {lo: 0.0, hi: 0.4, scale: 0.05}                  # [-] paper 0.09
      v_star_m_s: {lo: 0.05, hi: 5.0, scale: 0.5}                # [m/s] paper 0.5
      beta: {lo: -0.2, hi: 0.5, scale: 0.05}                     # [-] paper 0.11
      tob_lag_s: {lo: 0.0, hi: 0.3, scale: 0.03}                 # [s] up to 0.3 s bearing lag
      fade_increment: {lo: 0.0, hi: 0.3, scale: 0.02}            # [-] drop of f(theta) per spline segment (monotone fade: >= 0); 0.3 = most of the Figure 2 plateau 0.4
      load_increment: {lo: 0.0, hi: 0.4, scale: 0.02}            # [-] relative clamp-load loss per spline segment (monotone softening: >= 0)
      touch_increment: {lo: -0.0005, hi: 0.0005, scale: 0.00005} # [m] kiss-point change per spline segment (either sign); +-0.5 mm, the range of touch_offset_m's bound / 1.6
      te_bias_nm: {lo: -30.0, hi: 30.0, scale: 2.0}              # [N m] ECU torque-estimate bias: a few per cent of the 250 N m full load, bound at 12 %
      te_gain: {lo: -0.2, hi: 0.2, scale: 0.02}                  # [-] ECU torque-estimate gain error (a few per cent in practice, bound at 20 %)
      te_delay_s: {lo: -0.05, hi: 0.1, scale: 0.01}              # [s] engine-torque channel late (> 0) or early against the speeds: CAN message age up to 10 sample periods
      we_scale: {lo: -0.05, hi: 0.05, scale: 0.005}              # [-] engine-speed sensor scale (tooth count / filter gain), +-5 %
      wc_scale: {lo: -0.05, hi: 0.05, scale: 0.005}              # [-] clutch-speed sensor scale, +-5 %
      tc_offset_k: {lo: -30.0, hi: 30.0, scale: 1.0}             # [K] thermocouple offset (cold-junction / position error)
      tc_lag_s: {lo: 0.0, hi: 20.0, scale: 0.5}                  # [s] thermocouple lag (sheathed type-K: 0.5-5 s)
    curves:                        # correction-curve families of the physical candidates (monotone splines over temperature)
      segments: [3]                # [-] spline members tried per family beside the linear law; the held-out error picks the member (3 segments: saturating, knee-shifted and quadratic shapes within ~5 % of their range)
      fade_lo_c: 150.0             # [degC] the friction curve starts at 150 degC (Figure 2 plateau, below any resin decomposition)
      load_lo_c: 25.0              # [degC] the clamp-load curve starts at ambient (Figure 4 reference)
      touch_lo_c: 25.0             # [degC] the kiss-point curve starts at ambient (touch_ref_temp_k)
      min_span_k: 20.0             # [K] a family's spline is tried only when the data's hottest replayed temperature lies 20 K above its first knot

# ROS-layer parameters of the node graph (issue #5): QoS, lockstep, fault handling.
# Schema (units, ranges, meaning): clutch_ros/graph_params.py.  The physics is in
# plant.yaml / thermal.yaml / tcu.yaml; this file only says how the nodes talk.
# Keyed `/**/<node>:` (and `/**:` for what every node shares), so the sections also match a
# node started in a namespace (`-r __ns:=/car1`).  A node loads this file and its own
# (plant.yaml, tcu.yaml, thermal.yaml) as its defaults even when started without arguments;
# `--params-file` and `-p` override single keys on top (docs/ros.md, parameters).
# `clutch run` passes it to every node with --params-file (after the node's own file) and
# overrides graph.realtime, graph.controller and graph.measurement_readers from its options.
/**:
  ros__parameters:
    scenario: launch1             # [-] manoeuvre of a node started without `-p scenario:=` (config/scenarios/launch1.yaml, the paper's manoeuvre 1), as the ROS demos run their defaults
    engagements: 0                # [-] 0 = the scenario's load_cycles (5, paper section 5), as `clutch run`/`clutch simulate` without -n
    autostart: true               # [-] project choice: a node started alone (`ros2 run`) configures and activates itself, as the demos run; `clutch run` and the launch file set false and drive the lifecycle services (docs/ros.md, lifecycle)
/**/plant_node:
  ros__parameters:
    graph:
      cpu_index: 0                  # [-] the plant (and `clutch run`'s recorder, which follows this value) on the first CPU; -1: no pinning
      realtime: false               # [-] default sim-time lockstep (deterministic); `clutch run --realtime` sets true
      truth_thermal_model: full     # [-] issue #5: the plant's true temperatures come from the FULL FE model
      qos_depth: 1000               # [messages] 1 kHz needs ~100 (brief); 1000 = 1 s of lockstep steps of headroom for the recorder
      measurement_readers: [tcu_node, thermal_node]   # [-] start gate: the nodes (names relative to the plant's namespace) whose `measurements` readers must be matched before step 0; `clutch run` adds its graph_recorder
      command_writers: [tcu_node]   # [-] start gate: and whose `commands` writers (a `ros2 topic echo` reader or a foreign writer counts for nothing)
      start_timeout_s: 60.0         # [s] node start-up (python + imports + FE factorisation) is 2-10 s on a loaded 2-core box
      start_settle_s: 0.5           # [s] DDS endpoint matching after the graph is discovered (measured < 0.1 s here)
      lockstep_timeout_s: 2.0       # [s] a lockstep step takes ~1 ms; 2 s only expires on a lost message or a dead TCU (a loaded CI box can stall a process for tenths of a second)
      absent_after_misses: 5        # [-] 5 lost commands in a row = TCU gone: stop waiting (hold) until it is back
      radial_every_steps: 10        # [steps] inner/outer radii at 10 Hz (Fig. 16 curves; mean radius every step); halves the messages per step
      clock_every_steps: 10         # [steps] /clock at 10 Hz of sim time (+ the last step): every node stamps from the step index, none runs a sim-time timer; each /clock wakes the TCU, the observer and the recorder (docs/ros.md, per-step cost)
      diagnostics_every_steps: 10   # [steps] 10 Hz diagnostics (REP 107-style status rate)
      finish_timeout_s: 10.0        # [s] wait for every reader to acknowledge the last step before exit
      input_range_margin: 0.01      # [-] project choice: 1 % of each range absorbs a QP solution's feasibility tolerance at a bound; inf, 1 m or 1e6 N m are far outside
      stamp_window_s: 0.05          # [s] real time only (lockstep: nothing after step k): 5 periods, the TCU's safe-state commands are stamped up to stale_measurement_periods (<= 5) past its last measurement
/**/tcu_node:
  ros__parameters:
    graph:
      cpu_index: 1                  # [-] TCU and observer share the second CPU: the TCU's controller keeps its caches (10.2-10.4x vs 7.8-8.3x unpinned, docs/ros.md); -1: no pinning
      realtime: false               # [-] as plant_node
      controller: default           # [-] issue #5: the TCU runs the mMPC (issue #4): 'default' = clutch_tcu.controllers.DEFAULT_CONTROLLER (mmpc), its one home; `clutch run --controller`
      qos_depth: 1000               # [messages] as plant_node
      command_readers: [plant_node, thermal_node]   # [-] start gate: the TCU reads measurements (i.e. joins the plant's gate) only once these nodes' `commands` readers are matched
      estimate_writers: [thermal_node]   # [-] start gate: and this node's `observer/estimate` writer (so estimate 0 cannot be lost)
      lockstep_timeout_s: 1.0       # [s] wait this long for the observer before falling back; < plant_node's 2 s, so the plant still gets the command
      stale_measurement_periods: 3  # [periods] issue #5: stale data detected within 5 control periods (3 + one timer tick)
      observer_stale_periods: 3     # [periods] an estimate older than 30 ms is not used (ROM step 10 ms, thermal.yaml)
      observer_rejoin_waits: 3      # [steps] a restarted observer gets its first command only after DDS repairs the new reader's stream (0.7 s seen here, up to a writer heartbeat): wait for it instead of racing on
      lockstep_watchdog_s: 2.0      # [s] sim time stops with the plant: wall-clock watchdog, > any start-up hiccup
      safe_actuator_pos_m: 0.0      # [m] y = 0: clutch fully open (config/plant.yaml convention)
      safe_engine_torque_nm: 0.0    # [N m] no torque request (controllers with their own safe_command hold idle instead)
      drop_command_fraction: 0.0    # [-] fault injection off (the HIL test sets 0.1)
      drop_seed: 1                  # [-] reproducible drops
      diagnostics_every_steps: 10   # [steps] 10 Hz
      estimate_keep_periods: 100    # [periods] 1 s of estimates kept: far beyond observer_stale_periods and the lockstep lag (one step)
      timing_window_steps: 1000     # [steps] p50/p99 of the last 10 s of controller steps on `timing`
      lockstep_tick_max_s: 0.05     # [s] timeout/watchdog checks at >= 20 Hz wall: a lost observer is detected within lockstep_timeout_s + 50 ms
      lockstep_ticks_per_timeout: 5 # [-] and at least 5 checks per lockstep_timeout_s (a test shortens it to 0.02 s)
      input_range_margin: 0.01      # [-] project choice: 1 % of each range absorbs a QP solution's feasibility tolerance at a bound; inf, 1 m or 1e6 N m are far outside
      stamp_window_s: 0.05          # [s] a measurement at most 5 periods after the last one (the plant publishes every step); an estimate at most 5 periods after the last measurement (it is one ahead)
/**/thermal_node:
  ros__parameters:
    graph:
      cpu_index: 1                  # [-] with the TCU: it runs while the TCU waits for the plant; -1: no pinning
      qos_depth: 1000               # [messages] as plant_node
      radial_every_steps: 10        # [steps] as plant_node
      diagnostics_every_steps: 10   # [steps] 10 Hz
      estimate_readers: [tcu_node]  # [-] start gate: the observer reads measurements (joins the plant's gate) only once these nodes' `observer/estimate` readers are matched
      command_writers: [tcu_node]   # [-] start gate: and their `commands` writers (its input)
      input_range_margin: 0.01      # [-] project choice: 1 % of each range absorbs a QP solution's feasibility tolerance at a bound; inf, 1 m or 1e6 N m are far outside
      stamp_window_s: 0.05          # [s] a command at most 5 periods after the TCU's last (commands are per step: gaps are drops or safe-state steps, <= 5); a restarted TCU is a new writer

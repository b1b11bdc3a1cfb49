# Demo sweep of `clutch sweep` (schema: clutch_fleet/spec.py): vehicle mass x road grade x
# ambient temperature, 2 x 2 x 2 = 8 cases of launch 1 with the mMPC and the lumped thermal
# model, 5 back-to-back launches each.  Run by scripts/main.sh -> results/sweeps/demo/.
sweep:
  ros__parameters:
    name: demo                      # [-] output directory results/sweeps/demo
    scenario: launch1               # [-] paper manoeuvre 1 (config/scenarios/launch1.yaml)
    controller: mmpc                # [-] the paper's multiple MPC (clutch simulate's default)
    thermal: lumped                 # [-] 3-node lumped model: ~1 s per launch, keeps the main job short
    temps: estimate                 # [-] the controller sees the observer's estimate (clutch simulate's default)
    engagements: 5                  # [-] back-to-back launches per case (the paper's 5 load cycles, section 5)
    design: full_factorial          # [-] every combination of the levels below
    seed: 0                         # [-] unused by a full factorial
    samples: 0                      # [-] unused by a full factorial
    map_x: plant.vehicle.mass_kg    # [-] calibration map: x axis
    map_y: scenario.road_grade_rad  # [-] calibration map: y axis
    map_panels: ambient_k           # [-] one panel per ambient temperature
    factors:
      plant.vehicle.mass_kg: [1500.0, 2100.0]     # [kg] nominal C-segment car (plant.yaml), and loaded with a trailer-like extra 600 kg
      scenario.road_grade_rad: [0.0, 0.12]        # [rad] level road, and a 12 % hill start (examples/measured hill starts)
      ambient_k:                                  # [K] paper's 298 K bulk temperature, and a hot 318 K (45 degC) day
        set: [plant.lumped_thermal.ambient_k, plant.lumped_thermal.initial_k, thermal.ambient_temp_k, thermal.initial_temp_k]
        values: [298.0, 318.0]
    cases: []                       # [-] only a table design lists cases

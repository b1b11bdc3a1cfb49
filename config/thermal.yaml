# Thermal FE model of one contact pair (facing + pressure plate) and its ROM, issue #3.
# Paper: "Simulation of engagement control in automotive dry-clutch and temperature field
# analysis through finite element model" (../shared/paper/), section 4 and Table 1.
# The facing radii are NOT here: they are the plant's (config/plant.yaml, one definition).
/**/thermal_node:
  ros__parameters:
    dt_s: 0.01               # [s] = 10 ms control period (docs/architecture.md "Rates"); CN converged at 10-40 ms, docs/thermal.md
    restart_jump_w_m2: 50000.0  # [W/m^2] ~10 % of a launch peak flux per pair (docs/thermal.md): a larger jump restarts CN
    initial_temp_k: 298.0    # [K] start at the bulk air temperature, section 4
    ambient_temp_k: 298.0    # [K] bulk temperature of the convection, section 4
    convection_w_m2k: 20.0   # [W/(m^2 K)] on all air-exposed surfaces, section 4 (fit parameter for measured data)
    facing:
      thickness_m: 0.0035    # [m] facing ~3.5 mm each side of the disc (typical 200-240 mm clutch, docs/thermal.md)
      material:              # clutch disc column of Table 1
        density_kg_m3: 1540.0        # [kg/m^3] Table 1
        conductivity_w_mk: 0.70      # [W/(m K)] Table 1
        specific_heat_j_kgk: 750.0   # [J/(kg K)] Table 1
    plate:
      material:              # pressure plate column of Table 1
        density_kg_m3: 7250.0        # [kg/m^3] Table 1
        conductivity_w_mk: 48.0      # [W/(m K)] Table 1
        specific_heat_j_kgk: 540.0   # [J/(kg K)] Table 1
      inner_overhang_m: 0.0055       # [m] ring inner edge 5.5 mm inside the facing; identified with the section (docs/thermal.md "Plate section")
      outer_overhang_m: 0.0038       # [m] ring outer edge 3.8 mm outside the facing; identified with the section (docs/thermal.md "Plate section")
      # Section identified from the paper's headline figures (docs/thermal.md "Plate section",
      # bench/sweep_plate_section.py --identify): the paper gives no drawing, only "a reduced
      # thickness in the internal zone" (sec. 5.1).  With the plant's own heat, launch 1 must rise
      # 30-35 K per slip and reach 430-450 K after five cycles at the inner AND mean radius, launch 2
      # rise 30-40 K and end hotter.  Those bands leave one family of sections: ~6.8 mm under most
      # of the facing (its heat capacity keeps ~80 % of each rise) with a thin inner lip (the facing's
      # inner edge would otherwise lose half its rise to the unheated overhang).  Smallest margin to
      # the bands: 0.23 K (launch 2 rise <= 40 K).  Ring 1.08 kg; a production-like 5/8/12 mm
      # section (1.88 kg) reaches 396 K with the same heat.
      zone_edges_fraction: [0.30, 0.78]        # [-] radial zone edges (fractions of the ring span 72.0-118.8 mm): lip to 86.0 mm, middle to 108.5 mm
      zone_thickness_m: [0.0025, 0.0068, 0.0051]  # [m] 2.5 mm inner lip, 6.8 mm middle, 5.1 mm outer zone; identified, docs/thermal.md
    interface:
      model: charron                 # [-] eq. (5), each body heated by its share (section 4); 'conjugate' = perfect contact
      partition_scale: 1.0           # [-] factor on Charron's gamma, 1 = eq. (5) (fit parameter for measured data)
      contact_conductance_w_m2k: 0.0 # [W/(m^2 K)] 0 = decoupled bodies as in the paper (fit parameter)
    mesh:                            # converged to < 0.5 K, study in docs/thermal.md
      radial_size_m: 0.0015          # [m] docs/thermal.md convergence study
      first_layer_m: 0.0001          # [m] docs/thermal.md convergence study
      growth_ratio: 1.2              # [-] docs/thermal.md convergence study
      max_layer_m: 0.0015            # [m] docs/thermal.md convergence study
    rom:
      method: krylov                 # [-] Krylov + balanced truncation, chosen against POD in bench/bench_thermal.py, docs/thermal.md
      shifts_rad_s: [0.0, 0.001, 0.01, 0.03, 0.1, 0.3, 1.0, 3.0, 10.0, 30.0, 100.0]  # [1/s] log-spaced 0 .. ~1/dt, docs/thermal.md
      rel_tol: 1.0e-9                # [-] docs/thermal.md
      max_order: 120                 # [-] cap of the Krylov basis, docs/thermal.md
      order: 16                      # [-] after balanced truncation: error/cost study in bench/bench_thermal.py, docs/thermal.md
      kernel: python                 # [-] project choice: the ROM step's mat-vec auto | python | numba (clutch_core.jit)
      # python = numpy (BLAS), the reference; numba = the compiled loop (equal to 1e-12 relative,
      # test/test_thermal_models.py); auto = numba when it imports.  python: the compiled step is no
      # faster (the step's cost is its Python API, docs/figures/bench_plant.md) and a node would pay
      # numba's import and cache load

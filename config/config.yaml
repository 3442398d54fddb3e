# The default sand-boiling sweep: a scaled-down column that finishes in minutes on 2 cores.
#
# Scale-downs (each one stated, none breaks the physics the study asks about):
#  - box: 5 cm x 5 cm, periodic lateral faces (no wall friction / Janssen arching: a wall effect the
#    study does not need), 150 spheres instead of the paper's 3000 in a walled box (config/paper.yaml);
#  - viscosity: water's 1e-6 m^2/s would put tau within 1e-3 of 1/2 at dx = 1.25 mm and the time step
#    that keeps drho/rho <= 2% (see README), so the simulated viscosity is raised until tau = 0.6
#    (numerics.viscosity_scaling: to_tau). The factor is printed by `python -m solver check` and stored
#    in every result (attribute fluid_viscosity and numerics_json.viscosity_scale_factor). The critical
#    gradient is a force balance and is unchanged; Darcy velocities and the bed's response time scale
#    with 1/viscosity, so the run is 0.6 s of simulated time instead of the paper's 20 s.
study: sand_boiling
# hydraulic gradients across the bed: from 0 to well above i_c = 0.987, dense near i_c
gradients: [0.0, 0.5, 0.8, 0.9, 0.95, 1.0, 1.05, 1.1, 1.25]
# the ramp run: the same bed under a gradient rising linearly in time, 0 -> 1.1 over 2.2 s (di/dt = 0.5
# per s; the bed responds within ~0.05 s, i.e. within 0.025 of i): its stress path against the constant-
# gradient runs (results/ramp.nc, results/plots/stress_path.png, ramp.md). Its largest gradient is below
# the sweep's, so every run keeps the same time step. Remove the section to skip it.
ramp:
  gradient_to: 1.1
  ramp_s: 2.2
packing:
  n_particles: 150
  diameter_m: 0.01
  particle_density_kg_m3: 2700.0     # the paper's "2.7" is g/cm^3 (Gs = 2.7)
  fluid_density_kg_m3: 1000.0        # buoyancy-reduced gravity during deposition, no fluid solve
  box_m: [0.05, 0.05, 0.2]           # z: insertion height
  periodic_xy: true
  seed: 7
  ke_per_particle_threshold_j: 1.0e-10
  max_speed_threshold_m_s: 1.0e-3
  max_time_s: 10.0
  contact:
    particle_particle: {kn_n_m: 1.0e4, kt_n_m: 2.86e3, restitution: 0.3, friction: 0.5}
    particle_wall: {kn_n_m: 1.0e4, kt_n_m: 2.86e3, restitution: 0.3, friction: 0.5}
column:
  lateral: periodic
  plate_gap_cells: 2                 # free fluid between the bottom pressure face and the support plate
  # clear fluid above the bed, room to expand: above i_c the bed lifts off as a plug and reaches the
  # DEM lid (one cell below the top face) at ~0.3 s with 4 diameters at i = 1.25; 6 keep it free
  # until after the profile time below
  headroom_diameters: 6.0
  fluid:
    density_kg_m3: 1000.0
    viscosity_m2_s: 1.0e-6           # water; scaled as stated above
  contact:
    particle_particle: {kn_n_m: 1.0e4, kt_n_m: 2.86e3, restitution: 0.3, friction: 0.5}
    particle_wall: {kn_n_m: 1.0e4, kt_n_m: 2.86e3, restitution: 0.3, friction: 0.5}
  numerics:
    # 6 cells per diameter: the critical gradient and the layer stresses are force balances (the
    # seepage force equals the pressure drop across the bed whatever the drag error); resolution
    # changes the permeability (Darcy velocity) and the response time. See README ("resolution").
    cells_per_diameter: 6
    stencil: D3Q19
    collision: TRT
    precision: float32
    # the paper's weighting B = phi (MISSION eq. 12): at tau 0.6 it gives the packed bed's
    # permeability within 1% of Kozeny-Carman at 8 cells/d (tests/coupling/test_permeability.py) and
    # 1.38x in this bed's interior at 6 cells/d (1.54x with the whole bed's gradient, loose ends
    # included; report.md); Noble-Torczynski leaks through the partially saturated shells of a
    # packed bed (about 2x Kozeny-Carman at 8 cells/d, 3.0x here). The force balances (i_c, layer
    # stresses) are the same with both; the Darcy velocity and how fast the lifted bed expands are not
    psm_weighting: paper
    solid_fraction: overlap
    viscosity_scaling: to_tau
    tau_target: 0.6
    # phi is re-mapped once some grain has moved 0.02 cells since the last map (u_s every step): the
    # bed below i_c barely moves, and the map was 46% of a coupled step (1.27 of 2.77 ms; 0.22 ms
    # with the skin). Seepage runs 11-13 s -> 7-9 s; layer ratios below 0.9 i_c change by < 0.6%
    # against mapping every step (0 = every step; bound and test: solver/coupling/step.py)
    remap_displacement_cells: 0.02
  duration_s: 0.6
  output_interval_s: 0.02
analysis:
  # five equal layers of a bed 5.4 grains deep: each layer is about one grain thick, so the stress is
  # Love-Weber with a slab weight (analysis/stress.py) and compared with Terzaghi's principle on the
  # actual specimen (measured solid above and pore pressure); `python -m analysis.floors
  # results/sweep.nc` and results/plots/report.md state the issue's floors per layer
  layers: 5
  # the seepage flow is established within ~0.05 s (scaled viscosity); above i_c the bed lifts off
  # as a plug, expands by ~1.3% at 0.2 s and ~2.3% at 0.3 s, and later reaches the DEM lid below the
  # top face, so the profile is a snapshot taken at 0.3 s, before that
  profile_time_s: 0.3
threads:
  pack: 2
  seep: 1

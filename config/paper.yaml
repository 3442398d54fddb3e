# The paper's scene: 3000 spheres, d = 1 cm, 2700 kg/m^3, gravity-packed in a square walled box,
# pressure faces at the bottom and top, 20 s of seepage at gradients below and above i_c = 0.987.
#   snakemake -j2 --configfile config/paper.yaml
# Expected run time on 2 cores: see README ("The paper's scene") - an hour or more, not minutes:
# 120 x 120 x 142 cells and 3000 particles, 237 000 coupled steps for 20 s of simulated time; the
# i = 1.2 run took 1 h 18 min end to end (50.9 steps/s, 2 threads, a fast phase of the VM; 1 h 33 min
# before the rigid-body runs were packed per plane), i = 0.5 ran at 61.5 steps/s before that change:
# 1-1.3 h per gradient, 2-3x that in slow phases.
study: sand_boiling_paper
output_dir: results/paper
gradients: [0.5, 0.9, 1.02, 1.2]
# The ramp run (README, "The ramp run") is off here: on this scene it is one more job of hours. To see
# the paper's bed under a rising gradient, uncomment (about 1-3 h for 20 s on 2 cores):
# ramp:
#   gradient_to: 1.2
#   ramp_s: 20.0
packing:
  n_particles: 3000
  diameter_m: 0.01
  particle_density_kg_m3: 2700.0
  fluid_density_kg_m3: 1000.0
  box_m: [0.15, 0.15, 0.45]
  periodic_xy: false
  seed: 2011
  ke_per_particle_threshold_j: 1.0e-10
  max_speed_threshold_m_s: 1.0e-3
  max_time_s: 20.0
  contact:
    particle_particle: {kn_n_m: 1.0e4, kt_n_m: 2.86e3, restitution: 0.3, friction: 0.5}
    particle_wall: {kn_n_m: 1.0e4, kt_n_m: 2.86e3, restitution: 0.3, friction: 0.5}
column:
  lateral: wall                      # the paper's square box keeps its walls
  plate_gap_cells: 2
  headroom_diameters: 5.0
  fluid:
    density_kg_m3: 1000.0
    viscosity_m2_s: 1.0e-6
  contact:
    particle_particle: {kn_n_m: 1.0e4, kt_n_m: 2.86e3, restitution: 0.3, friction: 0.5}
    particle_wall: {kn_n_m: 1.0e4, kt_n_m: 2.86e3, restitution: 0.3, friction: 0.5}
  numerics:
    cells_per_diameter: 8
    stencil: D3Q19
    collision: TRT
    precision: float32
    # the paper's weighting B = phi (MISSION eq. 12): at this tau 0.6 and 8 cells/d a packed bed's
    # permeability is within 1% of Kozeny-Carman (tests/coupling/test_permeability.py), about 2x with
    # noble_torczynski; see config/config.yaml
    psm_weighting: paper
    solid_fraction: overlap
    viscosity_scaling: to_tau
    tau_target: 0.6
    # phi re-mapped once a grain has moved 0.02 cells (u_s every step), as in config/config.yaml:
    # measured on this scene's first 30 steps after the pack (2 threads), 93 -> 49 ms per step
    remap_displacement_cells: 0.02
  duration_s: 20.0
  output_interval_s: 0.5
analysis:
  layers: 5
  profile_time_s: 10.0
threads:
  pack: 2
  seep: 2

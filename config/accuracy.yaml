# Settings grid of the speed-vs-accuracy workflow (workflow/accuracy.smk); validated by
# analysis/accuracy/config.py. Every point is one real solver run.
drag:                       # Zick & Homsy (1982) simple-cubic array, K vs reference
  concentration: 0.125
  cells_per_diameter: [6, 8, 10]
  weighting: [noble_torczynski, paper]
  solid_fraction: [overlap, linear]
  precision: [float32, float64]
  collision: TRT
  tau: 0.8
  viscous_times: 3.0
permeability:               # random periodic packing, porosity 0.40, k vs Kozeny-Carman
  spheres: 64
  porosity: 0.40
  seed: 0
  cells_per_diameter: [6, 8]
  weighting: [noble_torczynski, paper]
  solid_fraction: overlap
  precision: float32
  collision: TRT
  tau: 0.6
  steps: 800
poiseuille:                 # body-force channel, relative L2 error of the steady profile
  resolution: [8, 16, 32]
  stencil: [D3Q15, D3Q19]
  collision: [BGK, TRT]
  precision: [float64]
  tau: 0.8
restitution:                # head-on particle-wall impact, dt = t_c / N
  steps_per_contact: [10, 20, 50]
  restitution: 0.5
stability_lbm:              # 3-D Taylor-Green vortex toward tau -> 1/2
  size: 32
  tau_minus_half: [0.002, 0.005, 0.01, 0.03, 0.1]
  velocity: [0.02, 0.05, 0.1, 0.2]
  collision: [BGK, TRT]
  steps: 1500
stability_dem:              # undamped elastic gas: energy error vs dt = t_c / N
  steps_per_contact: [1.5, 2, 3, 5, 10, 20, 50]
  contact_times: 400
criteria:                   # refusal floors turning the map into solver/limits_measured.json (not targets:
  drag_error: 0.20          #   a scene asks for more with `accuracy:`). 20% ~ Kozeny-Carman's own spread
  restitution_error: 0.02   #   (Carman 1937): coarser, the LBM is no better than the correlation it replaces
  dem_energy_error: 0.01
  darcy_error: 0.01         # Darcy velocity error caused by drho/rho (pressure_channel)

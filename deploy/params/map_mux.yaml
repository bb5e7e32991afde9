# map_mux: one per building, serving every robot (services/map_mux/README.md).
alignment_file: ""              # "" = alignment.yaml beside the building file, if present
startup_align_method: ransac    # floors with no stored / given transform: closed | ransac | refine | pso
require_confirmed: false        # switch a robot's map only on a confirmed FloorState
seed: 0                         # RNG seed of RANSAC / PSO at start
align:                          # services/map_mux/alignment.py AlignSettings
  pso:                          # core_align.PsoParams
    n_particles: 100            # the paper's swarm size
    max_iterations: 400
  pso_paper_bounds: true        # the paper's bound (10)-(11): twice the larger map's size
  ransac:                       # core_align.RansacParams
    inlier_m: 0.5               # feature farther than this after the fit is an outlier [m]
  refine:                       # core_refine.RefineParams
    max_correspondence_m: 1.0
    min_correspondence_m: 0.15
    max_shift_m: 2.0            # a refinement that moves farther from the feature fit is rejected

# The authors' trunk (Promayon & Baconnier 2008) made specific to their own MRI diaphragm
# (Craighero et al. 2005), calibrated to the paper's measured ΔV, then predicted over a real
# breathing trace. The report shows the paper's Table 1 beside phrenic's prediction.
# Schema: docs/case.md. Run: phrenic run samples/case-authors-mri.yaml --out out/case-authors-mri
name: authors-mri
description: >-
  The authors' trunk (refined once, 643 particles, materials in physical units), registered onto the
  283-node MRI diaphragm of the same group (end-expiration), its muscle strength fitted to the
  paper's measured end-inspiration ΔV (466 ml), then driven by an ExtMarker chest trace (138 s).
patient:
  surface: mri-diaphragm.pml
  axes: LSA          # +x left, +y superior, +z anterior (docs/registration.md, "The MRI diaphragm's axes")
  units: mm
template: trunk-healthy.yaml
measured:            # the paper's Table 1, experiment
  delta_V_ml: 466
  delta_L_mm: 9.13
  delta_H_mm: 2.00
  delta_R_mm: 0.00
columns:
  paper, model:      # the paper's Table 1, model
    delta_V_ml: 438
    delta_L_mm: 9.73
    delta_H_mm: 13.30
    delta_R_mm: 8.80
calibration:
  type: delta_v
  free: [active_tension]
  sigma: {dV: 4.66}
trace:
  file: breathing-UAC-1-N-138-6.csv
  max_duration_s: 60      # the first minute (whole breaths)
simulation:
  # the error against run time: at half the step, and the trunk registered one refinement finer
  error_estimate: time_step_and_refine
seed: 1

# A synthetic twin: the patient's surfaces are made by phrenic itself (tests/make_twin_case.cpp),
# so the answer is known. The healthy sample's rest diaphragm and its end-inspiration diaphragm with
# active_tension 0.26 N/mm (the sample's 0.2 × 1.3), both shifted by (12, -8, 5) mm, remeshed and
# given 0.3 mm of noise. The run registers the sample onto the shifted rest diaphragm and fits
# active_tension to the reference surface: it should come back near 0.26.
# Schema: docs/case.md. Run: phrenic run samples/case-twin.yaml --out out/case-twin
name: twin
synthetic: true
description: >-
  Synthetic twin (made by phrenic, not measured): the healthy sample with a known active tension
  of 0.26 N/mm. The fit starts from the sample's 0.2 N/mm and is judged against the known value.
patient:
  surface: twin/patient.vtp
  axes: LSA
reference:
  surface: twin/reference.vtp
  axes: LSA
template: trunk-healthy.yaml
measured:            # the twin's own end-inspiration measures (make_twin_case prints them)
  delta_V_ml: 520.215
  delta_L_mm: 28.4254
  delta_H_mm: 25.5167
  delta_R_mm: 11.5016
calibration:
  type: reference
  free: [active_tension]
  sigma: {surface: 0.3}
simulation:
  error_estimate: time_step_and_refine
seed: 1

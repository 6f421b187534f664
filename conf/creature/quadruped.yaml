# A 12-DoF quadruped: four legs of hip abduction, hip pitch and knee (paper Figure 1).
name: quadruped

# Table 1, EL_d1: the workbench 0.30 m below the camera, extra light (the paper's "lighting").
# Everything else (camera, bar, markers, Fig. 7(a) position variants p1..p5 _straight /
# _deflected) comes from table1_base.yaml; see that file for every key and its default.
extends: table1_base.yaml
table:
  below_camera: 0.30
lighting:
  preset: lighting

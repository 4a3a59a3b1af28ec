# Table 1, NL_d4: the workbench 0.60 m below the camera, natural light.
# Everything else (camera, bar, markers, Fig. 7(a) position variants p1..p5 _straight /
# _deflected) comes from table1_base.yaml; see that file for every key and its default.
extends: table1_base.yaml
table:
  below_camera: 0.60
lighting:
  preset: natural

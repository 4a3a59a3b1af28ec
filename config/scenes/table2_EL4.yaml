# Table 2, EL_4: as NL_4 (two bars, four markers, a hand over bar_b) under extra light.
extends: table2_NL4.yaml
lighting:
  preset: lighting

# One human hand seen in one image (pixels of the raw image, u right, v down).
float64[4] box                    # u_min v_min u_max v_max [px]
float64[2] center                 # hand centre (u, v) used by Eq. 11 [px]
float64 score                     # detector confidence 0..1
string backend                    # "mediapipe" or "onnx"

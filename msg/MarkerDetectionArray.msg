# All markers detected in one image. header.stamp is the image's stamp; header.frame_id is the
# camera optical frame (leading '/' stripped), e.g. "left_hand_camera".
Header header
uint32 image_width                # [px]
uint32 image_height               # [px]
float64[9] K                      # camera matrix used, row-major [px]
float64[] D                       # plumb_bob distortion used (k1 k2 p1 p2 k3)
MarkerDetection[] markers

# The hands detected in one image. header.stamp = the image's stamp.
Header header
HandDetection[] hands

# The LiDAR path with camera perception but no fused semantic images (the rows of the
# paper's Table 2 without image fusion).
image_fusion:
  enabled: false

# ESPNetv2 (Mehta et al., CVPR 2019) at width s = 0.5, trained on Cityscapes at 1024x512 by
# the authors (EdgeNets, MIT licence): perception/espnetv2.hpp builds it on LibTorch from the
# legacy state dict in ../shared. Published Cityscapes val mIoU at 1024x512: s 0.5 53.9 %,
# 1.0 60.1 %, 1.5 63.8 %, 2.0 66.4 %. Its 20 outputs map into semfuse15 by the label space's
# 'cityscapes_trainid' table; scores come at half the input resolution.
# The image keeps its aspect: scaled by image_scale (1.0 here: the camera's own pixels),
# padded to the encoder's stride of 16, the padding cropped off again (docs/perception.md
# says how to choose the scale against the frame rate).
task: segmentation
model: ../shared/models/espnetv2_cityscapes/espnetv2_s_0.5_city_1024x512.pth
format: espnetv2
width: 0.5
input: {resize: scale, image_scale: 1.0, stride: 16, scale: 0.00392156862745098, mean: [0.485, 0.456, 0.406], std: [0.229, 0.224, 0.225], rgb: true}
labels: cityscapes_trainid
classes: 20

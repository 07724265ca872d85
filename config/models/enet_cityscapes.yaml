# ENet (Paszke et al. 2016) trained on Cityscapes: e-lab's Torch7 model, read by OpenCV DNN.
# The paper runs a comparable light segmentation CNN on the RGB images (Sec. 3.2).
# Its 20 classes map into semfuse15 by the label space's 'cityscapes' table.
task: segmentation
model: ../shared/models/enet_cityscapes/enet-model.net
format: torch7
input: {width: 1024, height: 512, resize: stretch, scale: 0.00392156862745098, mean: [0, 0, 0], std: [1, 1, 1], rgb: true}
labels: cityscapes
classes: 20

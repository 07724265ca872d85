# semfuse15: the default label space (DESIGN.md, "Conventions").
# Class ids are the positions in `classes` (0..14). Label files use 255 for "unknown".
# ground: the class lies on the ground plane (label propagation's ground reset keeps it).
# dynamic: the class can move (temporal smoothing alpha_dyn, map horizon, virtual scans).
name: semfuse15
unknown_id: 255
classes:
  - {name: road,          color: [128,  64, 128], ground: true,  dynamic: false}
  - {name: sidewalk,      color: [244,  35, 232], ground: true,  dynamic: false}
  - {name: building,      color: [ 70,  70,  70], ground: false, dynamic: false}
  - {name: barrier,       color: [190, 153, 153], ground: false, dynamic: false}
  - {name: pole,          color: [153, 153, 153], ground: false, dynamic: false}
  - {name: traffic-sign,  color: [220, 220,   0], ground: false, dynamic: false}
  - {name: vegetation,    color: [107, 142,  35], ground: true,  dynamic: false}
  - {name: terrain,       color: [152, 251, 152], ground: true,  dynamic: false}
  - {name: sky,           color: [ 70, 130, 180], ground: false, dynamic: false}
  - {name: person,        color: [220,  20,  60], ground: false, dynamic: true}
  - {name: bicycle,       color: [119,  11,  32], ground: false, dynamic: true}
  - {name: car,           color: [  0,   0, 142], ground: false, dynamic: true}
  - {name: truck,         color: [  0,   0,  70], ground: false, dynamic: true}
  - {name: water,         color: [ 40, 160, 220], ground: false, dynamic: false}
  - {name: other-object,  color: [255, 140,  40], ground: false, dynamic: false}

# Mapping tables of external label spaces into semfuse15: [external id, external name, semfuse15
# class or ~ for "no counterpart" (unknown)]. Every table lists every external class, in order.
mappings:
  # The 20 classes of ENet trained on Cityscapes (shared/models/enet_cityscapes/enet-classes.txt).
  cityscapes:
    - [0, Unlabeled, ~]
    - [1, Road, road]
    - [2, Sidewalk, sidewalk]
    - [3, Building, building]
    - [4, Wall, barrier]
    - [5, Fence, barrier]
    - [6, Pole, pole]
    - [7, TrafficLight, traffic-sign]
    - [8, TrafficSign, traffic-sign]
    - [9, Vegetation, vegetation]
    - [10, Terrain, terrain]
    - [11, Sky, sky]
    - [12, Person, person]
    - [13, Rider, person]
    - [14, Car, car]
    - [15, Truck, truck]
    - [16, Bus, truck]
    - [17, Train, truck]
    - [18, Motorcycle, bicycle]
    - [19, Bicycle, bicycle]
  # The 19 Cityscapes train classes in train-id order, then background: ESPNetv2's 20 outputs
  # (shared/models/espnetv2_cityscapes; the authors' loader puts the ignored pixels last).
  cityscapes_trainid:
    - [0, road, road]
    - [1, sidewalk, sidewalk]
    - [2, building, building]
    - [3, wall, barrier]
    - [4, fence, barrier]
    - [5, pole, pole]
    - [6, traffic light, traffic-sign]
    - [7, traffic sign, traffic-sign]
    - [8, vegetation, vegetation]
    - [9, terrain, terrain]
    - [10, sky, sky]
    - [11, person, person]
    - [12, rider, person]
    - [13, car, car]
    - [14, truck, truck]
    - [15, bus, truck]
    - [16, train, truck]
    - [17, motorcycle, bicycle]
    - [18, bicycle, bicycle]
    - [19, background, ~]
  # The 80 COCO classes in detector output order (coco.names). Only street classes map;
  # animals and household objects have no semfuse15 counterpart and are dropped.
  coco:
    - [0, person, person]
    - [1, bicycle, bicycle]
    - [2, car, car]
    - [3, motorcycle, bicycle]
    - [4, airplane, ~]
    - [5, bus, truck]
    - [6, train, truck]
    - [7, truck, truck]
    - [8, boat, ~]
    - [9, traffic light, traffic-sign]
    - [10, fire hydrant, other-object]
    - [11, stop sign, traffic-sign]
    - [12, parking meter, other-object]
    - [13, bench, other-object]
    - [14, bird, ~]
    - [15, cat, ~]
    - [16, dog, ~]
    - [17, horse, ~]
    - [18, sheep, ~]
    - [19, cow, ~]
    - [20, elephant, ~]
    - [21, bear, ~]
    - [22, zebra, ~]
    - [23, giraffe, ~]
    - [24, backpack, ~]
    - [25, umbrella, ~]
    - [26, handbag, ~]
    - [27, tie, ~]
    - [28, suitcase, ~]
    - [29, frisbee, ~]
    - [30, skis, ~]
    - [31, snowboard, ~]
    - [32, sports ball, ~]
    - [33, kite, ~]
    - [34, baseball bat, ~]
    - [35, baseball glove, ~]
    - [36, skateboard, ~]
    - [37, surfboard, ~]
    - [38, tennis racket, ~]
    - [39, bottle, ~]
    - [40, wine glass, ~]
    - [41, cup, ~]
    - [42, fork, ~]
    - [43, knife, ~]
    - [44, spoon, ~]
    - [45, bowl, ~]
    - [46, banana, ~]
    - [47, apple, ~]
    - [48, sandwich, ~]
    - [49, orange, ~]
    - [50, broccoli, ~]
    - [51, carrot, ~]
    - [52, hot dog, ~]
    - [53, pizza, ~]
    - [54, donut, ~]
    - [55, cake, ~]
    - [56, chair, ~]
    - [57, couch, ~]
    - [58, potted plant, ~]
    - [59, bed, ~]
    - [60, dining table, ~]
    - [61, toilet, ~]
    - [62, tv, ~]
    - [63, laptop, ~]
    - [64, mouse, ~]
    - [65, remote, ~]
    - [66, keyboard, ~]
    - [67, cell phone, ~]
    - [68, microwave, ~]
    - [69, oven, ~]
    - [70, toaster, ~]
    - [71, sink, ~]
    - [72, refrigerator, ~]
    - [73, book, ~]
    - [74, clock, ~]
    - [75, vase, ~]
    - [76, scissors, ~]
    - [77, teddy bear, ~]
    - [78, hair drier, ~]
    - [79, toothbrush, ~]
  # Yolo-Fastest's person-only model (shared/models/yolo_fastest_body/body.names).
  body:
    - [0, body, person]
  # Raw SemanticKITTI semantic ids (lower 16 bits of a .label entry), semantic-kitti.yaml.
  # Riders (bicyclist, motorcyclist) are persons, as Cityscapes' Rider.
  semantickitti:
    - [0, unlabeled, ~]
    - [1, outlier, ~]
    - [10, car, car]
    - [11, bicycle, bicycle]
    - [13, bus, truck]
    - [15, motorcycle, bicycle]
    - [16, on-rails, truck]
    - [18, truck, truck]
    - [20, other-vehicle, truck]
    - [30, person, person]
    - [31, bicyclist, person]
    - [32, motorcyclist, person]
    - [40, road, road]
    - [44, parking, road]
    - [48, sidewalk, sidewalk]
    - [49, other-ground, terrain]
    - [50, building, building]
    - [51, fence, barrier]
    - [52, other-structure, building]
    - [60, lane-marking, road]
    - [70, vegetation, vegetation]
    - [71, trunk, vegetation]
    - [72, terrain, terrain]
    - [80, pole, pole]
    - [81, traffic-sign, traffic-sign]
    - [99, other-object, other-object]
    - [252, moving-car, car]
    - [253, moving-bicyclist, person]
    - [254, moving-person, person]
    - [255, moving-motorcyclist, person]
    - [256, moving-on-rails, truck]
    - [257, moving-bus, truck]
    - [258, moving-truck, truck]
    - [259, moving-other-vehicle, truck]

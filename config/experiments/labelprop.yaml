# The label-propagation ablation (`semfuse experiment labelprop`, docs/labelprop.md): the rows
# of the paper's Table 5 (arms), the sizes of each mode and the retraining recipe. The full
# mode is what docs/results.md reports; the quick mode (--quick) runs every step on tiny
# data (CI), its figures mean nothing. Worlds are named world-seed.
arms:
  # pseudo: where the pseudo-labels come from (none, camera-map, fused-map, single-scan);
  # virtual: the virtual scans of the target sensor are trained on; trained: retrained from
  # the source weights (the source arm is the pretrained network itself); repeated: trained
  # once per training seed, 1..the mode's repeats, and reported as mean ± spread (the main
  # arms; the source arm is deterministic); subsample: of the target projection's columns and
  # rows (the recipe's when left out); min_confidence: of the pseudo-labels (0.8 when left
  # out); adabn: not trained, the source network's BatchNorm statistics from the target scans;
  # init: start from that (earlier, trained) arm's network instead of the source weights, and
  # with fused-map pseudo-labels take that network's fused map (self-training); epochs: the
  # arm's own schedule instead of the full mode's (the quick mode's stays);
  # paper_miou: the paper's Table 5 (Table 4 for 1024 columns) figure for the row the
  # arm stands for.
  - {id: source,                           pseudo: none,        virtual: false, intensity: true,  trained: false, paper_miou: 27.8}
  # Not in the paper: the source network without training, its BatchNorm statistics
  # recomputed on the label-propagation flights' scans (AdaBN; no label), the paper's adapted
  # input statistics carried to every layer.
  - {id: source-adabn,                     pseudo: none,        virtual: false, intensity: true,  trained: false, adabn: true}
  - {id: source+virtual,                   pseudo: none,        virtual: true,  intensity: true,  trained: true,  repeated: true, paper_miou: 32.7}
  - {id: source+virtual-nointensity,       pseudo: none,        virtual: true,  intensity: false, trained: true,  paper_miou: 41.2}
  - {id: fused-map,                        pseudo: fused-map,   virtual: true,  intensity: true,  trained: true,  paper_miou: 37.5}
  - {id: fused-map-nointensity,            pseudo: fused-map,   virtual: true,  intensity: false, trained: true,  paper_miou: 38.5}
  - {id: single-scan,                      pseudo: single-scan, virtual: true,  intensity: true,  trained: true,  repeated: true, paper_miou: 49.4}
  - {id: single-scan-nointensity,          pseudo: single-scan, virtual: true,  intensity: false, trained: true,  paper_miou: 57.0}
  - {id: camera-map-novirtual,             pseudo: camera-map,  virtual: false, intensity: true,  trained: true,  paper_miou: 57.6}
  - {id: camera-map-novirtual-nointensity, pseudo: camera-map,  virtual: false, intensity: false, trained: true,  paper_miou: 60.4}
  - {id: camera-map,                       pseudo: camera-map,  virtual: true,  intensity: true,  trained: true,  repeated: true, paper_miou: 57.8}
  - {id: camera-map-nointensity,           pseudo: camera-map,  virtual: true,  intensity: false, trained: true,  repeated: true, paper_miou: 63.2}
  # Table 4's 1024-column row: the OS0-128's full 1024 x 128 projection (subsample 1; the
  # recipe's 2 gives 512 x 64), four times the pixels to train and infer; the paper's 60.7 %.
  - {id: camera-map-nointensity-1024,      pseudo: camera-map,  virtual: true,  intensity: false, trained: true,  subsample: 1, paper_miou: 60.7}
  # The confidence threshold of the camera-map pseudo-labels (Sec. 3.5: the paper's 0.8)
  # swept: fewer and surer labels, or more and noisier ones on the rare classes. Not in the paper.
  - {id: camera-map-c0.5,                  pseudo: camera-map,  virtual: true,  intensity: true,  trained: true,  min_confidence: 0.5}
  - {id: camera-map-c0.95,                 pseudo: camera-map,  virtual: true,  intensity: true,  trained: true,  min_confidence: 0.95}
  # Not in the paper: a round of self-training. The camera-map network's own fused map (with
  # the cameras) labels the flights anew, 99 % of the points against the camera-only map's 74 %,
  # and training goes on from that network for 10 epochs; its control goes on as long on the
  # camera-only map's labels.
  - {id: camera-map-self,                  pseudo: fused-map,   virtual: true,  intensity: true,  trained: true,  init: camera-map, epochs: 10}
  - {id: camera-map-more,                  pseudo: camera-map,  virtual: true,  intensity: true,  trained: true,  init: camera-map, epochs: 10}

modes:
  full:
    flight_s: 30             # each label-propagation and held-out flight
    drive_s: 30              # the tilted drive of the virtual scans
    source_drive_s: 30       # each source-domain drive (when --source-data is not given)
    lp_flights: [campus-6, disaster-5]
    held_out: [campus-1, disaster-1]
    source_drives: [campus-2, campus-3, disaster-2]
    virtual_every: 2         # a virtual scan from every n-th scan of the drive
    stats_every: 5           # the target statistics over every n-th scan
    epochs: 5
    repeats: 3               # training seeds of each repeated arm
    source_scans: 200        # at most this many scans of each part of the mix ...
    virtual_scans: 150
    pseudo_scans: 200        # ... per label-propagation flight
  quick:
    flight_s: 1
    drive_s: 1
    source_drive_s: 1
    lp_flights: [campus-6, disaster-5]
    held_out: [campus-1]
    source_drives: [campus-2]
    virtual_every: 1
    stats_every: 1
    epochs: 1
    repeats: 2
    source_scans: 4
    virtual_scans: 4
    pseudo_scans: 4

# The drive whose scans are re-projected into the target sensor (the Paris-CARLA-3D step),
# with its LiDAR rolled about the driving direction.
virtual_drive: {world: campus-6, lidar_tilt_deg: 30}

# The retraining recipe of config/train/labelprop_os0.yaml: the target sensor's projection
# subsampled, fine-tuned from the source weights, strong augmentation.
training:
  subsample: 2
  batch_size: 8
  learning_rate: 0.002
  warmup_epochs: 0.5
  augment: {rotation_deg: 180, flip_probability: 0.5, translate_xy_m: 2.0, translate_z_m: 0.5, scale: 0.15, dropout_max: 0.2}

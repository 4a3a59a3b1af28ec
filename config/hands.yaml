# Parameters of hand_detector_node (private ~params). Units: Hz, s, px, fractions 0..1.
# The mediapipe backend needs the project venv: `make setup-hands` or `bash tools/setup-venv.sh`.

backend: mediapipe        # "mediapipe" (legacy MediaPipe Hands, offline) or "onnx" (YOLOv5-format weights)
rate: 2.0                 # detections per second at most (each frame at most once); a frame costs ~0.2-0.45 s of one core
enabled: false            # true: detect always; false: only while a selection is pending (>1 target, none selected)
max_image_age: 1.0        # s: an image older than this (ROS time) is not processed
warm_up_size: [1280, 800] # px: one detection on a blank frame this size at start (graph building)

mediapipe:
  model_complexity: 0           # 0 lite, 1 full palm + landmark models (lite finds small hands better)
  max_num_hands: 2
  min_detection_confidence: 0.4 # palm detector threshold
  min_tracking_confidence: 0.5
  static_image_mode: false      # track between frames (per tile): over a skin-coloured object the palm detector
                                # finds a small hand in only some frames, the landmark tracker keeps it (and
                                # drops it when the hand leaves); true: every frame detected afresh
  box_margin: 0.1               # box = landmarks' extent + 10 % on each side
  center: palm                  # "palm": mean of wrist + 4 MCP landmarks; "box": box centre
  tiles: [[2, 3], [3, 4]]       # full frame, then 2 x 3 and 3 x 4 overlapping tiles (rows x cols): small hands
                                # (0.5-0.7 m). Each grid alone misses a 140 px hand at some places (2 x 3: lying
                                # on an orange, skin-like bar; 3 x 4: near the image border); [2, 3] is ~3x faster
  tile_overlap: 0.35            # a 145 px hand fits whole in some tile
  tiles_when: always            # "no_hand": tiles only when the full frame found none (faster for near hands)
  merge_iou: 0.3

onnx:
  weights: ""                   # path of a YOLOv5-format hand .onnx (not shipped); required for backend onnx
  input_width: 640              # the export's --img size
  input_height: 640
  score_threshold: 0.4          # objectness x class score
  nms_iou: 0.45
  hand_class: -1                # class index of "hand", -1: best class of each box
  max_detections: 10
  pad_value: 114                # letterbox grey (YOLOv5's)

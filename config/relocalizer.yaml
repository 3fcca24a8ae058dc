# Parameters of btrf_relocalization's relocalizer (nodelet btrf_relocalization/RelocalizerNodelet or
# relocalizer_node), read once at start-up from the private namespace. Every value below is the default
# compiled into the package (test/ros checks that they agree); a parameter left out keeps its default, one of
# the wrong type or out of range stops the start-up with a message naming it.

# ---------------------------------------------------------------- model and mode
model: ""                  # string: model file written by btrf_train; empty or unreadable: the node starts
                           # without a model and ~relocalize answers why, until ~load_model succeeds
mode: continuous           # string: continuous (every frame, up to max_rate_hz) | on_demand (only when
                           # ~relocalize is called or std_msgs/Bool true arrives on tracking_lost)
max_rate_hz: 0.0           # double, Hz: continuous mode processes at most this many frames per second (by
                           # image stamp); 0: as many as the worker manages (frames arriving while it is busy
                           # are dropped, never queued)
lazy_subscribe: true       # bool: subscribe to the cameras only while needed: on_demand while a relocalization
                           # is pending (and 2 s after), continuous while publish_tf is true or ~pose, ~result
                           # or ~inliers has a subscriber; never with learn. false: always subscribed

# ---------------------------------------------------------------- inputs
exact_sync: false          # bool: ExactTime synchronization of rgb/image, rgb/camera_info, depth/image
                           # (false: ApproximateTime)
use_depth: true            # bool: false subscribes to rgb/image and rgb/camera_info only (RGB-only pipeline,
                           # needs an RGB model: btrf_train --mode rgb); an RGB ~model never subscribes to depth
queue_size: 5              # int: message_filters queue length per input topic
max_sync_interval: 0.1     # double, s: approximate sync never pairs colour, camera_info and depth whose stamps
                           # lie further apart than this; 0: no limit
# image_transport: raw     # string: transport of rgb/image (image_transport's own parameter)
# depth_image_transport: raw   # string: transport of depth/image

# ---------------------------------------------------------------- frames and tf (REP-105)
map_frame: map             # string: frame of ~pose and parent of the published transform; it is the frame
                           # of the model (the training poses' world frame)
odom_frame: odom           # string: publish map_frame -> odom_frame (from odom -> camera at the image stamp);
                           # empty: publish map_frame -> camera frame (or base_frame) directly
base_frame: ""             # string: report the pose of this frame (via tf from the camera) instead of the
                           # camera's; with odom_frame empty, also the child of the published transform
map_from_model: [0, 0, 0, 0, 0, 0, 1]   # double[7], m and quaternion: x y z qx qy qz qw of the model's world
                           # frame (the training poses' frame) in map_frame; identity: the model's frame is the map
publish_tf: true           # bool: publish tf at all
transform_tolerance: 0.1   # double, s: map -> odom is stamped image stamp + this (future-dated, as amcl)
tf_rate_hz: 20.0           # double, Hz: re-send the last map -> odom at this rate so that it stays valid;
                           # 0: only when a new pose arrives
tf_lookup_timeout: 0.1     # double, s: how long to wait for odom -> camera (or camera -> base) at the stamp
max_odom_gap: 0.2          # double, s: no tf from odometry samples further apart than this around the stamp; 0: off
gate_mahalanobis: 22.46    # double: continuous mode with odom_frame: a pose moves map -> odom only within this
                           # Mahalanobis d^2 of the current map -> odom and odometry (chi-square 6 dof 99.9 %); 0: off
confirm_frames: 3          # int: ... or when this many consecutive rejected poses agree with each other (a jump)

# ---------------------------------------------------------------- ~relocalize service
max_frame_age: 0.5         # double, s: the service uses the last frame when it arrived at most this long ago,
                           # otherwise it waits for the next one
relocalize_timeout: 1.0    # double, s: how long the service waits for a frame when the request's timeout_s is 0

# ---------------------------------------------------------------- diagnostics
diagnostics_window: 10.0   # double, s: processing rate, latency and success ratio over this window
startup_delay: 0.0         # double, s: wait this long before loading the model (tests: a node slow to start;
                           # whatever feeds it waits for ~ready); 0: none

# ---------------------------------------------------------------- live learning (docs/learning.md, "Learning live")
learn: false               # bool: empty the leaves of learn_structure and refill them from the frames whose SLAM
                           # pose map_frame <- camera is in tf at the image stamp; the other frames (no pose,
                           # stale, across a gap, tracking_lost true, ~relocalize) are relocalized with what was
                           # learnt. ~save_model and ~reset_model are served. ~model is then not loaded.
learn_structure: ""        # string: RGB-D model file whose split nodes are kept (any scene); empty: ~model, and
                           # with ~model empty too the first forest is trained from the first keyframes
learn_max_tf_gap: 0.25     # double, s: no learning from a tf pose older than the image by more than this, or
                           # interpolated between samples further apart
learn_frame_backlog: 4     # int: frames waiting for the worker while learning, at most (oldest dropped beyond): it
                           # catches up after a tf wait at a loss of tracking or a model install; 1: the latest only
learn_keyframe_distance: 0.0  # double, m: a frame is a keyframe when the camera moved this far since the last one
learn_keyframe_angle: 0.0  # double, deg: ... or turned this much (both 0, the default chosen by cross-validation
                           # on training frames: every learning frame the worker gets to is a keyframe)
learn_leaves_per_frame: 20000  # int: changed leaves recomputed after each keyframe at most (the rest before the
                           # next swap into relocalization); 0: all
learn_swap_period: 1.0     # double, s: the refilled forest replaces the relocalizer's at most this often (and
                           # always when relocalizing starts); 0: after every keyframe
learn_max_keyframes: 0     # int: keyframes added at most, then the model stays as it is; 0: no limit
learn_reservoir_size: 64   # int: samples kept per leaf (132 B each): memory <= leaves x this x 132 B
learn_pixels_per_frame: 1000  # int: pixels of each keyframe added to the leaves (each to one leaf per tree)
learn_retrain: true        # bool: also train a forest on the kept keyframes in a thread of its own, again whenever
                           # they grew by learn_retrain_growth; adopted when it relocalizes kept keyframes at least
                           # as well as the forest in use (then the retrained forests are the model)
learn_retrain_growth: 1.5  # double: retrain when the keyframes are this many times those of the last training
learn_retrain_min_keyframes: 3  # int: the first training waits for this many keyframes
learn_stored_keyframes: 250  # int: keyframes kept for retraining (random replacement beyond; colour + depth:
                           # 2.1 MB each at 640 x 480, so about 530 MB); 0: none kept, no retraining
learn_retrain_threads: 1   # int: OpenMP threads of the training (the thread runs at nice 10)
learn_retrain_validation: 10  # int: the newest kept keyframes, relocalized by the new and the old forest before
                           # the new one is adopted; their poses also fit the model's pose calibration
learn_retrain_pixels: 1000 # int: training pixels per kept keyframe in each retraining (500: faster, lost 1-7 points in
                           # cross-validation, docs/learning.md)
learn_retrain_samples: 0   # int: a retraining's training pixels in all, at most (each kept keyframe's share shrinks as
                           # they grow): trainings take about the same time however many keyframes; 0: no cap
learn_keypoint_map: false  # bool: also keep the keyframes' keypoint map (the far-view stage; costly at 30 Hz)
learn_map_voxel: 0.02      # m: the map cloud of every keyframe, voxel-filtered to this (~map_cloud, the verifier,
                           # the refinement), rebuilt in a thread of its own; 0: no map
learn_map_growth: 1.2      # the map is rebuilt when the keyframes are this many times those of the last map (and
                           # when learning stops)
learn_calibration_samples: 200  # int: held-out poses pooled over the retrainings for the pose calibration's fit
learn_calibration_gap: 20  # int: keyframes between the held-out ones and the training ones (left out, then refilled)

# ---------------------------------------------------------------- RGB-D pipeline (the options table:
# src/pipeline/options_table.cpp; the same names are the tools' flags, e.g. --num-pixels)
num_pixels: 3000           # int: query pixels with valid depth per frame
max_leaves: 16             # int: N_max, leaves examined per tree at most with backtracking (1: plain descent)
max_margin: 4.0            # double, grey levels: adaptive backtracking stops when the next branch lies farther than
                           #   this from its threshold (above 510, e.g. 1000: the paper's fixed N_max)
descriptor_dc_weight: 0.0  # double: weight of the patch mean intensities in the leaf descriptor distance
num_hypotheses: 1024       # int: K, preemptive RANSAC hypotheses
batch_size: 500            # int: correspondences added to the score per preemptive round
max_attempts_factor: 20    # int: at most K * this minimal samples are drawn
refine_iterations: 5       # int: final refinement: re-collect inliers on all data and refit, at most this often
ransac_seed: 42            # int: RANSAC seed (the same frame gives the same pose)
inlier_threshold_m: 0.1    # double, m: 3-D distance below which a correspondence is an inlier
rigidity_tolerance_m: 0.05 # double, m: allowed |camera distance - scene distance| between sampled pairs
min_sample_spread_m: 0.02  # double, m: sampled camera points closer than this make a degenerate sample
refine_thresholds_m: [0.05, 0.03]  # list of double, m: extra refinement stages on the inliers within each of
                           # these tighter thresholds in turn ([]: none); they move the pose only
refine_below_inlier_ratio: 0.3  # double: the stages run only when RANSAC's inlier ratio is below this (1: always)
min_inliers: 30            # int: fewer final inliers is a failure (on ~result only: no ~pose, no tf)
min_inlier_ratio: 0.08     # double in [0, 1]: a lower inliers / correspondences is a failure
min_inlier_ratio_cv_factor: 0.5  # double in [0, 1]: and lower than this x the model's cross-validated inlier
                           # ratio (btrf_train prints it; docs/method.md, "Accepting a pose"); 0: off
keypoint_stage: 1          # int: models with a keypoint map (btrf_train's default): 1, the keypoint stage runs
                           # when the forest gives no pose (docs/method.md, "Keypoint stage"); 0: never
keypoint_below_inlier_ratio: 0.0  # double in [0, 1.01]: and also after a forest pose with an inlier ratio below this
                           # (0: only when the forest gives no pose)
keypoint_ratio: 0.8        # float: keypoint stage, best / second best descriptor distance (a distinct map point)
keypoint_inlier_threshold_m: 0.05  # double, m: keypoint stage, a matched keypoint within this 3-D distance is an inlier
keypoint_min_inliers: 30   # int: keypoint stage, its pose replaces the forest's outcome with at least this many inliers
map_refinement: 1          # int: models with a map beside them (MODEL.map.pcd, btrf_train's default): 1, poses are
                           # refined against the map's surfaces where the verifier lets them (docs/method.md, "Map
                           # refinement"; verifier 0: every accepted pose)
map_refinement_prior_weight: 0.3  # double: the pose's weight against the map (x its Gauss-Newton information); 0: map alone
map_refinement_max_residual_m: 0.012  # double, m: the refinement is dropped where its matched points lie farther
                           # than this (RMS) from the map's surfaces; 0: never
map_refinement_covariance_scale: 1.0  # double: a refined pose's covariance is the forest's calibrated one times this
map_refinement_pixel_stride: 8  # int, px: every stride-th query depth pixel in u and v
map_refinement_iterations: 10  # int: Gauss-Newton steps at most
map_refinement_correspondence_sigma_m: 0.03  # double, m: the pose's inlier correspondences in the refinement's
                           # objective with this noise; 0: the map alone
verifier: 1                # int: models with a map: 1, every candidate pose (forest, keypoint stage, each refined) is
                           # scored by the share of the frame's depth the map explains at it; the best is given or the
                           # frame refused (docs/method.md, "The verifier"); 0: the inlier bars alone
verifier_min_share: 0.45   # double: a best pose the map explains less of the frame than this is refused
verifier_weak_share: 0.65  # double: ... and one explained less than this needs verifier_weak_inlier_ratio
verifier_weak_inlier_ratio: 0.25  # double
verifier_inlier_m: 0.03    # double, m: a depth point within this of the map's surface is explained
verifier_min_normal_cos: 0.0  # double: normals must agree this much (0: no normal test)
verifier_pixel_stride: 8   # int, px: every stride-th depth pixel in u and v
verifier_disagree_m: 0.1   # double, m: candidates farther apart disagree ...
verifier_disagree_deg: 5.0  # double, deg: ... or turned more than this
verifier_disagree_share: 0.9  # double: a disagreeing candidate explaining this share of the best's: no pose
verifier_fine_m: 0.01      # double, m: the finer bar, between a refined pose and its unrefined one
verifier_refine_margin: 0.0  # double: a refined pose is kept at a fine share of at least the unrefined one's + this
verifier_refine_above_fine_share: 0.95  # double: only a pose with at least this fine share is refined
verifier_keypoints_below_share: 0.45  # double: the keypoint stage also runs below this share of the forest's pose
verifier_sift_below_share: 0.45  # double: the SIFT forest's candidate (a model with one) runs below this share
sift_candidate: 1  # int: with the verifier, the SIFT forest's own pose is a candidate (1 Kabsch, 2 PnP; 0 joins RANSAC)
verifier_covariance_share: 0.0  # double: below this share the covariance grows by (this / share)^2; 0: never
seed: 7                    # int: pixel sampling seed
threads: 0                 # int: threads for prediction, RANSAC and the map refinement (both pipelines); 0: all cores

# ---------------------------------------------------------------- RGB-only pipeline (an RGB model: btrf_train --mode rgb)
rgb_max_leaves: 16         # int: N_max, leaves examined per tree at most
max_descriptor_distance: 0.5  # double: predictions whose nearest leaf descriptor is farther are dropped
max_keypoints: 0           # int: strongest query keypoints; 0: the model's SIFT setting
rgb_num_hypotheses: 64     # int: preemptive RANSAC hypotheses
rgb_batch_size: 1000       # int: correspondences added to the score per round
rgb_max_attempts_factor: 20  # int: at most K * this minimal samples are drawn
rgb_refine_iterations: 5   # int: final refinement rounds in RANSAC
rgb_ransac_seed: 42        # int: RANSAC seed
reprojection_threshold_px: 8.0  # double, px: PnP RANSAC inlier threshold
min_sample_spread_px: 5.0  # double, px: sampled keypoints closer than this in the image are degenerate
refine_max_iterations: 10  # int: Levenberg-Marquardt iterations per refit
max_refit_points: 100      # int: inliers a refit uses at most; 0: all
rgb_min_inliers: 20        # int: fewer final inliers is a failure
rgb_min_inliers_cv_factor: 0.5  # double in [0, 1]: and fewer than this x the model's cross-validated inlier
                           # count (btrf_train prints it; docs/rgb_only.md); 0: off
guided_radius_px: 10.0     # double, px: guided stage radius at the first pose (0: off; only models trained with --point-map have the map)
guided_ratio: 0.8          # float: guided stage, best / second best descriptor distance
rgb_min_inlier_ratio: 0.0  # double in [0, 1]: a lower inliers / correspondences is a failure
ransac_threads: 1          # int: RANSAC threads (1: no OpenMP barriers, faster on busy cores); 0: all

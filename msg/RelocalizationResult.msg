# One relocalization attempt of btrf_relocalization's relocalizer, successful or not.
# header.stamp: the stamp of the image that was processed; header.frame_id: the map frame.
std_msgs/Header header

bool success
string failure_reason          # empty on success; otherwise why the frame gave no pose

# Pose of the camera (or of base_frame when set) in the map frame, with its 6x6 covariance, order
# x, y, z, rot x, rot y, rot z (REP-103; rotations about the map's fixed axes). Meaningful only on success,
# or when a pose was found but rejected by min_inliers / min_inlier_ratio.
geometry_msgs/PoseWithCovariance pose
string child_frame_id          # the frame whose pose this is (camera optical frame or base_frame)

int32 inliers                  # RANSAC inliers of the final pose
float64 inlier_ratio           # inliers / correspondences
int32 correspondences          # query pixels with valid depth used
float64 mean_inlier_error_m    # mean 3-D distance of the inliers to their scene coordinates, metres
int64 leaves_examined          # forest leaves examined, all pixels and trees (pixels x trees when N_max is 1)
# RGB-D models with a keypoint map (docs/method.md, "Keypoint stage"): whether the pose came from the keypoint
# stage (then inliers and correspondences count keypoint matches), and the keypoints it matched with a depth
# (-1: the stage did not run; it runs where the forest gives no pose).
bool from_keypoints
int32 keypoint_matches
# RGB-D models with a map beside them (MODEL.map.pcd; docs/method.md, "Map refinement"): the query points matched
# to the map's surfaces (-1: the refinement did not run), and whether it moved the pose.
int32 map_points
bool map_refined
float64 map_residual_mm        # RMS point-to-plane distance of the matched points, mm (-1: did not run)
float64 map_share              # the verifier: share of the frame's depth the map explains at the pose (-1: no verifier)
string model                   # several models (model: "a.btrf,b.btrf"): the one the pose is in (empty: one model, or none)

# Stage timings of the core, milliseconds.
float64 prepare_ms
float64 descriptor_ms
float64 forest_ms
float64 ransac_ms
float64 refine_ms
float64 total_ms
float64 keypoint_ms            # the keypoint stage (0 when it did not run)
float64 map_ms                 # the map refinement (0 when it did not run)
float64 verify_ms              # the verifier's scoring of the candidate poses (0 when it did not run)
float64 sift_ms                # the SIFT forest's candidate pose, SIFT to PnP (0 when it did not run)
float64 latency_ms             # from the image stamp to the publication of this message (ROS time)

uint32 frames_dropped          # synchronized frames dropped so far because the worker was busy

// The odometry gate (pipeline/odometry_gate.h) without ROS: the first pose is applied; a pose that agrees with the
// map -> odom in use carried by the odometry is applied; one that disagrees is rejected with its d^2; confirm_frames
// consecutive rejected poses that agree with each other are a jump and applied; a disagreeing one in between
// restarts the streak; reset() forgets; bad options name the parameter.
#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include <Eigen/Geometry>

#include "btrf/error.h"
#include "btrf/pipeline/odometry_gate.h"

namespace {

btrf::Pose gatePose(double x, double y, double yaw_deg = 0.0) {
  btrf::Pose p = btrf::Pose::Identity();
  p.translate(Eigen::Vector3d(x, y, 0.0));
  p.rotate(Eigen::AngleAxisd(yaw_deg * M_PI / 180.0, Eigen::Vector3d::UnitZ()));
  return p;
}

// 2 cm and about 1 degree standard deviation, world side.
btrf::Covariance6d gateCovariance() {
  btrf::Covariance6d c = btrf::Covariance6d::Zero();
  const double rot = 1.0 * M_PI / 180.0;
  for (int i = 0; i < 3; ++i) c(i, i) = rot * rot;
  for (int i = 3; i < 6; ++i) c(i, i) = 0.02 * 0.02;
  return c;
}

// The camera moves along x by odometry; map -> odom is `drift` (the relocalized pose is drift * odometry).
struct GateStep {
  btrf::Pose odom_from_camera, map_from_camera;
};
GateStep gateStep(int i, const btrf::Pose& drift) {
  const btrf::Pose odom = gatePose(0.1 * i, 0.0, 2.0 * i);
  return {odom, drift * odom};
}

}  // namespace

TEST(OdometryGate, FirstAndAgreeingPosesAreAppliedAndADisagreeingOneIsRejected) {
  btrf::OdometryGate gate;
  const btrf::Pose drift = gatePose(1.0, 2.0, 30.0);
  for (int i = 0; i < 5; ++i) {
    const GateStep s = gateStep(i, drift);
    // 1 cm of noise on a consistent pose: applied.
    const btrf::Pose noisy = gatePose(0.01 * (i % 2), 0.0) * s.map_from_camera;
    const btrf::OdometryGate::Verdict v = gate.check(noisy, gateCovariance(), s.odom_from_camera);
    EXPECT_TRUE(v.applied) << i << ": d2 " << v.d2;
    EXPECT_FALSE(v.jump);
    if (i == 0) EXPECT_EQ(v.d2, 0.0);
    EXPECT_LE(v.d2, gate.options().mahalanobis);
  }
  ASSERT_TRUE(gate.mapFromOdom());
  EXPECT_LT((gate.mapFromOdom()->translation() - drift.translation()).norm(), 0.02);
  // A wrong pose 40 cm off: rejected, with its d^2, the map -> odom in use kept.
  const GateStep s = gateStep(5, drift);
  const btrf::OdometryGate::Verdict v =
      gate.check(gatePose(0.4, 0.0) * s.map_from_camera, gateCovariance(), s.odom_from_camera);
  EXPECT_FALSE(v.applied);
  EXPECT_GT(v.d2, gate.options().mahalanobis);
  EXPECT_EQ(v.agreeing, 1u);
  EXPECT_LT((gate.mapFromOdom()->translation() - drift.translation()).norm(), 0.02);
  // The next consistent pose is applied again.
  const GateStep t = gateStep(6, drift);
  EXPECT_TRUE(gate.check(t.map_from_camera, gateCovariance(), t.odom_from_camera).applied);
}

TEST(OdometryGate, ConfirmFramesAgreeingRejectedPosesAreAJumpAndADisagreeingOneRestartsTheStreak) {
  btrf::OdometryGate gate(btrf::OdometryGateOptions{22.46, 3});
  const btrf::Pose before = gatePose(0.0, 0.0), after = gatePose(2.0, -1.0, 90.0);  // kidnapped: map -> odom jumps
  const GateStep s0 = gateStep(0, before);
  ASSERT_TRUE(gate.check(s0.map_from_camera, gateCovariance(), s0.odom_from_camera).applied);
  const GateStep s1 = gateStep(1, after), s2 = gateStep(2, after);
  btrf::OdometryGate::Verdict v = gate.check(s1.map_from_camera, gateCovariance(), s1.odom_from_camera);
  EXPECT_FALSE(v.applied);
  EXPECT_EQ(v.agreeing, 1u);
  v = gate.check(s2.map_from_camera, gateCovariance(), s2.odom_from_camera);
  EXPECT_FALSE(v.applied);
  EXPECT_EQ(v.agreeing, 2u);
  // A third rejected pose that agrees with neither: the streak starts again from it.
  const GateStep odd = gateStep(3, gatePose(-3.0, 4.0, -45.0));
  v = gate.check(odd.map_from_camera, gateCovariance(), odd.odom_from_camera);
  EXPECT_FALSE(v.applied);
  EXPECT_EQ(v.agreeing, 1u);
  for (int i = 4; i <= 6; ++i) {
    const GateStep s = gateStep(i, after);
    v = gate.check(s.map_from_camera, gateCovariance(), s.odom_from_camera);
    if (i < 6) {
      EXPECT_FALSE(v.applied) << i;
    } else {
      EXPECT_TRUE(v.applied);
      EXPECT_TRUE(v.jump);
    }
  }
  EXPECT_LT((gate.mapFromOdom()->translation() - after.translation()).norm(), 1e-9);
  // After the jump the new map -> odom is the reference: a pose of the old one is rejected.
  const GateStep back = gateStep(7, before);
  EXPECT_FALSE(gate.check(back.map_from_camera, gateCovariance(), back.odom_from_camera).applied);
}

TEST(OdometryGate, ResetForgetsTheMapToOdomAndBadOptionsNameTheParameter) {
  btrf::OdometryGate gate;
  const GateStep a = gateStep(0, gatePose(0.0, 0.0)), b = gateStep(1, gatePose(5.0, 5.0, 120.0));
  ASSERT_TRUE(gate.check(a.map_from_camera, gateCovariance(), a.odom_from_camera).applied);
  ASSERT_FALSE(gate.check(b.map_from_camera, gateCovariance(), b.odom_from_camera).applied);
  gate.reset();
  EXPECT_FALSE(gate.mapFromOdom());
  EXPECT_TRUE(gate.check(b.map_from_camera, gateCovariance(), b.odom_from_camera).applied) << "the first after reset";
  const auto message = [](btrf::OdometryGateOptions o) -> std::string {
    try {
      btrf::OdometryGate g(o);
    } catch (const btrf::Error& e) {
      return e.what();
    }
    return "";
  };
  EXPECT_NE(message({0.0, 3}).find("gate_mahalanobis"), std::string::npos);
  EXPECT_NE(message({std::nan(""), 3}).find("gate_mahalanobis"), std::string::npos);
  EXPECT_NE(message({22.46, 0}).find("confirm_frames"), std::string::npos);
}

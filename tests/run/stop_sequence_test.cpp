// The stop sequence: the first trip unloads for run.unload_s (+3 cycles at zero force) unless it
// is a sensor, link or robot fault, which holds at once (docs/runner.md, "The stop sequence").
#include "vsfc/run/stop_sequence.hpp"

#include <gtest/gtest.h>

namespace vsfc {
namespace {

// Cycles from the trip's (counted) to the last one the sequence asks for.
long cycles_to_the_end(StopSequence& s) {
  long n = 1;
  while (s.next_cycle()) ++n;
  return n;
}

TEST(StopSequence, RunningCommandsTorqueInPhaseZero) {
  StopSequence s(5);
  EXPECT_FALSE(s.report(Trip::kNone));
  EXPECT_FALSE(s.tripped());
  EXPECT_TRUE(s.commands_torque());
  EXPECT_FALSE(s.unloading());
  EXPECT_EQ(s.phase(), 0);
}

TEST(StopSequence, ALimitUnloadsForItsTicksAndThreeMoreThenEnds) {
  StopSequence s(5);
  EXPECT_TRUE(s.report(Trip::kForceLimit));
  EXPECT_TRUE(s.unloading());
  EXPECT_TRUE(s.commands_torque());
  EXPECT_EQ(s.phase(), 1);
  EXPECT_EQ(cycles_to_the_end(s), 8);
  EXPECT_EQ(s.trip(), Trip::kForceLimit);
}

TEST(StopSequence, ALaterLimitKeepsTheFirstTripAndTheUnloading) {
  StopSequence s(5);
  ASSERT_TRUE(s.report(Trip::kWorkspace));
  EXPECT_FALSE(s.report(Trip::kTrackingError));
  EXPECT_FALSE(s.report(Trip::kOperator));
  EXPECT_EQ(s.trip(), Trip::kWorkspace);
  EXPECT_EQ(s.phase(), 1);
  EXPECT_EQ(cycles_to_the_end(s), 8);
}

TEST(StopSequence, SensorLinkAndRobotFaultsHoldAtOnce) {
  for (const Trip t :
       {Trip::kNonFinite, Trip::kStaleSensor, Trip::kSensorSaturated, Trip::kPeerFault}) {
    SCOPED_TRACE(trip_name(t));
    EXPECT_TRUE(holds_at_once(t));
    StopSequence s(5);
    EXPECT_TRUE(s.report(t));
    EXPECT_FALSE(s.unloading());
    EXPECT_FALSE(s.commands_torque());
    EXPECT_EQ(s.phase(), 2);
    EXPECT_FALSE(s.next_cycle());
  }
  for (const Trip t : {Trip::kForceLimit, Trip::kWorkspace, Trip::kJointLimit, Trip::kJointVelocity,
                       Trip::kTorqueLimit, Trip::kTrackingError, Trip::kOperator})
    EXPECT_FALSE(holds_at_once(t)) << trip_name(t);
}

TEST(StopSequence, ASensorFaultWhileUnloadingHoldsAtOnce) {
  StopSequence s(5);
  ASSERT_TRUE(s.report(Trip::kForceLimit));
  ASSERT_TRUE(s.next_cycle());
  EXPECT_FALSE(s.report(Trip::kSensorSaturated));
  EXPECT_EQ(s.trip(), Trip::kForceLimit);
  EXPECT_FALSE(s.commands_torque());
  EXPECT_EQ(s.phase(), 2);
  EXPECT_FALSE(s.next_cycle());
}

TEST(StopSequence, NoUnloadTimeHoldsAtOnce) {
  StopSequence s(0);
  EXPECT_TRUE(s.report(Trip::kForceLimit));
  EXPECT_FALSE(s.unloading());
  EXPECT_EQ(s.phase(), 2);
  EXPECT_FALSE(s.next_cycle());
}

TEST(StopSequence, HoldStopsAtOnceOnlyAsTheFirstTrip) {
  StopSequence s(5);
  EXPECT_TRUE(s.hold(Trip::kReplayMismatch));
  EXPECT_EQ(s.phase(), 2);
  EXPECT_FALSE(s.next_cycle());
  StopSequence u(5);
  ASSERT_TRUE(u.report(Trip::kJointLimit));
  EXPECT_FALSE(u.hold(Trip::kLinkLost));
  EXPECT_EQ(u.trip(), Trip::kJointLimit);
  EXPECT_EQ(u.phase(), 1);  // hold() of a later stop leaves the sequence as it was
}

}  // namespace
}  // namespace vsfc

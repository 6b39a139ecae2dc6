// Requirement: loss is counted from sequence gaps per writer (conventions 9).
#include <gtest/gtest.h>

#include "safescad/stats.hpp"

using namespace safescad;

TEST(SequenceTracker, CountsGapsAndDuplicatesPerWriter) {
  SequenceTracker t;
  TopicCounters c;
  EXPECT_EQ(t.observe(1, 5, c), SequenceTracker::Verdict::InOrder);  // late joiner baseline
  EXPECT_EQ(t.observe(1, 6, c), SequenceTracker::Verdict::InOrder);
  EXPECT_EQ(t.observe(1, 9, c), SequenceTracker::Verdict::Gap);
  EXPECT_EQ(c.lost, 2u);
  EXPECT_EQ(t.observe(1, 9, c), SequenceTracker::Verdict::Duplicate);
  EXPECT_EQ(c.duplicates, 1u);
  // A restarted writer has a new handle and starts again at 1: not loss.
  EXPECT_EQ(t.observe(2, 1, c), SequenceTracker::Verdict::InOrder);
  EXPECT_EQ(t.observe(2, 2, c), SequenceTracker::Verdict::InOrder);
  EXPECT_EQ(c.lost, 2u);
}
